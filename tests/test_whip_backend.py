"""The 'whip' backend: presets, metrics, the Fig. 4.17 PNG, recorder calls and scene validation."""
import json

import numpy as np
import pytest

from coilbench.cli import main
from coilbench.scene import load_scene
from coilbench.schema import ConfigError


class SpyRecorder:
    path = None

    def __init__(self):
        self.calls = []

    def wants(self, step):
        return step % 40 == 0

    def __getattr__(self, name):
        if name in ("rod", "scalars", "trace", "points", "strip", "image", "text"):
            return lambda *a, **k: self.calls.append((name, a))
        raise AttributeError(name)

    def close(self):
        pass


def test_whip_crack_preset_runs_reduced(tmp_path):
    scene = load_scene("whip-crack", {"whip.n_segments": 100, "run.duration": 0.012})
    from coilbench.backends import whip as backend
    rec = SpyRecorder()
    res = backend.run(scene, tmp_path, recorder=rec)
    assert res.status.value == "ok", res.message
    m = res.metrics
    for k in ("max_tip_speed", "sigma", "energy_drift_rel", "angmom_drift_rel", "max_tip_speed_m_s"):
        assert np.isfinite(m[k]), k
    assert m["sigma"] == pytest.approx(m["max_tip_speed"] / (2 * 0.5))
    assert m["max_tip_speed_m_s"] == pytest.approx(m["max_tip_speed"] * 220.0, rel=1e-9)
    assert 2.0 <= m["sigma"] <= 3.0 and m["energy_drift_rel"] < 5e-7
    assert (tmp_path / "whip.png").stat().st_size > 10000
    names = {c[0] for c in rec.calls}
    assert {"strip", "points", "scalars"} <= names
    strips = [c[1] for c in rec.calls if c[0] == "strip"]
    assert strips[0][3].shape == (101, 2) and np.ptp(strips[0][3][:, 0]) < 2.0     # metres
    assert any(c[1][2] == "shock_fronts" for c in rec.calls if c[0] == "points")   # the tip went supersonic
    assert res.positions.shape == (101, 3) and res.series["tip_m"].shape == (len(res.series["t_s"]), 2)


def test_a_failing_step_is_reported_with_everything_computed_so_far(tmp_path):
    from coilbench.backends import whip as backend
    scene = load_scene("whip-crack", {"whip.n_segments": 100, "run.duration": 0.004, "whip.newton_tol": 1e-15})
    from solvers.whip import scheme
    orig = scheme.newton_step

    def failing(g, th, th_old, F, **kw):          # the 30th step fails to converge
        failing.n += 1
        out = orig(g, th, th_old, F, **kw)
        return out if failing.n < 30 else (out[0], out[1], kw["max_iter"], False, 1.0)
    failing.n = 0
    scheme.newton_step = failing
    try:
        res = backend.run(scene, tmp_path)
    finally:
        scheme.newton_step = orig
    assert res.status.value == "diverged"
    assert "step 30:" in res.message and "reduce the courant number (whip.courant) or increase n_segments" in res.message
    assert res.steps == 29
    assert np.all(np.isfinite(res.positions)) and np.all(np.isfinite(res.series["energy_J"]))
    assert len(res.series["energy_J"]) == 30


def test_cli_whip_loop_preset(tmp_path):
    out = tmp_path / "loop"
    assert main(["run", "whip-loop", "--backend", "whip", "--out", str(out), "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok"
    m = s["metrics"]
    assert m["loop_speed_measured"] == pytest.approx(0.5, rel=1e-3)
    assert m["energy_initial_J"] == pytest.approx(m["loop_energy_exact_J"], rel=1e-3)   # (4.28), h = gamma/16
    assert m["energy_drift_rel"] < 8e-5


@pytest.mark.parametrize("sets,pattern", [
    (["whip.courant=0.71"], r"whip.courant: must be a finite number in \(0, 0\.70710\d*\) \[-\], got 0.71"),
    (["whip.taper=1.0"], r"whip.taper: must be a finite number in \[0, 1\) \[-\], got 1.0"),
    (["whip.loop_center=3.0"], r"whip.loop_center: must be <= whip.length = 2 \[m\]"),
    (["whip.handle_tension=1000"], r"whip.handle_tension: must be 0 \[N\] unless whip.case = 'II'"),
    (["whip.case=V"], r"whip.case: must be one of 'I', 'II', 'III', 'IV'"),
    (["run.damping=0.5"], r"run.damping: must be 0 \[1/s\] for a whip scene"),
    (["whip.n_segments=10"], r"whip.n_segments: must be >= whip.length/\(loop_gamma/2\) = 20 \[-\] .*got 10"),
])
def test_bad_whip_scenes_are_refused(sets, pattern):
    from coilbench.scene import parse_set
    with pytest.raises(ConfigError, match=pattern):
        load_scene("whip-crack", parse_set(sets))


def test_bad_input_exit_code_2(capsys, tmp_path):
    assert main(["run", "whip-crack", "--set", "whip.courant=0.8", "--out", str(tmp_path), "-q"]) == 2
    assert "whip.courant" in capsys.readouterr().err

"""Stability matrix at CI size for the MuJoCo 4 backend: the belt-scene rod extremes with the
settings the generator derives, each stable (invariants measured during the run by a MotionProbe: finite
state, edge strain below the limit, no vertex faster than the energy bound) or refused up front.

Reduced: every point runs 0.4 s of simulated time (0.1 s at dt = preset/100); the start-up defects of
kappa_n_bar = 2 and H_bar = 2 showed at step 1, so the reduced run covers them. The string-wave growth of
H_bar = 121 set in after 0.9 s, beyond the reduced run: only the full matrix
``coilbench stability --backend mujoco`` (every point, 2 s) covers it.
KNOWN_GENERATOR_DEFECTS (points the full matrix reports as WRONG, defects of coilbench/mujoco, not of the
checks) are left out of this CI set.
"""
import math
import re

import numpy as np
import pytest

from coilbench.scene import load_scene
from coilbench.studies.stability import (MotionProbe, Point, evaluate, matrix_markdown, mujoco_invariants, rod_belt_points,
                                 speed_bound)

#: Points of the full matrix that are WRONG because of a defect of coilbench/mujoco: none at present.
#: Fixed: kappa_n_bar = 2 (a curved rest shape with a straight start stretched the tip edge by 11 % in step 1,
#: and the kinematically held rod read between steps by 11 %) and H_bar = 2 (the seeded field's kink at the
#: clamp stretched the nozzle edge by 2.8 % in step 1): start-up substeps (coilbench.mujoco.settings.
#: startup_substeps) and the held rod put back on its path after each step; H_bar = 121 (a lateral string
#: wave under the nozzle tension grew to 7.5-9.5 % edge strain by t = 1.25-2 s): the time step resolves the
#: string wave, dt <= dl / sqrt(g H) (settings.tension_wave_time).
KNOWN_GENERATOR_DEFECTS: dict[str, str] = {}
REDUCED = ("E = 30 MPa", "rho = 0.05 g/cm^3", "r0 = 0.7 mm", "E = 0.05 MPa", "H_bar = 2", "H_bar = 121",
           "eps = 0.001", "eps = 0.999", "kappa_n_bar = 0", "kappa_n_bar = 2", "dt = preset/100", "dt = 10 x preset",
           "dl = L_gb/2")


def _reduced_points():
    out = []
    for p in rod_belt_points("mujoco"):
        if not any(p.label.startswith(lab) for lab in REDUCED):
            continue
        dur = 0.1 if p.label == "dt = preset/100" else 0.4
        out.append(Point(p.group, p.label, p.scene, p.backend, {**p.overrides, "run.duration": dur}))
    return out


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    root = tmp_path_factory.mktemp("stab_mujoco")
    return [evaluate(p, root) for p in _reduced_points()]


def test_reduced_matrix_covers_the_axes():
    labels = " ".join(p.label for p in _reduced_points())
    for s in REDUCED:
        assert s in labels
    full = " ".join(p.label for p in rod_belt_points("mujoco"))
    for lab in KNOWN_GENERATOR_DEFECTS:
        assert lab in full and lab not in labels


def test_every_reduced_mujoco_point_is_stable_or_refused(outcomes):
    table = matrix_markdown(outcomes)
    bad = [o for o in outcomes if o.verdict not in ("stable", "refused")]
    assert not bad, table
    assert sum(o.verdict == "stable" for o in outcomes) >= 10, table


def test_stable_points_were_probed_during_the_run(outcomes):
    pat = re.compile(r"invariants hold \((\d+) probed frames: largest edge strain (\S+), fastest vertex (\S+) m/s, "
                     r"bound (\S+) m/s\)")
    for o in outcomes:
        if o.verdict == "stable":
            m = pat.fullmatch(o.detail)
            assert m, o.detail
            frames, strain, speed, bound = int(m[1]), float(m[2]), float(m[3]), float(m[4])
            assert frames >= 10 and 0 < strain < 0.0145 and 0 < speed < bound


def test_mujoco_timestep_above_the_release_time_is_refused(tmp_path):
    sc = load_scene("belt-meander")
    dt = 2 * sc["numerics.dl"] / sc["deploy.speed"]
    o = evaluate(Point("dt", "mujoco.timestep > dl/v", "belt-meander", "mujoco",
                       {"mujoco.timestep": dt, "run.duration": 0.4}), tmp_path)
    assert o.verdict == "refused"
    assert "mujoco.timestep: must be <=" in o.detail and f"got {dt!r}" in o.detail


# ------------------------------------------------------------------ the probe's checks can fail

def _probe_frames(probe, frames, dt):
    for k, x in frames:
        probe.rod(k, k * dt, x)


def _rod(n, dl):
    x = np.zeros((n, 3))
    x[:, 2] = dl * np.arange(n)
    return x


def test_probe_flags_a_stretched_edge_and_a_fast_vertex():
    sc = load_scene("belt-meander", {"run.duration": 1.0})
    dl, dt = sc["numerics.dl"], 1e-3
    probe = MotionProbe(dl, 1e-4, every=10)
    assert probe.wants(10) and probe.wants(11) and not probe.wants(12)
    x0 = _rod(20, dl)
    x1 = x0.copy()
    x1[10:, 2] += 0.03 * dl                      # one edge 3 % long
    ub = speed_bound(sc)
    x3 = x0 + [2.0 * ub * dt, 0.0, 0.0]          # the whole rod moved at twice the energy bound in one step
    _probe_frames(probe, [(10, x0), (11, x1), (20, x0), (21, x3)], dt)
    bad = mujoco_invariants(sc, {"metrics": {}}, probe)
    assert len(bad) == 2, bad
    assert bad[0].startswith("edge strain 0.03 > 1.45% at step 11")
    assert bad[1].startswith(f"vertex 0 moved at {2 * ub:.3g} m/s > the energy bound {ub:.3g} m/s at step 21")
    assert probe.kinetic[1] == pytest.approx(0.5 * 1e-4 * 20 * (2 * ub) ** 2, rel=1e-9)


def test_probe_passes_a_rod_moving_at_the_feed_speed_and_flags_nan():
    sc = load_scene("belt-meander", {"run.duration": 1.0})
    dl, dt, v = sc["numerics.dl"], 1e-3, sc["deploy.speed"]
    probe = MotionProbe(dl, 1e-4, every=10)
    x0 = _rod(20, dl)
    _probe_frames(probe, [(20, x0), (21, x0 - [0, 0, v * dt])], dt)
    assert mujoco_invariants(sc, {"metrics": {"max_strain": 1e-4}}, probe) == []
    assert probe.max_speed == pytest.approx(v, rel=1e-6)
    x2 = x0.copy()
    x2[5, 1] = np.nan
    _probe_frames(probe, [(30, x2)], dt)
    assert mujoco_invariants(sc, {"metrics": {}}, probe) == ["non-finite positions at step 30"]
    assert mujoco_invariants(sc, {"metrics": {}}, MotionProbe(dl, 1e-4)) == [
        "the run produced no probed frame (no invariant could be checked)"]


def test_speed_bound_closed_form():
    sc = load_scene("belt-meander", {"rod.kappa_n": 1.0 / load_scene("belt-meander").derived()["Lgb_m"]})
    g, H, lgb = 9.81, sc["deploy.height"], sc.derived()["Lgb_m"]
    expect = math.sqrt(2 * g * H) + math.sqrt(2 * g * lgb) * 3.0 + sc["deploy.speed"] + sc["belt.speed"]
    assert speed_bound(sc) == pytest.approx(expect, rel=1e-12)

"""tools/crossval_full.py's cable column: its spec is the writer's (MuJoCo 4's seed-0 coarse points, the meander
first), and the report pairs each cable run with the DER run of the same point, seed and dl through
coilbench.compare.compare and says which points have no cable run."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from coilbench.compare import BackendRun
from coilbench.scene import load_scene

_spec = importlib.util.spec_from_file_location(
    "crossval_full", Path(__file__).resolve().parents[1] / "tools" / "crossval_full.py")
XV = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(XV)


def test_cable_spec_is_mujoco_seed0_coarse_points_in_the_stated_order():
    cable = XV.cable_points()
    assert [name for name, _ in cable] == list(XV.CABLE_ORDER)
    assert cable[0][0] == "I meander"
    mujoco = {name: p for name, p in XV.preset_points("mujoco") if p["numerics.dl"] == 0.01 and p["run.seed"] == 0}
    assert set(mujoco) == set(XV.PRESETS)
    for name, p in cable:
        assert p == mujoco[name]      # same keys, durations (start-up cut follows H_bar) and dl
    on_disk = (XV.SWEEPS / "crossval-presets-cable.toml").read_text()
    assert on_disk == XV._spec_text("crossval-presets-cable", "mujoco-cable", on_disk.split('description = "')[1]
                                    .split('"')[0], {"mujoco.dl": 0.0, "numerics.dt": 0.01}, cable)
    assert 'backend = "mujoco-cable"' in on_disk
    exp = [k for k in XV._expected() if k[2] == "mujoco-cable"]
    assert sorted(k[1] for k in exp) == sorted(XV.CABLE_ORDER) and {(k[3], k[4]) for k in exp} == {(0.01, 0)}


def _rec(backend: str, metrics: dict, sc, contact_x: float = 0.03) -> dict:
    """A finished run: a rod hanging straight from the nozzle to the belt, then lying along x to contact_x + 0.3 m."""
    h, r0 = sc["deploy.height"], sc["rod.radius"]
    z = np.linspace(h, r0, 60)
    hang = np.column_stack([np.linspace(0.0, contact_x, 60), np.zeros(60), z])
    lying = np.column_stack([np.linspace(contact_x, contact_x + 0.3, 31)[1:], np.zeros(30), np.full(30, r0)])
    pos = np.vstack([lying[::-1], hang[::-1]])       # global node 0 is the tip, as in every backend
    summary = {"metrics": dict(metrics), "wall_time_s": 100.0, "sim_time_s": 150.9, "status": "ok"}
    run = BackendRun(backend=backend, status="ok", message="", summary=summary, positions=pos)
    d = sc.derived()
    return {"kind": "presets", "label": "I meander", "backend": backend, "status": "ok", "message": "",
            "dl": 0.01, "seed": 0, "H_bar": d["H_bar"], "eps": d["epsilon"], "run": run, "scene": sc,
            "steady": {"steady": True, "why": ""}, "contact_mean_m": contact_x, "wall_s": 100.0, "sim_s": 150.9}


METRICS = {"pattern": "meandering", "amplitude_bar": 1.16, "wavelength_bar": 9.33, "heel_twist_final_rad": 0.3}


def test_cable_row_passes_beside_a_matching_der_run_and_fails_with_a_reason_on_another_state():
    sc = load_scene("belt-meander", {"numerics.dl": 0.01})
    der = _rec("der", METRICS, sc)
    same = _rec("mujoco-cable", METRICS | {"amplitude_bar": 1.20}, sc)       # 3 % off: within 10 %
    recs = [der, same]
    pairs = XV.pair_comparisons(recs)
    assert [p["backend"] for p in pairs] == ["mujoco-cable"] and pairs[0]["der"] is der
    hdr, rows = XV.cable_rows(recs, pairs)
    cab = [r for r in rows if r[0] == "I meander" and r[1] == XV.BACKEND_NAMES["mujoco-cable"]]
    assert len(cab) == 1 and cab[0][hdr.index("A")] == pytest.approx(1.20)
    assert cab[0][-1].startswith("PASS")
    # every other point says it has no cable row
    none = [r[0] for r in rows if str(r[2]).startswith("no cable row")]
    assert none == [p for p in XV.CABLE_ORDER if p != "I meander"]

    other = _rec("mujoco-cable", METRICS | {"pattern": "straight + loops", "amplitude_bar": None,
                                            "loop_count": 3}, sc)
    recs = [der, other]
    pairs = XV.pair_comparisons(recs)
    hdr, rows = XV.cable_rows(recs, pairs)
    cab = next(r for r in rows if r[0] == "I meander" and r[1] == XV.BACKEND_NAMES["mujoco-cable"])
    assert cab[-1].startswith("FAIL") and "pattern (different selected state" in cab[-1]

    far = _rec("mujoco-cable", METRICS | {"wavelength_bar": 12.0}, sc)        # 29 % off
    pairs = XV.pair_comparisons([der, far])
    cab = next(r for r in XV.cable_rows([der, far], pairs)[1] if r[1] == XV.BACKEND_NAMES["mujoco-cable"])
    assert cab[-1].startswith("FAIL 1/") and "wavelength_bar" in cab[-1] and "cable" in cab[-1]

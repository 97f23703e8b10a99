"""Backend 'mujoco-cable' (MuJoCo 3.x composite cable + mujoco.elasticity.cable plugin).

Run only in the second environment (mujoco==3.17.0): ``.venv-cable/bin/python -m pytest -m cable``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.cable

import mujoco  # noqa: E402  (tests/conftest.py collects this file only with the matching MuJoCo major)

from coilbench.mujoco.settings import derive_settings  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402
from coilbench.schema import ConfigError  # noqa: E402

SMALL_BELT = {"deploy.height": 0.05, "run.duration": 2.0, "numerics.dl": 4e-3}


def _elastica_tip_sag(length, q, EI):
    from scipy.integrate import solve_bvp
    s = np.linspace(0.0, length, 201)
    sol = solve_bvp(lambda s, y: np.vstack([y[1], -(q / EI) * (length - s) * np.cos(y[0]), np.sin(y[0])]),
                    lambda a, b: np.array([a[0], b[1], a[2]]), s, np.zeros((3, s.size)), tol=1e-10, max_nodes=100000)
    assert sol.success
    return float(sol.sol(length)[2])


def test_backend_availability_follows_the_installed_version():
    from coilbench.backends import mujoco4, mujoco_cable
    assert mujoco_cable.available() is None
    assert "needs MuJoCo 4.x" in mujoco4.available() and "mujoco-cable" in mujoco4.available()


def test_cable_cantilever_converges_to_the_elastica():
    from coilbench.mujoco.cable import run_cable
    errs = []
    for dl in (16e-3, 8e-3):
        sc = load_scene("cantilever", {"rod.length": 0.16, "numerics.dl": dl, "numerics.dt": 1e-2,
                                       "run.duration": 20.0})
        r = run_cable(derive_settings(sc))
        assert r.status.value == "ok" and r.metrics["settled"]
        q = sc["rod.density"] * math.pi * sc["rod.radius"] ** 2 * 9.81
        EI = sc["rod.young"] * math.pi * sc["rod.radius"] ** 4 / 4
        errs.append(r.metrics["tip_deflection_m"] / _elastica_tip_sag(0.16, q, EI) - 1.0)
    assert abs(errs[-1]) < 0.04                         # measured -3.2 % at dl = L/20 (-1.5 % at L/40)
    order = math.log2(errs[0] / errs[1])
    assert 0.8 < order < 1.3, errs


@pytest.mark.parametrize("direction", ["x", "y"])
def test_lying_cable_is_carried_at_belt_speed_without_rolling(direction):
    from coilbench.mujoco.cable import CableRod, cable_lying_xml
    sc = load_scene("belt-meander", SMALL_BELT)
    xml, info = cable_lying_xml(derive_settings(sc), direction=direction, length=0.04)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    rod = CableRod(m, info["n_nodes"], info["dl"])
    mujoco.mj_step(m, d, int(0.3 / m.opt.timestep))
    x0, t0 = rod.positions_top_first(d).mean(0), d.time
    q0 = d.qpos[3:7].copy()
    mujoco.mj_step(m, d, int(0.5 / m.opt.timestep))
    v = (rod.positions_top_first(d).mean(0) - x0) / (d.time - t0)
    vb = sc["belt.speed"]
    assert abs(v[0] / vb - 1.0) < 2e-3 and abs(v[1]) < 2e-3 * vb, v
    # no rolling: the root body's orientation does not change
    assert np.max(np.abs(d.qpos[3:7] - q0)) < 1e-3


def test_cable_injector_feeds_v_t_within_one_segment():
    from coilbench.mujoco.cable import run_cable
    sc = load_scene("belt-meander", SMALL_BELT)
    r = run_cable(derive_settings(sc))
    assert r.status.value == "ok", r.message
    assert r.metrics["fed_length_error_max_m"] <= sc["numerics.dl"]
    assert r.metrics["nozzle_height_error_max_m"] <= 0.5 * sc["numerics.dl"] + sc["deploy.speed"] * r.metrics["timestep_s"]
    assert r.metrics["contact_x_m"] is not None and r.trace is not None and len(r.trace) >= 3
    assert np.all(np.isfinite(r.positions))


def test_cable_models_compile_and_natural_curvature_is_refused(tmp_path):
    from coilbench.backends import mujoco_cable
    for name, over in (("belt-meander", SMALL_BELT), ("cantilever", {})):
        p = mujoco_cable.save_model(load_scene(name, over), tmp_path / f"{name}.xml")
        assert mujoco.MjModel.from_xml_path(str(p)).nbody > 3
    with pytest.raises(ConfigError, match=r"rod\.kappa_n: must be 0 \[1/m\] for --backend mujoco-cable"):
        mujoco_cable.model_xml(load_scene("belt-static-curved"))


def test_cable_starts_from_the_ders_smooth_field_as_the_4x_generator():
    """The cable's free part starts on the same shape as the MuJoCo 4.x generator's (build.perturbed_free_rod:
    the DER's smooth seeded 3-mode lateral field in x and y, peak run.perturbation, edges kept at dl), set
    through its ball joints; the start pose carries no twist (parallel-transported joint frames). It used to
    be one tilted joint at the clamp, a straight rod with its tip 2 mm off the axis in y only."""
    from coilbench.mujoco.build import perturbed_free_rod
    from coilbench.mujoco.cable import CableRod, cable_model_xml, set_cable_start_pose
    from solvers.der.belt import smooth_lateral_field
    for seed in (0, 7):
        sc = load_scene("belt-meander", {**SMALL_BELT, "run.seed": seed})
        xml, info = cable_model_xml(derive_settings(sc))
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        rod = CableRod(m, info["n_nodes"], info["dl"])
        i0 = info["i_nozzle"]
        set_cable_start_pose(m, d, rod, info["start_points"], i0)
        x = rod.positions_top_first(d)
        free = x[i0:][::-1]                                    # tip (u = 0) to nozzle (u = 1)
        line = np.zeros_like(free)
        line[:, 2] = sc["deploy.height"] - info["dl"] * np.arange(len(free))[::-1]
        want = perturbed_free_rod(line, info["dl"], sc["run.perturbation"], seed)
        # the 4.x generator's start shape, to the round-off of the MJCF vertex list (9 significant digits of
        # z ~ 0.07 m: measured 1.7e-9 m, against a field of peak 2e-3 m)
        assert np.max(np.abs(free - want)) < 1e-8, seed
        f = smooth_lateral_field(len(free), sc["run.perturbation"], np.random.default_rng(seed))
        assert np.max(np.abs(free[:, :2] - f)) < 1e-8          # = the DER's field, x and y
        assert np.max(np.abs(free[:, :2])) == pytest.approx(sc["run.perturbation"], rel=1e-6)
        assert np.max(np.abs(x[: i0 + 1, :2])) < 1e-8          # held part on the nozzle axis
        assert np.max(np.abs(rod.joint_twist_top_first(d))) < 1e-12   # no twist in the start pose

"""Backend 'mujoco-cable' (MuJoCo 3.x composite cable + mujoco.elasticity.cable plugin).

Run only in the second environment (mujoco==3.17.0): ``.venv-cable/bin/python -m pytest -m cable``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.cable

import mujoco  # noqa: E402  (tests/conftest.py collects this file only with the matching MuJoCo major)

if int(mujoco.__version__.split(".")[0]) >= 4:      # the file named on the command line in the main environment
    pytest.skip(f"MuJoCo {mujoco.__version__}: the cable tests need MuJoCo 3.x (.venv-cable)", allow_module_level=True)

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


def test_the_cable_environment_runs_the_pinned_mujoco():
    """The second environment holds the MuJoCo that tools/quickstart.py pins for it (CABLE_MUJOCO, 3.17.x), the
    version every cable number in docs/results is reported from."""
    import ast
    from pathlib import Path
    src = (Path(__file__).resolve().parents[1] / "tools" / "quickstart.py").read_text()
    pin = next(n.value.value for n in ast.parse(src).body if isinstance(n, ast.Assign)
               and getattr(n.targets[0], "id", "") == "CABLE_MUJOCO")
    assert pin.startswith("mujoco==3.17.")
    assert mujoco.__version__ == pin.split("==", 1)[1]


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
    assert r.metrics["contact_distance_mean_m"] is not None and r.trace is not None and len(r.trace) >= 3
    assert np.all(np.isfinite(r.positions))


def test_cable_models_compile_curved_too(tmp_path):
    from coilbench.backends import mujoco_cable
    for name, over in (("belt-meander", SMALL_BELT), ("cantilever", {}), ("belt-static-curved", SMALL_BELT)):
        p = mujoco_cable.save_model(load_scene(name, over), tmp_path / f"{name}.xml")
        assert mujoco.MjModel.from_xml_path(str(p)).nbody > 3
    with pytest.raises(ConfigError, match=r"run\.damping: must be 0 \[1/s\] for --backend mujoco-cable"):
        mujoco_cable.model_xml(load_scene("belt-meander", {"run.damping": 1.0}))


def _sim(name="belt-meander", **over):
    from coilbench.mujoco.cable import CableBeltSim, cable_settings
    return CableBeltSim.build(cable_settings(derive_settings(load_scene(name, {**SMALL_BELT, **over}))))


def test_cable_starts_from_the_ders_smooth_field_as_the_4x_generator():
    """The cable's free part starts on the 4.x generator's start shape (build.perturbed_free_rod: the DER's smooth
    seeded 3-mode lateral field in x and y, peak run.perturbation, edges kept at dl), set through its ball joints
    with no twist (parallel-transported joint frames); the held part straight on the nozzle axis; also for a
    curved rest shape, whose joints then carry qpos = rest rotation^-1."""
    from coilbench.mujoco.build import perturbed_free_rod
    from solvers.der.belt import smooth_lateral_field
    for seed, name in ((0, "belt-meander"), (7, "belt-meander"), (0, "belt-static-curved")):
        sim = _sim(name, **{"run.seed": seed})
        x = sim.positions()
        free = x[: sim.i_low + 1]                                   # tip (u = 0) to nozzle (u = 1)
        line = np.zeros_like(free)
        line[:, 2] = sim.z_top0[: sim.i_low + 1]
        want = perturbed_free_rod(line, sim.dl, sim.settings.perturbation, seed)
        assert np.max(np.abs(free - want)) < 1e-8, (seed, name)   # round-off of the 9-digit vertex list
        f = smooth_lateral_field(len(free), sim.settings.perturbation, np.random.default_rng(seed))
        assert np.max(np.abs(free[:, :2] - f)) < 1e-8
        assert np.max(np.abs(x[sim.i_low:, :2])) < 1e-8            # held part on the nozzle axis
        assert np.max(np.abs(sim.idx.vertex_twist(sim.d))) < 1e-12  # no twist in the start pose


def test_curved_cable_rest_curvature_points_along_x_at_the_nozzle():
    """Every joint's rest rotation (the plugin's reference) is the arc's turning angle 2 asin(kappa dl / 2) about one
    body axis, which the straight-held reservoir turns to -y in the world: released below the nozzle, the rod
    bends towards +x (the DER's and the 4.x flexcomp's convention)."""
    from coilbench.mujoco.cable import _rotvec
    sim = _sim("belt-static-curved")
    s, idx = sim.settings, sim.idx
    rv = _rotvec(idx.rest_quat[idx.joints])
    turn = 2.0 * math.asin(0.5 * s.kappa_n * sim.dl)
    # (MuJoCo's composite rounds its vertex list: the rest angles scatter by 2e-5 of themselves, with 9 or 15
    # digits in the MJCF alike, measured)
    assert np.allclose(np.linalg.norm(rv, axis=1), turn, rtol=1e-4)
    R = sim.d.xmat[idx.body[sim.i_low - sim.lo]].reshape(3, 3)      # the clamped edge's body
    axis = R @ (rv[0] / np.linalg.norm(rv[0]))
    assert np.allclose(axis, [0.0, -1.0, 0.0], atol=1e-9)
    assert np.allclose(R[:, 0], [0.0, 0.0, -1.0], atol=1e-9)          # the held edge points down
    # turning the downward edge about -y by +turn tilts the next edge towards +x
    assert np.cross(axis, R[:, 0]) @ [1.0, 0.0, 0.0] > 0.99


def _circle_fit(x):
    """Least-squares circle through planar points (n, 2): (centre, radius)."""
    A = np.column_stack([2 * x, np.ones(len(x))])
    c, *_ = np.linalg.lstsq(A, np.sum(x ** 2, axis=1), rcond=None)
    return c[:2], math.sqrt(c[2] + c[0] ** 2 + c[1] ** 2)


def test_free_curved_cable_relaxes_to_its_ring_radius():
    """A free cable curved at rest (kappa_n = 20.9 /m, the belt-static-curved rod, 3/4 of a ring at dl = 5 mm),
    released straight in zero gravity, relaxes to a planar arc of radius 1/kappa_n: its vertices lie on a circle
    of that radius (a polygon with turning angle 2 asin(kappa dl / 2) has its vertices on it exactly), within
    0.2 % (measured 0.01 %)."""
    from coilbench.mujoco.cable import CableRod, _quat_conj, cable_rest_points, cable_rod_xml, cable_timestep
    kappa, dl = 20.9, 5e-3
    sc = load_scene("cantilever", {"rod.kappa_n": kappa, "numerics.dl": dl, "run.gravity": 0.0})
    s = derive_settings(sc)
    n = int(round(0.75 * 2 * math.pi / kappa / dl)) + 1
    rest = cable_rest_points(n, dl, kappa, 0.0)
    kb = s.bending_stiffness / dl
    L = (n - 1) * dl
    w1 = 22.37 * math.sqrt(s.bending_stiffness / (s.density * math.pi * s.radius ** 2)) / L ** 2   # free-free
    m = mujoco.MjModel.from_xml_string(cable_rod_xml(s, rest, clamped=False, damping=2.0 * kb / w1))
    d = mujoco.MjData(m)
    rod = CableRod(m, n, dl)
    for j, a in enumerate(rod.qadr):                 # straight start: every joint undoes its rest rotation
        b = m.jnt_bodyid[rod.jnt[j]]
        d.qpos[a:a + 4] = _quat_conj(np.array(m.body_quat[b]))
    x0 = rod.positions_top_first(d)
    assert np.max(np.abs(x0[:, 0] - x0[0, 0])) < 1e-9               # straight at t = 0
    mujoco.mj_step(m, d, int(round(8 * 2 * math.pi / w1 / cable_timestep(s))))
    # relaxed: the ball joints are still (the free root keeps a small rigid drift, 3e-4 m/s measured, which the
    # joint damping does not act on)
    assert np.max(np.abs(d.qvel[6:])) < 1e-6
    x = rod.positions_top_first(d)
    assert np.ptp(x[:, 1]) < 1e-9                                   # planar (the x-z plane)
    _, R = _circle_fit(x[:, [0, 2]])
    assert abs(R * kappa - 1.0) < 2e-3, R * kappa


def test_clamped_curved_cable_in_zero_gravity_stays_at_rest():
    """A cantilever built on its curved rest shape (the composite's vertex list, kappa_n = 20.9 /m) carries no
    moment there: in zero gravity it does not move (no vertex by more than 1e-9 m over 1 s)."""
    from coilbench.mujoco.cable import CableRod, cable_rest_points, cable_rod_xml
    kappa, dl = 20.9, 5e-3
    s = derive_settings(load_scene("cantilever", {"rod.kappa_n": kappa, "numerics.dl": dl, "run.gravity": 0.0}))
    rest = cable_rest_points(31, dl, kappa, 0.0)
    m = mujoco.MjModel.from_xml_string(cable_rod_xml(s, rest, clamped=True, damping=0.0))
    d = mujoco.MjData(m)
    rod = CableRod(m, 31, dl)
    x0 = rod.positions_top_first(d)
    assert np.max(np.abs(x0 - rest)) < 1e-8
    mujoco.mj_step(m, d, int(round(1.0 / m.opt.timestep)))
    assert np.max(np.abs(rod.positions_top_first(d) - x0)) < 1e-9


def test_a_cable_rebuild_that_removes_nothing_continues_the_run():
    """Rebuilt on the same window (state copied: joint rotations, velocities, warm start, clamp weld), the run
    continues as the unrebuilt twin within 1e-9 m after 200 more steps. With the Newton solver, whose quadratic
    convergence leaves round-off at round-off (with CG, the cable's default, the twins part by round-off at the
    first step, 2e-17 m, which its linear convergence to the tolerance grows to 1.4e-6 m in 200 steps, measured)."""
    over = {"mujoco.deposited": "remove", "mujoco.solver": "Newton"}
    a, b = _sim(**over), _sim(**over)
    for _ in range(600):
        a.step()
        b.step()
    b.rebuild(lo=b.lo, hi=b.lo + b.idx.n_nodes)
    for _ in range(200):
        a.step()
        b.step()
    assert np.max(np.abs(a.positions() - b.positions())) < 1e-9


def test_cable_removal_of_the_deposited_rod_keeps_the_heel():
    """belt-meander's rod at H = 6 cm, dl = 5 mm, 6 s, keep_behind ~ L_gb: with the deposited rod removed (the
    model a window of keep_behind behind the contact point, the sink welded to the belt) the heel and the contact
    point follow the run that keeps the whole rod: the suspended rod within 0.05 L_gb RMS at the end (measured
    2.9e-3 L_gb with CG, 1.8e-3 with Newton), the mean contact distance within 2 % (measured 0.1 %, 0.08 %); the
    model holds fewer vertices than the whole rod; its edges stay dl long and the trace keeps its removed part."""
    from coilbench.mujoco.cable import CableBeltSim, cable_settings
    from coilbench.mujoco.run import BeltRun
    res = {}
    for dep in ("keep", "remove"):
        sc = load_scene("belt-meander", {"deploy.height": 0.06, "numerics.dl": 5e-3, "run.duration": 6.0,
                                         "mujoco.deposited": dep, "mujoco.keep_behind": 0.034})
        run = BeltRun(cable_settings(derive_settings(sc)), sim_class=CableBeltSim)
        run.advance()
        res[dep] = (run.result(), run.sim)
    (rk, sk), (rr, sr) = res["keep"], res["remove"]
    assert rk.status.value == "ok" and rr.status.value == "ok", (rk.message, rr.message)
    assert sr.n_removed > 0 and sr.rebuilds > 0 and rr.metrics["model_nodes_max"] < rk.metrics["n_nodes"]
    lgb = sc.derived()["Lgb_m"]
    hk, hr = sk.heel(), sr.heel()
    n = min(len(hk), len(hr))
    rms = float(np.sqrt(np.mean(np.sum((hk[-n:] - hr[-n:]) ** 2, axis=1)))) / lgb
    ck, cr = rk.metrics["contact_distance_mean_m"], rr.metrics["contact_distance_mean_m"]
    print(f"heel RMS {rms:.3g} L_gb, contact distance keep {ck:.4g} m, remove {cr:.4g} m, removed {sr.n_removed}")
    assert rms < 0.05, rms
    assert abs(cr / ck - 1.0) < 0.02, (ck, cr)
    le = np.linalg.norm(np.diff(rr.positions, axis=0), axis=1)
    # the model's rod: rigid edges, up to the composite's rounding of its vertex list (measured 2e-6)
    assert np.max(np.abs(le[sr.lo:] / sr.dl - 1.0)) < 1e-5
    # the removed rod keeps its shape within 1 % (measured 0.29 % with CG, 0.34 % with Newton: removed at
    # different rebuilds, 11 (13) of its 16 vertices still slipping over the belt when they left, and carried at vb
    # from then on)
    assert np.max(np.abs(le[: sr.lo] / sr.dl - 1.0)) < 1e-2
    assert len(rr.trace) > sr.n_removed


def test_belt_contact_runs_at_the_rods_solref_and_solimp():
    """The belt geom carries the rod's contact solref (2 dt, 1) and solimp (CABLE_CONTACT_SOLIMP), so MuJoCo's
    average of the two geoms' is the rod's (the belt's MuJoCo default solref, 0.02 1, would make it
    tc = (2 dt + 0.02) / 2): every belt contact of a cable lying on a still belt has them, and the rod sinks
    0.2-0.3 of g tc^2 (1 - d0) / d0 of those settings (measured 0.25-0.26 of it at three contact settings, the
    capsule chain's geometry: 9.4 micron at dl 10 mm; the averaged contact sank 24 micron, 0.65 of it)."""
    from coilbench.mujoco.cable import CABLE_CONTACT_SOLIMP, CableRod, cable_lying_xml
    s = derive_settings(load_scene("belt-meander", {"numerics.dl": 0.01, "mujoco.dl": 0.01, "belt.speed": 0.0}))
    xml, info = cable_lying_xml(s, direction="x", length=0.06)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    rod = CableRod(m, info["n_nodes"], info["dl"])
    mujoco.mj_step(m, d, int(round(1.0 / m.opt.timestep)))
    tc = 2.0 * m.opt.timestep
    imp = [float(v) for v in CABLE_CONTACT_SOLIMP.split()]
    assert d.ncon > 0
    assert np.allclose(d.contact.solref[: d.ncon], [tc, 1.0], rtol=1e-6)
    assert np.allclose(d.contact.solimp[: d.ncon, :3], imp, rtol=1e-6)
    sink = s.radius - float(np.mean(rod.positions_top_first(d)[:, 2]))
    scale = s.gravity * tc ** 2 * (1.0 - imp[0]) / imp[0]
    assert 0.2 < sink / scale < 0.3, (sink, scale)


def test_a_set_contact_time_constant_is_the_cable_contacts():
    """mujoco.contact_timeconst set by the user is the solref time constant of every belt contact of a lying cable
    (rod and belt geom alike); left at 0 it is 2 * the cable's step; below 2 * the cable's step it is refused
    before any work, naming the parameter."""
    from coilbench.backends import mujoco_cable
    from coilbench.mujoco.cable import cable_lying_xml, cable_settings
    for tc in (0.0, 0.012):
        s = derive_settings(load_scene("belt-meander", {"numerics.dl": 0.01, "mujoco.dl": 0.01, "belt.speed": 0.0,
                                                        "mujoco.contact_timeconst": tc}))
        xml, _ = cable_lying_xml(s, direction="x", length=0.06)
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, 50)
        want = tc or 2.0 * m.opt.timestep
        assert d.ncon > 0
        assert np.allclose(d.contact.solref[: d.ncon], [want, 1.0], rtol=1e-6), (tc, d.contact.solref[: d.ncon])
        assert cable_settings(s).contact_timeconst == pytest.approx(want, rel=1e-6)
    dt = cable_settings(derive_settings(load_scene("belt-meander", SMALL_BELT))).timestep
    with pytest.raises(ConfigError, match=r"mujoco\.contact_timeconst: must be 0 .* \[s\] for --backend "
                                          r"mujoco-cable .*got 0\.0001"):
        mujoco_cable.check(load_scene("belt-meander", {**SMALL_BELT, "mujoco.contact_timeconst": 1e-4}))
    assert 2.0 * dt > 1e-4


def test_the_cable_runs_cg_unless_told_otherwise():
    """mujoco.solver 'auto' (the default) gives the cable MuJoCo's CG solver (CABLE_SOLVER); a named solver is
    the model's."""
    from coilbench.backends import mujoco_cable
    for over, want in (({}, "CG"), ({"mujoco.solver": "Newton"}, "Newton"), ({"mujoco.solver": "CG"}, "CG")):
        m = mujoco.MjModel.from_xml_string(mujoco_cable.model_xml(load_scene("belt-meander", {**SMALL_BELT, **over})))
        assert m.opt.solver == getattr(mujoco.mjtSolver, f"mjSOL_{want.upper()}"), over

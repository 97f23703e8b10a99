"""MuJoCo 4.x backend 'mujoco': belt, injector, natural curvature, generated models, bad settings."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import mujoco  # noqa: E402  (tests/conftest.py collects this file only with the matching MuJoCo major)

from coilbench.mujoco.belt import BeltSim  # noqa: E402
from coilbench.mujoco.build import MODELS_DIR, arc_points, free_rod_xml, lying_rod_xml, model_xml  # noqa: E402
from coilbench.mujoco.rod import RodIndex, curvature_vectors  # noqa: E402
from coilbench.mujoco.settings import derive_settings  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402
from coilbench.schema import ConfigError  # noqa: E402

# the tests pin the resolution they were written for, independent of the preset's
BASE = {"numerics.dl": 2.5e-3}
# a small belt scene: H = 5 cm, dl = 2.5 mm
SMALL = {**BASE, "deploy.height": 0.05, "run.duration": 2.0}


def belt(**over):
    """The belt-meander preset at dl = 2.5 mm with dotted-key overrides (keys use '__' for '.')."""
    return load_scene("belt-meander", {**BASE, **{k.replace("__", "."): v for k, v in over.items()}})


def _carried_velocity(scene, direction):
    """Mean velocity (3,) [m/s] of a rod lying on the belt, and its largest spin rate times r0 [m/s]."""
    m = mujoco.MjModel.from_xml_string(lying_rod_xml(derive_settings(scene), direction=direction, length=0.05))
    d = mujoco.MjData(m)
    idx = RodIndex(m)
    mujoco.mj_step(m, d, int(0.5 / m.opt.timestep))       # settle onto the belt
    x0, th0, t0 = idx.positions(d).mean(0), idx.twist(d).copy(), d.time
    mujoco.mj_step(m, d, int(1.0 / m.opt.timestep))
    dt = d.time - t0
    v = (idx.positions(d).mean(0) - x0) / dt
    spin = np.max(np.abs(idx.twist(d) - th0)) / dt
    return v, spin * scene["rod.radius"]


@pytest.mark.parametrize("direction", ["x", "y"])
def test_lying_rod_is_carried_at_belt_speed_without_rolling(direction):
    sc = belt()
    vb = sc["belt.speed"]
    v, spin_speed = _carried_velocity(sc, direction)
    # carried at vb (0.1 %), no lateral drift, no rolling (surface speed from spin < 0.1 % of vb)
    assert abs(v[0] / vb - 1.0) < 1e-3, v
    assert abs(v[1]) < 1e-3 * vb and abs(v[2]) < 1e-3 * vb, v
    assert spin_speed < 1e-3 * vb, spin_speed


def _rolling_rod(scene, *, condim: int | None = None):
    """A rod lying across the belt (:func:`lying_rod_xml`, direction 'y'): (model, data, RodIndex); ``condim`` set on
    both the belt geom and the rod's contact (MuJoCo uses the larger of the two)."""
    xml = lying_rod_xml(derive_settings(scene), direction="y", length=0.05)
    if condim is not None:
        root = ET.fromstring(xml)
        for el in (root.find("worldbody/geom[@name='belt']"), root.find("worldbody/flexcomp/contact")):
            el.set("condim", str(condim))
        xml = ET.tostring(root, encoding="unicode")
    m = mujoco.MjModel.from_xml_string(xml)
    return m, mujoco.MjData(m), RodIndex(m)


def test_without_rolling_friction_the_rod_rolls_on_the_belt():
    """Control: with sliding friction only (condim 3: no rolling or torsional constraint) a rod lying across the belt,
    set going by the belt's sliding friction, keeps rolling without slipping: it lags the belt by its surface
    speed omega r0 (measured 0.94 vb and 0.06 vb; the split is the ratio of the rod's mass and spin inertia)."""
    sc = belt()
    vb = sc["belt.speed"]
    m, d, idx = _rolling_rod(sc, condim=3)
    mujoco.mj_step(m, d, int(0.5 / m.opt.timestep))
    x0, th0, t0 = idx.positions(d).mean(0), idx.twist(d).copy(), d.time
    mujoco.mj_step(m, d, int(1.0 / m.opt.timestep))
    v = (idx.positions(d).mean(0)[0] - x0[0]) / (d.time - t0)
    spin = np.mean(np.abs(idx.twist(d) - th0)) / (d.time - t0) * sc["rod.radius"]
    assert v < 0.99 * vb and spin > 0.01 * vb, (v / vb, spin / vb)
    assert abs(v + spin - vb) < 1e-3 * vb, (v / vb, spin / vb)           # the contact line moves with the belt


def test_rolling_friction_stops_the_rolling_on_the_coulomb_time():
    """With rolling friction mu_r (condim 6) the rolling mode u = vb - v_c = omega r0 (no slip) is decelerated by the
    torque mu_r m g: (I + m r0^2) du/dt = -mu_r m g r0, from u0 = vb / (1 + I / (m r0^2)) (the belt's start); so it
    stops at t_stop = vb r0 / (mu_r g), whatever the spin inertia I. Coulomb's law: linear in time, u(t_stop / 2) =
    u0 / 2 (measured 0.54 u0 at mu_r = 2e-5 m, t_stop = 0.16 s; the start takes 9 ms and the regularised cone rounds
    the stop), and stopped by 2 t_stop. mu_r = 2e-5 m is just above MuJoCo's smallest friction coefficient 1e-5
    (mjMINMU; a smaller value is raised to it). A contact softer than the settings' (the belt geom's solref/solimp
    left at MuJoCo's defaults, averaged with the rod's) creeps instead: u(t_stop / 2) = 0.95 u0, 0.71 u0 at 2 t_stop."""
    mu_r = 2e-5
    sc = belt(mujoco__rolling_friction=mu_r)
    vb, r0 = sc["belt.speed"], sc["rod.radius"]
    t_stop = vb * r0 / (mu_r * sc["run.gravity"])
    m, d, idx = _rolling_rod(sc)
    td = idx.twist_dadr[idx.twist_dadr >= 0]
    ts, us = [], []
    while d.time < 2.0 * t_stop:
        mujoco.mj_step(m, d)
        ts.append(d.time)
        us.append(abs(np.mean(d.qvel[td])) * r0)
    ts, us = np.array(ts), np.array(us)
    u0 = us.max()
    assert u0 > 0.01 * vb, u0 / vb                                          # it was set rolling
    assert abs(np.interp(0.5 * t_stop, ts, us) / u0 - 0.5) < 0.1, np.interp(0.5 * t_stop, ts, us) / u0
    assert us[-1] < 0.01 * u0, us[-1] / u0


def test_fed_length_matches_v_t_within_one_segment_and_nozzle_error():
    sc = load_scene("belt-meander", SMALL)
    sim = BeltSim.build(derive_settings(sc))
    dl, v, H = sim.dl, sc["deploy.speed"], sc["deploy.height"]
    L0 = sim.layout.i_nozzle * dl
    weight = sc["rod.density"] * math.pi * sc["rod.radius"] ** 2 * sc["run.gravity"] * H
    clamp, force = [], []
    for _ in range(int(round(sc["run.duration"] / sim.m.opt.timestep))):
        sim.step()
        fed = sim.fed_length() - L0
        assert abs(fed - v * sim.t) <= dl, (sim.t, fed, v * sim.t)
        clamp.append(sim.clamp_height() - H)
        # the held part is clamped: the lowest held vertex sits where the feeder puts it, to within the
        # compliance of its constraints under the force F they carry. They have the edges' stiffness, derived so
        # that the suspended rod's weight W stretches an edge by max_stretch dl: an offset of at most
        # max_stretch dl |F| / W (x2 for the transient when the window moves up). F is W while the rod hangs
        # and a compression once its tip is stuck on the belt and fed into it: 49 W at most, 35 ms after the
        # touchdown (the column's dynamic buckling), 24 W at 0.18 s; measured offsets 0.16 micron per W hanging
        # and 7.4 micron at 49 W (the constraint's impedance 0.99 makes it stiffer than derived).
        xh = sim.positions()[sim.i_low]
        f = np.linalg.norm(sim.clamp_force())
        force.append((sim.t, f / weight))
        tol = 2.0 * sc["mujoco.max_stretch"] * dl * max(1.0, f / weight)
        assert abs(xh[2] - sim.clamp_height()) < tol and np.hypot(xh[0], xh[1]) < tol, (sim.t, f / weight)
    force = np.array(force)
    hanging = force[(force[:, 0] > 0.08) & (force[:, 0] < 0.12), 1]     # start-up decayed, the tip lands at 0.15 s
    assert np.all(np.abs(hanging - 1.0) < 0.1), hanging    # the clamp carries the hanging rod's weight
    # measured arclength of the free part = released edges (stretch under max_stretch)
    x = sim.positions()
    arc = np.sum(np.linalg.norm(np.diff(x[: sim.i_low + 1], axis=0), axis=1))
    assert abs(arc / (sim.i_low * dl) - 1.0) < sc["mujoco.max_stretch"]
    # nozzle-height discretisation: a sawtooth in (-dl/2, dl/2]
    clamp = np.array(clamp)
    assert clamp.max() <= 0.5 * dl + 1e-12 and clamp.min() > -0.5 * dl - 1e-12
    assert clamp.max() - clamp.min() > 0.9 * dl          # it does sweep the whole segment
    assert sim.max_strain() < sc["mujoco.max_stretch"]


def _free_rod_started_straight(rest, n, dl, *, damping):
    """A free MuJoCo rod (the belt presets' material) with rest shape ``rest`` (n, 3) [m], posed straight along z:
    (model, data, RodIndex)."""
    m = mujoco.MjModel.from_xml_string(free_rod_xml(rest, radius=1.6e-3, density=1180.0, young=1.3e6,
                                                    poisson=0.5, timestep=2e-3, damping=damping))
    d = mujoco.MjData(m)
    idx = RodIndex(m)
    straight = np.zeros((n, 3))
    straight[:, 2] = dl * np.arange(n)
    idx.set_start_pose(d, straight)
    return m, d, idx


def test_free_curved_rod_relaxes_to_rest_curvature():
    kappa, dl, n = 20.0, 2.5e-3, 30
    rest = arc_points(n, dl, kappa)
    m, d, idx = _free_rod_started_straight(rest, n, dl, damping=0.01)
    mujoco.mj_forward(m, d)
    assert np.max(np.linalg.norm(curvature_vectors(idx.positions(d)), axis=1)) < 1e-6   # starts straight
    mujoco.mj_step(m, d, 2000)
    kv = curvature_vectors(idx.positions(d))
    # DER discrete curvature of the rest arc (chord dl, turning 2 asin(kappa dl/2)): kappa / sqrt(1 - (kappa dl/2)^2)
    k_rest = kappa / math.sqrt(1.0 - (0.5 * kappa * dl) ** 2)
    assert np.allclose(np.linalg.norm(kv, axis=1), k_rest, rtol=1e-3)
    assert np.max(np.abs(kv[:, 1])) < 1e-6 * kappa          # stays in its plane
    assert np.max(np.abs(idx.twist(d))) < 1e-6


def test_natural_curvature_points_along_belt_velocity_at_the_nozzle():
    """Fed with no gravity, the rod curls with its rest curvature vector along +x just below the nozzle
    (the DER's convention: kappa_n along the belt velocity)."""
    kappa = 20.0
    # no symmetry-breaking field: its lateral bending would add to the curvature being measured
    sc = belt(run__duration=1.0, run__gravity=0.0, rod__kappa_n=kappa, deploy__height=0.1, run__perturbation=0.0)
    sim = BeltSim.build(derive_settings(sc))
    sim.m.flex_damping[:] = 0.02
    for _ in range(int(round(1.0 / sim.m.opt.timestep))):
        sim.step()
    x = sim.positions()
    kv = curvature_vectors(x[: sim.i_low + 1])      # vertex j+1 -> kv[j]
    below = kv[-6:]
    assert np.all(below[:, 0] > 0.5 * kappa), below
    assert np.max(np.abs(below[:, 1])) < 1e-3 * kappa
    assert x[sim.i_low - 5, 0] > 0.0                 # the rod bends towards +x
    # the tip, released first, has relaxed to the rest curvature
    k_rest = kappa / math.sqrt(1.0 - (0.5 * kappa * sim.dl) ** 2)
    assert np.allclose(np.linalg.norm(kv[:5], axis=1), k_rest, rtol=1e-2)


@pytest.mark.parametrize("name", ["belt", "cantilever"])
def test_templates_load_on_their_own(name):
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / f"{name}.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 20)
    assert np.all(np.isfinite(d.qpos))


@pytest.mark.parametrize("preset", ["belt-meander", "belt-static-curved", "cantilever"])
def test_generated_models_compile_with_the_scene_parameters(preset):
    sc = load_scene(preset)
    xml, layout = model_xml(derive_settings(sc))
    m = mujoco.MjModel.from_xml_string(xml)
    idx = RodIndex(m)
    assert idx.n_nodes == layout.n_nodes
    r0, rho, dl = sc["rod.radius"], sc["rod.density"], layout.dl
    free = idx.vert_qadr[:, 0] >= 0                       # (pinned vertices belong to the world body)
    assert np.allclose(m.body_mass[idx.body[free]], rho * math.pi * r0 ** 2 * dl, rtol=1e-9)
    assert m.opt.timestep > 0 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_DISCRETE
    if sc.kind == "belt":
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "belt")
        assert m.geom_surfacevel[gid][0] == pytest.approx(sc["belt.speed"])


@pytest.mark.parametrize("preset", ["belt-meander", "belt-static-curved"])
def test_mujoco_runs_the_presets_at_mujoco_dl_not_the_ders_dl(preset):
    # the belt presets give the DER numerics.dl = 10 mm and MuJoCo mujoco.dl = 5 mm (tests/test_scene_resolution.py)
    sc = load_scene(preset)
    assert sc["mujoco.dl"] < sc["numerics.dl"]
    _, layout = model_xml(derive_settings(sc))
    assert layout.dl == pytest.approx(sc["mujoco.dl"], rel=1e-12)
    _, same = model_xml(derive_settings(load_scene(preset, {"numerics.dl": sc["mujoco.dl"]})))
    assert same.n_nodes == layout.n_nodes
    from coilbench.backends import mujoco4
    r = mujoco4.run(load_scene(preset, {"deploy.height": 0.05, "run.duration": 0.05}), None)
    assert r.metrics["dl_m"] == sc["mujoco.dl"]


def test_save_model_round_trips(tmp_path):
    from coilbench.backends import mujoco4
    sc = load_scene("belt-meander", SMALL)
    p = mujoco4.save_model(sc, tmp_path / "m.xml")
    m = mujoco.MjModel.from_xml_path(str(p))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, i) or "" for i in range(m.neq)]
    K = sc["mujoco.held_constrained"]
    assert sum(n.startswith("hold_") for n in names) == K            # vertices tied to the feeder
    assert sum(n.startswith("twist_hold_") for n in names) == K + 1   # clamped edge frames


def test_derived_settings_follow_the_physics():
    a = derive_settings(belt())
    b = derive_settings(belt(numerics__dl=1.25e-3))
    assert b.edge_stiffness == pytest.approx(4 * a.edge_stiffness)        # k ~ 1/dl^2
    c = derive_settings(belt(deploy__height=1.0))
    assert c.edge_stiffness == pytest.approx(2 * a.edge_stiffness)        # k ~ H
    assert a.contact_timeconst == pytest.approx(2 * a.timestep)
    lgb = load_scene("belt-meander").derived()["Lgb_m"]
    # 20 steps per T_gb, and the string-wave crossing time of one edge under the nozzle tension
    assert a.timestep == pytest.approx(min(1e-2, math.sqrt(lgb / 9.81) / 20, 2.5e-3 / math.sqrt(9.81 * 0.5)))
    assert a.timestep < math.sqrt(lgb / 9.81) / 20     # the wave bound is the active one here
    assert a.rolling_friction == pytest.approx(0.5 * 1.6e-3)


@pytest.mark.parametrize("key,value,match", [
    ("mujoco.timestep", -1e-3, r"mujoco\.timestep: must be a finite number in \[0, 1\] \[s\], got -0\.001"),
    ("mujoco.solver", "PGS", r"mujoco\.solver: must be one of 'auto', 'Newton', 'CG' \[-\], got 'PGS'"),
    ("mujoco.held_constrained", 1, r"mujoco\.held_constrained: must be an integer in \[2, 1000\] \[-\], got 1"),
    ("mujoco.timestep", 0.5, r"mujoco\.timestep: must be <= numerics\.dl / deploy\.speed = 0\.1087 \[s\]"),
    ("mujoco.keep_behind", 0.02, r"mujoco\.keep_behind: must be 0 \(derive\) or >= L_gb = 0\.033 \[m\], got 0\.02"),
    ("mujoco.deposited", "drop", r"mujoco\.deposited: must be one of 'remove', 'keep' \[-\], got 'drop'"),
])
def test_bad_mujoco_settings_are_refused(key, value, match):
    with pytest.raises(ConfigError, match=match):
        load_scene("belt-meander", {**BASE, key: value})


def test_unsupported_scene_kind_is_refused_before_work():
    from coilbench.backends import check_backend
    with pytest.raises(ConfigError, match="cannot run a scene of kind 'whip'"):
        check_backend("mujoco-cable", "whip")


def test_cable_backend_is_refused_with_mujoco4_naming_the_fix():
    from coilbench.backends import load_backend
    with pytest.raises(ConfigError, match=r"mujoco-cable is not available here: backend 'mujoco-cable' needs "
                                          r"MuJoCo 3\.x .* use --backend mujoco"):
        load_backend("mujoco-cable", "belt")


# the deposited rod leaves the model: a small belt scene that deposits several windows' worth in a short run
DEPOSIT = {**BASE, "deploy.height": 0.05, "run.duration": 8.0, "mujoco.keep_behind": 0.034}


def test_a_rebuild_that_removes_nothing_continues_the_run():
    """The state transfer is complete (positions, velocities, twist, d.plastic's reference frames and twists, warm
    start, nozzle targets): a run rebuilt three times on the same window follows the unrebuilt one to round-off
    over 2 s. Rebuilt on a shorter reservoir (other constraint rows), it follows within the constraint solver's
    tolerance (1e-10 m at once, measured, where a 1e-13 m perturbation decays; 1.2e-8 m after 2 s at the sliding
    tip), and the reservoir edges a model adds enter with fresh reference frames."""
    sc = load_scene("belt-meander", {**DEPOSIT, "mujoco.deposited": "keep", "run.duration": 10.0})   # (2 s run)
    a, b, c = (BeltSim.build(derive_settings(sc)) for _ in range(3))
    b.remove = c.remove = True
    for k in range(int(round(2.0 / a.settings.timestep))):
        if k in (100, 101, 400):
            b.rebuild(lo=b.lo, hi=b.lo + b.idx.n_nodes)
            c.rebuild(lo=c.lo)
        for sim in (a, b, c):
            sim.step()
    assert b.rebuilds == c.rebuilds == 3 and b.lo == c.lo == 0 and c.idx.n_nodes < a.idx.n_nodes
    assert np.max(np.abs(b.positions() - a.positions())) < 1e-12
    assert np.max(np.abs(b.twist() - a.twist())) < 1e-10
    assert np.max(np.abs(b.idx.vertex_twist(b.d) - a.idx.vertex_twist(a.d))) < 1e-10
    assert np.max(np.abs(c.positions() - a.positions())) < 1e-4 * a.dl      # measured 1.2e-8 m = 5e-6 dl


def test_deposited_rod_leaves_the_model_and_stays_in_the_trace():
    """mujoco.deposited = 'remove': the model's size stays bounded while the rod is laid down (the whole rod has
    twice as many vertices by the end), every rebuild leaves the trace where it was (the removed vertices are
    carried exactly at vb, the kept ones copied), and the sink holds the cut edge at its length."""
    sc = load_scene("belt-meander", DEPOSIT)
    from coilbench.mujoco.belt import REBUILD_EDGES, RESERVOIR_MARGIN
    sim = BeltSim.build(derive_settings(sc))
    s = sim.settings
    sizes, cut_strain, jumps, frozen_drift, suspended = [], 0.0, [], 0.0, 0
    prev = None
    for _ in range(int(round(sc["run.duration"] / s.timestep))):
        n_before, lo_before = sim.rebuilds, sim.lo
        tr_before = sim.trace()
        suspended = max(suspended, sim.i_low - max(sim.contact_index(), 0))
        sim.step()
        sizes.append(sim.idx.n_nodes)
        if sim.rebuilds > n_before:                  # a rebuild happened at the start of this step
            tr = sim.trace()
            jumps.append(float(np.max(np.linalg.norm(tr[:lo_before] - tr_before[:lo_before], axis=1)))
                         if lo_before else 0.0)
        if sim.lo:
            x = sim.positions()
            cut_strain = max(cut_strain, abs(np.linalg.norm(x[sim.lo] - x[sim.lo - 1]) / sim.dl - 1.0))
            tr = sim.trace()
            if prev is not None and len(prev):
                frozen_drift = max(frozen_drift, float(np.max(np.abs(tr[: len(prev)] - prev))))
            prev = tr[: sim.lo].copy()
    # the window: the suspended rod, keep_behind behind it, the nozzle's equalities, the reservoir until the
    # next rebuild and its margin
    bound = suspended + sim.keep_behind + s.held_constrained + REBUILD_EDGES + RESERVOIR_MARGIN + 2
    assert sim.lo >= 2 * REBUILD_EDGES and sim.rebuilds >= 4, (sim.lo, sim.rebuilds)
    assert max(sizes) <= bound < sim.n_total, (max(sizes), bound, sim.n_total)
    assert max(sizes[len(sizes) // 2:]) <= max(sizes[: len(sizes) // 2])      # no growth over the run
    assert frozen_drift < 1e-12                      # removed vertices carried exactly at vb
    assert jumps and max(jumps) < 1e-9, jumps       # a rebuild does not move the trace
    assert cut_strain < 2 * sc["mujoco.max_stretch"], cut_strain
    # the removed rod is in the trace and the outputs
    x, tr = sim.positions(), sim.trace()
    assert len(x) == sim.n_total and len(tr) > sim.lo and np.all(np.isfinite(x))
    assert np.max(np.abs(x[: sim.lo, 2] - sim.r0)) < 0.5 * sim.r0   # lying on the belt
    # no gap in the lying trace at the cuts (the belt-frame edge lengths of the removed rod and the kept rod next
    # to it; nearer the contact point the rod lifts off the belt and its plan view shortens)
    gaps = np.linalg.norm(np.diff(tr[: sim.lo + 5], axis=0), axis=1) / sim.dl - 1.0
    assert np.max(np.abs(gaps)) < 0.01, np.max(np.abs(gaps))


def test_removing_the_deposited_rod_leaves_the_heel_unchanged():
    """At the default keep_behind (belt.alpha L_gb = 5 L_gb) the sink clamp stands in for the removed rod: a curved
    rod (H = 5 cm, dl = 5 mm; 12 vertices removed by t = 15 s) keeps the heel and heel twist of a run whose model is
    rebuilt at the same times but removes nothing (keep_behind 1 m). Tolerance 0.01 r0, below the creep the sink
    stops: in the whole-rod run the lying rod 2-10 L_gb behind the contact point creeps over the belt by 0.02-0.04 mm
    (0.015-0.025 r0) in 3 s, where the sink holds it still. Measured 0.003 r0 at 15 s; with a free end instead of the
    sink (BeltSim.sink_clamp False) 0.026 r0.
    Not against the whole-rod run ('keep'): the rebuilds alone differ from it by the constraint solver's round-off
    (1e-10 m, test_a_rebuild_that_removes_nothing_continues_the_run), which this heel amplifies (stick and slip on
    the belt are a threshold) to 0.06-0.29 r0 over 6-18 s; a 1e-4 relative change of run.perturbation moves it by
    0.07-0.18 r0. (A keep_behind of 0.45 L_gb, inside the coil being laid, moved the heel by 10-25 r0: the distance
    matters.)"""
    sc = load_scene("belt-static-curved", {"deploy.height": 0.05, "numerics.dl": 5e-3, "run.duration": 15.0,
                                           "mujoco.deposited": "remove"})
    runs = {}
    for name, keep_behind in (("rebuilds", 1.0), ("remove", 0.0)):
        sim = BeltSim.build(derive_settings(sc.with_overrides({"mujoco.keep_behind": keep_behind})))
        for _ in range(int(round(sc["run.duration"] / sim.settings.timestep))):
            sim.step()
        runs[name] = sim
    a, b = runs["rebuilds"], runs["remove"]
    assert b.lo >= 10 and a.lo == 0 and b.keep_behind == math.ceil(5 * sc.derived()["Lgb_m"] / 5e-3)
    assert a.rebuilds == b.rebuilds >= 4, (a.rebuilds, b.rebuilds)
    xa, xb = a.positions(), b.positions()
    ic = a.contact_index(xa)
    assert ic == b.contact_index(xb) and a.i_low == b.i_low
    heel = np.linalg.norm(xa[ic: a.i_low + 1] - xb[ic: a.i_low + 1], axis=1)
    assert heel.max() < 0.01 * a.r0, heel.max() / a.r0
    assert abs(b.heel_twist() - a.heel_twist()) < 0.02 * max(abs(a.heel_twist()), 0.1), (a.heel_twist(), b.heel_twist())


def test_initial_perturbation_is_the_ders_field():
    """MuJoCo starts from the DER's symmetry-breaking field: same seeded shape (3 sine modes in x and y, tip
    to nozzle) and the same amplitude run.perturbation: a tip tilt 20 times smaller than the DER's field delays the
    lateral instability (measured with `git show 367781f:tools/mujoco_belt_diagnose.py`)."""
    from coilbench.backends.der import belt_params
    from coilbench.mujoco.build import belt_layout
    from solvers.der.belt import BeltSimulation
    for seed in (0, 7):
        sc = belt(run__seed=seed)
        amp = sc["run.perturbation"]
        lay = belt_layout(derive_settings(sc))
        mj = lay.start_points[: lay.i_nozzle + 1, :2]           # free vertices, tip (u = 0) to nozzle (u = 1)
        u_mj = np.arange(len(mj)) / (len(mj) - 1)
        mat, bp = belt_params(sc)
        der = BeltSimulation(mat, bp)
        m = der.rod.n_nodes - der.n_inj                      # DER free nodes 0 .. m-1, belt (u = 0) to nozzle
        xd = der.rod.x[:m, :2]
        u_d = np.arange(m) / (m - 1)
        for c in (0, 1):
            assert np.max(np.abs(mj[:, c])) == pytest.approx(amp, rel=2e-2)
            # the same function of u; the grids differ (one node), so compare by interpolation
            assert np.max(np.abs(np.interp(u_mj, u_d, xd[:, c]) - mj[:, c])) < 0.03 * amp, (seed, c)
        assert np.max(np.abs(lay.start_points[lay.i_nozzle:, :2])) < 1e-15   # held part on the nozzle axis
        # the start pose keeps every edge dl long (the field bends the rod, it does not stretch it)
        le = np.linalg.norm(np.diff(lay.start_points, axis=0), axis=1)
        assert np.max(np.abs(le / lay.dl - 1.0)) < 1e-12
    # a short rod (H = 6.6 cm, 12 edges), where adding the field to a vertical line stretched edges by 4 %
    sc = belt(deploy__height=0.066)
    lay = belt_layout(derive_settings(sc))
    le = np.linalg.norm(np.diff(lay.start_points, axis=0), axis=1)
    assert np.max(np.abs(le / lay.dl - 1.0)) < 1e-12 and lay.start_points[0, 2] > 2 * sc["rod.radius"]


def test_laid_down_arclength_rate_is_the_feed_speed():
    """Once the heel has formed, the rod is laid down on the belt at the feed speed v (not at the belt speed
    vb = 0.87 v): the material arclength from the tip to the contact vertex grows at v, within 5 % (measured
    0.98-0.99 v at H = 0.1, 0.2 and 0.5 m, eps = 0.13: the small deficit is the heel growing while the contact
    point drifts upstream at about v - vb, in the DER as well)."""
    sc = load_scene("belt-meander", {**BASE, "deploy.height": 0.1, "run.duration": 8.0})
    v, vb = sc["deploy.speed"], sc["belt.speed"]
    sim = BeltSim.build(derive_settings(sc))
    t, laid = [], []
    for k in range(int(round(sc["run.duration"] / sim.m.opt.timestep))):
        sim.step()
        if k % 20 == 0 and sim.t > 3.0:
            ic = sim.contact_index()
            assert ic >= 0
            t.append(sim.t)
            laid.append(ic * sim.dl)
    rate = np.polyfit(t, laid, 1)[0]
    assert abs(rate / v - 1.0) < 0.05, (rate / v, vb / v)


def test_twist_angle_is_right_handed_about_the_edge_tangent_as_in_the_der():
    """The heel twist sums theta_{e+1} - theta_e + reference twist, the DER's definition, so theta must turn the
    material frame right-handed about the edge tangent x_{e+1} - x_e, as the DER's theta does (d1 -> d2 = t x d1).
    Known twist: a free rod curved at rest along +x, started straight along +z with every edge's theta = phi,
    bends towards +x rotated by +phi about +z (phi = pi/2: +y)."""
    kappa, dl, n = 20.0, 2.5e-3, 30
    m = mujoco.MjModel.from_xml_string(free_rod_xml(arc_points(n, dl, kappa), radius=1.6e-3, density=1180.0,
                                                    young=1.3e6, poisson=0.5, timestep=2e-3, damping=0.01))
    idx = RodIndex(m)
    straight = np.zeros((n, 3))
    straight[:, 2] = dl * np.arange(n)
    for phi in (math.pi / 2, -math.pi / 2, 0.3):
        d = mujoco.MjData(m)
        idx.set_start_pose(d, straight)
        d.qpos[idx.twist_qadr[idx.twist_qadr >= 0]] = phi
        mujoco.mj_step(m, d, 2000)
        kv = curvature_vectors(idx.positions(d))
        ang = np.arctan2(kv[:, 1], kv[:, 0])
        assert np.allclose(ang, phi, atol=1e-6), (phi, ang[[0, -1]])
        assert abs(np.sum(idx.vertex_twist(d))) < 1e-9          # uniform theta: no twist


def test_heel_twist_readout_is_zero_for_a_twist_free_3d_rod():
    """The reference-twist part of the readout (d.plastic) has the sign and addresses that make the total
    frame-invariant: a free rod with a helical rest shape, started straight, relaxes with free twist to a
    twist-free 3-D shape, where the edge-angle part and the reference-twist part are each about 0.4 rad but
    cancel (a wrong sign would read 2 x 0.4 rad)."""
    dl, n, R, c = 2.5e-3, 40, 0.02, 0.006
    s = dl / math.hypot(R, c) * np.arange(n)
    rest = np.stack([R * np.cos(s) - R, R * np.sin(s), c * s], axis=1)
    m, d, idx = _free_rod_started_straight(rest, n, dl, damping=0.02)
    mujoco.mj_step(m, d, 2000)
    theta_part = float(np.sum(np.diff(idx.twist(d))))
    ref_part = float(np.sum(idx.reference_twist(d)))
    assert abs(theta_part) > 0.1 and abs(ref_part) > 0.1          # a genuinely 3-D configuration
    assert abs(np.sum(idx.vertex_twist(d))) < 1e-6 * abs(theta_part)


def test_startup_substeps_resolve_the_segment_bending_time():
    """Closed forms of the start-up rule (coilbench.mujoco.settings.startup_substeps), and the step still
    advances by exactly one timestep while split."""
    from coilbench.mujoco.settings import segment_bending_time
    sc = belt(run__duration=0.1)
    p = sc.params
    r, E, rho, dl = p["rod.radius"], p["rod.young"], p["rod.density"], p["numerics.dl"]
    t_seg = dl ** 2 * math.sqrt(rho * math.pi * r ** 2 / (E * math.pi * r ** 4 / 4))
    assert segment_bending_time(sc) == pytest.approx(t_seg, rel=1e-12)
    s = derive_settings(sc)
    assert s.startup_substeps == math.ceil(2 * s.timestep / t_seg) and s.startup_substeps > 1
    assert s.startup_time == pytest.approx(math.sqrt(sc.derived()["Lgb_m"] / 9.81), rel=1e-12)
    sim = BeltSim.build(derive_settings(sc))
    for k in range(1, 4):
        sim.step()
        assert sim.t == pytest.approx(k * s.timestep, rel=1e-9) and sim.m.opt.timestep == s.timestep


def _startup_strain(settings, n_steps):
    """Largest edge strain of the whole rod (held part included) over the first n_steps steps."""
    sim = BeltSim.build(settings)
    worst = 0.0
    for _ in range(n_steps):
        sim.step()
        e = np.linalg.norm(np.diff(sim.positions(), axis=0), axis=1) / sim.dl - 1.0
        worst = max(worst, float(np.max(np.abs(e))))
    return worst


@pytest.mark.parametrize("case", ["curved rest, straight start", "short rod, perturbed start"])
def test_start_transient_keeps_the_edges_inextensible(case):
    """The stability matrix's points kappa_n_bar = 2 and H_bar = 2 at the preset's dl = 5 mm: the
    start pose is out of bending equilibrium at the segment scale. With the derived start-up substeps the
    edges stay within 1 % over the start-up (and the held rod, read between steps, on its path); the control
    without them stretches an edge by several % in the first step (11.2 % and 2.8 % measured)."""
    import dataclasses
    base = load_scene("belt-meander")
    lgb = base.derived()["Lgb_m"]
    over = ({"rod.kappa_n": 2.0 / lgb} if case.startswith("curved") else {"deploy.height": 2.0 * lgb})
    sc = load_scene("belt-meander", {**over, "run.duration": 0.1})
    s = derive_settings(sc)
    n = int(math.ceil(s.startup_time / s.timestep)) + 2
    assert _startup_strain(s, n) < 0.01
    assert _startup_strain(dataclasses.replace(s, startup_substeps=1), 1) > 0.02


# ------------------------------------------------------------------ the backend edge

MODULES_BELOW_THE_EDGE = ("belt", "build", "cable", "cantilever", "rod", "run")


@pytest.mark.parametrize("module", MODULES_BELOW_THE_EDGE)
def test_modules_below_the_edge_read_only_the_resolved_settings(module):
    """coilbench/mujoco/MODULE.py reads no scene: no name 'scene' or 'params', no .params / .for_mujoco() /
    .derived(), no derive_settings (the backend resolves the scene once, coilbench.mujoco.settings)."""
    import ast
    from pathlib import Path
    import coilbench.mujoco as pkg
    tree = ast.parse((Path(pkg.__file__).parent / f"{module}.py").read_text())
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id in ("scene", "params", "derive_settings"):
            bad.append(f"line {node.lineno}: {node.id}")
        elif isinstance(node, ast.Attribute) and node.attr in ("params", "for_mujoco", "derived"):
            bad.append(f"line {node.lineno}: .{node.attr}")
        elif isinstance(node, ast.arg) and node.arg == "scene":
            bad.append(f"line {node.lineno}: argument scene")
    assert not bad, bad


@pytest.mark.parametrize("preset,over", [
    ("belt-meander", {"deploy.height": 0.05, "run.duration": 0.05}),
    ("cantilever", {"numerics.dl": 1e-3}),
])
def test_a_run_resolves_its_scene_once(preset, over, tmp_path, monkeypatch):
    """One run: derive_settings called once, Scene.for_mujoco applied once; the model written is the one run."""
    import coilbench.mujoco.settings as S
    from coilbench.runner import run_scene
    from coilbench.scene import Scene
    calls = {"derive": 0, "for_mujoco": 0}
    derive, for_mujoco = S.derive_settings, Scene.for_mujoco

    def counted_derive(scene):
        calls["derive"] += 1
        return derive(scene)

    def counted_for_mujoco(self):
        calls["for_mujoco"] += 1
        return for_mujoco(self)
    monkeypatch.setattr(S, "derive_settings", counted_derive)
    monkeypatch.setattr(Scene, "for_mujoco", counted_for_mujoco)
    run = run_scene(load_scene(preset, over), "mujoco", tmp_path, quiet=True)
    assert run.ok, run.message
    assert calls == {"derive": 1, "for_mujoco": 1}
    assert (tmp_path / "model.xml").read_text() == model_xml(derive(load_scene(preset, over)))[0]


@pytest.mark.parametrize("backend,preset,over,match", [
    ("mujoco", "cantilever", {"cantilever.load": "end-moment", "cantilever.end_moment": 1e-6},
     r"cantilever\.load: must be 'gravity' or 'tip-force' \[-\] for --backend mujoco .*got 'end-moment'"),
    ("mujoco", "cantilever", {"cantilever.load": "tip-force"},
     r"cantilever\.tip_force: must be nonzero for cantilever\.load = 'tip-force' \[N\], got 0\.0"),
    ("mujoco", "belt-meander", {"run.quasi_static": True}, r"run\.quasi_static: only --backend der implements it"),
    ("mujoco-cable", "belt-meander", {"run.damping": 1.0}, r"run\.damping: must be 0 \[1/s\] for --backend "
                                                           r"mujoco-cable .*got 1\.0"),
    ("mujoco-cable", "cantilever", {"cantilever.load": "tip-force", "cantilever.tip_force": 1e-4},
     r"cantilever\.load: must be 'gravity' \[-\] for --backend mujoco-cable, got 'tip-force'"),
])
def test_the_edge_refuses_what_the_backend_does_not_model(backend, preset, over, match):
    from coilbench.mujoco.settings import check_scene
    with pytest.raises(ConfigError, match=match):
        check_scene(load_scene(preset, over), backend)


def test_crosscheck_runs_the_cable_backend_in_its_own_environment(tmp_path):
    """mujoco-cable cannot run beside MuJoCo 4: run_backends runs it in a worker process with .venv-cable's Python
    (MuJoCo 3.x) and reads its outputs back; a scene the cable refuses comes back refused with its message."""
    from coilbench.benchmarking import cable_python
    from coilbench.compare import run_backends
    if not cable_python().exists():
        pytest.skip(".venv-cable (MuJoCo 3.x) is not installed")
    sc = load_scene("belt-meander", {"deploy.height": 0.05, "run.duration": 0.3, "numerics.dl": 4e-3})
    (r,) = run_backends(sc, ["mujoco-cable"], tmp_path, quiet=True)
    assert r.status == "ok", r.message
    assert r.summary["backend"] == "mujoco-cable" and r.metrics["dl_m"] == pytest.approx(4e-3)
    assert r.positions is not None and np.all(np.isfinite(r.positions)) and r.summary["sim_time_s"] >= 0.3 - 1e-9
    assert load_scene(str(tmp_path / "mujoco-cable" / "scene.toml")).params == sc.params
    (c,) = run_backends(load_scene("belt-meander", {"run.duration": 0.3, "run.damping": 1.0}), ["mujoco-cable"],
                        tmp_path / "c", quiet=True)
    assert c.status == "refused" and "run.damping: must be 0 [1/s] for --backend mujoco-cable" in c.message

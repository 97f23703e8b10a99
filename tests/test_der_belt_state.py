"""Saved state of the DER belt simulation, continuing from it (run.initial_state), belt-speed steps
(belt.speed_after, belt.switch_time), and the validation of those keys.

Tolerance of the continuation tests: none. A run of 2T and a run of T, saved to a .npz file, restored in a
new object and run for T more, give bitwise-equal traces, rods and series: the state holds every array the
step reads (float64, written and read without conversion), the scalars go through JSON, whose float repr
round-trips exactly, and the RNG state is restored (the nozzle jitter draws from it at every injection).
"""
import dataclasses
import json

import numpy as np
import pytest

from coilbench.cli import main
from coilbench.scene import load_scene
from solvers.der import RodMaterial
from solvers.der import belt as B
from solvers.der.belt import BeltParams, BeltSimulation, BeltStateError

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)
T = 3.0  # [s] half of the run (nodes have started to leave the model by then)


def _params(**kw):
    base = dict(height=0.1, speed=0.023, belt_speed=0.015, dl=4e-3, dt=1e-2, stick_speed=1e-3, alpha=0.5,
                perturbation=1e-4, seed=5, nozzle_jitter=2e-5)
    base.update(kw)
    return BeltParams(**base)


def _save_load(sim, path):
    np.savez(path, **sim.state_dict())
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


ROD_ARRAYS = ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist", "l_rest", "kappa1_rest",
              "twist_rest", "mass")


def test_run_2T_equals_run_T_save_restore_run_T_bitwise(tmp_path):
    p = _params()
    a = BeltSimulation(MAT, p)
    ra = a.run(2 * T)
    b = BeltSimulation(MAT, p)
    b.run(T)
    # the saved state is not trivial: nodes have left the model, some are stuck, some free, rod on the belt
    assert b.n_dropped > 0 and np.sum(b.state == 2) >= 2 and np.sum(b.state == 0) > 5 and len(b.trace) > 5
    state = _save_load(b, tmp_path / "s.npz")
    c = BeltSimulation.from_state(MAT, p, state)
    rc = c.run(T)
    assert ra.trace.shape[0] > len(b.trace)
    assert rc.trace.tobytes() == ra.trace.tobytes()
    for k in ROD_ARRAYS:
        assert getattr(c.rod, k).tobytes() == getattr(a.rod, k).tobytes(), k
    assert c.state.tobytes() == a.state.tobytes()
    assert (c.t, c.steps, c.newton_iterations, c.corrector_steps, c.n_dropped, c.deposited) == \
        (a.t, a.steps, a.newton_iterations, a.corrector_steps, a.n_dropped, a.deposited)
    n = rc.series["t"].size
    assert n > 5
    for k in ("t", "heel_twist_bar", "contact_x", "deposited_m"):
        assert rc.series[k].tobytes() == ra.series[k][-n:].tobytes(), k
    # the test can fail: without the RNG state the nozzle jitter, hence the rod, differs
    d, e = (BeltSimulation.from_state(MAT, p, state) for _ in range(2))
    d._rng = np.random.default_rng(123)
    d.run(0.5)
    e.run(0.5)
    assert not np.array_equal(d.rod.x, e.rod.x)
    # the predictor's history u_prev is part of the state: restored exactly, and without it Newton starts
    # elsewhere, so the continuation is not bitwise equal
    assert b.u_prev is not None and c.u_prev is not None
    restored = BeltSimulation.from_state(MAT, p, state)
    assert restored.u_prev.tobytes() == b.u_prev.tobytes()
    restored.u_prev = None
    assert restored.run(T).trace.tobytes() != ra.trace.tobytes()


def test_the_state_covers_every_attribute_of_the_simulation():
    """A new attribute of BeltSimulation must be saved, or declared as rebuilt from (material, params)."""
    sim = BeltSimulation(MAT, _params())
    sim.run(0.5)
    assert set(vars(sim)) == set(B._STATE_SCALARS) | set(B._STATE_OTHER) | set(B._REBUILT)
    st = sim.state_dict()
    arrays = {k for k, v in vars(sim.rod).items() if isinstance(v, np.ndarray)}
    assert {k[len("der_belt.rod."):] for k in st if k.startswith("der_belt.rod.")} == arrays
    meta = json.loads(str(st["der_belt.meta"]))
    assert meta["version"] == B.STATE_VERSION and meta["t"] == sim.t and meta["steps"] == sim.steps


def test_belt_speed_step_in_one_run_equals_restoring_at_the_new_speed(tmp_path):
    """A step vb 0.015 -> 0.023 m/s at t = T in one run is bitwise the same as saving at T and continuing
    with belt_speed = 0.023; across the step the belt frame continues (stuck nodes keep their belt-frame x,
    the belt travel grows by vb dt per step at the old, then the new speed)."""
    T2 = 2.0
    a = BeltSimulation(MAT, _params(belt_speed_after=0.023, switch_time=T2))
    ra = a.run(2 * T2)
    assert len(a.switches) == 1 and abs(a.switches[0][0] - T2) < 1e-9 and a.switches[0][1:3] == (0.015, 0.023)
    b = BeltSimulation(MAT, _params())
    b.run(T2)
    c = BeltSimulation.from_state(MAT, _params(belt_speed=0.023), _save_load(b, tmp_path / "s.npz"))
    rc = c.run(T2)
    assert rc.trace.shape[0] > len(b.trace) and rc.trace.tobytes() == ra.trace.tobytes()

    sim = BeltSimulation(MAT, _params(belt_speed_after=0.023, switch_time=T2))
    while sim.t < T2 - 0.05:
        assert sim.advance()[0]
    for vb in (0.015,) * 5 + (0.023,) * 5:
        travel, off = sim.belt_travel(), sim.n_dropped
        stuck = {int(i) + off: sim.rod.x[i, 0] - travel for i in np.flatnonzero(sim.state == 2)}
        assert sim.advance()[0]
        assert sim.belt_travel() - travel == pytest.approx(vb * sim.p.dt, rel=1e-9)
        now = {int(i) + sim.n_dropped: sim.rod.x[i, 0] - sim.belt_travel() for i in np.flatnonzero(sim.state == 2)}
        common = set(stuck) & set(now)
        assert len(common) >= 2
        assert max(abs(now[g] - stuck[g]) for g in common) < 1e-12
    assert sim.p.belt_speed == 0.023 and sim.p.switch_time is None


def test_incompatible_or_foreign_states_are_refused(tmp_path):
    sim = BeltSimulation(MAT, _params())
    sim.run(0.3)
    st = _save_load(sim, tmp_path / "s.npz")
    with pytest.raises(BeltStateError, match=r"dl: state 0.004, now 0.005"):
        BeltSimulation.from_state(MAT, _params(dl=5e-3), st)
    with pytest.raises(BeltStateError, match=r"material young: state 1300000.0, now 1200000.0"):
        BeltSimulation.from_state(dataclasses.replace(MAT, young=1.2e6), _params(), st)
    with pytest.raises(BeltStateError, match=r"height: state 0.1, now 0.2"):
        BeltSimulation.from_state(MAT, _params(height=0.2), st)
    with pytest.raises(BeltStateError, match=r"twist: state True, now False"):
        BeltSimulation.from_state(MAT, _params(twist=False), st)
    with pytest.raises(BeltStateError, match=r"not a DER belt state"):
        BeltSimulation.from_state(MAT, _params(), {"positions": sim.rod.x})
    meta = json.loads(str(st["der_belt.meta"]))
    meta["version"] = 99
    with pytest.raises(BeltStateError, match=r"version must be 1, got 99"):
        BeltSimulation.from_state(MAT, _params(), {**st, "der_belt.meta": np.array(json.dumps(meta))})


SMALL = ["--set", "deploy.height=0.1", "--set", "numerics.dl=0.005", "--set", "numerics.dt=0.01"]


def _csv(d):
    return np.loadtxt(d / "trace.csv", delimiter=",", skiprows=1).reshape(-1, 2)


def test_cli_run_continues_from_run_initial_state(tmp_path, capsys):
    """The continued run starts at the saved time, deposits its trace right after the saved one (one
    segment further along the belt frame), and the belt runs at the new scene's belt.speed."""
    r1, r2 = tmp_path / "a", tmp_path / "b"
    assert main(["run", "belt-meander", *SMALL, "--set", "run.duration=2.5", "--out", str(r1), "-q"]) == 0
    st = r1 / "final_state.npz"
    assert main(["run", "belt-meander", *SMALL, "--set", "run.duration=1.0", "--set", f"run.initial_state={st}",
                 "--set", "belt.speed=0.023", "--out", str(r2), "-q"]) == 0
    capsys.readouterr()
    s1, s2 = (json.loads((d / "summary.json").read_text()) for d in (r1, r2))
    t1, t2 = _csv(r1), _csv(r2)
    assert s2["metrics"]["start_time_s"] == s1["sim_time_s"]
    assert s2["sim_time_s"] == pytest.approx(s1["sim_time_s"] + 1.0, abs=1e-9)
    assert s2["metrics"]["start_trace_points"] == t1.shape[0] and t2.shape[0] >= 2
    with np.load(st) as z:  # the saved trace is exact (trace.csv has 10 significant digits)
        # the contact point is the last deposited node; its belt-frame x is x - belt travel evaluated at two
        # different times, so equal up to roundoff (1e-15 m)
        assert s2["metrics"]["start_contact_x_m"] == pytest.approx(z["der_belt.trace"][-1, 0], abs=1e-15)
        assert np.allclose(z["der_belt.trace"], t1, rtol=1e-9, atol=1e-12)
    gap = np.linalg.norm(t2[0] - t1[-1])
    assert 0.9 * 0.005 < gap < 1.1 * 0.005
    with np.load(r2 / "final_state.npz") as z:
        meta = json.loads(str(z["der_belt.meta"]))
        assert meta["belt_speed"] == 0.023 and meta["t"] == s2["sim_time_s"]
        assert z["der_belt.trace"].shape[0] == t1.shape[0] + t2.shape[0]


def test_scene_keys_are_validated_before_any_work(tmp_path, capsys):
    r1 = tmp_path / "a"
    assert main(["run", "belt-meander", *SMALL, "--set", "run.duration=0.2", "--out", str(r1), "-q"]) == 0
    st = str(r1 / "final_state.npz")
    capsys.readouterr()
    cases = [
        (["--set", "numerics.dl=0.004", "--set", f"run.initial_state={st}"],
         r"run.initial_state: the saved run has a different rod or geometry \(numerics.dl: state 0.005, now 0.004\)"),
        (["--set", "rod.young=1.2e6", "--set", f"run.initial_state={st}"], r"rod.young: state 1300000.0, now 1200000.0"),
        (["--set", f"run.initial_state={tmp_path / 'none.npz'}"],
         r"run.initial_state: must be an existing final_state.npz of a DER belt run \[path\], got .* \(no such file\)"),
        (["--set", "belt.speed_after=0.03", "--set", "belt.switch_time=1.0"],
         r"belt.speed_after: must be <= deploy.speed = 0.023 \[m/s\]"),
        (["--set", "belt.speed_after=0.02"], r"belt.switch_time: must be given with belt.speed_after"),
        (["--set", "belt.speed_after=0.02", "--set", "belt.switch_time=5.0", "--set", "run.duration=2.0"],
         r"belt.switch_time: must be < run.duration = 2 \[s\]"),
        (["--set", "belt.speed_after=-0.01", "--set", "belt.switch_time=1.0"],
         r"belt.speed_after: must be a finite number in \[0, 100\] \[m/s\], got -0.01"),
    ]
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, positions=np.zeros((3, 3)), twist=np.zeros(2))
    cases.append((["--set", f"run.initial_state={foreign}"], r"run.initial_state: state: not a DER belt state"))
    for args, msg in cases:
        out = tmp_path / "x"
        assert main(["run", "belt-meander", *SMALL, *args, "--out", str(out), "-q"]) == 2, args
        err = capsys.readouterr().err
        import re
        assert re.search(msg, err), (args, err)
        assert not (out / "summary.json").exists()
    with pytest.raises(Exception, match=r"run.initial_state: only belt scenes can continue"):
        load_scene("cantilever", {"run.initial_state": st})
    from coilbench.backends import mujoco_cable
    sc = load_scene("belt-meander", {"belt.speed_after": 0.023, "belt.switch_time": 1.0})
    with pytest.raises(Exception, match=r"belt.speed_after: only --backend der and mujoco implement the belt-speed "
                                        r"history; leave it unset for --backend mujoco-cable"):
        mujoco_cable.run(sc, None)


@pytest.mark.slow
def test_meander_amplitude_decays_after_the_belt_speed_steps_to_eps_0():
    """Fig. 4E, reduced: a rod meandering at eps = 0.4 (H_bar = 15, dl = L_gb/3.3, dt = 30 ms; 10 L_gb
    injected after the initial rod, so the meander is not yet steady) has its belt speed stepped to v
    (eps = 0) with belt.speed_after at t_sw. Amplitudes are half the y-difference of successive extrema.
    Before: the mean of the last two half-periods deposited before the switch (measured 2.34 L_gb). The
    first half-period deposited wholly after it must be below 0.7 of that (measured 1.26: the rod still in
    the air at the switch is laid down first; the full study gives tau = 5.4 L_gb at eps = 0.4, i.e.
    exp(-x'/tau) ~ 0.4 at its x' ~ 5), and half the y-range of the last 4 L_gb, 14 L_gb after the switch,
    below a quarter of it (measured 0.43). Without the step both stay ~2 L_gb. At H_bar = 7.6 the start-up
    excursion dies out by itself at eps = 0.4, so that cheaper setting would not test the switch. The full
    study (steady meanders, the fit of tau against eps) is tools/der_belt_repro.py tau."""
    from scipy.signal import find_peaks
    from solvers import scales
    lgb = scales.gravito_bending_length(MAT.radius, MAT.young, MAT.density)
    v, H = 0.023, 0.5
    t_sw = (10 * lgb + H) / v
    p = BeltParams(height=H, speed=v, belt_speed=0.6 * v, dl=0.01, dt=0.03, stick_speed=1e-3, alpha=5.0,
                   perturbation=2e-3, seed=0, belt_speed_after=v, switch_time=t_sw)
    sim = BeltSimulation(MAT, p)
    res = sim.run(t_sw + 14 * lgb / v)
    assert res.status.value == "ok", res.message
    assert len(sim.switches) == 1
    n_sw = sim.switches[0][3]
    tr = res.trace / lgb
    y = tr[:, 1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tr, axis=0), axis=1))])
    assert s[-1] - s[n_sw] > 12.0  # rod deposited after the switch
    ext = np.sort(np.concatenate([find_peaks(y, prominence=1e-3)[0], find_peaks(-y, prominence=1e-3)[0]]))
    pairs = [(a, b, 0.5 * abs(y[b] - y[a])) for a, b in zip(ext, ext[1:])]
    before = [amp for a, b, amp in pairs if b < n_sw][-2:]
    after = [amp for a, b, amp in pairs if a >= n_sw]
    assert len(before) == 2 and after, pairs
    a_before = float(np.mean(before))
    assert a_before > 1.0, a_before  # it was meandering
    assert after[0] < 0.7 * a_before, (a_before, after)
    tail = 0.5 * np.ptp(y[s >= s[-1] - 4.0])
    assert tail < 0.25 * a_before, (a_before, tail)

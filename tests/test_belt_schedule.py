"""The belt-speed history (belt.speed_after at belt.switch_time, belt.ramp_*), one mechanism in the DER and MuJoCo 4.

* DER: a scene's single step and the same step written as a one-step ramp give the same schedule and bitwise the same
  run; a three-step ramp in one run is bitwise the run saved at each step time and continued at the new belt speed
  (the protocol of the hysteresis sweeps), so the ramp in one run is that protocol.
* Both models: rod lying on the belt is carried at the scheduled speed. The DER's stuck nodes move with the belt to
  round-off (1e-12 m); in MuJoCo the belt carries the rod by friction (surfacevel), so a lying vertex is displaced by
  the integral of vb within 2e-5 m over 4.5 s (0.07 m travelled; the slip at each speed change is of order
  dv^2 / (2 mu g) = 4e-6 m), and vertices removed from the model are carried by X(t) exactly.
* The trace in the belt frame has no jump at a speed change: points laid before it keep their belt-frame position
  (DER 1e-12 m; MuJoCo 1e-4 m, against the Delta vb * t = 5 cm a belt frame x - vb t with the new vb would shift it).
* Validation: one-line ConfigErrors before any work.
"""
import math

import numpy as np
import pytest

from coilbench.schema import ConfigError
from coilbench.schema.core import belt_schedule
from coilbench.scene import load_scene
from solvers.der import RodMaterial
from solvers.der.belt import BeltParams, BeltSimulation, DERParameterError

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)


def _params(**kw):
    base = dict(height=0.1, speed=0.023, belt_speed=0.020, dl=4e-3, dt=1e-2, stick_speed=1e-3, alpha=0.5,
                perturbation=1e-4, seed=5, nozzle_jitter=2e-5)
    base.update(kw)
    return BeltParams(**base)


def _integral(v0: float, switches, t_a: float, t_b: float) -> float:
    """The integral of the applied belt speed from t_a to t_b [m]: v0, then each switch (t, vb before, vb after)."""
    pieces = [(0.0, v0)] + [(s[0], s[2]) for s in switches] + [(math.inf, None)]
    out = 0.0
    for (t0, v), (t1, _) in zip(pieces[:-1], pieces[1:]):
        out += v * max(0.0, min(t1, t_b) - max(t0, t_a))
    return out


# ---------------------------------------------------------------------------------------------- the schedule keys

def test_step_and_one_step_ramp_give_one_schedule():
    step = load_scene("belt-meander", {"belt.speed_after": 0.013, "belt.switch_time": 49.5, "run.duration": 100.0})
    ramp = load_scene("belt-meander", {"belt.ramp_step": -0.007, "belt.ramp_interval": 10.0, "belt.ramp_end": 0.013,
                                       "belt.ramp_start": 49.5, "run.duration": 100.0})
    assert belt_schedule(step.params) == belt_schedule(ramp.params) == ((49.5, 0.013),)
    assert belt_schedule(step.params, 7.0) == ((56.5, 0.013),)
    assert belt_schedule(load_scene("belt-meander").params) == ()
    # eps 0 -> 0.5 by 0.05 (v = 2 cm/s), 165 s per speed after 49.5 s at eps 0; the last step cut to the end
    p = load_scene("belt-meander", {"deploy.speed": 0.02, "belt.speed": 0.02, "belt.ramp_step": -0.001,
                                    "belt.ramp_interval": 165.0, "belt.ramp_start": 49.5, "belt.ramp_end": 0.0105,
                                    "run.duration": 1800.0}).params
    sch = belt_schedule(p)
    assert [t for t, _ in sch] == [49.5 + 165.0 * k for k in range(10)]
    assert [v for _, v in sch] == [0.019, 0.018, 0.017, 0.016, 0.015, 0.014, 0.013, 0.012, 0.011, 0.0105]
    # unset belt.ramp_start: the first step after one interval
    p = load_scene("belt-meander", {"belt.ramp_step": 0.001, "belt.ramp_interval": 2.0, "belt.ramp_end": 0.022,
                                    "run.duration": 10.0}).params
    assert belt_schedule(p) == ((2.0, 0.021), (4.0, 0.022))


@pytest.mark.parametrize("over, msg", [
    ({"belt.ramp_step": -0.001}, r"^belt.ramp_interval: must be given with belt.ramp_step, belt.ramp_end .* \[s\], "
                                 r"got None$"),
    ({"belt.ramp_step": -0.001, "belt.ramp_interval": 5.0},
     r"^belt.ramp_end: must be given with belt.ramp_step, belt.ramp_interval .* \[m/s\], got None$"),
    ({"belt.ramp_start": 3.0}, r"^belt.ramp_start: must be unset without belt.ramp_step .* \[s\], got 3.0$"),
    ({"belt.ramp_step": 0.001, "belt.ramp_interval": 5.0, "belt.ramp_end": 0.01},
     r"^belt.ramp_step: must be nonzero and lead from belt.speed = 0.02 to belt.ramp_end = 0.01 .* \[m/s\], got 0.001$"),
    ({"belt.ramp_step": 0.0, "belt.ramp_interval": 5.0, "belt.ramp_end": 0.01}, r"^belt.ramp_step: must be nonzero"),
    ({"belt.ramp_step": 0.001, "belt.ramp_interval": 5.0, "belt.ramp_end": 0.03},
     r"^belt.ramp_end: must be <= deploy.speed = 0.023 \[m/s\] .*, got 0.03$"),
    ({"belt.ramp_step": -1e-7, "belt.ramp_interval": 5.0, "belt.ramp_end": 0.0},
     r"^belt.ramp_step: must give at most 10000 steps .* \[m/s\], got -1e-07 \(200000 steps\)$"),
    ({"belt.ramp_step": -0.001, "belt.ramp_interval": 5.0, "belt.ramp_end": 0.01, "belt.ramp_start": 10.0},
     r"^belt.ramp_start: must be < run.duration = 10 \[s\] .*, got 10.0$"),
    ({"belt.ramp_step": -0.001, "belt.ramp_interval": 10.0, "belt.ramp_end": 0.01},
     r"^belt.ramp_start: must be < run.duration = 10 \[s\] .*unset = belt.ramp_interval\), got 10.0$"),
    ({"belt.ramp_step": -0.001, "belt.ramp_interval": 5.0, "belt.ramp_end": 0.01, "belt.speed_after": 0.01,
      "belt.switch_time": 1.0}, r"^belt.ramp_step: must be unset with belt.speed_after .* \[m/s\], got -0.001$"),
    ({"belt.ramp_interval": 0.0}, r"^belt.ramp_interval: must be a finite number in \(0, 100000\] \[s\], got 0.0$"),
    ({"belt.ramp_end": -0.01}, r"^belt.ramp_end: must be a finite number in \[0, 100\] \[m/s\], got -0.01$"),
])
def test_ramp_keys_are_validated(over, msg):
    with pytest.raises(ConfigError, match=msg) as e:
        load_scene("belt-meander", {"run.duration": 10.0, **over})
    assert "\n" not in str(e.value)


def test_the_cable_refuses_the_history_and_the_cli_exits_2(tmp_path, capsys):
    from coilbench.backends import mujoco_cable
    from coilbench.cli import main
    sc = load_scene("belt-meander", {"belt.ramp_step": -0.001, "belt.ramp_interval": 2.0, "belt.ramp_end": 0.015})
    with pytest.raises(ConfigError, match=r"^belt.ramp_step: only --backend der and mujoco implement the belt-speed "
                                          r"history; leave it unset for --backend mujoco-cable \[m/s\], got -0.001$"):
        mujoco_cable.check(sc)
    out = tmp_path / "x"
    assert main(["run", "belt-meander", "--set", "belt.ramp_step=-0.001", "--set", "belt.ramp_interval=2",
                 "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "belt.ramp_end: must be given with" in err and "Traceback" not in err
    assert not out.exists() or not (out / "summary.json").exists()


def test_der_schedule_is_validated():
    with pytest.raises(DERParameterError, match=r"belt_schedule\[1\] time: must be a finite number in \[5, inf\) "
                                                r"\[s\], got 4.0"):
        _params(belt_schedule=((5.0, 0.01), (4.0, 0.02)))
    with pytest.raises(DERParameterError, match=r"belt_schedule\[0\] speed: must be a finite number in \[0, 0.023\] "
                                                r"\[m/s\], got 0.03"):
        _params(belt_schedule=((5.0, 0.03),))
    with pytest.raises(DERParameterError, match=r"belt_speed_after: must be None with belt_schedule"):
        _params(belt_schedule=((5.0, 0.01),), belt_speed_after=0.01, switch_time=5.0)
    p = _params(belt_speed_after=0.01, switch_time=5.0)
    assert p.belt_schedule == ((5.0, 0.01),) and p.belt_speed_after is None and p.switch_time is None


# ---------------------------------------------------------------------------------------------- DER

def test_der_scene_step_and_one_step_ramp_runs_are_bitwise_equal():
    from coilbench.backends.der import run_belt
    base = {"deploy.height": 0.1, "numerics.dl": 4e-3, "numerics.dt": 1e-2, "belt.alpha": 0.5, "run.duration": 5.0,
            "run.perturbation": 1e-4, "run.seed": 3}
    a = run_belt(load_scene("belt-meander", {**base, "belt.speed_after": 0.016, "belt.switch_time": 2.5}))
    b = run_belt(load_scene("belt-meander", {**base, "belt.ramp_step": -0.004, "belt.ramp_interval": 1.0,
                                             "belt.ramp_end": 0.016, "belt.ramp_start": 2.5}))
    c = run_belt(load_scene("belt-meander", base))
    assert a.trace.shape[0] > 20 and a.trace.tobytes() == b.trace.tobytes()
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.metrics["schedule_speeds_mps"] == [0.016] and a.metrics["switch_belt_speed_after"] == 0.016
    assert a.metrics["schedule_trace_index"] == b.metrics["schedule_trace_index"]
    # the step acts: without it the run differs
    assert c.trace.shape != a.trace.shape or c.trace.tobytes() != a.trace.tobytes()


def test_der_ramp_in_one_run_equals_the_runs_continued_at_each_speed(tmp_path):
    sched = ((2.0, 0.017), (3.0, 0.014), (4.0, 0.011))
    a = BeltSimulation(MAT, _params(belt_schedule=sched))
    ra = a.run(5.0)
    assert [round(s[0], 9) for s in a.switches] == [2.0, 3.0, 4.0] and [s[2] for s in a.switches] == [0.017, 0.014, 0.011]
    b = BeltSimulation(MAT, _params())
    b.run(2.0)
    for k, vb in enumerate((0.017, 0.014, 0.011)):
        path = tmp_path / f"s{k}.npz"
        np.savez(path, **b.state_dict())
        with np.load(path, allow_pickle=False) as z:
            b = BeltSimulation.from_state(MAT, _params(belt_speed=vb), {n: z[n] for n in z.files})
        rb = b.run(1.0)
    assert rb.trace.shape[0] > 20 and rb.trace.tobytes() == ra.trace.tobytes()
    assert b.rod.x.tobytes() == a.rod.x.tobytes()


def test_der_lying_rod_is_carried_at_the_scheduled_speed_and_the_trace_does_not_jump():
    sched = ((3.0, 0.012), (3.5, 0.004))
    sim = BeltSimulation(MAT, _params(belt_schedule=sched, alpha=2.0))
    while sim.t < 2.9:
        assert sim.advance()[0]

    def stuck():
        travel = sim.belt_travel()
        return {int(i) + sim.n_dropped: (sim.rod.x[i, 0], sim.rod.x[i, 0] - travel) for i in np.flatnonzero(sim.state == 2)}

    t_a, first, n_trace = sim.t, stuck(), len(sim.trace)
    trace_a = sim.trace_array().copy()
    while sim.t < 3.8:
        assert sim.advance()[0]
    later = stuck()
    common = set(first) & set(later)
    assert len(common) >= 3
    want = _integral(0.020, sim.switches, t_a, sim.t)
    assert [s[2] for s in sim.switches] == [0.012, 0.004]
    assert want == pytest.approx(0.020 * (3.0 - t_a) + 0.012 * 0.5 + 0.004 * (sim.t - 3.5), abs=1e-12)
    for g in common:
        assert later[g][0] - first[g][0] == pytest.approx(want, abs=1e-12)   # lab displacement = integral of vb
        assert abs(later[g][1] - first[g][1]) < 1e-12                          # belt frame: no jump
    assert sim.belt_travel() == pytest.approx(_integral(0.020, sim.switches, 0.0, sim.t), abs=1e-12)
    tr = sim.trace_array()
    assert tr[:n_trace].tobytes() == trace_a.tobytes() and tr.shape[0] > n_trace + 3
    gaps = np.hypot(*np.diff(tr[n_trace - 5:], axis=0).T)
    assert gaps.max() < 1.5 * 4e-3                                             # laid on across the steps


# ---------------------------------------------------------------------------------------------- MuJoCo 4

def test_mujoco_lying_rod_is_carried_at_the_scheduled_speed_and_the_trace_does_not_jump():
    pytest.importorskip("mujoco")
    from coilbench.backends import mujoco4
    if mujoco4.available() is not None:
        pytest.skip(mujoco4.available())
    from coilbench.mujoco.belt import BeltSim
    sc = load_scene("belt-meander", {"numerics.dl": 0.01, "run.duration": 14.0, "belt.ramp_step": -0.006,
                                     "belt.ramp_interval": 2.0, "belt.ramp_start": 9.0, "belt.ramp_end": 0.008,
                                     "mujoco.keep_behind": 0.034})
    s = mujoco4.settings(sc)
    assert s.belt_schedule == ((9.0, 0.014), (11.0, 0.008))
    sim = BeltSim.build(s)
    snaps, around = {}, {}
    t_a, t_b = 8.0, 12.5
    while sim.t < 13.0:
        sim.step()
        for t in (t_a, t_b):
            if t not in snaps and sim.t >= t:
                snaps[t] = (sim.t, sim.lo, sim.positions().copy(), sim.contact_index())
        if len(sim.switches) == 1 and "before" not in around:
            around["before"] = prev_trace
        if len(sim.switches) == 1 and sim.t > sim.switches[0][0] + 5 * s.timestep and "after" not in around:
            around["after"] = sim.trace().copy()
        prev_trace = sim.trace().copy()
    assert [w[2] for w in sim.switches] == [0.014, 0.008]
    assert all(abs(w[0] - t) <= 0.5 * s.timestep for w, (t, _) in zip(sim.switches, s.belt_schedule))
    import mujoco
    assert sim.m.geom_surfacevel[mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_GEOM, "belt"), 0] == 0.008
    assert sim.rebuilds >= 1                         # (a model rebuilt after a step keeps the new surfacevel)
    (ta, lo_a, xa, ic_a), (tb, lo_b, xb, ic_b) = snaps[t_a], snaps[t_b]
    want = _integral(s.belt_speed, sim.switches, ta, tb)
    assert want > 0.05
    assert lo_a >= 1 and lo_b > lo_a                 # vertices removed before and during the window
    dx = xb[: ic_a + 1, 0] - xa[: ic_a + 1, 0]
    assert np.max(np.abs(dx - want)) < 2e-5
    assert sim.belt_travel(sim.t) == pytest.approx(_integral(s.belt_speed, sim.switches, 0.0, sim.t), abs=1e-12)
    # the vertices removed before t_a are carried by X(t) exactly
    assert np.max(np.abs(dx[:lo_a] - want)) < 1e-12
    # the belt-frame trace across the first speed change
    before, after = around["before"], around["after"]
    n = len(before)
    assert n > 10 and np.max(np.abs(after[:n] - before)) < 1e-4

"""Belt and injector mechanics of solvers.der.belt (small, fast configurations)."""
import numpy as np
import pytest

from solvers.der import DERParameterError, RodMaterial
from solvers.der.belt import BeltParams, BeltSimulation, BeltStatus

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)
LGB = 0.0330


def _params(**kw):
    base = dict(height=0.1, speed=0.023, belt_speed=0.020, dl=4e-3, dt=1e-2, stick_speed=1e-3, alpha=1.0,
                perturbation=1e-4)
    base.update(kw)
    return BeltParams(**base)


def test_runs_deterministically_and_the_seed_matters():
    a = BeltSimulation(MAT, _params(seed=3)).run(3.0)
    b = BeltSimulation(MAT, _params(seed=3)).run(3.0)
    c = BeltSimulation(MAT, _params(seed=4)).run(3.0)
    assert a.status is BeltStatus.OK
    assert a.trace.shape[0] > 10
    assert a.trace.tobytes() == b.trace.tobytes()
    assert a.series["heel_twist_bar"].tobytes() == b.series["heel_twist_bar"].tobytes()
    assert c.trace.shape != a.trace.shape or not np.array_equal(c.trace, a.trace)


def test_injector_clamp_height_and_injected_length():
    """The clamp node stays within H +/- dl/2 (the documented sawtooth), the injected length grows at v
    (within one segment), and the material frame at the clamp keeps m1 = +x."""
    p = _params()
    sim = BeltSimulation(MAT, p)
    L0 = sim.rod.l_rest.sum()
    heights = []
    for _ in range(400):
        ok, msg = sim.advance()
        assert ok, msg
        heights.append(sim.rod.x[sim.rod.n_nodes - sim.n_inj, 2])
    heights = np.array(heights)
    assert heights.max() <= p.height + 0.5 * p.dl + 1e-12
    assert heights.min() >= p.height - 0.5 * p.dl - p.speed * p.dt - 1e-12
    injected = sim.rod.l_rest.sum() + sim.dropped_length - L0
    assert sim.n_dropped > 0
    assert injected == pytest.approx(p.speed * sim.t, abs=p.dl)
    m1, _ = sim.rod.material_frames()
    np.testing.assert_allclose(m1[-1], [1.0, 0.0, 0.0], atol=1e-12)


def test_belt_is_not_penetrated_and_stuck_nodes_move_with_the_belt():
    p = _params()
    sim = BeltSimulation(MAT, p)
    for _ in range(300):
        ok, msg = sim.advance()
        assert ok, msg
        assert sim.rod.x[:, 2].min() >= MAT.radius - 1e-9
    stuck = np.flatnonzero(sim.state == 2)
    assert stuck.size > 3
    np.testing.assert_allclose(sim.rod.v[stuck[:-1]], np.tile([p.belt_speed, 0, 0], (stuck.size - 1, 1)), atol=1e-12)
    np.testing.assert_allclose(sim.rod.x[stuck, 2], MAT.radius, atol=1e-12)
    # the trace is the deposited rod: consecutive points one segment apart (inextensible rod)
    seg = np.linalg.norm(np.diff(sim.trace_array()[2:], axis=0), axis=1)
    np.testing.assert_allclose(seg, p.dl, rtol=2e-3)


def test_active_nodes_stay_bounded_while_the_trace_grows():
    """Nodes far behind the contact point leave the model: once the heel has formed the active count
    stops growing (last third vs middle third within 10 %) and stays below (2 H + alpha L_gb)/dl + 12,
    while the deposited length keeps growing well beyond the active length."""
    p = _params()
    res = BeltSimulation(MAT, p).run(12.0)
    assert res.status is BeltStatus.OK
    bound = (2 * p.height + p.alpha * LGB) / p.dl + 12
    assert res.n_active_max < bound
    n_active = res.series["n_active"]
    k = n_active.size // 3
    assert n_active[2 * k:].mean() <= 1.1 * n_active[k:2 * k].mean()
    assert res.trace.shape[0] > 1.2 * res.n_active_max


def test_zero_mismatch_gives_a_straight_trace():
    """eps = 0 (vb = v): the deposited trace is straight, lateral excursion < 1e-3 L_gb."""
    p = _params(belt_speed=0.023, perturbation=1e-6)
    res = BeltSimulation(MAT, p).run(8.0)
    tr = res.trace[res.trace.shape[0] // 3:]
    assert res.status is BeltStatus.OK and tr.shape[0] > 20
    assert np.ptp(tr[:, 1]) < 1e-3 * LGB


def test_twist_switch_removes_twist():
    p = _params(twist=False)
    sim = BeltSimulation(MAT, p)
    res = sim.run(2.0)
    assert res.status is BeltStatus.OK
    assert sim.rod.elastic_energies(twist=False)[2] == 0.0
    np.testing.assert_array_equal(sim.rod.theta, 0.0)


def test_divergence_is_a_status_with_step_time_strain_and_suggestion():
    p = _params(newton_max_iter=1)
    sim = BeltSimulation(MAT, p)
    sim.settings = type(sim.settings)(force_tol=1e-30, max_iter=1, max_cuts=0)
    res = sim.run(1.0)
    assert res.status is BeltStatus.DIVERGED
    assert "step 1 at t = 0 s failed" in res.message
    assert "largest strain" in res.message and "numerics.dt" in res.message
    assert res.trace.shape == (1, 2)


def test_a_division_by_zero_in_a_step_stops_the_run_with_its_step_and_time(monkeypatch):
    """A kernel's ZeroDivisionError (a rod folded back on itself) is a diverged status naming the step and the
    time, with the state and the trace of the steps before it kept, not an exception out of run()."""
    p = _params()
    sim = BeltSimulation(MAT, p)
    good = sim.run(0.5)
    n_trace, x = len(sim.trace), sim.rod.x.copy()

    def fold(self):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(BeltSimulation, "advance", fold)
    res = sim.run(0.5)
    assert res.status is BeltStatus.DIVERGED and good.status is BeltStatus.OK
    assert f"step {sim.steps + 1} at t = {sim.t:.4g} s failed: division by zero in the rod's forces" in res.message
    assert "folded back" in res.message and "numerics.dt" in res.message
    assert len(sim.trace) == n_trace and np.array_equal(sim.rod.x, x)


def test_bad_belt_parameters():
    with pytest.raises(DERParameterError, match=r"belt_speed: must be a finite number in \[0, 0.023\] \[m/s\], got 0.03"):
        _params(belt_speed=0.03)
    with pytest.raises(DERParameterError, match=r"dl: .* \[m\], got 0.2"):
        _params(dl=0.2)

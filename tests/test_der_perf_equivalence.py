"""The DER's fast paths leave results unchanged: equality with the straightforward algorithm.

References: ``tests/der_reference_newton.newton`` (the Newton solve in NumPy, the Hessian assembled at every
evaluation, ``scipy.linalg.solve_banded``) and, below, the straightforward belt constraint builder (one ``fix_node`` /
``fix_edge`` call per node and edge). Each test runs the same problem through the solver and the reference
path and requires the same states to roundoff (the banded LDL^T and scipy's LU differ in the last bits:
relative 1e-9 with an absolute floor of 1e-12 times the largest entry) and the same iteration counts.
"""
import numpy as np
import pytest

from solvers.der import (Constraints, EndMoment, Environment, Loads, NewtonSettings, RodMaterial, solve_static,
                         step, straight_rod)
from solvers.der import _kernels as K
from solvers.der import stepper as S
from solvers.der.belt import BeltParams, BeltSimulation

import der_reference_newton as REF

def _close(a, b, err_msg=""):
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(b).max(initial=0.0))),
                               err_msg=err_msg)


MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)


def _constraints_reference(self, dt):
    """BeltSimulation._constraints with one fix_node / fix_edge call per node and edge."""
    rod, p = self.rod, self.p
    c = Constraints.for_rod(rod)
    n = rod.n_nodes
    for i in range(n - self.n_inj, n):
        c.fix_node(rod, i, position=rod.x[i] - np.array([0.0, 0.0, p.speed * dt]))
    for j in range(n - self.n_inj, n - 1):
        c.fix_edge(rod, j, 0.0)
    r0 = self.mat.radius
    for i in np.flatnonzero(self.state == 1):
        c.fix_dofs(4 * i + 2, r0)
    stuck = np.flatnonzero(self.state == 2)
    for i in stuck:
        c.fix_node(rod, i, position=rod.x[i] + np.array([p.belt_speed * dt, 0.0, 0.0]))
    if stuck.size:
        ic = int(stuck.max())
        s_behind = np.cumsum(rod.l_rest[:ic][::-1])[::-1]
        for j in np.flatnonzero(s_behind > p.alpha * self.lgb):
            c.fix_edge(rod, j)
    return c


def _update_contacts_reference(self):
    """BeltSimulation._update_contacts of a frictionless belt in NumPy (the reference of _kernels.belt_contacts):
    stick the nodes on the belt that move with it (and those before them), then free the nodes the rod pulls up."""
    rod, p = self.rod, self.p
    zc = np.flatnonzero(self.state == 1)
    if zc.size == 0:
        return
    rel = np.hypot(rod.v[zc, 0] - p.belt_speed, rod.v[zc, 1] - self.belt_lateral_speed(self.t))
    stick = zc[rel < p.stick_speed]
    if stick.size:
        for i in zc[zc <= stick.max()]:
            self._stick(int(i))
    zc = np.flatnonzero(self.state == 1)
    if zc.size:
        g = S.elastic_gradient(rod, twist=p.twist)
        reaction = g[4 * zc + 2] + rod.node_mass[zc] * p.gravity  # upward force the belt must supply
        self.state[zc[reaction < 0]] = 0


def _general_path(mp):
    """Belt steps by the general Python path (stepper.step per corrector attempt) instead of _kernels.belt_step."""
    mp.setattr(BeltSimulation, "_compiled_step", property(lambda self: False))


@pytest.fixture
def reference_path():
    """Switch the solver to the reference algorithm for the duration of a `with` block: the general belt path
    with the NumPy Newton solve, constraint builder and contact update."""
    class _Switch:
        def __enter__(self):
            self.mp = pytest.MonkeyPatch()
            self.mp.setattr(S, "newton", REF.newton)
            self.mp.setattr(BeltSimulation, "_constraints", _constraints_reference)
            self.mp.setattr(BeltSimulation, "_update_contacts", _update_contacts_reference)
            _general_path(self.mp)
            return self

        def __exit__(self, *exc):
            self.mp.undo()
    return _Switch()


def _belt_run(n_steps, **kw):
    # belt-meander's rod and speeds at dl = L_gb/3.3, H = 20 cm and alpha at its minimum, so that within a few
    # hundred steps the run has contacts, correctors, sticking, frozen twist and nodes dropped out of the model
    bp = BeltParams(height=0.2, speed=0.023, belt_speed=0.020, dl=0.01, dt=0.01, stick_speed=1e-3, alpha=0.5,
                    seed=3, **kw)
    sim = BeltSimulation(MAT, bp)
    for _ in range(n_steps):
        ok, msg = sim.advance()
        assert ok, msg
    return sim


def test_belt_run_equal_to_reference_path(reference_path):
    new = _belt_run(450)
    assert new._compiled_step  # the compiled belt step against the reference algorithm
    with reference_path:
        ref = _belt_run(450)
    # the run exercised the bookkeeping the speed-ups touch
    assert new.corrector_steps > 0 and new.n_dropped > 0 and len(new.trace) > 5
    assert np.any(new.state == 2)
    _close(new.trace_array(), ref.trace_array())
    for k in ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist"):
        _close(getattr(new.rod, k), getattr(ref.rod, k), err_msg=k)
    np.testing.assert_array_equal(new.state, ref.state)
    assert (new.newton_iterations, new.corrector_steps, new.n_dropped) == \
        (ref.newton_iterations, ref.corrector_steps, ref.n_dropped)


@pytest.mark.parametrize("kw", [{}, {"twist": False}, {"belt_vibration": 2e-4, "belt_vibration_band": (1.0, 5.0)}])
def test_compiled_belt_step_equal_to_general_path(kw):
    """_kernels.belt_step (constraints, predictor, Newton, correctors, commit and contact update in one call)
    against the general path of BeltSimulation.advance (stepper.step per corrector attempt, the contact update
    called from Python), with and without twist and with a vibrating belt."""
    new = _belt_run(300, **kw)
    assert new._compiled_step
    with pytest.MonkeyPatch.context() as mp:
        _general_path(mp)
        ref = _belt_run(300, **kw)
    assert new.corrector_steps > 0 and np.any(new.state == 2)
    _close(new.trace_array(), ref.trace_array())
    for k in ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist"):
        _close(getattr(new.rod, k), getattr(ref.rod, k), err_msg=k)
    np.testing.assert_array_equal(new.state, ref.state)
    assert (new.newton_iterations, new.corrector_steps, new.n_dropped, new.steps) == \
        (ref.newton_iterations, ref.corrector_steps, ref.n_dropped, ref.steps)


def test_belt_contacts_kernel_equal_to_reference():
    """_kernels.belt_contacts against the NumPy contact update, on states with several nodes on the belt: some
    move with it (they and those before them stick), some are pulled up (freed)."""
    sim = _belt_run(300)
    rng = np.random.default_rng(0)
    n = sim.rod.n_nodes
    checked = {"stuck": 0, "freed": 0}
    for _ in range(20):
        state = sim.state.copy()
        cand = np.flatnonzero(state[: n - sim.n_inj] != 2)
        on = rng.choice(cand, size=min(4, cand.size), replace=False)
        state[on] = 1
        v = sim.rod.v.copy()
        slow = on[rng.random(on.size) < 0.5]
        v[slow, 0] = sim.p.belt_speed
        v[slow, 1] = sim.belt_lateral_speed(sim.t)
        runs = []
        for impl in ("kernel", "reference"):
            s2 = BeltSimulation.__new__(BeltSimulation)
            s2.__dict__.update(sim.__dict__)
            s2.state = state.copy()
            s2.rod = sim.rod.__class__.__new__(sim.rod.__class__)
            s2.rod.__dict__.update({k: (val.copy() if isinstance(val, np.ndarray) else val)
                                    for k, val in sim.rod.__dict__.items()})
            s2.rod.v = v.copy()
            s2.rod.x[on, 2] = s2.mat.radius
            (s2._update_contacts() if impl == "kernel" else _update_contacts_reference(s2))
            runs.append(s2)
        k, r = runs
        np.testing.assert_array_equal(k.state, r.state)
        np.testing.assert_array_equal(k.rod.v, r.rod.v)
        np.testing.assert_array_equal(k.rod.x, r.rod.x)
        checked["stuck"] += int(np.sum((k.state == 2) & (state == 1)))
        checked["freed"] += int(np.sum((k.state == 0) & (state == 1)))
    assert checked["stuck"] > 0 and checked["freed"] > 0, checked


def test_free_pattern_kernel_equal_to_reference():
    fixed = np.random.default_rng(1).random(83) < 0.4
    pos, free, is_theta = K.free_pattern(fixed)
    np.testing.assert_array_equal(free, np.flatnonzero(~fixed))
    np.testing.assert_array_equal(pos[free], np.arange(free.size))
    assert np.all(pos[fixed] == -1)
    np.testing.assert_array_equal(is_theta, free % 4 == 3)


def test_new_contacts_kernel_equal_to_reference():
    rng = np.random.default_rng(2)
    state = rng.integers(0, 3, 40).astype(np.int8)
    x = rng.normal(size=(40, 3)) * 1e-3
    got = K.new_contacts(state, x, 2e-4, 37)
    np.testing.assert_array_equal(got, np.flatnonzero((state[:37] == 0) & (x[:37, 2] <= 2e-4)))
    assert got.size > 0


def test_belt_constraints_equal_to_reference_builder():
    sim = _belt_run(300)
    assert np.any(sim.state == 2)
    sim.state[sim.rod.n_nodes // 2] = 1  # also a vertically constrained node
    a, b = sim._constraints(0.01), _constraints_reference(sim, 0.01)
    np.testing.assert_array_equal(a.fixed, b.fixed)
    np.testing.assert_array_equal(a.value, b.value)


def _cantilever_dynamic(n_steps, twist):
    rod = straight_rod([0, 0, 0], [1, 0, 0], 0.05, 30, material=MAT, clamp_offset=True, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    f = np.zeros((rod.n_nodes, 3))
    f[-1] = [0.0, 2e-4, -1e-4]
    tq = np.zeros(rod.n_edges)
    tq[-1] = 2e-6
    loads = Loads(force=f, torque=tq, moments=[EndMoment(edge=rod.n_edges - 1, axis=np.array([0.0, 1.0, 0.0]),
                                                         moment=1e-5)])
    st = NewtonSettings(force_tol=1e-9 * MAT.EI / 0.05 ** 2, twist=twist)
    env = Environment(gravity=9.81, damping=5.0)
    iters = []
    for _ in range(n_steps):
        rep = step(rod, 2e-3, constraints=c, env=env, settings=st, loads=loads)
        assert rep.status == "converged", rep.message
        iters.append(rep.iterations)
    return rod, iters


@pytest.mark.parametrize("twist", [True, False])
def test_cantilever_dynamics_equal_to_reference_path(reference_path, twist):
    new, it_new = _cantilever_dynamic(60, twist)
    with reference_path:
        ref, it_ref = _cantilever_dynamic(60, twist)
    assert it_new == it_ref
    assert np.abs(new.x[-1, 1:]).max() > 1e-4  # the tip moved off the axis
    for k in ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist"):
        _close(getattr(new, k), getattr(ref, k), err_msg=k)


def test_static_solve_equal_to_reference_path(reference_path):
    def run():
        rod = straight_rod([0, 0, 0], [1, 0, 0], 0.1, 30, material=MAT, clamp_offset=True, d1=[0, 0, 1])
        c = Constraints.for_rod(rod)
        c.clamp_start(rod)
        rep = solve_static(rod, constraints=c, env=Environment(gravity=9.81),
                           settings=NewtonSettings(force_tol=1e-9), load_steps=5)
        assert rep.status == "converged", rep.message
        return rod, rep.iterations
    new, it_new = run()
    with reference_path:
        ref, it_ref = run()
    assert it_new == it_ref and it_new > 2
    assert new.x[-1, 2] < -1e-3  # it sagged
    _close(new.x, ref.x)
    _close(new.theta, ref.theta)


@pytest.mark.parametrize("per_edge", [True, False])
def test_assemble_skip_fixed_equal_at_free_dofs(per_edge):
    """assemble(skip_fixed=True) (edges and joints with every DOF held left out, joints whose three nodes are held
    reduced to their two angles' entries) against skip_fixed=False on a belt state with stuck nodes, off the
    frames' base state: gradient at the free DOFs and the banded Hessian over them equal to 1e-12 relative."""
    sim = _belt_run(350)
    rod = sim.rod
    fixed = sim._constraints(0.01).fixed.copy()
    # besides the belt's stuck nodes, a held block in the free span: nodes c..c+4 held, their edges' angles free
    # but one, so that joints with both angles free and with one angle free take the angle-only path
    c = rod.n_nodes // 2
    assert not fixed[4 * c: 4 * c + 20].any()
    for i in range(c, c + 5):
        fixed[4 * i: 4 * i + 3] = True
    fixed[4 * (c + 2) + 3] = True
    pos, free, is_theta = K.free_pattern(fixed)
    n, ne = rod.n_nodes, rod.n_edges
    held = np.array([fixed[4 * i: 4 * i + 3].all() for i in range(n)])
    angle_only = [i for i in range(1, ne)
                  if held[i - 1: i + 2].all() and (pos[4 * i - 1] >= 0 or pos[4 * i + 3] >= 0)]
    assert len(angle_only) >= 4 and not held.all()
    rng = np.random.default_rng(5)
    q = rod.q() + 1e-6 * rng.normal(size=rod.n_dofs)
    q[3::4] += 0.05 * rng.normal(size=ne)  # twisting and bending moments at the angles well above roundoff
    m = rod.material
    # the belt rod's averaged bending form, or the per-edge form with the joints' rest curvatures on both edges
    kre = np.column_stack([rod.kappa1_rest, rod.kappa2_rest] * 2) if per_edge else np.zeros((0, 4))
    out = {}
    for skip in (True, False):
        w = [np.empty((n, 3)), np.empty(ne), np.empty((ne, 3)), np.empty((ne, 3)), np.empty((ne, 3)), np.empty(n),
             np.empty(rod.n_dofs), np.empty((2 * K.BAND + 1, free.size)), np.empty(3), np.empty((ne, 3))]
        K.evaluate(q, rod.d1, rod.tangent, rod.ref_twist, rod.l_rest, rod.l_vor, rod.kappa1_rest, rod.kappa2_rest,
                   rod.twist_rest, kre, m.EA, m.EI, m.GJ, pos, np.empty(0, dtype=np.int64), np.zeros((0, 3)),
                   np.zeros(0), 1.0, *w, True, skip)
        assert np.abs(w[9]).max() > 0  # off the base state: the holonomy terms are present
        out[skip] = (w[6][free], w[7])
    # angles [N m] and positions [N] each on their own scale; the Hessian scaled by its diagonal, so that the
    # angle-angle entries (GJ / l, 1e7 times smaller than EA / l) are checked to 1e-12 too
    ga, gb = out[True][0], out[False][0]
    for sel in (is_theta, ~is_theta):
        np.testing.assert_allclose(ga[sel], gb[sel], rtol=0, atol=1e-12 * np.abs(gb[sel]).max())
    d = np.sqrt(np.abs(out[False][1][K.BAND]))
    assert d.min() > 0
    scale = np.zeros_like(out[False][1])
    for k in range(K.BAND + 1):
        scale[K.BAND + k, : free.size - k] = d[: free.size - k] * d[k:]
    ok = scale > 0
    np.testing.assert_allclose(out[True][1][ok] / scale[ok], out[False][1][ok] / scale[ok], rtol=0, atol=1e-12)
    # the angle-only joints' entries are a visible part of the result
    th = [pos[4 * i + 3] for i in angle_only if pos[4 * i + 3] >= 0]
    assert np.abs(gb[th]).max() > 1e-3 * np.abs(gb[is_theta]).max()


def test_belt_predictor_history():
    """The belt's extrapolated predictor q0 + h (2 u0 - u_prev): u_prev is the start velocity of the step just
    taken, and none (plain predictor q0 + h u0) after a step that injected a node or dropped nodes."""
    sim = _belt_run(0)
    kept = reset = 0
    for _ in range(200):
        u0, n, dropped = sim.rod.qdot(), sim.rod.n_nodes, sim.n_dropped
        ok, msg = sim.advance()
        assert ok, msg
        if sim.rod.n_nodes != n or sim.n_dropped != dropped:
            assert sim.u_prev is None
            reset += 1
        else:
            np.testing.assert_array_equal(sim.u_prev, u0)
            np.testing.assert_array_equal(sim._predictor_velocity(sim.rod.qdot()), 2.0 * sim.rod.qdot() - u0)
            kept += 1
    assert kept > 100 and reset > 3

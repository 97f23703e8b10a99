"""DER time stepping: implicit Euler dissipation of free vibration, its order in dt, step cutting."""
import numpy as np
import pytest
from scipy.linalg import eig_banded, solve_banded

from solvers.der import (Constraints, Environment, Loads, NewtonSettings, RodMaterial, elastic_hessian_banded,
                         solve_static, step, straight_rod)
from solvers.der import _kernels as K

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)
L, N = 0.01, 10
TOL = 1e-9 * MAT.EI / L ** 2


def _deflected_cantilever():
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, N, material=MAT, clamp_offset=True, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    f = np.zeros((rod.n_nodes, 3))
    f[-1, 2] = -1e-4
    solve_static(rod, constraints=c, env=Environment(gravity=0.0), loads=Loads(force=f),
                 settings=NewtonSettings(force_tol=TOL))
    return rod, c


def _first_mode_omega():
    """Discrete first bending frequency [rad/s] from the banded generalised eigenproblem K v = w^2 M v."""
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, N, material=MAT, clamp_offset=True, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    _, ab, free = elastic_hessian_banded(rod, fixed=c.fixed)
    # symmetric scaling by M^(-1/2) keeps the band
    s = 1.0 / np.sqrt(rod.mass[free])
    low = ab[K.BAND:].copy()
    for d in range(low.shape[0]):
        low[d, : free.size - d] *= s[d:] * s[: free.size - d]
    return np.sqrt(eig_banded(low, lower=True, eigvals_only=True, select="i", select_range=(0, 0))[0])


def _energy_after(rod, c, dt, tend):
    st = NewtonSettings(force_tol=TOL)
    env = Environment(gravity=0.0)
    e0 = rod.elastic_energies().sum()
    for _ in range(int(round(tend / dt))):
        rep = step(rod, dt, constraints=c, env=env, settings=st)
        assert rep.status == "converged", rep.message
    return (rod.elastic_energies().sum() + rod.kinetic_energy()) / e0


def test_free_vibration_energy_loss_matches_implicit_euler_and_is_first_order_in_dt():
    """Undamped, released from a static tip deflection (mostly mode 1): after one period T the energy
    ratio follows implicit Euler's (1 + (w1 dt)^2)^(-T/dt) within 5 %, the dissipation falls as dt shrinks,
    and -ln(E/E0) halves with dt (observed order in [1.8, 2.2] for the ratio -> first order)."""
    w1 = _first_mode_omega()
    T = 2 * np.pi / w1
    logs = []
    for m in (40, 80, 160):
        rod, c = _deflected_cantilever()
        ratio = _energy_after(rod, c, T / m, T)
        model = (1 + (w1 * T / m) ** 2) ** (-m)
        assert ratio == pytest.approx(model, rel=0.05)
        logs.append(-np.log(ratio))
    assert logs[0] > logs[1] > logs[2] > 0
    r = np.array(logs[:-1]) / np.array(logs[1:])
    assert np.all((r > 1.8) & (r < 2.2)), r


def test_first_mode_frequency_matches_euler_bernoulli():
    """w1 = 1.875^2 sqrt(EI / (rho A L^4)) within 2 % at 10 segments (lumped mass)."""
    theory = 1.8751 ** 2 * np.sqrt(MAT.EI / (MAT.density * MAT.area * L ** 4))
    assert _first_mode_omega() == pytest.approx(theory, rel=0.02)


def test_step_is_cut_and_retried_then_fails_with_a_clear_status():
    rod, c = _deflected_cantilever()
    env = Environment(gravity=9.81)
    x0 = rod.x.copy()
    # one Newton iteration is never enough from a far predictor: cut until it is, or fail
    rep = step(rod, 1e-2, constraints=c, env=env, settings=NewtonSettings(force_tol=TOL, max_iter=1, max_cuts=0))
    assert rep.status == "failed"
    assert "Newton failed after 0 step cuts" in rep.message and "residual" in rep.message
    np.testing.assert_array_equal(rod.x, x0)  # left at the start of the step
    # a strongly nonlinear step (1000 g) needs several halvings with 4 iterations per attempt
    rep = step(rod, 1e-2, constraints=c, env=Environment(gravity=9.81e3),
               settings=NewtonSettings(force_tol=TOL, max_iter=4, max_cuts=8))
    assert rep.status == "converged" and rep.cuts >= 1
    assert np.all(np.isfinite(rod.x)) and rod.x[-1, 2] < x0[-1, 2]


def test_prescribed_motion_reaches_target_and_damping_removes_energy():
    """Constrained DOFs land exactly on their prescribed values; with damping c the kinetic energy of a
    rod moved rigidly decays like exp(-2 c t) to within implicit Euler's O(c dt)."""
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, N, material=MAT, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.fix_node(rod, 0, position=[0.0, 0.0, 1e-4])
    st = NewtonSettings(force_tol=TOL)
    rep = step(rod, 1e-3, constraints=c, env=Environment(gravity=0.0), settings=st)
    assert rep.status == "converged"
    np.testing.assert_array_equal(rod.x[0], [0.0, 0.0, 1e-4])
    # free rigid translation with damping
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, N, material=MAT, d1=[0, 0, 1])
    rod.v[:] = [0.0, 0.01, 0.0]
    cdamp, dt, nst = 20.0, 1e-4, 200
    free = Constraints.for_rod(rod)
    k0 = rod.kinetic_energy()
    for _ in range(nst):
        step(rod, dt, constraints=free, env=Environment(gravity=0.0, damping=cdamp), settings=st)
    assert rod.kinetic_energy() / k0 == pytest.approx((1 + cdamp * dt) ** (-2 * nst), rel=1e-6)
    assert rod.kinetic_energy() / k0 == pytest.approx(np.exp(-2 * cdamp * nst * dt), rel=5 * cdamp * dt * 2 * nst * cdamp * dt)

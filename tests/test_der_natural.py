"""Natural curvature: orientation of the rest curvature relative to the material frame and at the nozzle.

SI S7: the injector keeps the material frame fixed "such that the natural curvature is aligned to the belt
velocity". In solvers.der the rest curvature is kappa1_rest along m1, the injector holds m1 = +x and the
belt moves along +x, so a rod hanging from the nozzle must curl towards +x, in the x-z plane.
"""
import math

import numpy as np
import pytest

from solvers.der import Constraints, Environment, NewtonSettings, RodMaterial, solve_static, straight_rod
from solvers.der.belt import BeltParams, BeltSimulation


def _hanging_curved_rod(kappa_n, d1, n_edges=40, arc_angle=1.2):
    """A rod along +z (node 0 at the bottom, as in the belt model), its top 3 nodes and 2 edges clamped
    like the injector, zero gravity, relaxed statically with the rest curvature switched on gradually."""
    mat = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5, kappa_n=kappa_n)
    rod = straight_rod([0, 0, 0], [0, 0, 1], arc_angle / kappa_n, n_edges, material=mat, d1=d1)
    rod.set_natural_curvature(kappa_n)
    c = Constraints.for_rod(rod)
    n = rod.n_nodes
    for i in range(n - 3, n):
        c.fix_node(rod, i, position=rod.x[i].copy())
    for j in range(n - 3, n - 1):
        c.fix_edge(rod, j, 0.0)
    rep = solve_static(rod, constraints=c, env=Environment(gravity=0.0), settings=NewtonSettings(force_tol=1e-9),
                       load_steps=10, continue_rest_curvature=True)
    return rod, rep


@pytest.mark.parametrize("phi", [0.0, 0.7])
def test_rest_curvature_curls_the_rod_towards_m1_on_an_exact_circle(phi):
    """Free part: in the plane (t, m1_clamp) to 1e-12 m, on a circle to 1e-10 relative, radius the exact
    discrete value dl / (2 sin(kappa_n dl / 2)) to 1e-9 relative, centre on the +m1 side, and m1 points
    to the centre along the whole arc (cosine > 1 - 1e-9)."""
    kappa_n = 20.9  # 1/m, kappa_n_bar = 0.69 at L_gb = 3.3 cm
    d1 = np.array([math.cos(phi), math.sin(phi), 0.0])
    rod, rep = _hanging_curved_rod(kappa_n, d1)
    assert rep.status.value == "converged", rep.message
    n = rod.n_nodes
    x = rod.x[:n - 2]  # free nodes plus the lowest clamped one
    normal = np.cross(d1, [0.0, 0.0, 1.0])
    assert np.abs(x @ normal).max() < 1e-12
    u, z = x @ d1, x[:, 2]
    cu, cz, cc = np.linalg.lstsq(np.c_[2 * u, 2 * z, np.ones_like(u)], u ** 2 + z ** 2, rcond=None)[0]
    R = math.sqrt(cc + cu ** 2 + cz ** 2)
    assert np.abs(np.hypot(u - cu, z - cz) - R).max() < 1e-10 * R
    dl = rod.l_rest[0]
    assert R == pytest.approx(dl / (2 * math.sin(0.5 * kappa_n * dl)), rel=1e-9)
    assert cu > 0.99 * R  # centre on the +m1 side of the clamp line u = 0
    m1, _ = rod.material_frames()
    mid = 0.5 * (x[1:] + x[:-1])
    inward = np.c_[cu - mid @ d1, cz - mid[:, 2]]
    inward /= np.linalg.norm(inward, axis=1)[:, None]
    cosines = np.sum(np.c_[m1[:n - 3] @ d1, m1[:n - 3, 2]] * inward, axis=1)
    assert cosines.min() > 1 - 1e-9


def test_injector_keeps_the_natural_curvature_along_the_belt_velocity():
    """In the belt model the injected joints carry kappa1_rest = +2 tan(kappa_n dl / 2) and the clamped
    edges keep m1 = +x (= belt velocity direction), which by the test above curls the rod towards +x."""
    mat = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5, kappa_n=20.9)
    p = BeltParams(height=0.1, speed=0.023, belt_speed=0.01, dl=4e-3, dt=1e-2, stick_speed=1e-3, alpha=1.0)
    sim = BeltSimulation(mat, p)
    n0 = sim.rod.n_nodes
    for _ in range(60):
        ok, msg = sim.advance()
        assert ok, msg
    rod = sim.rod
    assert rod.n_nodes + sim.n_dropped > n0  # nodes were injected
    expected = 2 * math.tan(0.5 * 20.9 * p.dl)
    np.testing.assert_allclose(rod.kappa1_rest[-6:-1], expected, rtol=1e-12)
    np.testing.assert_array_equal(rod.kappa2_rest[-6:-1], 0.0)
    m1, _ = rod.material_frames()
    np.testing.assert_allclose(m1[-2:], [[1.0, 0.0, 0.0]] * 2, atol=1e-12)

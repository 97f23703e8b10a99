"""solvers.perversion.frame: the force-anchored centreline (long orbits) against the frame ODE (short orbits)."""
import numpy as np

import solvers.perversion as pv
from solvers.perversion.frame import reconstruct_centreline_anchored


def test_anchored_centreline_matches_the_frame_ode_up_to_a_rotation_about_the_axis():
    p = pv.RodParams(kappa_hat=1.0, A=1.0, Gamma=0.75)
    o = pv.solve_bvp_orbit(p, T=0.9 * p.T_c)
    o = pv.solve_bvp_orbit(p, T=0.6 * p.T_c, guess=o)
    a = pv.reconstruct_centreline(o, n=2001)
    b = reconstruct_centreline_anchored(o, n=2001)
    np.testing.assert_allclose(b.s, a.s, atol=1e-12)
    i0 = len(a.s) // 2
    Q = b.R[i0] @ a.R[i0].T                     # a rotation about e3
    np.testing.assert_allclose(Q[2], [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(a.x @ Q.T, b.x, atol=1e-6)       # measured 3.5e-8
    np.testing.assert_allclose(np.einsum("ij,njk->nik", Q, a.R), b.R, atol=1e-6)
    # the lab force is T e3 by construction; the ODE frame reaches 1e-10 on this short orbit
    assert np.max(np.abs(b.F_lab - [0.0, 0.0, o.T])) < 1e-9
    np.testing.assert_allclose(b.axial_advance()[-1], o.helix.tau / o.helix.lam, atol=1e-8)

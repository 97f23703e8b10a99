"""A 1 m rod hanging far beyond L_gb (L/L_gb ~ 30): the DER static solve must converge from the straight
state, and its tip must converge to the extensible-elastica BVP reference (solvers.closed_forms).

Measured (dl = L/(N - 1/2)): tip error / L = 6.5e-2, 2.8e-2, 1.16e-2, 4.4e-3 at N = 10, 20, 40, 80
(about first order: the clamp boundary layer sqrt(EI/qL) ~ 1 cm is under-resolved at these N).
"""
import numpy as np
import pytest

from coilbench.backends.der import run_cantilever
from coilbench.scene import load_scene
from solvers.closed_forms import hanging_cantilever_tip

L, E, R0, RHO = 1.0, 1.3e6, 1.6e-3, 1180.0


def _tip(n):
    sc = load_scene("cantilever", {"rod.length": L, "rod.radius": R0, "rod.young": E, "rod.density": RHO,
                                   "numerics.dl": L / (n - 0.5)})
    r = run_cantilever(sc)
    assert r.status.value == "ok", r.message
    return np.array([r.positions[-1, 0], r.positions[-1, 2]])


def test_reference_matches_small_deflection_closed_form():
    # a short stiff rod: the BVP must give q L^4 / 8 EI
    Ls = 0.01
    tip = hanging_cantilever_tip(length=Ls, radius=R0, young=E, density=RHO)
    q = RHO * np.pi * R0 ** 2 * 9.81
    EI = E * np.pi * R0 ** 4 / 4
    assert -tip[1] == pytest.approx(q * Ls ** 4 / (8 * EI), rel=2e-3)


def test_hanging_cantilever_converges_to_elastica():
    ref = hanging_cantilever_tip(length=L, radius=R0, young=E, density=RHO)
    errs = [np.linalg.norm(_tip(n) - ref) / L for n in (20, 40, 80)]
    assert errs[0] < 0.035 and errs[1] < 0.015 and errs[2] < 0.006, errs
    assert errs[1] < errs[0] / 1.8 and errs[2] < errs[1] / 1.8, errs  # at least ~first order

"""MuJoCo 4.x cantilever: the static sag against closed forms, first-order convergence in dl."""
from __future__ import annotations

import math

import numpy as np
import pytest

import mujoco  # noqa: E402  (tests/conftest.py collects this file only with the matching MuJoCo major)

from coilbench.analysis import cantilever_analysis  # noqa: E402
from coilbench.mujoco.cantilever import run_cantilever  # noqa: E402
from coilbench.mujoco.settings import derive_settings  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402


def elastica_tip_sag(length, q, EI):
    """Tip sag [m] of a clamped inextensible elastica under a uniform load q [N/m] (scipy solve_bvp).

    theta'' = -(q/EI)(L - s) cos(theta), theta(0) = 0, theta'(L) = 0; sag = int_0^L sin(theta) ds."""
    from scipy.integrate import solve_bvp
    s = np.linspace(0.0, length, 201)

    def f(s, y):
        return np.vstack([y[1], -(q / EI) * (length - s) * np.cos(y[0]), np.sin(y[0])])

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2]])

    sol = solve_bvp(f, bc, s, np.zeros((3, s.size)), tol=1e-10, max_nodes=100000)
    assert sol.success, sol.message
    return float(sol.sol(length)[2])


def test_small_deflection_sag_converges_at_first_order_to_qL4_8EI():
    errs = []
    for n in (10, 20, 40):
        sc = load_scene("cantilever", {"numerics.dl": 0.01 / n})
        r = run_cantilever(derive_settings(sc))
        assert r["settled"] and r["max_strain"] < 1e-3
        errs.append(cantilever_analysis(sc, r["tip_deflection_m"])["tip_deflection_rel_error"])
    errs = np.array(errs)
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all((orders > 0.9) & (orders < 1.2)), (errs, orders)       # measured 1.09, 1.05
    richardson = 2 * errs[-1] - errs[-2]
    assert abs(richardson) < 2e-3, errs                                    # measured 8e-4
    assert abs(errs[-1]) < 0.02                                            # measured -1.7 % at L/40


def test_large_deflection_sag_matches_the_elastica():
    sc = load_scene("cantilever", {"rod.length": 0.16, "numerics.dl": 2e-3, "numerics.dt": 1e-2,
                                     "run.duration": 20.0})
    r = run_cantilever(derive_settings(sc))
    assert r["settled"]
    q = sc["rod.density"] * math.pi * sc["rod.radius"] ** 2 * 9.81
    EI = sc["rod.young"] * math.pi * sc["rod.radius"] ** 4 / 4
    ref = elastica_tip_sag(0.16, q, EI)
    assert ref > 0.1                                      # large deflection: sag is most of L
    assert r["tip_deflection_m"] == pytest.approx(ref, rel=0.02)     # measured -0.7 % at L/80

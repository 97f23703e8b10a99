"""The six-dimensional static Kirchhoff system of a rod with intrinsic curvature.

Units. The static equations are scale invariant (thesis 2.3), so this module works in
scaled units with an arbitrary length unit L chosen by the caller:

* arclength s, positions x: [L];
* curvatures kappa_i, kappa_hat: [1/L];
* forces F_i: [E I1 / L^2], i.e. a physical force divided by the bending stiffness E I1 and
  multiplied by L^2; written [1/L^2] below;
* moments M_i: [E I1 / L], written [1/L].

State vector X = (F1, F2, F3, kappa1, kappa2, kappa3), components in the director frame
(d1, d2, d3), d3 the tangent, intrinsic curvature kappa_hat along d1 (thesis 3.1), constitutive
law M = (kappa1 - kappa_hat) d1 + A kappa2 d2 + Gamma kappa3 d3 (2.21). Arrays of states have
shape (6,) or (6, n) (column per point, the layout of ``scipy.integrate.solve_bvp``).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from .._checks import check_number as _check_number


class PerversionInputError(ValueError):
    """Bad input to solvers.perversion, raised before any work starts.

    Message shape: ``"NAME: must be RANGE [UNIT], got VALUE"``.
    """


check_number = partial(_check_number, error=PerversionInputError, lo_open=True)
"""The solvers' input check, raising PerversionInputError; the lower bound is open unless lo_open=False."""


@dataclass(frozen=True, kw_only=True)
class RodParams:
    """Material parameters of the scaled rod.

    kappa_hat: intrinsic curvature along d1 [1/L], > 0.
    A: bending-stiffness ratio I2/I1 [-], > 0 (1 for a circular section).
    Gamma: twist-to-bending stiffness ratio mu J/(E I1) [-], in (0, 1] (1/(1+sigma) for a circular
        section, sigma the Poisson ratio).
    """
    kappa_hat: float = 1.0
    A: float = 1.0
    Gamma: float = 0.75

    def __post_init__(self):
        object.__setattr__(self, "kappa_hat", check_number("kappa_hat", self.kappa_hat, "1/L", 0.0, None))
        object.__setattr__(self, "A", check_number("A", self.A, "-", 0.0, 1e3))
        object.__setattr__(self, "Gamma", check_number("Gamma", self.Gamma, "-", 0.0, 1.0))

    @property
    def T_c(self) -> float:
        """Critical tension kappa_hat^2 / Gamma [1/L^2]: above it the rod stays straight."""
        return self.kappa_hat ** 2 / self.Gamma


def rhs(X: np.ndarray, p: RodParams) -> np.ndarray:
    """dX/ds of the static system (3.7-3.12). X: (6,) or (6, n). Returns the same shape."""
    F1, F2, F3, k1, k2, k3 = X
    A, G, kh = p.A, p.Gamma, p.kappa_hat
    return np.array([
        F2 * k3 - F3 * k2,
        F3 * k1 - F1 * k3,
        F1 * k2 - F2 * k1,
        F2 + (A - G) * k2 * k3,
        (-F1 - (1.0 - G) * k1 * k3 + kh * k3) / A,
        ((1.0 - A) * k1 * k2 - kh * k2) / G,
    ])


def jacobian(X: np.ndarray, p: RodParams) -> np.ndarray:
    """d rhs / dX. X: (6,) -> (6, 6); X: (6, n) -> (6, 6, n) (the solve_bvp ``fun_jac`` layout)."""
    X = np.asarray(X, dtype=float)
    F1, F2, F3, k1, k2, k3 = X
    A, G, kh = p.A, p.Gamma, p.kappa_hat
    z = np.zeros_like(F1)
    o = np.ones_like(F1)
    J = np.array([
        [z, k3, -k2, z, -F3, F2],
        [-k3, z, k1, F3, z, -F1],
        [k2, -k1, z, -F2, F1, z],
        [z, o, z, z, (A - G) * k3, (A - G) * k2],
        [-o / A, z, z, -(1.0 - G) * k3 / A, z, (kh - (1.0 - G) * k1) / A],
        [z, z, z, (1.0 - A) * k2 / G, ((1.0 - A) * k1 - kh) / G, z],
    ])
    return J


def first_integrals(X: np.ndarray, p: RodParams) -> np.ndarray:
    """The first integrals (3.4-3.6): I1 (Hamiltonian), I2 = |F|^2, I3 = F.M.

    X: (6,) or (6, n). Returns (3,) or (3, n); units [1/L^2], [1/L^4], [1/L^3].
    I1 uses kappa1^2, not (kappa1 - kappa_hat)^2 (the latter is not conserved).
    """
    F1, F2, F3, k1, k2, k3 = X
    A, G, kh = p.A, p.Gamma, p.kappa_hat
    I1 = k1 ** 2 + A * k2 ** 2 + G * k3 ** 2 + 2.0 * F3
    I2 = F1 ** 2 + F2 ** 2 + F3 ** 2
    I3 = F1 * (k1 - kh) + A * F2 * k2 + G * F3 * k3
    return np.array([I1, I2, I3])


# Reversing symmetries: X(-s) = R X(s) maps solutions to solutions.
R1 = np.diag([-1.0, -1.0, 1.0, 1.0, 1.0, -1.0])  # (F1, F2, kappa3) -> -(F1, F2, kappa3); the perversion's
R2 = np.diag([1.0, -1.0, 1.0, 1.0, -1.0, 1.0])   # (F2, kappa2) -> -(F2, kappa2)
S12 = R1 @ R2                                      # ordinary symmetry s -> s: (F1, kappa2, kappa3) flip


def reflect_R1(s: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extend a half orbit on s in [0, S] (X shape (6, n), s[0] = 0) to [-S, S] by R1.

    Returns (s_full (2n-1,), X_full (6, 2n-1)).
    """
    s = np.asarray(s, float)
    X = np.asarray(X, float)
    s_full = np.concatenate([-s[:0:-1], s])
    X_full = np.concatenate([(R1 @ X[:, :0:-1]), X], axis=1)
    return s_full, X_full


def generic_rhs(X: np.ndarray, *, kappa_u: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
    """Slow reference: the balance laws written with cross products, for any intrinsic twist vector.

    F' + kappa x F = 0 and M' + kappa x M + d3 x F = 0 in body components, with
    M = diag(stiffness) (kappa - kappa_u). X: (6,); kappa_u: (3,) [1/L]; stiffness: (3,) [-]
    (1, A, Gamma). Used to check :func:`rhs` and the helical-spring fixed points.
    """
    F = np.asarray(X[:3], float)
    k = np.asarray(X[3:], float)
    c = np.asarray(stiffness, float)
    M = c * (k - np.asarray(kappa_u, float))
    dF = -np.cross(k, F)
    dM = -np.cross(k, M) - np.cross([0.0, 0.0, 1.0], F)
    return np.concatenate([dF, dM / c])

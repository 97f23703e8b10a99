"""Spring characteristics: a perversion (thesis 3.39-3.45) and an intrinsically helical rod with non-rotating ends
(3.46-3.52). EQUATIONS.md A.10-A.11.

These functions are in *physical* units: bending stiffness EI1 [N m^2], curvatures [1/m], tension [N]; d is the
axial length between two material points as a fraction of their arclength separation [-].

Perversion: two material points that coincide on the multiply covered ring (one circumference 2 pi/kappa_hat
apart) are separated axially by d L, L = 2 pi/kappa_hat, with d = tau/lambda; eliminating kappa with the ellipse and
the quartic gives T = h d / (1 - (1 - Gamma) d^2)^2, h = Gamma kappa_hat^2 EI1 (the Hooke constant), and
T(1) = h/Gamma^2 = T_c. Its inverse map is kappa/kappa_hat = (1 - d^2)/(1 - (1 - Gamma) d^2).

Helical rod (intrinsic curvature kappa_hat d1 + tau0 d3), ends held against rotation so tau = tau0 stays fixed:
T = EI1 tau0 [kappa_hat/sqrt(1 - d^2) - tau0/d], d = tau0/sqrt(kappa^2 + tau0^2), from T = 0 at d0 = tau0/Lambda0
(Lambda0 = sqrt(kappa_hat^2 + tau0^2)) to infinity as d -> 1; Hooke constant h = EI1 Lambda0^4/kappa_hat^2.
(The thesis form (3.52) is OCR-garbled; this is our physical-unit derivation, see A.11.)
"""
from __future__ import annotations

import numpy as np

from .system import check_number


def _d_array(d, lo=0.0, hi=1.0, name="d"):
    d = np.asarray(d, float)
    if not np.all(np.isfinite(d)) or np.any(d < lo) or np.any(d > hi):
        bad = d[~(np.isfinite(d) & (d >= lo) & (d <= hi))].ravel()[0]
        check_number(name, bad, "-", lo, hi, lo_open=False)
    return d


def perversion_hooke_constant(*, kappa_hat: float, Gamma: float, EI1: float) -> float:
    """h = Gamma kappa_hat^2 EI1 [N]: T = h d + O(d^3) for a perversion spring."""
    kappa_hat = check_number("kappa_hat", kappa_hat, "1/m", 0.0, None)
    Gamma = check_number("Gamma", Gamma, "-", 0.0, 1.0)
    EI1 = check_number("EI1", EI1, "N m^2", 0.0, None)
    return Gamma * kappa_hat ** 2 * EI1


def perversion_spring_tension(d, *, kappa_hat: float, Gamma: float, EI1: float):
    """T(d) = h d/(1 - (1 - Gamma) d^2)^2 [N] for 0 <= d <= 1 (3.44)."""
    h = perversion_hooke_constant(kappa_hat=kappa_hat, Gamma=Gamma, EI1=EI1)
    d = _d_array(d)
    return h * d / (1.0 - (1.0 - Gamma) * d ** 2) ** 2


def perversion_spring_cubic(d, *, kappa_hat: float, Gamma: float, EI1: float):
    """The third-order law T = h [d + 2 (1 - Gamma) d^3] [N] (3.45)."""
    h = perversion_hooke_constant(kappa_hat=kappa_hat, Gamma=Gamma, EI1=EI1)
    d = _d_array(d)
    return h * (d + 2.0 * (1.0 - Gamma) * d ** 3)


def perversion_kappa_from_d(d, *, kappa_hat: float, Gamma: float):
    """Asymptotic curvature kappa(d) = kappa_hat (1 - d^2)/(1 - (1 - Gamma) d^2) [1/m]."""
    d = _d_array(d)
    return kappa_hat * (1.0 - d ** 2) / (1.0 - (1.0 - Gamma) * d ** 2)


def helical_spring_tension(d, *, kappa_hat: float, tau0: float, EI1: float):
    """T(d) = EI1 tau0 [kappa_hat/sqrt(1 - d^2) - tau0/d] [N], for d0 <= d < 1 (non-rotating ends)."""
    kappa_hat = check_number("kappa_hat", kappa_hat, "1/m", 0.0, None)
    tau0 = check_number("tau0", tau0, "1/m", 0.0, None)
    EI1 = check_number("EI1", EI1, "N m^2", 0.0, None)
    d0 = tau0 / np.hypot(kappa_hat, tau0)
    d = _d_array(d, d0 * (1 - 1e-12), 1.0)
    if np.any(d >= 1.0):
        check_number("d", float(np.max(d)), "-", d0, 1.0, lo_open=False, hi_open=True)
    return EI1 * tau0 * (kappa_hat / np.sqrt(1.0 - d ** 2) - tau0 / d)


def helical_spring_rest_fraction(*, kappa_hat: float, tau0: float) -> float:
    """d0 = tau0/Lambda0 [-], the unloaded axial fraction."""
    return tau0 / float(np.hypot(kappa_hat, tau0))


def helical_hooke_constant(*, kappa_hat: float, tau0: float, EI1: float) -> float:
    """h = EI1 Lambda0^4 / kappa_hat^2 [N]: T = h (d - d0) + O((d - d0)^2)."""
    kappa_hat = check_number("kappa_hat", kappa_hat, "1/m", 0.0, None)
    tau0 = check_number("tau0", tau0, "1/m", 0.0, None)
    EI1 = check_number("EI1", EI1, "N m^2", 0.0, None)
    return EI1 * (kappa_hat ** 2 + tau0 ** 2) ** 2 / kappa_hat ** 2


def helical_fixed_point(kappa: float, *, kappa_hat: float, tau0: float):
    """The helix (kappa, 0, tau0) of the intrinsically helical rod: state X (6,) in units EI1 = 1, with
    F = gamma tau0 (kappa, 0, tau0), gamma = kappa_hat/kappa - 1, and its axial tension gamma tau0 lambda [1/m^2]."""
    gamma = kappa_hat / kappa - 1.0
    X = np.array([gamma * tau0 * kappa, 0.0, gamma * tau0 ** 2, kappa, 0.0, tau0])
    return X, gamma * tau0 * float(np.hypot(kappa, tau0))

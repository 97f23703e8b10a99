"""Self-contact limits of a helical rod of diameter D (thesis 3.53-3.64, EQUATIONS.md A.12).

Lengths in the caller's unit [L] (D [L], kappa and tau [1/L]). Two constraints:

* the local bound kappa < 2/D (cross-sections do not overlap), for every point of an orbit;
* successive turns of a helix do not intersect: (kappa, tau) must lie to the left of the upper branch of the
  contact curve kappa(xi), tau(xi), xi in (pi, 2 pi) (3.63-3.64), which solves
  2 kappa^2 (1 - cos xi) + tau^2 xi^2 = D^2 (kappa^2 + tau^2)^2 and kappa^2 sin xi + tau^2 xi = 0.

The upper branch is xi in [xi_max, 2 pi), xi_max = 4.49341 (tan xi = xi) where kappa D is maximal (2.14554);
the corner where it meets kappa = 2/D is Maritan et al.'s optimal helix (pitch/radius = 2.512).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .helix import check_kappa, tau_from_kappa, tension_from_kappa
from .system import RodParams, check_number


def _g(xi):
    return 2.0 * (1.0 - np.cos(xi)) - xi * np.sin(xi)


def contact_curve(xi, D: float):
    """(kappa, tau) [1/L] of the helix whose successive turns touch, for xi in (pi, 2 pi) and diameter D [L]."""
    D = check_number("D", D, "L", 0.0, None)
    xi = np.asarray(xi, float)
    if np.any((xi <= math.pi) | (xi >= 2 * math.pi)):
        bad = xi[(xi <= math.pi) | (xi >= 2 * math.pi)].ravel()[0]
        check_number("xi", bad, "rad", math.pi, 2 * math.pi, hi_open=True)
    g = _g(xi)
    den = D * (xi - np.sin(xi))
    kappa = xi * np.sqrt(np.clip(g, 0.0, None)) / den
    tau = np.sqrt(np.clip(-xi * np.sin(xi) * g, 0.0, None)) / den
    return kappa, tau


def contact_residuals(kappa, tau, xi, D):
    """Residuals of (3.61) and (3.62) (should vanish on the contact curve)."""
    r1 = 2 * kappa ** 2 * (1 - np.cos(xi)) + tau ** 2 * xi ** 2 - D ** 2 * (kappa ** 2 + tau ** 2) ** 2
    r2 = kappa ** 2 * np.sin(xi) + tau ** 2 * xi
    return r1, r2


XI_MAX = brentq(lambda x: math.tan(x) - x, math.pi + 0.1, 1.5 * math.pi - 1e-9, xtol=1e-15)
"""xi where the contact curve has its largest kappa (tan xi = xi): the join of the two branches."""


@dataclass(frozen=True, kw_only=True)
class OptimalHelix:
    """The corner of the allowed region (contact curve meets kappa = 2/D), for D = 1.

    xi [rad]; kappa_D = kappa D [-] (= 2); tau_D = tau D [-]; pitch_over_radius = 2 pi tau/kappa [-].
    """
    xi: float
    kappa_D: float
    tau_D: float
    pitch_over_radius: float


def optimal_helix() -> OptimalHelix:
    """Maritan et al.'s optimal helix from the contact curve (expected pitch/radius 2.512)."""
    xi = brentq(lambda x: contact_curve(x, 1.0)[0] - 2.0, XI_MAX, 2 * math.pi - 1e-9, xtol=1e-15)
    k, t = contact_curve(xi, 1.0)
    k, t = float(k), float(t)
    return OptimalHelix(xi=xi, kappa_D=k, tau_D=t, pitch_over_radius=2 * math.pi * t / k)


def critical_diameter(p: RodParams) -> float:
    """D0 [L]: the diameter for which the optimal helix lies on the ellipse of asymptotic helices.

    D0 = (a^2 + Gamma b^2)/(kappa_hat a), a = kappa D = 2, b = tau D at the corner (about 2.24 for kappa_hat = 1,
    Gamma = 3/4, Fig. 3.7).
    """
    o = optimal_helix()
    a, b = o.kappa_D, o.tau_D
    return (a * a + p.Gamma * b * b) / (p.kappa_hat * a)


def upper_branch_tau(kappa, D: float):
    """tau [1/L] of the upper contact branch at curvature kappa, 0 < kappa D < 2.14554; helices with larger tau
    (more stretched) do not touch. Returns nan outside the branch."""
    D = check_number("D", D, "L", 0.0, None)
    kD_max = float(contact_curve(XI_MAX, 1.0)[0])
    out = []
    for k in np.atleast_1d(np.asarray(kappa, float)):
        kd = k * D
        if not (0.0 < kd < kD_max):
            out.append(np.nan)
            continue
        if kd < 1e-5:  # flat coil of pitch D: tau D = (kappa D)^2 / (2 pi) to leading order
            out.append(kd * kd / (2 * math.pi) / D)
            continue
        xi = brentq(lambda x: contact_curve(x, 1.0)[0] - kd, XI_MAX, 2 * math.pi - 1e-12, xtol=1e-15)
        out.append(float(contact_curve(xi, D)[1]))
    out = np.array(out)
    return out if np.ndim(kappa) else float(out[0])


def helix_allowed(kappa: float, tau: float, D: float) -> bool:
    """True if the helix (kappa, |tau|) of a rod of diameter D obeys both self-contact constraints."""
    if kappa >= 2.0 / D:
        return False
    tc = upper_branch_tau(kappa, D)
    return bool(np.isnan(tc) or abs(tau) >= tc)


@dataclass(frozen=True, kw_only=True)
class ContactLimit:
    """The self-contact limit of the perversion family for diameter D.

    kappa_max [1/L]: largest asymptotic curvature with an allowed asymptotic helix; tau_at [1/L]; T_min [1/L^2]:
    the tension there (from the quartic); by: 'contact curve', 'local bound' or 'optimal helix' (both at once).
    """
    D: float
    kappa_max: float
    tau_at: float
    T_min: float
    by: str


def contact_limit(p: RodParams, D: float) -> ContactLimit:
    """Largest allowed asymptotic curvature on the ellipse, and the minimum tension T_min, for diameter D [L].

    Walking along the ellipse from the straight rod (kappa -> 0, where tau/kappa -> inf: allowed) towards the
    ring, the asymptotic helix first leaves the allowed region either where the ellipse crosses the upper contact
    branch (found as a sign change of Gamma tau^2 + kappa (kappa - kappa_hat) along the branch, xi from 2 pi down)
    or at the local bound kappa = 2/D.
    """
    D = check_number("D", D, "L", 0.0, None)
    kh, G = p.kappa_hat, p.Gamma

    def inside(xi):  # < 0: the contact point is inside the ellipse, i.e. the ellipse helix is more stretched
        k, t = contact_curve(xi, D)
        return G * t * t + k * (k - kh)

    xs = np.linspace(2 * math.pi - 1e-9, XI_MAX, 20001)
    v = inside(xs)
    out = np.nonzero(v > 0)[0]
    k_cross = np.inf
    if out.size:
        i = out[0]
        xi = brentq(inside, xs[i], xs[i - 1], xtol=1e-15) if i > 0 else xs[0]
        k_cross = float(contact_curve(xi, D)[0])
    k_local = 2.0 / D
    kmax = min(k_cross, k_local)
    if kmax >= kh:
        kmax, by = kh * (1 - 1e-12), "ring"
    elif abs(k_cross - k_local) <= 1e-9 * kh:
        by = "optimal helix"
    else:
        by = "contact curve" if k_cross < k_local else "local bound"
    check_kappa(kmax, p)
    return ContactLimit(D=D, kappa_max=float(kmax), tau_at=float(tau_from_kappa(kmax, p)),
                        T_min=float(tension_from_kappa(kmax, p)), by=by)

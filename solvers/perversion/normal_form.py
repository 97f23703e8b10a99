"""Centre-manifold normal form near T_c (EQUATIONS.md A.9), as an approximation of the perversion.

With x = kappa3, the reduced dynamics at leading order is x'' = x(-psi + alpha x^2) with
psi = (kappa_hat^2/Gamma - T)/A and alpha = (4 - 3 Gamma)/(2A) (our derivation; the thesis coefficients
3.82-3.85 are only partly legible). Its fixed points +-sqrt(psi/alpha) approximate the asymptotic torsions and
its heteroclinic is x(s) = -x_inf tanh(sqrt(psi/2) s), sign chosen so that s -> +inf is the X- end, as in
:mod:`solvers.perversion.orbit`. Written with the exact tau of the quartic (psi -> alpha tau^2, the form
whose error vanishes linearly in kappa): kappa3(s) ~ -tau tanh(rho s/2), rho = tau sqrt((4 - 3 Gamma)/A).

For the thesis' A = 1 form with a quartic term, x'' = x(-psi + alpha x^2 + beta x'^2), the exact heteroclinic
satisfies (x')^2 = (psi - alpha x^2)/beta - (alpha/beta^2)[1 - exp(beta (x^2 - psi/alpha))];
:func:`heteroclinic_profile_beta` integrates it by quadrature for a given beta (beta is [U] in the thesis).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .helix import Helix, normal_form_rate
from .system import RodParams, check_number


@dataclass(frozen=True, kw_only=True)
class NormalFormCoefficients:
    """psi [1/L^2] (from the tension), alpha [-], x_inf = sqrt(psi/alpha) [1/L], rho = sqrt(2 psi) [1/L]."""
    psi: float
    alpha: float
    x_inf: float
    rho: float


def coefficients(T: float, p: RodParams) -> NormalFormCoefficients:
    """Leading-order normal-form coefficients at tension T (0 < T < T_c) [scaled units]."""
    T = check_number("T", T, "E I1/L^2", 0.0, p.T_c, hi_open=True)
    psi = (p.T_c - T) / p.A
    alpha = (4.0 - 3.0 * p.Gamma) / (2.0 * p.A)
    return NormalFormCoefficients(psi=psi, alpha=alpha, x_inf=math.sqrt(psi / alpha), rho=math.sqrt(2 * psi))


def kappa3_profile(s, h: Helix) -> np.ndarray:
    """kappa3(s) = -tau tanh(rho s/2), rho = tau sqrt((4 - 3 Gamma)/A) [1/L]; s (n,) [L]."""
    return -h.tau * np.tanh(0.5 * normal_form_rate(h) * np.asarray(s, float))


def kappa3_profile_from_tension(s, T: float, p: RodParams) -> np.ndarray:
    """The same profile with the normal-form fixed point x_inf = sqrt(psi/alpha) and rate sqrt(2 psi)."""
    c = coefficients(T, p)
    return -c.x_inf * np.tanh(0.5 * c.rho * np.asarray(s, float))


def heteroclinic_profile_beta(s, *, psi: float, alpha: float, beta: float) -> np.ndarray:
    """x(s) on the heteroclinic of x'' = x(-psi + alpha x^2 + beta x'^2), x(0) = 0, x -> -sqrt(psi/alpha) as
    s -> +inf, by integrating x' = -sqrt(q(x)) with q from the first integral (beta = 0: the tanh)."""
    psi = check_number("psi", psi, "1/L^2", 0.0, None)
    alpha = check_number("alpha", alpha, "-", 0.0, None)
    beta = float(beta)
    s = np.asarray(s, float)
    xinf = math.sqrt(psi / alpha)

    def q(x):
        # q = (alpha/beta^2) (e^u - 1 - u), u = beta (x^2 - psi/alpha), written without cancellation
        w = x * x - psi / alpha
        u = beta * w
        if abs(u) < 1e-3:
            return 0.5 * alpha * w * w * (1.0 + u / 3.0 + u * u / 12.0 + u ** 3 / 60.0)
        return alpha / beta ** 2 * (math.expm1(u) - u)

    sol = solve_ivp(lambda t, y: [-math.sqrt(max(q(y[0]), 0.0))], (0.0, float(np.max(np.abs(s)))), [0.0],
                    dense_output=True, rtol=1e-11, atol=1e-14 * xinf, method="DOP853")
    x = sol.sol(np.abs(s))[0]
    return np.where(s >= 0, x, -x)


def profile_error(orbit, *, n: int = 4001) -> float:
    """max_s |kappa3_orbit(s) - kappa3_NF(s)| / tau over the orbit's range [-]."""
    s = np.linspace(-orbit.S, orbit.S, n)
    k3 = orbit.interp(s)[5]
    return float(np.max(np.abs(k3 - kappa3_profile(s, orbit.helix))) / orbit.helix.tau)

"""Fits of the coiling study's constants (Jawed et al., PNAS 2014), each with a standard error.

All lengths are in units of L_gb (barred quantities); eps = (v - vb)/v. Every fit returns a
:class:`FitResult` with the fitted values, their 1-sigma standard errors (from the least-squares
covariance, scaled by the residual variance unless ``sigma`` is given with ``absolute_sigma=True``),
the number of points, and a status.

Fits (the paper's values in brackets):
    fit_onset_wavelength   lambda_0 = D1 ln(H_bar) + beta                       (Eq. 6: D1 = 1.22 +- 0.01,
                                                                                beta = 7.14 +- 0.02)
    fit_curvature_threshold lambda_0 = lambda_0(0) for kappa < kappa_c, -B1^2 kappa + B2 above (Eqs. 7-8;
                                                                                H_bar = 15: B1 = 1.76, B2 = 11.2,
                                                                                kappa_c = 0.189 +- 0.004)
    fit_decay_exponent     tau = C eps^(-a)                                     (a = 0.47-0.49 +- 0.05)
    fit_amplitude          A = A0 eps^(1/2) (or a free exponent)                (Eq. 4)
    fit_wavelength         lambda = lambda_0 + s eps, C1 = s/A0, C2 = lambda_0/A0 (Eq. 5: C1 = -2.48, C2 = 3.20)
    fit_slope              L_inv = m H_bar (+ c)                                (Fig. 2D)
    phase_boundaries       eps at each boundary between consecutive patterns   (Fig. 3A, S5)
The closed forms these fits are compared with (Eqs. 3-6, S10-S12) are in :mod:`solvers.closed_forms`.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

PAPER = {
    "D1": (1.22, 0.01), "beta": (7.14, 0.02), "C1": (-2.48, None), "C2": (3.20, None),
    "B1@15": (1.76, 0.01), "B2@15": (11.2, 0.01), "kappa_c@15": (0.189, 0.004),
    "B1@61": (2.04, 0.01), "B2@61": (12.7, 0.02), "kappa_c@61": (0.126, 0.004),
    "B1@121": (2.21, 0.02), "B2@121": (13.6, 0.10), "kappa_c@121": (0.118, 0.005),
    "tau_exponent": (0.48, 0.06),
}
PATTERN_ORDER = ("straight", "meandering", "stretched coiling", "alternating loops", "translated coiling",
                 "static coiling")


class FitStatus(str, enum.Enum):
    OK = "ok"
    TOO_FEW_POINTS = "too-few-points"   # not enough points for the parameters and their errors
    FAILED = "failed"                   # the optimiser did not converge


@dataclass(frozen=True, kw_only=True)
class FitResult:
    """values/stderr: parameter name -> value and 1-sigma standard error (same units);
    n: points used; rms: residual root mean square (units of the fitted quantity)."""
    name: str
    status: FitStatus
    message: str
    values: dict[str, float] = field(default_factory=dict)
    stderr: dict[str, float] = field(default_factory=dict)
    n: int = 0
    rms: float = float("nan")

    def __getitem__(self, k: str) -> float:
        return self.values[k]

    def text(self, k: str, digits: int = 3) -> str:
        v, e = self.values.get(k, float("nan")), self.stderr.get(k, float("nan"))
        return f"{k} = {v:.{digits}f} ± {e:.{digits}f}"


def _arrays(where: str, **named) -> list[np.ndarray]:
    out = []
    n = None
    for k, v in named.items():
        a = np.asarray(v, dtype=float).ravel()
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{where}: {k} must be finite, got {a[~np.isfinite(a)][:3].tolist()}")
        if n is not None and a.size != n:
            raise ValueError(f"{where}: {k} must have the same length as the others ({n}), got {a.size}")
        n = a.size
        out.append(a)
    return out


def _linear(name, X, y, names, sigma=None, absolute_sigma=False) -> FitResult:
    """Weighted linear least squares y = X p; covariance scaled by the reduced chi^2 unless absolute."""
    n, k = X.shape
    if n < k + (0 if absolute_sigma else 1):
        return FitResult(name=name, status=FitStatus.TOO_FEW_POINTS, n=n,
                         message=f"{name}: needs at least {k + 1} points for {k} parameters and errors, got {n}")
    if np.linalg.matrix_rank(X) < k:
        return FitResult(name=name, status=FitStatus.TOO_FEW_POINTS, n=n,
                         message=f"{name}: the points do not determine {k} parameters (e.g. all x equal)")
    w = np.ones(n) if sigma is None else 1.0 / np.asarray(sigma, float) ** 2
    Xw = X * np.sqrt(w)[:, None]
    yw = y * np.sqrt(w)
    p, *_ = np.linalg.lstsq(Xw, yw, rcond=None)
    r = y - X @ p
    cov = np.linalg.inv(Xw.T @ Xw)
    if not absolute_sigma:
        dof = n - k
        cov = cov * (np.sum(w * r * r) / dof if dof > 0 else np.nan)
    err = np.sqrt(np.diag(cov))
    return FitResult(name=name, status=FitStatus.OK, message=f"{name}: {n} points", n=n,
                     values=dict(zip(names, map(float, p))), stderr=dict(zip(names, map(float, err))),
                     rms=float(np.sqrt(np.mean(r * r))))


# ------------------------------------------------------------------------------------------- fits

def fit_onset_wavelength(h_bar: Sequence[float], lambda0: Sequence[float], *, sigma=None,
                         absolute_sigma: bool = False) -> FitResult:
    """lambda_0 = D1 ln(H_bar) + beta (Eq. 6, natural log). h_bar, lambda0: shape (n,), [-]."""
    h, l0 = _arrays("fit_onset_wavelength", h_bar=h_bar, lambda0=lambda0)
    if np.any(h <= 0):
        raise ValueError(f"fit_onset_wavelength: h_bar must be > 0 [-], got {h[h <= 0][:3].tolist()}")
    X = np.column_stack([np.log(h), np.ones_like(h)])
    return _linear("D1, beta", X, l0, ["D1", "beta"], sigma, absolute_sigma)


def fit_decay_exponent(eps: Sequence[float], tau: Sequence[float]) -> FitResult:
    """tau = C eps^(-a), by least squares on ln tau = ln C - a ln eps. Returns a and C."""
    e, t = _arrays("fit_decay_exponent", eps=eps, tau=tau)
    if np.any(e <= 0) or np.any(t <= 0):
        raise ValueError("fit_decay_exponent: eps and tau must be > 0 [-]")
    X = np.column_stack([-np.log(e), np.ones_like(e)])
    r = _linear("tau exponent", X, np.log(t), ["a", "lnC"])
    if r.status is not FitStatus.OK:
        return r
    vals = dict(r.values, C=math.exp(r.values["lnC"]))
    errs = dict(r.stderr, C=math.exp(r.values["lnC"]) * r.stderr["lnC"])
    return FitResult(name=r.name, status=r.status, message=r.message, values=vals, stderr=errs, n=r.n, rms=r.rms)


def fit_amplitude(eps: Sequence[float], amplitude: Sequence[float], *, free_exponent: bool = False) -> FitResult:
    """A = A0 eps^(1/2) (Eq. 4), or A = A0 eps^p with p fitted (log-log) if free_exponent."""
    e, a = _arrays("fit_amplitude", eps=eps, amplitude=amplitude)
    if np.any(e <= 0) or np.any(a <= 0):
        raise ValueError("fit_amplitude: eps and amplitude must be > 0 [-]")
    if free_exponent:
        r = _linear("amplitude power law", np.column_stack([np.log(e), np.ones_like(e)]), np.log(a), ["p", "lnA0"])
        if r.status is not FitStatus.OK:
            return r
        a0 = math.exp(r.values["lnA0"])
        return FitResult(name=r.name, status=r.status, message=r.message, n=r.n, rms=r.rms,
                         values={"p": r.values["p"], "A0": a0}, stderr={"p": r.stderr["p"], "A0": a0 * r.stderr["lnA0"]})
    return _linear("A0", np.sqrt(e)[:, None], a, ["A0"])


def fit_wavelength(eps: Sequence[float], wavelength: Sequence[float], *, a0: float | None = None) -> FitResult:
    """lambda = lambda_0 + s eps (Eq. 5). With a0 (from fit_amplitude), also C1 = s/A0 and C2 = lambda_0/A0."""
    e, l = _arrays("fit_wavelength", eps=eps, wavelength=wavelength)
    r = _linear("lambda(eps)", np.column_stack([e, np.ones_like(e)]), l, ["slope", "lambda0"])
    if r.status is not FitStatus.OK or a0 is None:
        return r
    vals = dict(r.values, C1=r.values["slope"] / a0, C2=r.values["lambda0"] / a0)
    errs = dict(r.stderr, C1=r.stderr["slope"] / a0, C2=r.stderr["lambda0"] / a0)
    return FitResult(name=r.name, status=r.status, message=r.message + " (C1, C2 errors exclude A0's)",
                     values=vals, stderr=errs, n=r.n, rms=r.rms)


def fit_slope(x: Sequence[float], y: Sequence[float], *, through_origin: bool = True) -> FitResult:
    """y = m x (through_origin) or y = m x + c. For L_inv against H_bar (Fig. 2D)."""
    xa, ya = _arrays("fit_slope", x=x, y=y)
    if through_origin:
        return _linear("slope", xa[:, None], ya, ["m"])
    return _linear("slope", np.column_stack([xa, np.ones_like(xa)]), ya, ["m", "c"])


def _hinge(k, l00, b, kc):
    return l00 - b * np.maximum(k - kc, 0.0)


def fit_curvature_threshold(kappa_bar: Sequence[float], lambda0: Sequence[float]) -> FitResult:
    """Eqs. 7-8: lambda_0 = lambda_0(0) below kappa_c and -B1^2 kappa + B2 above, continuous at kappa_c.

    Fitted as a hinge with parameters (lambda_0(0), b = B1^2, kappa_c): a profile scan over kappa_c
    (linear least squares at each) then a joint nonlinear fit for the covariance. B1 = sqrt(b),
    B2 = lambda_0(0) + b kappa_c; errors propagated with the full covariance. kappa_c then equals
    (B2 - lambda_0(0))/B1^2 (Eq. 8) with lambda_0(0) fitted at the same H_bar, as the paper requires.
    """
    from scipy.optimize import curve_fit
    k, l0 = _arrays("fit_curvature_threshold", kappa_bar=kappa_bar, lambda0=lambda0)
    name = "B1, B2, kappa_c"
    n = k.size
    if n < 4:
        return FitResult(name=name, status=FitStatus.TOO_FEW_POINTS, n=n,
                         message=f"{name}: needs at least 4 points (3 parameters and errors), got {n}")
    ks = np.unique(k)
    if ks.size < 3:
        return FitResult(name=name, status=FitStatus.TOO_FEW_POINTS, n=n,
                         message=f"{name}: needs at least 3 distinct kappa_n_bar values, got {ks.size}")
    best = None
    # candidate thresholds: the distinct kappa values and points between them (at least one distinct
    # point above the threshold); the nonlinear fit below refines the best one
    cands = np.unique(np.concatenate([ks[:-1], *[ks[:-1] + f * np.diff(ks) for f in (0.25, 0.5, 0.75)]]))
    for kc in cands:
        X = np.column_stack([np.ones_like(k), -np.maximum(k - kc, 0.0)])
        p, *_ = np.linalg.lstsq(X, l0, rcond=None)
        ssr = float(np.sum((l0 - X @ p) ** 2))
        if p[1] > 0 and (best is None or ssr < best[0]):
            best = (ssr, p[0], p[1], kc)
    if best is None:
        return FitResult(name=name, status=FitStatus.FAILED, n=n,
                         message=f"{name}: lambda_0 does not decrease with kappa_n_bar; no threshold to fit")
    try:
        p, cov = curve_fit(_hinge, k, l0, p0=best[1:], maxfev=20000)
    except (RuntimeError, ValueError) as exc:
        return FitResult(name=name, status=FitStatus.FAILED, n=n, message=f"{name}: {exc}")
    l00, b, kc = map(float, p)
    if not np.all(np.isfinite(cov)) or b <= 0:
        return FitResult(name=name, status=FitStatus.FAILED, n=n,
                         message=f"{name}: the covariance is not finite (threshold not resolved by the data)")
    b1 = math.sqrt(b)
    b2 = l00 + b * kc
    g_b2 = np.array([1.0, kc, b])
    r = l0 - _hinge(k, *p)
    return FitResult(name=name, status=FitStatus.OK, message=f"{name}: {n} points", n=n,
                     values={"lambda0_0": l00, "B1": b1, "B2": b2, "kappa_c": kc, "B1_sq": b},
                     stderr={"lambda0_0": math.sqrt(cov[0, 0]), "B1": math.sqrt(cov[1, 1]) / (2 * b1),
                             "B2": math.sqrt(float(g_b2 @ cov @ g_b2)), "kappa_c": math.sqrt(cov[2, 2]),
                             "B1_sq": math.sqrt(cov[1, 1])},
                     rms=float(np.sqrt(np.mean(r * r))))


@dataclass(frozen=True, kw_only=True)
class Boundary:
    """The boundary between two consecutive patterns along eps: eps [-] (midpoint), half_width [-]
    (half the gap between the last point of ``lower`` and the first of ``upper``, or half the overlap
    when both patterns occur over a range: multistability), overlap: True in the latter case."""
    lower: str
    upper: str
    eps: float
    half_width: float
    overlap: bool


def phase_boundaries(eps: Sequence[float], labels: Sequence[str], *, order: Sequence[str] = PATTERN_ORDER) -> list[Boundary]:
    """Boundaries in eps between consecutive patterns of ``order`` that occur in the data."""
    e = np.asarray(eps, dtype=float)
    lab = np.asarray(labels, dtype=object)
    present = [p for p in order if np.any(lab == p)]
    out = []
    for lo, hi in zip(present, present[1:]):
        a = float(np.max(e[lab == lo]))
        b = float(np.min(e[lab == hi]))
        out.append(Boundary(lower=lo, upper=hi, eps=0.5 * (a + b), half_width=0.5 * abs(b - a), overlap=b < a))
    return out


def boundary_lines(v: Sequence[float], vb: Sequence[float], labels: Sequence[str], *,
                   order: Sequence[str] = PATTERN_ORDER) -> dict[tuple[str, str], FitResult]:
    """Per boundary, the line vb_b = k v (+ c) through the per-v boundary points of the (v, vb) diagram.

    Fits with an intercept so that "the boundaries are lines through the origin" is tested: c should be
    0 within its error; eps_b = 1 - k. Needs at least 3 speeds with both patterns.
    """
    v = np.asarray(v, float)
    vb = np.asarray(vb, float)
    lab = np.asarray(labels, dtype=object)
    pts: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for vv in np.unique(v):
        m = v == vv
        eps = (vv - vb[m]) / vv
        for b in phase_boundaries(eps, lab[m], order=order):
            pts.setdefault((b.lower, b.upper), []).append((vv, vv * (1.0 - b.eps)))
    out = {}
    for key, pv in pts.items():
        x, y = np.array(pv).T
        r = _linear(f"{key[0]} | {key[1]}", np.column_stack([x, np.ones_like(x)]), y, ["k", "c"])
        if r.status is FitStatus.OK:
            vals = dict(r.values, eps_b=1.0 - r.values["k"])
            errs = dict(r.stderr, eps_b=r.stderr["k"])
            r = FitResult(name=r.name, status=r.status, message=r.message, values=vals, stderr=errs, n=r.n, rms=r.rms)
        out[key] = r
    return out

"""Generated, labelled traces of every pattern class (for tests and for tuning the classifier).

All generators return an (n, 2) array [m] in deposition order (x along the drift, y to its left) for a
given L_gb ``lgb`` [m]; every length parameter below is in units of L_gb. A random generator ``rng``
(``numpy.random.Generator``) drives the variations; the same seed gives the same trace.

Families (label: construction):
* straight: a line with optional tilt, a decaying start transient and sub-tolerance jitter.
* meandering: y = A sin(2 pi x / lambda) (+ a small second harmonic), or, near folding, a
  sine-generated curve theta(s) = Theta sin(2 pi s / l) with Theta up to 2.0 rad (no self-crossing).
* alternating loops: x = a t + b sin 2t, y = c sin t (b > a/2), loops at the crests, alternate senses.
* translated coiling: a prolate trochoid x = a t - R sin t, y = +-R (1 - cos t), R > a, one sense.
* stretched coiling: a straight catenary interrupted by loops, built from the heading: theta constant
  on the stretches, theta = 2 pi sigma - g sin(2 pi sigma) (sigma in [0, 1], g in [0.6, 1.6]) on
  each loop, which then crosses itself transversally.
* static coiling: circles of radius R with a very slow drift of the centre (< 3 % of R per coil),
  optionally with reversals of the coiling direction every N coils (naturally curved rods): the contact
  point then runs back along the same circle, with a small outward hairpin at the reversal.
* other: irregular curvature random walks, or loops of random sense and size.
Hard cases (``hard=True``): tiny-amplitude meanders, meanders about to fold, irregular (jittered) loops.
"""
from __future__ import annotations

import math

import numpy as np

from .classify import LABELS

__all__ = ["make_trace", "make_dataset", "sine_trace", "trochoid_trace", "alternating_trace"]


def _noise(xy: np.ndarray, rng, sigma: float, spacing: float) -> np.ndarray:
    """Resample every ``spacing`` in arclength, then add white noise of standard deviation ``sigma``."""
    if sigma <= 0:
        return xy
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    si = np.arange(0.0, s[-1], spacing)
    xy = np.column_stack([np.interp(si, s, xy[:, 0]), np.interp(si, s, xy[:, 1])])
    return xy + rng.normal(0.0, sigma, xy.shape)


def sine_trace(*, amplitude: float, wavelength: float, periods: float = 8.0, lgb: float = 0.033,
               n_per_period: int = 200, phase: float = 0.0) -> np.ndarray:
    """y = A sin(2 pi x / lambda + phase), x from 0 to periods*lambda. amplitude, wavelength [L_gb]."""
    x = np.linspace(0.0, periods * wavelength, int(periods * n_per_period) + 1)
    y = amplitude * np.sin(2 * np.pi * x / wavelength + phase)
    return np.column_stack([x, y]) * lgb


def trochoid_trace(*, drift: float, radius: float, loops: int = 8, lgb: float = 0.033,
                   n_per_loop: int = 300, sense: int = 1) -> np.ndarray:
    """Prolate trochoid x = a t - R sin t, y = -sense R (1 - cos t), t in [pi, pi + 2 pi loops].

    drift a and radius R [L_gb] (R > a for loops); exactly ``loops`` complete loops, centred 2 pi a
    apart, counter-clockwise (to the left) for sense = +1, clockwise for sense = -1.
    """
    t = np.linspace(np.pi, np.pi + 2 * np.pi * loops, int(loops * n_per_loop) + 1)
    x = drift * t - radius * np.sin(t)
    y = -sense * radius * (1 - np.cos(t))
    return np.column_stack([x, y]) * lgb


def alternating_trace(*, a: float, b: float, c: float, periods: float = 5.0, lgb: float = 0.033,
                      n_per_period: int = 400) -> np.ndarray:
    """x = a t + b sin 2t, y = c sin t: two loops of opposite senses per period (needs b > a/2)."""
    t = np.linspace(0.0, 2 * np.pi * periods, int(periods * n_per_period) + 1)
    return np.column_stack([a * t + b * np.sin(2 * t), c * np.sin(t)]) * lgb


def _from_heading(theta: np.ndarray, ds: float) -> np.ndarray:
    dx, dy = np.cos(theta) * ds, np.sin(theta) * ds
    return np.column_stack([np.concatenate([[0], np.cumsum(dx[:-1])]), np.concatenate([[0], np.cumsum(dy[:-1])])])


def _smoothstep(z):
    z = np.clip(z, 0.0, 1.0)
    return z * z * z * (z * (6 * z - 15) + 10)


def _straight(rng, hard):
    L = rng.uniform(40, 80)
    x = np.linspace(0, L, 4000)
    y = rng.uniform(-0.05, 0.05) * x
    if rng.random() < 0.5:  # a decaying start transient
        y = y + rng.uniform(0.2, 1.0) * np.exp(-x / rng.uniform(1.0, 3.0)) * np.sin(2 * np.pi * x / 10)
    jit = rng.uniform(0.0, 0.004 if hard else 0.002)
    y = y + jit * np.sin(2 * np.pi * x / rng.uniform(5, 15))
    return np.column_stack([x, y])


def _meander(rng, hard):
    kind = rng.choice(["tiny", "fold", "normal"], p=[0.35, 0.35, 0.3]) if hard else "normal"
    if kind == "fold":
        Theta = rng.uniform(1.6, 2.0)
        ell = rng.uniform(8, 16)
        s = np.arange(0, rng.uniform(8, 12) * ell, 0.01)
        theta = Theta * np.sin(2 * np.pi * s / ell + rng.uniform(0, 2 * np.pi))
        return _from_heading(theta, 0.01)
    lam = rng.uniform(8, 14)
    A = rng.uniform(0.05, 0.15) if kind == "tiny" else rng.uniform(0.3, 3.5)
    x = np.linspace(0, rng.uniform(6, 10) * lam, 6000)
    ph = rng.uniform(0, 2 * np.pi)
    y = A * np.sin(2 * np.pi * x / lam + ph) + 0.05 * A * rng.uniform(-1, 1) * np.sin(4 * np.pi * x / lam)
    return np.column_stack([x, y])


def _alternating(rng, hard):
    a = rng.uniform(0.8, 1.5)
    b = a * rng.uniform(0.75, 1.5)
    c = rng.uniform(2.0, 4.0)
    t = np.linspace(0, 2 * np.pi * rng.uniform(5, 8), 5000)
    if hard:  # irregular loops: slowly varying sizes and spacing
        mod = 1 + 0.2 * np.sin(t / rng.uniform(2, 4) + rng.uniform(0, 6))
        c_t = c * (1 + 0.15 * np.sin(t / rng.uniform(3, 5) + rng.uniform(0, 6)))
        return np.column_stack([a * t + b * mod * np.sin(2 * t), c_t * np.sin(t)])
    return np.column_stack([a * t + b * np.sin(2 * t), c * np.sin(t)])


def _translated(rng, hard):
    R = rng.uniform(1.2, 2.2)
    a = R * rng.uniform(0.2, 0.7)
    sense = rng.choice([-1, 1])
    t = np.linspace(0, 2 * np.pi * rng.uniform(6, 10), 6000)
    if hard:
        Rt = R * (1 + 0.15 * np.sin(t / rng.uniform(2, 5) + rng.uniform(0, 6)))
        tt = t + 0.3 * np.sin(t / rng.uniform(2, 4))
        return np.column_stack([a * t - Rt * np.sin(tt), sense * Rt * (1 - np.cos(tt))])
    return np.column_stack([a * t - R * np.sin(t), sense * R * (1 - np.cos(t))])


def _stretched(rng, hard):
    # heading theta(s): straight catenary stretches, each loop theta = 2 pi sigma - g sin(2 pi sigma)
    ds = 0.01
    n_loops = int(rng.integers(4, 8))
    R = rng.uniform(1.0, 2.0)
    ell = 2 * np.pi * R                      # loop arclength
    gaps = rng.uniform(4.0, 10.0, n_loops + 1)
    if hard:
        gaps *= rng.uniform(0.6, 1.4, n_loops + 1)
        ells = ell * rng.uniform(0.8, 1.2, n_loops)
    else:
        ells = np.full(n_loops, ell)
    sense = rng.choice([-1, 1])
    senses = np.full(n_loops, sense) if not hard or rng.random() < 0.5 else rng.choice([-1, 1], n_loops)
    parts, base = [], 0.0
    for k in range(n_loops):
        parts.append(np.full(int(gaps[k] / ds), base))
        sig = np.arange(int(ells[k] / ds)) / int(ells[k] / ds)
        g = rng.uniform(0.6, 1.6)
        parts.append(base + senses[k] * (2 * np.pi * sig - g * np.sin(2 * np.pi * sig)))
        base += senses[k] * 2 * np.pi
    parts.append(np.full(int(gaps[-1] / ds), base))
    theta = np.concatenate(parts)
    if hard:  # a slow wobble of the catenary direction
        theta = theta + 0.05 * np.sin(np.arange(len(theta)) * ds / rng.uniform(3, 6))
    return _from_heading(theta, ds)


def _static(rng, hard):
    R = rng.uniform(1.0, 2.2)
    n_coils = rng.uniform(6, 12)
    if rng.random() < 0.5:
        # reversals every N coils (curved rods): the contact point runs back along the same circle, the
        # rod making a small hairpin outwards at each reversal
        N = rng.uniform(1.5, 3.0)
        tau = np.linspace(0, np.pi * n_coils / N, 20000)
        tri = (2 / np.pi) * np.arcsin(0.995 * np.sin(tau))
        psi = np.pi * N * tri
        r = R + 0.15 * R * np.abs(np.sin(tau)) ** 40
    else:
        psi = rng.choice([-1, 1]) * np.linspace(0, 2 * np.pi * n_coils, 20000)
        r = R * (1 + 0.03 * np.sin(psi / rng.uniform(3, 7)))
    xy = np.column_stack([r * np.cos(psi), r * np.sin(psi)])
    drift = rng.uniform(0.0, 0.03) * R          # centre drift per coil
    return xy + np.column_stack([drift * np.linspace(0, n_coils, len(psi)), np.zeros(len(psi))])


def _other(rng, hard):
    if rng.random() < 0.5:  # curvature random walk (Ornstein-Uhlenbeck), irregular wandering
        ds = 0.02
        n = int(rng.uniform(60, 120) / ds)
        k = np.zeros(n)
        tau, sig = rng.uniform(1, 4), rng.uniform(0.4, 1.0)
        for i in range(1, n):
            k[i] = k[i - 1] - k[i - 1] * ds / tau + sig * math.sqrt(2 * ds / tau) * rng.normal()
        return _from_heading(np.cumsum(k) * ds, ds)
    # loops of random sense and size on a drifting line (neither alternating nor one-sided)
    n_loops = 8
    senses = rng.permutation([1, 1, 1, 1, -1, -1, -1, -1])
    while np.mean(senses[1:] != senses[:-1]) > 0.7 or np.mean(senses[1:] != senses[:-1]) < 0.3:
        senses = rng.permutation(senses)
    a = rng.uniform(0.8, 1.2)
    T_loop = rng.uniform(1.5, 2.5)
    t = np.linspace(0, n_loops * T_loop, 6000)
    k = np.minimum((t // T_loop).astype(int), n_loops - 1)
    R = rng.uniform(1.2, 2.0, n_loops)[k]
    phi = 2 * np.pi * (t / T_loop)
    return np.column_stack([a * t - R * np.sin(phi), senses[k] * R * (1 - np.cos(phi))])


_GEN = {"straight": _straight, "meandering": _meander, "alternating loops": _alternating,
        "translated coiling": _translated, "stretched coiling": _stretched, "static coiling": _static,
        "other": _other}


def make_trace(label: str, rng: np.random.Generator, *, lgb: float = 0.033, hard: bool = False,
               noise_bar: float = 0.0, noise_spacing_bar: float = 0.05, rotate: bool = True) -> np.ndarray:
    """One random trace of class ``label`` (one of LABELS), (n, 2) [m].

    noise_bar: standard deviation of white position noise [L_gb], added after resampling the trace every
    noise_spacing_bar [L_gb] (default 0.05: about one pixel of a typical line-scan, whose extracted
    trace has one point per pixel column).
    rotate: apply a random rigid rotation and translation (the metrics must not depend on them).
    """
    if label not in _GEN:
        raise ValueError(f"label: must be one of {', '.join(LABELS)} [-], got {label!r}")
    xy = _GEN[label](rng, hard)
    xy = _noise(xy, rng, noise_bar, noise_spacing_bar)
    if rotate:
        a = rng.uniform(0, 2 * np.pi)
        c, s = math.cos(a), math.sin(a)
        xy = xy @ np.array([[c, s], [-s, c]]) + rng.uniform(-5, 5, 2)
    return xy * lgb


def make_dataset(n_per_class: int, *, seed: int = 0, hard_fraction: float = 0.4, lgb: float = 0.033,
                 noise_bar: float = 0.0) -> list[tuple[str, np.ndarray, bool]]:
    """A labelled set: n_per_class traces of each of LABELS; a list of (label, trace (n, 2) [m], hard)."""
    rng = np.random.default_rng(seed)
    out = []
    for label in LABELS:
        for i in range(n_per_class):
            hard = i < round(hard_fraction * n_per_class)
            out.append((label, make_trace(label, rng, lgb=lgb, hard=hard, noise_bar=noise_bar), hard))
    return out

"""Shock fronts of a supersonic path: the envelope of the emitted sound circles (thesis 4.80-4.91).

Sound emitted at time s from the point x(s) is, at time t > s, the circle |z - x(s)| = v_s (t - s).
Differentiating the family with respect to s gives the envelope condition
``x'(s) . (z - x(s)) = v_s^2 (t - s)``, so the envelope is

    z(s; t) = x(s) + y,   |y| = v_s (t - s),   cos(beta) = x'(s).y / (|x'(s)| |y|) = v_s / |x'(s)|

with the *instantaneous* speed |x'(s)| (EQUATIONS.md B.8: the OCR of 4.89 shows the mean speed over
[s, t] instead, which the derivation does not give; the two agree only at constant speed). It exists
only where the path is supersonic, |x'(s)| > v_s, and has two branches, y turned by +beta and -beta
from the velocity. For a straight path at speed v0 it is the Mach cone with sin(mu) = v_s/v0 (4.84).
In 2-D each branch is a curve; in 3-D rotating y about x'(s) gives a surface (4.91), not done here.

Units: any consistent set (t_emit and t in one time unit, the path in one length unit, the sound
speed in length per time).
"""
from __future__ import annotations

import numpy as np

from .errors import check_number, fail


def shock_fronts(t_emit: np.ndarray, path: np.ndarray, t: float, sound_speed: float,
                 velocity: np.ndarray | None = None) -> list[np.ndarray]:
    """The shock fronts at time t of a source that followed ``path`` (k, 2) at times ``t_emit`` (k,).

    velocity: (k, 2) path velocity; default: np.gradient of the path (second order). Returns a list of
    curves (m_i, 2), one per branch (+beta, -beta) and per contiguous run of supersonic emission before
    t; an empty list if the source never went supersonic before t.
    """
    te = np.asarray(t_emit, dtype=float)
    xs = np.asarray(path, dtype=float)
    if te.ndim != 1 or xs.shape != (te.size, 2) or te.size < 3:
        raise fail("path", "an array (k, 2) with t_emit of shape (k,), k >= 3", "length",
                   f"shapes {xs.shape} and {te.shape}")
    if np.any(np.diff(te) <= 0):
        raise fail("t_emit", "strictly increasing", "time", "a non-increasing sequence")
    check_number("sound_speed", sound_speed, "length/time", lo=0.0, lo_open=True)
    check_number("t", t, "time")
    v = np.gradient(xs, te, axis=0) if velocity is None else np.asarray(velocity, dtype=float)
    speed = np.hypot(v[:, 0], v[:, 1])
    ok = (te <= t) & (speed > sound_speed)
    out: list[np.ndarray] = []
    if not np.any(ok):
        return out
    r = sound_speed * (t - te)
    with np.errstate(invalid="ignore", divide="ignore"):
        cb = np.where(ok, sound_speed / speed, 1.0)
        vh = np.where(ok[:, None], v / np.where(speed > 0, speed, 1.0)[:, None], 0.0)
    sb = np.sqrt(np.clip(1.0 - cb * cb, 0.0, None))
    nh = np.stack([-vh[:, 1], vh[:, 0]], axis=1)
    # contiguous supersonic runs
    edges = np.diff(np.r_[0, ok.astype(int), 0])
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    for a, b in zip(starts, stops):
        if b - a < 2:
            continue
        sl = slice(a, b)
        for sgn in (1.0, -1.0):
            y = r[sl, None] * (cb[sl, None] * vh[sl] + sgn * sb[sl, None] * nh[sl])
            out.append(xs[sl] + y)
    return out


def mach_angle(speed: float, sound_speed: float) -> float:
    """Half-angle mu of the Mach cone, sin(mu) = v_s / v0 [rad] (v0 > v_s)."""
    check_number("speed", speed, "length/time", lo=sound_speed, lo_open=True,
                 why="a Mach cone needs a supersonic source")
    return float(np.arcsin(sound_speed / speed))

"""The exact travelling loop on a uniform rod and the slowly-tapering speed laws (thesis 4.16-4.56).

All quantities are scaled (see :mod:`solvers.whip.units`). With ``xi = s - s0 - c t``:

* ``phi = 4 arctan exp(xi/gamma)`` (4.24): phi rises from 0 (behind the loop, handle side)
  to 2 pi (ahead of it); the loop top is where phi = pi, at s = s0 + c t;
* ``x = s - 2 gamma tanh(xi/gamma)``, ``y = 2 gamma sech(xi/gamma)`` (4.25-4.26) up to a constant
  shift; the loop height is 2 gamma;
* ``F = delta c^2 cos phi + a - delta c^2``, ``G = delta c^2 sin phi`` (4.20-4.21), with the tension
  far from the loop ``a = delta (delta - delta c^2 + c^2 gamma^2)/gamma^2`` (4.29, from 4.23);
* material velocity ``r_t = (2c sech^2, 2c sech tanh)``, speed ``2c sech(xi/gamma)``: the material
  point at the top of the loop moves at 2c;
* energy ``H = 4 delta^2 (1 + c^2)/gamma + 4 delta c^2 gamma`` (4.28).

Checked: substituting these into the scaled equations (2.40-2.42) leaves residuals at rounding level
(tests/test_whip_loop.py does it by finite differences).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import check_number


def check_loop(speed: float, gamma: float, delta: float = 1.0) -> None:
    """Raise WhipInputError unless (c, gamma, delta) is a real loop (gamma^2 > 0 in 4.23)."""
    check_number("loop_speed", speed, "c0", lo=0.0, hi=1.0, hi_open=True,
                 why="subsonic loops only: c < 1 keeps gamma^2 = delta^2 (c^2-1)/(delta c^2 - a) positive")
    check_number("loop_gamma", gamma, "R0/2", lo=0.0, lo_open=True)
    check_number("delta", delta, "-", lo=0.0, lo_open=True)


def loop_tension(speed: float, gamma: float, delta: float = 1.0) -> float:
    """a = delta (delta - delta c^2 + c^2 gamma^2) / gamma^2 (4.29) [scaled force]."""
    c2 = speed * speed
    return delta * (delta - delta * c2 + c2 * gamma * gamma) / (gamma * gamma)


def loop_energy(speed: float, gamma: float, delta: float = 1.0) -> float:
    """H = 4 delta^2 (1 + c^2)/gamma + 4 delta c^2 gamma (4.28) [scaled energy]."""
    c2 = speed * speed
    return 4.0 * delta * delta * (1.0 + c2) / gamma + 4.0 * delta * c2 * gamma


def loop_energy_from_tension(speed: float, tension: float, delta: float = 1.0) -> float:
    """H = 4 delta [a (1 + c^2) - 2 delta c^4] / sqrt((a - delta c^2)(1 - c^2)) (4.27, subsonic)."""
    c2 = speed * speed
    return 4.0 * delta * (tension * (1.0 + c2) - 2.0 * delta * c2 * c2) / math.sqrt(
        (tension - delta * c2) * (1.0 - c2))


def speed_fixed_height(delta, energy: float, gamma: float):
    """Loop speed at fixed height (4.44): c^2 = (H gamma - 4 delta^2) / (4 delta (delta + gamma^2)).

    delta: area ratio(s) at the loop top, scalar or array [-]. Returns c (nan where c^2 < 0).
    """
    d = np.asarray(delta, dtype=float)
    c2 = (energy * gamma - 4.0 * d * d) / (4.0 * d * (d + gamma * gamma))
    with np.errstate(invalid="ignore"):
        return np.where(c2 >= 0.0, np.sqrt(np.abs(c2)), np.nan)


def stopping_delta(energy: float, gamma: float) -> float:
    """The area ratio at which (4.44) gives c = 0: delta = sqrt(gamma H)/2."""
    return 0.5 * math.sqrt(gamma * energy)


def fixed_tension_quartic(gamma, delta: float, energy: float, tension: float):
    """f(gamma) of (4.45); its roots give the loop half-height at fixed tension a."""
    g = np.asarray(gamma, dtype=float)
    H, a, d = energy, tension, delta
    return g ** 4 - (H / (4 * a)) * g ** 3 + d * g ** 2 + (H * d / (4 * a)) * g - 2 * d ** 3 / a


def exact_loop(s, t: float, *, speed: float, gamma: float, center: float, delta: float = 1.0):
    """The travelling loop at arclengths ``s`` (array, scaled) and time ``t``.

    Returns a dict of arrays of the shape of s: ``phi`` [rad], ``x``, ``y`` (with x(s) = s far behind
    the loop, y = 0 there), ``vx``, ``vy`` (material velocity), ``F``, ``G`` (internal force).
    """
    s = np.asarray(s, dtype=float)
    xi = (s - center - speed * t) / gamma
    phi = 4.0 * np.arctan(np.exp(np.clip(xi, -700, 700)))
    sech = 1.0 / np.cosh(np.clip(xi, -700, 700))
    tanh = np.tanh(xi)
    x = s - 2.0 * gamma * tanh - 2.0 * gamma
    y = 2.0 * gamma * sech
    vx = 2.0 * speed * sech * sech
    vy = 2.0 * speed * sech * tanh
    a = loop_tension(speed, gamma, delta)
    c2 = speed * speed
    F = delta * c2 * np.cos(phi) + a - delta * c2
    G = delta * c2 * np.sin(phi)
    return {"phi": phi, "x": x, "y": y, "vx": vx, "vy": vy, "F": F, "G": G}


def periodic_loop(s, t, *, speed: float, gamma: float, center: float, period: float,
                  images: int = 3):
    """The travelling loop on a quasi-periodic rod of length ``period`` (case I): the sum of the loop
    :func:`exact_loop` and its images centred at ``center + k period``, ``|k| <= images``.

    The loop of the infinite line restricted to [0, L] is not quasi-periodic: its tails leave
    phi(L) - phi(0) - 2 pi = -8 exp(-(L/2)/gamma) (for a centred loop) and a velocity jump of the same
    order across the seam s = 0 = L, a kink whose bending energy grows like 1/h. Summing the images
    (with phi of the images behind the loop lowered by 2 pi) gives phi(s + L) = phi(s) + 2 pi and an
    L-periodic velocity exactly; the tails of neighbouring images overlap where the equations are linear
    in the tails, so the sum solves (2.40-2.42) up to the product of two tails, (4 exp(-(L/2)/gamma))^2.

    s: arclengths [R0/2] (array); t [time units] (a scalar or an array of the shape of s). Returns a
    dict of arrays of the shape of s: ``phi`` [rad], ``vx``, ``vy`` (material velocity [c0]) and
    ``dx``, ``dy``, the displacement since t = 0 [R0/2].
    """
    s = np.asarray(s, dtype=float)
    check_number("period", period, "R0/2", lo=0.0, lo_open=True)
    out = {k: np.zeros_like(s) for k in ("phi", "vx", "vy", "dx", "dy")}
    for k in range(-images, images + 1):
        sk = s - k * period
        e, e0 = (exact_loop(sk, tt, speed=speed, gamma=gamma, center=center) for tt in (t, 0.0))
        out["phi"] += e["phi"] - (2.0 * np.pi if k < 0 else 0.0)
        out["vx"] += e["vx"]
        out["vy"] += e["vy"]
        out["dx"] += e["x"] - e0["x"]
        out["dy"] += e["y"] - e0["y"]
    return out


def clamp_offset(s, *, speed: float, gamma: float, center: float):
    """The loop's tail reflected behind a clamped handle, ``phi(-s, 0)`` [rad] (s [R0/2], array), to be
    subtracted from the loop's angle at both initial levels in cases II and III (and IV, for the same
    initial data).

    The loop alone has phi(0) = 4 arctan exp(-center/gamma) != 0 (0.027 rad for the whip-crack preset):
    against the clamp phi(0) = 0 that is a kink whose bending energy grows like 1/h, so the initial
    energy does not converge with N. The reflected tail removes the kink smoothly over a few gamma (at
    the clamp the tail's small slope phi_s(0) doubles). The same offset at both levels keeps the angular
    velocities of the exact loop; the node velocities, integrated from the pinned handle, change by the
    product of the offset and the tail's rotation, ~ (c/gamma) phi(0)^2 per unit length behind the loop
    (a rigid x velocity of -1.1e-3 c0 beyond the tail for the whip-crack preset, -0.26 % of its energy)."""
    return exact_loop(-np.asarray(s, dtype=float), 0.0, speed=speed, gamma=gamma, center=center)["phi"]


def seam_speed_max(duration: float, *, speed: float, gamma: float, center: float, period: float,
                   n_samples: int = 2001) -> tuple[float, float]:
    """Maximum over t in [0, duration] of the speed of the material point at the seam s = 0 = L of
    :func:`periodic_loop` (the 'tip' of a quasi-periodic rod), and its time.

    duration [time units]; the other parameters as in :func:`periodic_loop`. Returns (speed [c0],
    time [time units]): the best of ``n_samples`` equally spaced times, refined by a bounded scalar
    search between its neighbours (the time to 1e-10 of the duration)."""
    from scipy.optimize import minimize_scalar
    check_number("duration", duration, "time units", lo=0.0)
    lp = dict(speed=speed, gamma=gamma, center=center, period=period)

    def v(t):
        e = periodic_loop(np.zeros(np.shape(t)), t, **lp)
        return np.hypot(e["vx"], e["vy"])

    ts = np.linspace(0.0, duration, n_samples)
    vs = v(ts)
    i = int(np.argmax(vs))
    if 0 < i < n_samples - 1:
        r = minimize_scalar(lambda t: -float(v(t)), bounds=(ts[i - 1], ts[i + 1]), method="bounded",
                            options={"xatol": 1e-10 * max(duration, 1.0)})
        if -r.fun > vs[i]:
            return float(-r.fun), float(r.x)
    return float(vs[i]), float(ts[i])

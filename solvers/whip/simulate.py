"""Public API of the whip solver: parameters, initial conditions, the time loop and its diagnostics.

Everything here is in scaled units (:mod:`solvers.whip.units` converts). Shapes: N = n_segments
edges, N+1 nodes; angles live on edges, positions on nodes.

    >>> from solvers.whip import Rod, Numerics, TravellingLoop, simulate
    >>> run = simulate(rod=Rod(length=400.0), case="III", duration=880.0,
    ...                initial=TravellingLoop(speed=0.5, gamma=40.0, center=200.0))
    >>> run.status, run.max_tip_speed
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import scheme
from .errors import WhipInputError, check_number, fail
from .loop import check_loop, clamp_offset, exact_loop, periodic_loop


class Status(str, enum.Enum):
    OK = "ok"                          # reached the requested duration
    NOT_CONVERGED = "not_converged"    # the Newton iteration of one step did not converge


@dataclass(frozen=True, kw_only=True, eq=False)
class Rod:
    """The rod, in scaled units.

    length: L [R0/2] (a 2 m whip of radius 1 cm has L = 400).
    taper: A in the linear taper delta(s) = 1 - A s/L (4.79) [-], 0 <= A < 1 (the tip area 1 - A > 0).
    delta: optional user profile, a callable mapping arclengths s (array [R0/2]) to area ratios
        R(s)^2/R0^2 (array, same shape) [-]; it replaces the linear taper. It must be > 0 on [0, L].
    """
    length: float
    taper: float = 0.0
    delta: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self):
        check_number("length", self.length, "R0/2", lo=0.0, lo_open=True, hi=1e7)
        check_number("taper", self.taper, "-", lo=0.0, hi=1.0, hi_open=True,
                     why="delta(s) = 1 - A s/L; the tip area ratio 1 - A must stay positive")
        if self.delta is not None and not callable(self.delta):
            raise fail("delta", "a callable s -> delta(s) or None", "-", self.delta)

    def delta_at(self, s) -> np.ndarray:
        """Area ratio at arclengths s (array [R0/2]) [-]; raises WhipInputError if not > 0 and finite."""
        s = np.asarray(s, dtype=float)
        if self.delta is None:
            d = 1.0 - self.taper * s / self.length
        else:
            d = np.asarray(self.delta(s), dtype=float)
            if d.shape != s.shape:
                d = np.broadcast_to(d, s.shape).astype(float)
        bad = ~np.isfinite(d) | (d <= 0.0)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise fail("delta", "a finite number > 0 everywhere on [0, L]", "-", float(d.flat[i]),
                       f"at s = {float(s.flat[i]):g}; the cross-section area must stay positive")
        return d


@dataclass(frozen=True, kw_only=True)
class Numerics:
    """n_segments: N edges [-]; courant: nu = tau/h [-], 0 < nu < 1/sqrt(2);
    newton_tol: stop when max |delta theta| < tol [rad]; newton_max_iter [-]."""
    n_segments: int = 800
    courant: float = 0.5
    newton_tol: float = 1e-12
    newton_max_iter: int = 30

    def __post_init__(self):
        if isinstance(self.n_segments, bool) or not isinstance(self.n_segments, (int, np.integer)) \
                or not 4 <= self.n_segments <= 10 ** 6:
            raise fail("n_segments", "an integer in [4, 1000000]", "-", self.n_segments)
        check_number("courant", self.courant, "-", lo=0.0, lo_open=True, hi=scheme.CFL_LIMIT, hi_open=True,
                     why="tau/h must stay below the CFL limit 1/sqrt(2) = 0.7071")
        check_number("newton_tol", self.newton_tol, "rad", lo=1e-15, hi=1e-3)
        if isinstance(self.newton_max_iter, bool) or not isinstance(self.newton_max_iter, (int, np.integer)) \
                or not 1 <= self.newton_max_iter <= 1000:
            raise fail("newton_max_iter", "an integer in [1, 1000]", "-", self.newton_max_iter)


@dataclass(frozen=True, kw_only=True)
class TravellingLoop:
    """The exact loop (4.24-4.26) for delta = 1 as initial data.

    speed: c [c0], 0 <= c < 1; gamma: half-height [R0/2] (> 0); center: arclength of the loop top at
    t = 0 [R0/2], inside [0, L].
    """
    speed: float
    gamma: float
    center: float

    def __post_init__(self):
        check_loop(self.speed, self.gamma)
        check_number("center", self.center, "R0/2", lo=0.0)


@dataclass(frozen=True, kw_only=True, eq=False)
class AngleProfile:
    """User initial data.

    theta: angle at the N edge midpoints [rad], an array (N,) or a callable s -> theta(s).
    theta_dot: angular velocity [rad per time unit], (N,) or callable, or None (at rest).
    handle_velocity: (2,) velocity of the handle node [c0] (cases I and II; pinned otherwise).
    The second time level is theta + tau*theta_dot (a first-order start).
    """
    theta: np.ndarray | Callable
    theta_dot: np.ndarray | Callable | None = None
    handle_velocity: tuple[float, float] = (0.0, 0.0)


@dataclass(eq=False)
class WhipRun:
    """The result of :func:`simulate` (scaled units).

    status, message: how the run ended. grid: the :class:`solvers.whip.scheme.Grid`.
    steps: Newton steps taken; levels 0..steps+1 exist. Per half level k+1/2 (arrays of length
    n_half = steps + 1): t_half, energy (+ parts energy_rot, energy_trans, energy_bend), handle_work
    (a x_0 at the half level, case II; zeros otherwise), angmom, momentum (n_half, 2), tip_speed,
    loop_speed. Per level (length steps + 2): t, tip (.., 2), handle (.., 2), loop_s (arclength of
    the loop top, nan when there is no loop), loop_height (nan likewise), loop_delta (delta at the loop
    top). frames (k, N+1, 2) node positions at frame_t (k,). newton_iterations (steps,).
    theta (N,), positions (N+1, 2), forces (N, 2): the last state.
    """
    status: Status
    message: str
    grid: scheme.Grid
    steps: int = 0
    series: dict[str, np.ndarray] = field(default_factory=dict)
    frames: np.ndarray | None = None
    frame_t: np.ndarray | None = None
    theta: np.ndarray | None = None
    positions: np.ndarray | None = None
    forces: np.ndarray | None = None

    def __getitem__(self, key):
        return self.series[key]

    @property
    def energy_drift_rel(self) -> float:
        """max |E - E_0| / E_0 over the run (case II: of E + handle work)."""
        e = self.series["energy"] + self.series["handle_work"]
        return float(np.max(np.abs(e - e[0])) / abs(e[0]))

    @property
    def angmom_drift_rel(self) -> float:
        L = self.series["angmom"]
        return float(np.max(np.abs(L - L[0])) / max(abs(L[0]), 1e-300))

    def _tip_speed_peak(self) -> tuple[float, float]:
        """(max, time of max) of the tip speed over the whole run [0, t_end].

        The tip speed is sampled at the half levels (k + 1/2) tau, second-order accurate there, which
        cover only [tau/2, t_end - tau/2]. A maximum at an end of the run (a speed still rising when
        the run stops) would be missed by tau/2 times the slope, a first-order error; so the series is
        also extrapolated linearly from its two end samples to t = 0 and t = t_end (second order)."""
        v, t = self.series["tip_speed"], self.series["t_half"]
        if v.size < 2:
            return float(v.max()), float(t[int(np.argmax(v))])
        tau = float(t[1] - t[0])
        cand_v = np.r_[v, 1.5 * v[0] - 0.5 * v[1], 1.5 * v[-1] - 0.5 * v[-2]]
        cand_t = np.r_[t, t[0] - 0.5 * tau, t[-1] + 0.5 * tau]
        i = int(np.argmax(cand_v))
        return float(cand_v[i]), float(cand_t[i])

    @property
    def max_tip_speed(self) -> float:
        """Maximum tip speed over the run [c0] (see :meth:`_tip_speed_peak`)."""
        return self._tip_speed_peak()[0]

    @property
    def time_of_max_tip_speed(self) -> float:
        """Time of :attr:`max_tip_speed` [time units] (0 or t_end when the maximum is at an end)."""
        return self._tip_speed_peak()[1]


def loop_top(g: scheme.Grid, th: np.ndarray, X: np.ndarray) -> tuple[float, float]:
    """Arclength of the loop top (first point from the handle where |theta - theta_ref| reaches pi)
    and its height above the handle node. (nan, nan) if the rod has no loop.

    theta_ref is the direction of the rod behind the loop: the handle edge's angle theta_1 in cases
    II-IV; in case I the direction of the period X_N - X_0, which is constant, whereas theta_1 turns
    with the tails of the loop as the loop nears the seam (by about -4 exp(-d/gamma), d the distance
    of the top ahead to the seam), which would bias the loop position by about gamma/2 times that."""
    ref = math.atan2(X[-1, 1] - X[0, 1], X[-1, 0] - X[0, 0]) if g.case == "I" else th[0]
    u = np.abs(th - ref) - np.pi
    idx = np.nonzero((u[:-1] < 0.0) & (u[1:] >= 0.0))[0]
    if idx.size == 0:
        return math.nan, math.nan
    e = int(idx[0])
    w = -u[e] / (u[e + 1] - u[e])
    s_top = g.s_edges[e] + w * g.h
    y_top = float(np.interp(s_top, g.s_nodes, X[:, 1]))
    return float(s_top), y_top - float(X[0, 1])


def _as_edge_array(name: str, v, g: scheme.Grid) -> np.ndarray:
    a = np.asarray(v(g.s_edges) if callable(v) else v, dtype=float)
    if a.shape != (g.n_edges,):
        raise fail(name, f"an array of shape ({g.n_edges},) (one value per edge)", "rad", f"shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise fail(name, "finite everywhere", "rad", "a non-finite value")
    return a


def _project_period(th1: np.ndarray, target: np.ndarray, h: float) -> np.ndarray:
    """Case I: adjust theta^1 so that h sum u(theta^1) equals the period of theta^0 (4.74-4.75).

    The correction alpha*w1 + beta*w2 uses w = (-sin, cos)(theta) times |dtheta/ds|, so it is confined
    to where the rod bends (the loop) and leaves the far field untouched.
    """
    bump = np.abs(np.gradient(th1)) + 1e-300
    th = th1.copy()
    for _ in range(20):
        P = h * np.array([np.cos(th).sum(), np.sin(th).sum()])
        r = P - target
        if np.max(np.abs(r)) < 1e-14 * max(1.0, np.abs(target).max()):
            break
        w1, w2 = -np.sin(th) * bump, np.cos(th) * bump
        # dP/dalpha = h sum(-sin th w1, cos th w1), etc.
        Jm = h * np.array([[np.sum(-np.sin(th) * w1), np.sum(-np.sin(th) * w2)],
                           [np.sum(np.cos(th) * w1), np.sum(np.cos(th) * w2)]])
        ab = np.linalg.solve(Jm, r)
        th = th - ab[0] * w1 - ab[1] * w2
    return th


def simulate(*, rod: Rod, case: str, initial: TravellingLoop | AngleProfile, duration: float,
             numerics: Numerics = Numerics(), handle_tension: float = 0.0, winding: int = 1,
             n_frames: int = 40, on_level: Callable | None = None) -> WhipRun:
    """Integrate the scaled planar whip equations (2.40-2.42) with the scheme of :mod:`scheme`.

    rod: :class:`Rod`; case: 'I' (quasi-periodic), 'II' (handle pulled with constant tension, angle
    clamped), 'III' (handle clamped), 'IV' (handle pinned, free to swivel); the tip is free in II-IV.
    initial: :class:`TravellingLoop` or :class:`AngleProfile`. duration [time units] (> 0).
    handle_tension: a [E pi R0^2], case II only. winding: w in phi(L) = phi(0) + 2 pi w (case I).
    n_frames: rod snapshots kept in ``frames``. on_level(level, t, positions (N+1, 2), theta (N,)):
    optional callback after each new time level (for recorders; no I/O happens here).
    """
    # ---------------------------------------------------------------- validation (before any work)
    if case not in scheme.CASES:
        raise fail("case", "one of 'I', 'II', 'III', 'IV'", "-", case)
    if not isinstance(rod, Rod):
        raise fail("rod", "a solvers.whip.Rod", "-", type(rod).__name__)
    if not isinstance(numerics, Numerics):
        raise fail("numerics", "a solvers.whip.Numerics", "-", type(numerics).__name__)
    check_number("duration", duration, "time units", lo=0.0, lo_open=True, hi=1e9)
    check_number("handle_tension", handle_tension, "E pi R0^2", lo=-1e6, hi=1e6)
    if case != "II" and handle_tension != 0.0:
        raise fail("handle_tension", "0 unless case = 'II'", "E pi R0^2", handle_tension,
                   f"case {case} has no prescribed handle tension")
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or not 0 <= n_frames <= 100000:
        raise fail("n_frames", "an integer in [0, 100000]", "-", n_frames)
    if isinstance(initial, TravellingLoop):
        check_number("center", initial.center, "R0/2", lo=0.0, hi=rod.length,
                     why="the loop top must lie on the rod")
    elif not isinstance(initial, AngleProfile):
        raise fail("initial", "a TravellingLoop or an AngleProfile", "-", type(initial).__name__)
    N = int(numerics.n_segments)
    h = rod.length / N
    s_nodes = np.arange(N + 1) * h
    s_edges = (np.arange(N) + 0.5) * h
    dn, de = rod.delta_at(s_nodes), rod.delta_at(s_edges)
    g = scheme.build_grid(case=case, length=rod.length, n_edges=N, courant=numerics.courant,
                          delta_nodes=dn, delta_edges=de, winding=winding, tension=handle_tension)
    tau = g.tau
    n_levels = max(2, int(round(duration / tau)) + 1)        # levels 0..n_levels-1

    # ---------------------------------------------------------------- initial levels 0 and 1
    if isinstance(initial, TravellingLoop):
        lp = dict(speed=initial.speed, gamma=initial.gamma, center=initial.center)
        if case == "I":       # the quasi-periodic loop (the sum of its images): no kink at the seam
            th0, th1 = (periodic_loop(s_edges, tt, **lp, period=rod.length)["phi"] for tt in (0.0, tau))
            hx = periodic_loop(np.zeros(1), tau, **lp, period=rod.length)
            v0 = np.array([hx["dx"][0], hx["dy"][0]])
            X00 = np.array([0.0, exact_loop(np.zeros(1), 0.0, **lp)["y"][0]])
        else:
            # the handle angle starts at 0: no kink at the clamp (II, III), the same data for IV
            off = clamp_offset(s_edges, **lp)
            th0, th1 = (exact_loop(s_edges, tt, **lp)["phi"] - off for tt in (0.0, tau))
            hx0, hx1 = (exact_loop(np.zeros(1), tt, **lp) for tt in (0.0, tau))
            v0 = np.array([hx1["x"][0] - hx0["x"][0], hx1["y"][0] - hx0["y"][0]])
            X00 = np.zeros(2)
    else:
        th0 = _as_edge_array("theta", initial.theta, g)
        thd = np.zeros(N) if initial.theta_dot is None else _as_edge_array("theta_dot", initial.theta_dot, g)
        th1 = th0 + tau * thd
        hv = np.asarray(initial.handle_velocity, dtype=float)
        if hv.shape != (2,) or not np.all(np.isfinite(hv)):
            raise fail("handle_velocity", "a finite pair (vx, vy)", "c0", initial.handle_velocity)
        v0 = tau * hv
        X00 = np.zeros(2)
    if case == "I":
        P0 = h * np.array([np.cos(th0).sum(), np.sin(th0).sum()])
        th1 = _project_period(th1, P0, h)
    if case in ("III", "IV"):
        v0 = np.zeros(2)
    X0 = scheme.positions_from_angles(g, th0, X00)
    X1 = scheme.positions_from_angles(g, th1, X00 + v0)

    # ---------------------------------------------------------------- storage
    nh = n_levels - 1
    ser = {k: np.zeros(nh) for k in ("t_half", "energy", "energy_rot", "energy_trans", "energy_bend",
                                     "handle_work", "angmom", "tip_speed", "loop_speed")}
    ser["momentum"] = np.zeros((nh, 2))
    for k in ("t", "loop_s", "loop_height", "loop_delta"):
        ser[k] = np.full(n_levels, np.nan)
    ser["tip"] = np.zeros((n_levels, 2))
    ser["handle"] = np.zeros((n_levels, 2))
    ser["newton_iterations"] = np.zeros(max(nh - 1, 0), dtype=np.int64)
    frame_every = max(1, (n_levels - 1) // max(n_frames - 1, 1)) if n_frames else 0
    frames, frame_t = [], []

    def record_level(n, th, X):
        t = n * tau
        ser["t"][n] = t
        ser["tip"][n] = X[-1]
        ser["handle"][n] = X[0]
        st, ht = loop_top(g, th, X)
        ser["loop_s"][n], ser["loop_height"][n] = st, ht
        if math.isfinite(st):
            ser["loop_delta"][n] = float(np.interp(st, g.s_nodes, g.delta_nodes))
        if frame_every and (n % frame_every == 0 or n == n_levels - 1) and len(frames) < n_frames + 1:
            frames.append(X.copy())
            frame_t.append(t)
        if on_level is not None:
            on_level(n, t, X, th)

    def record_half(k, tha, thb, Xa, Xb):
        e, er, et, eb = scheme.energy_half(g, tha, thb, Xa, Xb)
        L, P = scheme.momenta_half(g, tha, thb, Xa, Xb)
        ser["t_half"][k] = (k + 0.5) * tau
        ser["energy"][k], ser["energy_rot"][k], ser["energy_trans"][k], ser["energy_bend"][k] = e, er, et, eb
        ser["handle_work"][k] = g.tension * 0.5 * (Xa[0, 0] + Xb[0, 0]) if case == "II" else 0.0
        ser["angmom"][k], ser["momentum"][k] = L, P
        ser["tip_speed"][k] = float(np.hypot(*(Xb[-1] - Xa[-1]))) / tau
        ser["loop_speed"][k] = (ser["loop_s"][k + 1] - ser["loop_s"][k]) / tau

    record_level(0, th0, X0)
    record_level(1, th1, X1)
    record_half(0, th0, th1, X0, X1)

    if case == "I":
        F = np.zeros((N, 2))
    else:
        F = scheme.solve_forces(g, th1 + (th1 - th0), th1, th0)
    th_old, th, X_old, X = th0, th1, X0, X1
    th_older, F_old = None, F
    status, message = Status.OK, f"reached t = {(n_levels - 1) * tau:.6g} in {n_levels - 2} steps"
    steps = 0
    for n in range(1, n_levels - 1):
        # predictors: quadratic extrapolation of theta, linear of F (only speed up the Newton solve)
        guess = None if th_older is None else 3 * th - 3 * th_old + th_older
        Fg = F if n < 3 else 2 * F - F_old
        th_new, F_new, its, ok, err = scheme.newton_step(g, th, th_old, Fg, tol=numerics.newton_tol,
                                                          max_iter=numerics.newton_max_iter, th_guess=guess)
        if not ok:
            dmax = float(np.max(np.abs(np.diff(th)))) / h if np.all(np.isfinite(th)) else math.nan
            status = Status.NOT_CONVERGED
            message = (f"step {n}: the Newton iteration for theta^{n + 1} did not converge at t = {n * tau:.6g} "
                       f"(last |delta theta| = {err:.3g} rad after {its} iterations; largest curvature "
                       f"{dmax:.3g} per R0/2); reduce the courant number (whip.courant) or increase n_segments")
            break
        steps += 1
        ser["newton_iterations"][n - 1] = its
        X_new = scheme.positions_from_angles(g, th_new, scheme.handle_update(g, X[0], X_old[0], F_new))
        record_level(n + 1, th_new, X_new)
        record_half(n, th, th_new, X, X_new)
        th_older, F_old = th_old, F
        th_old, th, X_old, X, F = th, th_new, X, X_new, F_new
    nl = steps + 2
    series = {k: (v[:nl] if k in ("t", "loop_s", "loop_height", "loop_delta", "tip", "handle") else
                  v[:steps] if k == "newton_iterations" else v[:nl - 1]) for k, v in ser.items()}
    return WhipRun(status=status, message=message, grid=g, steps=steps, series=series,
                   frames=np.array(frames) if frames else None, frame_t=np.array(frame_t) if frames else None,
                   theta=th, positions=X, forces=F)


__all__ = ["Status", "Rod", "Numerics", "TravellingLoop", "AngleProfile", "WhipRun", "simulate", "loop_top",
           "WhipInputError"]

"""Cross-check of the perversion BVP (solvers.perversion) against a DER rod (solvers.der).

Two protocols, both on a naturally curved DER rod (rest curvature kappa_n = kappa_hat along m1) of length L
with both ends held against rotation and an axial force T e_z on the last node:

1. :func:`from_orbit` (the comparison): the rod is laid on the BVP orbit over |s| <= L/2; its first edge is
   clamped and its last edge is fixed in x, y and twist (free in z) at the orbit's end state; static Newton
   relaxes it to the DER equilibrium. The continuum solution of this problem is the orbit itself (the lab
   force is T e_z everywhere), so every difference is DER discretisation error (measured: second order in dl).
2. :func:`make_straight` + :func:`nucleate` (nucleation by a tension ramp):
   the rod lies straight on the z axis with both end edges clamped on the axis, is pulled at T_start > T_c,
   and the tension is lowered linearly in time with viscous damping (implicit Euler) to the study tension,
   then held; a small lateral seed nucleates the instability; static Newton polishes the state. A fast ramp
   on a long rod forms several perversions (3 sign changes of kappa3 for L = 40, 60 m with a 20 s ramp to
   0.8 T_c; tools/perversion_der_crosscheck.py tabulates it against L and the ramp rate).
3. :func:`make_straight` + :func:`nucleate_single` + :func:`lower_statically` (one centred perversion, by mode
   selection): the straight clamped rod loses stability first to the fundamental clamped mode (one sign change
   of kappa3, at the centre; :func:`mode_onsets` for the continuum, :func:`der_mode_onsets` for the DER rod at
   its dl). The tension is ramped to a hold tension between the onsets of the first and the second mode, so that
   only the one-perversion mode grows from the centred symmetric seed, held (light damping) until that mode has
   a finite amplitude, then lowered by static continuation to the study tensions; :func:`measure` compares each
   equilibrium with the BVP orbit.

Units. Physical SI in the DER; the rod is chosen with EI = 1 N m^2 and kappa_hat = 1/m by default so that the
perversion solver's scaled units (length 1/kappa_hat, force EI kappa_hat^2) are metres and newtons.
Every length below is in metres, curvatures in 1/m, tensions in N unless stated ("T/T_c" is dimensionless).

Measurements of a DER equilibrium (:func:`measure`):
* the centre s_c: the zero of the material twist density kappa3 nearest the middle of the rod;
* the asymptotic helix in two windows a <= |s - s_c| and a <= dist(s, ends), a = n_decay / rho_slow:
  the material curvature |kappa1 + i kappa2| and twist kappa3 (integrated DER values / Voronoi length),
  and a geometric fit (circle fit of the node positions projected on the xy plane, then z linear in the
  unwrapped angle) giving kappa = R/(R^2 + c^2), tau = c/(R^2 + c^2);
* the total twist: sum of the DER twist (theta differences plus reference twist) over the whole rod and
  (equal to int kappa3 ds) and, with kappa3 linear between nodes, over the central window |s - s_c| <= w;
* the centreline: RMS distance over |s - s_c| <= w between the DER nodes and the BVP centreline at the same
  material arclength after an optimal rigid alignment (Kabsch).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline, interp1d

from ..schema import ConfigError


class Status(str, enum.Enum):
    OK = "ok"
    FAILED = "failed"


def _check(name, value, unit, lo, hi, *, lo_open=True, hi_open=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    lb = "(" if lo_open else "["
    rb = ")" if hi_open else "]"
    bad = not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi)
    if bad:
        raise ConfigError(f"{name}: must be a finite number in {lb}{lo:g}, {hi:g}{rb} [{unit}], got {value!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class CrossCheckParams:
    """Parameters of the DER perversion experiment.

    length [m]: rod length L, in (5/kappa_hat, 1e4/kappa_hat]. dl [m]: edge length, in (0, L/20].
    kappa_hat [1/m]: natural curvature, > 0. Gamma [-]: GJ/EI in [0.5, 1] (Poisson ratio 1/Gamma - 1).
    EI [N m^2]: bending stiffness, > 0. slenderness [-]: rod radius times kappa_hat, in (0, 0.1]
    (sets EA/EI = 4/r^2: a nearly inextensible rod). line_density [kg/m] > 0.
    bump [m]: amplitude of the nucleating seed (see make_straight), >= 0.
    damping [1/s] >= 0; dt [s] > 0: the time step of the damped dynamics.
    ramp_time, hold_time [s]: duration of the tension ramp from T_start to the first tension, and of the hold.
    T_start [T_c]: the tension at which the straight rod starts, > 1.
    n_decay [-]: windows start n_decay / rho_slow away from the centre and from the ends.
    window [m]: half width w of the central window for the twist and the centreline, > 0.
    Only length, dl, kappa_hat, Gamma, EI, slenderness, n_decay and window matter for from_orbit.
    """
    length: float = 60.0
    dl: float = 0.2
    kappa_hat: float = 1.0
    Gamma: float = 0.75
    EI: float = 1.0
    slenderness: float = 0.01
    line_density: float = 1.0
    bump: float = 1e-3
    damping: float = 1.0
    dt: float = 0.1
    ramp_time: float = 20.0
    hold_time: float = 60.0
    T_start: float = 1.02
    n_decay: float = 6.0
    window: float = 10.0

    def __post_init__(self):
        _check("kappa_hat", self.kappa_hat, "1/m", 0.0, 1e6)
        _check("length", self.length, "m", 5.0 / self.kappa_hat, 1e4 / self.kappa_hat)
        _check("dl", self.dl, "m", 0.0, self.length / 20.0)
        _check("Gamma", self.Gamma, "-", 0.5, 1.0, lo_open=False)
        _check("EI", self.EI, "N m^2", 0.0, 1e9)
        _check("slenderness", self.slenderness, "-", 0.0, 0.1)
        _check("line_density", self.line_density, "kg/m", 0.0, 1e6)
        _check("bump", self.bump, "m", 0.0, 0.1 * self.length, lo_open=False)
        _check("damping", self.damping, "1/s", 0.0, 1e6, lo_open=False)
        _check("dt", self.dt, "s", 0.0, 1e3)
        _check("ramp_time", self.ramp_time, "s", 0.0, 1e6, lo_open=False)
        _check("hold_time", self.hold_time, "s", 0.0, 1e6)
        _check("T_start", self.T_start, "T_c", 1.0, 10.0)
        _check("n_decay", self.n_decay, "-", 0.0, 100.0)
        _check("window", self.window, "m", 0.0, 0.5 * self.length)

    @property
    def T_c(self) -> float:
        """Critical tension EI kappa_hat^2 / Gamma [N]."""
        return self.EI * self.kappa_hat ** 2 / self.Gamma

    def n_edges(self) -> int:
        return max(20, int(round(self.length / self.dl)))

    def material(self):
        from solvers.der import RodMaterial
        r = self.slenderness / self.kappa_hat
        young = 4.0 * self.EI / (math.pi * r ** 4)
        density = self.line_density / (math.pi * r ** 2)
        return RodMaterial(radius=r, density=density, young=young, poisson=1.0 / self.Gamma - 1.0,
                           kappa_n=self.kappa_hat)


@dataclass
class Experiment:
    """A DER rod with its constraints and load (mutable: the rod moves)."""
    params: CrossCheckParams
    rod: object
    constraints: object
    tension: float = 0.0
    force_tol: float = 1e-9  # [T_c] Newton tolerance on the largest residual force
    max_iter: int = 300      # Newton iterations (the DER Hessian omits terms in the twisting moment: linear rate)

    def loads(self, T: float):
        from solvers.der import Loads
        f = np.zeros((self.rod.n_nodes, 3))
        f[-1, 2] = T
        return Loads(force=f)

    def settings(self):
        from solvers.der import NewtonSettings
        return NewtonSettings(force_tol=self.force_tol * self.params.T_c, max_iter=self.max_iter, max_cuts=8)

    def rest_arclength(self) -> np.ndarray:
        """(n_nodes,) material arclength of the nodes from the first one [m]."""
        return np.concatenate([[0.0], np.cumsum(self.rod.l_rest)])


def from_orbit(params: CrossCheckParams, orbit, T_over_Tc: float) -> tuple[Experiment, Status, str]:
    """A DER rod laid on the BVP centreline over |s| <= L/2 (material frame m1 = -d2, m2 = d1 of the orbit, so
    that the DER's kappa1 > 0 (bending towards m1) is the orbit's kappa1), with its first edge clamped and its
    last edge held in x, y and twist at the orbit's end state, pulled by T e_z on the last node, and relaxed
    by static Newton. The continuum solution of this problem is the orbit restricted to |s| <= L/2."""
    from solvers.der import Environment, Rod, StepStatus, solve_static
    from solvers.perversion import reconstruct_centreline
    p = params
    kh = p.kappa_hat
    if 0.5 * p.length * kh > orbit.S:
        raise ConfigError(f"length: must be at most 2 S/kappa_hat = {2 * orbit.S / kh:.4g} [m] (the orbit's "
                          f"length), got {p.length!r}")
    n = p.n_edges()
    s = np.linspace(-0.5 * p.length, 0.5 * p.length, n + 1)
    cl = reconstruct_centreline(orbit, s_max=0.5 * p.length * kh, n=max(4001, 8 * n + 1))
    x = CubicSpline(cl.s / kh, cl.x / kh, axis=0)(s)
    mid = 0.5 * (s[1:] + s[:-1])
    d1 = -interp1d(cl.s / kh, cl.R[:, :, 1], axis=0, kind="cubic")(mid)
    t = np.diff(x, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    d1 -= np.sum(d1 * t, axis=1)[:, None] * t
    d1 /= np.linalg.norm(d1, axis=1)[:, None]
    rod = Rod(x - x[0], material=p.material(), d1=d1, l_rest=np.full(n, p.length / n))
    rod.set_natural_curvature(kh)
    c = _constrain_at(rod)
    exp = Experiment(params=p, rod=rod, constraints=c, tension=T_over_Tc * p.T_c)
    rep = solve_static(rod, constraints=c, env=Environment(gravity=0.0), settings=exp.settings(),
                       loads=exp.loads(exp.tension))
    if rep.status is not StepStatus.CONVERGED:
        return exp, Status.FAILED, f"static solve from the orbit (dl = {p.length / n:.4g} m): {rep.message}"
    return exp, Status.OK, f"converged in {rep.iterations} Newton iterations"


def _constrain_at(rod):
    """First edge clamped where it is; last edge: both nodes fixed in x, y where they are, twist fixed."""
    from solvers.der import Constraints
    c = Constraints.for_rod(rod)
    n = rod.n_nodes
    c.clamp_start(rod)
    c.fix_node(rod, n - 2, components=(0, 1))
    c.fix_node(rod, n - 1, components=(0, 1))
    c.fix_edge(rod, n - 2)
    return c


def _constrain(rod):
    from solvers.der import Constraints
    c = Constraints.for_rod(rod)
    n = rod.n_nodes
    c.fix_node(rod, 0, [0.0, 0.0, 0.0])
    c.fix_node(rod, 1, [0.0, 0.0, rod.l_rest[0]])
    c.fix_edge(rod, 0, 0.0)
    c.fix_node(rod, n - 2, [0.0, 0.0, 0.0], components=(0, 1))
    c.fix_node(rod, n - 1, [0.0, 0.0, 0.0], components=(0, 1))
    c.fix_edge(rod, n - 2, 0.0)
    return c


def make_straight(params: CrossCheckParams, *, helix_rate: float = 0.0) -> Experiment:
    """The straight rod along +z with d1 = +x, natural curvature kappa_hat along m1, and the nucleating seed.

    helix_rate [1/m]: 0 for the Gaussian bump (y direction, normal to the plane of the natural curvature, width
    2/kappa_hat, amplitude params.bump); > 0 for a seed of two helices of opposite handedness meeting at the
    centre: lateral displacement bump * (cos phi, sin phi), phi = helix_rate |s - L/2|, tapered over 2/kappa_hat
    at the ends.
    """
    from solvers.der import Rod
    n = params.n_edges()
    dl = params.length / n
    s = np.arange(n + 1) * dl
    x = np.zeros((n + 1, 3))
    x[:, 2] = s
    if params.bump > 0:
        w = 2.0 / params.kappa_hat
        if helix_rate > 0:
            phi = helix_rate * np.abs(s - 0.5 * params.length)
            env = params.bump * np.tanh(s / w) * np.tanh((params.length - s) / w)
            x[:, 0] += env * (np.cos(phi) - 1.0)
            x[:, 1] += env * np.sin(phi)
        else:
            x[:, 1] += params.bump * np.exp(-0.5 * ((s - 0.5 * params.length) / w) ** 2)
        x[:2, :2] = x[-2:, :2] = 0.0
    rod = Rod(x, material=params.material())  # space-parallel reference frame from d1 = +x at the clamp
    rod.set_natural_curvature(params.kappa_hat)
    return Experiment(params=params, rod=rod, constraints=_constrain(rod))


@dataclass(frozen=True, kw_only=True)
class RunLog:
    """status, message; steps: dynamic steps; t_end [s]; kinetic (n,) [J] at every step; tension (n,) [N]."""
    status: Status
    message: str
    steps: int = 0
    t_end: float = 0.0
    kinetic: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tension: np.ndarray = field(default_factory=lambda: np.zeros(0))


def nucleate(exp: Experiment, T_over_Tc: float) -> RunLog:
    """Damped dynamics: tension ramp from T_start T_c to T_over_Tc T_c over ramp_time, hold for hold_time,
    then static Newton at T (on failure the rod is left at the end of the dynamics and the log says so)."""
    from solvers.der import Environment, StepStatus, solve_static, step
    p = exp.params
    _check("T_over_Tc", T_over_Tc, "T_c", 0.0, 1.0, hi_open=True)
    env = Environment(gravity=0.0, damping=p.damping)
    settings = exp.settings()
    n_steps = int(math.ceil((p.ramp_time + p.hold_time) / p.dt))
    kin, ten = np.zeros(n_steps), np.zeros(n_steps)
    for k in range(n_steps):
        t = (k + 1) * p.dt
        frac = min(1.0, t / p.ramp_time) if p.ramp_time > 0 else 1.0
        T = p.T_c * (p.T_start + frac * (T_over_Tc - p.T_start))
        rep = step(exp.rod, p.dt, constraints=exp.constraints, env=env, settings=settings, loads=exp.loads(T))
        ten[k] = T
        kin[k] = exp.rod.kinetic_energy()
        if rep.status is not StepStatus.CONVERGED:
            return RunLog(status=Status.FAILED, message=f"dynamic step {k} at t = {t:.3g} s: {rep.message}",
                          steps=k, t_end=t, kinetic=kin[:k], tension=ten[:k])
    T = T_over_Tc * p.T_c
    rep = solve_static(exp.rod, constraints=exp.constraints, env=Environment(gravity=0.0),
                       settings=settings, loads=exp.loads(T))
    exp.tension = T
    if rep.status is not StepStatus.CONVERGED:
        return RunLog(status=Status.FAILED, message=f"static polish at T = {T_over_Tc:g} T_c: {rep.message}",
                      steps=n_steps, t_end=n_steps * p.dt, kinetic=kin, tension=ten)
    return RunLog(status=Status.OK, message="equilibrium reached", steps=n_steps, t_end=n_steps * p.dt,
                  kinetic=kin, tension=ten)


# ------------------------------------------------------------------------------------- single nucleation

#: k L of the first three clamped-clamped Euler modes: 2 pi (symmetric u_y), the root of tan(x/2) = x/2
#: (antisymmetric), 4 pi (symmetric)
CLAMPED_KL = (2.0 * math.pi, 8.986818916449, 4.0 * math.pi)


def mode_onsets(params: CrossCheckParams) -> tuple[float, float, float]:
    """Tensions [T_c] at which the first three modes of the straight clamped rod become unstable.

    Linearising the rod energy about the straight rod (natural curvature kappa_hat along m1 = x, lateral
    displacement u_y out of that plane, material twist angle theta) couples u_y and theta through the term
    -EI kappa_hat theta u_y''. Minimising over theta with both ends held against rotation (zero total twist)
    gives GJ theta' = -EI kappa_hat u_y', and u_y obeys Euler's beam under the compressive load T_c - T with
    clamped ends: T_n = T_c - EI k_n^2, k_n L in CLAMPED_KL. The twist density kappa3 = theta' ~ -u_y' of the
    first mode (u_y ~ 1 - cos(2 pi s/L)) changes sign once, at the centre: one perversion. The DER Hessian of
    the straight rod gives the same onsets (tests/test_perversion_der.py)."""
    p = params
    return tuple(1.0 - p.EI * (kl / p.length) ** 2 / p.T_c for kl in CLAMPED_KL)


def _straight_hessian(params: CrossCheckParams, T_over_Tc: float):
    """(mass-weighted sparse DER Hessian over the free DOFs, 1/sqrt(mass), free, exp) of the straight clamped rod
    (make_straight without the seed) in static equilibrium at T_over_Tc T_c. The dead end load adds no stiffness;
    the tension enters through the stretched state."""
    from scipy import sparse
    from solvers.der import Environment, StepStatus, elastic_hessian_banded, solve_static
    p = CrossCheckParams(**{**params.__dict__, "bump": 0.0})
    exp = make_straight(p)
    rep = solve_static(exp.rod, constraints=exp.constraints, env=Environment(gravity=0.0), settings=exp.settings(),
                       loads=exp.loads(T_over_Tc * p.T_c))
    if rep.status is not StepStatus.CONVERGED:
        raise RuntimeError(f"straight rod at T = {T_over_Tc:g} T_c: {rep.message}")
    _, ab, free = elastic_hessian_banded(exp.rod, fixed=exp.constraints.fixed)
    band, n = (ab.shape[0] - 1) // 2, ab.shape[1]
    H = sparse.dia_matrix((ab, band - np.arange(2 * band + 1)), shape=(n, n)).tocsc()
    w = 1.0 / np.sqrt(exp.rod.mass[free])
    W = sparse.diags(w)
    return (W @ H @ W).tocsc(), w, free, exp


def straight_modes(params: CrossCheckParams, T_over_Tc: float, k: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(k lowest eigenvalues [1/s^2] of the mass-weighted DER Hessian of the straight clamped rod at T_over_Tc T_c,
    kappa3 of their modes (k, n_nodes) [arbitrary scale]): a negative eigenvalue is an unstable mode."""
    from scipy.sparse.linalg import eigsh
    A, w, free, exp = _straight_hessian(params, T_over_Tc)
    sigma = -0.5 * (2.0 * math.pi / params.length) ** 2 * params.T_c / params.line_density  # below the lowest
    lam, V = eigsh(A, k=k, sigma=sigma, which="LM")
    order = np.argsort(lam)
    lam, V = lam[order], V[:, order]
    k3 = np.zeros((k, exp.rod.n_nodes))
    for m in range(k):
        v = np.zeros(exp.rod.n_dofs)
        v[free] = w * V[:, m]
        k3[m, 1:-1] = np.diff(v[3::4]) / exp.rod.l_vor[1:-1]  # material twist density (reference twist: 2nd order)
    return lam, k3


def der_mode_onsets(params: CrossCheckParams, n: int = 2, xtol: float = 1e-5) -> tuple[float, ...]:
    """Tensions [T_c] at which the first n modes of the discrete straight clamped rod (at params.dl) become
    unstable: the zeros of its n lowest Hessian eigenvalues (brentq). They converge to mode_onsets as dl -> 0
    (measured: tests/test_perversion_der.py); at dl = 0.25/kappa_hat they lie ~0.01 T_c above it."""
    from scipy.optimize import brentq
    closed = mode_onsets(params)
    out = []
    for m in range(n):
        c = closed[m] if m < len(closed) else closed[-1]
        lo, hi = max(0.02, c - 0.05), min(1.2, c + 0.05)
        while straight_modes(params, lo, k=n)[0][m] > 0 and lo > 0.02:
            lo = max(0.02, lo - 0.1)
        while straight_modes(params, hi, k=n)[0][m] < 0 and hi < 1.2:
            hi = min(1.2, hi + 0.1)
        out.append(float(brentq(lambda f: straight_modes(params, f, k=n)[0][m], lo, hi, xtol=xtol)))
    return tuple(out)


def hold_tension(params: CrossCheckParams, fraction: float = 0.5, *, discrete: bool = True) -> float:
    """T_1 - fraction (T_1 - T_2) [T_c]: a tension at which only the fundamental (one-perversion) mode of the
    straight clamped rod is unstable (fraction in (0, 1)). discrete: the onsets of the DER rod at params.dl
    (der_mode_onsets), else the continuum mode_onsets."""
    _check("fraction", fraction, "-", 0.0, 1.0, hi_open=True)
    t1, t2, _ = mode_onsets(params)
    if t2 <= 0.0:
        raise ConfigError(f"length: must be above {CLAMPED_KL[1] * math.sqrt(params.EI / params.T_c):.4g} [m] "
                          f"for the second clamped mode to go unstable above T = 0, got {params.length!r}")
    if discrete:
        t1, t2 = der_mode_onsets(params, 2)
    return t1 - fraction * (t1 - t2)


def sign_changes(exp: Experiment, margin: float | None = None) -> np.ndarray:
    """Positions s [m] of the sign changes of kappa3 (linear interpolation between nodes), excluding the nodes
    within margin [m] of the ends (default 1/kappa_hat, the clamps' boundary layers)."""
    s, _, _, k3 = der_profiles(exp)
    m = 1.0 / exp.params.kappa_hat if margin is None else margin
    keep = (s >= m) & (s <= exp.params.length - m)
    return zero_crossings(s[keep], k3[keep])


def zero_crossings(s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Where the sampled profile y(s) changes sign [units of s]: linear interpolation between neighbouring
    samples of opposite sign. s, y: (n,), s increasing. Shared with the MuJoCo perversion scene."""
    hit = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return s[hit] - y[hit] * (s[hit + 1] - s[hit]) / (y[hit + 1] - y[hit])


def axis_distance_max(x: np.ndarray) -> float:
    """Largest distance of a point of x (n, 3) [m] from the z axis (the clamps' axis) [m]."""
    return float(np.max(np.hypot(x[:, 0], x[:, 1])))


def lateral_amplitude(exp: Experiment) -> float:
    """Largest distance of a node from the z axis (the clamps' axis) [m]."""
    return axis_distance_max(exp.rod.x)


@dataclass(frozen=True, kw_only=True)
class ScheduleLog:
    """Damped dynamics under a tension schedule. status, message; t (n,) [s]; T_over_Tc (n,); kinetic (n,) [J];
    amplitude (n,) [m] (lateral_amplitude); n_sign (n,) sign changes of kappa3 (every `every` steps, else -1);
    t_stop [s]: when the stop condition held (nan if never)."""
    status: Status
    message: str
    t: np.ndarray
    T_over_Tc: np.ndarray
    kinetic: np.ndarray
    amplitude: np.ndarray
    n_sign: np.ndarray
    t_stop: float = math.nan


def run_schedule(exp: Experiment, times, tensions, *, stop=None, every: int = 10) -> ScheduleLog:
    """Damped implicit-Euler dynamics (params.damping, params.dt) with T(t)/T_c piecewise linear through
    (times [s], tensions [T_c]), until times[-1] or until stop(exp, t, T_over_Tc) is true (checked every
    `every` steps). exp.tension is left at the last tension applied. Never returns NaNs: a failed step stops
    the run with a message naming the step, time and tension."""
    from solvers.der import Environment, StepStatus, step
    p = exp.params
    times, tensions = np.asarray(times, float), np.asarray(tensions, float)
    if times.ndim != 1 or times.shape != tensions.shape or times[0] != 0.0 or np.any(np.diff(times) < 0):
        raise ConfigError(f"times: must be a non-decreasing sequence from 0 [s] matching tensions, got {times!r}")
    for f in tensions:
        _check("tensions", f, "T_c", 0.0, 10.0)
    env = Environment(gravity=0.0, damping=p.damping)
    settings = exp.settings()
    n_steps = int(math.ceil(times[-1] / p.dt))
    out = {k: np.zeros(n_steps) for k in ("t", "T", "kin", "amp")}
    n_sign = np.full(n_steps, -1, dtype=int)
    t_stop, status, msg, k = math.nan, Status.OK, "schedule completed", -1
    for k in range(n_steps):
        t = (k + 1) * p.dt
        f = float(np.interp(t, times, tensions))
        rep = step(exp.rod, p.dt, constraints=exp.constraints, env=env, settings=settings, loads=exp.loads(f * p.T_c))
        if rep.status is not StepStatus.CONVERGED:
            status, msg = Status.FAILED, (f"dynamic step {k} at t = {t:.4g} s, T = {f:.4g} T_c: {rep.message}; "
                                          f"use a smaller dt than {p.dt:g} s or more damping")
            k -= 1
            break
        exp.tension = f * p.T_c
        out["t"][k], out["T"][k], out["kin"][k], out["amp"][k] = t, f, exp.rod.kinetic_energy(), lateral_amplitude(exp)
        if k % every == 0 or k == n_steps - 1:
            n_sign[k] = sign_changes(exp).size
            if stop is not None and stop(exp, t, f):
                t_stop, msg = t, f"stop condition reached at t = {t:.4g} s, T = {f:.4g} T_c"
                break
    n = k + 1
    return ScheduleLog(status=status, message=msg, t=out["t"][:n], T_over_Tc=out["T"][:n], kinetic=out["kin"][:n],
                       amplitude=out["amp"][:n], n_sign=n_sign[:n], t_stop=t_stop)


def nucleate_single(exp: Experiment, *, hold_fraction: float = 0.5, amplitude: float | None = None) -> ScheduleLog:
    """One centred perversion from the straight rod, by mode selection.

    The tension goes from params.T_start T_c down to T_hold = hold_tension(params, hold_fraction) (between the
    DER rod's onsets of the fundamental and the second clamped mode, so that only the one-perversion mode is
    unstable)
    over params.ramp_time, and is held there (damping params.damping) until kappa3 has exactly one sign change
    and the lateral amplitude has reached `amplitude` [m] (default: the radius kappa/(kappa^2 + tau^2) of the
    asymptotic helix at T_hold), at most params.hold_time. The rod is then in the basin of the one-perversion
    equilibrium; continue with :func:`lower_statically`. FAILED (message says what to change) if the hold
    ends first."""
    from solvers.perversion import RodParams, helix_from_tension
    p = exp.params
    f_hold = hold_tension(p, hold_fraction)
    if f_hold >= p.T_start:
        raise ConfigError(f"T_start: must be above the hold tension {f_hold:.4g} [T_c], got {p.T_start!r}")
    if amplitude is None:
        rp = RodParams(kappa_hat=1.0, A=1.0, Gamma=p.Gamma)
        h = helix_from_tension(min(f_hold, 0.999) * rp.T_c, rp)  # (coarse DER rods can hold above T_c)
        amplitude = h.kappa / (h.kappa ** 2 + h.tau ** 2) / p.kappa_hat

    def stop(e, t, f):
        return t >= p.ramp_time and sign_changes(e).size == 1 and lateral_amplitude(e) >= amplitude

    log = run_schedule(exp, [0.0, p.ramp_time, p.ramp_time + p.hold_time], [p.T_start, f_hold, f_hold], stop=stop)
    if log.status is Status.OK and not math.isfinite(log.t_stop):
        n = sign_changes(exp).size
        log = ScheduleLog(**{**log.__dict__, "status": Status.FAILED, "message": (
            f"hold_time: no single perversion after {p.hold_time:g} s at T = {f_hold:.5g} T_c ({n} sign changes of "
            f"kappa3, lateral amplitude {lateral_amplitude(exp):.3g} m < {amplitude:.3g} m); use a longer hold, a "
            f"larger bump than {p.bump:g} m or less damping than {p.damping:g} /s")})
    return log


_STATE = ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist")


def lower_statically(exp: Experiment, targets, *, max_step: float = 0.1, min_step: float = 1e-3):
    """Natural-parameter continuation in T by static Newton from the present state (exp.tension) to each target
    [T_c] in turn, in steps of at most max_step [T_c], halved (from the last converged state) on a failure down
    to min_step. Yields (T_over_Tc, status, message) at each target with exp holding the equilibrium; after a
    failure (yielded with Status.FAILED, the rod restored to its last converged state) it stops."""
    from solvers.der import Environment, StepStatus, solve_static
    _check("max_step", max_step, "T_c", 0.0, 1.0)
    _check("min_step", min_step, "T_c", 0.0, max_step)
    p = exp.params
    f = exp.tension / p.T_c
    for target in targets:
        _check("targets", target, "T_c", 0.0, 1.0, hi_open=True)
        h, solves, iters, last = max_step, 0, 0, ""
        polish = abs(f - target) <= 1e-12  # already there: one solve at the target
        while polish or abs(f - target) > 1e-12:
            g = target if abs(target - f) <= h else f + math.copysign(h, target - f)
            saved = {k: getattr(exp.rod, k).copy() for k in _STATE}
            rep = solve_static(exp.rod, constraints=exp.constraints, env=Environment(gravity=0.0),
                               settings=exp.settings(), loads=exp.loads(g * p.T_c))
            solves += 1
            iters += rep.iterations
            if rep.status is StepStatus.CONVERGED:
                f, polish = g, False
                exp.tension = g * p.T_c
                continue
            for k, v in saved.items():
                setattr(exp.rod, k, v)
            last = rep.message
            h *= 0.5
            if h < min_step or polish:
                what = (f"static polish at T = {g:.4g} T_c: {last}" if polish else
                        f"static continuation from T = {f:.4g} to {g:.4g} T_c: {last} (step halved below "
                        f"{min_step:g} T_c)")
                yield float(g), Status.FAILED, f"{what}; the rod is not at rest: hold it longer (run_schedule)"
                return
        yield float(target), Status.OK, f"{solves} static solves, {iters} Newton iterations"


# ----------------------------------------------------------------------------------------------- measuring

def helix_fit(x: np.ndarray):
    """(kappa, tau_signed, R, c, rms) of the helix about an axis parallel to z best fitting x (m, 3)."""
    A = np.column_stack([2 * x[:, 0], 2 * x[:, 1], np.ones(len(x))])
    b = x[:, 0] ** 2 + x[:, 1] ** 2
    (xc, yc, k), *_ = np.linalg.lstsq(A, b, rcond=None)
    R = math.sqrt(k + xc ** 2 + yc ** 2)
    phi = np.unwrap(np.arctan2(x[:, 1] - yc, x[:, 0] - xc))
    c, z0 = np.polyfit(phi, x[:, 2], 1)
    rms = float(np.sqrt(np.mean((np.hypot(x[:, 0] - xc, x[:, 1] - yc) - R) ** 2
                                + (x[:, 2] - (c * phi + z0)) ** 2)))
    den = R ** 2 + c ** 2
    return R / den, c / den, R, c, rms


def kabsch_rms(P: np.ndarray, Q: np.ndarray) -> float:
    """RMS distance between point sets P, Q (m, 3) after the optimal proper rigid motion of P onto Q."""
    Pc, Qc = P - P.mean(0), Q - Q.mean(0)
    U, _, Vt = np.linalg.svd(Pc.T @ Qc)
    d = np.sign(np.linalg.det(U @ Vt))
    Rm = U @ np.diag([1.0, 1.0, d]) @ Vt
    return float(np.sqrt(np.mean(np.sum((Pc @ Rm - Qc) ** 2, axis=1))))


@dataclass(frozen=True, kw_only=True)
class Comparison:
    """One DER equilibrium against the BVP orbit at the same tension (units in the module docstring).

    T_over_Tc, dl [m]; kappa_bvp, tau_bvp [1/m] (quartic + ellipse); kappa_mat, tau_mat: mean material
    curvature |kappa1 + i kappa2| and mean |kappa3| over both windows; kappa_fit, tau_fit: geometric helix fit
    (mean of both windows); handedness_ok: the two windows have opposite twist signs; twist_total [rad]
    over the whole rod; twist_centre [rad] over |s - s_c| <= w; centre_offset [m]: s_c - L/2;
    rms_centreline [m] over |s - s_c| <= w; lateral_force [-]: lateral reaction at the first clamp / T;
    window: (a, L/2 - a) distance range from the centre used for the helices [m].
    """
    T_over_Tc: float
    dl: float
    kappa_bvp: float
    tau_bvp: float
    kappa_mat: float
    tau_mat: float
    kappa_fit: float
    tau_fit: float
    handedness_ok: bool
    twist_total: float
    twist_centre: float
    centre_offset: float
    rms_centreline: float
    lateral_force: float
    window: tuple

    def rel(self, name: str) -> float:
        ref = self.kappa_bvp if name.startswith("kappa") else self.tau_bvp
        return getattr(self, name) / ref - 1.0


def der_profiles(exp: Experiment):
    """(s_nodes (n,), kappa1, kappa2, kappa3 (n,) per unit length at the nodes (0 at the two end nodes)) [m, 1/m]."""
    k1, k2, tw = exp.rod.curvatures()
    lv = exp.rod.l_vor.copy()
    lv[[0, -1]] = 1.0
    return exp.rest_arclength(), k1 / lv, k2 / lv, tw / lv


def find_centre(s, k3, L) -> float:
    """The zero of kappa3 nearest L/2, by linear interpolation [m]."""
    inner = np.arange(1, len(s) - 2)
    sign_change = inner[np.sign(k3[inner]) * np.sign(k3[inner + 1]) < 0]
    if sign_change.size == 0:
        raise RuntimeError("no sign change of kappa3: no perversion formed")
    roots = s[sign_change] - k3[sign_change] * (s[sign_change + 1] - s[sign_change]) / (
        k3[sign_change + 1] - k3[sign_change])
    return float(roots[np.argmin(np.abs(roots - 0.5 * L))])


def bvp_orbit(params: CrossCheckParams, T_over_Tc: float):
    """The BVP orbit at T_over_Tc (scaled units: length 1/kappa_hat, force EI kappa_hat^2)."""
    from solvers.perversion import RodParams, solve_bvp_orbit
    rp = RodParams(kappa_hat=1.0, A=1.0, Gamma=params.Gamma)  # length unit 1/kappa_hat
    # natural-parameter continuation from 0.9 T_c (the tanh guess fails far from T_c)
    fracs = [0.9] if T_over_Tc >= 0.9 else list(np.arange(0.9, T_over_Tc, -0.05))
    orbit = None
    for f in fracs + [T_over_Tc]:
        orbit = solve_bvp_orbit(rp, T=f * rp.T_c, guess=orbit)
        if not orbit.ok:
            raise RuntimeError(f"BVP orbit at T = {f:g} T_c failed: {orbit.message}")
    return orbit


def measure(exp: Experiment, orbit=None, *, end_margin: float | None = None) -> Comparison:
    """Compare exp's equilibrium with the BVP orbit at its tension (computed if not given).

    end_margin [m]: the helix windows end this far from the rod's ends (default a = n_decay/rho_slow, for the
    rods clamped on the axis, whose ends have boundary layers)."""
    from solvers.perversion import reconstruct_centreline, slowest_rate
    from solvers.der import elastic_gradient
    p = exp.params
    f = exp.tension / p.T_c
    orbit = orbit or bvp_orbit(p, f)
    kh = p.kappa_hat
    h = orbit.helix
    s, k1, k2, k3 = der_profiles(exp)
    L = p.length
    s_c = find_centre(s, k3, L)
    a = p.n_decay / (slowest_rate(h) * kh)
    r = s - s_c
    m = a if end_margin is None else end_margin
    left = (r <= -a) & (s >= m)
    right = (r >= a) & (s <= L - m)
    if left.sum() < 5 or right.sum() < 5:
        raise RuntimeError(f"length: the helix windows a = {a:.3g} m from the centre and the ends are empty; "
                           f"use a longer rod than {L:g} m")
    kap = np.hypot(k1, k2)
    kappa_mat = 0.5 * (kap[left].mean() + kap[right].mean())
    tau_mat = 0.5 * (abs(k3[left].mean()) + abs(k3[right].mean()))
    fl, fr = helix_fit(exp.rod.x[left]), helix_fit(exp.rod.x[right])
    handed = bool(np.sign(k3[left].mean()) != np.sign(k3[right].mean()) and np.sign(fl[1]) != np.sign(fr[1]))
    _, _, tw = exp.rod.curvatures()
    w = p.window
    central = np.abs(r) <= w
    # centreline: BVP at the same material arclength (scaled by kappa_hat); BVP has kappa3 = +tau at s < 0
    sgn = 1.0 if k3[left].mean() > 0 else -1.0
    cl = reconstruct_centreline(orbit, s_max=min(orbit.S, w * kh + 1.0), n=4001)
    xb = interp1d(cl.s, cl.x, axis=0, kind="cubic")(sgn * r[central] * kh) / kh
    rms = kabsch_rms(exp.rod.x[central], xb)
    rr = np.linspace(-w, w, 20001)  # int kappa3 over |s - s_c| <= w, kappa3 linear between nodes
    twist_c = float(np.trapezoid(np.interp(s_c + rr, s[1:-1], k3[1:-1]), rr))
    g = elastic_gradient(exp.rod)
    react = np.array([g[0:3] + g[4:7]]).ravel()
    return Comparison(T_over_Tc=f, dl=float(np.mean(exp.rod.l_rest)), kappa_bvp=h.kappa * kh, tau_bvp=h.tau * kh,
                      kappa_mat=float(kappa_mat), tau_mat=float(tau_mat),
                      kappa_fit=0.5 * (fl[0] + fr[0]), tau_fit=0.5 * (abs(fl[1]) + abs(fr[1])),
                      handedness_ok=handed, twist_total=float(np.sum(tw)), twist_centre=twist_c,
                      centre_offset=s_c - 0.5 * L, rms_centreline=rms,
                      lateral_force=float(np.hypot(react[0], react[1]) / exp.tension), window=(a, 0.5 * L - m))

"""The perversion: the R1-symmetric heteroclinic orbit joining X+ (s -> -inf) to X- (s -> +inf).

Two independent methods (EQUATIONS.md A.8):

* :func:`solve_bvp_orbit` -- ``scipy.integrate.solve_bvp`` on the half line s in [0, S]. At s = 0 the R1
  section F1 = F2 = kappa3 = 0; at s = S the projection conditions ell_k.(X(S) - X-) = 0 for the two left
  eigenvectors ell_k of the unstable eigenvalues of J(X-) (they remove the growing modes), and
  I1(X(S)) = I1(X-), which picks the helix out of the two-parameter family of fixed points. The full orbit is
  the R1 reflection.
* :func:`shoot_orbit` -- start on the unstable manifold of X+, X+ + eps (cos th b1 + sin th b2), integrate to
  the first zero of kappa3 and root-find th so that F1 = 0 there; F2 = 0 then follows from I3 = 0 wherever
  kappa2 != 0 (roots with F2 != 0 are rejected). Works away from T_c; close to T_c the fast/slow rate ratio
  makes it too stiff.

Scaled units as in :mod:`solvers.perversion.system`.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.optimize import brentq

from .helix import Helix, helix_from_kappa, helix_from_tension, linearise, normal_form_rate, slowest_rate
from .system import R1, PerversionInputError, RodParams, check_number, first_integrals, jacobian, rhs


class OrbitStatus(str, enum.Enum):
    OK = "ok"                        # converged, all checks passed
    NOT_CONVERGED = "not_converged"  # the solver did not converge (see message)
    REJECTED = "rejected"            # converged to something that is not the perversion (see message)


@dataclass(frozen=True, kw_only=True)
class BVPOptions:
    """Numerical options of the half-line BVP.

    S_factor: half length S = S_factor / rho_min, rho_min the slowest decay rate at X- [-], in [6, 200].
    tol: solve_bvp collocation tolerance [-], in (0, 1e-2].
    bc_tol: solve_bvp boundary-condition tolerance [-], in (0, 1e-2].
    max_nodes: mesh-node cap of solve_bvp [-], >= 100.
    n_initial: nodes of the initial mesh [-], >= 10.
    """
    S_factor: float = 24.0
    tol: float = 1e-8
    bc_tol: float = 1e-11
    max_nodes: int = 200_000
    n_initial: int = 300

    def __post_init__(self):
        check_number("S_factor", self.S_factor, "-", 6.0, 200.0, lo_open=False)
        check_number("tol", self.tol, "-", 0.0, 1e-2)
        check_number("bc_tol", self.bc_tol, "-", 0.0, 1e-2)
        check_number("max_nodes", self.max_nodes, "-", 100.0, None, lo_open=False)
        check_number("n_initial", self.n_initial, "-", 10.0, None, lo_open=False)


@dataclass(frozen=True, kw_only=True)
class PerversionOrbit:
    """A computed perversion.

    status, message: how the computation ended. method: 'bvp' or 'shooting'.
    helix: the asymptotic helix (kappa, tau, T, X+-). p: the rod parameters.
    s: (n,) arclength on [-S, S] [L], s = 0 the centre; X: (6, n) states along s.
    centre: (6,) X(0). S: half length [L]. n_nodes, n_iter: solver counters.
    invariant_drift: (3,) max_s |I_k(X(s)) - I_k(X-)| (units of I1, I2, I3).
    interp: callable s (m,) -> (6, m) on [-S, S] (cubic, by R1 reflection of the half-line solution).
    """
    status: OrbitStatus
    message: str
    method: str
    p: RodParams
    helix: Helix
    s: np.ndarray
    X: np.ndarray
    centre: np.ndarray
    S: float
    n_nodes: int = 0
    n_iter: int = 0
    invariant_drift: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    interp: Callable | None = None

    @property
    def ok(self) -> bool:
        return self.status is OrbitStatus.OK

    @property
    def T(self) -> float:
        return self.helix.T

    def end_error(self) -> float:
        """max(|X(S) - X-|, |X(-S) - X+|), the distance of the truncated ends from the helices."""
        return float(max(np.max(np.abs(self.X[:, -1] - self.helix.X_minus)),
                         np.max(np.abs(self.X[:, 0] - self.helix.X_plus))))

    def total_twist(self) -> float:
        """int kappa3 ds over [-S, S] [-] by the trapezoid rule on the solver mesh."""
        return float(np.trapezoid(self.X[5], self.s))

    def max_curvature(self) -> float:
        """max_s sqrt(kappa1^2 + kappa2^2) [1/L] (the local self-contact bound is 2/D).

        The maximum over the mesh nodes, refined on the interpolant over the two intervals around each of the three
        largest nodes (100 points per interval): the node maximum alone is a sampling of the curve, off by
        ~(h/2)^2 |kappa''|/2 (measured 5e-7 relative at tol 1e-8 on the 0.6 T_c orbit, larger than the orbit's own
        error there)."""
        k = np.hypot(self.X[3], self.X[4])
        best = float(np.max(k))
        if self.interp is None or len(self.s) < 3:
            return best
        for i in np.argsort(k)[-3:]:
            a, b = self.s[max(i - 1, 0)], self.s[min(i + 1, len(self.s) - 1)]
            Y = self.interp(np.linspace(a, b, 201))
            best = max(best, float(np.max(np.hypot(Y[3], Y[4]))))
        return best


def _make_interp(half_sol) -> Callable:
    def f(s):
        s = np.atleast_1d(np.asarray(s, float))
        Y = half_sol(np.abs(s))
        neg = s < 0
        if np.any(neg):
            Y[:, neg] = R1 @ Y[:, neg]
        return Y
    return f


def _drift(X: np.ndarray, h: Helix) -> np.ndarray:
    I = first_integrals(X, h.p)
    return np.max(np.abs(I - h.invariants[:, None]), axis=1)


def tanh_guess(s: np.ndarray, h: Helix, *, slaved: bool = True) -> np.ndarray:
    """Initial guess on s >= 0: kappa3 = -tau tanh(rho_NF s / 2), F1 = gamma kappa kappa3, F3 = gamma tau^2,
    kappa1 = kappa (A.8), and the components A.8 sets to 0 slaved to kappa3 by the equations of kappa3' and kappa1'
    (kappa1 held at kappa): kappa2 = Gamma kappa3' / ((1 - A) kappa - kappa_hat), F2 = -(A - Gamma) kappa2 kappa3.
    Returns (6, len(s)).

    kappa2 is second order (Gamma tau rho_NF / (2 kappa_hat) at the centre; 7.07e-4 at 0.999 T_c for A = 2, Gamma =
    1, where the BVP gives 7.07e-4), but it picks the orbit's sign of kappa2: with kappa2 = 0 the guess is
    symmetric between the two and, for A = 2 at 0.999 T_c, Newton stalled at residual 8e-4 between them while
    solve_bvp refined to max_nodes (also from 300 nodes at A = 1, but there it converged)."""
    rho = normal_form_rate(h)
    th = np.tanh(0.5 * rho * s)
    k3 = -h.tau * th
    dk3 = -0.5 * h.tau * rho * (1.0 - th ** 2)
    p = h.p
    Y = np.zeros((6, len(s)))
    Y[0] = h.gamma * h.kappa * k3
    Y[2] = h.gamma * h.tau ** 2
    Y[3] = h.kappa
    if slaved:
        Y[4] = p.Gamma * dk3 / ((1.0 - p.A) * h.kappa - p.kappa_hat)
        Y[1] = -(p.A - p.Gamma) * Y[4] * k3
    Y[5] = k3
    return Y


def half_length(h: Helix, options: BVPOptions) -> float:
    """S = S_factor / rho_slow [L], rho_slow the slowest decay rate (real part) at X-."""
    return options.S_factor / slowest_rate(h)


def _end_helix(T, kappa, p):
    """The helix at the orbit's ends, from exactly one of the tension T [E I1/L^2] or the curvature kappa [1/L]."""
    if (T is None) == (kappa is None):
        raise PerversionInputError("T, kappa: give exactly one of T [E I1/L^2] or kappa [1/L], got "
                                   f"T={T!r}, kappa={kappa!r}")
    return helix_from_tension(T, p) if T is not None else helix_from_kappa(kappa, p)


def solve_bvp_orbit(p: RodParams, *, T: float | None = None, kappa: float | None = None,
                    guess: PerversionOrbit | None = None, options: BVPOptions | None = None,
                    node_cap: int | None = None) -> PerversionOrbit:
    """The perversion at tension T (or asymptotic curvature kappa) by solve_bvp on the half line.

    p: rod parameters. T: axial tension in (0, T_c) [E I1/L^2], or kappa in (0, kappa_hat) [1/L] (give one).
    guess: a nearby orbit (continuation); see :func:`continuation_guess` for how it is mapped onto the new
    half line. Without it the tanh profile of the normal form is used (it converges only near T_c).

    Raises PerversionInputError before any work if the mesh the orbit needs (:func:`mesh_estimate`) exceeds
    ``options.max_nodes``. node_cap: solve_bvp's node cap for this attempt, below options.max_nodes (continuation:
    a step whose guess is too far fails fast and is halved, instead of refining to max_nodes first); None means
    options.max_nodes.
    """
    options = options or BVPOptions()
    h = _end_helix(T, kappa, p)
    lin = linearise(h.X_minus, p)
    if lin.n_unstable != 2 or lin.n_stable != 2:
        return _fail(h, "bvp", OrbitStatus.REJECTED,
                     f"X- has {lin.n_unstable} unstable and {lin.n_stable} stable directions (need 2 and 2)")
    S = half_length(h, options)
    need = mesh_estimate(h, options)
    if need > options.max_nodes:
        raise PerversionInputError(
            f"T: must be at least about {_lowest_tension_hint(p, options) / p.T_c:.3g} T_c for max_nodes = "
            f"{options.max_nodes} [E I1/L^2]: at T = {h.T / p.T_c:.4g} T_c the half line S = {options.S_factor:g}"
            f"/rho_slow = {S:.4g} L holds {S * _carrier(lin) / (2 * math.pi):.0f} turns of the nearly ring-shaped "
            f"rod and needs about {need:.0f} mesh nodes; raise max_nodes or lower S_factor, got T = {h.T!r}")
    cap = options.max_nodes if node_cap is None else int(min(node_cap, options.max_nodes))
    if guess is not None:
        x, Y = continuation_guess(guess, h, S, options)
        return _solve(h, x, Y, options, cap, continued=True)
    # from the tanh profile: A.8's guess; if it fails, the guess with kappa2 and F2 slaved (tanh_guess); each of
    # these two first attempts capped at FIRST_TRY_NODES; finally A.8's guess with the full cap
    x = _initial_mesh(S, options.n_initial)
    first = min(cap, max(FIRST_TRY_NODES, 2 * int(need)))
    o = None
    for slaved, c in [(False, first), (True, first)] + ([(False, cap)] if cap > first else []):
        o = _solve(h, x, tanh_guess(x, h, slaved=slaved), options, c, continued=False)
        if o.status is not OrbitStatus.NOT_CONVERGED:
            return o
    return o


#: node cap of the first two attempts of a solve from the tanh profile (solve_bvp_orbit without guess)
FIRST_TRY_NODES = 6000


def _solve(h: Helix, x: np.ndarray, Y: np.ndarray, options: BVPOptions, cap: int, *, continued: bool
           ) -> PerversionOrbit:
    """solve_bvp on the half line from mesh x and guess Y, with node cap ``cap``; validated."""
    p = h.p
    L = linearise(h.X_minus, p).left_unstable
    Xm = h.X_minus
    I1m = h.invariants[0]
    S = float(x[-1])

    def fun(s, y):
        return rhs(y, p)

    def fun_jac(s, y):
        return jacobian(y, p)

    def bc(ya, yb):
        return np.concatenate([[ya[0], ya[1], ya[5]], L @ (yb - Xm), [first_integrals(yb, p)[0] - I1m]])

    Ja = np.zeros((6, 6))
    Ja[0, 0] = Ja[1, 1] = Ja[2, 5] = 1.0

    def bc_jac(ya, yb):
        Jb = np.zeros((6, 6))
        Jb[3:5] = L
        Jb[5] = [0.0, 0.0, 2.0, 2.0 * yb[3], 2.0 * p.A * yb[4], 2.0 * p.Gamma * yb[5]]
        return Ja, Jb

    sol = solve_bvp(fun, bc, x, Y, fun_jac=fun_jac, bc_jac=bc_jac, tol=options.tol, bc_tol=options.bc_tol,
                    max_nodes=cap)
    s_full, X_full = _reflect(sol.x, sol.y)
    interp = _make_interp(sol.sol)
    common = dict(method="bvp", p=p, helix=h, s=s_full, X=X_full, centre=sol.y[:, 0].copy(), S=S,
                  n_nodes=len(sol.x), n_iter=int(sol.niter), interp=interp)
    if not sol.success:
        return PerversionOrbit(status=OrbitStatus.NOT_CONVERGED, message=f"solve_bvp: {sol.message}",
                               invariant_drift=_drift(X_full, h), **common)
    orbit = PerversionOrbit(status=OrbitStatus.OK, message="converged", invariant_drift=_drift(X_full, h), **common)
    return _validate(orbit, continued=continued)


#: mesh nodes per turn (per 2 pi / carrier frequency) solve_bvp settles on at tol = 1e-8 (measured at
#: T = 1e-3 .. 0.05 T_c: 19-21); measured 12.6 at tol = 1e-6, hence the estimate's factor (tol/1e-8)^(-0.11)
NODES_PER_TURN = 21.0


def _carrier(lin) -> float:
    """Largest |Im lambda| of the unstable eigenvalues at X- [1/L]: the turn rate of the oscillatory tails (0 for
    real eigenvalues, near T_c)."""
    w = lin.eigenvalues
    un = w.real > 1e-9 * max(1.0, float(np.max(np.abs(w))))
    return float(np.max(np.abs(w.imag[un]))) if np.any(un) else 0.0


#: |Im lambda| / Re lambda at X- above which :func:`oscillatory` is true
OSCILLATORY_RATIO = 3.0


def oscillatory(h: Helix) -> bool:
    """True when the tails of the orbit turn much faster than they decay (complex quartet with |Im| > 3 Re at
    X-; about T < 0.2 T_c for A = 1, Gamma = 0.75): the regime towards the ring, where the orbit is a slowly
    modulated, nearly ring-shaped coil of about S |Im|/(2 pi) turns per half line. (With the threshold at
    |Im| = Re, a 4-orbit family from 0.999 T_c stalled at 0.37 T_c: stretching suits the wide steps there.)"""
    lin = linearise(h.X_minus, h.p)
    return _carrier(lin) > OSCILLATORY_RATIO * slowest_rate(h)


def mesh_estimate(h: Helix, options: BVPOptions) -> float:
    """Mesh nodes the converged half-line orbit needs, estimated before any solve [-]: NODES_PER_TURN
    (tol/1e-8)^(-0.11) per turn of the oscillatory tails over S, at least options.n_initial."""
    lin = linearise(h.X_minus, h.p)
    S = half_length(h, options)
    turns = S * _carrier(lin) / (2.0 * math.pi)
    return max(float(options.n_initial), NODES_PER_TURN * (options.tol / 1e-8) ** -0.11 * turns)


def _lowest_tension_hint(p: RodParams, options: BVPOptions) -> float:
    """The tension at which mesh_estimate reaches options.max_nodes (bisection in log T) [1/L^2]."""
    lo, hi = 1e-12 * p.T_c, 0.5 * p.T_c
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if mesh_estimate(helix_from_tension(mid, p), options) > options.max_nodes:
            lo = mid
        else:
            hi = mid
    return hi


def continuation_guess(guess: PerversionOrbit, h: Helix, S: float, options: BVPOptions):
    """Initial mesh and guess (x (n,), Y (6, n)) on [0, S] from a solved neighbour ``guess``.

    Near T_c (real eigenvalues at X-) the orbit is a monotone front of width 1/rho_slow: the old profile is
    stretched to the new half length. Away from T_c (:func:`oscillatory`) the orbit turns about once per ring
    circumference, at a rate (|Im lambda| ~ kappa_hat) that hardly changes with T, while its envelope widens like
    1/rho_slow: stretching would shift the phase of the turns by (S/S_old - 1) times their number, so the old
    profile is kept at the same arclength and continued by its end state beyond S_old. In both cases the mesh is
    distributed like the neighbour's refined one (:func:`_remesh`) and the profile is shifted so that its end is
    the new X-.
    """
    Xm = h.X_minus
    x_old = guess.s[guess.s >= 0.0]
    if oscillatory(h):
        x = _remesh(x_old, S, options.n_initial, stretch=False)
        Y = np.empty((6, len(x)))
        inside = x <= guess.S
        Y[:, inside] = guess.interp(x[inside])
        Y[:, ~inside] = guess.helix.X_minus[:, None]
        Y += np.minimum(x / S, 1.0)[None, :] * (Xm - guess.helix.X_minus)[:, None]
        return x, Y
    x = _remesh(x_old, S, options.n_initial, stretch=True)
    sig = x / S
    return x, guess.interp(sig * guess.S) + sig[None, :] * (Xm - guess.helix.X_minus)[:, None]


#: node count of a continuation mesh relative to the neighbour's refined mesh (:func:`_remesh`)
REMESH_FRACTION = 0.6


def _remesh(x_old: np.ndarray, S: float, n_min: int, *, stretch: bool) -> np.ndarray:
    """A mesh on [0, S] distributed like the refined half-line mesh x_old of a neighbour, with REMESH_FRACTION of
    the nodes that distribution puts on [0, S] (at least n_min).

    The local node density 1/h of x_old (smoothed over 11 intervals) is equidistributed; stretch = True maps
    [0, S_old] onto [0, S] (near T_c), stretch = False keeps the density at the same arclength and continues it
    beyond S_old with its mean over the last 20 % of x_old (the coil regime: the orbit's centre needs a fixed
    ~1000-2000 nodes, each further turn ~21 at tol 1e-8).

    A fresh mesh (n_initial nodes, or NODES_PER_TURN/2 per turn in the coil regime) took solve_bvp 3-5
    refinement passes per orbit; the neighbour's refined mesh itself makes the mesh grow from step to step
    (solve_bvp only adds nodes: 182 000 nodes summed over the 50-orbit benchmark against 40 000)."""
    h = np.diff(x_old)
    k = 5
    dens = np.convolve(np.pad(1.0 / h, k, mode="edge"), np.ones(2 * k + 1) / (2 * k + 1), mode="same")[k:-k]
    S_old = float(x_old[-1])
    if stretch:
        xs = x_old * (S / S_old)
        dens = dens * (S_old / S)
    else:
        keep = x_old < S
        xs = np.append(x_old[keep], S)
        tail = x_old[:-1] >= 0.8 * S_old
        d_tail = np.count_nonzero(tail) / (S_old - x_old[:-1][tail][0])
        dens = np.append(dens, d_tail)[:len(xs) - 1]
    cum = np.concatenate([[0.0], np.cumsum(dens * np.diff(xs))])
    m = max(int(n_min), int(REMESH_FRACTION * (cum[-1] + 1.0)))
    x = np.interp(np.linspace(0.0, cum[-1], m), cum, xs)
    x[0], x[-1] = 0.0, S
    return x


def _initial_mesh(S: float, n: int) -> np.ndarray:
    """n nodes on [0, S], twice as dense at the centre (where the orbit turns over) as at the end."""
    u = np.linspace(0.0, 1.0, n)
    return S * (0.5 * u + 0.5 * u ** 2)


def _reflect(s_half, X_half):
    s_full = np.concatenate([-s_half[:0:-1], s_half])
    X_full = np.concatenate([R1 @ X_half[:, :0:-1], X_half], axis=1)
    return s_full, X_full


def _fail(h: Helix, method: str, status: OrbitStatus, msg: str) -> PerversionOrbit:
    return PerversionOrbit(status=status, message=msg, method=method, p=h.p, helix=h, s=np.zeros(0),
                           X=np.zeros((6, 0)), centre=np.full(6, np.nan), S=float("nan"))


def _validate(orbit: PerversionOrbit, *, continued: bool = False) -> PerversionOrbit:
    """Reject a converged solution that is not the perversion: the straight rod, or the wrong end; and, for a solve
    from the tanh profile (continued = False), a twist |kappa3| above 1.5 tau (near T_c, where that profile is used,
    the perversion is monotone: max |kappa3|/tau = 1.000 .. 1.009 at T >= 0.8 T_c).

    The twist bound is not applied to continuation steps (continued = True): it is not a property of the perversion
    away from T_c. max |kappa3|/tau grows smoothly along the family (A = 2, Gamma = 2/3: 1.000 at 0.999 T_c, 1.232 at
    0.456, 1.474 at 0.287, 1.5015 at 0.269 T_c, where that orbit, drift 2e-11, ends 1.9e-11 from X+-, F3(0) = T to
    1e-11, was rejected and the family stalled); and in the coil regime kappa3 oscillates through zero on s > 0
    (from about 0.12 T_c for A = 1, Gamma = 0.75), so a sign condition on kappa3 is no criterion either."""
    h = orbit.helix
    k3c = orbit.X[5]
    msg = None
    if orbit.end_error() > 1e-3 * max(h.tau, 1e-300):
        msg = f"the ends are {orbit.end_error():.3g} from X+- (more than 1e-3 tau): not the heteroclinic"
    elif not continued and np.max(np.abs(k3c)) > 1.5 * h.tau:
        msg = f"|kappa3| reaches {np.max(np.abs(k3c)):.4g} > 1.5 tau: not the monotone perversion"
    if msg:
        return PerversionOrbit(**{**orbit.__dict__, "status": OrbitStatus.REJECTED, "message": msg})
    return orbit


# ------------------------------------------------------------------------------------ shooting

@dataclass(frozen=True, kw_only=True)
class ShootingOptions:
    """eps: distance from X+ of the starting point [-]; n_theta: angles scanned for sign changes [-];
    refine, refine_depth: where the angle-to-section map jumps (the heteroclinic sits at a fold of that map),
    the sector is cut into ``refine`` parts, up to ``refine_depth`` times;
    rtol, atol: solve_ivp tolerances; s_max: integration limit as a multiple of 1/rho_slow [-]."""
    eps: float = 1e-7
    n_theta: int = 16
    refine: int = 6
    refine_depth: int = 3
    rtol: float = 1e-12
    atol: float = 1e-14
    s_max: float = 200.0


def _shoot(theta, h: Helix, B: np.ndarray, opt: ShootingOptions, rho: float, dense=False):
    X0 = h.X_plus + opt.eps * (math.cos(theta) * B[:, 0] + math.sin(theta) * B[:, 1])

    def ev(s, y):
        return y[5]
    ev.terminal = True
    ev.direction = -1
    # skip the event at the start: kappa3 starts near +tau
    sol = solve_ivp(lambda s, y: rhs(y, h.p), (0.0, opt.s_max / rho), X0, method="DOP853", rtol=opt.rtol,
                    atol=opt.atol, events=ev, dense_output=dense)
    if sol.t_events[0].size == 0:
        return None, sol
    return sol.y_events[0][0], sol


def shoot_orbit(p: RodParams, *, T: float | None = None, kappa: float | None = None,
                options: ShootingOptions | None = None, n_out: int = 2001) -> PerversionOrbit:
    """The perversion by shooting from the unstable manifold of X+ to the R1 section (see module doc).

    Returns an orbit on [-s_c, s_c] with s = 0 at the centre, s_c the shooting length, sampled at n_out points
    per half. Status NOT_CONVERGED if no acceptable angle is found.
    """
    opt = options or ShootingOptions()
    h = _end_helix(T, kappa, p)
    lin = linearise(h.X_plus, p)
    B = lin.unstable_basis
    rho = slowest_rate(h)

    def F1_at(theta):
        y, _ = _shoot(theta, h, B, opt, rho)
        return np.nan if y is None else y[0]

    cache: dict[float, np.ndarray | None] = {}

    def state_at(theta):
        if theta not in cache:
            cache[theta] = _shoot(theta, h, B, opt, rho)[0]
        return cache[theta]

    def F1_at(theta):
        y = state_at(theta)
        return np.nan if y is None else y[0]

    scale = h.gamma * h.tau ** 2
    candidates = []

    def scan(thetas, depth):
        ys = [state_at(t) for t in thetas]
        fin = [y is not None for y in ys]
        jumps = np.array([np.max(np.abs(ys[i + 1] - ys[i])) if fin[i] and fin[i + 1] else np.inf
                          for i in range(len(thetas) - 1)])
        typical = np.median(jumps[np.isfinite(jumps)]) if np.any(np.isfinite(jumps)) else np.inf
        for i in range(len(thetas) - 1):
            a, b = thetas[i], thetas[i + 1]
            if fin[i] and fin[i + 1] and ys[i][0] * ys[i + 1][0] <= 0 and jumps[i] <= 4 * typical:
                candidates.append(brentq(F1_at, a, b, xtol=1e-15))
            elif depth < opt.refine_depth and (jumps[i] > 4 * typical or not (fin[i] and fin[i + 1])):
                scan(np.linspace(a, b, opt.refine + 1), depth + 1)  # a jump: the map folds here

    scan(np.linspace(0.0, 2 * math.pi, opt.n_theta + 1), 0)
    best = None
    for th in candidates:
        y = state_at(th)
        if y is None:
            continue
        f2 = abs(y[1])
        if f2 > 1e-5 * scale:  # spurious root: kappa2 = 0 instead of F2 = 0 there
            continue
        if y[2] <= 0.0:
            continue  # F = (0, 0, -T) at the section: another connection, not the perversion
        if best is None or f2 < best[1]:
            best = (th, f2)
    if best is None:
        return _fail(h, "shooting", OrbitStatus.NOT_CONVERGED,
                     f"no angle with F1 = F2 = 0 at the R1 section among {opt.n_theta} sectors "
                     f"(kappa = {h.kappa:.4g}; shooting is too stiff near T_c)")
    y, sol = _shoot(best[0], h, B, opt, rho, dense=True)
    sc = sol.t_events[0][0]
    sh = np.linspace(0.0, sc, n_out)
    Xh = sol.sol(sc - sh)           # s_half in [0, sc] maps to integration time sc - s (toward X+)
    Xh = R1 @ Xh                    # X(s) for s >= 0 is R1 X(-s)
    s_full, X_full = _reflect(sh, Xh)
    dense = sol.sol

    def interp(s):
        s = np.atleast_1d(np.asarray(s, float))
        Y = dense(sc - np.abs(s))
        pos = s > 0
        Y[:, pos] = R1 @ Y[:, pos]
        return Y
    orbit = PerversionOrbit(status=OrbitStatus.OK, message=f"theta = {best[0]:.12g}, |F2(0)| = {best[1]:.2e}",
                            method="shooting", p=p, helix=h, s=s_full, X=X_full, centre=Xh[:, 0].copy(), S=sc,
                            n_nodes=len(sol.t), n_iter=int(sol.nfev), invariant_drift=_drift(X_full, h),
                            interp=interp)
    return orbit

"""A rod injected from a nozzle onto a moving belt (Jawed et al. 2014, SI S7), on top of the DER core.

Geometry: the nozzle is at (0, 0, H) and feeds the rod downwards (-z) at speed v; the belt is the plane
z = 0 moving at vb along +x. Node 0 is the oldest (deposited) end, the last node is at the nozzle.

Injector (SI S7, "three nodes and two edges"): the last three nodes are prescribed to move down at v and
the last two edges have their material frame fixed with m1 = +x, so the natural curvature (along m1)
keeps pointing along the belt velocity. The lowest constrained node is the clamp point; it travels
from H + dl/2 down to H - dl/2, is then released with its edge, and a new node and edge are added at the
top. Discretisation error: the clamp height is a sawtooth H +/- dl/2 of period dl/v (mean exactly H);
the injected length is exact.

Belt contact (SI S7 predictor-corrector): each step is first taken ignoring the belt; free nodes that
end at z <= r0 form the new contact set; the step is then redone with z = r0 imposed on them (x, y
free). At the end of a step a vertically constrained node whose speed relative to the belt is below
stick_speed becomes stuck (all three coordinates then move with the belt); a vertically constrained
node pulled upwards by the rod (negative reaction) is freed. Sticking is kept in material order: when a
node sticks, every vertically constrained node before it sticks too. The stuck node with the largest
index is the contact point. Edges more than alpha*L_gb of arclength behind it have their twist angle
frozen, and nodes further behind than that (plus two edges) are removed from the model: they are fully
fixed and their joints carry constant energy, so removing them changes nothing but the cost. The
deposited rod is kept as the trace (positions in the belt frame, x_belt = x - vb t, in node order).
Self-contact on the belt is neglected, as in the paper.
"""
from __future__ import annotations

import dataclasses
import enum
import json
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .. import scales
from . import _kernels as K
from .errors import DERParameterError, check_number
from .params import Environment, NewtonSettings, RodMaterial
from .rod import Rod
from .stepper import Constraints, Loads, StepStatus, elastic_gradient, step
from . import quasistatic as _qs

_MAX_CORRECTIONS = 4
_NO_HISTORY = np.zeros(0)  # u_prev of a step without the predictor's history (solvers.der._kernels.extrapolated_velocity)

# Saved state of a BeltSimulation (state_dict / from_state): every array is stored under STATE_PREFIX, the
# scalars, material, parameters and RNG state as one JSON string under STATE_PREFIX + "meta".
STATE_VERSION = 1
STATE_KIND = "solvers.der.belt.BeltSimulation"
STATE_PREFIX = "der_belt."
# BeltSimulation attributes carried by the saved state, and those rebuilt from (material, params) instead
_STATE_SCALARS = ("t", "steps", "n_inj", "deposited", "n_active_max", "n_dropped", "dropped_length",
                  "newton_iterations", "corrector_steps", "n_frozen_unstuck", "n_slips")
# scalars a state saved before they existed lacks, with the value such a state stands for
_STATE_DEFAULTS = {"n_slips": 0}
_STATE_OTHER = ("rod", "state", "stuck_x", "trace", "belt_offset", "switches", "_rng", "u_prev")
_REBUILT = ("mat", "p", "lgb", "env", "settings", "_vib", "_step_const")
_MATERIAL_FIELDS = ("radius", "density", "young", "poisson", "kappa_n")
# parameters a continued run must share with the saved one (the rod and the injector geometry)
_STATE_MUST_MATCH = ("dl", "height", "twist")


class BeltStateError(DERParameterError):
    """A saved belt state that cannot be restored (wrong kind or version, or an incompatible rod)."""


def smooth_lateral_field(n: int, amplitude: float, rng) -> np.ndarray:
    """The belt scenes' symmetry-breaking field, (n, 2) [m]: in x and in y, a sum of the first three sine
    modes sin(k pi u), u = i / (n - 1), with standard-normal weights drawn from ``rng`` (x first, then y), each
    scaled so that its largest absolute value is ``amplitude`` [m]. Zeros (and no draw) if n < 3 or
    amplitude = 0. The DER applies it from the belt to the injector, the MuJoCo generator
    (coilbench.mujoco.build.smooth_perturbation) from the tip to the nozzle, so one seed gives one shape."""
    out = np.zeros((n, 2))
    if n < 3 or amplitude == 0.0:
        return out
    u = np.arange(n) / (n - 1)
    modes = np.stack([np.sin(k * np.pi * u) for k in (1, 2, 3)], axis=1)
    for comp in (0, 1):
        f = modes @ rng.standard_normal(3)
        peak = float(np.max(np.abs(f)))
        if peak > 0:
            out[:, comp] = amplitude * f / peak
    return out


def belt_vibration_modes(seed: int, rms: float, band: tuple[float, float], n_modes: int):
    """(amplitudes (n_modes,) [m], angular frequencies (n_modes,) [rad/s], phases (n_modes,) [rad]) of the belt
    surface's lateral vibration y_b(t) = sum_k a_k sin(w_k t + phi_k): band-limited noise of RMS ``rms`` [m] over
    ``band`` = (f_lo, f_hi) [Hz] as n_modes sines of equal amplitude rms sqrt(2 / n_modes), frequencies uniform in
    the band and phases uniform in [0, 2 pi), drawn from their own seeded stream (numpy SeedSequence
    [seed, 0x5eb]) so the start-up field of ``seed`` is unchanged. Empty arrays if rms = 0."""
    if rms == 0.0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    rng = np.random.default_rng([seed, 0x5EB])
    f = rng.uniform(band[0], band[1], n_modes)
    phase = rng.uniform(0.0, 2.0 * math.pi, n_modes)
    return np.full(n_modes, rms * math.sqrt(2.0 / n_modes)), 2.0 * math.pi * f, phase


def coulomb_belt_force(v_rel: np.ndarray, f_t: np.ndarray, normal: np.ndarray, mass: np.ndarray, mu: float,
                       dt: float) -> np.ndarray:
    """Coulomb force (k, 2) [N] of the belt on k nodes lying on it, one node at a time over one step dt [s]:
    v_rel (k, 2) [m/s] their velocity relative to the belt surface, f_t (k, 2) [N] the tangential force of the
    rod on them (elastic), normal (k,) [N] the belt's normal reaction (negative values count as 0), mass (k,)
    [kg] their lumped masses. With the slip velocity the node would reach without friction,
    u = v_rel + dt f_t / m, F = -min(mu N, m |u| / dt) u / |u|: the kinetic force mu N against the slip, or,
    when less than that stops the node within the step, that smaller force (static friction; the projection
    onto the friction cone of one lumped node). So an explicit (start-of-step) friction force never reverses
    the slip, and a node at rest pulled by less than mu N stays at rest."""
    u = v_rel + dt * f_t / mass[:, None]
    speed = np.hypot(u[:, 0], u[:, 1])
    mag = np.minimum(mu * np.maximum(normal, 0.0), mass * speed / dt)
    out = np.zeros_like(v_rel)
    moving = speed > 0
    out[moving] = -(mag[moving] / speed[moving])[:, None] * u[moving]
    return out


@dataclass(frozen=True, kw_only=True)
class BeltParams:
    """Deployment, belt and numerics (SI units).

    height [m] nozzle height H > 0; speed [m/s] injection speed v > 0; belt_speed [m/s] vb in [0, v];
    stick_speed [m/s] sticking threshold on the speed relative to the belt (> 0);
    alpha [-] frozen-twist distance behind the contact point in units of L_gb (>= 0.5);
    dl [m] segment length; dt [s] time step; seed [-] of the symmetry-breaking perturbation;
    perturbation [m] amplitude of the seeded lateral displacement of the initial rod's nodes (>= 0);
    gravity [m/s^2]; damping [1/s]; newton_tol [-] relative to the weight of a length H of rod;
    newton_max_iter [-]; twist [-] False removes the twist DOFs; record_every [-] steps between samples of
    the time series; initial_shape 'arc' (vertical, then a quarter circle of radius initial_radius_lgb L_gb
    [-] tangent to the belt) or 'vertical'; nozzle_jitter [m]: each newly injected node is offset laterally
    (x and y) by nozzle_jitter times a seeded standard normal number, a persistent symmetry-breaking noise.
    belt_schedule: the belt-speed history, ((time [s], speed [m/s]), ...) with increasing times >= 0 and speeds in
    [0, speed]: the belt moves at belt_speed, then at each pair's speed from the first step that starts at
    t >= time - dt/2 (t is the simulation's own clock, which continues across :meth:`BeltSimulation.from_state`),
    so the belt's displacement is the integral of the applied speed. belt_speed_after [m/s] and switch_time [s]
    (both or neither, not with belt_schedule): one step, stored as belt_schedule = ((switch_time,
    belt_speed_after),) (both then read None).
    friction 'none' (default: frictionless sliding, then sticking for good below stick_speed) or 'coulomb':
    a node sliding on the belt feels the Coulomb force of :func:`coulomb_belt_force` with
    coefficient mu [-] (>= 0) against its slip (an explicit load, from the start of each step); it sticks when
    its own slip speed is below stick_speed (no material-order rule), and a stuck node within alpha L_gb of the
    contact point whose tangential reaction exceeds mu times its normal reaction (or that the rod pulls up) slips.
    belt_vibration [m] (>= 0, default 0): RMS of a lateral (y) displacement y_b(t) of the belt surface, the
    persistent perturbation belt vibration gives an experiment: band-limited noise over belt_vibration_band
    = (f_lo, f_hi) [Hz] (0 < f_lo < f_hi <= 1 / (4 dt), checked when belt_vibration > 0) as
    belt_vibration_modes [-] seeded sines (:func:`belt_vibration_modes`). Stuck nodes follow the belt surface; slip speeds and the trace are taken
    relative to it (trace y = y - y_b(t) at deposition).
    retardation_time [s] (>= 0, default 0): Kelvin-Voigt material damping; integrator 'implicit-euler' (default),
    'implicit-midpoint' or 'bdf2': see :class:`solvers.der.params.Environment` (dynamic steps only).
    nozzle 'clamped' (default: the injector edges' material frame fixed, m1 = +x, SI S7) or 'free' (their material
    angle free: the rod may spin about its axis in the nozzle, which then holds no twist; a new edge continues the
    top edge's material angle); 'free' takes the general (Python) step path.
    """
    height: float
    speed: float
    belt_speed: float
    dl: float
    dt: float
    stick_speed: float = 1e-8
    alpha: float = 5.0
    seed: int = 0
    perturbation: float = 1e-5
    gravity: float = 9.81
    damping: float = 0.0
    newton_tol: float = 1e-8
    newton_max_iter: int = 25
    twist: bool = True
    record_every: int = 10
    initial_shape: str = "vertical"
    initial_radius_lgb: float = 2.0
    nozzle_jitter: float = 0.0
    belt_speed_after: float | None = None
    switch_time: float | None = None
    belt_schedule: tuple[tuple[float, float], ...] = ()
    # shortcuts (solvers/der/quasistatic.py): quasi-static steps (inertia dropped; quasi_static_inertia
    # [-] is the stated regularisation eta) and planar mode (y and angles held; eps = 0 and perturbation = 0 only)
    quasi_static: bool = False
    quasi_static_inertia: float = 0.0
    planar: bool = False
    friction: str = "none"
    mu: float = 0.5
    belt_vibration: float = 0.0
    belt_vibration_band: tuple[float, float] = (0.5, 10.0)
    belt_vibration_modes: int = 32
    retardation_time: float = 0.0
    integrator: str = "implicit-euler"
    nozzle: str = "clamped"

    def __post_init__(self):
        check_number("height", self.height, "m", lo=0.0, lo_open=True)
        check_number("speed", self.speed, "m/s", lo=0.0, lo_open=True)
        check_number("belt_speed", self.belt_speed, "m/s", lo=0.0, hi=self.speed)
        check_number("dl", self.dl, "m", lo=0.0, lo_open=True, hi=0.5 * self.height)
        check_number("dt", self.dt, "s", lo=0.0, lo_open=True)
        check_number("stick_speed", self.stick_speed, "m/s", lo=0.0, lo_open=True)
        check_number("alpha", self.alpha, "-", lo=0.5)
        check_number("perturbation", self.perturbation, "m", lo=0.0)
        check_number("newton_tol", self.newton_tol, "-", lo=0.0, lo_open=True)
        if self.initial_shape not in ("arc", "vertical"):
            raise DERParameterError(f"initial_shape: must be one of 'arc', 'vertical' [-], got {self.initial_shape!r}")
        check_number("initial_radius_lgb", self.initial_radius_lgb, "-", lo=0.0, lo_open=True)
        check_number("nozzle_jitter", self.nozzle_jitter, "m", lo=0.0)
        if not isinstance(self.seed, int) or self.seed < 0:
            raise DERParameterError(f"seed: must be an integer in [0, inf) [-], got {self.seed!r}")
        if (self.belt_speed_after is None) != (self.switch_time is None):
            raise DERParameterError("belt_speed_after, switch_time: give both or neither [m/s, s], got "
                                    f"{self.belt_speed_after!r}, {self.switch_time!r}")
        if self.belt_speed_after is not None:
            check_number("belt_speed_after", self.belt_speed_after, "m/s", lo=0.0, hi=self.speed)
            check_number("switch_time", self.switch_time, "s", lo=0.0)
            if self.belt_schedule:
                raise DERParameterError("belt_speed_after: must be None with belt_schedule (one belt-speed history) "
                                        f"[m/s], got {self.belt_speed_after!r}")
            object.__setattr__(self, "belt_schedule", ((self.switch_time, self.belt_speed_after),))
            object.__setattr__(self, "belt_speed_after", None)
            object.__setattr__(self, "switch_time", None)
        sched = tuple((float(t), float(v)) for t, v in self.belt_schedule)
        for k, (t, v) in enumerate(sched):
            check_number(f"belt_schedule[{k}] time", t, "s", lo=sched[k - 1][0] if k else 0.0)
            check_number(f"belt_schedule[{k}] speed", v, "m/s", lo=0.0, hi=self.speed)
        object.__setattr__(self, "belt_schedule", sched)
        if self.friction not in ("none", "coulomb"):
            raise DERParameterError(f"friction: must be one of 'none', 'coulomb' [-], got {self.friction!r}")
        check_number("mu", self.mu, "-", lo=0.0)
        if self.friction == "coulomb" and (self.quasi_static or self.planar):
            raise DERParameterError("friction: must be 'none' with quasi_static or planar steps [-], got 'coulomb'")
        check_number("belt_vibration", self.belt_vibration, "m", lo=0.0)
        band = tuple(self.belt_vibration_band)
        if len(band) != 2:
            raise DERParameterError(f"belt_vibration_band: must be (f_lo, f_hi) [Hz], got {self.belt_vibration_band!r}")
        if self.belt_vibration > 0:  # the band is only used (and bounded by the step) with a vibration
            check_number("belt_vibration_band f_lo", band[0], "Hz", lo=0.0, lo_open=True)
            check_number("belt_vibration_band f_hi", band[1], "Hz", lo=band[0], lo_open=True, hi=0.25 / self.dt)
        if not isinstance(self.belt_vibration_modes, int) or self.belt_vibration_modes < 1:
            raise DERParameterError(f"belt_vibration_modes: must be an integer in [1, inf) [-], "
                                    f"got {self.belt_vibration_modes!r}")
        Environment(gravity=self.gravity, damping=self.damping, retardation_time=self.retardation_time,
                    integrator=self.integrator)  # checks them
        if self.nozzle not in ("clamped", "free"):
            raise DERParameterError(f"nozzle: must be one of 'clamped', 'free' [-], got {self.nozzle!r}")
        if (self.quasi_static or self.planar) and self.nozzle != "clamped":
            raise DERParameterError(f"nozzle: must be 'clamped' with quasi_static or planar steps [-], got {self.nozzle!r}")
        if (self.quasi_static or self.planar) and (self.retardation_time > 0 or self.integrator != "implicit-euler"):
            raise DERParameterError("retardation_time, integrator: must be 0 and 'implicit-euler' with quasi_static or "
                                    f"planar steps [s, -], got {self.retardation_time!r}, {self.integrator!r}")


@njit(cache=True)
def _deposit_scan(state, l_rest, limit):
    """(ic, n_prefix, k) of the node states: ic the last stuck node (-1 if none), n_prefix the length of the
    stuck prefix, k the last edge j < ic whose start lies more than limit [m] of rest arclength behind ic
    (-1 if none)."""
    n = state.size
    ic = -1
    n_prefix = n
    for i in range(n):
        if state[i] == 2:
            ic = i
        elif n_prefix == n:
            n_prefix = i
    k = -1
    s = 0.0
    for j in range(ic - 1, -1, -1):
        s += l_rest[j]
        if s > limit:
            k = j
            break
    return ic, n_prefix, k


class BeltStatus(str, enum.Enum):
    OK = "ok"
    DIVERGED = "diverged"


@dataclass
class BeltResult:
    """status/message; t [s] reached; steps; trace (n, 2) [m] deposited centreline in the belt frame in
    deposition order; series: dict of arrays sampled every record_every steps (t [s], heel_twist_bar [-],
    n_active [-], contact_x/contact_y [m] in the belt frame, deposited_m [m]); n_active_max; rod: final
    rod (active window); n_frozen_unstuck: trace nodes that were frozen in place without having stuck
    (an arch lifted between two stuck nodes, more than alpha L_gb + 2.5 dl behind the contact point)."""
    status: BeltStatus
    message: str
    t: float
    steps: int
    trace: np.ndarray
    series: dict = field(default_factory=dict)
    n_active_max: int = 0
    newton_iterations: int = 0
    corrector_steps: int = 0
    rod: Rod | None = None
    n_frozen_unstuck: int = 0


class BeltSimulation:
    """Rod + injector + belt. Call :meth:`advance` per step or :meth:`run` for a duration."""

    def __init__(self, material: RodMaterial, params: BeltParams):
        self.mat = material
        self.p = params
        p = params
        self.lgb = scales.gravito_bending_length(material.radius, material.young, material.density,
                                                 p.gravity if p.gravity > 0 else scales.G_STANDARD)
        self.env = Environment(gravity=p.gravity, damping=p.damping, retardation_time=p.retardation_time,
                               integrator=p.integrator)
        weight = material.density * material.area * p.gravity * p.height
        self.settings = NewtonSettings(force_tol=p.newton_tol * max(weight, material.EI / p.height ** 2),
                                       max_iter=p.newton_max_iter, twist=p.twist)
        self.t = 0.0
        self.steps = 0
        self.belt_offset = 0.0  # [m] belt travel minus belt_speed * t (nonzero after a belt-speed change)
        self.switches: list[tuple[float, float, float, int]] = []  # (t, vb before, vb after, trace length)
        self.n_inj = 3  # constrained injector nodes
        r0 = material.radius
        x = self._initial_centreline(r0)
        rng = np.random.default_rng(p.seed)
        self._rng = rng
        x += self._smooth_perturbation(x.shape[0], rng)
        d1 = self._initial_directors(x)
        self.rod = Rod(x, material=material, d1=d1, l_rest=np.full(x.shape[0] - 1, p.dl))
        self.rod.l_rest[0] = np.linalg.norm(x[1] - x[0])
        self.rod._update_rest_derived()
        self.rod.set_natural_curvature(material.kappa_n)
        # node states: 0 free, 1 z-constrained (sliding on the belt), 2 stuck
        self.state = np.zeros(self.rod.n_nodes, dtype=np.int8)
        self.state[0] = 2
        self.stuck_x = {0: x[0].copy()}  # lab position at the last update
        self.trace: list[np.ndarray] = [np.array([x[0, 0], x[0, 1]])]
        self.deposited = 1
        self.n_active_max = self.rod.n_nodes
        self.n_dropped = 0  # nodes (with their edges) removed from the model behind the contact point
        self.dropped_length = 0.0  # their rest length [m]
        self.newton_iterations = 0
        self.corrector_steps = 0
        self.n_frozen_unstuck = 0  # nodes frozen into the trace without having stuck (lifted arches)
        self._vib = belt_vibration_modes(p.seed, p.belt_vibration, tuple(p.belt_vibration_band),
                                         p.belt_vibration_modes)
        self.n_slips = 0  # stuck nodes that slipped again (friction 'coulomb')
        self._step_const = None  # (parameters, settings, environment, arguments): the compiled step's constant arguments
        # the velocities (n_dofs,) at the start of the previous step, None when the predictor has no such history
        # (the first step, after a change of the node set or a step with cuts): see _predictor_velocity
        self.u_prev: np.ndarray | None = None

    def belt_lateral(self, t: float) -> float:
        """Lateral (y) displacement of the belt surface at time t [s]: y_b(t) [m] (0 without belt_vibration)."""
        a, w, ph = self._vib
        return float(a @ np.sin(w * t + ph)) if a.size else 0.0

    def belt_lateral_speed(self, t: float) -> float:
        """dy_b/dt at time t [s] [m/s]."""
        a, w, ph = self._vib
        return float((a * w) @ np.cos(w * t + ph)) if a.size else 0.0

    def _smooth_perturbation(self, n_nodes: int, rng) -> np.ndarray:
        """Seeded lateral displacement (n_nodes, 3) [m] of the initial rod: in x and in y, a sum of the first
        three sine modes along the free part (zero at the stuck bottom node and at the injector), each with a
        standard-normal weight, scaled so that its largest value is ``perturbation``. Smooth in the node
        index, so it bends the rod by O(perturbation / H^2) and stretches it by O((perturbation / H)^2) only
        (independent per-node noise would kink and stretch the rod by O(perturbation / dl) at fine dl)."""
        out = np.zeros((n_nodes, 3))
        m = n_nodes - self.n_inj  # free nodes are 1 .. m-1
        out[:m, :2] = smooth_lateral_field(m, self.p.perturbation, rng)
        return out

    def _initial_centreline(self, r0):
        """Nodes (n, 3) from the belt (node 0, z = r0) up to the top injector node (clamp point at H).

        initial_shape 'arc': vertical below the nozzle, then a quarter circle of radius
        initial_radius_lgb * L_gb ending tangent to the belt along +x (the heel's shape, so that the
        transient is short); 'vertical': a straight vertical rod.
        """
        p = self.p
        z_top = p.height + 2 * p.dl  # the clamp (lowest injector node) starts at H
        R = min(p.initial_radius_lgb * self.lgb, 0.5 * (p.height - r0)) if p.initial_shape == "arc" else 0.0
        straight = z_top - (r0 + R)
        total = straight + 0.5 * math.pi * R
        n_edges = int(math.floor(total / p.dl))
        s = p.dl * np.arange(n_edges + 1)  # arclength down from the top node
        if total - s[-1] > 0.5 * p.dl:
            s = np.append(s, total)
        else:
            s[-1] = total
        pts = np.empty((s.size, 3))
        for k, sk in enumerate(s):
            if sk <= straight:
                pts[k] = (0.0, 0.0, z_top - sk)
            else:
                phi = (sk - straight) / R
                pts[k] = (R * (1 - math.cos(phi)), 0.0, r0 + R - R * math.sin(phi))
        return np.ascontiguousarray(pts[::-1])

    @staticmethod
    def _initial_directors(x):
        """d1 (n_edges, 3): +x on the top edges, parallel-transported down the rod (in-plane normal)."""
        from ._kernels import _transport
        t = np.diff(x, axis=0)
        t /= np.linalg.norm(t, axis=1)[:, None]
        d1 = np.empty_like(t)
        d1[-1] = (1.0, 0.0, 0.0)
        for j in range(t.shape[0] - 2, -1, -1):
            u = _transport(d1[j + 1], t[j + 1], t[j])
            u -= (u @ t[j]) * t[j]
            d1[j] = u / np.linalg.norm(u)
        return d1

    # ------------------------------------------------------------------ constraints of one step
    def _constraints(self, dt: float) -> Constraints:
        rod, p = self.rod, self.p
        c = Constraints.for_rod(rod)
        dy = self.belt_lateral(self.t + dt) - self.belt_lateral(self.t) if self._vib[0].size else 0.0
        K.belt_constraints(self.state, rod.x, rod.theta, rod.l_rest, self.n_inj, p.speed * dt, p.belt_speed * dt,
                          dy, self.mat.radius, p.alpha * self.lgb, c.fixed, c.value)
        if p.nozzle == "free":  # the injector edges' angles are not held
            n = rod.n_nodes
            c.fixed[4 * np.arange(n - self.n_inj, n - 1) + 3] = False
        return c

    def contact_index(self) -> int:
        """The last stuck node (-1 if none)."""
        return _deposit_scan(self.state, self.rod.l_rest, math.inf)[0]

    # ------------------------------------------------------------------ one step
    def advance(self) -> tuple[bool, str]:
        """One step of dt with the predictor-corrector contact. Returns (ok, message).

        A frictionless implicit-Euler step is taken by the compiled :func:`solvers.der._kernels.belt_step`; a
        step it cannot converge, and every other step (Coulomb friction, quasi-static or planar steps, the other
        integrators, Kelvin-Voigt damping), by the general path (:func:`solvers.der.stepper.step`, with step
        cuts), which gives the same result as the compiled one where both apply."""
        self._maybe_switch_belt_speed()
        if self._compiled_step:
            u0 = self._advance_compiled()
            if u0 is not None:
                self.u_prev = u0
                return self._finish_step()
        u0 = self.rod.qdot()
        return self._advance_general(u0, self._predictor_velocity(u0))

    @property
    def _plain_implicit_euler(self) -> bool:
        """A frictionless implicit-Euler step without Kelvin-Voigt damping from a clamped nozzle."""
        p, env = self.p, self.env
        return (p.friction == "none" and not (p.quasi_static or p.planar) and p.nozzle == "clamped"
                and env.integrator == "implicit-euler" and env.retardation_time == 0.0)

    @property
    def _compiled_step(self) -> bool:
        """Whether :func:`solvers.der._kernels.belt_step` takes this run's steps."""
        return self._plain_implicit_euler

    def _predictor_velocity(self, u0: np.ndarray) -> np.ndarray | None:
        """The velocity w (n_dofs,) of the Newton predictor q0 + h w of a plain implicit-Euler step: extrapolated
        from the start velocities u0 of this step and u_prev of the previous one, w = u0 + (u0 - u_prev), or u0
        without that history (:func:`solvers.der._kernels.extrapolated_velocity`, which the compiled step calls
        itself); None for the other steps (their own predictor)."""
        if not self._plain_implicit_euler:
            return None
        return K.extrapolated_velocity(u0, _NO_HISTORY if self.u_prev is None else self.u_prev)

    def _step_constants(self) -> tuple:
        """The arguments of :func:`solvers.der._kernels.belt_step` that only the parameters set (computed again
        when the parameters change, e.g. at a belt-speed switch): (EA, EI, GJ, twist, n_inj, injector travel per
        step, r0, frozen-twist distance, dt, a, b, gravity, force_tol, max_iter, stick_speed)."""
        p, settings, env = self.p, self.settings, self.env
        cached = self._step_const
        if cached is not None and cached[0] is p and cached[1] is settings and cached[2] is env:
            return cached[3]
        m, dt = self.mat, p.dt
        c = self.env.damping
        args = (m.EA, m.EI, m.GJ if p.twist else 0.0, p.twist, self.n_inj, p.speed * dt, m.radius, p.alpha * self.lgb,
                dt, 1.0 / dt ** 2 + c / dt, 1.0 / dt, p.gravity, self.settings.force_tol, self.settings.max_iter,
                p.stick_speed)
        self._step_const = (p, settings, env, args)
        return args

    def _advance_compiled(self) -> np.ndarray | None:
        """One step by :func:`solvers.der._kernels.belt_step`, from the predictor of :meth:`_predictor_velocity`
        (computed in the kernel): the start velocities u0 (n_dofs,) if it converged (the rod, node states and
        counters then hold the step's end, the contact update included), else None with nothing changed."""
        p, rod = self.p, self.rod
        EA, EI, GJ, twist, n_inj, inj_dz, r0, frozen_s, dt, a, b, g, tol, max_iter, stick = self._step_constants()
        if self._vib[0].size:
            dy, lateral = self.belt_lateral(self.t + dt) - self.belt_lateral(self.t), self.belt_lateral_speed(self.t + dt)
        else:
            dy, lateral = 0.0, 0.0
        u_prev = _NO_HISTORY if self.u_prev is None else self.u_prev
        out = K.belt_step(rod.x, rod.theta, rod.v, rod.omega, u_prev, rod.d1, rod.d2, rod.tangent, rod.ref_twist,
                          rod.l_rest, rod.l_vor, rod.kappa1_rest, rod.kappa2_rest, rod.twist_rest, rod.bending_rest(),
                          rod.mass, rod.node_mass, EA, EI, GJ, twist, self.state, n_inj, inj_dz, p.belt_speed * dt, dy,
                          r0, frozen_s, dt, a, b, g, tol, max_iter, _MAX_CORRECTIONS, p.belt_speed, lateral, stick)
        if out[0] != K.CONVERGED:
            return None
        self.newton_iterations += out[1]
        self.corrector_steps += out[2]
        (self.state, rod.x, rod.theta, rod.v, rod.omega, rod.d1, rod.d2, rod.tangent, rod.ref_twist) = out[4:]
        self.t += dt
        self.steps += 1
        return out[3]

    def _finish_step(self) -> tuple[bool, str]:
        """After a converged step and its contact update: injection, deposition (either ends the predictor's
        history, u_prev). Returns (True, "")."""
        n, dropped = self.rod.n_nodes, self.n_dropped
        self._inject()
        self._drop_deposited()
        if self.rod.n_nodes != n or self.n_dropped != dropped:
            self.u_prev = None
        self.n_active_max = max(self.n_active_max, self.rod.n_nodes)
        return True, ""

    def _advance_general(self, u0: np.ndarray, w: np.ndarray | None) -> tuple[bool, str]:
        """One step by :func:`solvers.der.stepper.step` (or the quasi-static step) per corrector attempt, from
        the start velocities u0 and the predictor velocity w (n_dofs,) of :meth:`_predictor_velocity`."""
        p, rod = self.p, self.rod
        dt = p.dt
        r0 = self.mat.radius
        # a step replaces the rod's arrays (it never writes into them), so references keep the start state
        saved = {k: getattr(rod, k) for k in ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist")}
        loads = self._friction_loads() if p.friction == "coulomb" else None
        cuts = False
        for attempt in range(_MAX_CORRECTIONS + 1):
            c = self._constraints(dt)
            rep = (_qs.belt_step(self, c) if (p.quasi_static or p.planar)
                   else step(rod, dt, constraints=c, env=self.env, settings=self.settings, loads=loads,
                             predictor_velocity=w))
            cuts = cuts or rep.cuts > 0
            self.newton_iterations += rep.iterations
            if rep.status != StepStatus.CONVERGED:
                return False, rep.message
            new = K.new_contacts(self.state, rod.x, r0, rod.n_nodes - self.n_inj)
            if new.size == 0:
                break
            # corrector: rewind and constrain z on the new contacts
            for k, v in saved.items():
                setattr(rod, k, v)
            self.state[new] = 1
            self.corrector_steps += 1
        else:
            return False, f"contact set still growing after {_MAX_CORRECTIONS} corrector steps"
        self.t += dt
        self.steps += 1
        self.u_prev = None if cuts else u0
        self._update_contacts()
        return self._finish_step()

    def _belt_reactions(self, nodes: np.ndarray):
        """(tangential (k, 2), normal (k,)) [N]: the forces the belt supplies to hold ``nodes`` (constrained
        on the belt) in the current state, from the elastic force and the weight (the inertia of a node moving
        with the belt is zero)."""
        g = elastic_gradient(self.rod, twist=self.p.twist)
        return (np.stack([g[4 * nodes], g[4 * nodes + 1]], axis=1),
                g[4 * nodes + 2] + self.rod.node_mass[nodes] * self.p.gravity)

    def _slip_velocity(self, nodes: np.ndarray) -> np.ndarray:
        """Velocity (k, 2) [m/s] of ``nodes`` relative to the belt surface."""
        v = self.rod.v
        return np.stack([v[nodes, 0] - self.p.belt_speed, v[nodes, 1] - self.belt_lateral_speed(self.t)], axis=1)

    def _friction_loads(self) -> Loads | None:
        """friction 'coulomb': the Coulomb force on the nodes sliding on the belt (state 1), from the state at
        the start of the step (an explicit load; see coulomb_belt_force)."""
        zc = np.flatnonzero(self.state == 1)
        if zc.size == 0:
            return None
        tang, normal = self._belt_reactions(zc)
        force = np.zeros((self.rod.n_nodes, 3))
        force[zc, :2] = coulomb_belt_force(self._slip_velocity(zc), -tang, normal, self.rod.node_mass[zc],
                                           self.p.mu, self.p.dt)
        return Loads(force=force)

    def _update_contacts_coulomb(self):
        """friction 'coulomb': stick each sliding node whose slip speed is below stick_speed, then let every
        stuck node within alpha L_gb of the contact point whose tangential reaction exceeds mu N (or whose normal
        reaction N is negative) slip again (it stays on the belt, z-constrained), and free the sliding nodes the rod pulls
        off the belt."""
        rod, p = self.rod, self.p
        zc = np.flatnonzero(self.state == 1)
        if zc.size:
            slip = self._slip_velocity(zc)
            for i in zc[np.hypot(slip[:, 0], slip[:, 1]) < p.stick_speed]:
                self._stick(int(i))
        # only stuck nodes within alpha L_gb of the contact point may slip: those behind it are held like the
        # frozen-twist zone, so that the first nodes of the model (where the rod that left it is attached) stay put
        _, _, k = _deposit_scan(self.state, rod.l_rest, p.alpha * self.lgb)
        st = np.flatnonzero(self.state == 2)
        st = st[st > k + 1]
        if st.size:
            tang, normal = self._belt_reactions(st)
            slips = st[np.hypot(tang[:, 0], tang[:, 1]) > p.mu * np.maximum(normal, 0.0)]
            if slips.size:
                self.state[slips] = 1
                self.n_slips += int(slips.size)
        zc = np.flatnonzero(self.state == 1)
        if zc.size:
            _, normal = self._belt_reactions(zc)
            self.state[zc[normal < 0]] = 0

    def _update_contacts(self):
        rod, p = self.rod, self.p
        if p.friction == "coulomb":
            self._update_contacts_coulomb()
            return
        if not np.any(self.state == 1):
            return
        m = self.mat
        K.belt_contacts(self.state, rod.x, rod.theta, rod.v, rod.d1, rod.d2, rod.tangent, rod.ref_twist, rod.l_rest,
                        rod.l_vor, rod.kappa1_rest, rod.kappa2_rest, rod.twist_rest, rod.bending_rest(), rod.node_mass,
                        m.EA, m.EI, m.GJ if p.twist else 0.0, p.belt_speed, self.belt_lateral_speed(self.t),
                        p.stick_speed, m.radius, p.gravity)

    def _stick(self, i: int):
        self.state[i] = 2
        self.rod.v[i] = [self.p.belt_speed, self.belt_lateral_speed(self.t), 0.0]
        self.rod.x[i, 2] = self.mat.radius

    def _inject(self):
        rod, p = self.rod, self.p
        n = rod.n_nodes
        clamp = n - self.n_inj
        if rod.x[clamp, 2] > p.height - 0.5 * p.dl:
            return
        top = rod.x[-1].copy()
        new = np.array([0.0, 0.0, top[2] + p.dl])
        if p.nozzle_jitter > 0:
            new[0:2] = p.nozzle_jitter * self._rng.standard_normal(2)
        k_rest = 2.0 * math.tan(0.5 * self.mat.kappa_n * p.dl)
        rod.append_edge(new, theta_new=float(rod.theta[-1]) if p.nozzle == "free" else 0.0,
                        d1_new=np.array([1.0, 0.0, 0.0]), l_rest_new=p.dl,
                        v_new=np.array([0.0, 0.0, -p.speed]), kappa1_rest_new=k_rest)
        self.state = np.append(self.state, np.int8(0))

    def _drop_deposited(self):
        rod, p = self.rod, self.p
        # ic: the contact point; n_prefix: length of the stuck prefix; k: the last edge starting more than
        # alpha L_gb + 2.5 dl of rest arclength behind ic (-1 if none)
        ic, n_prefix, k = _deposit_scan(self.state, rod.l_rest, p.alpha * self.lgb + 2.5 * p.dl)
        if ic < 0:
            return
        # record newly stuck nodes into the trace (node order); trace index = global node id
        # global ids: self.deposited counts stuck nodes already in the trace (they are a prefix)
        offset = self.n_dropped
        if p.friction == "coulomb":  # deposited nodes may slip again while they are in the model
            for i in range(min(self.deposited - offset, rod.n_nodes)):
                self.trace[offset + i] = self._trace_point(i)
        while self.deposited - offset < n_prefix:
            i = self.deposited - offset
            self.trace.append(self._trace_point(i))
            self.deposited += 1
        # remove nodes beyond the frozen-twist zone (keep two fixed edges as the clamp)
        if k >= 0:  # nodes 0..k-1 can go (node k starts a fully fixed edge)
            if k > n_prefix - 2:
                # unstuck nodes (an arch lifted between two stuck nodes, e.g. at a coiling inversion) more
                # than alpha L_gb + 2.5 dl behind the contact point: freeze them where they are, like the
                # frozen-twist zone, so that the trace and the active window keep moving. The new first
                # node must start a stuck edge.
                while k > 0 and not (self.state[k] == 2 and self.state[k + 1] == 2):
                    k -= 1
                if k > n_prefix - 2:
                    while self.deposited - offset < k:
                        i = self.deposited - offset
                        self.trace.append(self._trace_point(i))
                        self.deposited += 1
                        if self.state[i] != 2:
                            self.n_frozen_unstuck += 1
            else:
                k = min(k, n_prefix - 2)
            if k > 0:
                self.dropped_length += float(np.sum(rod.l_rest[:k]))
                rod.drop_first(k)
                self.state = self.state[k:]
                self.n_dropped = offset + k

    def _trace_point(self, i: int) -> np.ndarray:
        """Node i's position in the belt frame (x - belt travel, y - y_b(t)) [m]."""
        x = self.rod.x[i]
        return np.array([x[0] - self.belt_travel(), x[1] - self.belt_lateral(self.t)])

    # ------------------------------------------------------------------ belt speed, saved state
    def belt_travel(self) -> float:
        """Distance the belt has moved since t = 0 [m]; x_belt = x - belt_travel() is the belt frame."""
        return self.p.belt_speed * self.t + self.belt_offset

    def _maybe_switch_belt_speed(self) -> None:
        """Apply the steps of the belt-speed history (BeltParams.belt_schedule) that are due at this step's start
        (t >= time - dt/2), in order: each is recorded in ``switches`` and leaves the schedule, and the belt travel
        continues from where it is at the new speed."""
        while self.p.belt_schedule and self.t + 0.5 * self.p.dt >= self.p.belt_schedule[0][0]:
            p = self.p
            travel = self.belt_travel()
            ic = self.contact_index()
            cx, cy = (self.rod.x[ic, 0] - travel, self.rod.x[ic, 1]) if ic >= 0 else (math.nan, math.nan)
            vb = p.belt_schedule[0][1]
            self.switches.append((self.t, p.belt_speed, vb, len(self.trace), float(cx), float(cy)))
            self.p = dataclasses.replace(p, belt_speed=vb, belt_schedule=p.belt_schedule[1:])
            self.belt_offset = travel - self.p.belt_speed * self.t

    def state_dict(self) -> dict[str, np.ndarray]:
        """The complete state (version STATE_VERSION) as arrays for ``np.savez``: every array of the rod
        (nodes, angles, velocities, reference frames and twist, rest shape, masses), the node states
        (free / on the belt / stuck), the trace so far, and in ``meta`` (a JSON string) the time, step
        count, belt travel, counters, belt-speed switches, RNG state, material and parameters.
        :meth:`from_state` rebuilds a simulation that continues bitwise identically."""
        out: dict[str, np.ndarray] = {}
        for k, v in vars(self.rod).items():
            if isinstance(v, np.ndarray):
                out[f"{STATE_PREFIX}rod.{k}"] = v.copy()
        out[STATE_PREFIX + "node_state"] = self.state.copy()
        out[STATE_PREFIX + "u_prev"] = np.zeros(0) if self.u_prev is None else self.u_prev.copy()
        out[STATE_PREFIX + "trace"] = self.trace_array().copy()
        keys = sorted(self.stuck_x)
        out[STATE_PREFIX + "stuck_x_nodes"] = np.array(keys, dtype=np.int64)
        out[STATE_PREFIX + "stuck_x"] = np.array([self.stuck_x[k] for k in keys], dtype=float).reshape(-1, 3)
        meta = {"kind": STATE_KIND, "version": STATE_VERSION,
                "material": {k: float(getattr(self.mat, k)) for k in _MATERIAL_FIELDS},
                "params": dataclasses.asdict(self.p), "belt_travel": self.belt_travel(),
                "belt_speed": self.p.belt_speed, "switches": [list(s) for s in self.switches],
                "rng": self._rng.bit_generator.state}
        for k in _STATE_SCALARS:
            meta[k] = getattr(self, k)
        meta = json.loads(json.dumps(meta))  # plain JSON types only (floats round-trip exactly)
        out[STATE_PREFIX + "meta"] = np.array(json.dumps(meta))
        return out

    @staticmethod
    def state_meta(state) -> dict:
        """The JSON metadata of a saved state (a mapping such as ``np.load(...)``), or BeltStateError."""
        key = STATE_PREFIX + "meta"
        if key not in state:
            raise BeltStateError("state: not a DER belt state (no '" + key + "' entry); it must be the "
                                 "final_state.npz of a DER belt run")
        try:
            meta = json.loads(str(np.asarray(state[key])[()]))
        except (TypeError, ValueError) as exc:
            raise BeltStateError(f"state: unreadable '{key}' entry ({exc})") from None
        if meta.get("kind") != STATE_KIND:
            raise BeltStateError(f"state: kind must be '{STATE_KIND}', got {meta.get('kind')!r}")
        if meta.get("version") != STATE_VERSION:
            raise BeltStateError(f"state: version must be {STATE_VERSION}, got {meta.get('version')!r} "
                                 "(saved by another version of solvers.der.belt)")
        return meta

    @staticmethod
    def state_mismatch(state, material: RodMaterial, params: BeltParams) -> list[str]:
        """What makes a saved state incompatible with (material, params): one text per mismatch of the rod
        material (rod.radius, density, young, poisson, kappa_n), dl, nozzle height or twist."""
        meta = BeltSimulation.state_meta(state)
        bad = []
        for k in _MATERIAL_FIELDS:
            a, b = meta["material"][k], float(getattr(material, k))
            if not math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0):
                bad.append(f"material {k}: state {a!r}, now {b!r}")
        for k in _STATE_MUST_MATCH:
            a, b = meta["params"][k], getattr(params, k)
            same = (a == b) if isinstance(b, bool) else math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
            if not same:
                bad.append(f"{k}: state {a!r}, now {b!r}")
        return bad

    @classmethod
    def from_state(cls, material: RodMaterial, params: BeltParams, state) -> "BeltSimulation":
        """A simulation continuing from ``state`` (:meth:`state_dict`, or the mapping ``np.load`` returns).

        The material, dl, nozzle height and twist must be those of the saved run (BeltStateError
        otherwise). Everything else comes from ``params``: in particular the belt moves at
        ``params.belt_speed`` from the first step on (the belt frame continues: x_belt = x - belt travel),
        and the time step, stick speed, alpha and injection speed may change. The clock continues (t and
        the step count are the saved ones); seed, perturbation and initial_shape are not used (the RNG
        continues from its saved state)."""
        bad = cls.state_mismatch(state, material, params)
        if bad:
            raise BeltStateError("state: incompatible with this rod/run: " + "; ".join(bad))
        meta = cls.state_meta(state)
        sim = cls(material, params)  # derived settings; its rod and counters are replaced below
        rod = sim.rod
        pre = STATE_PREFIX + "rod."
        saved = {k[len(pre):]: np.array(state[k]) for k in state if k.startswith(pre)}
        mine = {k for k, v in vars(rod).items() if isinstance(v, np.ndarray)}
        if set(saved) != mine:
            raise BeltStateError(f"state: rod arrays {sorted(set(saved) ^ mine)} differ from this version's")
        for k, v in saved.items():
            setattr(rod, k, np.ascontiguousarray(v))
        sim.state = np.array(state[STATE_PREFIX + "node_state"], dtype=np.int8)
        u_prev = np.array(state[STATE_PREFIX + "u_prev"], dtype=float) if STATE_PREFIX + "u_prev" in state else None
        sim.u_prev = u_prev if u_prev is not None and u_prev.size else None  # a state saved without it: none
        sim.trace = [np.array(r, dtype=float) for r in np.asarray(state[STATE_PREFIX + "trace"]).reshape(-1, 2)]
        nodes = np.asarray(state[STATE_PREFIX + "stuck_x_nodes"])
        xs = np.asarray(state[STATE_PREFIX + "stuck_x"]).reshape(-1, 3)
        sim.stuck_x = {int(i): np.array(x, dtype=float) for i, x in zip(nodes, xs)}
        for k in _STATE_SCALARS:
            setattr(sim, k, meta[k] if k in meta or k not in _STATE_DEFAULTS else _STATE_DEFAULTS[k])
        sim.switches = [tuple(s) for s in meta["switches"]]
        sim.belt_offset = meta["belt_travel"] - sim.p.belt_speed * sim.t
        sim._rng.bit_generator.state = meta["rng"]
        if sim.state.shape[0] != rod.n_nodes:
            raise BeltStateError(f"state: {sim.state.shape[0]} node states for {rod.n_nodes} nodes")
        return sim

    # ------------------------------------------------------------------ diagnostics
    def _heel_twist(self) -> tuple[float, float]:
        """(total twist [rad], rest length [m]) of the suspended heel, contact point -> clamp."""
        rod = self.rod
        ic = max(self.contact_index(), 0)
        clamp = rod.n_nodes - self.n_inj
        if clamp - ic < 2:
            return 0.0, 0.0
        _, _, tw = rod.curvatures()
        return float(np.sum(tw[ic + 1:clamp])), float(np.sum(rod.l_rest[ic:clamp]))

    def heel_twist_bar(self) -> float:
        """Mean twist rate of the suspended heel (contact point -> clamp) times L_gb [-]."""
        total, length = self._heel_twist()
        return total / length * self.lgb if length > 0 else 0.0

    def heel_twist_total(self) -> float:
        """Total twist of the suspended heel (contact point -> clamp) [rad]."""
        return self._heel_twist()[0]

    def trace_array(self) -> np.ndarray:
        return np.array(self.trace).reshape(-1, 2)

    def run(self, duration: float, *, progress=None, on_step=None) -> BeltResult:
        """Run for duration [s]. progress(fraction, text) and on_step(sim) are optional callbacks."""
        check_number("duration", duration, "s", lo=0.0, lo_open=True)
        n_steps = int(round(duration / self.p.dt))
        ser = {k: [] for k in ("t", "heel_twist_bar", "n_active", "contact_x", "contact_y", "deposited_m")}
        if self.p.friction == "coulomb":
            ser["n_slips"] = []  # stuck nodes that slipped again so far [-]
        status, msg = BeltStatus.OK, f"ran {n_steps} steps"
        for k in range(n_steps):
            try:
                ok, why = self.advance()
            except (ZeroDivisionError, FloatingPointError) as exc:
                # a step never writes into the rod's arrays before it succeeds, so the state is the last step's
                ok, why = False, (f"{exc} in the rod's forces (two consecutive edges folded back onto each other "
                                  f"make the discrete curvature 2 t_i x t_j / (1 + t_i . t_j) singular)")
            if not ok:
                strain = self.rod.max_strain()
                status = BeltStatus.DIVERGED
                msg = (f"step {self.steps + 1} at t = {self.t:.4g} s failed: {why}; largest strain {strain:.3g}; "
                       "try a smaller numerics.dt or numerics.dl, or add run.damping")
                break
            if self.steps % self.p.record_every == 0:
                ic = self.contact_index()
                ser["t"].append(self.t)
                ser["heel_twist_bar"].append(self.heel_twist_bar())
                ser["n_active"].append(self.rod.n_nodes)
                cx = self.rod.x[ic, 0] - self.belt_travel() if ic >= 0 else np.nan
                ser["contact_x"].append(cx)
                ser["contact_y"].append(self.rod.x[ic, 1] - self.belt_lateral(self.t) if ic >= 0 else np.nan)
                ser["deposited_m"].append(self.deposited * self.p.dl)
                if "n_slips" in ser:
                    ser["n_slips"].append(self.n_slips)
            if on_step is not None:
                on_step(self)
            if progress is not None and (k % 100 == 0):
                progress(k / n_steps, f"t = {self.t:.2f} s, {self.rod.n_nodes} active nodes")
        series = {k: np.asarray(v, dtype=float) for k, v in ser.items()}
        return BeltResult(status=status, message=msg, t=self.t, steps=self.steps, trace=self.trace_array(),
                          series=series, n_active_max=self.n_active_max, newton_iterations=self.newton_iterations,
                          corrector_steps=self.corrector_steps, rod=self.rod,
                          n_frozen_unstuck=self.n_frozen_unstuck)

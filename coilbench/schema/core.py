"""Canonical keys shared by the rod scenes (cantilever, belt), in SI units.

Rod defaults are the coiling study's first rod: r0 = 1.6 mm, rho = 1180 kg/m^3,
E = 1.3 MPa, nu = 0.5, which gives L_gb = 3.30 cm.
"""
import math

from .base import P

ROD = [
    P("rod.radius", 1.6e-3, "m", "rod radius r0", lo=0.0, lo_open=True, hi=0.1),
    P("rod.density", 1180.0, "kg/m^3", "rod density rho", lo=0.0, lo_open=True, hi=1e5),
    P("rod.young", 1.3e6, "Pa", "Young's modulus E", lo=0.0, lo_open=True, hi=1e12),
    P("rod.poisson", 0.5, "-", "Poisson ratio nu (G = E/(2(1+nu)))", lo=-1.0, lo_open=True, hi=0.5),
    P("rod.kappa_n", 0.0, "1/m", "natural (rest) curvature kappa_n, along the material director m1", lo=0.0, hi=1e4),
    P("rod.retardation_time", 0.0, "s", "Kelvin-Voigt material damping (DER dynamic steps; MuJoCo: the flex "
      "elasticity's damping, the same stiffness-proportional law), tau = eta / E (bending and "
      "twisting moments gain tau times their rate; a mode of angular frequency omega gets the damping ratio "
      "omega tau / 2, i.e. the loss factor tan(delta) = omega tau at that frequency); distinct from run.damping (a "
      "force on the velocity, which also damps rigid motion). 0 = purely elastic", lo=0.0, hi=10.0),
    P("rod.length", 1.0, "m", "rod length (cantilever scenes; belt scenes grow the rod as it is injected)",
      lo=0.0, lo_open=True, hi=1e3),
]

DEPLOY = [
    P("deploy.height", 0.5, "m", "nozzle height H above the belt", lo=0.0, lo_open=True, hi=100.0),
    P("deploy.speed", 0.023, "m/s", "injection speed v", lo=0.0, lo_open=True, hi=100.0),
]

BELT = [
    P("belt.speed", 0.020, "m/s", "belt speed vb, along +x", lo=0.0, hi=100.0),
    P("belt.friction", "none", "-", "belt contact model: 'none' = the paper's frictionless sliding then "
      "sticking; 'coulomb' = Coulomb stick/slip relative to the belt", choices=("none", "coulomb")),
    P("belt.mu", 0.5, "-", "Coulomb friction coefficient (belt.friction = 'coulomb' only)", lo=0.0, hi=10.0),
    P("belt.stick_speed", 1e-3, "m/s", "a contact node sticks when its speed relative to the belt is below this. "
      "SI S7 quotes 1e-6 cm/s; with solvers.der the speeds at first contact are 1e-5 to 3e-2 m/s, so that value "
      "leaves nodes sliding for ever, while 1e-3 m/s makes them stick at first contact once the heel has formed, "
      "which is the behaviour SI S7 reports", lo=0.0, lo_open=True, hi=1.0),
    P("belt.alpha", 5.0, "-", "edges more than alpha*L_gb behind the contact point have their twist frozen and "
      "leave the solve", lo=0.5, hi=1e3),
    P("belt.speed_after", None, "m/s", "belt scenes, DER and --backend mujoco: the belt speed after a step at "
      "belt.switch_time (e.g. deploy.speed for a step of eps to 0, Fig. 4E); must be <= deploy.speed; unset = no "
      "step. A belt-speed history of one step (belt_schedule); not with belt.ramp_step",
      type=float, nullable=True, lo=0.0, hi=100.0),
    P("belt.switch_time", None, "s", "belt scenes, DER and --backend mujoco: when the belt speed steps to "
      "belt.speed_after, counted from the start of this run (also when it continues from run.initial_state); must "
      "be < run.duration; give both keys or neither", type=float, nullable=True, lo=0.0, hi=1e5),
    P("belt.ramp_step", None, "m/s", "belt scenes, DER and --backend mujoco: a piecewise-constant ramp of the belt "
      "speed (belt_schedule): the speed changes by belt.ramp_step (negative: down, raising eps) at belt.ramp_start "
      "and then every belt.ramp_interval, until it reaches belt.ramp_end (the last step is cut to it), and stays "
      "there; each step applies at the first time step starting at or after its time - dt/2, and the belt's "
      "displacement is the integral of the applied speed. Nonzero; give belt.ramp_step, belt.ramp_interval and "
      "belt.ramp_end together; not with belt.speed_after. unset = no ramp", type=float, nullable=True, lo=-100.0,
      hi=100.0),
    P("belt.ramp_interval", None, "s", "belt scenes, DER and --backend mujoco: time between two steps of "
      "belt.ramp_step (the dwell at each speed)", type=float, nullable=True, lo=0.0, lo_open=True, hi=1e5),
    P("belt.ramp_end", None, "m/s", "belt scenes, DER and --backend mujoco: the ramp's last belt speed; beyond "
      "belt.speed in the direction of belt.ramp_step, <= deploy.speed", type=float, nullable=True, lo=0.0, hi=100.0),
    P("belt.ramp_start", None, "s", "belt scenes, DER and --backend mujoco: time of the ramp's first step, counted "
      "from the start of this run (also when it continues from run.initial_state); must be < run.duration; unset = "
      "belt.ramp_interval (belt.speed held for one interval, like every later speed)", type=float, nullable=True,
      lo=0.0, hi=1e5),
    P("belt.nozzle", "clamped", "-", "belt scenes, DER: the nozzle's twist condition: 'clamped' (the injector edges' "
      "material frame fixed, m1 along +x, as SI S7) or 'free' (the rod may spin about its axis in the nozzle, which "
      "holds no twist; a diagnostic of the heel twist, not the paper's condition)", choices=("clamped", "free")),
    P("belt.vibration", 0.0, "m", "belt scenes, DER: RMS of a lateral (y) displacement of the belt surface, the "
      "persistent perturbation belt vibration gives an experiment (no measured value for the paper's belt: a "
      "conveyor's vibration is of order 1e-5 to 1e-4 m); band-limited noise over belt.vibration_band_lo.._hi as "
      "belt.vibration_modes seeded sines (seed run.seed, its own stream); 0 = a rigid belt", lo=0.0, hi=0.1),
    P("belt.vibration_band_lo", 0.5, "Hz", "belt scenes, DER: lowest frequency of belt.vibration", lo=0.0,
      lo_open=True, hi=1e3),
    P("belt.vibration_band_hi", 10.0, "Hz", "belt scenes, DER: highest frequency of belt.vibration; must be above "
      "belt.vibration_band_lo and at most 1 / (4 numerics.dt)", lo=0.0, lo_open=True, hi=1e3),
    P("belt.vibration_modes", 32, "-", "belt scenes, DER: number of sines of belt.vibration", lo=1, hi=4096),
]

RUN = [
    P("run.duration", 10.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5),
    P("run.seed", 0, "-", "seed of the symmetry-breaking perturbation", lo=0, hi=2**31 - 1),
    P("run.gravity", 9.81, "m/s^2", "gravitational acceleration (along -z)", lo=0.0, hi=1e3),
    P("run.twist", True, "-", "model twist; false removes the twist DOFs from the solve"),
    P("run.quasi_static", False, "-", "DER: drop the inertial term; each step solves static equilibrium with the "
      "step's prescribed injector/belt constraints; a shortcut that allows a larger numerics.dt (see "
      "solvers/der/NOTES.md 'Shortcuts' for when it is safe: not for meandering)"),
    P("run.quasi_static_inertia", 0.0, "-", "DER, run.quasi_static: regularisation eta, keeps eta*M*(q - q_n)/dt^2 "
      "(a fraction eta of the inertia, no velocity memory) where the static problem is singular; 0 = pure statics",
      lo=0.0, hi=1.0),
    P("run.planar", False, "-", "DER: hold every node's y and all angles (twist off); only for scenes in the x-z "
      "plane: cantilever, or a belt scene with belt.speed = deploy.speed (eps = 0) and run.perturbation = 0"),
    P("run.damping", 0.0, "1/s", "viscous damping rate c (force -c*m*v per node)", lo=0.0, hi=1e6),
    P("run.max_self_weight_strain", 0.10, "-", "belt scenes: largest allowed self-weight strain rho g H / E "
      "(solvers.scales.self_weight_strain; 0.4 % for the presets' rod, 2.8 % for the paper's L_gb = 1.8 cm rod at "
      "H_bar = 28, 3.6 % at H_bar = 121). A scene above it is refused before any work: the rods' stretching law "
      "is linear (small strain), which does not model a rubber rod stretched by more than about 10 %", lo=0.0,
      lo_open=True, hi=0.5),
    P("run.perturbation", 2e-3, "m", "belt scenes, DER: amplitude of the seeded (run.seed) random lateral "
      "displacement of the initial rod (a smooth sum of 3 sine modes, peak value) that breaks the symmetry", lo=0.0, hi=0.1),
    P("run.initial_state", None, "path", "belt scenes, DER: continue from this final_state.npz of an earlier DER "
      "belt run (same rod.* material, numerics.dl, deploy.height and run.twist, else refused). The saved clock, "
      "trace, contacts and RNG continue: sim_time_s and the time series go on from the saved time, run.duration "
      "is the time simulated in this run, trace.csv holds only the rod deposited in this run, and the belt moves "
      "at this scene's belt.speed from the first step on. run.seed and run.perturbation are then unused. "
      "unset = start from the initial shape", type=str, nullable=True),
]

NUMERICS = [
    P("numerics.dl", 1.0e-3, "m", "segment length", lo=0.0, lo_open=True, hi=1.0),
    P("numerics.dt", 1.0e-3, "s", "time step", lo=0.0, lo_open=True, hi=10.0),
    P("numerics.newton_tol", 1e-8, "-", "Newton tolerance on the force residual, relative to the rod weight",
      lo=0.0, lo_open=True, hi=1.0),
    P("numerics.newton_max_iter", 25, "-", "Newton iterations before the step is cut", lo=1, hi=1000),
    P("numerics.integrator", "implicit-euler", "-", "DER dynamic steps (belt scenes): 'implicit-euler' (first order; "
      "damps a mode of angular frequency omega with the damping ratio ~ omega numerics.dt / 2) or 'bdf2' (second "
      "order, damping ratio ~ (omega numerics.dt)^3 / 4, stiff modes damped; its first step and the steps after a "
      "change of the rod's nodes are implicit Euler). The solver's energy-conserving 'implicit-midpoint' is not "
      "offered: it diverged with the belt's contacts within 7-20 s", choices=("implicit-euler", "bdf2")),
    P("numerics.bending", "averaged", "-", "DER discrete bending energy: 'averaged' (Bergou et al. 2010: the curvatures "
      "on the two edges' averaged material directors, softened by cos^2(m/2) under a twist m per edge) or 'per-edge' "
      "(Bergou et al. 2008: each edge's own curvatures, the two energies averaged; exact under uniform twist)",
      choices=("averaged", "per-edge")),
]

def cross_check(scene) -> None:
    """belt.speed_after / belt.switch_time (both or neither, vb <= v, switch inside the run) and
    run.initial_state (belt scenes only; an existing .npz file; its contents are checked by the backend)."""
    from pathlib import Path
    from .base import ConfigError
    p = scene.params
    after, ts, init = p.get("belt.speed_after"), p.get("belt.switch_time"), p.get("run.initial_state")
    if init is not None and scene.kind != "belt":
        raise ConfigError(f"run.initial_state: only belt scenes can continue from a saved state [path], got {init!r} "
                          f"for a scene of kind '{scene.kind}'")
    for k in ("run.quasi_static", "run.planar"):
        if p.get(k) and scene.kind not in ("belt", "cantilever"):
            raise ConfigError(f"{k}: only belt and cantilever scenes (DER) implement it [-], got {p[k]!r} for a scene "
                              f"of kind '{scene.kind}'")
    if scene.kind != "belt":
        return
    if p.get("run.planar"):
        v, vb, pert = p["deploy.speed"], p["belt.speed"], p["run.perturbation"]
        if vb != v:
            raise ConfigError(f"run.planar: needs belt.speed = deploy.speed = {v:g} m/s (eps = 0; a belt scene with "
                              f"eps = {(v - vb) / v:.4g} > 0 meanders or coils out of the x-z plane, so it is not "
                              f"planar) [-], got true with belt.speed = {vb!r}")
        if pert != 0:
            raise ConfigError(f"run.planar: needs run.perturbation = 0 (the seeded perturbation displaces the initial "
                              f"rod out of the x-z plane) [-], got true with run.perturbation = {pert!r}")
    if (after is None) != (ts is None):
        missing = "belt.switch_time" if ts is None else "belt.speed_after"
        raise ConfigError(f"{missing}: must be given with {'belt.speed_after' if ts is None else 'belt.switch_time'} "
                          f"(a belt-speed step needs both) [{'s' if ts is None else 'm/s'}], got None")
    if after is not None:
        v = p["deploy.speed"]
        if after > v and p["belt.friction"] == "none":
            raise ConfigError(f"belt.speed_after: must be <= deploy.speed = {v:g} [m/s] with belt.friction = 'none' "
                              f"(the paper's stick model needs vb <= v), got {after!r}")
        if ts >= p["run.duration"]:
            raise ConfigError(f"belt.switch_time: must be < run.duration = {p['run.duration']:g} [s] (counted from "
                              f"the start of this run), got {ts!r}")
    _check_ramp(p, after)
    if init is not None:
        f = Path(init)
        if f.suffix != ".npz" or not f.is_file():
            raise ConfigError(f"run.initial_state: must be an existing final_state.npz of a DER belt run [path], "
                              f"got {init!r}" + ("" if f.is_file() else " (no such file)"))


MAX_RAMP_STEPS = 10000  # steps of belt.ramp_step in one run


def _check_ramp(p, after) -> None:
    """belt.ramp_*: the three given together (belt.ramp_start only with them), not with belt.speed_after, a nonzero
    step towards belt.ramp_end, the end <= deploy.speed (frictionless belt), the start inside the run."""
    from .base import ConfigError
    step, interval, end, start = (p.get(f"belt.ramp_{k}") for k in ("step", "interval", "end", "start"))
    given = {k: v is not None for k, v in (("belt.ramp_step", step), ("belt.ramp_interval", interval),
                                           ("belt.ramp_end", end))}
    if not any(given.values()):
        if start is not None:
            raise ConfigError(f"belt.ramp_start: must be unset without belt.ramp_step (a ramp needs belt.ramp_step, "
                              f"belt.ramp_interval and belt.ramp_end) [s], got {start!r}")
        return
    units = {"belt.ramp_step": "m/s", "belt.ramp_interval": "s", "belt.ramp_end": "m/s"}
    for k, ok in given.items():
        if not ok:
            raise ConfigError(f"{k}: must be given with {', '.join(j for j in given if j != k)} (a belt-speed ramp "
                              f"needs all three) [{units[k]}], got None")
    if after is not None:
        raise ConfigError(f"belt.ramp_step: must be unset with belt.speed_after (both set the belt-speed history; a "
                          f"single step is belt.speed_after at belt.switch_time) [m/s], got {step!r}")
    vb, v = p["belt.speed"], p["deploy.speed"]
    if step == 0 or (end - vb) * step <= 0:
        raise ConfigError(f"belt.ramp_step: must be nonzero and lead from belt.speed = {vb:g} to belt.ramp_end = "
                          f"{end:g} (sign of belt.ramp_end - belt.speed) [m/s], got {step!r}")
    if end > v and p["belt.friction"] == "none":
        raise ConfigError(f"belt.ramp_end: must be <= deploy.speed = {v:g} [m/s] with belt.friction = 'none' (the "
                          f"paper's stick model needs vb <= v), got {end!r}")
    n = math.ceil(abs(end - vb) / abs(step) - 1e-9)
    if n > MAX_RAMP_STEPS:
        raise ConfigError(f"belt.ramp_step: must give at most {MAX_RAMP_STEPS} steps from belt.speed = {vb:g} to "
                          f"belt.ramp_end = {end:g} [m/s], got {step!r} ({n} steps)")
    first = interval if start is None else start
    if first >= p["run.duration"]:
        raise ConfigError(f"belt.ramp_start: must be < run.duration = {p['run.duration']:g} [s] (counted from the "
                          f"start of this run; unset = belt.ramp_interval), got {first!r}")


def belt_schedule(p, t_start: float = 0.0) -> tuple[tuple[float, float], ...]:
    """The belt-speed history of a belt scene's parameters ``p`` (checked by :func:`cross_check`): ((time [s],
    speed [m/s]), ...) in increasing time on the simulation clock, whose start of this run is ``t_start`` [s]; the
    belt moves at belt.speed before the first time and at each pair's speed from its time on. belt.speed_after at
    belt.switch_time is one pair; belt.ramp_* give one pair per step, the speeds belt.speed + k belt.ramp_step
    (k = 1, 2, ...; rounded to 1e-12 m/s, the last one belt.ramp_end) at belt.ramp_start + (k - 1)
    belt.ramp_interval. () without either."""
    if p.get("belt.speed_after") is not None:
        return ((t_start + p["belt.switch_time"], p["belt.speed_after"]),)
    step = p.get("belt.ramp_step")
    if step is None:
        return ()
    vb, end, interval = p["belt.speed"], p["belt.ramp_end"], p["belt.ramp_interval"]
    start = interval if p.get("belt.ramp_start") is None else p["belt.ramp_start"]
    n = math.ceil(abs(end - vb) / abs(step) - 1e-9)
    return tuple((t_start + start + (k - 1) * interval, end if k == n else round(vb + k * step, 12))
                 for k in range(1, n + 1))


def schedule_metrics(times, speeds, trace_index) -> dict:
    """A run's metrics of the belt-speed steps it applied (both backends): schedule_times_s [s] when each applied
    (simulation clock), schedule_speeds_mps [m/s] the speed after it, schedule_trace_index [-] the number of points
    of this run's trace.csv laid before it (so trace[schedule_trace_index[k]:] was laid after step k)."""
    return {"schedule_times_s": [float(t) for t in times], "schedule_speeds_mps": [float(v) for v in speeds],
            "schedule_trace_index": [int(n) for n in trace_index]}


def refuse_der_only(scene, backend: str) -> None:
    """ConfigError if the scene uses a key only the DER belt implements (a backend that would ignore it)."""
    from .base import ConfigError
    if scene.params.get("run.initial_state") is not None:
        raise ConfigError(f"run.initial_state: only --backend der implements it; leave it unset for --backend "
                          f"{backend} [path], got {scene.params['run.initial_state']!r}")
    for k in ("belt.speed_after", "belt.ramp_step"):
        if backend == "mujoco-cable" and scene.params.get(k) is not None:
            raise ConfigError(f"{k}: only --backend der and mujoco implement the belt-speed history; leave it unset "
                              f"for --backend {backend} [m/s], got {scene.params[k]!r}")
    for k in ("run.quasi_static", "run.planar"):
        if scene.params.get(k):
            raise ConfigError(f"{k}: only --backend der implements it; leave it false for --backend {backend} [-], "
                              f"got {scene.params[k]!r}")
    if scene.params.get("belt.nozzle", "clamped") != "clamped":
        raise ConfigError(f"belt.nozzle: only --backend der implements it; leave it 'clamped' for --backend {backend} "
                          f"[-], got {scene.params['belt.nozzle']!r}")
    if scene.params.get("numerics.integrator", "implicit-euler") != "implicit-euler":
        raise ConfigError(f"numerics.integrator: only --backend der implements it (MuJoCo's rods need its discrete "
                          f"integrator); leave it 'implicit-euler' for --backend {backend} [-], got "
                          f"{scene.params['numerics.integrator']!r}")
    if backend == "mujoco-cable" and scene.params.get("rod.retardation_time", 0.0) > 0:
        raise ConfigError("rod.retardation_time: must be 0 [s] for --backend mujoco-cable (the cable plugin has no "
                          f"strain-rate damping; --backend der and mujoco implement it), got "
                          f"{scene.params['rod.retardation_time']!r}")
    if scene.params.get("numerics.bending", "averaged") != "averaged":
        raise ConfigError(f"numerics.bending: only --backend der implements it; leave it 'averaged' for --backend "
                          f"{backend} [-], got {scene.params['numerics.bending']!r}")


CANTILEVER = [
    P("cantilever.load", "gravity", "-", "cantilever loading: own weight ('gravity'), a vertical tip force "
      "('tip-force') or an end moment ('end-moment')", choices=("gravity", "tip-force", "end-moment")),
    P("cantilever.tip_force", 0.0, "N", "tip force (downward) for load = 'tip-force'", lo=-1e6, hi=1e6),
    P("cantilever.end_moment", 0.0, "N m", "end moment for load = 'end-moment'", lo=-1e6, hi=1e6),
]

"""The DER backend: runs 'cantilever' and 'belt' scenes on solvers.der.

cantilever: static equilibrium (Newton with load continuation) of a rod clamped at x = 0 along +x,
    loaded by its own weight, a downward tip force or an end moment about -y (rolls the rod upwards).
    metrics: tip_deflection_m (|z| of the tip) [m], n_segments, newton_iterations, load_steps; the closed form
    and the relative error are added by the runner's analysis step (coilbench.analysis).
belt: see :mod:`solvers.der.belt` and :func:`run_belt`. final_state.npz also holds the simulation's complete
    state (``der_belt.*`` entries, :meth:`solvers.der.belt.BeltSimulation.state_dict`), which a later belt run
    continues from with ``run.initial_state`` (the sweep's hysteresis mode does this).
"""
from __future__ import annotations

import math

import numpy as np

from ..result import RunResult, Status
from ..schema import ConfigError

SCENE_KINDS = ("cantilever", "belt", "helix")
INITIAL_STATE_KINDS = ("belt",)  # scene kinds that can continue from run.initial_state (sweep hysteresis mode)


def available() -> str | None:
    try:
        import numba  # noqa: F401
        import scipy  # noqa: F401
    except ImportError as exc:  # pragma: no cover
        return f"needs numba and scipy ({exc})"
    return None


def check(scene) -> None:
    """Refuse, before any work, what the DER cannot run (the runner calls this first).

    Belt scenes: each step moves the nozzle's clamped nodes down by deploy.speed * numerics.dt, and the injector adds
    at most one segment of numerics.dl per step. A feed of a segment or more per step puts the clamp on or below the
    free node under it: the top free edge folds back on itself (consecutive tangents antiparallel, where the
    curvature binormal 2 e x f / (1 + e . f) divides by zero) before Newton's first iterate, so numerics.dt must
    stay below numerics.dl / deploy.speed."""
    if scene.kind != "belt":
        return
    from ..schema import exact_number
    p = scene.params
    limit = p["numerics.dl"] / p["deploy.speed"]
    if p["numerics.dt"] >= limit:
        raise ConfigError(
            f"numerics.dt: must be < numerics.dl / deploy.speed = {exact_number(limit)} [s] for --backend der (the "
            f"nozzle feeds deploy.speed * numerics.dt of rod per step and the injector adds at most one segment of "
            f"numerics.dl per step; a longer feed folds the rod at the nozzle); lower numerics.dt or raise "
            f"numerics.dl, got {p['numerics.dt']!r}")


def _material(p, kappa_n=None):
    from solvers.der import RodMaterial
    return RodMaterial(radius=p["rod.radius"], density=p["rod.density"], young=p["rod.young"],
                       poisson=p["rod.poisson"], kappa_n=p["rod.kappa_n"] if kappa_n is None else kappa_n,
                       bending=p["numerics.bending"])


def run(scene, out_dir, *, recorder=None, progress=None) -> RunResult:
    if scene.kind == "cantilever":
        return run_cantilever(scene, recorder=recorder, progress=progress)
    if scene.kind == "belt":
        return run_belt(scene, out_dir, recorder=recorder, progress=progress)
    if scene.kind == "helix":
        return run_helix(scene, recorder=recorder, progress=progress)
    raise ConfigError(f"--backend der cannot run a scene of kind '{scene.kind}': it runs "
                      f"{', '.join(SCENE_KINDS)} scenes")


def run_cantilever(scene, *, recorder=None, progress=None) -> RunResult:
    from solvers.der import Constraints, EndMoment, Environment, Loads, NewtonSettings, solve_static, straight_rod
    from ..record import NullRecorder
    rec = recorder or NullRecorder()
    p = scene.params
    load = p["cantilever.load"]
    if load == "tip-force" and p["cantilever.tip_force"] == 0:
        raise ConfigError("cantilever.tip_force: must be nonzero for cantilever.load = 'tip-force' [N], got 0.0")
    if load == "end-moment" and p["cantilever.end_moment"] == 0:
        raise ConfigError("cantilever.end_moment: must be nonzero for cantilever.load = 'end-moment' [N m], got 0.0")
    L, dl = p["rod.length"], p["numerics.dl"]
    n = max(2, int(round(L / dl + 0.5)))  # free length = (n - 1/2) dl
    mat = _material(p)
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, n, material=mat, clamp_offset=True, d1=[0, 0, 1])
    rod.set_natural_curvature(mat.kappa_n)  # along m1 = +z: the rest shape curls upwards
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    loads = Loads()
    g = p["run.gravity"] if load == "gravity" else 0.0
    steps = 1
    if load == "tip-force":
        f = np.zeros((rod.n_nodes, 3))
        f[-1, 2] = -p["cantilever.tip_force"]
        loads.force = f
        steps = max(1, int(math.ceil(abs(p["cantilever.tip_force"]) * L ** 2 / mat.EI / 0.5)))
    elif load == "end-moment":
        M = p["cantilever.end_moment"]
        loads.moments = [EndMoment(edge=rod.n_edges - 1, axis=np.array([0.0, -1.0, 0.0]), moment=M)]
        steps = max(1, int(math.ceil(abs(M) * L / mat.EI / 0.3)))
    else:
        steps = max(1, int(math.ceil(mat.density * mat.area * g * L ** 3 / mat.EI / 0.5)))
    if mat.kappa_n > 0:
        steps = max(steps, int(math.ceil(mat.kappa_n * L / 0.3)))
    # The static Newton is globalised (energy line search, displacement-capped steps), so load continuation
    # is only an aid: a few increments suffice even for a rod hanging far beyond L_gb.
    steps = min(steps, 20)
    weight = mat.density * mat.area * L * max(g, 0.0)
    scale = max(weight, abs(p["cantilever.tip_force"]), mat.EI / L ** 2)
    # Statics from the straight state may need many capped steps (at most dl/2 per iteration).
    static_iter = max(p["numerics.newton_max_iter"], int(4 * n) + 50)
    settings = NewtonSettings(force_tol=p["numerics.newton_tol"] * scale, max_iter=static_iter,
                              twist=p["run.twist"])
    if p["run.planar"]:
        from solvers.der.quasistatic import planar_constraints
        c, settings = planar_constraints(rod, c, settings)  # y of every node and all angles held
    if progress:
        progress(0.0, f"static Newton, {n} segments, {steps} load steps")
    if p["run.quasi_static"]:
        # the cantilever is already a static solve: quasi-static mode takes the belt's quasi-static step instead
        # (one step from the straight rod, no load continuation); it equals solve_static (tested)
        rep, steps = _cantilever_quasi_static(rod, c, g, loads, settings, p), 1
    else:
        rep = solve_static(rod, constraints=c, env=Environment(gravity=g), loads=loads, load_steps=steps,
                           settings=settings, continue_rest_curvature=True)
    metrics = {"tip_deflection_m": float(-rod.x[-1, 2]), "n_segments": n, "newton_iterations": rep.iterations,
               "load_steps": steps}
    en = rod.elastic_energies()
    rec.rod(0, 0.0, rod.x, _directors(rod))
    rec.scalars(0, 0.0, "energy", {"stretch": en[0], "bend": en[1], "twist": en[2],
                                    "gravity": rod.gravity_energy(g), "kinetic": 0.0})
    rec.points(0, 0.0, "tip", rod.x[-1:].copy())
    if progress:
        progress(1.0, "done")
    status = Status.OK if rep.status == "converged" else Status.DIVERGED
    msg = "static equilibrium reached" if status is Status.OK else (
        rep.message + "; try a smaller load per step (numerics) or a larger numerics.newton_max_iter")
    return RunResult(status=status, message=msg, metrics=metrics, sim_time_s=0.0, steps=steps,
                     positions=rod.x.copy(), twist=rod.theta.copy())


def _cantilever_quasi_static(rod, c, g, loads, settings, p):
    """One quasi-static step (solvers.der.quasistatic.static_step) of the clamped rod from its straight state,
    with the full loads and rest curvature at once."""
    from solvers.der import Environment
    from solvers.der.quasistatic import static_step
    rod.v[:] = 0.0
    rod.omega[:] = 0.0
    return static_step(rod, p["numerics.dt"], constraints=c, env=Environment(gravity=g), settings=settings,
                       loads=loads, inertia=float(p["run.quasi_static_inertia"]))


def _directors(rod):
    """(n_edges, 3, 3): rows m1, m2, tangent (the layout of coilbench.record: d1, d2, tangent)."""
    m1, m2 = rod.material_frames()
    return np.stack([m1, m2, rod.tangent], axis=1)


# ---------------------------------------------------------------------------------------------- helix

def run_helix(scene, *, recorder=None, progress=None) -> RunResult:
    """Static equilibrium of the helical-buckling scene (:mod:`solvers.der.helix`): the localized helix branch,
    found by Newton from the closed form's centreline. metrics: end_tension_N and end_torque_Nm (the axial force
    and twisting moment on the clamps, from the reactions, mean of both ends), their end-to-end mismatches,
    newton_iterations, residual_N, start_distance_m (how far the Newton moved the start), n_segments; the
    closed-form comparison is added by the analysis step (coilbench.analysis.helix_analysis)."""
    from solvers.der import DERParameterError, RodMaterial
    from solvers.der.helix import HelixCase, solve
    from ..record import NullRecorder
    rec = recorder or NullRecorder()
    p = scene.params
    try:
        mat = RodMaterial.from_stiffnesses(EA=p["helix.stretching_stiffness"], EI=p["helix.bending_stiffness"],
                                           GJ=p["helix.twisting_stiffness"], mass_per_length=1.0,  # statics: no mass
                                           bending=p["helix.bending"])
        case = HelixCase(length=p["helix.length"], slack=p["helix.slack"], turns=p["helix.turns"],
                         n_segments=int(p["helix.n_segments"]), clamp_offset=bool(p["helix.clamp_offset"]),
                         force_tol=p["helix.newton_tol"], max_iter=int(p["helix.newton_max_iter"]))
    except DERParameterError as exc:
        raise ConfigError(f"helix: {exc}") from None
    from solvers.closed_forms import LocalizedHelix
    try:
        LocalizedHelix(length=case.length, bending=mat.EI, twisting=mat.GJ, slack=case.slack,
                       rotation=2.0 * math.pi * case.turns)
    except ValueError as exc:
        raise ConfigError(f"helix.turns: must reach a localized helix ({exc}) [-], got {case.turns!r}") from None
    if progress:
        progress(0.0, f"static Newton, {case.n_segments} segments")
    sol = solve(mat, case)
    rod, rep = sol.rod, sol.report
    metrics = {"end_tension_N": sol.tension, "end_torque_Nm": sol.torque, "tension_mismatch_N": sol.tension_mismatch,
               "torque_mismatch_Nm": sol.torque_mismatch, "newton_iterations": rep.iterations,
               "residual_N": rep.residual, "start_distance_m": sol.moved, "n_segments": case.n_segments}
    rec.rod(0, 0.0, rod.x, _directors(rod))
    if progress:
        progress(1.0, "done")
    ok = rep.status == "converged"
    msg = "static equilibrium reached" if ok else (
        rep.message + "; raise helix.newton_max_iter or helix.n_segments (a coarse rod may have no localized helix)")
    return RunResult(status=Status.OK if ok else Status.DIVERGED, message=msg, metrics=metrics, sim_time_s=0.0,
                     steps=1, positions=rod.x.copy(), twist=rod.theta.copy())


# ---------------------------------------------------------------------------------------------- belt

def belt_params(scene, t_start: float = 0.0):
    """BeltParams and RodMaterial from a belt scene (ConfigError for what the DER does not model).
    t_start [s]: the simulation clock at the start of this run (a continued run's saved time); the
    scene's belt-speed history (belt.switch_time, belt.ramp_start) is counted from it."""
    from solvers.der.belt import BeltParams
    from ..schema.core import belt_schedule
    p = scene.params
    if p["belt.friction"] == "coulomb" and p["belt.speed"] > p["deploy.speed"]:
        raise ConfigError(f"belt.speed: must be <= deploy.speed = {p['deploy.speed']:g} [m/s] for --backend der "
                          f"(also with belt.friction = 'coulomb'), got {p['belt.speed']!r}")
    if p["belt.friction"] == "coulomb" and (p["run.quasi_static"] or p["run.planar"]):
        raise ConfigError("belt.friction: must be 'none' with run.quasi_static or run.planar for --backend der "
                          f"[-], got {p['belt.friction']!r}")
    if (p["run.quasi_static"] or p["run.planar"]) and p["belt.nozzle"] != "clamped":
        raise ConfigError("belt.nozzle: must be 'clamped' with run.quasi_static or run.planar for --backend der [-], "
                          f"got {p['belt.nozzle']!r}")
    if (p["run.quasi_static"] or p["run.planar"]) and (p["rod.retardation_time"] > 0
                                                        or p["numerics.integrator"] != "implicit-euler"):
        raise ConfigError("rod.retardation_time, numerics.integrator: must be 0 and 'implicit-euler' with "
                          "run.quasi_static or run.planar for --backend der [s, -], got "
                          f"{p['rod.retardation_time']!r}, {p['numerics.integrator']!r}")
    if p["rod.retardation_time"] > 0 and p["numerics.bending"] != "averaged":
        raise ConfigError("rod.retardation_time: must be 0 with numerics.bending = 'per-edge' for --backend der (the "
                          "Kelvin-Voigt rest-strain shift acts on the averaged curvatures only) [s], got "
                          f"{p['rod.retardation_time']!r}")
    lo, hi = p["belt.vibration_band_lo"], p["belt.vibration_band_hi"]
    if p["belt.vibration"] > 0 and not lo < hi <= 0.25 / p["numerics.dt"]:
        raise ConfigError(f"belt.vibration_band_hi: must be in ({lo:g}, {0.25 / p['numerics.dt']:g}] [Hz] "
                          f"(above belt.vibration_band_lo, at most 1 / (4 numerics.dt)), got {hi!r}")
    bp = BeltParams(height=p["deploy.height"], speed=p["deploy.speed"], belt_speed=p["belt.speed"],
                    dl=p["numerics.dl"], dt=p["numerics.dt"], stick_speed=p["belt.stick_speed"],
                    alpha=p["belt.alpha"], seed=int(p["run.seed"]), perturbation=p["run.perturbation"],
                    gravity=p["run.gravity"],
                    damping=p["run.damping"], newton_tol=p["numerics.newton_tol"],
                    newton_max_iter=int(p["numerics.newton_max_iter"]), twist=bool(p["run.twist"]),
                    quasi_static=bool(p["run.quasi_static"]),
                    quasi_static_inertia=float(p["run.quasi_static_inertia"]),
                    planar=bool(p["run.planar"]),
                    belt_schedule=belt_schedule(p, t_start),
                    friction=p["belt.friction"], mu=float(p["belt.mu"]), belt_vibration=float(p["belt.vibration"]),
                    belt_vibration_band=(float(lo), float(hi)), belt_vibration_modes=int(p["belt.vibration_modes"]),
                    retardation_time=float(p["rod.retardation_time"]), integrator=p["numerics.integrator"],
                    nozzle=p["belt.nozzle"])
    return _material(p), bp


def load_initial_state(scene):
    """The saved DER belt state named by run.initial_state (a dict of arrays), or None if unset.
    ConfigError (before any work) if the file is not a DER belt state or its rod differs from the scene's."""
    path = scene.params["run.initial_state"]
    if path is None:
        return None
    from solvers.der.belt import BeltSimulation, BeltStateError
    try:
        with np.load(path, allow_pickle=False) as z:
            state = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ConfigError(f"run.initial_state: must be a readable final_state.npz of a DER belt run [path], "
                          f"got {path!r} ({exc})") from None
    try:
        meta = BeltSimulation.state_meta(state)
    except BeltStateError as exc:
        raise ConfigError(f"run.initial_state: {exc} [path], got {path!r}") from None
    mat, bp = belt_params(scene, float(meta["t"]))
    bad = BeltSimulation.state_mismatch(state, mat, bp)
    if bad:
        names = {"dl": "numerics.dl", "height": "deploy.height", "twist": "run.twist"}
        txt = "; ".join(names.get(b.split(":")[0], "rod." + b.split(":")[0].replace("material ", "")) + b[b.index(":"):]
                        for b in bad)
        raise ConfigError(f"run.initial_state: the saved run has a different rod or geometry ({txt}); a run can "
                          f"only continue the state of a compatible rod [path], got {path!r}")
    return state


def _heel_twist_bar(series) -> float | None:
    """The mean heel twist over the second half of the run [1/L_gb], or None without the series."""
    ht = series.get("heel_twist_bar")
    if ht is None or not np.size(ht):
        return None
    return float(np.mean(ht[np.size(ht) // 2:]))


def run_belt(scene, out_dir=None, *, recorder=None, progress=None) -> RunResult:
    from solvers.der.belt import BeltSimulation, BeltStatus
    from ..record import NullRecorder
    from ..schema.core import schedule_metrics
    rec = recorder or NullRecorder()
    state = load_initial_state(scene)
    if state is None:
        mat, bp = belt_params(scene)
        sim = BeltSimulation(mat, bp)
    else:
        mat, bp = belt_params(scene, float(BeltSimulation.state_meta(state)["t"]))
        sim = BeltSimulation.from_state(mat, bp, state)
    t_start, n_start = sim.t, len(sim.trace)  # this run's trace starts at trace index n_start
    ic = sim.contact_index()
    start_contact = (sim.rod.x[ic, 0] - sim.belt_travel(), sim.rod.x[ic, 1]) if ic >= 0 else (None, None)
    duration = scene.params["run.duration"]

    def on_step(s):
        if not rec.wants(s.steps):
            return
        rod = s.rod
        rec.rod(s.steps, s.t, rod.x, _directors(rod))
        en = rod.elastic_energies(twist=bp.twist)
        rec.scalars(s.steps, s.t, "energy", {"stretch": float(en[0]), "bend": float(en[1]), "twist": float(en[2]),
                                             "gravity": rod.gravity_energy(bp.gravity),
                                             "kinetic": rod.kinetic_energy()})
        rec.scalars(s.steps, s.t, "heel", {"heel_twist_bar": s.heel_twist_bar(), "n_active": float(rod.n_nodes)})
        rec.trace(s.steps, s.t, s.trace_array())
        rec.belt(s.steps, s.t, np.array([s.belt_travel(), 0.0, 0.0]))  # the belt frame's origin in the lab
        rec.points(s.steps, s.t, "nozzle", np.array([[0.0, 0.0, bp.height]]))
        ic = s.contact_index()
        if ic >= 0:
            rec.points(s.steps, s.t, "contact", rod.x[ic:ic + 1].copy())

    res = sim.run(duration, progress=progress, on_step=on_step)
    trace = res.trace[n_start:] if state is not None else res.trace
    metrics = {"n_active_nodes_max": int(res.n_active_max), "heel_twist_bar": _heel_twist_bar(res.series),
               "heel_twist_final_rad": sim.heel_twist_total()}  # the MuJoCo backend's definition
    if not scene["run.twist"]:
        # no twist DOFs: the "twist" of the frames is only the reference twist of the transported frame,
        # not a material twist, so the heel twist is undefined rather than a misleading number
        metrics["heel_twist_bar"] = metrics["heel_twist_final_rad"] = None
    metrics.update(newton_iterations_per_step=res.newton_iterations / max(res.steps, 1),
                   corrector_steps=res.corrector_steps, n_frozen_unstuck=res.n_frozen_unstuck)
    # continuation and belt-speed step bookkeeping (times on the simulation clock, positions in the belt frame)
    metrics.update(start_time_s=t_start, start_trace_points=n_start if state is not None else 0,
                   start_contact_x_m=start_contact[0], start_contact_y_m=start_contact[1],
                   initial_state=scene.params["run.initial_state"])
    sw = [s for s in sim.switches if s[0] >= t_start - 0.5 * bp.dt]
    if sw:
        t_sw, vb0, vb1, n_sw, cx, cy = sw[-1]
        n0 = n_start if state is not None else 0
        metrics.update(switch_time_s=t_sw, switch_belt_speed_before=vb0, switch_belt_speed_after=vb1,
                       switch_trace_index=n_sw - n0, switch_contact_x_m=cx, switch_contact_y_m=cy,
                       **schedule_metrics([s[0] for s in sw], [s[2] for s in sw], [s[3] - n0 for s in sw]))
    status = Status.OK if res.status is BeltStatus.OK else Status.DIVERGED
    series = dict(res.series)
    return RunResult(status=status, message=res.message, metrics=metrics, sim_time_s=res.t, steps=res.steps,
                     positions=res.rod.x.copy(), twist=res.rod.theta.copy(), trace=trace, series=series,
                     extra={"final_state": sim.state_dict()})

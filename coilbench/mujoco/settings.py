"""MuJoCo settings derived from a scene's physical parameters (no numbers tuned to one scene).

:func:`derive_settings` turns a :class:`coilbench.scene.Scene` into a frozen :class:`MujocoSettings`.
A ``mujoco.*`` key left at 0 is derived by the rule written next to each field; a positive value
overrides it. Units are SI throughout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: Steps per fastest physical time of the scene (gravito-bending time or first bending period).
STEPS_PER_PHYSICAL_TIME = 20


@dataclass(frozen=True, kw_only=True)
class MujocoSettings:
    """Numerical settings of a generated MuJoCo rod model.

    timestep [s]: MuJoCo time step.
    edge_stiffness [1/s^2]: k of the edge-equality solref (-k, -edge_damping).
    edge_damping [1/s]: 2 sqrt(k) (critical damping of the constraint's reference dynamics).
    contact_timeconst [s], contact_dampratio [-]: belt-contact solref.
    friction [-], rolling_friction [m], torsional_friction [m]: belt-contact friction (condim 6).
    solver: 'Newton' or 'CG'.  cone, impratio: friction cone and impedance ratio (creep of static friction).
    held_constrained: held vertices tied to the feeder by equalities.
    perturbation [m]: peak of the DER's smooth seeded lateral field on the free part at t = 0 (run.perturbation).
    record_stride: steps between recorded frames.
    freeze: freeze the rod lying more than belt.alpha * L_gb behind the contact point; freeze_lift [r0]:
    how far frozen vertices are lifted clear of the belt (so they make no contacts).
    startup_substeps, startup_time [s]: belt scenes take each step of the first startup_time as
    startup_substeps MuJoCo steps (see :func:`startup_substeps`).
    """
    timestep: float
    edge_stiffness: float
    edge_damping: float
    contact_timeconst: float
    contact_dampratio: float
    friction: float
    rolling_friction: float
    torsional_friction: float
    solver: str
    held_constrained: int
    perturbation: float
    record_stride: int
    freeze: bool = False
    freeze_lift: float = 0.01
    startup_substeps: int = 1
    startup_time: float = 0.0
    cone: str = "elliptic"
    impratio: float = 10.0

    def describe(self) -> dict:
        return dict(self.__dict__)


def physical_time(scene) -> float:
    """The fastest physical time [s] the time step must resolve.

    belt / perversion: the gravito-bending time sqrt(L_gb / g) (the heel's pendulum time);
    cantilever: the first bending period 2 pi / omega_1, omega_1 = 3.516 sqrt(EI / (rho A L^4)).
    """
    p = scene.params
    g = p.get("run.gravity", 9.81) or 9.81
    if scene.kind == "cantilever":
        r, E, rho, L = p["rod.radius"], p["rod.young"], p["rod.density"], p["rod.length"]
        EI = E * math.pi * r ** 4 / 4.0
        rhoA = rho * math.pi * r ** 2
        omega1 = 1.875104 ** 2 * math.sqrt(EI / (rhoA * L ** 4))
        return 2.0 * math.pi / omega1
    lgb = scene.derived()["Lgb_m"]
    return math.sqrt(lgb / g)


def tension_wave_time(scene) -> float:
    """Belt scenes: the time [s] a transverse (string) wave takes to cross one edge where the tension is
    largest, dl / c with c = sqrt(T / rho A) = sqrt(g H) (T = rho A g H, the weight of the rod hanging from
    the nozzle); other kinds: inf.

    What was measured is consistent with the tension (the edge-constraint force) acting explicitly on the
    lateral motion, so that a string wave of a few edges grows when the step does not resolve it (not
    checked in MuJoCo's source). Measured at H_bar = 121 (H = 4 m, dl = 5 mm, c = 6.3 m/s, dl / c = 0.80 ms): at the
    gravito-bending step 2.9 ms a lateral wave of about 8 edges grew just below the nozzle, doubling every
    0.06 s from t ~ 0.9 s, to 9.5 % edge strain at t = 1.25 s; at dt = dl / c the 2 s run kept every edge
    within 0.015 %. Bending stiffens the short waves (for fine dl it dominates and the string mode is
    harmless), so the bound is conservative there."""
    if scene.kind != "belt":
        return math.inf
    p = scene.params
    g = p.get("run.gravity", 9.81) or 9.81
    return p["numerics.dl"] / math.sqrt(g * p["deploy.height"])


def suspended_length(scene) -> float:
    """Length [m] of rod whose weight the top edge carries: H (belt) or L (cantilever, as a bound)."""
    p = scene.params
    if scene.kind == "belt":
        return p["deploy.height"]
    return p["rod.length"]


def segment_bending_time(scene) -> float:
    """The bending time [s] of one segment, dl^2 sqrt(rho A / EI) = dl^2 (2 / r0) sqrt(rho / E): the time in
    which a rod's shape relaxes at the scale of one edge (0.94 ms for the presets' rod at dl = 5 mm)."""
    p = scene.params
    return p["numerics.dl"] ** 2 * 2.0 / p["rod.radius"] * math.sqrt(p["rod.density"] / p["rod.young"])


def startup_substeps(scene, timestep: float) -> tuple[int, float]:
    """(substeps, duration [s]) of a belt scene's start-up: for t < duration each step is split into
    substeps = ceil(2 timestep / T_seg) MuJoCo steps (two per segment bending time T_seg,
    :func:`segment_bending_time`); duration = the physical time sqrt(L_gb / g) (:func:`physical_time`).

    Why: the rod starts straight (as the DER's) with the seeded lateral field on its free part, while its rest
    shape is straight (kappa_n = 0) or curved at kappa_n. The start pose is therefore not in bending
    equilibrium at the segment scale: the free tip carries the moment EI kappa_n that a free end cannot hold,
    and the field's slope at the nozzle kinks the rod against the clamp. That relaxes on T_seg, shorter than
    the time step that resolves the coiling (2.3-2.9 ms = 2.4-3.1 T_seg for the presets), and MuJoCo's
    velocity-level edge constraints let an edge that turns that far within one step stretch (measured at
    step 1: 11.2 % at kappa_n_bar = 2 and 2.8 % at H_bar = 2, with limits 1.45 % and 1.06 %; independent of
    the edge stiffness, unchanged at 20 times the derived one). Two steps per T_seg during the first T_gb
    (the heel's pendulum time, 20 steps) resolve that transient; later the shape varies on L_gb, not dl."""
    if scene.kind != "belt":
        return 1, 0.0
    n = max(1, int(math.ceil(2.0 * timestep / segment_bending_time(scene) - 1e-9)))
    return n, physical_time(scene)


def derive_settings(scene) -> MujocoSettings:
    """The settings for ``scene`` (at MuJoCo's edge, ``scene.for_mujoco()``); each ``mujoco.*`` key at 0 is
    derived as documented in the schema."""
    scene = scene.for_mujoco()
    p = scene.params
    g = p.get("run.gravity", 9.81) or 9.81
    dl = p["numerics.dl"]
    dt = p["mujoco.timestep"] or min(p["numerics.dt"], physical_time(scene) / STEPS_PER_PHYSICAL_TIME,
                                     tension_wave_time(scene))
    k = p["mujoco.edge_stiffness"] or max(g, 1.0) * suspended_length(scene) / (p["mujoco.max_stretch"] * dl ** 2)
    mu = p["mujoco.friction"] or p.get("belt.mu", 0.5)
    r0 = p["rod.radius"]
    stride = p["mujoco.record_stride"] or max(1, int(round(0.05 / dt)))
    return MujocoSettings(
        timestep=float(dt), edge_stiffness=float(k), edge_damping=2.0 * math.sqrt(k),
        contact_timeconst=float(p["mujoco.contact_timeconst"] or 2.0 * dt), contact_dampratio=1.0,
        friction=float(mu), rolling_friction=float(p["mujoco.rolling_friction"] or mu * r0),
        torsional_friction=float(p["mujoco.torsional_friction"] or mu * r0),
        solver=p["mujoco.solver"], held_constrained=int(p["mujoco.held_constrained"]),
        perturbation=float(p["mujoco.perturbation"] or p.get("run.perturbation", 0.0)), record_stride=int(stride),
        freeze=bool(p["mujoco.freeze"]), freeze_lift=float(p["mujoco.freeze_lift"]),
        startup_substeps=startup_substeps(scene, dt)[0], startup_time=float(startup_substeps(scene, dt)[1]),
        cone=p["mujoco.cone"], impratio=float(p["mujoco.impratio"]))

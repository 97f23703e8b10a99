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


def suspended_length(scene) -> float:
    """Length [m] of rod whose weight the top edge carries: H (belt) or L (cantilever, as a bound)."""
    p = scene.params
    if scene.kind == "belt":
        return p["deploy.height"]
    return p["rod.length"]


def derive_settings(scene) -> MujocoSettings:
    """The settings for ``scene``; each ``mujoco.*`` key at 0 is derived as documented in the schema."""
    p = scene.params
    g = p.get("run.gravity", 9.81) or 9.81
    dl = p["numerics.dl"]
    dt = p["mujoco.timestep"] or min(p["numerics.dt"], physical_time(scene) / STEPS_PER_PHYSICAL_TIME)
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
        cone=p["mujoco.cone"], impratio=float(p["mujoco.impratio"]))

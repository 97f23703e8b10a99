"""MuJoCo-backend settings (backends 'mujoco' and 'mujoco-cable'), in SI units.

Every numeric key defaults to 0, which means "derive from the physical parameters"; the rules are
in :func:`coilbench.mujoco.settings.derive_settings` and repeated here in each key's doc:

- ``mujoco.timestep``: min(numerics.dt, T_gb / 20) with the gravito-bending time T_gb = sqrt(L_gb/g)
  (belt) or the first bending period of the rod (cantilever): 20 steps per fastest physical time of the
  scene. MuJoCo's discrete integrator is stable well beyond this; the bound is for accuracy.
- ``mujoco.edge_stiffness``: the direct-stiffness solref (-k, -2 sqrt(k)) of the inextensibility
  (edge-equality) constraints, with k = g L_susp / (max_stretch dl^2): the stiffness at which the weight of
  the suspended rod (length L_susp = H, or the cantilever length) stretches an edge by max_stretch.
- ``mujoco.contact_timeconst``: 2 * timestep (the smallest time constant MuJoCo's solref accepts, i.e. the
  stiffest stable contact), damping ratio 1.
- ``mujoco.rolling_friction`` / ``mujoco.torsional_friction``: mu * r0 [m], the resisting torque a sliding
  friction force exerts at the rod's lever arm r0; it stops a lying rod rolling on the belt.
"""
from .base import ConfigError, P

SECTIONS = {"mujoco": [
    P("mujoco.timestep", 0.0, "s", "MuJoCo time step; 0 = derive: min(numerics.dt, T/20), T = sqrt(L_gb/g) "
      "(belt) or the first bending period (cantilever)", lo=0.0, hi=1.0),
    P("mujoco.max_stretch", 1e-3, "-", "target largest edge strain under the suspended weight, used to derive "
      "the inextensibility constraint stiffness", lo=1e-6, hi=0.1),
    P("mujoco.edge_stiffness", 0.0, "1/s^2", "direct stiffness k of the edge-equality constraints (solref "
      "= -k, -2 sqrt(k)); 0 = derive: g L_susp / (max_stretch dl^2)", lo=0.0, hi=1e14),
    P("mujoco.contact_timeconst", 0.0, "s", "belt contact solref time constant; 0 = derive: 2 * timestep",
      lo=0.0, hi=1.0),
    P("mujoco.friction", 0.0, "-", "sliding friction coefficient of rod-belt contact; 0 = belt.mu",
      lo=0.0, hi=10.0),
    P("mujoco.rolling_friction", 0.0, "m", "rolling friction (condim 6); 0 = derive: friction * rod.radius",
      lo=0.0, hi=1.0),
    P("mujoco.torsional_friction", 0.0, "m", "torsional friction (condim 6); 0 = derive: friction * rod.radius",
      lo=0.0, hi=1.0),
    P("mujoco.solver", "Newton", "-", "MuJoCo constraint solver", choices=("Newton", "CG")),
    P("mujoco.held_constrained", 3, "-", "held vertices above the nozzle tied to the feeder by equality "
      "constraints; the rest of the held rod is moved kinematically (cheaper)", lo=2, hi=1000),
    P("mujoco.perturbation", 1e-4, "m", "lateral (y) offset of the rod's free tip at t = 0, breaking the "
      "x-z mirror symmetry (scaled by a seeded random sign)", lo=0.0, hi=0.1),
    P("mujoco.record_stride", 0, "-", "steps between recorded frames; 0 = derive: about 0.05 s of sim time",
      lo=0, hi=10**9),
]}


def cross_check(scene) -> None:
    """Checks involving several keys (only for scenes that have the mujoco section)."""
    p = scene.params
    if "mujoco.timestep" not in p:
        return
    dt = p["mujoco.timestep"]
    if scene.kind == "belt" and dt > 0:
        release = p["numerics.dl"] / p["deploy.speed"]
        if dt > release:
            raise ConfigError(f"mujoco.timestep: must be <= numerics.dl / deploy.speed = {release:.4g} [s] "
                              f"(at most one vertex released per step), got {dt!r}")

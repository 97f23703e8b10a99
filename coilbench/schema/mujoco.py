"""MuJoCo-backend settings (backends 'mujoco' and 'mujoco-cable'), in SI units.

Every numeric key defaults to 0, which means "derive from the physical parameters"; the rules are
in :func:`coilbench.mujoco.settings.derive_settings` and repeated here in each key's doc:

- ``mujoco.timestep``: min(numerics.dt, T_gb / 20, dl / sqrt(g H)) with the gravito-bending time
  T_gb = sqrt(L_gb/g) (belt) or the first bending period of the rod (cantilever): 20 steps per fastest
  physical time of the scene, for accuracy; and, for belt scenes, the time a string wave under the
  nozzle tension rho A g H crosses one edge (the tension acts explicitly: unresolved, the shortest lateral
  waves grow; coilbench.mujoco.settings.tension_wave_time). During the first T_gb each belt step is split
  into ceil(2 timestep / T_seg) substeps, T_seg = dl^2 sqrt(rho A / EI) (settings.startup_substeps).
- ``mujoco.edge_stiffness``: the direct-stiffness solref (-k, -2 sqrt(k)) of the inextensibility
  (edge-equality) constraints, with k = g L_susp / (max_stretch dl^2): the stiffness at which the weight of
  the suspended rod (length L_susp = H, or the cantilever length) stretches an edge by max_stretch.
- ``mujoco.contact_timeconst``: 2 * timestep (the smallest time constant MuJoCo's solref accepts, i.e. the
  stiffest stable contact), damping ratio 1, solimp (0.99, 0.999, 1e-4), set on both the rod and the belt geom so
  that MuJoCo's mixing of the two (option solmix) keeps them. A lying rod then sinks g tc^2 (1 - d) / d into the
  belt: 3.3 micron (0.002 r0) at dt = 2.9 ms (docs/results/mujoco_heel_convergence.md).
- ``mujoco.perturbation``: run.perturbation, with the DER's field shape (the same seed gives the same
  initial shape in both backends; the earlier 0.1 mm tip tilt was 20 times smaller than the DER's 2 mm and
  delayed the lateral instability, measured with the same script).
- ``mujoco.rolling_friction`` / ``mujoco.torsional_friction``: mu * r0 [m], the resisting torque a sliding
  friction force exerts at the rod's lever arm r0; it stops a lying rod rolling on the belt.
"""
from .base import ConfigError, P

SECTIONS = {"mujoco": [
    P("mujoco.dl", 0.0, "m", "MuJoCo edge length; 0 = numerics.dl. The belt presets set 5 mm (L_gb/6.6) beside the "
      "DER's 10 mm: MuJoCo's rod converges at first order (a hanging cantilever's tip, "
      "docs/results/mujoco_heel_convergence.md). An explicit numerics.dl (--set, a sweep's [set] or grid, Scene.with_overrides) sets mujoco.dl too, "
      "unless mujoco.dl is given with it", lo=0.0, hi=100.0),
    P("mujoco.timestep", 0.0, "s", "MuJoCo time step; 0 = derive: min(numerics.dt, T/20, belt: dl/sqrt(g H)), "
      "T = sqrt(L_gb/g) (belt) or the first bending period (cantilever)", lo=0.0, hi=1.0),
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
    P("mujoco.solver", "auto", "-", "MuJoCo constraint solver; auto = Newton for --backend mujoco, CG for "
      "mujoco-cable (its chain's dense Hessian makes Newton 3x dearer there)", choices=("auto", "Newton", "CG")),
    P("mujoco.cone", "elliptic", "-", "friction cone; elliptic with impratio > 1 limits the creep of soft "
      "static friction", choices=("elliptic", "pyramidal")),
    P("mujoco.impratio", 10.0, "-", "frictional-to-normal constraint impedance ratio: larger = less creep of a "
      "rod stuck on the belt (measured slip over the belt 9e-3 v at 1 with a pyramidal cone, 4e-4 v at 10 "
      "elliptic)", lo=1.0, hi=1e3),
    P("mujoco.held_constrained", 3, "-", "held vertices above the nozzle tied to the feeder by equality "
      "constraints; the rest of the held rod is moved kinematically (cheaper)", lo=2, hi=1000),
    P("mujoco.perturbation", 0.0, "m", "peak of the symmetry-breaking lateral displacement of the hanging rod at "
      "t = 0: the DER's smooth seeded field (3 sine modes in x and y, run.seed), so that both backends start from "
      "the same shape; 0 = derive: run.perturbation (the DER's amplitude)", lo=0.0, hi=0.1),
    P("mujoco.deposited", "remove", "-", "belt scenes: 'remove' = rod lying more than mujoco.keep_behind behind the "
      "contact point leaves the model (it stays in the trace and the outputs, carried at belt.speed from where it "
      "left): the model's size stays bounded and the cost per simulated second flat over a run; 'keep' = the model "
      "holds the whole rod (its cost grows with the rod lying on the belt). Measured in "
      "tools/mujoco_bench.py", choices=("remove", "keep")),
    P("mujoco.keep_behind", 0.0, "m", "belt scenes, mujoco.deposited = 'remove': the length of lying rod kept in "
      "the model behind the contact point, where a clamp moving with the belt holds it; 0 = derive: belt.alpha * "
      "L_gb (the DER's frozen-rod distance). At least L_gb: nearer, the clamp reaches into the rod being laid (at "
      "0.45 L_gb a curved rod's heel moved by 10-25 r0). belt-meander at 60 s against the whole rod (MuJoCo 4.2.0): "
      "amplitude -0.23 %, wavelength -0.09 %, heel twist +0.57 % at 5 L_gb, at 0.55 CPU s per simulated second, flat "
      "to 300 s (docs/results/mujoco_heel_convergence.md)", lo=0.0, hi=100.0),
    P("mujoco.record_stride", 0, "-", "steps between recorded frames; 0 = derive: about 0.05 s of sim time",
      lo=0, hi=10**9),
]}


def cross_check(scene) -> None:
    """Checks involving several keys (only for scenes that have the mujoco section)."""
    p = scene.params
    if "mujoco.timestep" not in p:
        return
    mdl = p.get("mujoco.dl") or 0.0
    if mdl > 0 and scene.kind == "belt":
        lgb = scene.derived()["Lgb_m"]
        lim = min(0.5 * lgb, 0.5 * p["deploy.height"])
        if mdl > lim:
            raise ConfigError(f"mujoco.dl: must be <= min(L_gb, deploy.height)/2 = {lim:.4g} [m] to resolve the heel, "
                              f"got {mdl!r}")
    kb = p.get("mujoco.keep_behind") or 0.0
    if 0 < kb and scene.kind == "belt" and kb < scene.derived()["Lgb_m"]:
        lgb = scene.derived()["Lgb_m"]
        raise ConfigError(f"mujoco.keep_behind: must be 0 (derive) or >= L_gb = {lgb:.4g} [m], got {kb!r}")
    dt = p["mujoco.timestep"]
    if scene.kind == "belt" and dt > 0:
        release = p["numerics.dl"] / p["deploy.speed"]
        if dt > release:
            raise ConfigError(f"mujoco.timestep: must be <= numerics.dl / deploy.speed = {release:.4g} [s] "
                              f"(at most one vertex released per step), got {dt!r}")

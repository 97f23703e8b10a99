"""The MuJoCo backends' edge: a scene resolved once into a frozen :class:`MujocoSettings`.

:func:`derive_settings` is the one place a scene's parameters enter the MuJoCo modules: it applies
``Scene.for_mujoco()`` (MuJoCo's own edge length ``mujoco.dl``) and derives every numerical setting. The modules
below it (:mod:`.build`, :mod:`.belt`, :mod:`.cantilever`, :mod:`.cable`, :mod:`.run`) read only the settings
object. A ``mujoco.*`` key left at 0 is derived by the rule written next to each field; a positive value
overrides it. Units are SI throughout.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from solvers.scales import G_STANDARD

#: Steps per fastest physical time of the scene (gravito-bending time or first bending period).
STEPS_PER_PHYSICAL_TIME = 20


@dataclass(frozen=True, kw_only=True)
class MujocoSettings:
    """A scene as the MuJoCo backends run it (SI units).

    The scene
        kind: 'belt' or 'cantilever'. dl [m]: MuJoCo's edge length (``mujoco.dl``, else ``numerics.dl``).
        radius [m], density [kg/m^3], young [Pa], shear_modulus [Pa] (G = E / (2 (1 + nu))), kappa_n [1/m]:
        the rod. twist: run.twist (false: torsion made nearly free). gravity [m/s^2] (run.gravity, along -z).
        damping [1/s]: run.damping (a viscous force -c m v per vertex). retardation_time [s]: rod.retardation_time
        (the flex elasticity's damping: Kelvin-Voigt). duration [s]: run.duration.
        seed: run.seed. perturbation [m]: peak of the DER's smooth seeded lateral field on the free part at
        t = 0 (``mujoco.perturbation``, else run.perturbation).
        physical_time [s]: the fastest physical time the step resolves (:func:`physical_time`).
    Belt scenes (0 for a cantilever)
        height [m]: nozzle height H. feed_speed [m/s]: v. belt_speed [m/s]: vb at t = 0. lgb [m]: L_gb.
        belt_schedule: the belt-speed history ((time [s], speed [m/s]), ...), :func:`coilbench.schema.core.belt_schedule`
        (belt.speed_after at belt.switch_time, or belt.ramp_*); () = vb throughout.
        der_friction: belt.friction (the DER's contact model, reported beside MuJoCo's Coulomb friction).
        deposited: 'remove' (rod lying more than keep_behind [m] behind the contact point leaves the model) or
        'keep' (the model holds the whole rod); see :mod:`coilbench.mujoco.belt`.
    Cantilever scenes
        length [m]: rod.length. load: cantilever.load. tip_force [N]: cantilever.tip_force (downward).
    Numerics
        timestep [s]: MuJoCo time step.
        edge_stiffness [1/s^2]: k of the edge-equality solref (-k, -edge_damping).
        edge_damping [1/s]: 2 sqrt(k) (critical damping of the constraint's reference dynamics).
        contact_timeconst [s], contact_dampratio [-]: belt-contact solref.
        friction [-], rolling_friction [m], torsional_friction [m]: belt-contact friction (condim 6).
        solver: 'auto' (each backend's own: Newton for 4.x, CG for the cable), 'Newton' or 'CG'.
        cone, impratio: friction cone and impedance ratio (creep of static friction).
        held_constrained: held vertices tied to the feeder by equalities.
        record_stride: steps between recorded frames.
        startup_substeps, startup_time [s]: belt scenes take each step of the first startup_time as
        startup_substeps MuJoCo steps (see :func:`startup_substeps`).
    """
    kind: str
    dl: float
    radius: float
    density: float
    young: float
    shear_modulus: float
    kappa_n: float
    twist: bool
    gravity: float
    damping: float
    retardation_time: float = 0.0
    duration: float
    seed: int
    perturbation: float
    physical_time: float
    height: float = 0.0
    feed_speed: float = 0.0
    belt_speed: float = 0.0
    belt_schedule: tuple = ()
    lgb: float = 0.0
    der_friction: str = ""
    deposited: str = "keep"
    keep_behind: float = 0.0
    length: float = 0.0
    load: str = "gravity"
    tip_force: float = 0.0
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
    record_stride: int
    startup_substeps: int = 1
    startup_time: float = 0.0
    cone: str = "elliptic"
    impratio: float = 10.0

    @property
    def bending_stiffness(self) -> float:
        """EI = E pi r0^4 / 4 [N m^2]."""
        return self.young * math.pi * self.radius ** 4 / 4.0

    def describe(self) -> dict:
        return asdict(self)


def _time_gravity(p) -> float:
    """g [m/s^2] for the time scales: run.gravity, or standard gravity when it is switched off (a scene without
    gravity still has the L_gb of its rod, :meth:`coilbench.scene.Scene.derived`)."""
    return p["run.gravity"] or G_STANDARD


def physical_time(scene) -> float:
    """The fastest physical time [s] the time step must resolve.

    belt / perversion: the gravito-bending time sqrt(L_gb / g) (the heel's pendulum time);
    cantilever: the first bending period 2 pi / omega_1, omega_1 = 3.516 sqrt(EI / (rho A L^4)).
    """
    p = scene.params
    if scene.kind == "cantilever":
        r, E, rho, L = p["rod.radius"], p["rod.young"], p["rod.density"], p["rod.length"]
        EI = E * math.pi * r ** 4 / 4.0
        rhoA = rho * math.pi * r ** 2
        omega1 = 1.875104 ** 2 * math.sqrt(EI / (rhoA * L ** 4))
        return 2.0 * math.pi / omega1
    lgb = scene.derived()["Lgb_m"]
    return math.sqrt(lgb / _time_gravity(p))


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
    return p["numerics.dl"] / math.sqrt(_time_gravity(p) * p["deploy.height"])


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


def check_scene(scene, backend: str) -> None:
    """What ``backend`` ('mujoco' or 'mujoco-cable') refuses before any work, as a ConfigError: scene kinds it
    does not model, keys only the DER implements, a cantilever end moment (and for the cable, any load but the
    rod's weight, and run.damping)."""
    from ..schema import ConfigError
    from ..schema.core import refuse_der_only
    p = scene.params
    if scene.kind not in ("belt", "cantilever"):
        raise ConfigError(f"--backend {backend}: scene kind '{scene.kind}' is not modelled yet (it runs belt, "
                          "cantilever scenes)")
    refuse_der_only(scene, backend)
    if scene.kind == "cantilever":
        if p["cantilever.load"] == "end-moment":
            raise ConfigError(f"cantilever.load: must be 'gravity' or 'tip-force' [-] for --backend {backend} "
                              "(an end moment is not modelled there), got 'end-moment'")
        if p["cantilever.load"] == "tip-force" and p["cantilever.tip_force"] == 0:
            raise ConfigError("cantilever.tip_force: must be nonzero for cantilever.load = 'tip-force' [N], got 0.0")
    if backend != "mujoco-cable":
        return
    if p["run.damping"] > 0:
        raise ConfigError(f"run.damping: must be 0 [1/s] for --backend mujoco-cable (a viscous force on each vertex "
                          f"has no ball-joint equivalent there; use --backend mujoco), got {p['run.damping']!r}")
    if scene.kind == "cantilever" and p["cantilever.load"] != "gravity":
        raise ConfigError("cantilever.load: must be 'gravity' [-] for --backend mujoco-cable, got "
                          f"{p['cantilever.load']!r}")


def derive_settings(scene) -> MujocoSettings:
    """``scene`` resolved for the MuJoCo backends: ``scene.for_mujoco()`` applied, every ``mujoco.*`` key at 0
    derived as documented in the schema (:mod:`coilbench.schema.mujoco`). A backend calls this once per run."""
    scene = scene.for_mujoco()
    p = scene.params
    g = _time_gravity(p)
    dl = p["numerics.dl"]
    t_phys = physical_time(scene)
    dt = p["mujoco.timestep"] or min(p["numerics.dt"], t_phys / STEPS_PER_PHYSICAL_TIME, tension_wave_time(scene))
    k = p["mujoco.edge_stiffness"] or max(g, 1.0) * suspended_length(scene) / (p["mujoco.max_stretch"] * dl ** 2)
    mu = p["mujoco.friction"] or (p["belt.mu"] if scene.kind == "belt" else 0.0)   # (no contact in a cantilever)
    r0 = p["rod.radius"]
    stride = p["mujoco.record_stride"] or max(1, int(round(0.05 / dt)))
    n_sub, t_sub = startup_substeps(scene, dt)
    kind = {}
    if scene.kind == "belt":
        lgb = scene.derived()["Lgb_m"]
        from ..schema.core import belt_schedule
        kind = dict(height=p["deploy.height"], feed_speed=p["deploy.speed"], belt_speed=p["belt.speed"],
                    belt_schedule=belt_schedule(p), lgb=lgb,
                    der_friction=p["belt.friction"], deposited=p["mujoco.deposited"],
                    keep_behind=p["mujoco.keep_behind"] or p["belt.alpha"] * lgb)
    elif scene.kind == "cantilever":
        kind = dict(length=p["rod.length"], load=p["cantilever.load"], tip_force=p["cantilever.tip_force"])
    return MujocoSettings(
        kind=scene.kind, dl=float(dl), radius=float(r0), density=float(p["rod.density"]),
        young=float(p["rod.young"]), shear_modulus=float(p["rod.young"] / (2.0 * (1.0 + p["rod.poisson"]))),
        kappa_n=float(p["rod.kappa_n"]), twist=bool(p["run.twist"]), gravity=float(p["run.gravity"]),
        damping=float(p["run.damping"]), retardation_time=float(p["rod.retardation_time"]),
        duration=float(p["run.duration"]), seed=int(p["run.seed"]),
        perturbation=float(p["mujoco.perturbation"] or p["run.perturbation"]), physical_time=float(t_phys),
        **kind,
        timestep=float(dt), edge_stiffness=float(k), edge_damping=2.0 * math.sqrt(k),
        contact_timeconst=float(p["mujoco.contact_timeconst"] or 2.0 * dt), contact_dampratio=1.0,
        friction=float(mu), rolling_friction=float(p["mujoco.rolling_friction"] or mu * r0),
        torsional_friction=float(p["mujoco.torsional_friction"] or mu * r0),
        solver=p["mujoco.solver"], held_constrained=int(p["mujoco.held_constrained"]), record_stride=int(stride),
        startup_substeps=n_sub, startup_time=float(t_sub), cone=p["mujoco.cone"], impratio=float(p["mujoco.impratio"]))

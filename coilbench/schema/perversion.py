"""Perversion scene keys (scene kind 'perversion': sections perversion, rod, run, numerics, mujoco), SI units.

The perversion backend (solvers.perversion; thesis ch. 3) uses from ``[rod]``:
``rod.kappa_n`` as the intrinsic curvature kappa_hat [1/m] (must be > 0), ``rod.radius`` (bending stiffness
E I1 = E pi r^4/4 and the diameter D = 2 r of the self-contact limits), ``rod.young`` and ``rod.poisson``
(Gamma = 1/(1 + nu) unless ``perversion.Gamma`` is set). ``rod.density``, ``rod.length``, ``run.*``,
``numerics.*`` and ``mujoco.*`` are not used by the static solver (they are there for DER / MuJoCo runs of the
same scene kind).

Tensions are axial forces [N]; T_c = kappa_hat^2 E I1 / Gamma is the critical tension above which the rod
stays straight, and the continuation range is given as fractions of T_c.
"""
from .base import ConfigError, P

SECTIONS = {"perversion": [
    P("perversion.A", 1.0, "-", "bending-stiffness ratio A = I2/I1 (1 for a circular section)",
      lo=0.0, lo_open=True, hi=1000.0),
    P("perversion.Gamma", None, "-", "twist-to-bending stiffness ratio Gamma = mu J/(E I1); unset = "
      "1/(1 + rod.poisson) (circular section)", type=float, nullable=True, lo=0.0, lo_open=True, hi=1.0),
    P("perversion.tension", None, "N", "axial tension of the single orbit reported in the metrics and as "
      "positions; unset = perversion.tension_fraction * T_c; must lie in (0, T_c)", type=float, nullable=True,
      lo=0.0, lo_open=True, hi=1e12),
    P("perversion.tension_fraction", 0.6, "-", "T/T_c of the reported orbit when perversion.tension is unset",
      lo=0.0, lo_open=True, hi=1.0, hi_open=True),
    P("perversion.T_start_fraction", 0.999, "-", "continuation: first tension, as a fraction of T_c (near T_c)",
      lo=0.0, lo_open=True, hi=1.0, hi_open=True),
    P("perversion.T_stop_fraction", 0.05, "-", "continuation: last tension as a fraction of T_c; raised to the "
      "self-contact limit when perversion.contact_limit is true", lo=0.0, lo_open=True, hi=1.0, hi_open=True),
    P("perversion.n_orbits", 50, "-", "number of orbits of the family", lo=2, hi=10000),
    P("perversion.contact_limit", True, "-", "stop the family at the self-contact limit of a rod of diameter "
      "2 rod.radius (asymptotic helices touching, or local curvature 2/D on the orbit)"),
    P("perversion.method", "bvp", "-", "method of the reported orbit: 'bvp' (solve_bvp on a half line) or "
      "'shooting' (from the unstable manifold; fails close to T_c)", choices=("bvp", "shooting")),
    P("perversion.S_factor", 24.0, "-", "half length of the BVP domain, S = S_factor / rho_slow (rho_slow the "
      "slowest decay rate of the tails)", lo=6.0, hi=200.0),
    P("perversion.tol", 1e-8, "-", "solve_bvp collocation tolerance", lo=1e-12, hi=1e-3),
    P("perversion.max_nodes", 200000, "-", "solve_bvp mesh-node cap", lo=100, hi=10_000_000),
    P("perversion.n_nodes", 801, "-", "number of centreline points of the reported orbit (positions)",
      lo=3, hi=1_000_000),
]}


def gamma_of(scene) -> float:
    """Gamma of a perversion scene: perversion.Gamma, or 1/(1 + rod.poisson)."""
    g = scene.params["perversion.Gamma"]
    return g if g is not None else 1.0 / (1.0 + scene.params["rod.poisson"])


def bending_stiffness(scene) -> float:
    """E I1 = E pi r^4 / 4 [N m^2]."""
    import math
    p = scene.params
    return p["rod.young"] * math.pi * p["rod.radius"] ** 4 / 4.0


def critical_tension(scene) -> float:
    """T_c = kappa_hat^2 E I1 / Gamma [N]."""
    return scene.params["rod.kappa_n"] ** 2 * bending_stiffness(scene) / gamma_of(scene)


def cross_check(scene) -> None:
    if scene.kind != "perversion":
        return
    p = scene.params
    if p["rod.kappa_n"] <= 0.0:
        raise ConfigError(f"rod.kappa_n: must be > 0 [1/m] for a perversion scene (it is the intrinsic curvature "
                          f"kappa_hat), got {p['rod.kappa_n']!r}")
    if p["perversion.Gamma"] is None and p["rod.poisson"] < 0.0:
        raise ConfigError(f"rod.poisson: must be in [0, 0.5] [-] when perversion.Gamma is unset (Gamma = "
                          f"1/(1 + nu) must be in (0, 1]), got {p['rod.poisson']!r}")
    if p["perversion.T_stop_fraction"] >= p["perversion.T_start_fraction"]:
        raise ConfigError(f"perversion.T_stop_fraction: must be < perversion.T_start_fraction = "
                          f"{p['perversion.T_start_fraction']:g} [-] (the family runs down from near T_c), got "
                          f"{p['perversion.T_stop_fraction']!r}")
    Tc = critical_tension(scene)
    T = p["perversion.tension"]
    if T is not None and not (0.0 < T < Tc):
        raise ConfigError(f"perversion.tension: must be in (0, T_c) = (0, {Tc:.6g}) [N] (T_c = kappa_hat^2 E I1/"
                          f"Gamma; above it the rod stays straight), got {T!r}")
    frac = (T / Tc) if T is not None else p["perversion.tension_fraction"]
    if p["perversion.contact_limit"]:
        from solvers.perversion import RodParams, contact_limit
        rp = RodParams(kappa_hat=1.0, A=p["perversion.A"], Gamma=gamma_of(scene))
        lim = contact_limit(rp, 2.0 * p["rod.radius"] * p["rod.kappa_n"])
        fmin = lim.T_min / rp.T_c
        key = "perversion.tension" if T is not None else "perversion.tension_fraction"
        val = T if T is not None else frac
        if frac <= fmin:
            raise ConfigError(f"{key}: must be above the self-contact limit T_min = {fmin:.6g} T_c = "
                              f"{fmin * Tc:.6g} N for a rod of diameter {2 * p['rod.radius']:g} m (the asymptotic "
                              f"helices would overlap; set perversion.contact_limit = false to ignore it), got {val!r}")
        if fmin >= p["perversion.T_start_fraction"]:
            raise ConfigError(f"perversion.T_start_fraction: must be above the self-contact limit {fmin:.6g} [-] "
                              f"of this rod, got {p['perversion.T_start_fraction']!r}")
    _check_mesh(scene, frac)


def _check_mesh(scene, frac: float) -> None:
    """Refuse, before any work, a run whose lowest tension needs a BVP mesh above perversion.max_nodes.

    Away from T_c the orbit is a coil of S |Im lambda| / (2 pi) turns on the half line S = S_factor/rho_slow, and
    rho_slow -> 0 as T -> 0 (about 2900 turns at 1e-3 T_c for Gamma = 0.75, A = 1); solve_bvp needs about
    solvers.perversion.orbit.NODES_PER_TURN nodes per turn at tol = 1e-8."""
    from solvers.perversion import BVPOptions, RodParams, helix_from_tension, mesh_estimate
    p = scene.params
    rp = RodParams(kappa_hat=1.0, A=p["perversion.A"], Gamma=gamma_of(scene))
    opt = BVPOptions(S_factor=p["perversion.S_factor"], tol=p["perversion.tol"], max_nodes=int(p["perversion.max_nodes"]))
    stop = p["perversion.T_stop_fraction"]
    if p["perversion.contact_limit"]:   # the family stops at the self-contact limit when that is higher
        from solvers.perversion import contact_limit
        stop = max(stop, contact_limit(rp, 2.0 * p["rod.radius"] * p["rod.kappa_n"]).T_min / rp.T_c)
    low = min(frac, stop)
    need = mesh_estimate(helix_from_tension(low * rp.T_c, rp), opt)
    if need > opt.max_nodes:
        key = "perversion.tension_fraction" if frac <= stop else "perversion.T_stop_fraction"
        raise ConfigError(f"perversion.max_nodes: must be at least the about {need:.0f} BVP mesh nodes that the orbit at "
                          f"T = {low:.4g} T_c ({key}) needs (its half line holds a coil of many turns, S = "
                          f"perversion.S_factor/rho_slow); raise perversion.max_nodes, lower perversion.S_factor or raise "
                          f"{key} [-], got {opt.max_nodes}")

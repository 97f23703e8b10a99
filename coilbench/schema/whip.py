"""Whip scene keys (scene kind 'whip', sections 'whip' and 'run'), in SI units.

The whip model (solvers.whip; thesis ch. 4) is planar, inextensible and unshearable, with no gravity
and no air drag: ``run.gravity``, ``run.twist`` and ``run.seed`` are not used by a whip scene, and
``run.damping`` must stay 0. ``run.duration`` is the simulated time [s].

Leather defaults are assumptions (the thesis gives c0 = 220 m/s in leather but not E or rho): density
1000 kg/m^3 and E = rho c0^2 = 4.84e7 Pa. Scaled units: lengths R0/2, time (R0/2)/c0, forces
E pi R0^2 (see solvers.whip.units).
"""
from .base import ConfigError, P

SECTIONS = {"whip": [
    P("whip.case", "III", "-", "boundary case (thesis Table 4.1): 'I' quasi-periodic; 'II' handle pulled "
      "with constant tension, angle clamped; 'III' handle clamped; 'IV' handle pinned, free to swivel "
      "(II-IV: free tip)", choices=("I", "II", "III", "IV")),
    P("whip.length", 2.0, "m", "whip length", lo=0.0, lo_open=True, hi=100.0),
    P("whip.radius", 0.01, "m", "handle (reference) radius R0", lo=0.0, lo_open=True, hi=1.0),
    P("whip.young", 4.84e7, "Pa", "Young's modulus E (leather: assumption, c0 = 220 m/s)", lo=0.0,
      lo_open=True, hi=1e13),
    P("whip.density", 1000.0, "kg/m^3", "density rho (leather: assumption)", lo=0.0, lo_open=True, hi=1e5),
    P("whip.taper", 0.0, "-", "A in the area ratio delta(s) = 1 - A s/L (4.79); A = 0.95 gives a tip area "
      "1/20 of the handle's; A < 1 keeps the tip area positive", lo=0.0, hi=1.0, hi_open=True),
    P("whip.loop_speed", 0.5, "c0", "initial loop speed c_i as a fraction of the bar sound speed "
      "c0 = sqrt(E/rho) (exact travelling loop 4.24-4.26; subsonic)", lo=0.0, hi=1.0, hi_open=True),
    P("whip.loop_gamma", 0.2, "m", "loop half-height gamma (the loop is 2 gamma high; thesis L/10)",
      lo=0.0, lo_open=True, hi=100.0),
    P("whip.loop_center", 1.0, "m", "arclength of the loop top from the handle at t = 0 (<= whip.length)",
      lo=0.0, hi=100.0),
    P("whip.handle_tension", 0.0, "N", "constant handle tension (case 'II' only; must be 0 otherwise)",
      lo=-1e9, hi=1e9),
    P("whip.n_segments", 800, "-", "number of segments N", lo=4, hi=100000),
    P("whip.courant", 0.5, "-", "nu = tau/h (time step over segment length, scaled); below the CFL "
      "limit 1/sqrt(2)", lo=0.0, lo_open=True, hi=0.7071067811865476, hi_open=True),
    P("whip.newton_tol", 1e-12, "rad", "Newton tolerance on the angle update of one step", lo=1e-15, hi=1e-3),
    P("whip.sound_speed_air", 330.0, "m/s", "speed of sound in air, for the shock fronts of the tip path",
      lo=0.0, lo_open=True, hi=1e4),
    P("whip.n_shock_times", 4, "-", "number of times at which the figure draws the rod and shock fronts",
      lo=1, hi=20),
]}


def cross_check(scene) -> None:
    if scene.kind != "whip":
        return
    p = scene.params
    if p["whip.loop_center"] > p["whip.length"]:
        raise ConfigError(f"whip.loop_center: must be <= whip.length = {p['whip.length']:g} [m] (the loop top "
                          f"must lie on the whip), got {p['whip.loop_center']!r}")
    if p["whip.case"] != "II" and p["whip.handle_tension"] != 0.0:
        raise ConfigError(f"whip.handle_tension: must be 0 [N] unless whip.case = 'II' (case "
                          f"{p['whip.case']} has no prescribed handle tension), got {p['whip.handle_tension']!r}")
    if p["run.damping"] != 0.0:
        raise ConfigError(f"run.damping: must be 0 [1/s] for a whip scene (the whip model has no damping), "
                          f"got {p['run.damping']!r}")
    if p["whip.loop_gamma"] >= 0.5 * p["whip.length"]:
        raise ConfigError(f"whip.loop_gamma: must be < whip.length/2 = {0.5 * p['whip.length']:g} [m] (the loop "
                          f"must fit on the whip), got {p['whip.loop_gamma']!r}")
    h = p["whip.length"] / p["whip.n_segments"]
    if p["whip.loop_gamma"] < 2.0 * h:
        raise ConfigError(f"whip.n_segments: must be >= whip.length/(loop_gamma/2) = "
                          f"{p['whip.length'] / (0.5 * p['whip.loop_gamma']):.0f} [-] to resolve the loop, "
                          f"got {p['whip.n_segments']!r}")

"""Canonical keys shared by the rod scenes (cantilever, belt), in SI units.

Rod defaults are the coiling study's first rod: r0 = 1.6 mm, rho = 1180 kg/m^3,
E = 1.3 MPa, nu = 0.5, which gives L_gb = 3.30 cm.
"""
from .base import P

ROD = [
    P("rod.radius", 1.6e-3, "m", "rod radius r0", lo=0.0, lo_open=True, hi=0.1),
    P("rod.density", 1180.0, "kg/m^3", "rod density rho", lo=0.0, lo_open=True, hi=1e5),
    P("rod.young", 1.3e6, "Pa", "Young's modulus E", lo=0.0, lo_open=True, hi=1e12),
    P("rod.poisson", 0.5, "-", "Poisson ratio nu (G = E/(2(1+nu)))", lo=-1.0, lo_open=True, hi=0.5),
    P("rod.kappa_n", 0.0, "1/m", "natural (rest) curvature kappa_n, along the material director m1", lo=0.0, hi=1e4),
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
]

RUN = [
    P("run.duration", 10.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5),
    P("run.seed", 0, "-", "seed of the symmetry-breaking perturbation", lo=0, hi=2**31 - 1),
    P("run.gravity", 9.81, "m/s^2", "gravitational acceleration (along -z)", lo=0.0, hi=1e3),
    P("run.twist", True, "-", "model twist; false removes the twist DOFs from the solve"),
    P("run.damping", 0.0, "1/s", "viscous damping rate c (force -c*m*v per node)", lo=0.0, hi=1e6),
    P("run.max_self_weight_strain", 0.10, "-", "belt scenes: largest allowed self-weight strain rho g H / E "
      "(solvers.scales.self_weight_strain; 0.4 % for the presets' rod, 2.8 % for the paper's L_gb = 1.8 cm rod at "
      "H_bar = 28, 3.6 % at H_bar = 121). A scene above it is refused before any work: the rods' stretching law "
      "is linear (small strain), which does not model a rubber rod stretched by more than about 10 %", lo=0.0,
      lo_open=True, hi=0.5),
    P("run.perturbation", 2e-3, "m", "belt scenes, DER: amplitude of the seeded (run.seed) random lateral "
      "displacement of the initial rod (a smooth sum of 3 sine modes, peak value) that breaks the symmetry", lo=0.0, hi=0.1),
]

NUMERICS = [
    P("numerics.dl", 1.0e-3, "m", "segment length", lo=0.0, lo_open=True, hi=1.0),
    P("numerics.dt", 1.0e-3, "s", "time step", lo=0.0, lo_open=True, hi=10.0),
    P("numerics.newton_tol", 1e-8, "-", "Newton tolerance on the force residual, relative to the rod weight",
      lo=0.0, lo_open=True, hi=1.0),
    P("numerics.newton_max_iter", 25, "-", "Newton iterations before the step is cut", lo=1, hi=1000),
]

CANTILEVER = [
    P("cantilever.load", "gravity", "-", "cantilever loading: own weight ('gravity'), a vertical tip force "
      "('tip-force') or an end moment ('end-moment')", choices=("gravity", "tip-force", "end-moment")),
    P("cantilever.tip_force", 0.0, "N", "tip force (downward) for load = 'tip-force'", lo=-1e6, hi=1e6),
    P("cantilever.end_moment", 0.0, "N m", "end moment for load = 'end-moment'", lo=-1e6, hi=1e6),
]

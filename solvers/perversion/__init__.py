"""Perversions of a naturally curved Kirchhoff rod: heteroclinic orbits of the static system, with continuation
in the axial tension (McMillen & Goriely; seed 000, chapter 3; ../shared/EQUATIONS.md part A).

Scaled units throughout (the statics are scale invariant): choose a length unit L; curvatures are in [1/L],
forces in [E I1 / L^2], moments in [E I1 / L]. ``springs`` works in physical units (EI1 given).

Modules:
    system        the 6-D system X = (F1, F2, F3, kappa1, kappa2, kappa3), Jacobian, first integrals, reversors
    helix         asymptotic helices (ellipse, quartic, T_c), linearisation and eigen-structure
    orbit         the perversion by solve_bvp on a half line, and by shooting
    continuation  the family of orbits in T, down to the self-contact limit
    frame         centreline and director frame
    springs       spring laws of a perversion and of a helical rod
    contact       self-contact curve, local bound, optimal helix, tension limits
    normal_form   the centre-manifold normal form near T_c
"""
from .system import (R1, R2, PerversionInputError, RodParams, first_integrals, generic_rhs, jacobian,  # noqa: F401
                     reflect_R1, rhs)
from .helix import (Helix, Linearisation, helix_from_kappa, helix_from_tension, kappa_from_tension,  # noqa: F401
                    linearise, normal_form_rate, slowest_rate, straight_rod_eigenvalues, straight_rod_state,
                    tau_from_kappa, tension_from_kappa)
from .orbit import (BVPOptions, OrbitStatus, PerversionOrbit, ShootingOptions, mesh_estimate,  # noqa: F401
                    oscillatory, shoot_orbit, solve_bvp_orbit)
from .continuation import ContinuationOptions, Family, FamilyStatus, continue_family, continue_to  # noqa: F401
from .frame import Centreline, reconstruct_centreline  # noqa: F401
from .contact import (ContactLimit, OptimalHelix, contact_curve, contact_limit, critical_diameter,  # noqa: F401
                      helix_allowed, optimal_helix, upper_branch_tau)
from . import frame, normal_form, springs  # noqa: F401

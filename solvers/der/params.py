"""Frozen, keyword-only parameter dataclasses of the DER solver (SI units)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import DERParameterError, check_number


@dataclass(frozen=True, kw_only=True)
class RodMaterial:
    """Material and cross-section of a uniform circular rod.

    radius [m] r0 > 0; density [kg/m^3] rho > 0; young [Pa] E > 0; poisson [-] nu in (-1, 0.5];
    kappa_n [1/m] natural curvature (rest curvature along the material director m1), >= 0.
    Derived: area pi r0^2 [m^2], EA [N], EI = E pi r0^4/4 [N m^2], GJ = E/(2(1+nu)) pi r0^4/2 [N m^2].
    """
    radius: float
    density: float
    young: float
    poisson: float = 0.5
    kappa_n: float = 0.0

    def __post_init__(self):
        check_number("radius", self.radius, "m", lo=0.0, lo_open=True, hi=1.0)
        check_number("density", self.density, "kg/m^3", lo=0.0, lo_open=True, hi=1e6)
        check_number("young", self.young, "Pa", lo=0.0, lo_open=True, hi=1e13)
        check_number("poisson", self.poisson, "-", lo=-1.0, lo_open=True, hi=0.5)
        check_number("kappa_n", self.kappa_n, "1/m", lo=0.0, hi=1e6)

    @property
    def area(self) -> float:
        return math.pi * self.radius ** 2

    @property
    def EA(self) -> float:
        return self.young * self.area

    @property
    def EI(self) -> float:
        return self.young * math.pi * self.radius ** 4 / 4.0

    @property
    def GJ(self) -> float:
        return self.young / (2.0 * (1.0 + self.poisson)) * math.pi * self.radius ** 4 / 2.0

    @property
    def rotational_inertia_per_length(self) -> float:
        """rho * J, polar moment of inertia per unit length [kg m]."""
        return self.density * math.pi * self.radius ** 4 / 2.0


@dataclass(frozen=True, kw_only=True)
class Environment:
    """gravity [m/s^2] along -z, >= 0; damping [1/s] viscous rate c (force -c m v on every DOF), >= 0."""
    gravity: float = 9.81
    damping: float = 0.0

    def __post_init__(self):
        check_number("gravity", self.gravity, "m/s^2", lo=0.0, hi=1e4)
        check_number("damping", self.damping, "1/s", lo=0.0, hi=1e9)


@dataclass(frozen=True, kw_only=True)
class NewtonSettings:
    """force_tol [N]: converged when the largest residual force (torques divided by the edge length) is below it.
    max_iter [-]: Newton iterations per attempt; max_cuts [-]: times a step may be halved before giving up.
    twist [-]: False removes the twist DOFs from the solve and drops the twist energy."""
    force_tol: float
    max_iter: int = 25
    max_cuts: int = 6
    twist: bool = True

    def __post_init__(self):
        check_number("force_tol", self.force_tol, "N", lo=0.0, lo_open=True)
        if not isinstance(self.max_iter, int) or isinstance(self.max_iter, bool) or self.max_iter < 1:
            raise DERParameterError(f"max_iter: must be an integer in [1, inf) [-], got {self.max_iter!r}")
        if not isinstance(self.max_cuts, int) or isinstance(self.max_cuts, bool) or self.max_cuts < 0:
            raise DERParameterError(f"max_cuts: must be an integer in [0, inf) [-], got {self.max_cuts!r}")

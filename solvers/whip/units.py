"""Scaled units of the whip model and converters to and from SI (thesis 2.33-2.38).

The scaling (checked term by term in ../shared/EQUATIONS.md B.1):

* lengths (arclength s, positions x, y) in units of ``R0/2``,
* time in units of ``(R0/2)/c0`` with the bar sound speed ``c0 = sqrt(E/rho)``,
* forces in units of ``E*pi*R0**2``.

So a scaled speed of 1 is ``c0``, the reference radius is 2 in scaled units, a scaled energy is
``E*pi*R0**2 * R0/2`` [J], and a scaled angular momentum is ``rho*pi*R0**2 * (R0/2)**2 * c0`` [kg m^2/s].

Leather defaults (**assumptions**; the thesis does not give E or rho legibly):

* ``density = 1000 kg/m^3`` (tanned leather is about 860-1020 kg/m^3);
* ``young = 4.84e7 Pa``, chosen so that ``c0 = sqrt(E/rho) = 220 m/s``, the thesis's value for the
  speed of sound in leather.

With these, a 2 m whip of radius 1 cm has scaled length 400, the time unit is 2.27e-5 s
(0.02 s = 880 units) and the force unit is 15.2 kN (so 80 kN is 5.26 scaled).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import check_number

LEATHER_DENSITY = 1000.0      # kg/m^3, assumption (see module doc)
LEATHER_YOUNG = 4.84e7        # Pa, assumption: c0 = 220 m/s with LEATHER_DENSITY


@dataclass(frozen=True, kw_only=True)
class PhysicalUnits:
    """The unit system of one whip.

    radius: reference (handle) radius R0 [m]; young: Young's modulus E [Pa]; density: rho [kg/m^3].
    """
    radius: float = 0.01
    young: float = LEATHER_YOUNG
    density: float = LEATHER_DENSITY

    def __post_init__(self):
        check_number("radius", self.radius, "m", lo=0.0, lo_open=True, hi=1.0)
        check_number("young", self.young, "Pa", lo=0.0, lo_open=True, hi=1e13)
        check_number("density", self.density, "kg/m^3", lo=0.0, lo_open=True, hi=1e5)

    # --- the units -------------------------------------------------------------------------
    @property
    def length_m(self) -> float:
        """One scaled length, R0/2 [m]."""
        return 0.5 * self.radius

    @property
    def sound_speed_m_s(self) -> float:
        """c0 = sqrt(E/rho) [m/s], one scaled speed."""
        return math.sqrt(self.young / self.density)

    @property
    def time_s(self) -> float:
        """One scaled time, (R0/2)/c0 [s]."""
        return self.length_m / self.sound_speed_m_s

    @property
    def force_n(self) -> float:
        """One scaled force, E*pi*R0^2 [N]."""
        return self.young * math.pi * self.radius ** 2

    @property
    def energy_j(self) -> float:
        """One scaled energy, E*pi*R0^2 * R0/2 [J]."""
        return self.force_n * self.length_m

    @property
    def angular_momentum_si(self) -> float:
        """One scaled angular momentum [kg m^2/s] = force * length * time."""
        return self.force_n * self.length_m * self.time_s

    @property
    def momentum_si(self) -> float:
        """One scaled linear momentum [kg m/s] = force * time."""
        return self.force_n * self.time_s

    # --- converters (scalars or numpy arrays) ----------------------------------------------
    def to_scaled_length(self, metres):
        return metres / self.length_m

    def to_metres(self, scaled):
        return scaled * self.length_m

    def to_scaled_time(self, seconds):
        return seconds / self.time_s

    def to_seconds(self, scaled):
        return scaled * self.time_s

    def to_scaled_speed(self, m_s):
        return m_s / self.sound_speed_m_s

    def to_m_s(self, scaled):
        return scaled * self.sound_speed_m_s

    def to_scaled_force(self, newtons):
        return newtons / self.force_n

    def to_newtons(self, scaled):
        return scaled * self.force_n

    def to_joules(self, scaled):
        return scaled * self.energy_j

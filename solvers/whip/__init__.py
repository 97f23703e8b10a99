"""solvers.whip: the planar, inextensible, tapered rod (thesis ch. 2.4, ch. 4, app. B).

Modules: :mod:`.units` (scaled units and SI converters), :mod:`.loop` (the exact travelling loop and
the tapering laws 4.28-4.56), :mod:`.scheme` (the energy-conserving scheme and its derivation),
:mod:`.simulate` (the public time loop with diagnostics), :mod:`.shock` (shock envelope of the tip
path, 4.80-4.91). numpy/scipy only; no I/O.
"""
from .errors import WhipInputError
from .loop import (clamp_offset, exact_loop, loop_energy, loop_energy_from_tension, loop_tension, periodic_loop,
                   seam_speed_max, speed_fixed_height, stopping_delta)
from .simulate import AngleProfile, Numerics, Rod, Status, TravellingLoop, WhipRun, loop_top, simulate
from .units import LEATHER_DENSITY, LEATHER_YOUNG, PhysicalUnits

__all__ = ["WhipInputError", "clamp_offset", "exact_loop", "loop_energy", "loop_energy_from_tension",
           "loop_tension", "periodic_loop", "seam_speed_max", "speed_fixed_height", "stopping_delta",
           "AngleProfile", "Numerics", "Rod", "Status", "TravellingLoop", "WhipRun", "loop_top", "simulate",
           "PhysicalUnits", "LEATHER_DENSITY", "LEATHER_YOUNG"]

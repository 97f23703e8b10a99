"""Dimensionless groups of the coiling study, computed in one place.

Every other module (solvers, coilbench backends, metrics, sweeps, figures)
must take these groups from here rather than re-deriving them.

Symbols (SI units):
    r0    rod radius [m]
    E     Young's modulus [Pa]
    rho   density [kg/m^3]
    g     gravitational acceleration [m/s^2]
    H     nozzle height above the belt [m]
    v     injection speed [m/s]
    vb    belt speed [m/s]
    kappa_n natural curvature [1/m]

Jawed et al. (PNAS 2014):
    L_gb      = (r0^2 E / (8 rho g))^(1/3)       gravito-bending length [m]
    H_bar     = H / L_gb                          rescaled height [-]
    epsilon   = (v - vb) / v                      speed mismatch [-]
    kappa_n_bar = kappa_n * L_gb                  rescaled natural curvature [-]

Also, not a group of the paper but a limit of its regime:
    self_weight_strain = rho g H / E              axial strain of a rod of length H hanging under its own
                                                  weight [-]; the paper's rods are nearly inextensible
                                                  (0.4 % for the presets' rod at H = 50 cm)
"""
from __future__ import annotations

import math

G_STANDARD = 9.81  # m/s^2, the value used throughout coilbench


def gravito_bending_length(radius: float, young: float, density: float, g: float = G_STANDARD) -> float:
    """L_gb = (r0^2 E / (8 rho g))^(1/3) [m]."""
    return (radius * radius * young / (8.0 * density * g)) ** (1.0 / 3.0)


def speed_mismatch(speed: float, belt_speed: float) -> float:
    """epsilon = (v - vb)/v [-]; v > 0 is required (checked by the caller)."""
    return (speed - belt_speed) / speed


def rescaled_height(height: float, lgb: float) -> float:
    """H_bar = H / L_gb [-]."""
    return height / lgb


def rescaled_curvature(kappa_n: float, lgb: float) -> float:
    """kappa_n_bar = kappa_n * L_gb [-]."""
    return kappa_n * lgb


def self_weight_strain(density: float, young: float, height: float, g: float = G_STANDARD) -> float:
    """rho g H / E [-]: the strain at the top of a rod of length H hanging under its own weight."""
    return density * g * height / young


def derived_groups(*, radius: float, young: float, density: float, height: float | None = None,
                   speed: float | None = None, belt_speed: float | None = None,
                   kappa_n: float = 0.0, g: float = G_STANDARD) -> dict:
    """All dimensionless groups as a dict with the keys used in summary.json.

    Keys: Lgb_m [m], H_bar, epsilon, kappa_n_bar, self_weight_strain (None where an input is missing).
    """
    lgb = gravito_bending_length(radius, young, density, g)
    out = {"Lgb_m": lgb, "H_bar": None, "epsilon": None, "kappa_n_bar": rescaled_curvature(kappa_n, lgb),
           "self_weight_strain": None}
    if height is not None:
        out["H_bar"] = rescaled_height(height, lgb)
        out["self_weight_strain"] = self_weight_strain(density, young, height, g)
    if speed is not None and belt_speed is not None and speed > 0:
        out["epsilon"] = speed_mismatch(speed, belt_speed)
    return out


def young_for_lgb(lgb: float, radius: float, density: float, g: float = G_STANDARD) -> float:
    """Inverse of gravito_bending_length for E [Pa]: E = 8 rho g L_gb^3 / r0^2."""
    return 8.0 * density * g * lgb ** 3 / (radius * radius)


def belt_speed_for_epsilon(epsilon: float, speed: float) -> float:
    """vb = v (1 - epsilon) [m/s]."""
    return speed * (1.0 - epsilon)


def bending_stiffness(radius: float, young: float) -> float:
    """EI = E pi r0^4 / 4 [N m^2]."""
    return young * math.pi * radius ** 4 / 4.0


def twisting_stiffness(radius: float, young: float, poisson: float) -> float:
    """GJ = E/(2(1+nu)) * pi r0^4 / 2 [N m^2]."""
    return young / (2.0 * (1.0 + poisson)) * math.pi * radius ** 4 / 2.0


# Inverses used by sweeps over dimensionless axes (coilbench.sweep): each solves one group for one
# physical parameter with the others held fixed.

def density_for_lgb(lgb: float, radius: float, young: float, g: float = G_STANDARD) -> float:
    """Inverse of gravito_bending_length for rho [kg/m^3]: rho = r0^2 E / (8 g L_gb^3)."""
    return radius * radius * young / (8.0 * g * lgb ** 3)


def radius_for_lgb(lgb: float, young: float, density: float, g: float = G_STANDARD) -> float:
    """Inverse of gravito_bending_length for r0 [m]: r0 = sqrt(8 rho g L_gb^3 / E)."""
    return math.sqrt(8.0 * density * g * lgb ** 3 / young)


def height_for_h_bar(h_bar: float, lgb: float) -> float:
    """Inverse of rescaled_height: H = H_bar L_gb [m]."""
    return h_bar * lgb


def kappa_n_for_bar(kappa_n_bar: float, lgb: float) -> float:
    """Inverse of rescaled_curvature: kappa_n = kappa_n_bar / L_gb [1/m]."""
    return kappa_n_bar / lgb

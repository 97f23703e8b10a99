"""Modelling shortcuts for the DER: a quasi-static step and a planar mode.

Quasi-static step (:func:`static_step`): the inertial term of implicit Euler is dropped and each step solves
static equilibrium ``grad E(q) = f_ext`` with the step's prescribed constraint values (injector, belt,
stuck nodes), by Newton with the static solver's globalisation (energy/Armijo line search, displacement cap
dl/2 per node and 0.5 rad per angle). Valid when inertia is negligible: the coiling study's Froude numbers
v^2/(g L_gb) are 1e-4..1e-2. The velocity committed is (q - q_n)/dt, so the belt's stick test (speed relative
to the belt) still works.

Regularisation (stated): ``inertia`` = eta adds eta M (q - q_n)/dt^2 to the residual (a mass-proportional
proximal term, no velocity memory) and eta M/dt^2 to the diagonal of the Hessian, which keeps Newton
well-posed where the static problem is singular (the initial vertical rod is a column at buckling). The bias
it adds is a force eta M |q - q_n|/dt^2 ~ eta m v/dt per node, i.e. a fraction eta v/(g dt) of the weight.

Planar mode (:func:`planar_constraints`): the y DOFs of all nodes are fixed where they are and all angles
are held (twist off). Exact only for motions in the x-z plane (cantilever; belt with eps = 0 and no lateral
perturbation): :func:`check_planar_belt` refuses the rest.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from . import _kernels as K
from . import stepper as S
from .errors import DERParameterError
from .stepper import Constraints, Loads, StepReport


def check_planar_belt(belt_speed: float, speed: float, perturbation: float) -> None:
    """DERParameterError unless a belt run stays in the x-z plane: eps = (v - vb)/v must be 0 (a meander
    or a coil leaves the plane) and the lateral perturbation of the initial rod must be 0."""
    eps = (speed - belt_speed) / speed
    if eps != 0.0:
        raise DERParameterError(f"planar: needs eps = (v - vb)/v = 0 (belt_speed = speed = {speed!r} m/s; a belt "
                                f"scene with eps > 0 meanders or coils out of the x-z plane) [-], got eps = {eps:.6g}")
    if perturbation != 0.0:
        raise DERParameterError(f"planar: needs perturbation = 0 (the seeded perturbation displaces the initial "
                                f"rod out of the x-z plane) [m], got {perturbation!r}")


def planar_constraints(rod, c: Constraints, settings):
    """(c, settings) for planar mode: every node's y fixed (at its prescribed value if c already fixes it,
    else where it is) and twist off (all angles held, no twist energy). Modifies c in place."""
    y = slice(1, None, 4)
    c.value[y] = np.where(c.fixed[y], c.value[y], rod.x[:, 1])
    c.fixed[y] = True
    return c, dataclasses.replace(settings, twist=False)


def static_step(rod, dt: float, *, constraints: Constraints, env, settings, loads: Loads | None = None,
                inertia: float = 0.0) -> StepReport:
    """Quasi-static step of dt [s]: static equilibrium with the constrained DOFs at constraints.value (the
    same interface and report as :func:`solvers.der.stepper.step`). Newton starts from the predictor
    q_n + dt v_n; on failure the step is halved (prescribed values interpolated linearly) up to
    settings.max_cuts times, then the rod is left at the start of the step and a FAILED report returned.
    inertia [-] >= 0: the regularisation eta of the module docstring (0 = pure statics)."""
    if not (np.isfinite(dt) and dt > 0):
        raise DERParameterError(f"dt: must be a finite number in (0, inf) [s], got {dt!r}")
    if not (np.isfinite(inertia) and inertia >= 0):
        raise DERParameterError(f"inertia: must be a finite number in [0, inf) [-], got {inertia!r}")
    fixed, target = S.solve_constraints(rod, constraints, settings.twist)
    loads = loads or Loads()
    fext = loads.vector(rod, env)

    def solve(q0, u0, tgt, h):
        q = K.predictor(q0, u0, h, fixed, tgt)
        return S.newton(rod, q, q0, u0, fixed, inertia / h ** 2, 0.0, fext, settings, loads, 1.0, 0)

    return S.step_with_cuts(rod, dt, fixed, target, settings, solve, "quasi-static Newton")


def belt_step(sim, c: Constraints) -> StepReport:
    """One step of a BeltSimulation ``sim`` with its shortcuts (params.planar, params.quasi_static) applied:
    the hook that :meth:`solvers.der.belt.BeltSimulation.advance` calls instead of stepper.step."""
    p = sim.p
    settings = sim.settings
    if p.planar:
        if sim.steps == 0:
            check_planar_belt(p.belt_speed, p.speed, p.perturbation)
        c, settings = planar_constraints(sim.rod, c, settings)
    if p.quasi_static:
        # statics from the previous state may need many displacement-capped Newton steps (at most dl/2 each),
        # far more than a dynamic step, whose inertia keeps the iterate close: the cantilever backend's limit
        settings = dataclasses.replace(settings, max_iter=max(settings.max_iter, 4 * sim.rod.n_nodes + 50))
        return static_step(sim.rod, p.dt, constraints=c, env=sim.env, settings=settings,
                           inertia=p.quasi_static_inertia)
    return S.step(sim.rod, p.dt, constraints=c, env=sim.env, settings=settings)

"""Small time steps converge: the Newton tolerance has an inertial roundoff floor.

At a step h the inertial term of the residual, a m (q - q0) with a = 1/h^2, carries a roundoff of about
eps a m |x|; at h = 1e-6 s on the belt rod that is ~1e-8 N, above the weight-scaled tolerance (~5e-10 N), so
Newton stagnated at the first step and every step cut (smaller h) made it worse. The floor
1e3 eps max(EA / l_min, a m_max) (|x| + L) (solvers.der.stepper.roundoff_force_floor) is a position
error of ~1e3 eps (|x| + L), below 1e-12 m here, so it costs no accuracy.
"""
import numpy as np
import pytest

from coilbench.backends.der import belt_params
from coilbench.scene import load_scene
from solvers.der import belt as B
from solvers.der import stepper as S


def _sim(dt):
    mat, bp = belt_params(load_scene("belt-meander", {"numerics.dt": dt, "run.duration": 1.0}))
    return B.BeltSimulation(mat, bp)


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("dt", [1e-6, 1e-7])
def test_a_belt_run_at_a_microsecond_step_converges(dt, compiled, monkeypatch):
    if not compiled:
        monkeypatch.setattr(B.BeltSimulation, "_compiled_step", property(lambda self: False))
    sim = _sim(dt)
    x0 = sim.rod.x.copy()
    for _ in range(5):
        ok, msg = sim.advance()
        assert ok, msg
    assert sim.steps == 5 and sim.t == pytest.approx(5 * dt)
    # the rod moved by the feed (v dt per step at the nozzle), not by a spurious jump
    assert np.max(np.abs(sim.rod.x[: x0.shape[0]] - x0)) < 10 * sim.p.speed * 5 * dt + 1e-12


def test_the_floor_is_the_larger_of_the_elastic_and_the_inertial_roundoff():
    rod = _sim(1e-2).rod
    elastic = S.roundoff_force_floor(rod)
    assert S.roundoff_force_floor(rod, 1.0 / 1e-2 ** 2) == elastic        # dt 10 ms: the elastic term rules
    a = 1.0 / 1e-6 ** 2
    inertial = 1e3 * np.finfo(float).eps * a * rod.node_mass.max() * (np.abs(rod.x).max() + rod.l_rest.sum())
    assert S.roundoff_force_floor(rod, a) == pytest.approx(inertial, rel=1e-12) and inertial > 1e3 * elastic

"""MuJoCo 4.x: the belt scene's heel as a static problem (coilbench.mujoco.heel) converges under the generator's
settings to the frictionless heel's boundary-value problem (solvers.closed_forms.heel_on_floor)."""
from __future__ import annotations

import math

import pytest

import mujoco  # noqa: F401,E402  (tests/conftest.py collects this file only with the matching MuJoCo major)

from coilbench.mujoco.heel import floor_reference, relax_floor_heel  # noqa: E402
from coilbench.mujoco.settings import derive_settings  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402

H = 0.2          # [m] nozzle height (the heel's shape near the plane is that of H = 0.5 m within 0.1 %)
LYING = 0.15     # [m]
DLS = (10e-3, 5e-3, 2.5e-3)


def _settings(dl):
    base = load_scene("belt-meander")
    return derive_settings(load_scene("belt-meander", {"deploy.height": H, "numerics.dl": dl,
                                                        "belt.speed": base["deploy.speed"]}))


@pytest.fixture(scope="module")
def ladder():
    runs = [relax_floor_heel(_settings(dl), lying=LYING, t_relax=4.0, damping=10.0) for dl in DLS]
    return runs, floor_reference(_settings(DLS[0]))


def test_static_heel_is_at_rest_and_inextensible(ladder):
    runs, _ = ladder
    for r in runs:
        assert r["finite"]
        assert r["speed_max_m_s"] < 1e-6
        assert r["max_strain"] < 1e-3


def test_static_heel_converges_at_first_order_or_better(ladder):
    """Observed order of rho_1 (the crossing of z = L_gb) from the three levels (measured 1.77), and the finest level
    within 1 % of the BVP (issue 19's target). Tighter, from the ladder itself: at first order or better the error at
    2.5 mm is at most half the 5 mm level's (+0.081 %), so within 0.1 % (measured +0.026 %; the contact's
    penetration, 1.3-3.3 micron, lowers the rod by < 0.2 % r0). With the belt geom's solref/solimp left at MuJoCo's
    defaults (averaged with the rod's: 0.07-0.09 mm penetration) the finest level was -0.34 %."""
    runs, ref = ladder
    q = [r["rho_1"] for r in runs]
    order = math.log2(abs(q[0] - q[1]) / abs(q[1] - q[2]))
    assert order >= 1.0, (q, order)
    assert abs(q[-1] / ref["rho_1"] - 1.0) < 0.01, (q[-1], ref["rho_1"])
    assert abs(q[-1] / ref["rho_1"] - 1.0) < 1e-3, (q[-1], ref["rho_1"])


def test_static_heel_matches_the_bvp_at_its_own_rest_height(ladder):
    """With the BVP's plane at the rod's measured rest height (r0 - penetration) the finest level is within
    0.2 % of it: what is left of the error once the contact's softness is accounted for."""
    runs, _ = ladder
    s = _settings(DLS[-1])
    ref = floor_reference(s, z_rest=s.radius - runs[-1]["penetration_m"])
    assert abs(runs[-1]["rho_1"] / ref["rho_1"] - 1.0) < 2e-3


def test_friction_keeps_the_path_of_the_relaxation():
    """With Coulomb friction the static heel is not unique: the relaxation from the same start ends far from the
    frictionless one (the lying rod holds a horizontal force), which is why the belt's heel at eps = 0 remembers
    its start-up."""
    s = _settings(10e-3)
    free = relax_floor_heel(s, lying=LYING, t_relax=4.0, damping=10.0)
    stuck = relax_floor_heel(s, lying=LYING, t_relax=4.0, damping=10.0, condim=6)
    assert abs(stuck["rho_1"] / free["rho_1"] - 1.0) > 0.1


def test_from_the_ders_landed_rod_mujoco_keeps_the_ders_belt_heel():
    """The belt heel at eps = 0 (vb = v) is set by the start-up, not by the steady laying: started from the DER's
    rod at 5 s (same dl, 10 mm), MuJoCo at the generator's settings keeps the DER's heel, rho_1 averaged over
    7-10 s within 1 % of the DER's (measured -0.2 % over 7-12 s), without the stick-slip of its own start-up (rho_1's
    standard deviation 0.09 mm against 0.23 mm), while its own start-up leaves it 12 % further out (20.27 mm)."""
    import numpy as np
    from coilbench.backends.der import belt_params
    from coilbench.compare import heel_observables
    from coilbench.mujoco.belt import BeltSim
    from coilbench.mujoco.heel import belt_heel_series, flow_lag, place_belt_rod
    from solvers.der.belt import BeltSimulation
    base = load_scene("belt-meander")
    sc = load_scene("belt-meander", {"run.duration": 11.0, "belt.speed": base["deploy.speed"], "numerics.dl": 10e-3,
                                     "run.perturbation": 0.0})
    lgb = sc.derived()["Lgb_m"]
    der = BeltSimulation(*belt_params(sc))
    der_rho, x5 = [], {}

    def on_step(q):
        if abs(q.t - 5.0) < 1e-9:
            x5["x"] = q.rod.x.copy()
        if q.t >= 7.0 - 1e-9:
            der_rho.append(heel_observables(q.rod.x, height=sc["deploy.height"], radius=sc["rod.radius"],
                                            lgb=lgb)["rho_1"])
    der.run(10.0, on_step=on_step)
    sim = BeltSim.build(derive_settings(sc))
    lag = flow_lag(sim)
    while sim.t < 5.0 + lag - 1e-9:
        sim.step()
    assert place_belt_rod(sim, x5["x"]) < 1e-2
    _, rho = belt_heel_series(sim, 10.0, 7.0, lag=lag)
    assert not sim.failure
    assert abs(np.mean(rho) / np.mean(der_rho) - 1.0) < 0.01, (np.mean(rho), np.mean(der_rho))
    assert np.std(rho) < 0.15e-3

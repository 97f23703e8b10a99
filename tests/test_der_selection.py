"""Pattern-selection options of the DER belt driver (solvers/der/belt.py): belt vibration (a persistent lateral
displacement of the belt surface) and Coulomb friction on the belt.

* Defaults reproduce the model without the options: two short runs (25 s, H = 30 cm) match the traces the
  driver wrote before the options existed (commit 20fd460: checksums and last point, to TOL; one run with a
  straight rod and the defaults, one with a curved rod, nozzle jitter and a belt-speed step, which use the
  seeded RNG after the start), and are bitwise unchanged by the vibration path at a negligible amplitude and by
  belt.mu without Coulomb friction.
* Vibration: the RMS and band of y_b(t); a stuck node follows the belt surface exactly; the options keep the
  start-up field of the seed (their own random stream).
* Coulomb friction: the force law (kinetic, and static from rest); friction limits slip (fewer re-slipped stuck nodes at larger mu).
* Bad values: a one-line error naming the parameter.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.der.belt import BeltParams, BeltSimulation, belt_vibration_modes, coulomb_belt_force
from solvers.der.errors import DERParameterError
from solvers.der.params import RodMaterial

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5, kappa_n=0.0)
BASE = dict(height=0.3, speed=0.02, belt_speed=0.017, dl=0.01, dt=0.01, stick_speed=1e-3, perturbation=1e-4)

# (sum x, sum y, max |y|, last point) of the 25 s traces written by commit 20fd460, before the options existed [m].
# They matched bitwise when the options were added (5d5991c); the DER step's packed state (2df492b) moved them by
# up to 8e-6 m (roundoff, amplified over 25 s), hence TOL. An option leaking into the default path moves them by
# far more: the start field alone is 1e-4 m here, and friction or vibration change the trace by 1e-3 to 4e-2 m.
TOL = 2e-5
REF = {
    "straight": dict(mat=MAT, kw=dict(seed=1),
                     sums=(-10.733620972355782, -0.004806313095688975, 0.0004461482536895295),
                     last=(-0.45826942740730264, -1.8734017225573738e-05)),
    "curved": dict(mat=RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5, kappa_n=20.0),
                   kw=dict(seed=2, nozzle_jitter=1e-4, belt_speed_after=0.02, switch_time=10.0),
                   sums=(-10.044610047690222, 0.07653310755910953, 0.04111904890824357),
                   last=(-0.4116608925121178, -0.02994141196456386)),
}


@pytest.mark.parametrize("case", sorted(REF))
def test_defaults_reproduce_the_model_without_the_options(case):
    ref = REF[case]
    p = BeltParams(**BASE, **ref["kw"])
    assert p.friction == "none" and p.belt_vibration == 0.0
    sim = BeltSimulation(ref["mat"], p)
    tr = sim.run(25.0).trace
    assert tr.shape == (47, 2)
    got = (tr[:, 0].sum(), tr[:, 1].sum(), np.abs(tr[:, 1]).max())
    np.testing.assert_allclose(got, ref["sums"], rtol=0, atol=TOL * tr.shape[0])
    np.testing.assert_allclose(tr[-1], ref["last"], rtol=0, atol=TOL)
    # bitwise, against the same code: the vibration path at a negligible amplitude (1e-300 m: every y + y_b is y)
    # and belt.mu without Coulomb friction leave the run unchanged (no draw from the seed's stream, no other effect)
    for kw in (dict(belt_vibration=1e-300), dict(mu=3.0)):
        other = BeltSimulation(ref["mat"], BeltParams(**BASE, **ref["kw"], **kw)).run(25.0).trace
        np.testing.assert_array_equal(other, tr)


def test_scene_defaults_map_to_the_options_off():
    from coilbench.backends.der import belt_params
    from coilbench.scene import load_scene
    _, bp = belt_params(load_scene("belt-meander"))
    assert (bp.friction, bp.belt_vibration) == ("none", 0.0)
    _, bp = belt_params(load_scene("belt-meander", {"belt.friction": "coulomb", "belt.mu": 0.8,
                                                    "belt.vibration": 2e-4, "belt.vibration_band_hi": 5.0}))
    assert (bp.friction, bp.mu, bp.belt_vibration, bp.belt_vibration_band) == ("coulomb", 0.8, 2e-4, (0.5, 5.0))


def test_vibration_rms_and_band():
    rms, band = 1e-4, (0.5, 10.0)
    a, w, ph = belt_vibration_modes(3, rms, band, 32)
    assert np.all((w >= 2 * math.pi * band[0]) & (w <= 2 * math.pi * band[1]))
    dt, n = 0.01, 2 ** 16
    t = dt * np.arange(n)
    y = np.sin(np.outer(t, w) + ph) @ a
    assert abs(np.sqrt(np.mean(y ** 2)) / rms - 1) < 0.05
    f = np.fft.rfftfreq(n, dt)
    power = np.abs(np.fft.rfft(y)) ** 2
    inside = (f >= band[0] - 0.05) & (f <= band[1] + 0.05)
    assert power[~inside].sum() < 0.01 * power.sum()
    assert belt_vibration_modes(3, 0.0, band, 32)[0].size == 0


def test_stuck_nodes_follow_the_vibrating_belt_and_the_start_field_is_kept():
    p = BeltParams(**BASE, seed=1, belt_vibration=1e-3, belt_vibration_band=(1.0, 5.0))
    sim = BeltSimulation(MAT, p)
    np.testing.assert_array_equal(sim.rod.x, BeltSimulation(MAT, BeltParams(**BASE, seed=1)).rod.x)
    for _ in range(600):
        assert sim.advance()[0]
    checked = 0
    for _ in range(20):  # one step at a time, stuck nodes compared by global id (nodes leave at the front)
        stuck = np.flatnonzero(sim.state == 2)
        gid, y0, t0 = stuck + sim.n_dropped, sim.rod.x[stuck, 1].copy(), sim.t
        assert sim.advance()[0]
        local = gid - sim.n_dropped
        keep = local >= 0
        keep[keep] = sim.state[local[keep]] == 2
        dyb = sim.belt_lateral(sim.t) - sim.belt_lateral(t0)
        assert abs(dyb) > 1e-7
        np.testing.assert_allclose(sim.rod.x[local[keep], 1] - y0[keep], dyb, rtol=0, atol=1e-12)
        checked += int(keep.sum())
    assert checked >= 100


def test_coulomb_force_law():
    mu, dt = 0.5, 0.01
    v = np.array([[0.3, -0.4], [1e-4, 0.0], [0.0, 0.0], [0.2, 0.0], [0.0, 0.0], [0.0, 0.0]])
    normal = np.array([2e-3, 2e-3, 2e-3, -1e-3, 2e-3, 2e-3])
    mass = np.full(6, 1e-4)
    f_t = np.zeros((6, 2))
    f_t[4] = [3e-3, 0.0]     # pulled by more than mu N = 1e-3 N from rest
    f_t[5] = [0.0, -4e-4]    # pulled by less than mu N from rest
    f = coulomb_belt_force(v, f_t, normal, mass, mu, dt)
    np.testing.assert_allclose(f[0], -mu * normal[0] * v[0] / 0.5, rtol=1e-14)   # fast slip: mu N against it
    np.testing.assert_allclose(f[1], [-mass[1] * 1e-4 / dt, 0.0], rtol=1e-14)     # slow slip: stopped in the step
    assert np.all(f[2] == 0) and np.all(f[3] == 0)                              # no slip; no normal load
    np.testing.assert_allclose(f[4], [-mu * normal[4], 0.0], rtol=1e-14)          # kinetic from rest
    np.testing.assert_allclose(f[5], -f_t[5], rtol=1e-14)                        # static: balances the pull


def _coulomb_run(mu: float):
    p = BeltParams(**BASE, seed=1, friction="coulomb", mu=mu)
    sim = BeltSimulation(MAT, p)
    res = sim.run(25.0)
    assert res.status.value == "ok", res.message
    return sim, res


def test_friction_limits_slip():
    slippery, res_lo = _coulomb_run(0.05)
    grippy, res_hi = _coulomb_run(2.0)
    assert slippery.n_slips > 0
    assert grippy.n_slips < slippery.n_slips
    assert res_lo.series["n_slips"][-1] == slippery.n_slips
    # every node still stuck within alpha L_gb of the contact point (the others are held) satisfies Coulomb's
    # static bound at the end
    from solvers.der.belt import _deposit_scan
    _, _, k = _deposit_scan(grippy.state, grippy.rod.l_rest, grippy.p.alpha * grippy.lgb)
    st = np.flatnonzero(grippy.state == 2)
    st = st[st > k + 1]
    assert st.size > 0
    tang, normal = grippy._belt_reactions(st)
    assert np.all(np.hypot(tang[:, 0], tang[:, 1]) <= 2.0 * np.maximum(normal, 0) + 1e-15)


def test_the_deposited_rod_stays_attached_with_friction():
    """Static coiling (vb = 0) with Coulomb friction: consecutive trace points stay one segment apart (the rod that
    left the model and the first nodes of the model stay joined: nodes behind alpha L_gb are held)."""
    p = BeltParams(**{**BASE, "belt_speed": 0.0}, seed=1, friction="coulomb", mu=0.5)
    tr = BeltSimulation(MAT, p).run(30.0).trace
    seg = np.hypot(*np.diff(tr, axis=0).T)
    assert tr.shape[0] > 20 and seg.max() < 1.01 * p.dl


@pytest.mark.parametrize("kw, name", [
    (dict(friction="viscous"), "friction"), (dict(mu=-0.1), "mu"), (dict(belt_vibration=-1e-4), "belt_vibration"),
    (dict(belt_vibration=1e-4, belt_vibration_band=(2.0, 1.0)), "belt_vibration_band f_hi"),
    (dict(belt_vibration=1e-4, belt_vibration_band=(1.0, 30.0)), "belt_vibration_band f_hi"),
    (dict(belt_vibration_modes=0), "belt_vibration_modes"), (dict(friction="coulomb", planar=True), "friction"),
])
def test_bad_values_refused(kw, name):
    with pytest.raises(DERParameterError, match=f"^{name}:"):
        BeltParams(**BASE, **kw)


def test_the_band_is_only_checked_with_a_vibration():
    assert BeltParams(**{**BASE, "dt": 0.05}).belt_vibration_band == (0.5, 10.0)  # 1 / (4 dt) = 5 Hz < 10 Hz


def test_scene_refusals_are_one_line_config_errors():
    from coilbench.backends.der import belt_params
    from coilbench.scene import load_scene
    from coilbench.schema import ConfigError
    with pytest.raises(ConfigError, match="^belt.vibration_band_hi: must be in"):
        belt_params(load_scene("belt-meander", {"belt.vibration": 1e-4, "belt.vibration_band_hi": 40.0}))

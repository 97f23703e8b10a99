"""MuJoCo 4.x perversion: a curved rod released from tension against the BVP orbit.

coilbench/studies/perversion_mujoco.py: kappa_hat = 1/m, EI = 1 N m^2, Gamma = 0.75 (nu = 1/3), first edge clamped,
last edge held on the z axis against rotation and pulled by T e_z; straight start at 1.02 T_c with a 1 cm
centred bump, hold midway between the first two clamped-rod onsets until one perversion forms, then lower.
Full-size numbers: tools/mujoco_perversion.py (L = 40 m, dl = 0.2 and 0.1 m; runs/mujoco-perversion/table.md).
This test runs a reduced rod: L = 30 m, dl = 0.3 m, dt = 0.1 s, one target 0.7 T_c, helix windows
3/rho_slow from the centre and the ends, centreline window |s - s_c| <= 8 m (about 12 s). Measured there
(2026-12-16, MuJoCo 4.1.0): one kappa3 sign change 5e-5 m from the centre, kappa_mat / kappa_fit +4.9 / +5.6 %,
tau_mat / tau_fit +2.0 / +1.0 %, centreline RMS 0.023 m, total twist -1e-5 rad.

Tolerances: at L = 40 m (windows 4/rho_slow) the MuJoCo-BVP gap in kappa is +2.7 / +1.1 % at dl = 0.2 / 0.1 m
(0.8 T_c) and the centreline RMS 0.016 / 0.0038 m (second order); extrapolated to dl = 0.3 m with order 2 that
is about 6 % and 0.036 m, and tau +1.35 % -> about 3 %. The test allows kappa 7.5 %, tau 3 %, RMS 0.035 m: a
perversion of the wrong size, a missing/extra sign change or a wrong Gamma (tau ~ Gamma-dependent by tens of %)
fails.
"""
import numpy as np
import pytest

from coilbench.mujoco import major_version

# About 12 s (one MuJoCo run shared by the three tests): marked slow like tests/test_perversion_der.py's runs.
pytestmark = pytest.mark.slow

# Reduced size: L = 30 m, dl = 0.3 m, dt = 0.1 s, one target 0.7 T_c.
L, DL, DT, TARGET = 30.0, 0.3, 0.1, 0.7


@pytest.fixture(scope="module")
def result():
    from coilbench.studies.perversion_mujoco import PerversionScene, measure, run_protocol
    assert major_version() >= 4
    sc = PerversionScene(length=L, dl=DL, dt=DT, damping=0.05, bump=1e-2, n_decay=3.0, window=8.0,
                         hold_max=3000.0, settle_max=1500.0)
    sim, states, info = run_protocol(sc, targets=(TARGET,))
    return sc, states[0], info, measure(sc, states[0]), sim


def test_end_conditions_hold(result):
    sc, st, info, r, sim = result
    x = st["positions"]
    assert np.allclose(x[:2], [[0, 0, 0], [0, 0, DL]], atol=1e-9)     # first edge clamped on the z axis
    # last edge held on the z axis: the hold equalities are springs of stiffness k m_v = T_c / (dl max_stretch)
    # [N/m]; the end moment (at most about EI kappa_hat) carried as a couple over dl gives an offset of at most
    # EI kappa_hat / dl / (k m_v) (2.7e-5 m here; measured 1.1e-5 m)
    k_mv = sc.T_c / (DL * sc.max_stretch)
    assert np.max(np.abs(x[-2:, :2])) < sc.EI * sc.kappa_hat / DL / k_mv
    assert abs(sim.idx.twist(sim.d)[-1]) < 1e-6                        # ... and against rotation (5e-11 rad)
    assert x[-1, 2] < 0.95 * L                                         # ... but free along z (it coiled up)
    strain = np.abs(np.linalg.norm(np.diff(x, axis=0), axis=1) / DL - 1.0)
    assert strain.max() < 1e-3                                         # edge constraints: nearly inextensible


def test_one_centred_perversion_forms(result):
    sc, st, info, r, sim = result
    assert info["nucleated"], info
    assert st["settled"], st["speed"]
    assert r["n_sign_changes"] == 1, r["sign_changes_m"]
    assert abs(r["centre_offset"]) < DL            # the symmetric seed puts it at the centre
    assert r["handedness_ok"]                      # the two tails have opposite handedness
    assert abs(r["twist_total"]) < 1e-3            # ends held against rotation: zero total twist


def test_tails_match_the_bvp_helix(result):
    sc, st, info, r, sim = result
    # tolerances: see the module docstring
    assert abs(r["kappa_mat_rel"]) < KAPPA_TOL, r["kappa_mat_rel"]
    assert abs(r["kappa_fit_rel"]) < KAPPA_TOL, r["kappa_fit_rel"]
    assert abs(r["tau_mat_rel"]) < TAU_TOL, r["tau_mat_rel"]
    assert abs(r["tau_fit_rel"]) < TAU_TOL, r["tau_fit_rel"]
    assert r["rms_centreline"] < RMS_TOL, r["rms_centreline"]


KAPPA_TOL, TAU_TOL, RMS_TOL = 0.075, 0.03, 0.035

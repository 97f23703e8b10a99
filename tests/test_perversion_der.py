"""Cross-check of the perversion BVP against a DER rod.

The DER rod is laid on the BVP orbit at T = 0.7 T_c (L = 40/kappa_hat, ends held against rotation at the
orbit's end state, end force T e_z) and relaxed by static Newton at dl = 0.2 and 0.1 /kappa_hat. The
continuum solution of that problem is the orbit itself, so every difference is DER discretisation error,
which is second order in dl. Measured (see tools/perversion_der_crosscheck.py): material curvature
+0.75 % / +0.16 %, torsion +0.23 % / +0.04 %, centreline RMS 0.0104 / 0.0025 /kappa_hat.
The slow test takes about 10 s.

Nucleation (coilbench.studies.perversion_der.nucleate_single): the straight clamped rod's mode onsets against the
clamped Euler modes, and one centred perversion from the straight rod matching the orbit-laid rod and the BVP
(about 3 s and 8 s).
"""
import numpy as np
import pytest

from coilbench.studies.perversion_der import CrossCheckParams, Status, bvp_orbit, from_orbit, measure
from coilbench.schema import ConfigError


def test_bad_input_is_refused_before_any_work():
    with pytest.raises(ConfigError, match=r"dl: must be a finite number in \(0, 2\] \[m\], got 5.0"):
        CrossCheckParams(length=40.0, dl=5.0)
    with pytest.raises(ConfigError, match=r"Gamma: must be a finite number in \[0.5, 1\] \[-\], got 1.5"):
        CrossCheckParams(Gamma=1.5)


@pytest.mark.slow
def test_der_equilibrium_converges_to_the_bvp_orbit():
    f, L = 0.7, 40.0
    orbit = bvp_orbit(CrossCheckParams(length=L), f)
    res = []
    for dl in (0.2, 0.1):
        exp, status, msg = from_orbit(CrossCheckParams(length=L, dl=dl), orbit, f)
        assert status is Status.OK, msg
        res.append(measure(exp, orbit, end_margin=1.0))
    coarse, fine = res
    # asymptotic helices: within 1.5 % (curvature) and 0.5 % (torsion) at dl = 0.2/kappa_hat, and the error at
    # least 3x smaller when dl halves (second order gives 4x)
    for name, tol in (("kappa_mat", 0.015), ("kappa_fit", 0.015), ("tau_mat", 0.005), ("tau_fit", 0.005)):
        e0, e1 = abs(coarse.rel(name)), abs(fine.rel(name))
        assert e0 < tol, (name, coarse.rel(name))
        assert e1 < e0 / 3.0, (name, e0, e1)
    assert coarse.handedness_ok and fine.handedness_ok
    # total twist zero (BVP: exactly 0 by the R1 symmetry): whole rod and central window |s - s_c| <= 10
    for c in res:
        assert abs(c.twist_total) < 1e-3
        assert abs(c.twist_centre) < 1e-2
        assert abs(c.centre_offset) < 0.1 * c.dl
        assert c.lateral_force < 1e-4  # the end force stays axial, as at infinity
    # centreline: RMS distance over |s - s_c| <= 10 below 2 % of 1/kappa_hat, and second order
    assert coarse.rms_centreline < 0.02
    assert fine.rms_centreline < coarse.rms_centreline / 3.0


# ------------------------------------------------------------------ nucleation of a single perversion

def test_nucleation_inputs_are_refused_before_any_work():
    from coilbench.studies.perversion_der import hold_tension, lower_statically, make_straight, run_schedule
    p = CrossCheckParams(length=20.0, dl=0.5)
    with pytest.raises(ConfigError, match=r"fraction: must be a finite number in \(0, 1\) \[-\], got 1.5"):
        hold_tension(p, 1.5)
    exp = make_straight(p)
    with pytest.raises(ConfigError, match=r"times: must be a non-decreasing sequence from 0 \[s\]"):
        run_schedule(exp, [1.0, 2.0], [1.0, 0.9])
    with pytest.raises(ConfigError, match=r"targets: must be a finite number in \(0, 1\) \[T_c\], got 1.2"):
        list(lower_statically(exp, [1.2]))


@pytest.mark.slow
def test_straight_rod_onsets_converge_to_the_clamped_euler_modes():
    """The DER straight clamped rod loses stability where the continuum linearisation says (T_n = T_c - EI k_n^2,
    k_1 L = 2 pi, k_2 L = 8.9868), the fundamental mode with one sign change of kappa3 at the centre.
    Measured (L = 20/kappa_hat): T_1 DER - T_1 = +0.0070 (dl 0.25), +0.0013 (dl 0.125), +6e-5 T_c (dl 0.0625)."""
    from coilbench.studies.perversion_der import der_mode_onsets, mode_onsets, straight_modes
    coarse, fine = (CrossCheckParams(length=20.0, dl=dl) for dl in (0.25, 0.125))
    t1, t2, _ = mode_onsets(fine)
    assert t1 == pytest.approx(1 - (2 * np.pi / 20.0) ** 2 * 0.75) and t2 < t1
    d_coarse, d_fine = der_mode_onsets(coarse), der_mode_onsets(fine)
    for m, t in enumerate((t1, t2)):
        assert abs(d_fine[m] - t) < 0.002, (m, d_fine[m], t)  # 0.2 % of T_c, ~3 % of T_c - T_1
    assert abs(d_fine[0] - t1) < abs(d_coarse[0] - t1) / 3.0  # converging (second order gives 4x)
    lam, k3 = straight_modes(fine, 0.5 * (d_fine[0] + d_fine[1]))
    assert lam[0] < 0 < lam[1]  # between the onsets only the fundamental mode is unstable
    s = np.arange(k3.shape[1]) * fine.length / fine.n_edges()
    for m, n_expected in ((0, 1), (1, 2)):
        inner = k3[m, 2:-2]
        idx = np.nonzero(np.sign(inner[:-1]) * np.sign(inner[1:]) < 0)[0]
        assert idx.size == n_expected, (m, idx)
        if m == 0:  # the one sign change is at the centre, within one edge
            assert abs(s[2 + idx[0]] + 0.5 * fine.dl - 10.0) <= fine.dl, s[2 + idx[0]]


@pytest.mark.slow
def test_nucleation_from_straight_gives_one_centred_perversion_on_the_bvp_helices():
    """Straight clamped rod (L = 40/kappa_hat, dl = 0.4/kappa_hat), 5 cm centred bump, held between the DER
    onsets of the first two clamped modes until the fundamental has grown, then lowered statically to 0.8 T_c.
    Tolerances: the end windows start a = n_decay/rho_slow = 6/rho_slow from the clamps, where the clamps'
    boundary layer is down to e^-6 = 0.25 %: the nucleated rod must match the orbit-laid DER rod of the same
    L and dl in the same windows to 2 e^-6 = 0.5 %. Against the BVP the DER discretisation error applies:
    measured at L = 60, dl = 0.2 -> 0.1: kappa +1.28 % -> +0.39 %, tau +0.47 % -> +0.12 % (orders 1.7, 2.0),
    extrapolated to dl = 0.4 with order 2: kappa 5.1 %, tau 1.9 %; bounds 1.3x that (7 %, 2.5 %)."""
    from coilbench.studies.perversion_der import lower_statically, make_straight, nucleate_single, sign_changes
    f, L, dl = 0.8, 40.0, 0.4
    p = CrossCheckParams(length=L, dl=dl, bump=0.05, damping=0.02, dt=2.0, ramp_time=60.0, hold_time=6000.0)
    exp = make_straight(p)
    log = nucleate_single(exp)
    assert log.status is Status.OK, log.message
    (ft, status, msg), = list(lower_statically(exp, [f]))
    assert status is Status.OK, msg
    roots = sign_changes(exp)
    assert roots.size == 1, roots  # exactly one perversion ...
    assert abs(roots[0] - 0.5 * L) < 0.25 * dl  # ... at the centre (perversion width 1/rho_slow = 1.45 m)
    orbit = bvp_orbit(p, f)
    c = measure(exp, orbit)
    # total twist zero (the R1 symmetry), relative to the twist each helix carries: the nucleation from the symmetric
    # straight rod amplifies roundoff that differs from process to process (not from BLAS threads or hash seeds:
    # both fixed, the scatter stays), and 24 fresh runs of one build gave |twist_total| from 4e-11 to 5.3e-6 rad, i.e. up to 6e-7 of
    # the 8.5 rad per half; 1e-5 of it bounds that with a 16x margin and still fails for a perversion off the R1
    # symmetry by one edge (2 tau dl = 0.39 rad)
    _, _, tw = exp.rod.curvatures()
    half = 0.5 * float(np.sum(np.abs(tw)))
    assert c.handedness_ok and abs(c.twist_total) < 1e-5 * half, (c.twist_total, half)
    ref, status, msg = from_orbit(CrossCheckParams(length=L, dl=dl), orbit, f)
    assert status is Status.OK, msg
    c1 = measure(ref, orbit)
    tol_end = 2.0 * np.exp(-p.n_decay)
    for name, tol in (("kappa_mat", 0.07), ("tau_mat", 0.025)):
        assert abs(c.rel(name) - c1.rel(name)) < tol_end, (name, c.rel(name), c1.rel(name))
        assert abs(c.rel(name)) < tol, (name, c.rel(name))

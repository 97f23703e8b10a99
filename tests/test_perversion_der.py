"""Cross-check of the perversion BVP against a DER rod (issue 5, "Cross-check against the DER solver").

The DER rod is laid on the BVP orbit at T = 0.7 T_c (L = 40/kappa_hat, ends held against rotation at the
orbit's end state, end force T e_z) and relaxed by static Newton at dl = 0.2 and 0.1 /kappa_hat. The
continuum solution of that problem is the orbit itself, so every difference is DER discretisation error,
which is second order in dl. Measured (see tools/perversion_der_crosscheck.py): material curvature
+0.75 % / +0.16 %, torsion +0.23 % / +0.04 %, centreline RMS 0.0104 / 0.0025 /kappa_hat.
The slow test takes about 10 s.
"""
import numpy as np
import pytest

from coilbench.perversion_der import CrossCheckParams, Status, bvp_orbit, from_orbit, measure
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

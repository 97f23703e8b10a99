"""Bad input to solvers.whip is refused before any work, with the parameter, unit, range and value."""
import subprocess
import sys

import numpy as np
import pytest

from solvers.whip import AngleProfile, Numerics, PhysicalUnits, Rod, TravellingLoop, WhipInputError, simulate

LOOP = TravellingLoop(speed=0.5, gamma=4.0, center=20.0)


def test_courant_at_or_above_cfl_limit_is_refused():
    with pytest.raises(WhipInputError, match=r"courant: must be a finite number in \(0, 0.707107\) \[-\], got 0.70710678118654\d+ \(tau/h must stay below the CFL limit"):
        Numerics(courant=1 / np.sqrt(2))
    with pytest.raises(WhipInputError, match=r"courant: .* got 0.9"):
        Numerics(courant=0.9)
    Numerics(courant=0.7)


def test_taper_and_delta_must_keep_area_positive():
    with pytest.raises(WhipInputError, match=r"taper: must be a finite number in \[0, 1\) \[-\], got 1.0 \(.*tip area"):
        Rod(length=10.0, taper=1.0)
    rod = Rod(length=10.0, delta=lambda s: 1.0 - s / 8.0)
    with pytest.raises(WhipInputError, match=r"delta: must be a finite number > 0 everywhere on \[0, L\] \[-\], got -?0[.\d]* \(at s = "):
        simulate(rod=rod, case="III", initial=TravellingLoop(speed=0.5, gamma=1.0, center=5.0), duration=1.0,
                 numerics=Numerics(n_segments=20))
    with pytest.raises(WhipInputError, match=r"delta: .*got nan"):
        simulate(rod=Rod(length=10.0, delta=lambda s: np.where(s > 5, np.nan, 1.0)), case="III",
                 initial=TravellingLoop(speed=0.5, gamma=1.0, center=5.0),
                 duration=1.0, numerics=Numerics(n_segments=20))


@pytest.mark.parametrize("kw,pattern", [
    (dict(case="V"), r"case: must be one of 'I', 'II', 'III', 'IV' \[-\], got 'V'"),
    (dict(duration=-1.0), r"duration: must be a finite number in \(0, 1e\+09\] \[time units\], got -1.0"),
    (dict(handle_tension=2.0), r"handle_tension: must be 0 unless case = 'II' \[E pi R0\^2\], got 2.0"),
    (dict(initial=TravellingLoop(speed=0.5, gamma=4.0, center=50.0)),
     r"center: must be a finite number in \[0, 40\] \[R0/2\], got 50.0"),
    (dict(initial=AngleProfile(theta=np.zeros(7))), r"theta: must be an array of shape \(20,\)"),
])
def test_simulate_refuses_bad_arguments(kw, pattern):
    args = dict(rod=Rod(length=40.0), case="III", initial=LOOP, duration=1.0, numerics=Numerics(n_segments=20))
    args.update(kw)
    with pytest.raises(WhipInputError, match=pattern):
        simulate(**args)


def test_loop_and_numerics_and_units_checks():
    with pytest.raises(WhipInputError, match=r"loop_speed: must be a finite number in \[0, 1\) \[c0\], got 1.2 \(subsonic"):
        TravellingLoop(speed=1.2, gamma=4.0, center=1.0)
    with pytest.raises(WhipInputError, match=r"loop_gamma: must be a finite number in \(0, inf\) \[R0/2\], got 0.0"):
        TravellingLoop(speed=0.5, gamma=0.0, center=1.0)
    with pytest.raises(WhipInputError, match=r"n_segments: must be an integer in \[4, 1000000\] \[-\], got 2.5"):
        Numerics(n_segments=2.5)
    with pytest.raises(WhipInputError, match=r"young: must be a finite number in \(0, 1e\+13\] \[Pa\], got -5.0"):
        PhysicalUnits(young=-5.0)


def test_user_angle_profile_runs_and_conserves_energy():
    """A straight rod, clamped, given a bending angular velocity: user initial data (case III)."""
    s = lambda s: 0.3 * np.sin(np.pi * s / 40.0)
    run = simulate(rod=Rod(length=40.0), case="III", duration=20.0, numerics=Numerics(n_segments=80),
                   initial=AngleProfile(theta=s, theta_dot=lambda s: 0.05 * (s / 40.0) ** 2), n_frames=0)
    assert run.status.value == "ok"
    assert run.energy_drift_rel < 1e-10


def test_solvers_whip_imports_no_heavy_or_coilbench_module():
    code = ("import sys, solvers.whip, solvers.whip.shock; bad = [m for m in ('mujoco', 'cv2', 'rerun', "
            "'matplotlib', 'coilbench') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_user_profile_in_case_I_is_projected_onto_a_constant_period():
    """Case I conserves energy only if h sum u(theta) is the same at the two starting levels (4.74-4.75);
    simulate projects the second level, so an arbitrary theta_dot still conserves energy."""
    from solvers.whip import exact_loop
    th0 = lambda s: exact_loop(s, 0.0, speed=0.0, gamma=4.0, center=30.0)["phi"]
    thd = lambda s: 0.02 * np.exp(-((s - 30.0) / 6.0) ** 2)
    run = simulate(rod=Rod(length=60.0), case="I", duration=30.0, numerics=Numerics(n_segments=120),
                   initial=AngleProfile(theta=th0, theta_dot=thd), n_frames=0)
    assert run.status.value == "ok"
    assert run.energy_drift_rel < 1e-10
    X = run.positions
    P_end = X[-1] - X[0]
    th = th0(run.grid.s_edges)
    P0 = run.grid.h * np.array([np.cos(th).sum(), np.sin(th).sum()])
    np.testing.assert_allclose(P_end, P0, atol=1e-9)

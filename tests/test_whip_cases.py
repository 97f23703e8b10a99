"""Reproductions of the thesis's whip results (ch. 4.4), reduced in size where stated.

Thesis values (EQUATIONS.md B.7): energy drift < 8e-5 (case I), < 5e-7 (III, IV); angular momentum
drift in case IV < 7e-6, shrinking with N; sigma 2-3 untapered (case III), about twice that at A = 0.95;
case IV = case III; case II max tip speed nearly linear in the tension; loop pulled through by a large
tension applied with the loop at mid-rod.
"""
import math

import numpy as np
import pytest

from solvers.whip import (Numerics, Rod, TravellingLoop, loop_energy, periodic_loop, simulate,
                          speed_fixed_height, stopping_delta)

# --- case I, delta = 1: the exact quasi-periodic loop (gamma = 4; the loop's tails at the seam 4 exp(-13.75) ~ 4e-6)
C, GAM, L1, S0 = 0.5, 4.0, 120.0, 55.0


@pytest.fixture(scope="module")
def case1_runs():
    out = {}
    for N in (240, 480):
        out[N] = simulate(rod=Rod(length=L1), case="I", duration=20.0, n_frames=0,
                          initial=TravellingLoop(speed=C, gamma=GAM, center=S0), numerics=Numerics(n_segments=N))
    return out


def test_case1_loop_translates_with_shape_preserved_at_second_order(case1_runs):
    errs = {}
    for N, run in case1_runs.items():
        assert run.status.value == "ok"
        ex = periodic_loop(run.grid.s_edges, run["t"][-1], speed=C, gamma=GAM, center=S0, period=L1)["phi"]
        errs[N] = np.max(np.abs(run.theta - ex))
    order = math.log2(errs[240] / errs[480])
    assert order > 1.8, errs                  # measured 2.02
    assert errs[480] < 2e-4                   # measured 1.35e-4 rad (h = gamma/16)
    run = case1_runs[480]
    slope = np.polyfit(run["t"], run["loop_s"], 1)[0]
    assert slope == pytest.approx(C, rel=2e-4)


def test_case1_energy_equals_4_28_and_is_conserved(case1_runs):
    H = loop_energy(C, GAM)
    rel = {N: abs(r["energy"][0] - H) / H for N, r in case1_runs.items()}
    assert rel[480] < 3e-4                    # measured 2.0e-4 at h = gamma/16 (O(h^2))
    assert math.log2(rel[240] / rel[480]) > 1.8
    for r in case1_runs.values():
        assert r.energy_drift_rel < 8e-5      # thesis bound
        assert r.energy_drift_rel < 1e-10     # this scheme: Newton tolerance level (measured ~1e-12)
        P = r["momentum"]
        assert np.max(np.abs(P - P[0])) < 1e-9 * np.abs(P[0]).max()   # linear momentum conserved


def test_material_point_at_the_loop_top_moves_at_2c():
    states = {}
    run = simulate(rod=Rod(length=L1), case="I", duration=5.0, n_frames=0,
                   initial=TravellingLoop(speed=C, gamma=GAM, center=S0), numerics=Numerics(n_segments=480),
                   on_level=lambda n, t, X, th: states.__setitem__(n, X.copy()))
    n = max(states) - 1
    v = (states[n + 1] - states[n - 1]) / (2 * run.grid.tau)         # node velocities at level n
    sp = np.hypot(v[:, 0], v[:, 1])
    j = int(np.argmax(sp))
    assert sp[j] == pytest.approx(2 * C, rel=1e-3)
    assert abs(run.grid.s_nodes[j] - run["loop_s"][n]) < 2 * run.grid.h   # it is the loop top
    ex = periodic_loop(run.grid.s_nodes, run["t"][n], speed=C, gamma=GAM, center=S0, period=L1)
    np.testing.assert_allclose(v[:, 0], ex["vx"], atol=2e-3 * C)   # the whole velocity field
    np.testing.assert_allclose(v[:, 1], ex["vy"], atol=2e-3 * C)


def test_tapering_rod_loop_speed_follows_4_44():
    """Case I, delta = 1 - (s - s0)/200 (the loop starts at delta = 1 and travels to delta = 0.67)."""
    s0, ell = 50.0, 200.0
    run = simulate(rod=Rod(length=160.0, delta=lambda s: 1 - (s - s0) / ell), case="I", duration=120.0, n_frames=0,
                   initial=TravellingLoop(speed=C, gamma=GAM, center=s0), numerics=Numerics(n_segments=320))
    assert run.status.value == "ok"
    t, ls, dl = run["t"], run["loop_s"], run["loop_delta"]
    k = 20
    v = (ls[2 * k:] - ls[:-2 * k]) / (t[2 * k:] - t[:-2 * k])
    pred = speed_fixed_height(dl[k:-k], loop_energy(C, GAM), GAM)
    rel = np.abs(v - pred) / pred
    assert dl[-1] < 0.7
    assert rel[t[k:-k] > 10].max() < 0.02     # thesis: "almost identically"; measured 0.7 % at N = 640
    assert v[-1] > 1.25 * C                   # the loop has sped up


@pytest.mark.slow
def test_thickening_rod_loop_stops_near_sqrt_gamma_H_over_2_and_turns_back():
    s0, ell = 40.0, 60.0
    run = simulate(rod=Rod(length=160.0, delta=lambda s: 1 + (s - s0) / ell), case="I", duration=500.0, n_frames=0,
                   initial=TravellingLoop(speed=C, gamma=GAM, center=s0), numerics=Numerics(n_segments=320))
    assert run.status.value == "ok"
    ls = run["loop_s"]
    i = int(np.nanargmax(ls))
    d_stop = stopping_delta(loop_energy(C, GAM), GAM)            # 2.291
    assert run["loop_delta"][i] == pytest.approx(d_stop, rel=0.03)   # measured 2.260 (-1.4 %)
    assert ls[-1] < ls[i] - 5.0                # it came back
    assert np.nanmean(run["loop_speed"][-40:]) < -0.02
    assert run.energy_drift_rel < 8e-5


# --- the whip: 2 m, R0 = 1 cm (L = 400), loop c_i = 0.5, gamma = L/10 at mid-length, 0.02 s (880)
WHIP = dict(duration=880.0, initial=TravellingLoop(speed=0.5, gamma=40.0, center=200.0), n_frames=0)


@pytest.fixture(scope="module")
def whip_runs():
    out = {}
    for key, case, A, N in (("III", "III", 0.0, 200), ("IV", "IV", 0.0, 200), ("IV-400", "IV", 0.0, 400),
                            ("III-taper", "III", 0.95, 200)):
        out[key] = simulate(rod=Rod(length=400.0, taper=A), case=case, numerics=Numerics(n_segments=N), **WHIP)
        assert out[key].status.value == "ok", out[key].message
    return out


def test_case3_untapered_sigma_between_2_and_3(whip_runs):
    r = whip_runs["III"]
    sigma = r.max_tip_speed / (2 * 0.5)
    assert 2.0 <= sigma <= 3.0                 # measured 2.258 (N = 200), 2.250 (N = 800)
    assert r.energy_drift_rel < 5e-7           # thesis bound; measured ~5e-11


def test_case3_taper_095_roughly_doubles_sigma(whip_runs):
    ratio = whip_runs["III-taper"].max_tip_speed / whip_runs["III"].max_tip_speed
    assert 1.6 < ratio < 2.5                   # measured 2.07
    assert whip_runs["III-taper"].energy_drift_rel < 5e-7


def test_case4_matches_case3_and_conserves_angular_momentum(whip_runs):
    r3, r4 = whip_runs["III"], whip_runs["IV"]
    assert r4.max_tip_speed == pytest.approx(r3.max_tip_speed, rel=0.10)   # measured 2e-6 apart
    assert r4.energy_drift_rel < 5e-7
    assert r4.angmom_drift_rel < 7e-6          # measured 2.9e-6 (N = 200)
    assert whip_runs["IV-400"].angmom_drift_rel < r4.angmom_drift_rel      # 1.7e-6 at N = 400
    assert r3.angmom_drift_rel > 1e-3          # case III: the clamp exerts a moment, L is not conserved


@pytest.mark.slow
def test_case2_max_tip_speed_nearly_linear_in_handle_tension():
    tensions = np.array([0.0, 0.1, 0.2, 0.3])           # scaled E pi R0^2 (0 - 4.6 kN with leather E)
    vmax = []
    for a in tensions:
        r = simulate(rod=Rod(length=400.0), case="II", handle_tension=float(a), numerics=Numerics(n_segments=200), **WHIP)
        assert r.status.value == "ok"
        assert r.energy_drift_rel < 5e-7                 # energy + handle work
        vmax.append(r.max_tip_speed)
    vmax = np.array(vmax)
    assert np.all(np.diff(vmax) > 0)
    fit = np.polyval(np.polyfit(tensions, vmax, 1), tensions)
    assert np.max(np.abs(fit - vmax)) < 0.05 * np.ptp(vmax)    # measured 1.5 % of the rise


@pytest.mark.slow
def test_case2_large_tension_with_loop_at_mid_rod_pulls_it_through():
    """Fig. 4.11: c_i = 0.1, gamma = L/10, a large tension (1 scaled, 15 kN with leather E) over 220 units."""
    kw = dict(case="II", handle_tension=1.0, duration=220.0, numerics=Numerics(n_segments=200), n_frames=0)
    mid = simulate(rod=Rod(length=400.0), initial=TravellingLoop(speed=0.1, gamma=40.0, center=200.0), **kw)
    late = simulate(rod=Rod(length=400.0), initial=TravellingLoop(speed=0.1, gamma=40.0, center=340.0), **kw)
    assert mid.status.value == "ok" and late.status.value == "ok"
    ls, hh = mid["loop_s"], mid["loop_height"]
    assert ls[-1] - ls[0] > 3 * 0.1 * 220.0             # dragged along the rod far faster than c_i
    assert hh[-1] < 0.5 * hh[0]                         # and shrinking: pulled through
    assert mid.max_tip_speed < late.max_tip_speed / 3   # measured 0.22 against 1.36

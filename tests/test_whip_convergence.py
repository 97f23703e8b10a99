"""Convergence in N of every accuracy metric the 'whip' backend reports on the exact travelling loop
(the whip-loop verification scene, case I), against closed forms.

The closed forms: the quasi-periodic loop (solvers.whip.periodic_loop, the loop plus its images) for
the speed of the seam s = 0 = L (reported as the 'tip' speed of case I), c for the loop speed and
(4.28) for the energy. Observed orders come from N = 40, 80, 160, 320 (h = gamma/2 ... gamma/16).
"""
import math

import numpy as np
import pytest

from coilbench.backends import whip as backend
from coilbench.scene import load_scene
from solvers.whip import (Numerics, Rod, TravellingLoop, WhipRun, exact_loop, periodic_loop, seam_speed_max,
                          simulate)
from solvers.whip.scheme import build_grid

# the whip-loop preset in scaled units: L = 80, gamma = 4, c = 0.5, top at mid-length, 22 time units
L, GAM, C, S0, T = 80.0, 4.0, 0.5, 40.0, 22.0
NS = (40, 80, 160, 320)


def orders(errs):
    return [math.log2(a / b) for a, b in zip(errs[:-1], errs[1:])]


def test_periodic_loop_is_quasi_periodic_and_matches_the_loop_away_from_the_seam():
    s = np.linspace(0.0, L, 801)
    for t in (0.0, 7.3):
        p = periodic_loop(s, t, speed=C, gamma=GAM, center=S0, period=L)
        q = periodic_loop(s + L, t, speed=C, gamma=GAM, center=S0, period=L)
        np.testing.assert_allclose(q["phi"], p["phi"] + 2 * np.pi, rtol=0, atol=1e-12)
        for k in ("vx", "vy", "dx", "dy"):
            np.testing.assert_allclose(q[k], p[k], rtol=0, atol=1e-12)
        e = exact_loop(s, t, speed=C, gamma=GAM, center=S0)
        d = 4 * math.exp(-(L / 2 - C * t) / GAM)           # the largest image tail on [0, L]
        assert np.max(np.abs(p["phi"] - e["phi"])) < 1.01 * d
        mid = np.abs(s - S0 - C * t) < 10.0
        assert np.max(np.abs(p["phi"] - e["phi"])[mid]) < 1e-3 * d
    # the truncated loop is not quasi-periodic: the kink at the seam that periodic_loop removes
    e0, eL = (exact_loop(np.array([x]), 0.0, speed=C, gamma=GAM, center=S0) for x in (0.0, L))
    assert eL["phi"][0] - e0["phi"][0] - 2 * np.pi == pytest.approx(-8 * math.exp(-10.0), rel=1e-3)
    assert eL["vy"][0] - e0["vy"][0] == pytest.approx(8 * C * math.exp(-10.0), rel=1e-3)


def test_seam_speed_closed_form():
    # far from the loop the seam moves with the tails, vy ~ 4 c (exp(-d_ahead/gamma) - exp(-d_behind/gamma))
    v, t = seam_speed_max(T, speed=C, gamma=GAM, center=S0, period=L)
    assert t == T
    d_ahead, d_behind = L - S0 - C * T, S0 + C * T
    assert v == pytest.approx(4 * C * (math.exp(-d_ahead / GAM) - math.exp(-d_behind / GAM)), rel=1e-5)
    # the top of the loop (material speed 2c) reaches the seam at t = (L - s0)/c = 80
    v, t = seam_speed_max(120.0, speed=C, gamma=GAM, center=S0, period=L)
    assert v == pytest.approx(2 * C, rel=1e-9) and t == pytest.approx(80.0, abs=1e-4)


def test_max_tip_speed_includes_the_ends_of_the_run():
    """A tip speed still rising when the run stops peaks at t_end, half a step after the last sample."""
    g = build_grid(case="III", length=10.0, n_edges=10, courant=0.5, delta_nodes=np.ones(11),
                   delta_edges=np.ones(10))
    th = (np.arange(20) + 0.5) * g.tau
    for f, t_max in ((lambda t: 1.0 + 0.3 * t, 20 * g.tau), (lambda t: 2.0 - 0.3 * t, 0.0),
                     (lambda t: 1.0 - (t - 4.0) ** 2, 4.0)):
        run = WhipRun(status=None, message="", grid=g, steps=19, series={"tip_speed": f(th), "t_half": th})
        assert run.time_of_max_tip_speed == pytest.approx(t_max, abs=0.5 * g.tau)
        assert run.max_tip_speed == pytest.approx(f(t_max), abs=1e-12 if t_max != 4.0 else (0.5 * g.tau) ** 2)


@pytest.fixture(scope="module")
def solver_runs():
    return {N: simulate(rod=Rod(length=L), case="I", duration=T, n_frames=0,
                        initial=TravellingLoop(speed=C, gamma=GAM, center=S0), numerics=Numerics(n_segments=N))
            for N in NS}


def test_seam_speed_history_converges_at_second_order(solver_runs):
    """The whole tip (seam) speed history against the periodic loop. With the truncated loop as initial
    data this error was 1.1e-4 ... 1.6e-4 at N = 80 ... 640 and grew with N (the seam kink)."""
    errs = []
    for N in NS:
        r = solver_runs[N]
        assert r.status.value == "ok"
        ex = periodic_loop(np.zeros_like(r["t_half"]), r["t_half"], speed=C, gamma=GAM, center=S0, period=L)
        errs.append(float(np.max(np.abs(r["tip_speed"] - np.hypot(ex["vx"], ex["vy"])))))
    assert min(orders(errs)) > 1.8, errs        # measured 2.08, 2.01, 2.00
    assert errs[-1] < 1e-6, errs                # measured 6.5e-7 (N = 320), 0.05 % of the final speed


@pytest.fixture(scope="module")
def backend_metrics(tmp_path_factory):
    out = {}
    for N in NS:
        res = backend.run(load_scene("whip-loop", {"whip.n_segments": N}), tmp_path_factory.mktemp(f"n{N}"))
        assert res.status.value == "ok", res.message
        out[N] = res.metrics
    return out


def test_reported_tip_speed_metrics_converge_at_second_order(backend_metrics):
    m = backend_metrics
    exact = m[NS[0]]["max_tip_speed_exact"]
    assert exact == pytest.approx(seam_speed_max(T, speed=C, gamma=GAM, center=S0, period=L)[0], rel=1e-9)
    for k, scale in (("max_tip_speed", 1.0), ("sigma", 1.0 / (2 * C)), ("max_tip_speed_m_s", 220.0)):
        errs = [abs(m[N][k] - scale * exact) / (scale * exact) for N in NS]
        assert min(orders(errs)) > 1.8, (k, errs)     # measured 2.11, 2.03, 2.00
        assert errs[-1] < 1e-3, (k, errs)             # measured 5.5e-4 at N = 320
        assert errs[1] < 1e-2, (k, errs)              # measured 9.0e-3 at N = 80 (h = gamma/4)
    for N in NS:
        assert m[N]["time_of_max_tip_speed_s"] == pytest.approx(5e-4, rel=1e-9)   # still rising at the end


def test_reported_loop_speed_and_energy_converge_at_second_order(backend_metrics):
    m = backend_metrics
    e_speed = [abs(m[N]["loop_speed_measured"] - C) / C for N in NS]
    assert min(orders(e_speed)) > 1.8, e_speed        # measured 2.30, 2.14, 2.03
    assert e_speed[-1] < 3e-5, e_speed                # measured 1.2e-5 at N = 320
    e_energy = [abs(m[N]["energy_initial_J"] / m[N]["loop_energy_exact_J"] - 1) for N in NS]
    assert min(orders(e_energy)) > 1.8, e_energy      # O(h^2)
    assert e_energy[-1] < 3e-4, e_energy              # measured 2.0e-4 at N = 320
    for N in NS:
        assert m[N]["energy_drift_rel"] < 1e-10       # measured 2e-13 ... 7e-13


def test_clamped_handle_initial_energy_converges_at_second_order():
    """whip-crack geometry (case III, L = 400, gamma = 40, loop at mid-rod): the loop's tail makes
    phi(0) = 0.027 rad against the clamp; without the reflected-tail offset that kink adds about
    phi(0)^2 / h to the energy and the initial energy drifts up with N (differences -5.3e-3, -6.5e-4,
    +1.1e-3 at N = 200 ... 1600)."""
    from solvers.whip import clamp_offset
    lp = dict(speed=0.5, gamma=40.0, center=200.0)
    assert clamp_offset(np.array([0.0]), **lp)[0] == pytest.approx(exact_loop(np.array([0.0]), 0.0, **lp)["phi"][0])
    e0 = []
    for N in (200, 400, 800, 1600):
        r = simulate(rod=Rod(length=400.0), case="III", duration=1.0, initial=TravellingLoop(**lp),
                     numerics=Numerics(n_segments=N), n_frames=0)
        assert r.status.value == "ok"
        e0.append(float(r["energy"][0]))
    d = np.diff(e0)
    assert np.all(d < 0), e0                              # monotone, as O(h^2) from one side
    assert min(math.log2(a / b) for a, b in zip(d[:-1], d[1:])) > 1.8, e0   # measured 1.99, 1.97

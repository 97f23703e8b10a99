"""Modelling shortcuts of the DER (solvers/der/quasistatic.py): planar mode and quasi-static steps.

Tolerances are stated per test; measured values are in solvers/der/NOTES.md ("Shortcuts").
"""
import dataclasses

import numpy as np
import pytest

from coilbench.backends import der as B
from coilbench.scene import load_scene
from coilbench.schema import ConfigError
from solvers.der import (Constraints, Environment, Loads, NewtonSettings, RodMaterial, solve_static,
                         straight_rod)
from solvers.der.belt import BeltParams, BeltSimulation
from solvers.der.errors import DERParameterError
from solvers.der.quasistatic import check_planar_belt, planar_constraints, static_step

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)


@pytest.mark.parametrize("over", [{}, {"cantilever.load": "end-moment", "cantilever.end_moment": 2e-4},
                                  {"cantilever.load": "tip-force", "cantilever.tip_force": 2e-4}])
def test_planar_cantilever_equals_full(over):
    """Planar (y and angles held) against the full 3-D cantilever: tip to 1e-10 relative, nodes to 1e-10 L.
    The end-moment case bends the 1 cm rod by 0.2 rad per cm of EI/M (large deflection)."""
    full = B.run_cantilever(load_scene("cantilever", over))
    pl = B.run_cantilever(load_scene("cantilever", {**over, "run.planar": True}))
    assert full.status.value == pl.status.value == "ok"
    L = 0.01
    assert abs(full.positions[-1, 2]) > 1e-6 * L  # the rod does deflect
    assert np.max(np.abs(pl.positions - full.positions)) < 1e-10 * L
    assert pl.metrics["tip_deflection_m"] == pytest.approx(full.metrics["tip_deflection_m"], rel=1e-10)
    assert np.all(pl.positions[:, 1] == 0.0)


def test_planar_holds_out_of_plane_dofs():
    """Planar mode is a constraint, not a label: a lateral (y) tip force deflects the free rod but not the planar
    one (y held exactly where it was)."""
    rod = straight_rod([0, 0, 0], [1, 0, 0], 0.1, 20, material=MAT, clamp_offset=True, d1=[0, 0, 1])
    f = np.zeros((rod.n_nodes, 3))
    f[-1, 1] = 1e-5
    s = NewtonSettings(force_tol=1e-10, max_iter=200)
    res = {}
    for planar in (False, True):
        r = straight_rod([0, 0, 0], [1, 0, 0], 0.1, 20, material=MAT, clamp_offset=True, d1=[0, 0, 1])
        c = Constraints.for_rod(r)
        c.clamp_start(r)
        st = s
        if planar:
            c, st = planar_constraints(r, c, s)
            assert not st.twist
        rep = solve_static(r, constraints=c, env=Environment(gravity=9.81), settings=st, loads=Loads(force=f))
        assert rep.status.value == "converged"
        res[planar] = r.x.copy()
    # the free rod deflects sideways (linear P L^3/3EI = 0.5 mm; 0.22 mm measured with its own weight's sag)
    assert res[False][-1, 1] > 1e-4
    assert np.all(res[True][:, 1] == 0.0)


@pytest.mark.parametrize("tip_force", [1e-7, 1e-5])
def test_quasi_static_cantilever_equals_solve_static(tip_force):
    """One quasi-static step (inertia 0) of a 20-segment, 0.2 m cantilever from straight, under gravity and a tip
    force, lands on solve_static's equilibrium: nodes to 1e-9 L (both converge to the same force tolerance).
    1e-5 N is a large deflection (PL^3/3EI = 4 % of L plus the own weight's 7 %)."""
    L, n = 0.2, 20
    out = []
    for quasi in (False, True):
        rod = straight_rod([0, 0, 0], [1, 0, 0], L, n, material=MAT, clamp_offset=True, d1=[0, 0, 1])
        f = np.zeros((rod.n_nodes, 3))
        f[-1, 2] = -tip_force
        c = Constraints.for_rod(rod)
        c.clamp_start(rod)
        s = NewtonSettings(force_tol=1e-12, max_iter=400)
        env = Environment(gravity=9.81)
        if quasi:
            rep = static_step(rod, 0.1, constraints=c, env=env, settings=s, loads=Loads(force=f))
        else:
            rep = solve_static(rod, constraints=c, env=env, settings=s, loads=Loads(force=f))
        assert rep.status.value == "converged", rep.message
        out.append(rod.x.copy())
    assert abs(out[0][-1, 2]) > 1e-3 * L
    assert np.max(np.abs(out[1] - out[0])) < 1e-9 * L


def test_quasi_static_cantilever_backend_matches_closed_form():
    """run.quasi_static on the cantilever preset: tip within 0.05 % of q L^4/8EI (the full solve gives -0.021 %)
    and equal to the full solve to 1e-9 relative."""
    full = B.run_cantilever(load_scene("cantilever"))
    sc = load_scene("cantilever", {"run.quasi_static": True})
    qs = B.run_cantilever(sc)
    from coilbench.analysis import cantilever_analysis
    assert abs(cantilever_analysis(sc, qs.metrics["tip_deflection_m"])["tip_deflection_rel_error"]) < 5e-4
    assert qs.metrics["tip_deflection_m"] == pytest.approx(full.metrics["tip_deflection_m"], rel=1e-9)


def test_planar_belt_refused():
    msg = r"run.planar: needs belt.speed = deploy.speed = 0.023 m/s .*eps = 0.1304 > 0 .*got true with belt.speed = 0.02"
    with pytest.raises(ConfigError, match=msg):
        load_scene("belt-meander", {"run.planar": True, "run.perturbation": 0.0})
    with pytest.raises(ConfigError, match=r"run.planar: needs run.perturbation = 0"):
        load_scene("belt-meander", {"run.planar": True, "belt.speed": 0.023})
    with pytest.raises(ConfigError, match=r"run.quasi_static: only --backend der implements it"):
        from coilbench.schema.core import refuse_der_only
        refuse_der_only(load_scene("belt-meander", {"run.quasi_static": True}), "mujoco")
    # the solver refuses it too (at its first step)
    with pytest.raises(DERParameterError, match=r"planar: needs eps = \(v - vb\)/v = 0"):
        check_planar_belt(0.020, 0.023, 0.0)
    p = BeltParams(height=0.5, speed=0.023, belt_speed=0.02, dl=0.01, dt=0.01, perturbation=0.0, planar=True)
    with pytest.raises(DERParameterError, match=r"planar: needs eps"):
        BeltSimulation(MAT, p).advance()


def _heel_rms(a, b):
    """RMS distance [m] of the nodes counted from the nozzle down to the first belt contact of a."""
    a, b = a[::-1], b[::-1]
    low = np.flatnonzero(a[:, 2] <= 1.01 * MAT.radius)
    n = min(low[0] + 1 if low.size else a.shape[0], b.shape[0])
    return float(np.sqrt(np.mean(np.sum((a[:n] - b[:n]) ** 2, axis=1)))), n


def test_quasi_static_and_planar_belt_heel_match_dynamic():
    """belt eps = 0 (vb = v, no perturbation), dl = 0.01 = L_gb/3.3, started from the 'arc' initial shape (a heel
    tangent to the belt, short transient), 16 s: the quasi-static run at 10x the dynamic dt (v dt = dl/4.3) gives
    the heel of the dynamic run (dt = 0.01) to 3e-3 L_gb RMS (stated: about 2 Froude numbers v^2/(g L_gb) =
    1.6e-3, the size of the inertial forces it drops, relative to the weight; measured 7.5e-4 L_gb). The planar run
    (same dt) equals the full run to 1e-9 m (the full run stays in the x-z plane: y = 0 exactly).
    Not a weaker check hidden: from the vertical start, 4 s in (the column snapping into a heel, a dynamic
    event), the quasi-static heel is 1.9e-2 L_gb off, and this test would fail there (NOTES, Shortcuts)."""
    base = BeltParams(height=0.5, speed=0.023, belt_speed=0.023, dl=0.01, dt=0.01, stick_speed=1e-3,
                      perturbation=0.0, initial_shape="arc")
    T = 16.0
    runs = {}
    for name, kw in (("full", {}), ("planar", {"planar": True}), ("qs", {"quasi_static": True, "dt": 0.1})):
        sim = BeltSimulation(MAT, dataclasses.replace(base, **kw))
        r = sim.run(T)
        assert r.status.value == "ok", r.message
        runs[name] = sim
    full = runs["full"].rod.x
    assert np.max(full[:, 0]) > runs["full"].lgb  # a heel reaching more than L_gb ahead of the nozzle
    rms_qs, n = _heel_rms(full, runs["qs"].rod.x)
    assert n > 40
    assert rms_qs < 3e-3 * runs["full"].lgb
    rms_pl, _ = _heel_rms(full, runs["planar"].rod.x)
    assert rms_pl < 1e-9

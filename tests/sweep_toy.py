"""A synthetic backend for testing and benchmarking the sweep machinery: ``sweep-toy``.

It is NOT physics. It burns CPU for ``run.duration * CPU_S_PER_SIM_S`` seconds (busy work, so
parallel speed-ups are meaningful), then returns made-up metrics with known closed forms, so that
the sweep, store, figures and fits can be tested end to end without the DER:

* belt scenes: ``amplitude_bar = A0 sqrt(eps)``, ``wavelength_bar = A0 (C1 eps + C2)`` with
  ``A0 = lambda_0/C2`` and lambda_0 from :func:`toy_onset_wavelength` (Eqs. 4-8 with the paper's
  constants), ``decay_length_bar = 3 eps^-0.49``, ``pattern`` from fixed eps thresholds
  (:data:`TOY_BOUNDARIES`); at vb = 0 also ``coil_radius_bar`` (Eq. 3) and, for kappa_n_bar >= 0.3,
  ``inversion_length_bar = 0.9 H_bar``;
* cantilever scenes: ``tip_deflection_m = q L^4 / (8 EI)``.

Failure injection through ``run.seed``: 13 fails the first time in a folder and succeeds on the retry;
14 always returns FAILED; 15 raises an exception. With ``run.initial_state`` (hysteresis mode: the previous
run's final_state.npz) the metric ``chain_depth`` is the previous run's (read from the summary.json beside it)
plus one, so tests can check that each run starts from the last.

The tests register it (and :mod:`sweep_toy_stateless`) through ``COILBENCH_BACKENDS`` (tests/conftest.py), the
registry's plugin variable; the sweep engine ships the registry entry to its workers.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from solvers import scales

from coilbench.result import RunResult, Status

NAME = "sweep-toy"
SYNTHETIC = True  # figures drawn from its runs say so
DESCRIPTION = "synthetic backend for sweep tests (not physics)"
SCENE_KINDS = ("cantilever", "belt")
INITIAL_STATE_KINDS = ("belt",)
CPU_S_PER_SIM_S = 0.01
TOY_D1, TOY_BETA, TOY_C1, TOY_C2 = 1.22, 7.14, -2.48, 3.20
# pattern = the first name whose upper eps bound exceeds eps (bounds off the usual grids' points)
TOY_BOUNDARIES = ((0.0, "straight"), (0.32, "meandering"), (0.47, "stretched coiling"),
                  (0.62, "alternating loops"), (0.93, "translated coiling"), (1.01, "static coiling"))


def available() -> str | None:
    return None


def burn(seconds: float) -> int:
    """Busy CPU work for about ``seconds`` of process CPU time; returns the iteration count."""
    t_end = time.process_time() + seconds
    n = 0
    x = 0.0
    while time.process_time() < t_end:
        for i in range(2000):
            x += math.sin(i * 1e-3)
        n += 1
    return n


TOY_TAU_C, TOY_TAU_A = 3.0, 0.49
TOY_B1, TOY_B2 = 1.76, 11.2
TOY_LINV_SLOPE = 0.9


def toy_onset_wavelength(h_bar: float, kappa_n_bar: float) -> float:
    """lambda_0 = D1 ln H_bar + beta below kappa_c, -B1^2 kappa + B2 above (Eqs. 6-8, continuous)."""
    lam00 = TOY_D1 * math.log(h_bar) + TOY_BETA
    return min(lam00, -TOY_B1 ** 2 * kappa_n_bar + TOY_B2) if kappa_n_bar > 0 else lam00


def toy_pattern(eps: float) -> str:
    if eps <= 0.0:
        return "straight"
    for hi, name in TOY_BOUNDARIES[1:]:
        if eps < hi:
            return name
    return "static coiling"


def run(scene, out_dir, *, recorder=None, progress=None) -> RunResult:
    p = scene.params
    initial_state = p.get("run.initial_state")
    out_dir = Path(out_dir)
    with (out_dir / "toy_runs.log").open("a") as fh:  # one line per execution: tests count re-runs
        fh.write(f"{time.time():.6f}\n")
    seed = p.get("run.seed", 0)
    if seed == 15:
        raise RuntimeError("sweep-toy: injected exception (run.seed = 15)")
    marker = out_dir / "toy_failed_once"
    if seed == 13 and not marker.exists():
        marker.write_text("1")
        return RunResult(status=Status.FAILED, message="sweep-toy: injected first-attempt failure (run.seed = 13)")
    if seed == 14:
        return RunResult(status=Status.FAILED, message="sweep-toy: injected permanent failure (run.seed = 14)")
    burn(p["run.duration"] * CPU_S_PER_SIM_S)
    d = scene.derived()
    metrics: dict = {}
    if scene.kind == "belt":
        eps, hbar, kn = d["epsilon"], d["H_bar"], d["kappa_n_bar"]
        lam0 = toy_onset_wavelength(hbar, kn)
        a0 = lam0 / TOY_C2
        metrics.update(pattern=toy_pattern(eps), amplitude_bar=a0 * math.sqrt(max(eps, 0.0)),
                       wavelength_bar=a0 * (TOY_C1 * eps + TOY_C2))
        if eps > 0:
            metrics["decay_length_bar"] = TOY_TAU_C * eps ** (-TOY_TAU_A)
        if p["belt.speed"] == 0.0:
            from solvers.closed_forms import coil_radius_eq3
            metrics["coil_radius_bar"] = float(coil_radius_eq3(kn)[0])
            if kn >= 0.3:
                metrics["inversion_length_bar"] = TOY_LINV_SLOPE * hbar
    else:
        q = p["rod.density"] * math.pi * p["rod.radius"] ** 2 * p["run.gravity"]
        metrics["tip_deflection_m"] = q * p["rod.length"] ** 4 / (8 * scales.bending_stiffness(p["rod.radius"], p["rod.young"]))
    depth = 0
    if initial_state is not None:
        prev = json.loads((Path(initial_state).parent / "summary.json").read_text())
        depth = int(prev["metrics"].get("chain_depth", 0)) + 1
        metrics["initial_state_from"] = str(initial_state)
    metrics["chain_depth"] = depth
    if progress is not None:
        progress(1.0, "done")
    pos = np.zeros((3, 3))
    pos[:, 0] = [0.0, 0.5, 1.0]
    return RunResult(status=Status.OK, message="sweep-toy: synthetic result", metrics=metrics,
                     sim_time_s=p["run.duration"], steps=1, positions=pos)

"""Run a resolved scene (:class:`~coilbench.mujoco.settings.MujocoSettings`) in MuJoCo 4.x and package the outcome
as a :class:`coilbench.result.RunResult`."""
from __future__ import annotations

import math

import numpy as np

from ..result import RunResult, Status
from ..patterns.metrics import resample_polyline
from .settings import MujocoSettings

HEEL_SAMPLES = 50          # points per heel snapshot (resampled by arclength)
DIVERGED_STRAIN = 0.2      # an edge strain above this means the constraints have failed


class BeltRun:
    """A belt run in progress: the simulation, the recorded series and the stop condition.

    :meth:`advance` takes up to n steps (False once the run has ended: the duration reached, a divergence, the
    held rod exhausted); :meth:`result` packages what was computed. :func:`run_belt` is ``advance`` to the end;
    a benchmark can interleave several runs step for step and still get each one's RunResult. ``sim_class``: the
    simulation (default :class:`coilbench.mujoco.belt.BeltSim`, the 4.x flexcomp rod; the 3.x cable's is
    :class:`coilbench.mujoco.cable.CableBeltSim`)."""

    def __init__(self, s: MujocoSettings, *, recorder=None, progress=None, sim_class=None):
        from .belt import BeltSim
        self.s, self.recorder, self.progress = s, recorder, progress
        self.sim = (sim_class or BeltSim).build(s)
        self.n_steps = int(math.ceil(s.duration / s.timestep - 1e-9))
        self.snap_every = max(1, int(round(1.0 / s.timestep)))     # heel snapshots once per simulated second
        self.ser = {k: [] for k in ("t", "contact_x", "contact_y", "contact_arclength", "heel_twist",
                                    "clamp_height", "fed_length", "max_strain")}
        self.heel_t, self.heel = [], []
        self.status, self.message = Status.OK, f"ran {s.duration:g} s of simulated time"
        self.worst_strain = 0.0
        self.k = 0
        self.done = False
        if recorder is not None:
            recorder.text("mujoco_settings", repr(s))

    def advance(self, n: int | None = None) -> bool:
        """Take up to ``n`` steps (None: to the end). Returns False once the run has ended."""
        sim, s, ser, recorder = self.sim, self.s, self.ser, self.recorder
        stop = self.n_steps if n is None else min(self.n_steps, self.k + n)
        while not self.done and self.k < stop:
            self.k = k = self.k + 1
            if sim.held_exhausted():
                self._end(Status.FAILED, f"held rod exhausted at t = {sim.t:.4g} s (step {k})")
                break
            sim.step()
            if sim.failure:
                self._end(Status.DIVERGED, sim.failure)
                break
            need = (k % s.record_stride == 0) or k == self.n_steps
            rec = recorder is not None and recorder.wants(k)
            if not (need or rec or k % self.snap_every == 0):
                continue
            x = sim.positions()
            if not np.all(np.isfinite(x)):
                self._end(Status.DIVERGED, f"non-finite state at step {k}, t = {sim.t:.4g} s, largest strain before: "
                          f"{self.worst_strain:.3g}; reduce mujoco.timestep or numerics.dt")
                break
            strain = sim.max_strain(x)
            self.worst_strain = max(self.worst_strain, strain)
            if strain > DIVERGED_STRAIN:
                self._end(Status.DIVERGED, f"edge strain {strain:.3g} > {DIVERGED_STRAIN} at step {k}, t = {sim.t:.4g} "
                          "s: the inextensibility constraints failed; reduce mujoco.timestep or raise "
                          "mujoco.edge_stiffness")
                break
            ic = sim.contact_index(x)
            if need:
                ser["t"].append(sim.t)
                ser["contact_x"].append(x[ic, 0] if ic >= 0 else np.nan)
                ser["contact_y"].append(x[ic, 1] if ic >= 0 else np.nan)
                ser["contact_arclength"].append((sim.i_low - ic) * sim.dl if ic >= 0 else np.nan)
                ser["heel_twist"].append(sim.heel_twist())
                ser["clamp_height"].append(sim.clamp_height())
                ser["fed_length"].append(sim.fed_length())
                ser["max_strain"].append(strain)
            if k % self.snap_every == 0 and ic >= 0:
                self.heel_t.append(sim.t)
                self.heel.append(resample_polyline(sim.heel(x), HEEL_SAMPLES))
            if rec:
                recorder.rod(k, sim.t, x)
                recorder.points(k, sim.t, "nozzle", np.array([[0.0, 0.0, sim.H]]))
                if ic >= 0:
                    recorder.points(k, sim.t, "contact", x[ic][None, :])
                recorder.trace(k, sim.t, sim.trace(x))
                recorder.scalars(k, sim.t, "mujoco", {"heel_twist": sim.heel_twist(), "max_strain": strain})
            if self.progress is not None and need:
                self.progress(k / self.n_steps, f"t={sim.t:.2f}s contact@{ic}")
        if self.k >= self.n_steps:
            self.done = True
        return not self.done

    def _end(self, status: Status, message: str) -> None:
        self.status, self.message, self.done = status, message, True

    def result(self) -> RunResult:
        """The run's RunResult (of what has been computed so far). extra["model_xml"]: the last model's MJCF."""
        sim, s, ser = self.sim, self.s, self.ser
        x = sim.positions()
        if not np.all(np.isfinite(x)):
            x = None
        series = {k: np.nan_to_num(np.asarray(v, dtype=float), nan=0.0) for k, v in ser.items()}
        series["has_contact"] = np.isfinite(np.asarray(ser["contact_x"], dtype=float)).astype(float)
        if self.heel:
            series["heel_t"] = np.asarray(self.heel_t)
            series["heel"] = np.asarray(self.heel)
        trace = sim.trace(x) if x is not None else None
        tt = np.asarray(ser["t"])
        late = tt >= 0.5 * sim.t
        cx = np.asarray(ser["contact_x"], dtype=float)
        cy = np.asarray(ser["contact_y"], dtype=float)
        ok = late & np.isfinite(cx)
        fed_err = np.asarray(ser["fed_length"]) - (sim.layout.i_nozzle * sim.dl + s.feed_speed * tt)
        clamp = np.asarray(ser["clamp_height"]) - sim.H
        metrics = {
            "n_nodes": sim.n_total, "n_free_final": sim.i_low, "n_removed_final": sim.n_removed,
            "n_removed_slipping": sim.n_removed_slipping, "model_nodes_final": sim.idx.n_nodes,
            "model_nodes_max": sim.model_nodes_max, "rebuilds": sim.rebuilds,
            "timestep_s": s.timestep, "dl_m": s.dl, "contacts_final": int(sim.d.ncon), "constraint_rows_final": int(sim.d.nefc),
            "step_cost_ms": 1e3 * sim.wall_step_s / max(sim.steps, 1),
            "rebuild_cost_s": sim.wall_rebuild_s,
            "cost_per_sim_second_s": (sim.wall_step_s + sim.wall_rebuild_s) / max(sim.t, 1e-12),
            "max_strain": self.worst_strain,
            "contact_x_mean_m": float(np.mean(cx[ok])) if ok.any() else None,
            "contact_y_mean_m": float(np.mean(cy[ok])) if ok.any() else None,
            "contact_y_rms_m": float(np.sqrt(np.mean(cy[ok] ** 2))) if ok.any() else None,
            "contact_distance_mean_m": float(np.mean(np.hypot(cx[ok], cy[ok]))) if ok.any() else None,
            "heel_twist_final_rad": sim.heel_twist(),
            "heel_twist_rms_rad": float(np.sqrt(np.mean(np.asarray(ser["heel_twist"])[late] ** 2))) if late.any() else None,
            "fed_length_error_max_m": float(np.max(np.abs(fed_err))) if len(fed_err) else None,
            "nozzle_height_error_max_m": float(np.max(np.abs(clamp))) if len(clamp) else None,
            "nozzle_height_error_mean_m": float(np.mean(clamp)) if len(clamp) else None,
            "friction_model": f"coulomb mu={s.friction:g} (the DER's belt.friction={s.der_friction!r} has no "
                              "MuJoCo equivalent)" if s.der_friction == "none" else f"coulomb mu={s.friction:g}",
            "trace_points": 0 if trace is None else len(trace),
        }
        if getattr(sim, "switches", None):
            from ..schema.core import schedule_metrics
            sw = sim.switches
            metrics.update(schedule_metrics([w[0] for w in sw], [w[2] for w in sw], [w[3] for w in sw]))
        return RunResult(status=self.status, message=self.message, metrics=metrics, sim_time_s=sim.t, steps=sim.steps,
                         positions=x, twist=sim.twist() if x is not None else None, trace=trace,
                         series=series, extra={"settings": s.describe(), "model_xml": sim.xml})


def run_belt(s: MujocoSettings, *, recorder=None, progress=None) -> RunResult:
    """Run the belt scene (:class:`BeltRun` to the end). extra["model_xml"] holds the last model's MJCF text."""
    run = BeltRun(s, recorder=recorder, progress=progress)
    run.advance()
    return run.result()


def run_cantilever_result(s: MujocoSettings, *, recorder=None, progress=None) -> RunResult:
    """Relax the cantilever to its static sag; the closed form and its error are added by the analysis step
    (:func:`coilbench.analysis.cantilever_analysis`)."""
    from .cantilever import run_cantilever
    r = run_cantilever(s, recorder=recorder, progress=progress)
    if not r["finite"]:
        return RunResult(status=Status.DIVERGED, message=f"non-finite state after {r['steps']} steps; reduce "
                         "mujoco.timestep", steps=r["steps"], sim_time_s=r["t"])
    msg = (f"static sag reached at t = {r['t']:.4g} s" if r["settled"] else
           f"not settled within run.duration = {s.duration:g} s (tip still moving)")
    metrics = {k: r[k] for k in ("tip_deflection_m", "tip_x_m", "max_strain", "n_nodes", "settled")}
    metrics["timestep_s"] = s.timestep
    metrics["dl_m"] = s.dl
    metrics["step_cost_ms"] = 1e3 * r["wall_step_s"] / max(r["steps"], 1)
    metrics["cost_per_sim_second_s"] = r["wall_step_s"] / max(r["t"], 1e-12)
    return RunResult(status=Status.OK, message=msg, metrics=metrics, sim_time_s=r["t"], steps=r["steps"],
                     positions=r["positions"], twist=r["twist"], series=r["series"],
                     extra={"settings": s.describe(), "model_xml": r["xml"]})

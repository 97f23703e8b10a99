"""One road for a run: scene -> backend -> :class:`~coilbench.result.RunResult` -> analysis -> outputs.

:func:`run_scene` is the only place a run is executed; the CLI, the Python API (:func:`coilbench.run`), the
cross-check, sweeps, stability probes, the speed/accuracy ladders and the tools all call it. It

1. checks the output folder (and the recording path) before any work (:mod:`coilbench.paths`);
2. loads the backend, which resolves the scene into its own frozen settings and runs it;
3. turns an unexpected exception into a ``failed`` status, so that what was computed is still written;
4. adds the backend-independent metrics of :func:`coilbench.analysis.analyse`;
5. writes the outputs together (:func:`coilbench.result.write_outputs`) and returns a :class:`Run`.
"""
from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .result import RunResult, Status
from .schema import ConfigError

__all__ = ["Run", "run_scene", "default_out_dir"]


def default_out_dir(scene_name: str, backend: str) -> Path:
    """``runs/SCENE-BACKEND`` below the current folder: where a run writes when no folder is given."""
    return Path("runs") / f"{scene_name}-{backend}"


@dataclass(frozen=True)
class Run:
    """A finished run: the backend's result with the analysis metrics, and what was written.

    status: "ok", "diverged" or "failed"; message: how the run ended (for a diverged run: the step, the time
    and what to change). metrics: scalar results (SI units, or over L_gb for "_bar" keys).
    positions: final node positions (n_nodes, 3) [m] or None; twist: final twist per edge (n_edges,) [rad] or
    None; trace: deposited centreline in the belt frame (n, 2) [m] or None; series: named time series
    (name -> 1-D array; ``t`` [s] is the common time base where present).
    summary: the content of ``summary.json``; out_dir: the folder written; files: name -> path written.
    """
    scene: Any
    backend: str
    result: RunResult
    summary: dict
    out_dir: Path

    @property
    def status(self) -> str:
        return self.result.status.value

    @property
    def message(self) -> str:
        return self.result.message

    @property
    def metrics(self) -> dict:
        return self.result.metrics

    @property
    def positions(self):
        return self.result.positions

    @property
    def twist(self):
        return self.result.twist

    @property
    def trace(self):
        return self.result.trace

    @property
    def series(self) -> dict:
        return self.result.series

    @property
    def files(self) -> dict:
        return self.summary.get("files", {})

    @property
    def ok(self) -> bool:
        return self.result.status is Status.OK

    def __repr__(self) -> str:
        return f"Run({self.scene.name!r}, backend={self.backend!r}, status={self.status!r}, out_dir={str(self.out_dir)!r})"


def run_scene(scene, backend: str | None, out_dir, *, record=None, record_options=None, recorder=None,
              quiet: bool = False, progress=None) -> Run:
    """Run ``scene`` on ``backend`` (None: the scene's own) and write its outputs into ``out_dir``.

    record: path of a rerun ``.rrd`` recording to write, or None. record_options: a
    :class:`coilbench.rerun_sink.RecordOptions`. recorder: a sink object instead of ``record`` (e.g. a probe,
    see :mod:`coilbench.record`). quiet: no progress output. progress: a ``progress(fraction, text)`` callable
    instead of the default progress display.
    Bad input (scene, backend, paths) raises :class:`~coilbench.schema.ConfigError` before any work.
    """
    from .analysis import analyse
    from .backends import load_backend
    from .paths import check_out_dir, check_record_path
    from .result import write_outputs
    backend = backend or scene.backend
    out_dir = check_out_dir(out_dir, "--out")
    if record is not None:
        record = check_record_path(record)
    mod = load_backend(backend, scene.kind)
    if hasattr(mod, "check"):
        mod.check(scene)  # backend-specific refusals, before any work
    if recorder is None and record is not None:
        from .record import make_recorder
        recorder = make_recorder(record, scene=scene, backend=backend, options=record_options)
    if progress is None:
        from .progress import Progress
        progress = Progress(f"{scene.name}/{backend}", quiet=quiet)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    result = None
    try:
        result = mod.run(scene, out_dir, recorder=recorder, progress=progress)
    except ConfigError:
        raise
    except Exception as exc:  # never lose the summary: report the failure as a status
        result = RunResult(status=Status.FAILED, message=f"{type(exc).__name__}: {exc}",
                           extra={"traceback": traceback.format_exc()})
    finally:
        if recorder is not None:
            if result is not None:
                recorder.finish(result)  # the final state and the run's status, metrics
            recorder.close()
    wall = time.perf_counter() - t0
    if recorder is not None and getattr(recorder, "path", None) is not None:
        result.files["recording"] = str(recorder.path)
    result.metrics.update(analyse(scene, result))
    summary = write_outputs(out_dir, scene=scene, backend=backend, result=result, wall_time_s=wall)
    return Run(scene=scene, backend=backend, result=result, summary=summary, out_dir=out_dir)

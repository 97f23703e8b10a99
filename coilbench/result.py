"""The result every backend returns, and how it is written to an output folder."""
from __future__ import annotations

import enum
import io
import json
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


class Status(str, enum.Enum):
    OK = "ok"                # ran to the end
    DIVERGED = "diverged"    # stopped: the solver could not continue (results so far are kept)
    FAILED = "failed"        # stopped for another reason (results so far are kept)


@dataclass
class RunResult:
    """What a backend returns.

    status/message: how the run ended. metrics: scalar results (JSON-serialisable).
    sim_time_s [s], steps: simulated time reached and steps taken.
    positions: final node positions, shape (n_nodes, 3) [m], or None.
    twist: final twist angle per edge, shape (n_edges,) [rad], or None.
    trace: deposited centreline in the belt frame, shape (n, 2) [m], in deposition order, or None.
    series: named time series saved beside the summary as series.npz; each value an array.
    files: extra files the backend wrote (name -> path), listed in summary.json.
    extra: anything else; extra["final_state"] (name -> array) is added to final_state.npz.
    """
    status: Status
    message: str
    metrics: dict[str, Any] = field(default_factory=dict)
    sim_time_s: float = 0.0
    steps: int = 0
    positions: np.ndarray | None = None
    twist: np.ndarray | None = None
    trace: np.ndarray | None = None
    series: dict[str, np.ndarray] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.floating,)):
        v = float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, float) and not np.isfinite(v):
        return None  # JSON has no NaN/inf; a null metric means "not computed"
    if isinstance(v, enum.Enum):
        return v.value
    return v


def versions() -> dict[str, str]:
    import importlib.metadata as md
    out = {"python": platform.python_version()}
    for pkg in ("coilbench", "numpy", "scipy", "numba", "mujoco", "opencv-python-headless", "rerun-sdk"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


RUN_FILES = ("summary.json", "final_state.npz", "trace.csv", "trace.png", "series.npz")


def write_outputs(out_dir: Path, *, scene, backend: str, result: RunResult, wall_time_s: float) -> dict:
    """Write summary.json, final_state.npz, trace.csv (+ trace.png) and series.npz; return the summary.

    Each file is written atomically, summary.json last. Files of an earlier run in the same folder that this run
    does not rewrite (the ones its summary.json lists, and the standard outputs) are removed, so the folder never
    mixes two runs."""
    from .paths import remove_stale, save_npz, write_json, write_text
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    old_files = [str(out_dir / f) for f in RUN_FILES]
    try:
        old = json.loads((out_dir / "summary.json").read_text())
        old_files += [str(f) for f in (old.get("files") or {}).values() if isinstance(f, str)]
    except (OSError, ValueError, AttributeError):
        pass
    files = dict(result.files)
    if result.positions is not None:
        arrays = {"positions": np.asarray(result.positions, dtype=float)}
        if result.twist is not None:
            arrays["twist"] = np.asarray(result.twist, dtype=float)
        arrays.update(result.extra.get("final_state", {}))  # a backend's full state (e.g. DER belt: der_belt.*)
        files["final_state"] = str(save_npz(out_dir / "final_state.npz", **arrays))
    if result.trace is not None:
        tr = np.asarray(result.trace, dtype=float).reshape(-1, 2)
        buf = io.StringIO()
        np.savetxt(buf, tr, delimiter=",", header="x_m,y_m", comments="", fmt="%.9e")
        files["trace"] = str(write_text(out_dir / "trace.csv", buf.getvalue()))
        try:
            from .plots import plot_trace
            plot_trace(tr, out_dir / "trace.png", title=f"{scene.name} ({backend})", lgb=scene.derived()["Lgb_m"])
            files["trace_png"] = str(out_dir / "trace.png")
        except Exception as exc:  # a plotting failure must never lose results
            files["trace_png_error"] = repr(exc)
    if result.series:
        files["series"] = str(save_npz(out_dir / "series.npz", **{k: np.asarray(v) for k, v in result.series.items()}))
    summary = {
        "scene": scene.name,
        "kind": scene.kind,
        "backend": backend,
        "params": scene.params,
        "derived": scene.derived(),
        "metrics": result.metrics,
        "status": result.status,
        "message": result.message,
        "wall_time_s": wall_time_s,
        "sim_time_s": result.sim_time_s,
        "steps": result.steps,
        "files": files,
        "versions": versions(),
    }
    summary = _jsonable(summary)
    keep = [f for k, f in files.items() if not k.endswith("_error")] + [str(out_dir / "summary.json")]
    remove_stale(out_dir, old_files, keep)
    write_json(out_dir / "summary.json", summary)
    return summary

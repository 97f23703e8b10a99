"""Speed/accuracy trade: run one scene at a ladder of fidelity levels and compare.

Each level is a set of ``--set`` overrides. Every level runs in its own child process
(``python -m coilbench run``), so the wall time (the run's own ``wall_time_s``, which
excludes start-up) and the peak memory (the child's maximum resident set size) of each
level are measured separately and side by side.

Errors: for every numeric metric, the relative difference to the reference level
(the finest, i.e. the last level), ``|m - m_ref| / |m_ref|``. Where a backend reports a
closed form beside a metric (``X`` and ``X_theory``), the error of ``X`` is measured
against ``X_theory`` instead, for every level including the finest. Categorical metrics
(``pattern``) count as an error of 0 when equal to the reference and 1 otherwise.

Ladders: a backend may define ``fidelity_levels(scene, n) -> list[dict]`` (coarse to
fine). Otherwise the default ladder halves ``numerics.dl`` and ``numerics.dt`` from the
scene's values ``n - 1`` times (level 0 is the scene as given).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .schema import ConfigError


@dataclass
class LevelResult:
    index: int
    overrides: dict[str, Any]
    status: str
    wall_time_s: float
    peak_rss_mb: float
    metrics: dict[str, Any]
    errors: dict[str, float] = field(default_factory=dict)
    out_dir: str = ""

    @property
    def max_error(self) -> float:
        vals = [v for v in self.errors.values() if v is not None and math.isfinite(v)]
        return max(vals) if vals else float("nan")


def default_levels(scene, n: int) -> list[dict[str, Any]]:
    from .backends import BACKENDS
    import importlib
    mod = importlib.import_module(BACKENDS[scene.backend][0]) if scene.backend in BACKENDS else None
    if mod is not None and hasattr(mod, "fidelity_levels"):
        return mod.fidelity_levels(scene, n)
    p = scene.params
    if "numerics.dl" not in p:
        raise ConfigError(f"--levels: scene kind '{scene.kind}' has no numerics.dl/numerics.dt and its backend "
                          "defines no fidelity ladder; give --levels explicitly")
    return [{"numerics.dl": p["numerics.dl"] / 2 ** i, "numerics.dt": p["numerics.dt"] / 2 ** i} for i in range(n)]


def parse_levels(text: str) -> list[dict[str, Any]]:
    """``"k1=v1,k2=v2;k1=v3,k2=v4"`` -> list of override dicts (coarse to fine)."""
    from .scene import parse_set
    levels = []
    for chunk in text.split(";"):
        chunk = chunk.strip()
        if chunk:
            levels.append(parse_set([s for s in chunk.split(",") if s.strip()]))
    if len(levels) < 2:
        raise ConfigError(f"--levels: need at least 2 levels separated by ';', got {text!r}")
    return levels


def parse_budget(text: str) -> float:
    t = text.strip()
    try:
        val = float(t[:-1]) / 100.0 if t.endswith("%") else float(t)
    except ValueError:
        raise ConfigError(f"--budget: must be a relative error such as 2% or 0.02 [-], got {text!r}") from None
    if not (math.isfinite(val) and val > 0):
        raise ConfigError(f"--budget: must be a finite number > 0 (e.g. 2%) [-], got {text!r}")
    return val


def _run_child(scene_spec: str, backend: str, overrides: dict[str, Any], out_dir: Path) -> tuple[dict, float]:
    from .scene import toml_value
    args = [sys.executable, "-m", "coilbench", "run", scene_spec, "--backend", backend, "--out", str(out_dir), "-q"]
    for k, v in overrides.items():
        args += ["--set", f"{k}={toml_value(v)}"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, rusage = os.wait4(proc.pid, 0)
    out, err = proc.stdout.read(), proc.stderr.read()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode == 2:
        raise ConfigError(f"level {overrides}: {err.strip()}")
    summ_path = out_dir / "summary.json"
    if not summ_path.exists():
        raise RuntimeError(f"level {overrides} wrote no summary (exit {proc.returncode}): {err[-2000:]}")
    peak_mb = rusage.ru_maxrss / 1024.0  # Linux: kilobytes
    return json.loads(summ_path.read_text()), peak_mb


def _errors(metrics: dict, ref: dict) -> dict[str, float]:
    errs: dict[str, float] = {}
    for k, v in metrics.items():
        if k.endswith("_theory") or isinstance(v, (list, dict)):
            continue
        theory = metrics.get(k + "_theory")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            target = theory if isinstance(theory, (int, float)) else ref.get(k)
            if isinstance(target, (int, float)) and not isinstance(target, bool) and target != 0:
                errs[k] = abs(v - target) / abs(target)
        elif isinstance(v, str):
            if k in ref:
                errs[k] = 0.0 if v == ref[k] else 1.0
    return errs


def run_tradeoff(scene_spec: str, backend: str | None, *, levels: list[dict] | None, n_levels: int,
                 base_overrides: dict, out_dir: Path, progress=None) -> list[LevelResult]:
    from .backends import check_backend
    from .scene import load_scene
    scene = load_scene(scene_spec, base_overrides)
    backend = backend or scene.backend
    check_backend(backend, scene.kind)
    scene = type(scene)(**{**scene.__dict__, "backend": backend})
    if levels is None:
        levels = default_levels(scene, n_levels)
    for lv in levels:  # validate every level before running any
        load_scene(scene_spec, {**base_overrides, **lv})
    results = []
    for i, lv in enumerate(levels):
        if progress:
            progress(i / len(levels), f"level {i + 1}/{len(levels)} {lv}")
        summ, peak = _run_child(scene_spec, backend, {**base_overrides, **lv}, out_dir / f"level{i}")
        results.append(LevelResult(index=i, overrides=lv, status=summ["status"], wall_time_s=summ["wall_time_s"],
                                   peak_rss_mb=peak, metrics=summ["metrics"], out_dir=str(out_dir / f"level{i}")))
    if progress:
        progress(1.0, "done")
    ref = results[-1].metrics
    for r in results:
        r.errors = _errors(r.metrics, ref)
    return results


def recommend(results: list[LevelResult], budget: float) -> LevelResult | None:
    ok = [r for r in results if r.status == "ok" and math.isfinite(r.max_error) and r.max_error <= budget]
    # the reference level has zero error by construction unless a closed form exists; prefer real levels
    return min(ok, key=lambda r: r.wall_time_s) if ok else None


def write_report(results: list[LevelResult], out_dir: Path, *, budget: float, title: str) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = sorted({k for r in results for k in r.errors})
    rec = recommend(results, budget)
    lines = [f"# Speed/accuracy trade: {title}", "",
             f"Reference: level {results[-1].index} (finest) or the closed form where the backend gives one. "
             f"Budget: {100 * budget:g}% max relative error.", "",
             "| level | overrides | status | wall [s] | peak RSS [MB] | max err | " + " | ".join(keys) + " |",
             "|" + "---|" * (6 + len(keys))]
    for r in results:
        ov = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.overrides.items())
        errs = " | ".join(f"{100 * r.errors[k]:.3g}%" if k in r.errors else "-" for k in keys)
        lines.append(f"| {r.index} | {ov} | {r.status} | {r.wall_time_s:.3g} | {r.peak_rss_mb:.0f} | "
                     f"{100 * r.max_error:.3g}% | {errs} |")
    lines.append("")
    lines.append(f"Recommended (cheapest within {100 * budget:g}%): " +
                 (f"level {rec.index} ({rec.overrides}), {rec.wall_time_s:.3g} s" if rec else "none within budget"))
    (out_dir / "tradeoff.md").write_text("\n".join(lines) + "\n")
    data = {"budget": budget, "recommended": rec.index if rec else None,
            "levels": [{**r.__dict__, "max_error": r.max_error} for r in results]}
    from .result import _jsonable
    (out_dir / "tradeoff.json").write_text(json.dumps(_jsonable(data), indent=2) + "\n")
    _pareto_png(results, out_dir / "tradeoff.png", budget=budget, title=title)
    return data


def _pareto_png(results, path: Path, *, budget: float, title: str) -> None:
    from .plots import plt
    fig, ax = plt.subplots(figsize=(6, 4.2))
    xs = [r.wall_time_s for r in results]
    ys = [max(r.max_error, 1e-16) if math.isfinite(r.max_error) else float("nan") for r in results]
    ax.loglog(xs, ys, "o-", color="k")
    for r, x, y in zip(results, xs, ys):
        ax.annotate(str(r.index), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.axhline(budget, color="r", ls="--", lw=0.8, label=f"budget {100 * budget:g}%")
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("max relative error [-]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_shortcuts(scene_spec: str, backend: str, shortcuts: list[dict], base_overrides: dict,
                  out_dir: Path) -> list[dict]:
    """Each shortcut as a pair (time saved, metric change) against the scene without it."""
    base, _ = _run_child(scene_spec, backend, base_overrides, out_dir / "baseline")
    rows = []
    for i, sc in enumerate(shortcuts):
        s, _ = _run_child(scene_spec, backend, {**base_overrides, **sc}, out_dir / f"shortcut{i}")
        errs = _errors(s["metrics"], base["metrics"])
        rows.append({"shortcut": sc, "status": s["status"], "wall_time_s": s["wall_time_s"],
                     "baseline_wall_time_s": base["wall_time_s"],
                     "time_saved_frac": 1 - s["wall_time_s"] / base["wall_time_s"] if base["wall_time_s"] else None,
                     "metric_change": errs})
    return rows

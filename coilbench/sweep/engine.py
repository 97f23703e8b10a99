"""Running a sweep on Dask distributed, writing each finished run to the store as it arrives.

The client process expands and validates every point, takes the store's lock, inserts the points,
and submits one Dask task per run (:func:`execute_point`, which calls :func:`coilbench.runner.run_scene`).
In hysteresis mode each run of a chain is submitted with the previous run's future as an argument,
so Dask itself sequences the chain and hands the previous result to the next run; chains run in
parallel. The run then continues from the previous run's state: the scene gets
``run.initial_state = PREV_OUT_DIR/final_state.npz`` (backends list the scene kinds they can continue in
``INITIAL_STATE_KINDS``; the DER continues belt runs with the saved clock, trace and contacts, at the new
belt speed). A backend without that hook restarts each run from scratch, and the report says so.
Only the client writes the store, one transaction per finished run.

``workers=0`` runs the points in this process with a plain loop (no Dask): for debugging and as the
reference of the overhead benchmark (tools/sweep_bench.py).
"""
from __future__ import annotations

import enum
import logging
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from ..schema import ConfigError
from .spec import Point, SweepSpec, _fmt_values, expand
from .store import FINISHED, MAX_ATTEMPTS, RETRYABLE, ResultStore


class SweepStatus(str, enum.Enum):
    COMPLETE = "complete"        # every point finished (ok or diverged)
    INCOMPLETE = "incomplete"    # some points failed after their retry
    INTERRUPTED = "interrupted"  # stopped early (Ctrl-C); re-run to resume


@dataclass(frozen=True, kw_only=True)
class SweepReport:
    """How a sweep call ended. counts: rows of this sweep by status after the call; ran: runs executed
    and recorded by this call; skipped: points already finished; adopted: runs found finished on disk but not yet in
    the store (recorded without re-running); wall_time_s [s]."""
    status: SweepStatus
    message: str
    counts: dict[str, int] = field(default_factory=dict)
    ran: int = 0
    skipped: int = 0
    adopted: int = 0
    exhausted: int = 0
    wall_time_s: float = 0.0
    restart_from_scratch: bool = False


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def out_root_for(store_path: Path, spec: SweepSpec) -> Path:
    if spec.out_root:
        return Path(spec.out_root)
    return store_path.with_name(store_path.stem + "-runs") / spec.name


# ------------------------------------------------------------------------------- worker side

def backend_supports_initial_state(backend: str, kind: str) -> bool:
    """True if the backend can continue a scene of this kind from run.initial_state (its module lists the
    kind in INITIAL_STATE_KINDS)."""
    from ..backends import load_backend
    mod = load_backend(backend, kind)
    return kind in tuple(getattr(mod, "INITIAL_STATE_KINDS", ()))


STATE_FILE = "final_state.npz"


def execute_point(task: dict, prev: dict | None = None) -> dict:
    """Run one sweep point (on a Dask worker, or in-process). Never raises; returns a result dict.

    task: scene, backend, overrides, out_dir, key, hysteresis (bool), chain_from (out_dir of an
    already finished previous run of the chain, or None), backend_entry (registry entry to install
    on the worker if the backend is not built in). prev: the result dict of the previous run of the
    chain when it ran in this same sweep call.
    """
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    base = {"key": task["key"], "out_dir": task["out_dir"], "worker": worker, "initial_state": None, "note": ""}
    try:
        from ..backends import BACKENDS
        if task.get("backend_entry") and task["backend"] not in BACKENDS:
            BACKENDS[task["backend"]] = tuple(task["backend_entry"])
        from ..runner import run_scene
        from ..scene import load_scene
        overrides = dict(task["overrides"])
        scene = load_scene(task["scene"], overrides)
        out = Path(task["out_dir"])
        out.mkdir(parents=True, exist_ok=True)
        old = out / "summary.json"
        if old.exists():  # a previous attempt's summary must never be mistaken for this one's
            old.replace(out / "summary.prev.json")
        initial = None
        if task.get("hysteresis"):
            src = task.get("chain_from")
            if prev is not None:
                src = prev["out_dir"] if prev.get("status") == "ok" else None
            if src is not None and not backend_supports_initial_state(task["backend"], scene.kind):
                base["note"] = (f"restart from scratch: backend '{task['backend']}' has no initial_state hook")
                src = None
            elif src is None and task.get("chain_pos"):
                base["note"] = "restart from scratch: the previous run of the chain did not finish ok"
            if src is not None:
                state_file = Path(src) / STATE_FILE
                if state_file.is_file():
                    initial = str(state_file)
                    overrides["run.initial_state"] = initial
                    scene = load_scene(task["scene"], overrides)
                else:
                    base["note"] = f"restart from scratch: the previous run left no {STATE_FILE} in {src}"
        base["initial_state"] = initial
        summary = run_scene(scene, task["backend"], out, quiet=True).summary
    except Exception as exc:  # the sweep must record the failure, not die
        import traceback
        base.update(status="error", message=f"{type(exc).__name__}: {exc}", summary=None,
                    traceback=traceback.format_exc(), dask_wall_s=time.perf_counter() - t0)
        return base
    keep = {k: summary.get(k) for k in ("metrics", "versions", "files", "wall_time_s", "sim_time_s", "steps")}
    msg = summary.get("message", "")
    if base["note"]:
        msg = f"{msg} [{base['note']}]"
    base.update(status=summary["status"], message=msg, summary=keep, dask_wall_s=time.perf_counter() - t0)
    return base


# ------------------------------------------------------------------------------- client side

def run_sweep(spec: SweepSpec, store_path: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, output: TextIO | None = None, quiet: bool = False,
              connect_timeout_s: float = 20.0) -> SweepReport:
    """Run (or resume) a sweep into the store at ``store_path``.

    workers: local Dask workers (default: the cores available; 0 = plain in-process loop);
    scheduler: address of an existing Dask scheduler (tcp://host:port), instead of a local cluster;
    output: where the progress bar goes (default stderr); connect_timeout_s [s]: how long to try to reach
    ``scheduler``. Raises ConfigError (bad spec, unavailable
    backend, store busy) before any run starts.
    """
    if workers is not None and scheduler is not None:
        raise ConfigError("--workers and --scheduler: give one of them, not both")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise ConfigError(f"--workers: must be an integer >= 0 (0 = no Dask, run in this process), got {workers!r}")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    from ..paths import check_out_file
    store_path = check_out_file(store_path, "--store")
    t_start = time.perf_counter()
    output = output if output is not None else sys.stderr
    points = expand(spec)
    from ..backends import BACKENDS, load_backend
    from ..scene import load_scene
    base_scene = load_scene(spec.scene)
    backend = spec.backend or base_scene.backend
    option = "sweep.backend" if spec.backend else f"{spec.scene}: scene.backend"
    mod = load_backend(backend, base_scene.kind, option)  # unavailable backend: refuse before any work
    check = getattr(mod, "check", None)  # the backend's own refusals (e.g. a time step it cannot take), up front
    if check is not None:
        for pt in points:
            try:
                check(load_scene(spec.scene, dict(pt.overrides)))
            except ConfigError as exc:
                raise ConfigError(f"point {pt.index} ({_fmt_values(pt.values)}): {exc}") from None
    if spec.mode == "hysteresis":
        supports = backend_supports_initial_state(backend, base_scene.kind)
    else:
        supports = True
    entry = BACKENDS[backend]
    builtin = entry[0].startswith("coilbench.backends.")

    store = ResultStore(store_path)
    try:
        store.lock(spec.name)
        out_root = out_root_for(store_path, spec)
        out_dirs = {pt.index: str((out_root / f"{pt.index:05d}-{pt.key[:8]}").resolve()) for pt in points}

        def row_data(pt: Point):
            sc = load_scene(spec.scene, dict(pt.overrides))
            return sc.params, sc.derived()

        store.register_sweep(spec, backend, points, out_dirs, row_data)
        store.reset_interrupted(spec.name)
        rows = {r["run_key"]: r for r in store.rows(spec.name)}
        todo, skipped, exhausted, adopted = [], 0, 0, 0
        for pt in points:
            r = rows[pt.key]
            if r["status"] in FINISHED:
                skipped += 1
            elif r["status"] in RETRYABLE and r["attempts"] >= MAX_ATTEMPTS:
                exhausted += 1
            elif r["status"] == "pending" and _adopt(store, spec, pt, r):
                adopted += 1
            else:
                todo.append(pt)

        def task_for(pt: Point) -> dict:
            t = {"scene": spec.scene, "backend": backend, "overrides": dict(pt.overrides), "key": pt.key,
                 "out_dir": out_dirs[pt.index], "hysteresis": spec.mode == "hysteresis",
                 "chain_pos": pt.chain_pos, "chain_from": None,
                 "backend_entry": None if builtin else list(entry)}
            return t

        # previous run of each chain position (hysteresis)
        by_chain: dict[str, list[Point]] = {}
        for pt in points:
            if pt.chain is not None:
                by_chain.setdefault(pt.chain, []).append(pt)
        prev_of: dict[str, Point] = {}
        for chain_pts in by_chain.values():
            chain_pts.sort(key=lambda p: p.chain_pos)
            for a, b in zip(chain_pts, chain_pts[1:]):
                prev_of[b.key] = a
        todo_keys = {pt.key for pt in todo}
        ok_keys = {r["run_key"] for r in store.rows(spec.name, status=("ok",))}
        total = len(points)
        done0 = skipped + adopted + exhausted
        from ..progress import Progress
        bar = Progress(f"sweep {spec.name}", output=output, interval=0.5, quiet=quiet)
        counter = {"done": done0, "bad": 0}

        def on_result(res: dict) -> None:
            store.record(spec.name, res["key"], res.get("summary"), status=res["status"],
                         message=res.get("message", ""), worker=res.get("worker", ""),
                         initial_state=res.get("initial_state"))
            counter["done"] += 1
            if res["status"] not in FINISHED:
                counter["bad"] += 1
            bar(counter["done"] / max(total, 1), f"{counter['done']}/{total} runs, {counter['bad']} not ok")

        if not quiet and todo:
            output.write(f"sweep {spec.name}: {total} points, {skipped} already finished, {adopted} recovered "
                         f"from disk, {exhausted} failed twice (not retried), {len(todo)} to run\n")
        interrupted = False
        if todo:
            conn = None if workers == 0 else _connect(workers, scheduler, connect_timeout_s)
            store.mark_running(spec.name, [pt.key for pt in todo])
            try:
                if conn is None:
                    _run_serial(todo, task_for, prev_of, todo_keys, out_dirs, ok_keys, on_result)
                else:
                    _run_dask(conn, todo, task_for, prev_of, todo_keys, out_dirs, ok_keys, on_result, name=spec.name)
            except KeyboardInterrupt:
                interrupted = True
                store.reset_interrupted(spec.name)
            except BaseException:
                store.reset_interrupted(spec.name)
                raise
        current = {pt.key for pt in points}
        final = {r["run_key"]: r["status"] for r in store.rows(spec.name) if r["run_key"] in current}
        counts = {s: 0 for s in ("pending", "running", "ok", "diverged", "failed", "error")}
        for st_ in final.values():
            counts[st_] += 1
        n_fin = sum(counts[s] for s in FINISHED)
        stale = len(store.rows(spec.name)) - len(final)
        if interrupted:
            status, msg = SweepStatus.INTERRUPTED, "interrupted; re-run the same command to resume"
        elif n_fin == total:
            status, msg = SweepStatus.COMPLETE, f"all {total} points finished"
        else:
            status = SweepStatus.INCOMPLETE
            msg = (f"{n_fin}/{total} points finished; {total - n_fin} failed (each failed run is retried once "
                   "on the next invocation; see `coilbench sweep --status`)")
        if stale:
            msg += (f"; {stale} rows of an earlier version of spec '{spec.name}' are kept in the store "
                    "(not part of this sweep)")
        restart = spec.mode == "hysteresis" and not supports
        if restart:
            msg += f"; hysteresis runs restarted from scratch: backend '{backend}' has no initial_state hook"
        return SweepReport(status=status, message=msg, counts=counts, ran=counter["done"] - done0, skipped=skipped,
                           adopted=adopted, exhausted=exhausted, wall_time_s=time.perf_counter() - t_start,
                           restart_from_scratch=restart)
    finally:
        store.close()


def _adopt(store: ResultStore, spec: SweepSpec, pt: Point, row: dict) -> bool:
    """A run that finished on disk but was not recorded (sweep killed in between) is recorded, not re-run."""
    import json
    f = Path(row["out_dir"]) / "summary.json"
    try:
        summ = json.loads(f.read_text())
    except (OSError, ValueError):
        return False
    from .store import _dumps
    params = dict(summ.get("params", {}))
    if row["chain"] is not None:  # hysteresis: the run's scene also named the state it continued from
        params["run.initial_state"] = row["params"].get("run.initial_state")
    if _dumps(params) != _dumps(row["params"]) or summ.get("status") not in FINISHED:
        return False
    store.record(spec.name, pt.key, summ, status=summ["status"], message=summ.get("message", "") +
                 " [recovered from summary.json on resume]", worker="")
    return True


def _chain_source(pt: Point, prev_of, todo_keys, out_dirs, ok_keys) -> tuple[str | None, bool]:
    """(chain_from out_dir, depends_on_todo) for a point: the previous run of its chain, if that
    finished ok in an earlier call, or a dependency on its future if it runs in this call."""
    pp = prev_of.get(pt.key)
    if pp is None:
        return None, False
    if pp.key in todo_keys:
        return None, True
    return (out_dirs[pp.index] if pp.key in ok_keys else None), False


def _run_serial(todo, task_for, prev_of, todo_keys, out_dirs, ok_keys, on_result) -> None:
    results: dict[str, dict] = {}
    for pt in sorted(todo, key=lambda p: (p.chain or "", p.chain_pos or 0, p.index)):
        task = task_for(pt)
        src, dep = _chain_source(pt, prev_of, todo_keys, out_dirs, ok_keys)
        task["chain_from"] = src
        prev = results.get(prev_of[pt.key].key) if dep else None
        res = execute_point(task, prev)
        results[pt.key] = res
        on_result(res)


_HOST_PORT_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_scheduler_address(address: str) -> None:
    """ConfigError unless ``address`` is a Dask scheduler address (``tcp://host:port``, or another of Dask's
    schemes); checked before the store is touched. Whether a scheduler answers there is seen when connecting."""
    try:
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:
        raise ConfigError("--scheduler: Dask distributed is not installed (pip install 'coilbench[sweep]')") from None
    why = None
    try:
        scheme, loc = parse_address(str(address))
        if scheme in _HOST_PORT_SCHEMES:
            host, _ = parse_host_port(loc)
            if not host:
                why = "no host"
    except (ValueError, TypeError) as exc:
        why = str(exc)
    if why:
        raise ConfigError(f"--scheduler: must be a Dask scheduler address such as tcp://host:8786, got {address!r} "
                          f"({why})")


def _connect(workers, scheduler, timeout_s):
    """(client, cluster or None): an existing scheduler, or a local cluster of ``workers`` processes."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("sweep: Dask distributed is not installed (pip install 'coilbench[sweep]'), "
                          "or use --workers 0 to run in this process") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=f"{timeout_s}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler: cannot reach a Dask scheduler at '{scheduler}' ({exc})") from None
    n = workers if workers is not None else default_workers()
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _run_dask(conn, todo, task_for, prev_of, todo_keys, out_dirs, ok_keys, on_result, *, name) -> None:
    from dask.distributed import as_completed
    client, cluster = conn
    futures = {}
    try:
        fut_of: dict[str, Any] = {}
        for pt in sorted(todo, key=lambda p: (p.chain or "", p.chain_pos or 0, p.index)):
            task = task_for(pt)
            src, dep = _chain_source(pt, prev_of, todo_keys, out_dirs, ok_keys)
            task["chain_from"] = src
            prev = fut_of[prev_of[pt.key].key] if dep else None
            f = client.submit(execute_point, task, prev, key=f"{name}-{pt.index:05d}-{pt.key[:8]}", pure=False)
            fut_of[pt.key] = f
            futures[f.key] = (f, pt)
        for f in as_completed([f for f, _ in futures.values()]):
            pt = futures[f.key][1]
            try:
                res = f.result()
            except Exception as exc:  # worker died, cancelled, ...
                res = {"key": pt.key, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                       "summary": None, "worker": "", "initial_state": None, "out_dir": out_dirs[pt.index]}
            on_result(res)
    except KeyboardInterrupt:
        client.cancel([f for f, _ in futures.values()])
        raise
    finally:
        # every result is already in the store; a slow shutdown (busy machine) must not fail the sweep
        for closer in (client.close, cluster.close if cluster is not None else None):
            if closer is None:
                continue
            try:
                closer()
            except Exception as exc:  # pragma: no cover - depends on machine load
                logging.getLogger(__name__).warning("closing Dask: %s: %s", type(exc).__name__, exc)

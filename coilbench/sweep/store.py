"""The results store: an embedded SQLite database, one row per run.

Tables:
    sweeps(name, scene, backend, mode, spec_toml, spec_hash, created_at, updated_at)
    runs(sweep, idx, run_key, chain, chain_pos, direction, scene, backend, values_json, params_json,
         derived_json, Lgb_m, H_bar, eps, kappa_n_bar, status, attempts, message, metrics_json,
         versions_json, out_dir, files_json, initial_state, wall_time_s, sim_time_s, steps,
         worker, submitted_at, finished_at)          PRIMARY KEY (sweep, run_key), UNIQUE (sweep, idx)

Row status: 'pending' (not run yet), 'running' (submitted; left behind if the sweep was killed),
'ok' | 'diverged' | 'failed' (the backend's RunResult status), 'error' (the run could not start or
the worker died). 'ok' and 'diverged' are finished; 'failed' and 'error' are retried once on resume.

Every write is one transaction, so a sweep killed at any moment leaves every finished run recorded.
One sweep at a time may write a store: :meth:`ResultStore.lock` takes an exclusive ``flock`` on
``PATH.lock`` (released by the kernel if the process dies) and a second sweep is refused with
:class:`StoreBusyError`, naming the holder.
"""
from __future__ import annotations

import datetime as _dt
import json
import os
import socket
import sqlite3
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterable, Iterator

from ..schema import ConfigError

FINISHED = ("ok", "diverged")
RETRYABLE = ("failed", "error")
STATUSES = ("pending", "running", "ok", "diverged", "failed", "error")
MAX_ATTEMPTS = 2  # a failed run is retried once

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS sweeps (
    name TEXT PRIMARY KEY, scene TEXT NOT NULL, backend TEXT NOT NULL, mode TEXT NOT NULL,
    spec_toml TEXT NOT NULL, spec_hash TEXT NOT NULL, created_at TEXT NOT NULL, updated_at TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    sweep TEXT NOT NULL REFERENCES sweeps(name), idx INTEGER NOT NULL, run_key TEXT NOT NULL,
    chain TEXT, chain_pos INTEGER, direction TEXT,
    scene TEXT NOT NULL, backend TEXT NOT NULL,
    values_json TEXT NOT NULL, params_json TEXT NOT NULL, derived_json TEXT NOT NULL,
    Lgb_m REAL, H_bar REAL, eps REAL, kappa_n_bar REAL,
    status TEXT NOT NULL CHECK (status IN ('pending','running','ok','diverged','failed','error')),
    attempts INTEGER NOT NULL DEFAULT 0, message TEXT NOT NULL DEFAULT '',
    metrics_json TEXT NOT NULL DEFAULT '{}', versions_json TEXT NOT NULL DEFAULT '{}',
    out_dir TEXT NOT NULL, files_json TEXT NOT NULL DEFAULT '{}', initial_state TEXT,
    wall_time_s REAL, sim_time_s REAL, steps INTEGER, worker TEXT,
    submitted_at TEXT, finished_at TEXT,
    PRIMARY KEY (sweep, run_key), UNIQUE (sweep, idx));
"""
SCHEMA_VERSION = "1"


class StoreBusyError(ConfigError):
    """Another sweep holds the store's lock."""


class StoreError(ConfigError):
    """The file is not a coilbench store, or it is damaged."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


class ResultStore:
    """A coilbench results store at ``path`` (created if missing).

    Open one per process; connections are not shared across processes. Use :meth:`lock` around a
    sweep's writes. All methods that write commit before returning.
    """

    def __init__(self, path: str | Path, *, create: bool = True):
        self.path = Path(path)
        if self.path.is_dir():
            raise StoreError(f"--store: must be a results store file [path], got '{self.path}' (a folder)")
        if not create and not self.path.is_file():
            raise StoreError(f"--store: no results store at '{self.path}'")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock_fd: int | None = None
        self.db = sqlite3.connect(self.path, timeout=60.0, isolation_level=None)
        self.db.row_factory = sqlite3.Row
        deadline = time.monotonic() + 60.0
        while True:
            try:
                self._init_schema()
                break
            except sqlite3.OperationalError as exc:
                # switching to WAL needs a moment of exclusive access; another process may be starting up
                if "locked" in str(exc) and time.monotonic() < deadline:
                    time.sleep(0.02)
                    continue
                self.db.close()
                raise StoreError(f"--store: cannot open '{self.path}' ({exc})") from None
            except sqlite3.DatabaseError as exc:
                self.db.close()
                raise StoreError(f"--store: '{self.path}' is not a coilbench results store ({exc})") from None

    def _init_schema(self) -> None:
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        with self.tx():
            for stmt in SCHEMA.strip().split(";"):
                if stmt.strip():
                    self.db.execute(stmt)
            self.db.execute("INSERT OR IGNORE INTO meta(key, value) VALUES ('schema_version', ?)",
                            (SCHEMA_VERSION,))

    # ------------------------------------------------------------------ transactions and locking
    @contextmanager
    def tx(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (BEGIN IMMEDIATE ... COMMIT, rolled back on error)."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield self.db
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        else:
            self.db.execute("COMMIT")

    @property
    def lock_path(self) -> Path:
        return self.path.with_name(self.path.name + ".lock")

    def lock(self, owner: str) -> None:
        """Take the store's exclusive sweep lock or raise StoreBusyError naming the holder."""
        import fcntl
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, 4096, 0).decode(errors="replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise StoreBusyError(
                f"--store: '{self.path}' is in use by another sweep ({holder}); two sweeps cannot write one "
                "store at once: wait for it to finish, or give another --store") from None
        info = f"sweep '{owner}', pid {os.getpid()} on {socket.gethostname()}, since {_now()}"
        os.ftruncate(fd, 0)
        os.pwrite(fd, info.encode(), 0)
        self._lock_fd = fd

    def unlock(self) -> None:
        if self._lock_fd is not None:
            import fcntl
            os.ftruncate(self._lock_fd, 0)
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    def is_locked(self) -> bool:
        """True if some process (this one or another) holds the sweep lock."""
        if self._lock_fd is not None:
            return True
        import fcntl
        if not self.lock_path.exists():
            return False
        fd = os.open(self.lock_path, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        finally:
            os.close(fd)
        return False

    def close(self) -> None:
        self.unlock()
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------------------- writing
    def register_sweep(self, spec, backend: str, points: Iterable, out_dirs: dict[int, str], base_derived) -> int:
        """Record the sweep and insert its points as 'pending' rows (existing rows untouched).

        base_derived(point) -> (params dict, derived dict) for the row. Returns the number of new rows.
        """
        now = _now()
        new = 0
        with self.tx() as db:
            db.execute("INSERT INTO sweeps(name, scene, backend, mode, spec_toml, spec_hash, created_at, updated_at) "
                       "VALUES (?,?,?,?,?,?,?,?) ON CONFLICT(name) DO UPDATE SET spec_toml=excluded.spec_toml, "
                       "spec_hash=excluded.spec_hash, updated_at=excluded.updated_at",
                       (spec.name, spec.scene, backend, spec.mode, spec.text, spec.spec_hash, now, now))
            for pt in points:
                params, derived = base_derived(pt)
                cur = db.execute(
                    "INSERT OR IGNORE INTO runs(sweep, idx, run_key, chain, chain_pos, direction, scene, backend, "
                    "values_json, params_json, derived_json, Lgb_m, H_bar, eps, kappa_n_bar, status, out_dir) "
                    "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,'pending',?)",
                    (spec.name, pt.index, pt.key, pt.chain, pt.chain_pos, pt.direction, spec.scene, backend,
                     _dumps(pt.values), _dumps(params), _dumps(derived), derived.get("Lgb_m"),
                     derived.get("H_bar"), derived.get("epsilon"), derived.get("kappa_n_bar"), out_dirs[pt.index]))
                if cur.rowcount == 0:
                    old = db.execute("SELECT run_key FROM runs WHERE sweep=? AND idx=?", (spec.name, pt.index)).fetchone()
                    if old is not None and old[0] != pt.key:
                        raise StoreError(
                            f"sweep '{spec.name}' in {self.path}: point {pt.index} is stored with other parameters "
                            f"(run key {old[0]}, now {pt.key}): the spec's points or coilbench's parameter set (a "
                            f"new or changed scene key) changed since it was run, so its results cannot be resumed; "
                            f"give the sweep a new name in [sweep] name, or use another --store")
                new += cur.rowcount
        return new

    def mark_running(self, sweep: str, keys: Iterable[str]) -> None:
        now = _now()
        with self.tx() as db:
            db.executemany("UPDATE runs SET status='running', submitted_at=? WHERE sweep=? AND run_key=?",
                           [(now, sweep, k) for k in keys])

    def reset_interrupted(self, sweep: str) -> int:
        """Rows left 'running' by a killed sweep go back to 'pending' (call while holding the lock)."""
        with self.tx() as db:
            return db.execute("UPDATE runs SET status='pending' WHERE sweep=? AND status='running'",
                              (sweep,)).rowcount

    def record(self, sweep: str, key: str, summary: dict | None, *, status: str, message: str,
               worker: str = "", initial_state: str | None = None, count_attempt: bool = True) -> None:
        """Write the outcome of one run in one transaction."""
        if status not in STATUSES:
            raise ValueError(f"status: must be one of {', '.join(STATUSES)}, got {status!r}")
        s = summary or {}
        with self.tx() as db:
            cur = db.execute(
                "UPDATE runs SET status=?, message=?, attempts=attempts+?, metrics_json=?, versions_json=?, "
                "files_json=?, wall_time_s=?, sim_time_s=?, steps=?, worker=?, initial_state=?, finished_at=? "
                "WHERE sweep=? AND run_key=?",
                (status, message, 1 if count_attempt else 0, _dumps(s.get("metrics", {})),
                 _dumps(s.get("versions", {})), _dumps(s.get("files", {})), s.get("wall_time_s"),
                 s.get("sim_time_s"), s.get("steps"), worker, initial_state, _now(), sweep, key))
            if cur.rowcount != 1:
                raise StoreError(f"store '{self.path}': no run {key} in sweep '{sweep}'")

    # ------------------------------------------------------------------------------- reading
    def sweeps(self) -> list[dict]:
        return [dict(r) for r in self.db.execute("SELECT * FROM sweeps ORDER BY created_at")]

    def require_sweep(self, sweep: str, option: str = "--sweep") -> None:
        """ConfigError unless the store holds a sweep of this name (a wrong name must not select nothing)."""
        names = [s["name"] for s in self.sweeps()]
        if sweep in names:
            return
        import difflib
        near = difflib.get_close_matches(sweep, names, n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise ConfigError(f"{option}: no sweep {sweep!r} in {self.path}{hint} (sweeps: {', '.join(names) or 'none'})")

    def rows(self, sweep: str | None = None, *, status: Iterable[str] | None = None) -> list[dict]:
        """Runs as dicts with JSON columns decoded (values, params, derived, metrics, versions, files)."""
        q, args = "SELECT * FROM runs", []
        conds = []
        if sweep is not None:
            conds.append("sweep=?")
            args.append(sweep)
        if status is not None:
            st = list(status)
            conds.append(f"status IN ({','.join('?' * len(st))})")
            args += st
        if conds:
            q += " WHERE " + " AND ".join(conds)
        q += " ORDER BY sweep, idx"
        out = []
        for r in self.db.execute(q, args):
            d = dict(r)
            for c in ("values", "params", "derived", "metrics", "versions", "files"):
                d[c] = json.loads(d.pop(c + "_json"))
            out.append(d)
        return out

    def counts(self, sweep: str | None = None) -> dict[str, dict[str, int]]:
        q = "SELECT sweep, status, COUNT(*) n FROM runs"
        args: list = []
        if sweep is not None:
            q += " WHERE sweep=?"
            args.append(sweep)
        out: dict[str, dict[str, int]] = {}
        for r in self.db.execute(q + " GROUP BY sweep, status", args):
            out.setdefault(r["sweep"], {s: 0 for s in STATUSES})[r["status"]] = r["n"]
        return out

    # ----------------------------------------------------------------------------- integrity
    def check(self) -> list[str]:
        """Integrity check: a list of problems (empty if the store is sound).

        SQLite's own integrity check; foreign keys; one row per (sweep, idx) and per (sweep, run_key);
        one row per output folder; finished rows have summary.json in out_dir with the same parameters; JSON columns decode;
        no 'running' row unless a sweep holds the lock.
        """
        problems = []
        res = [r[0] for r in self.db.execute("PRAGMA integrity_check")]
        if res != ["ok"]:
            problems += [f"sqlite integrity_check: {r}" for r in res]
        for r in self.db.execute("PRAGMA foreign_key_check"):
            problems.append(f"foreign key: {tuple(r)}")
        for r in self.db.execute("SELECT sweep, idx, COUNT(*) n FROM runs GROUP BY sweep, idx HAVING n > 1"):
            problems.append(f"sweep '{r['sweep']}': {r['n']} rows for point {r['idx']}")
        for r in self.db.execute("SELECT out_dir, COUNT(*) n FROM runs GROUP BY out_dir HAVING n > 1"):
            problems.append(f"{r['n']} rows share the output folder {r['out_dir']}")
        locked = self.is_locked()
        for r in self.db.execute("SELECT sweep, idx, status, out_dir, params_json, metrics_json, files_json, "
                                 "versions_json, values_json, derived_json FROM runs"):
            tag = f"sweep '{r['sweep']}' point {r['idx']}"
            for c in ("params_json", "metrics_json", "files_json", "versions_json", "values_json", "derived_json"):
                try:
                    json.loads(r[c])
                except (TypeError, ValueError):
                    problems.append(f"{tag}: column {c} is not valid JSON")
            if r["status"] == "running" and not locked:
                problems.append(f"{tag}: left 'running' by an interrupted sweep (re-run the sweep to resume)")
            if r["status"] in FINISHED:
                f = Path(r["out_dir"]) / "summary.json"
                try:
                    summ = json.loads(f.read_text())
                except (OSError, ValueError) as exc:
                    problems.append(f"{tag}: finished but {f} is unreadable ({exc})")
                    continue
                if _dumps(summ.get("params", {})) != _dumps(json.loads(r["params_json"])):
                    problems.append(f"{tag}: {f} has other parameters than the row")
                if summ.get("status") != r["status"]:
                    problems.append(f"{tag}: status '{r['status']}' but {f} says '{summ.get('status')}'")
        return problems

    # --------------------------------------------------------------------------------- export
    def table(self, sweep: str | None = None) -> tuple[list[str], list[list[Any]]]:
        """Flat table: run columns, then param.*, derived.*, metric.* (scalar metrics only)."""
        rows = self.rows(sweep)
        base = ["sweep", "idx", "run_key", "chain", "chain_pos", "direction", "scene", "backend", "status",
                "attempts", "message", "wall_time_s", "sim_time_s", "steps", "out_dir", "initial_state",
                "finished_at"]
        pk = sorted({k for r in rows for k in r["params"]})
        dk = sorted({k for r in rows for k in r["derived"]})
        mk = sorted({k for r in rows for k, v in r["metrics"].items() if _scalar(v)})
        cols = base + [f"param.{k}" for k in pk] + [f"derived.{k}" for k in dk] + [f"metric.{k}" for k in mk]
        data = []
        for r in rows:
            row = [r.get(c) for c in base]
            row += [r["params"].get(k) for k in pk]
            row += [r["derived"].get(k) for k in dk]
            row += [r["metrics"].get(k) if _scalar(r["metrics"].get(k)) else None for k in mk]
            data.append(row)
        return cols, data

    @staticmethod
    def check_export_path(path: str | Path) -> Path:
        """The export file as a Path if it is a writable .csv or .parquet (.pq) path; else ConfigError."""
        from ..paths import check_out_file
        p = Path(path)
        if p.suffix not in (".csv", ".parquet", ".pq"):
            raise ConfigError(f"--export: the file must end in .csv or .parquet, got '{path}'")
        return check_out_file(p, "--export")

    def export(self, path: str | Path, sweep: str | None = None) -> int:
        """Write the flat table as CSV (.csv) or Parquet (.parquet, needs pyarrow), atomically. Returns the number
        of runs written. ConfigError for an unwritable path, a sweep the store does not hold or no runs at all."""
        from ..paths import atomic_write
        path = self.check_export_path(path)
        if sweep is not None:
            self.require_sweep(sweep)
        cols, data = self.table(sweep)
        if not data:
            raise ConfigError(f"--export: no runs in {self.path}" + (f" for sweep '{sweep}'" if sweep else "")
                              + f": nothing to export; '{path}' not written")
        if path.suffix == ".csv":
            import csv
            with atomic_write(path, "w") as fh:
                w = csv.writer(fh)
                w.writerow(cols)
                w.writerows(data)
        else:
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                raise ConfigError("--export: Parquet needs pyarrow (pip install pyarrow), or export to .csv") from None
            arrays = {}
            for j, c in enumerate(cols):
                colvals = [row[j] for row in data]
                kinds = {type(v) for v in colvals if v is not None}
                if kinds and kinds <= {int, float} and float in kinds:
                    colvals = [None if v is None else float(v) for v in colvals]
                elif len(kinds) > 1:
                    colvals = [None if v is None else str(v) for v in colvals]
                arrays[c] = colvals
            with atomic_write(path, "wb") as fh:
                pq.write_table(pa.table(arrays), fh)
        return len(data)


def _scalar(v) -> bool:
    return v is None or isinstance(v, (int, float, str, bool))


def _dumps(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)

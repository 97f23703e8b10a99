"""Sweeps end to end: Dask execution, SIGKILL and resume, retry of failed runs, the hysteresis protocol, CLI.

All runs use the synthetic `sweep-toy` backend (tests/sweep_toy.py), which burns a known amount of
CPU and returns closed-form metrics, so these tests check the machinery, not the physics.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coilbench.cli import main
from coilbench.sweep import ResultStore, parse_spec, run_sweep
from sweep_toy import toy_pattern

GRID = """
[sweep]
name = "{name}"
scene = "belt-meander"
backend = "{backend}"
[set]
"run.duration" = {duration}
H_bar = 15.0
[grid]
"deploy.speed" = [0.02, 0.03]
eps = {{ linspace = [0.05, 0.95, {n}] }}
"""


def _grid(name="g", n=3, duration=1.0, backend="sweep-toy"):
    return GRID.format(name=name, n=n, duration=duration, backend=backend)


def _executions(out_dir) -> int:
    f = Path(out_dir) / "toy_runs.log"
    return len(f.read_text().splitlines()) if f.exists() else 0


def test_dask_sweep_end_to_end_then_resume_runs_nothing(tmp_path):
    store = tmp_path / "s.sqlite"
    spec = parse_spec(_grid(n=3))
    rep = run_sweep(spec, store, workers=2, quiet=True)
    assert rep.status.value == "complete", rep.message
    assert rep.ran == 6 and rep.counts["ok"] == 6
    with ResultStore(store) as st:
        rows = st.rows("g")
        assert st.check() == []
    assert len({r["worker"] for r in rows}) >= 1
    for r in rows:  # the metrics are the toy's closed forms for the row's own eps
        assert r["metrics"]["pattern"] == toy_pattern(r["eps"])
        assert _executions(r["out_dir"]) == 1
    rep2 = run_sweep(spec, store, workers=2, quiet=True)
    assert rep2.status.value == "complete" and rep2.ran == 0 and rep2.skipped == 6
    assert all(_executions(r["out_dir"]) == 1 for r in rows)


def test_failed_runs_are_retried_once_then_left_failed(tmp_path):
    text = ('[sweep]\nname = "f"\nscene = "belt-meander"\nbackend = "sweep-toy"\nmode = "list"\n'
            '[set]\n"run.duration" = 0.5\n'
            '[[points]]\n"run.seed" = 1\n[[points]]\n"run.seed" = 13\n'
            '[[points]]\n"run.seed" = 14\n[[points]]\n"run.seed" = 15\n')
    store = tmp_path / "s.sqlite"
    spec = parse_spec(text)
    rep = run_sweep(spec, store, workers=0, quiet=True)
    assert rep.status.value == "incomplete" and rep.ran == 4

    def status():
        with ResultStore(store) as st:
            return {r["params"]["run.seed"]: (r["status"], r["attempts"], r["message"]) for r in st.rows("f")}
    s = status()
    assert s[1][:2] == ("ok", 1)
    assert s[13][:2] == ("failed", 1) and "first-attempt" in s[13][2]
    assert s[14][:2] == ("failed", 1)
    assert s[15][:2] == ("failed", 1) and "RuntimeError: sweep-toy: injected exception" in s[15][2]
    rep = run_sweep(spec, store, workers=0, quiet=True)
    assert rep.ran == 3 and rep.skipped == 1
    s = status()
    assert s[13][:2] == ("ok", 2)
    assert s[14][:2] == ("failed", 2) and s[15][:2] == ("failed", 2)
    rep = run_sweep(spec, store, workers=0, quiet=True)
    assert rep.ran == 0 and rep.exhausted == 2 and rep.status.value == "incomplete"
    assert "2 failed" in rep.message


def _wait_for(pred, timeout=60.0, what=""):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _n_ok(store) -> int:
    if not store.exists():
        return 0
    with ResultStore(store) as st:
        return st.counts().get("k", {}).get("ok", 0)


def test_sigkill_mid_sweep_then_resume_loses_and_duplicates_nothing(tmp_path):
    spec_file = tmp_path / "k.toml"
    spec_file.write_text(_grid(name="k", n=6, duration=20.0))  # 12 runs of ~0.2 s CPU each
    store = tmp_path / "s.sqlite"
    cmd = [sys.executable, "-m", "coilbench", "sweep", str(spec_file), "--store", str(store), "--workers", "2", "-q"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(lambda: _n_ok(store) >= 3, what="3 finished runs")
        import io
        from coilbench.commands.sweep import print_status
        buf = io.StringIO()
        with ResultStore(store) as st:  # --status reads the store while the sweep writes it
            print_status(st, out=buf)
        assert "running now: sweep 'k'" in buf.getvalue() and "/12 finished" in buf.getvalue()
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client, its Dask scheduler and its workers, all at once
        proc.wait()
    with ResultStore(store) as st:
        before = {r["run_key"]: r for r in st.rows("k")}
        problems = st.check()
    finished_before = {k for k, r in before.items() if r["status"] == "ok"}
    assert 3 <= len(finished_before) < 12, "the kill came mid-run"
    # the only problems are the rows the kill left 'running'
    assert all("left 'running'" in p for p in problems)
    mtimes = {k: os.stat(Path(before[k]["out_dir"]) / "summary.json").st_mtime_ns for k in finished_before}

    # resume (in-process: the resume logic is the same whatever runs the points)
    rep = run_sweep(parse_spec(spec_file.read_text()), store, workers=0, quiet=True)
    assert rep.status.value == "complete", rep.message
    assert rep.skipped == len(finished_before)
    assert rep.ran + rep.adopted == 12 - len(finished_before)
    with ResultStore(store) as st:
        after = st.rows("k")
        assert st.check() == []
    assert len(after) == 12 and len({r["idx"] for r in after}) == 12
    assert all(r["status"] == "ok" for r in after)
    for r in after:
        if r["run_key"] in finished_before:  # not lost, not re-run
            assert _executions(r["out_dir"]) == 1
            assert os.stat(Path(r["out_dir"]) / "summary.json").st_mtime_ns == mtimes[r["run_key"]]
            assert r["finished_at"] == before[r["run_key"]]["finished_at"]
        else:  # at most one interrupted attempt before the one recorded
            assert 1 <= _executions(r["out_dir"]) <= 2


HYST = """
[sweep]
name = "h"
scene = "belt-meander"
backend = "{backend}"
mode = "hysteresis"
[set]
"run.duration" = 0.2
[hysteresis]
speeds = [0.02, 0.03]
step_fraction = 0.25
"""


def test_hysteresis_chain_starts_each_run_from_the_previous_one(tmp_path):
    with pytest.raises(Exception, match=r"step_fraction: must be a finite number in \(0, 0.05\]"):
        parse_spec(HYST.format(backend="sweep-toy"))
    text = HYST.format(backend="sweep-toy").replace("0.25", "0.05")
    store = tmp_path / "s.sqlite"
    # chain v=0.02 on Dask (each run's future is the next run's argument), chain v=0.03 in-process
    rep = run_sweep(parse_spec(text.replace("[0.02, 0.03]", "[0.02]")), store, workers=2, quiet=True)
    assert rep.status.value == "complete" and not rep.restart_from_scratch
    rep = run_sweep(parse_spec(text), store, workers=0, quiet=True)
    assert rep.status.value == "complete" and rep.skipped == 41 and rep.ran == 41
    with ResultStore(store) as st:
        rows = st.rows("h")
    assert len(rows) == 2 * 41
    for chain in ("v=0.02", "v=0.03"):
        cp = sorted((r for r in rows if r["chain"] == chain), key=lambda r: r["chain_pos"])
        assert [r["metrics"]["chain_depth"] for r in cp] == list(range(41))
        assert cp[0]["initial_state"] is None
        for a, b in zip(cp, cp[1:]):
            assert b["initial_state"] == str(Path(a["out_dir"]) / "final_state.npz")
            assert abs(b["params"]["belt.speed"] - a["params"]["belt.speed"]) <= a["params"]["deploy.speed"] / 20 + 1e-15

    # resume in the middle of a chain (as if the sweep had died after position 29): the next run starts
    # from the last finished one
    with ResultStore(store) as st, st.tx() as db:
        db.execute("UPDATE runs SET status='pending' WHERE chain='v=0.02' AND chain_pos >= 30")
    for r in rows:
        if r["chain"] == "v=0.02" and r["chain_pos"] >= 30:
            os.remove(Path(r["out_dir"]) / "summary.json")
    rep = run_sweep(parse_spec(text), store, workers=0, quiet=True)
    assert rep.ran == 11
    with ResultStore(store) as st:
        cp = sorted((r for r in st.rows("h") if r["chain"] == "v=0.02"), key=lambda r: r["chain_pos"])
        assert [r["metrics"]["chain_depth"] for r in cp] == list(range(41))
        assert cp[30]["initial_state"] == str(Path(cp[29]["out_dir"]) / "final_state.npz")


def test_hysteresis_without_an_initial_state_hook_restarts_from_scratch_and_says_so(tmp_path):
    text = HYST.format(backend="sweep-toy-stateless").replace("0.25", "0.05").replace("[0.02, 0.03]", "[0.02]")
    rep = run_sweep(parse_spec(text), tmp_path / "s.sqlite", workers=0, quiet=True)
    assert rep.status.value == "complete" and rep.restart_from_scratch
    assert "restarted from scratch: backend 'sweep-toy-stateless' has no initial_state hook" in rep.message
    with ResultStore(tmp_path / "s.sqlite") as st:
        rows = st.rows("h")
    assert all(r["metrics"]["chain_depth"] == 0 and r["initial_state"] is None for r in rows)
    assert all("restart from scratch" in r["message"] for r in rows if r["chain_pos"] > 0)


HYST_DER = """
[sweep]
name = "hd"
scene = "belt-meander"
backend = "der"
mode = "hysteresis"
[set]
"deploy.height" = 0.1
"numerics.dl" = 0.005
"numerics.dt" = 0.01
"run.duration" = 2.0
[hysteresis]
speeds = [0.023]
step_fraction = 0.05
vb_range = [0.95, 1.0]
"""


def test_der_hysteresis_chain_continues_each_run_from_the_previous_final_state(tmp_path):
    """The DER (not the toy): vb = 0.95, 1.0, 0.95 v, each run started from the previous run's
    final_state.npz. Time continues (each run starts at the previous run's sim_time_s and runs
    run.duration more), the deposited trace continues (each run's trace starts where the previous one
    ended: the saved trace length grows by each run's own trace), and each run's belt moves at its own vb."""
    for bad, msg in (("[0.9]", r"vb_range: must be two numbers"), ("[0.91, 0.94]", r"at least two belt speeds")):
        with pytest.raises(Exception, match=msg):
            parse_spec(HYST_DER.replace("[0.95, 1.0]", bad))
    store = tmp_path / "s.sqlite"
    rep = run_sweep(parse_spec(HYST_DER), store, workers=0, quiet=True)
    assert rep.status.value == "complete" and not rep.restart_from_scratch, rep.message
    with ResultStore(store) as st:
        rows = sorted(st.rows("hd"), key=lambda r: r["chain_pos"])
    v = 0.023
    assert [round(r["params"]["belt.speed"] / v, 12) for r in rows] == [0.95, 1.0, 0.95]
    assert [r["direction"] for r in rows] == ["up", "up", "down"]
    summ = [json.loads((Path(r["out_dir"]) / "summary.json").read_text()) for r in rows]
    n_trace = [np.loadtxt(Path(r["out_dir"]) / "trace.csv", delimiter=",", skiprows=1).reshape(-1, 2).shape[0]
               for r in rows]
    assert rows[0]["initial_state"] is None and summ[0]["metrics"]["start_time_s"] == 0.0
    for k in range(1, len(rows)):
        prev_state = str(Path(rows[k - 1]["out_dir"]) / "final_state.npz")
        assert rows[k]["initial_state"] == prev_state
        assert summ[k]["params"]["run.initial_state"] == prev_state
        assert summ[k]["metrics"]["start_time_s"] == summ[k - 1]["sim_time_s"]
        assert summ[k]["sim_time_s"] == pytest.approx(2.0 * (k + 1), abs=1e-9)
        assert summ[k]["metrics"]["start_trace_points"] == summ[k - 1]["metrics"]["start_trace_points"] + n_trace[k - 1]
        with np.load(Path(rows[k]["out_dir"]) / "final_state.npz") as z:
            meta = json.loads(str(z["der_belt.meta"]))
        assert meta["belt_speed"] == rows[k]["params"]["belt.speed"]
    assert n_trace[0] > 3 and sum(n_trace[1:]) > 3
    rep2 = run_sweep(parse_spec(HYST_DER), store, workers=0, quiet=True)
    assert rep2.ran == 0 and rep2.skipped == 3

def test_cli_sweep_status_check_export_and_errors(tmp_path, capsys):
    spec_file = tmp_path / "c.toml"
    spec_file.write_text(_grid(name="c", n=2, duration=0.5))
    store = str(tmp_path / "s.sqlite")
    assert main(["sweep", str(spec_file), "--store", store, "--workers", "0", "-q"]) == 0
    out = capsys.readouterr().out
    assert "sweep c: complete: all 4 points finished" in out
    assert main(["sweep", "--status", "--store", store]) == 0
    out = capsys.readouterr().out
    assert "c " in out and "4/4 finished" in out and "[" + "#" * 30 + "]" in out
    assert main(["sweep", "--check", "--store", store]) == 0
    assert "integrity check" in capsys.readouterr().out
    assert main(["sweep", "--export", str(tmp_path / "c.csv"), "--store", store]) == 0
    assert (tmp_path / "c.csv").read_text().count("\n") == 5
    assert main(["sweep", "--status", "--store", str(tmp_path / "none.sqlite")]) == 2
    assert "no results store" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.toml"), "--store", store]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["sweep", str(spec_file), "--store", store, "--workers", "-1"]) == 2
    assert "--workers: must be an integer >= 0" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(_grid(name="b").replace("[0.02, 0.03]", "[0.02, -0.03]"))
    assert main(["sweep", str(bad), "--store", store]) == 2
    err = capsys.readouterr().err
    assert "deploy.speed: must be a finite number in (0, 100] [m/s], got -0.03" in err
    with ResultStore(store) as st:  # refused before any work: nothing of sweep 'b' was written
        assert "b" not in st.counts()


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    pytest.importorskip("distributed")
    from coilbench.schema import ConfigError
    with pytest.raises(ConfigError, match=r"--scheduler: cannot reach a Dask scheduler at 'tcp://127.0.0.1:9'"):
        run_sweep(parse_spec(_grid(n=1)), tmp_path / "s.sqlite", scheduler="tcp://127.0.0.1:9", quiet=True,
                  connect_timeout_s=2)
    with ResultStore(tmp_path / "s.sqlite") as st:  # the points went back to pending, lock released
        assert st.counts()["g"]["pending"] == 2 and not st.is_locked()


def _complete_rows(text, tmp_path, name):
    """Run the sweep spec ``text`` in-process into a new store; it must complete and pass the store's check."""
    rep = run_sweep(parse_spec(text), tmp_path / "s.sqlite", workers=0, quiet=True)
    assert rep.status.value == "complete", rep.message
    with ResultStore(tmp_path / "s.sqlite") as st:
        assert st.check() == []
        return st.rows(name)


def test_a_real_backend_der_cantilever_sweep(tmp_path):
    """The same machinery on the DER: a 2-point sweep of the cantilever scene (tip sag against q L^4/8EI)."""
    from coilbench.backends import BACKENDS, load_backend
    load_backend("der", "cantilever")
    assert "der" in BACKENDS
    text = ('[sweep]\nname = "d"\nscene = "cantilever"\nbackend = "der"\n'
            '[grid]\n"rod.length" = [0.005, 0.01]\n')
    rows = _complete_rows(text, tmp_path, "d")
    for r in rows:
        m = r["metrics"]
        assert m["tip_deflection_m"] == pytest.approx(m["tip_deflection_theory_m"], rel=0.01)
        assert r["versions"].get("numba")


def test_an_existing_dask_cluster_via_scheduler_address(tmp_path):
    """--scheduler sends the same work to a cluster started elsewhere (here: one worker process)."""
    import logging
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        rep = run_sweep(parse_spec(_grid(name="x", n=2)), tmp_path / "s.sqlite", scheduler=cluster.scheduler_address,
                        quiet=True)
        assert rep.status.value == "complete" and rep.ran == 4
        with ResultStore(tmp_path / "s.sqlite") as st:
            workers = {r["worker"] for r in st.rows("x")}
        assert len(workers) == 1 and f":{os.getpid()}" not in next(iter(workers))  # ran in the worker process


def test_ctrl_c_interrupts_cleanly_and_the_store_is_consistent(tmp_path):
    spec_file = tmp_path / "i.toml"
    # 16 runs of ~1 s CPU each: the interrupt after the 2nd lands with ~14 s of work left
    spec_file.write_text(_grid(name="k", n=8, duration=100.0))
    store = tmp_path / "s.sqlite"
    # The child gets SIGINT's default disposition, as an interactive user's sweep has: a test run started in
    # the background by a non-interactive shell (`cmd &`) inherits SIGINT *ignored*, and Python then installs
    # no KeyboardInterrupt handler, so the Ctrl-C never arrives (a fresh-clone CI run started that way saw the
    # sweep finish all 16 runs and exit 0).
    proc = subprocess.Popen([sys.executable, "-m", "coilbench", "sweep", str(spec_file), "--store", str(store),
                             "--workers", "0", "-q"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for(lambda: _n_ok(store) >= 2, what="2 finished runs")
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with ResultStore(store) as st:
        n_ok_at_end = st.counts()["k"]["ok"]
    assert proc.returncode == 1 and "interrupted; re-run the same command to resume" in out, (
        proc.returncode, out, f"{n_ok_at_end} of 16 runs ok at the end")
    with ResultStore(store) as st:
        c = st.counts()["k"]
        assert c["running"] == 0 and c["ok"] + c["pending"] == 16 and 2 <= c["ok"] < 16
        assert st.check() == [] and not st.is_locked()


def test_a_tiny_der_belt_sweep_end_to_end(tmp_path):
    """Two 3-second DER belt runs through the sweep: rows, metrics from the DER and the classifier, check."""
    from coilbench.backends import load_backend
    load_backend("der", "belt")
    text = ('[sweep]\nname = "b"\nscene = "belt-meander"\nbackend = "der"\n'
            '[set]\n"run.duration" = 3.0\n[grid]\neps = [0.13, 0.5]\n')
    rows = _complete_rows(text, tmp_path, "b")
    for r in rows:
        v = r["params"]["deploy.speed"]
        assert r["sim_time_s"] == pytest.approx(3.0, rel=1e-6)
        assert "pattern" in r["metrics"] and r["metrics"]["n_active_nodes_max"] > 0
        assert Path(r["files"]["trace"]).is_file()
        assert r["params"]["belt.speed"] == pytest.approx(v * (1 - r["eps"]), rel=1e-12)

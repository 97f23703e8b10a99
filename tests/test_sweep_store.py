"""The SQLite results store: transactions, the sweep lock, the integrity check, concurrent writers, export."""
from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from coilbench.schema import ConfigError
from coilbench.sweep import ResultStore, StoreBusyError, StoreError, parse_spec, run_sweep

SPEC = """
[sweep]
name = "{name}"
scene = "belt-meander"
backend = "sweep-toy"
[set]
"run.duration" = 1.0
[grid]
eps = [0.1, 0.5, 0.9]
"""


def _spec(name="s"):
    return parse_spec(SPEC.format(name=name))


def test_rows_hold_params_metrics_status_versions_and_paths(tmp_path):
    store = tmp_path / "s.sqlite"
    rep = run_sweep(_spec(), store, workers=0, quiet=True)
    assert rep.status.value == "complete" and rep.ran == 3
    with ResultStore(store) as st:
        rows = st.rows("s")
        assert len(rows) == 3
        for r in rows:
            assert r["status"] == "ok" and r["attempts"] == 1
            assert r["params"]["belt.speed"] == pytest.approx(r["params"]["deploy.speed"] * (1 - r["eps"]))
            assert r["metrics"]["pattern"] in ("meandering", "alternating loops", "translated coiling")
            assert "numpy" in r["versions"] and "python" in r["versions"]
            assert os.path.isfile(os.path.join(r["out_dir"], "summary.json"))
            assert r["files"]["final_state"].endswith("final_state.npz")
        assert st.check() == []


def test_a_failed_transaction_leaves_no_trace(tmp_path):
    with ResultStore(tmp_path / "s.sqlite") as st:
        with pytest.raises(RuntimeError):
            with st.tx() as db:
                db.execute("INSERT INTO meta(key, value) VALUES ('x', 'y')")
                raise RuntimeError("boom")
        assert st.db.execute("SELECT COUNT(*) FROM meta WHERE key='x'").fetchone()[0] == 0


def test_one_row_per_point_is_enforced_by_the_schema(tmp_path):
    store = tmp_path / "s.sqlite"
    run_sweep(_spec(), store, workers=0, quiet=True)
    with ResultStore(store) as st:
        r = st.rows("s")[0]
        with pytest.raises(sqlite3.IntegrityError):
            with st.tx() as db:
                db.execute("INSERT INTO runs(sweep, idx, run_key, scene, backend, values_json, params_json, "
                           "derived_json, status, out_dir) VALUES (?,?,?,?,?,?,?,?,?,?)",
                           ("s", r["idx"], "otherkey", "x", "y", "{}", "{}", "{}", "pending", "/tmp"))
        with pytest.raises(sqlite3.IntegrityError):
            with st.tx() as db:
                db.execute("UPDATE runs SET status='finished-ish' WHERE idx=0")


def test_integrity_check_finds_missing_and_tampered_outputs(tmp_path):
    store = tmp_path / "s.sqlite"
    run_sweep(_spec(), store, workers=0, quiet=True)
    with ResultStore(store) as st:
        r0, r1 = st.rows("s")[:2]
        os.remove(os.path.join(r0["out_dir"], "summary.json"))
        f = os.path.join(r1["out_dir"], "summary.json")
        s = json.load(open(f))
        s["params"]["deploy.speed"] = 1.0
        json.dump(s, open(f, "w"))
        with st.tx() as db:
            db.execute("UPDATE runs SET status='running' WHERE idx=2")
        problems = st.check()
    assert len(problems) == 3
    assert any("point 0: finished but" in p and "unreadable" in p for p in problems)
    assert any("point 1:" in p and "other parameters" in p for p in problems)
    assert any("point 2: left 'running'" in p for p in problems)


def test_a_second_sweep_on_a_locked_store_is_refused_with_the_holder_named(tmp_path):
    store = tmp_path / "s.sqlite"
    holder = ResultStore(store)
    holder.lock("first")
    try:
        with pytest.raises(StoreBusyError, match=r"is in use by another sweep \(sweep 'first', pid \d+ .*\); "
                                                  r"two sweeps cannot write one store at once"):
            run_sweep(_spec("second"), store, workers=0, quiet=True)
    finally:
        holder.close()
    assert run_sweep(_spec("second"), store, workers=0, quiet=True).status.value == "complete"


def test_the_lock_dies_with_its_process(tmp_path):
    store = tmp_path / "s.sqlite"
    code = textwrap.dedent(f"""
        import sys, time
        from coilbench.sweep import ResultStore
        st = ResultStore({str(store)!r}); st.lock("holder"); print("locked", flush=True); time.sleep(60)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "locked"
        with ResultStore(store) as st:
            assert st.is_locked()
            with pytest.raises(StoreBusyError, match="sweep 'holder'"):
                st.lock("me")
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    with ResultStore(store) as st:
        st.lock("me")  # released by the kernel when the holder was killed
        st.unlock()


def test_concurrent_writers_are_serialised_not_corrupted(tmp_path):
    """Two processes write 150 rows each, one transaction per row, into one store at the same time."""
    store = tmp_path / "s.sqlite"
    code = textwrap.dedent("""
        import sys
        from coilbench.sweep import ResultStore, expand, parse_spec
        name, path = sys.argv[1], sys.argv[2]
        spec = parse_spec('[sweep]\\nname = "%s"\\nscene = "belt-meander"\\nbackend = "sweep-toy"\\n'
                          '[grid]\\n"run.seed" = {linspace = [0, 149, 150]}\\n'.replace("%s", name))
        pts = expand(spec)
        st = ResultStore(path)
        st.register_sweep(spec, "sweep-toy", pts, {p.index: "/nonexistent" for p in pts},
                          lambda p: ({"run.seed": p.index}, {}))
        for p in pts:
            st.record(name, p.key, {"metrics": {"i": p.index}}, status="failed", message=name)
        st.close()
    """)
    procs = [subprocess.Popen([sys.executable, "-c", code, n, str(store)]) for n in ("a", "b")]
    assert [p.wait(timeout=60) for p in procs] == [0, 0]
    with ResultStore(store) as st:
        c = st.counts()
        assert c["a"]["failed"] == 150 and c["b"]["failed"] == 150
        assert sorted(r["metrics"]["i"] for r in st.rows("a")) == list(range(150))
        assert all(r["attempts"] == 1 for r in st.rows())
        assert [r[0] for r in st.db.execute("PRAGMA integrity_check")] == ["ok"]


def test_export_csv_and_parquet_flatten_params_derived_and_metrics(tmp_path):
    store = tmp_path / "s.sqlite"
    run_sweep(_spec(), store, workers=0, quiet=True)
    with ResultStore(store) as st:
        st.export(tmp_path / "x.csv")
        rows = list(csv.DictReader(open(tmp_path / "x.csv")))
        assert len(rows) == 3
        assert {"param.belt.speed", "derived.epsilon", "metric.amplitude_bar", "status"} <= set(rows[0])
        assert sorted(round(float(r["derived.epsilon"]), 9) for r in rows) == [0.1, 0.5, 0.9]
        pq = pytest.importorskip("pyarrow.parquet")
        st.export(tmp_path / "x.parquet")
        t = pq.read_table(tmp_path / "x.parquet")
        assert t.num_rows == 3 and "metric.wavelength_bar" in t.column_names
        with pytest.raises(ConfigError, match=r"--export: the file must end in .csv or .parquet"):
            st.export(tmp_path / "x.xlsx")


def test_a_file_that_is_not_a_store_is_refused(tmp_path):
    bad = tmp_path / "bad.sqlite"
    bad.write_text("not a database at all" * 100)
    with pytest.raises(StoreError, match=r"is not a coilbench results store"):
        ResultStore(bad)
    with pytest.raises(StoreError, match=r"--store: no results store at"):
        ResultStore(tmp_path / "none.sqlite", create=False)


def test_resuming_a_sweep_whose_points_changed_is_refused_clearly(tmp_path):
    # the same sweep name and point indices, but other parameters (as after an edit of [set], or a new scene
    # key in coilbench's schema): refused with the sweep named, never a crash or a silent mix of results
    store = tmp_path / "s.sqlite"
    run_sweep(_spec(), store, workers=0, quiet=True)
    changed = parse_spec(SPEC.format(name="s").replace('"run.duration" = 1.0', '"run.duration" = 2.0'))
    with pytest.raises(StoreError, match=r"sweep 's' in .*: point 0 is stored with other parameters"):
        run_sweep(changed, store, workers=0, quiet=True)
    with ResultStore(store) as st:   # nothing of the refused sweep was written
        rows = st.rows("s")
        assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)

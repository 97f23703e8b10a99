"""The edges a new user hits on the command line: --version, closed pipes, scene listings with every key, help
texts, exact range bounds, unreadable scene files, progress lines, light start-up, and output paths and empty
selections of the sweep and figure commands (checked before any work, one-line errors, exit code 2)."""
from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from coilbench.cli import build_parser, main
from coilbench.scene import load_scene, preset_names
from coilbench.schema import keys_for_kind

ROOT = Path(__file__).resolve().parent.parent


def _subparsers():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def _err(argv, capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("coilbench: error: "), err
    return err


# ------------------------------------------------------------------------------------------ manners

def test_version(capsys):
    from coilbench import __version__
    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0 and capsys.readouterr().out.strip() == f"coilbench {__version__}"


@pytest.mark.parametrize("argv, code", [(["scenes"], 141), (["scenes", "--keys", "belt"], 141),
                                        (["scenes", "--show", "cantilever"], 141), (["run", "--help"], 0)])
def test_a_closed_pipe_ends_quietly(argv, code):
    """``coilbench scenes | head -1``: the reader is gone before the output is written."""
    r, w = os.pipe()
    os.close(r)
    try:
        p = subprocess.run([sys.executable, "-m", "coilbench", *argv], stdout=w, stderr=subprocess.PIPE, text=True,
                           cwd=ROOT)
    finally:
        os.close(w)
    assert "Traceback" not in p.stderr and "BrokenPipeError" not in p.stderr, p.stderr
    assert p.returncode == code  # 141: as a process ended by SIGPIPE (argparse's help ignores the closed pipe)


def test_scenes_show_prints_every_key_with_its_value(capsys):
    for name in ("belt-meander", "cantilever", "whip-loop", "perversion"):
        assert main(["scenes", "--show", name]) == 0
        text = capsys.readouterr().out
        sc = load_scene(name)
        for key, v in sc.params.items():
            sec, k = key.split(".", 1)
            assert (f"# {k} = (unset)" if v is None else f"\n{k} = ") in text, (name, key)
        tables = tomllib.loads(text)  # and it loads back as the same scene
        assert sum(len(t) for s, t in tables.items() if s != "scene") == sum(v is not None for v in sc.params.values())
    assert main(["scenes", "--show", "belt-meander"]) == 0
    text = capsys.readouterr().out
    # keys the preset does not set are listed with their defaults
    for line in ("seed = 0  # [-]", "twist = true  # [-]", "alpha = 5.0  # [-]", 'friction = "none"  # [-]',
                 "duration = 60.0  # [s], default 10"):
        assert line in text


def test_scenes_keys_lists_every_key_of_a_kind(capsys):
    from coilbench.schema import KIND_SECTIONS
    for kind in KIND_SECTIONS:
        assert main(["scenes", "--keys", kind]) == 0
        lines = capsys.readouterr().out.splitlines()
        heads = [ln for ln in lines if not ln.startswith(" ")]
        schema = keys_for_kind(kind)
        assert [h.split()[0] for h in heads] == list(schema)
        for h, p in zip(heads, schema.values()):
            assert f"[{p.unit}]" in h and p.range_text in h and "; default " in h
    assert main(["scenes", "--keys", "perversion"]) == 0
    assert "perversion.tension  [N]" in capsys.readouterr().out
    err = _err(["scenes", "--keys", "blet"], capsys)
    assert "--keys: must be a scene kind (cantilever, belt, whip, perversion" in err
    assert "got 'blet'; did you mean 'belt'?" in err


def test_help_texts(capsys):
    parsers = _subparsers()
    for name, p in parsers.items():
        assert "``" not in p.format_help(), name
    assert "``" not in build_parser().format_help()
    run_help = parsers["run"].format_help()
    from coilbench.backends import BACKENDS
    for b in BACKENDS:
        assert f"\n  {b} " in run_help, b
    sweep_help = parsers["sweep"].format_help()
    assert "default runs/sweeps.sqlite" in sweep_help


def test_range_bounds_are_printed_exactly(capsys):
    err = _err(["run", "belt-meander", "--set", "run.seed=-1"], capsys)
    assert "run.seed: must be an integer in [0, 2147483647] [-], got -1" in err
    err = _err(["run", "belt-meander", "--set", "rod.young=0"], capsys)
    assert "rod.young: must be a finite number in (0, 1000000000000] [Pa], got 0" in err


def test_non_utf8_scene_file_names_the_file(tmp_path, capsys):
    f = tmp_path / "latin1.toml"
    f.write_bytes('[scene]\nkind = "belt"\ndescription = "d\xe9p\xf4t"\n'.encode("latin-1"))
    err = _err(["run", str(f)], capsys)
    assert str(f) in err and "not UTF-8" in err
    d = tmp_path / "folder.toml"
    d.mkdir()
    err = _err(["run", str(d)], capsys)
    assert f"scene file '{d}' is a folder" in err


# ------------------------------------------------------------------------------------------ progress

def test_progress_prints_plain_lines_when_not_a_terminal():
    from coilbench.progress import Progress
    buf = io.StringIO()
    p = Progress("run", output=buf, interval=0.0)
    p(0.0, "start")
    p(0.5, "half")
    p(1.0, "done")
    text = buf.getvalue()
    assert "\r" not in text and text.count("\n") == 3
    assert "nan" not in text and "eta    --" in text.splitlines()[0]
    buf = io.StringIO()
    p = Progress("run", output=buf, interval=2.0)     # elsewhere than a terminal: at most every 10 s
    for k in range(50):
        p(k / 50, "")
    p(1.0, "")
    assert buf.getvalue().count("\n") == 2            # the first line and the last
    tty = io.StringIO()
    p = Progress("run", output=tty, interval=0.0, terminal=True)
    p(0.0, "")
    p(1.0, "")
    assert tty.getvalue().count("\r") == 2 and "nan" not in tty.getvalue()


# ------------------------------------------------------------------------------------------ start-up

HEAVY = ("numpy", "scipy", "matplotlib", "numba", "mujoco", "cv2", "rerun", "dask")


@pytest.mark.parametrize("argv", [["scenes"], ["--version"], ["--help"], ["run", "--help"], ["scenes", "--keys", "belt"],
                                  ["sweep", "--help"], ["tradeoff", "--help"], ["figure", "--help"],
                                  ["classify", "trace.csv", "--lgb", "0"]])
def test_light_commands_import_no_heavy_module(argv):
    code = ("import sys\nfrom coilbench.cli import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            f"heavy = sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})\n"
            "sys.stderr.write('HEAVY=' + ','.join(sorted({m.split('.')[0] for m in heavy})) + '\\n')\n")
    env = {k: v for k, v in os.environ.items() if k != "COILBENCH_BACKENDS"}  # the tests' plugin backends import numpy
    p = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT, env=env)
    line = [ln for ln in p.stderr.splitlines() if ln.startswith("HEAVY=")]
    assert line == ["HEAVY="], p.stderr[-2000:]


def test_presets_listing_matches_the_scenes(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(preset_names())
    for line, name in zip(out, preset_names()):
        sc = load_scene(name)
        assert line.split()[0] == name and f"[{sc.kind}, {sc.backend}]" in line and sc.description in line


# ------------------------------------------------------------------------------------------ DER time step

def test_der_refuses_a_feed_of_a_segment_or_more_per_step(tmp_path, capsys):
    """belt-meander at numerics.dt = 0.5 s feeds 11.5 mm of rod per step with 10 mm segments: it failed with a
    ZeroDivisionError after 0 steps (the top free edge folded); it is refused up front, with the bound."""
    out = tmp_path / "x"
    err = _err(["run", "belt-meander", "--set", "numerics.dt=0.5", "--set", "run.duration=10", "--out", str(out)],
               capsys)
    assert "numerics.dt: must be < numerics.dl / deploy.speed = 0.4347826086956522 [s] for --backend der" in err
    assert "got 0.5" in err and not out.exists()
    from coilbench.backends import der
    from coilbench.schema import ConfigError
    sc = load_scene("belt-meander", {"numerics.dt": 0.4347826086956522})   # exactly one segment per step
    with pytest.raises(ConfigError, match="numerics.dt: must be <"):
        der.check(sc)
    der.check(load_scene("belt-meander", {"numerics.dt": 0.43}))
    der.check(load_scene("belt-meander", {"numerics.dt": 0.5, "numerics.dl": 0.012}))  # 11.5 mm < 12 mm
    der.check(load_scene("cantilever", {"numerics.dt": 5.0}))                          # static: no feed


# ------------------------------------------------------------------------------------------ sweeps

TOY = """
[sweep]
name = "{name}"
scene = "belt-meander"
backend = "{backend}"
[set]
"run.duration" = 0.01
[grid]
eps = [0.1, 0.5]
"""


def _spec(tmp_path, name="t", backend="sweep-toy", extra="") -> Path:
    f = tmp_path / f"{name}.toml"
    f.write_text(TOY.format(name=name, backend=backend) + extra)
    return f


@pytest.fixture()
def toy_store(tmp_path):
    store = tmp_path / "s.sqlite"
    assert main(["sweep", str(_spec(tmp_path)), "--workers", "0", "--store", str(store), "--quiet"]) == 0
    return store


def test_sweep_store_is_checked_before_any_work(tmp_path, capsys):
    spec = _spec(tmp_path)
    d = tmp_path / "a-folder"
    d.mkdir()
    err = _err(["sweep", str(spec), "--workers", "0", "--store", str(d)], capsys)
    assert f"--store: must be a writable file path [path], got '{d}' (an existing folder)" in err
    f = tmp_path / "file"
    f.write_text("x")
    err = _err(["sweep", str(spec), "--workers", "0", "--store", str(f / "s.sqlite")], capsys)
    assert "--store: must be a writable file path [path]" in err and "is a file, not a folder" in err
    assert list(d.iterdir()) == [] and not (tmp_path / "s-runs").exists()
    for argv in (["sweep", "--status"], ["sweep", "--check"], ["figure", "tau-eps", "--out", str(tmp_path / "t.png")]):
        err = _err([*argv, "--store", str(d)], capsys)
        assert f"--store: must be a results store file [path], got '{d}' (a folder)" in err


def test_sweep_bad_scheduler_address_before_the_store_is_created(tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    for addr in ("notaurl", "tcp://host"):
        err = _err(["sweep", str(_spec(tmp_path)), "--scheduler", addr, "--store", str(store)], capsys)
        assert f"--scheduler: must be a Dask scheduler address such as tcp://host:8786, got '{addr}'" in err
        assert "missing port number" in err
    assert not store.exists() and list(tmp_path.iterdir()) == [tmp_path / "t.toml"]


def test_a_wrong_sweep_name_or_an_empty_selection_is_an_error(toy_store, tmp_path, capsys):
    err = _err(["sweep", "--status", "--store", str(toy_store), "--sweep", "nope"], capsys)
    assert f"--sweep: no sweep 'nope' in {toy_store} (sweeps: t)" in err
    out = tmp_path / "x.csv"
    err = _err(["sweep", "--export", str(out), "--store", str(toy_store), "--sweep", "nope"], capsys)
    assert "--sweep: no sweep 'nope'" in err and not out.exists()
    assert main(["sweep", "--export", str(out), "--store", str(toy_store), "--sweep", "t"]) == 0
    assert "exported 2 runs" in capsys.readouterr().out and len(out.read_text().splitlines()) == 3
    empty = tmp_path / "empty.sqlite"
    from coilbench.sweep import ResultStore
    ResultStore(empty).close()
    err = _err(["sweep", "--export", str(tmp_path / "y.csv"), "--store", str(empty)], capsys)
    assert "--export: no runs in" in err and not (tmp_path / "y.csv").exists()
    err = _err(["sweep", str(_spec(tmp_path)), "--sweep", "t", "--workers", "0", "--store", str(toy_store)], capsys)
    assert "--sweep: only used with --status or --export" in err


def test_sweep_export_path_is_checked_before_the_store_is_read(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    err = _err(["sweep", "--export", str(f / "x.csv"), "--store", str(tmp_path / "none.sqlite")], capsys)
    assert "--export: must be a writable file path [path]" in err
    err = _err(["sweep", "--export", str(tmp_path / "x.xlsx"), "--store", str(tmp_path / "none.sqlite")], capsys)
    assert "--export: the file must end in .csv or .parquet" in err


def test_status_after_a_kill_says_the_running_rows_are_stale(toy_store, capsys):
    from coilbench.sweep import ResultStore
    with ResultStore(toy_store) as st:  # as a sweep killed with its runs submitted leaves them
        st.mark_running("t", [r["run_key"] for r in st.rows("t")])
    assert main(["sweep", "--status", "--store", str(toy_store)]) == 0
    out = capsys.readouterr().out
    assert "stale 2 (left 'running' by an interrupted sweep: re-run it to resume)" in out and "running 2" not in out


def test_a_bad_backend_in_a_spec_is_named_as_the_spec_names_it(tmp_path, capsys):
    err = _err(["sweep", str(_spec(tmp_path, backend="dre")), "--workers", "0", "--store", str(tmp_path / "s.sqlite")],
               capsys)
    assert "sweep.backend: unknown backend 'dre'; did you mean 'der'?" in err and "--backend" not in err
    err = _err(["sweep", str(_spec(tmp_path, backend="whip")), "--workers", "0", "--store", str(tmp_path / "s.sqlite")],
               capsys)
    assert "sweep.backend whip cannot run a scene of kind 'belt'" in err
    assert not (tmp_path / "s.sqlite").exists()


def test_a_sweep_point_the_backend_refuses_stops_the_sweep_before_any_work(tmp_path, capsys):
    spec = _spec(tmp_path, backend="der").read_text().replace('"run.duration" = 0.01', '"run.duration" = 1.0\n'
                                                                '"numerics.dt" = 0.5')
    f = tmp_path / "dt.toml"
    f.write_text(spec)
    err = _err(["sweep", str(f), "--workers", "0", "--store", str(tmp_path / "s.sqlite")], capsys)
    assert "point 0 (eps=0.1): numerics.dt: must be < numerics.dl / deploy.speed" in err
    assert not (tmp_path / "s.sqlite").exists()


def test_non_utf8_sweep_spec_names_the_file(tmp_path, capsys):
    f = tmp_path / "latin1.toml"
    f.write_bytes(TOY.format(name="caf\xe9", backend="sweep-toy").encode("latin-1"))
    err = _err(["sweep", str(f), "--workers", "0", "--store", str(tmp_path / "s.sqlite")], capsys)
    assert str(f) in err and "not UTF-8" in err


def test_crosscheck_checks_its_output_folder_before_any_work(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    err = _err(["crosscheck", "belt-meander", "--backends", "der", "--out", str(f)], capsys)
    assert f"--out: must be a writable folder [path], got '{f}' (an existing file)" in err
    err = _err(["crosscheck", "belt-meander", "--backends", "der", "--out", str(f / "sub")], capsys)
    assert "is a file, not a folder" in err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("argv", [["run", "cantilever", "--backend", "der", "--out", "/proc/coilbench-out"],
                                  ["run", "cantilever", "--backend", "der", "--record", "/proc/coilbench.rrd"]])
def test_an_output_path_on_a_pseudo_filesystem_is_refused_before_any_work(argv, capsys):
    """/proc passes the permission bits for root but refuses any new entry: the check creates and removes a
    probe, so the refusal is the one-line error, not a traceback from the first write."""
    err = _err(argv, capsys)
    assert f"got '{argv[-1]}'" in err and "not writable" in err


def test_an_unforeseen_failure_is_one_line_with_its_place(monkeypatch, capsys):
    """A defect in a command is one line naming the exception and its file:line, exit code 1; with
    COILBENCH_DEBUG set the traceback propagates for a report."""
    import coilbench.cli as cli

    def broken(args):
        return {}["missing"]

    monkeypatch.setattr(cli, "_cmd_scenes", broken)
    monkeypatch.delenv("COILBENCH_DEBUG", raising=False)
    assert main(["scenes"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("coilbench: internal error: KeyError: 'missing' (at test_cli_edges.py:") and \
        "COILBENCH_DEBUG=1" in err, err
    monkeypatch.setenv("COILBENCH_DEBUG", "1")
    with pytest.raises(KeyError):
        main(["scenes"])


@pytest.mark.parametrize("argv, text", [(["run"], "required: scene"), (["sweep", "x", "--workers", "abc"],
                                        "invalid int value: 'abc'"), (["nosuch"], "invalid choice: 'nosuch'")])
def test_a_malformed_command_line_is_one_line(argv, text, capsys):
    with pytest.raises(SystemExit) as ex:
        main(argv)
    err = capsys.readouterr().err
    assert ex.value.code == 2 and err.count("\n") == 1 and text in err and "--help)" in err, err

"""The scene/CLI contract: presets, --set overrides, and bad-input messages (exit code 2)."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from coilbench.cli import main
from coilbench.scene import load_scene, parse_set, preset_names
from coilbench.schema import ConfigError

ROOT = Path(__file__).resolve().parent.parent
BELT_PRESETS = ["belt-meander", "belt-stretched", "belt-alternating", "belt-translated", "belt-static",
                "belt-static-curved"]


def test_presets_exist_and_load():
    names = preset_names()
    for n in ["cantilever", *BELT_PRESETS]:
        assert n in names
        sc = load_scene(n)
        assert sc.description


def test_scenes_lists_every_preset(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for n in preset_names():
        assert n in out


def test_scenes_show_prints_toml_that_reloads(capsys, tmp_path):
    assert main(["scenes", "--show", "belt-meander"]) == 0
    text = capsys.readouterr().out
    f = tmp_path / "copy.toml"
    f.write_text(text)
    a, b = load_scene(str(f)), load_scene("belt-meander")
    assert a.params == b.params


@pytest.mark.parametrize("name", BELT_PRESETS)
def test_every_canonical_key_overridable_on_belt_presets(name):
    over = {"rod.radius": 1.5e-3, "rod.density": 1100.0, "rod.young": 1.2e6, "rod.poisson": 0.45,
            "rod.kappa_n": 3.0, "deploy.height": 0.4, "deploy.speed": 0.03, "belt.speed": 0.01,
            "run.duration": 1.0, "numerics.dl": 2e-3, "numerics.dt": 5e-3}
    sc = load_scene(name, over)
    for k, v in over.items():
        assert sc.params[k] == v


def test_paper_example_points_have_the_published_epsilon():
    eps = {n: load_scene(n).derived()["epsilon"] for n in BELT_PRESETS[:4]}
    assert eps["belt-meander"] == pytest.approx(0.3 / 2.3)
    assert eps["belt-stretched"] == pytest.approx(1.5 / 4.5)
    assert eps["belt-alternating"] == pytest.approx(0.5)
    assert eps["belt-translated"] == pytest.approx(0.7)
    d = load_scene("belt-meander").derived()
    assert d["Lgb_m"] == pytest.approx(0.0330, rel=0.01)       # paper: 3.3 cm
    assert d["H_bar"] == pytest.approx(0.5 / d["Lgb_m"])
    assert load_scene("belt-static-curved").derived()["kappa_n_bar"] == pytest.approx(0.69, abs=0.01)


def test_set_parses_toml_scalars():
    assert parse_set(["a.b=1e-3", "c.d=true", "e.f=\"x\"", "g.h=abc"]) == {
        "a.b": 1e-3, "c.d": True, "e.f": "x", "g.h": "abc"}


def _err(argv, capsys) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


def test_unknown_key_suggests_nearest(capsys):
    err = _err(["run", "belt-meander", "--set", "rod.radus=1e-3"], capsys)
    assert "unknown key 'rod.radus'" in err and "did you mean 'rod.radius'?" in err


def test_negative_value_names_key_unit_range_value(capsys):
    err = _err(["run", "belt-meander", "--set", "rod.radius=-0.001"], capsys)
    assert "rod.radius: must be a finite number in (0, 0.1] [m], got -0.001" in err


@pytest.mark.parametrize("val", ["nan", "inf", "-inf"])
def test_non_finite_refused(capsys, val):
    err = _err(["run", "belt-meander", "--set", f"numerics.dt={val}"], capsys)
    assert "numerics.dt: must be a finite number in (0, 10] [s], got" in err


def test_malformed_toml_names_file_and_line(capsys, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[scene]\nkind = "belt"\n[rod]\nradius = = 1\n')
    err = _err(["run", str(f)], capsys)
    assert str(f) in err and "malformed TOML" in err and "line 4" in err


def test_backend_that_cannot_run_scene(capsys):
    err = _err(["run", "cantilever", "--backend", "whip"], capsys)
    assert "--backend whip cannot run a scene of kind 'cantilever'" in err
    assert "backends for 'cantilever': der" in err


def test_unknown_backend(capsys):
    err = _err(["run", "cantilever", "--backend", "mujocoo"], capsys)
    assert "unknown backend 'mujocoo'; did you mean 'mujoco'?" in err


def test_unknown_scene(capsys):
    err = _err(["run", "belt-meandr"], capsys)
    assert "unknown scene 'belt-meandr'; did you mean 'belt-meander'?" in err


def test_belt_faster_than_injection_refused(capsys):
    err = _err(["run", "belt-meander", "--set", "belt.speed=0.05"], capsys)
    assert "belt.speed: must be <= deploy.speed = 0.023 [m/s]" in err and "got 0.05" in err


def test_wrong_type_refused():
    with pytest.raises(ConfigError, match=r"run.twist: must be true or false \[-\], got 'maybe'"):
        load_scene("belt-meander", {"run.twist": "maybe"})


def test_python_dash_m_entry_point():
    r = subprocess.run([sys.executable, "-m", "coilbench", "scenes"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and "belt-meander" in r.stdout


FORBIDDEN = {"mujoco", "cv2", "rerun", "matplotlib", "coilbench"}


def test_solvers_import_nothing_from_io_or_mujoco():
    """Statically: no import statement under solvers/ names mujoco, cv2, rerun, matplotlib or coilbench."""
    bad = []
    for f in (ROOT / "solvers").rglob("*.py"):
        tree = ast.parse(f.read_text(), filename=str(f))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            bad += [f"{f.relative_to(ROOT)}: {n}" for n in names if n.split(".")[0] in FORBIDDEN]
    assert not bad, bad


def test_solvers_import_at_runtime_without_io_modules():
    """Dynamically: importing every solvers module in a fresh interpreter loads none of them."""
    code = ("import sys, pkgutil, importlib, solvers\n"
            "for m in pkgutil.walk_packages(solvers.__path__, 'solvers.'):\n"
            "    importlib.import_module(m.name)\n"
            f"bad = sorted(k for k in sys.modules if k.split('.')[0] in {sorted(FORBIDDEN)!r})\n"
            "print(bad); sys.exit(1 if bad else 0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr

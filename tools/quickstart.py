#!/usr/bin/env python3
"""The README's two commands. Each creates or reuses a virtual environment and installs coilbench.

    python3 tools/quickstart.py demo    # the main job on the default scene; prints where outputs are
    python3 tools/quickstart.py test    # the whole test suite (both MuJoCo environments)

Environments (override the folder with COILBENCH_VENV):
    .venv        coilbench with all extras (MuJoCo 4.x) and the test tools
    .venv-cable  MuJoCo 3.17 (cable plugin), for the 'cable'-marked tests only
Only the Python standard library is used here, so this runs on a bare Python 3.11.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CABLE_MUJOCO = "mujoco==3.17.0"


def _venv_python(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def ensure_venv(venv: Path, extras: str, extra_pkgs: tuple[str, ...] = ()) -> Path:
    """Create ``venv`` if needed and (re)install coilbench[extras] when pyproject.toml changed."""
    py = _venv_python(venv)
    if not py.exists():
        print(f"[quickstart] creating virtual environment {venv}", flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
    key = hashlib.sha256((ROOT / "pyproject.toml").read_bytes() + repr((extras, extra_pkgs)).encode()).hexdigest()
    stamp = venv / ".coilbench-install-stamp"
    if not stamp.exists() or stamp.read_text() != key:
        print(f"[quickstart] installing coilbench[{extras}] {' '.join(extra_pkgs)} into {venv}", flush=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "-e", f"{ROOT}[{extras}]", *extra_pkgs], check=True)
        stamp.write_text(key)
    return py


def main(argv: list[str]) -> int:
    if len(argv) != 1 or argv[0] not in ("demo", "test"):
        print(__doc__)
        return 2
    venv = Path(os.environ.get("COILBENCH_VENV", ROOT / ".venv"))
    py = ensure_venv(venv, "all,test")
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    if argv[0] == "demo":
        out = ROOT / "runs" / "quickstart"
        cmd = [str(py), "-m", "coilbench", "crosscheck", "belt-meander", "--out", str(out)]
        return subprocess.run(cmd, cwd=ROOT, env=env).returncode
    # test: the main suite, then the MuJoCo 3.x cable tests in their own environment
    rc = subprocess.run([str(py), "-m", "pytest", "-m", "not cable", "-q"], cwd=ROOT, env=env).returncode
    cable_venv = Path(os.environ.get("COILBENCH_CABLE_VENV", ROOT / ".venv-cable"))
    cpy = ensure_venv(cable_venv, "test", (CABLE_MUJOCO,))
    rc2 = subprocess.run([str(cpy), "-m", "pytest", "-m", "cable", "-q"], cwd=ROOT, env=env).returncode
    if rc2 == 5:  # no cable test collected: the second environment tested nothing
        print("[quickstart] error: no 'cable' test was collected in the MuJoCo 3.x environment", flush=True)
    return rc or rc2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

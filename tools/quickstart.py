#!/usr/bin/env python3
"""The README's two commands. Each creates or reuses a virtual environment and installs coilbench.

    python3 tools/quickstart.py demo    # the main job on the default scene; prints where outputs are
    python3 tools/quickstart.py test    # the whole test suite (both MuJoCo environments)

Environments (override the folder with COILBENCH_VENV):
    .venv        coilbench with all extras (MuJoCo 4.x) and the test tools
    .venv-cable  MuJoCo 3.17 (cable plugin), for the 'cable'-marked tests only
For the 'browser'-marked playback test, 'test' also installs Debian's chromium (apt-get, as root) and the
playwright package into .venv when they are missing; if either cannot be installed the test skips and says
why. COILBENCH_NO_BROWSER_INSTALL=1 leaves both alone.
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
CHROMIUM = Path("/usr/bin/chromium")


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


def ensure_browser(py: Path) -> None:
    """Install what the browser test needs when it is missing: Debian's chromium (as root, with apt-get) and the
    playwright package (into the environment of ``py``). Never fails: the test skips without them."""
    if os.environ.get("COILBENCH_NO_BROWSER_INSTALL"):
        return
    if not CHROMIUM.exists():
        apt = "/usr/bin/apt-get"
        if os.name == "posix" and Path(apt).exists() and os.geteuid() == 0:
            print("[quickstart] installing Debian's chromium for the browser test", flush=True)
            env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
            ok = subprocess.run([apt, "install", "-y", "-q", "chromium"], env=env,
                                stdout=subprocess.DEVNULL).returncode == 0
            if not ok:  # the package lists may be missing or old
                subprocess.run([apt, "update", "-q"], env=env, stdout=subprocess.DEVNULL)
                ok = subprocess.run([apt, "install", "-y", "-q", "chromium"], env=env,
                                    stdout=subprocess.DEVNULL).returncode == 0
            if not ok:
                print("[quickstart] note: chromium could not be installed; the browser test will skip", flush=True)
        else:
            print(f"[quickstart] note: no {CHROMIUM} (install Debian's chromium as root); the browser test will "
                  "skip", flush=True)
    has = subprocess.run([str(py), "-c", "import playwright.sync_api"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL).returncode == 0
    if not has:
        print("[quickstart] installing playwright for the browser test", flush=True)
        if subprocess.run([str(py), "-m", "pip", "install", "-q", "playwright"]).returncode != 0:
            print("[quickstart] note: playwright could not be installed; the browser test will skip", flush=True)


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
    # test: the main suite (with the browser test), then the MuJoCo 3.x cable tests in their own environment; the
    # cable environment is made first, because the main suite's three-backend cross-check runs mujoco-cable in it
    cable_venv = Path(os.environ.get("COILBENCH_CABLE_VENV", ROOT / ".venv-cable"))
    cpy = ensure_venv(cable_venv, "test", (CABLE_MUJOCO,))
    ensure_browser(py)
    rc = subprocess.run([str(py), "-m", "pytest", "-m", "not cable", "-q"], cwd=ROOT, env=env).returncode
    rc2 = subprocess.run([str(cpy), "-m", "pytest", "-m", "cable", "-q"], cwd=ROOT, env=env).returncode
    if rc2 == 5:  # no cable test collected: the second environment tested nothing
        print("[quickstart] error: no 'cable' test was collected in the MuJoCo 3.x environment", flush=True)
    return rc or rc2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

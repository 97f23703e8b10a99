#!/usr/bin/env python3
"""Stability at the extremes (issue 10), full size: every point stable or refused, as a table.

    python tools/stability_matrix.py [--backend der|mujoco|whip] [--full] [--out runs/stability]

Belt-scene rod extremes for der/mujoco (coilbench.stability.rod_belt_points), the whip extremes for
whip (whip_points). Without --full each run is short (the CI size); --full runs the preset duration.
Writes OUT/stability.md and OUT/stability.json.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coilbench.progress import Progress
from coilbench.stability import rod_belt_points, run_matrix, whip_points, write_matrix


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backend", default="der")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--out", default="runs/stability")
    a = ap.parse_args()
    out = Path(a.out) / a.backend
    pts = whip_points(full=a.full) if a.backend == "whip" else rod_belt_points(a.backend, full=a.full)
    res = run_matrix(pts, out, progress=Progress("stability", interval=0.0))
    write_matrix(res, out)
    print((out / "stability.md").read_text())
    bad = [o for o in res if o.verdict not in ("stable", "refused")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Stability at the extremes (issue 10), full size: every point stable or refused, as a table.

    python tools/stability_matrix.py [--backend der|mujoco|whip|perversion] [--full] [--out runs/stability]

Belt-scene rod extremes for der/mujoco (coilbench.studies.stability.rod_belt_points), the whip extremes for
whip (whip_points), the perversion extremes for perversion (perversion_points: T from 1e-3 T_c to
(1 - 1e-4) T_c x Gamma in {2/3, 1} x A in {0.5, 1, 2} with --full; the points at 1e-3 T_c take minutes each).
Without --full each run is short (the CI size); --full runs the preset duration.
MuJoCo points run with the settings coilbench.mujoco derives, and a MotionProbe checks the invariants
during the run (every stability.PROBE_EVERY steps: edge strain of the whole rod, vertex speed against the
energy bound), not only on the final state. The MuJoCo matrix at the short duration takes about 4 min of
CPU (the H_bar = 121 point alone about 1.5 min).
Writes OUT/stability.md and OUT/stability.json.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coilbench.progress import Progress
from coilbench.studies.stability import perversion_points, rod_belt_points, run_matrix, whip_points, write_matrix


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backend", default="der")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--out", default="runs/stability")
    a = ap.parse_args()
    out = Path(a.out) / a.backend
    if a.backend == "perversion":
        pts = perversion_points(full=a.full)
    else:
        pts = whip_points(full=a.full) if a.backend == "whip" else rod_belt_points(a.backend, full=a.full)
    res = run_matrix(pts, out, progress=Progress("stability", interval=0.0))
    write_matrix(res, out)
    print((out / "stability.md").read_text())
    bad = [o for o in res if o.verdict not in ("stable", "refused")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Benchmark: natural-parameter continuation of 50 perversions across the tension range.

    python tools/perversion_bench.py [--n-orbits 50] [--t-stop 0.05] [--repeat 1]

kappa_hat = 1, A = 1, Gamma = 0.75, T from 0.999 T_c down to --t-stop T_c. Prints wall and CPU time (the CPU time is
the better measure on a shared machine), the mesh sizes, the largest invariant drift and the number of step halvings.
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from coilbench.benchmarking import timed
from solvers.perversion import ContinuationOptions, RodParams, continue_family


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n-orbits", type=int, default=50)
    ap.add_argument("--t-stop", type=float, default=0.05)
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args(argv)
    p = RodParams(kappa_hat=1.0, A=1.0, Gamma=0.75)
    opt = ContinuationOptions(T_start_fraction=0.999, T_stop_fraction=a.t_stop, n_orbits=a.n_orbits)
    for r in range(a.repeat):
        fam, cpu, wall = timed(continue_family, p, opt)
        nodes = np.array([o.n_nodes for o in fam.orbits])
        print(f"run {r + 1}: {fam.status.value}: {fam.message}")
        print(f"  {len(fam.orbits)} orbits, T/T_c {fam.T[0] / p.T_c:.4f} .. {fam.T[-1] / p.T_c:.4f}, "
              f"kappa {fam.kappa[0]:.4g} .. {fam.kappa[-1]:.4g}")
        print(f"  wall {wall:.2f} s, CPU {cpu:.2f} s ({1e3 * cpu / max(len(fam.orbits), 1):.0f} ms CPU per orbit); "
              f"target < 10 s")
        print(f"  BVP solves {fam.n_solves}, step halvings {fam.n_halvings}, mesh nodes {nodes.min()}..{nodes.max()}, "
              f"max invariant drift {np.max(fam.max_invariant_drift):.2e}")
        print(f"  load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())

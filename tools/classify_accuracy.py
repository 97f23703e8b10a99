"""Per-class accuracy of the pattern classifier on generated, labelled traces.

    nice python tools/classify_accuracy.py [--n 30] [--seeds 2026 7] [--noise 0 0.005 0.01]

Prints, for each seed and noise level, the confusion (true label -> predicted counts) and the accuracy
overall, per class, and on the hard cases only. Seed 1 is the one the thresholds were tuned on.
"""
from __future__ import annotations

import argparse
import collections

from coilbench.patterns.classify import LABELS, classify_trace
from coilbench.patterns.synthetic import make_dataset

LGB = 0.033


def evaluate(n: int, seed: int, noise: float) -> None:
    ds = make_dataset(n, seed=seed, noise_bar=noise)
    conf = collections.defaultdict(collections.Counter)
    hard_ok = collections.Counter()
    hard_n = collections.Counter()
    for label, tr, hard in ds:
        got = classify_trace(tr, LGB).label
        conf[label][got] += 1
        if hard:
            hard_n[label] += 1
            hard_ok[label] += got == label
    right = sum(conf[lab][lab] for lab in LABELS)
    print(f"seed {seed}, noise {noise} L_gb: {right}/{len(ds)} = {right / len(ds):.1%}")
    for lab in LABELS:
        tot = sum(conf[lab].values())
        wrong = {k: v for k, v in conf[lab].items() if k != lab}
        print(f"  {lab:20s} {conf[lab][lab]:3d}/{tot:<3d} hard {hard_ok[lab]}/{hard_n[lab]}  confused with: {wrong or '-'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=30, help="traces per class")
    ap.add_argument("--seeds", type=int, nargs="+", default=[2026, 7])
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.005, 0.01], help="[L_gb]")
    args = ap.parse_args()
    for seed in args.seeds:
        for noise in args.noise:
            evaluate(args.n, seed, noise)


if __name__ == "__main__":
    main()

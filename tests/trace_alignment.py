"""Test geometry shared by the line-scan tests: an extracted trace against the trace it was made from."""
from __future__ import annotations

import numpy as np


def dense(xy, step=1e-4):
    """The polyline (n, 2) resampled every ``step`` [m], so that point-to-curve distances are not vertex-biased."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    si = np.arange(0.0, s[-1], step)
    return np.column_stack([np.interp(si, s, xy[:, 0]), np.interp(si, s, xy[:, 1])])


def align(extracted, reference, step=1e-4):
    """``extracted`` (m, 2) [m] translated onto ``reference`` (n, 2) [m] (the extractor's origin is a convention):
    centred on the reference's bounding box, then moved three times by the median offset to the nearest reference
    points. Returns (aligned trace, distance of each of its points to the reference curve)."""
    from scipy.spatial import cKDTree
    ref = dense(reference, step)
    tree = cKDTree(ref)
    ext = extracted + (reference.max(0) + reference.min(0)) / 2 - (extracted.max(0) + extracted.min(0)) / 2
    for _ in range(3):
        _, i = tree.query(ext)
        ext -= np.median(ext - ref[i], axis=0)
    d, _ = tree.query(ext)
    return ext, d

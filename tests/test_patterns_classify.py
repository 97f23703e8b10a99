"""Pattern classifier: accuracy on a held-out generated set, per class, and its contract."""
from __future__ import annotations

import collections
import dataclasses

import numpy as np
import pytest

from coilbench.patterns.classify import LABELS, Classification, classify_trace
from coilbench.patterns.synthetic import make_dataset, make_trace
from coilbench.schema import ConfigError

LGB = 0.033


def _confusion(dataset):
    conf = collections.defaultdict(collections.Counter)
    for label, tr, _hard in dataset:
        conf[label][classify_trace(tr, LGB).label] += 1
    return conf


@pytest.mark.parametrize("seed,noise", [(2026, 0.0), (7, 0.005)])
def test_accuracy_on_generated_set(seed, noise):
    # 7 classes x 30 = 210 traces, 40 % hard cases (tiny or folding meanders, irregular loops); the
    # seeds differ from the one the thresholds were tuned on (seed 1)
    ds = make_dataset(30, seed=seed, noise_bar=noise)
    conf = _confusion(ds)
    total = sum(sum(c.values()) for c in conf.values())
    right = sum(conf[lab][lab] for lab in LABELS)
    assert total == 210
    assert right / total >= 0.95, {k: dict(v) for k, v in conf.items()}
    for lab in LABELS:
        assert conf[lab][lab] / 30 >= 0.85, (lab, dict(conf[lab]))


def test_hard_cases_per_class():
    # hard cases only: 12 per class (tiny-amplitude and folding meanders, irregular loops, ...)
    ds = [d for d in make_dataset(12, seed=99, hard_fraction=1.0) if d[2]]
    conf = _confusion(ds)
    for lab in LABELS:
        assert conf[lab][lab] >= 10, (lab, dict(conf[lab]))
    c = classify_trace(ds[0][1], LGB)
    assert 0.0 <= c.confidence <= 1.0 and c.features["rule"]


def test_tiny_meander_versus_straight():
    x = np.linspace(0, 80, 8000)
    tiny = np.column_stack([x, 0.05 * np.sin(2 * np.pi * x / 10)]) * LGB
    flat = np.column_stack([x, 0.005 * np.sin(2 * np.pi * x / 10)]) * LGB
    assert classify_trace(tiny, LGB).label == "meandering"
    assert classify_trace(flat, LGB).label == "straight"


def test_classification_is_frozen_and_serialisable():
    c = classify_trace(make_trace("alternating loops", np.random.default_rng(0), lgb=LGB), LGB)
    assert isinstance(c, Classification)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.label = "x"
    d = c.as_dict()
    assert d["label"] == c.label and set(d) == {"label", "confidence", "features"}


def test_bad_input_is_a_config_error():
    with pytest.raises(ConfigError, match=r"lgb: must be a finite number in \(0, inf\) \[m\], got -1"):
        classify_trace(np.zeros((3, 2)) + [[0, 0], [1, 0], [2, 0]], -1)

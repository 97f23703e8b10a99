"""tools/pattern_selection.py's ramp campaign: the protocol of a ramp point and the split of a ramp run's trace into
one window per belt speed (at the metric schedule_trace_index)."""
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from coilbench.scene import load_scene
from coilbench.schema.core import belt_schedule

_spec = importlib.util.spec_from_file_location(
    "pattern_selection", Path(__file__).resolve().parents[1] / "tools" / "pattern_selection.py")
PS = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(PS)


def test_ramp_point_is_the_stated_protocol():
    pt = PS.ramp_point(15.0, 0.02, 0.5, 0, h_bar=True)
    sc = load_scene("belt-meander", {k: v for k, v in pt.items() if k != "H_bar"} | {"deploy.height": 15.0 * PS.LGB})
    sch = belt_schedule(sc.params)
    v, lgb = 0.02, PS.LGB
    assert len(sch) == 10 and sch[0][0] == pytest.approx(30 * lgb / v, abs=0.05)
    assert np.diff([t for t, _ in sch]) == pytest.approx(100 * lgb / v, abs=0.05)
    assert [1 - vb / v for _, vb in sch] == pytest.approx([0.05 * k for k in range(1, 11)], abs=1e-9)
    assert pt["run.duration"] == pytest.approx(sch[-1][0] + 100 * lgb / v, abs=0.05)
    # Fig. 3B point II: the last step is cut to eps 1/3
    ii = PS.ramp_point(0.5, 0.045, 1 - 0.030 / 0.045, 0, h_bar=False)
    sch = belt_schedule(load_scene("belt-meander", ii).params)
    assert [round(1 - vb / 0.045, 4) for _, vb in sch] == [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.3333]


def test_ramp_windows_split_the_trace_at_the_steps():
    lgb = PS.LGB
    s = np.arange(0, 60 * lgb, 0.01)
    straight = np.stack([-s, 0 * s], axis=1)
    x0 = straight[-1, 0]
    s2 = np.arange(0.01, 80 * lgb, 0.01)
    lam, amp = 9.0 * lgb, 1.3 * lgb
    wavy = np.stack([x0 - s2, amp * np.sin(2 * math.pi * s2 / lam)], axis=1)
    trace = np.vstack([straight, wavy])
    params = {"deploy.speed": 0.02, "belt.speed": 0.02}
    metrics = {"schedule_trace_index": [len(straight)], "schedule_speeds_mps": [0.017]}
    ws = PS.ramp_windows(trace, params, metrics, lgb)
    assert [w["points"] for w in ws] == [len(straight), len(wavy)]
    assert [round(w["eps"], 9) for w in ws] == [0.0, 0.15]
    assert ws[0]["pattern"] == "straight" and ws[1]["pattern"] == "meandering"
    assert ws[1]["A"] == pytest.approx(1.3, rel=0.05) and ws[1]["lambda"] == pytest.approx(9.0, rel=0.05)
    assert ws[1]["state"] == "wiggle" and ws[1]["loops"] == 0

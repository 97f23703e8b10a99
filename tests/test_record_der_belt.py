"""End to end: a short DER belt run recorded with --record, read back, equals the run's own outputs
(final rod state and deposited trace) to float32 precision (positions are logged as float32)."""
import json
import warnings

import numpy as np
import pytest



from coilbench.cli import main  # noqa: E402
from coilbench.replay import read_recording  # noqa: E402


def test_der_belt_run_round_trips_through_the_recording(tmp_path):
    out = tmp_path / "run"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rc = main(["run", "belt-meander", "--set", "run.duration=3", "--set", "deploy.height=0.1",
                   "--record", "--out", str(out), "-q"])
    assert rc == 0
    # the DER hands over its material frames in the sink's layout, so the director arrows are recorded
    assert not [w for w in caught if "directors" in str(w.message)], [str(w.message) for w in caught]
    summ = json.loads((out / "summary.json").read_text())
    assert summ["files"]["recording"].endswith("recording.rrd")
    rec = read_recording(out / "recording.rrd")
    final = np.load(out / "final_state.npz")["positions"]
    got = rec.rods["rod"].positions.data[-1]
    scale = np.abs(final).max()
    assert got.shape == final.shape
    assert np.abs(got - final).max() <= 2.0 ** -23 * scale
    trace = np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rec.final_trace.shape == trace.shape
    assert np.abs(rec.final_trace - trace).max() <= 2.0 ** -23 * max(np.abs(trace).max(), 1e-12)

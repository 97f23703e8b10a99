"""Parameter sweeps: specs (grid, list, hysteresis), Dask execution and the SQLite results store.

    from coilbench.sweep import load_spec, run_sweep, ResultStore
    report = run_sweep(load_spec("spec.toml"), "runs/sweeps.sqlite", workers=2)

See :mod:`coilbench.sweep.spec` for the spec format and :mod:`coilbench.sweep.store` for the store.
"""
from .engine import SweepReport, SweepStatus, execute_point, run_sweep  # noqa: F401
from .spec import HysteresisSpec, Point, SweepSpec, expand, load_spec, parse_spec, resolve_values  # noqa: F401
from .store import ResultStore, StoreBusyError, StoreError  # noqa: F401

"""Parameter sweeps: specs (grid, list, hysteresis), Dask execution and the SQLite results store.

Command line::

    coilbench sweep SPEC.toml [--workers N | --scheduler tcp://host:8786] [--store runs/sweeps.sqlite]
    coilbench sweep --status | --check | --export FILE.csv|FILE.parquet  [--store PATH] [--sweep NAME]
    coilbench figure NAME --store PATH [--sweep NAME] [--out FILE.png]       (coilbench.figures)

Python::

    from coilbench.sweep import load_spec, run_sweep, ResultStore
    report = run_sweep(load_spec("spec.toml"), "runs/sweeps.sqlite", workers=2)
    rows = ResultStore("runs/sweeps.sqlite").rows("spec-name", status=("ok",))

* :mod:`coilbench.sweep.spec`    the spec format; dimensionless axes (eps, H_bar, kappa_n_bar, Lgb via E,
  rho or r0) through :mod:`solvers.scales`; the hysteresis protocol (vb up then down in steps <= v/20).
* :mod:`coilbench.sweep.engine`  Dask distributed (a local cluster by default, or ``--scheduler``); each
  point is one ``coilbench.runner.run_scene`` call; resume, retry-once, hysteresis chains as Dask dependencies.
* :mod:`coilbench.sweep.store`   one row per run, written in transactions; a sweep lock; integrity check;
  CSV / Parquet export.
Packaged example specs: ``coilbench/sweeps/*.toml`` (``coilbench sweep NAME`` finds them by name).
"""
from .engine import SweepReport, SweepStatus, execute_point, run_sweep  # noqa: F401
from .spec import HysteresisSpec, Point, SweepSpec, expand, load_spec, parse_spec, resolve_values  # noqa: F401
from .store import ResultStore, StoreBusyError, StoreError  # noqa: F401

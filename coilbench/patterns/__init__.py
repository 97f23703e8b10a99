"""Trace metrics and the pattern classifier.

* :func:`coilbench.patterns.metrics.trace_metrics` -- dimensionless metrics of a deposited trace.
* :func:`coilbench.patterns.classify.classify_trace` -- one of :data:`coilbench.patterns.classify.LABELS`.
* :mod:`coilbench.patterns.synthetic` -- generated, labelled traces of every class.
"""
from .metrics import trace_metrics  # noqa: F401

"""Recording sinks. The solvers never see rerun: a backend receives a sink and calls it.

The default sink, :class:`NullRecorder`, does nothing. :func:`make_recorder` returns the
rerun sink (``coilbench.rerun_sink``) writing a ``.rrd`` file with no viewer spawned.

Sink interface (all arrays in SI units; ``step`` is the step index, ``t`` the sim time [s]):
    rod(step, t, positions (n_nodes, 3) [m], directors (n_edges, 3, 3) or None, name="rod")
    scalars(step, t, name_prefix, values: dict[str, float])     # energies [J], heel twist [-], ...
    trace(step, t, trace_xy (n, 2) [m])                         # deposited centreline, belt frame
    points(step, t, name, xyz (k, 3) [m])                       # nozzle, contact point, tip, ...
    strip(step, t, name, xy (n, 2))                             # planar states (whip), drawn at z = 0
    image(step, t, name, image (h, w) or (h, w, 3) uint8)       # line-scan image
    text(name, text)                                            # static document (scene parameters)
    close()
``wants(step)`` tells a backend whether this step is to be recorded (the stride).
"""
from __future__ import annotations

from pathlib import Path


class NullRecorder:
    """Does nothing; ``wants`` is always False, so backends skip the work of preparing data."""

    path = None

    def wants(self, step: int) -> bool:
        return False

    def rod(self, step, t, positions, directors=None, name="rod"):
        pass

    def scalars(self, step, t, name_prefix, values):
        pass

    def trace(self, step, t, trace_xy):
        pass

    def points(self, step, t, name, xyz):
        pass

    def strip(self, step, t, name, xy):
        pass

    def image(self, step, t, name, image):
        pass

    def text(self, name, text):
        pass

    def close(self):
        pass


def make_recorder(path: Path, *, scene, backend: str, stride: int = 10):
    """The rerun sink writing ``path`` (a .rrd file)."""
    from .rerun_sink import RerunRecorder
    return RerunRecorder(Path(path), scene=scene, backend=backend, stride=stride)

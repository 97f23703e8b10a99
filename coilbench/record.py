"""Recording sinks. The solvers never see rerun: a backend receives a sink and calls it.

The default sink, :class:`NullRecorder`, does nothing. :func:`make_recorder` returns the
rerun sink (``coilbench.rerun_sink``) writing a ``.rrd`` file with no viewer spawned.

Sink interface (all arrays in SI units; ``step`` is the step index (int >= 0), ``t`` the sim time [s]):
    rod(step, t, positions (n_nodes, 3) [m], directors (n_edges, 3, 3) or (n_nodes, 3, 3) or None,
        name="rod", twist=None)                                 # twist: (n_edges,) [rad] or None
        directors[e] holds the material frame of edge (or node) e as ROWS: directors[e, 0] = d1,
        directors[e, 1] = d2, directors[e, 2] = tangent (unit vectors, lab frame). The rerun sink checks
        on the first frame that row 2 is along the centreline and drops the directors (with a warning)
        if it is not.
    scalars(step, t, name_prefix, values: dict[str, float])     # energies [J], heel twist [rad], ...
    trace(step, t, trace_xy (n, 2) [m])                         # deposited centreline so far, belt frame
    belt(step, t, origin_xyz (3,) [m])                          # lab position of the belt frame's origin
    points(step, t, name, xyz (k, 3) [m])                       # nozzle, contact point, tip, shock fronts
    trail(step, t, name, xyz (3,) [m])                          # appends to a path drawn so far (tip path)
    strip(step, t, name, xy (n, 2) [m])                         # planar states (whip), drawn at z = 0
    image(step, t, name, image (h, w) or (h, w, 3) uint8)       # line-scan image
    family(index, value, positions (n_nodes, 3) [m], name="orbits", value_name="tension")
        # one member of a family of static states (perversion: one orbit per tension step);
        # index: member number (int >= 0), value: its parameter (e.g. tension [N])
    text(name, text)                                            # static document (scene parameters)
    finish(result)                                              # called by run_scene with the RunResult:
        # records its final rod state and trace (if not recorded at that step) and status/metrics
    close()
``wants(step)`` tells a backend whether this step is to be recorded (the stride); a backend
should prepare and pass data only when it is True. The sink records whatever it is given.
"""
from __future__ import annotations

from pathlib import Path


class NullRecorder:
    """Does nothing; ``wants`` is always False, so backends skip the work of preparing data."""

    path = None

    def wants(self, step: int) -> bool:
        return False

    def rod(self, step, t, positions, directors=None, name="rod", twist=None):
        pass

    def scalars(self, step, t, name_prefix, values):
        pass

    def trace(self, step, t, trace_xy):
        pass

    def belt(self, step, t, origin_xyz):
        pass

    def points(self, step, t, name, xyz):
        pass

    def trail(self, step, t, name, xyz):
        pass

    def strip(self, step, t, name, xy):
        pass

    def image(self, step, t, name, image):
        pass

    def family(self, index, value, positions, name="orbits", value_name="tension"):
        pass

    def text(self, name, text):
        pass

    def finish(self, result):
        pass

    def close(self):
        pass


def make_recorder(path: Path, *, scene, backend: str, stride: int = 10, options=None):
    """The rerun sink writing ``path`` (a .rrd file).

    ``options`` is a :class:`coilbench.rerun_sink.RecordOptions` (what to record, strides, precision);
    if given, its ``stride`` is used and the ``stride`` argument is ignored.
    """
    from .rerun_sink import RecordOptions, RerunRecorder
    if options is None:
        options = RecordOptions(stride=stride)
    return RerunRecorder(Path(path), scene=scene, backend=backend, options=options)

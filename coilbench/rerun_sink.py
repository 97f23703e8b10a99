"""The rerun sink: writes a run to a ``.rrd`` file, headless (no viewer is ever spawned).

Data are buffered per entity in the sink and sent in blocks with ``rerun.send_columns``
(one chunk per entity per block), which keeps the cost per recorded frame to a few array
copies. Every row carries two timelines: ``step`` (sequence, the step index) and
``sim_time`` (duration; the sim time rounded to the nearest nanosecond).

Entity layout (read back by :mod:`coilbench.replay`; bump ``FORMAT_VERSION`` on any change):

=====================================  ===============================================================
``/coilbench/meta``  (static)          JSON: format, version, backend, scene, options, units
``/coilbench/end``   (static)          JSON: rows written per entity; written by ``close()``
``/scene``           (static)          the scene's parameters, ``scene.to_toml()``
``/world/{rod}``                       LineStrips3D: centreline, float32 [m]; optional components
                                       ``coilbench:twist`` float64 [rad] (n_edges,) and
                                       ``coilbench:positions_f64`` float64 [m] (n_nodes*3,)
``/world/{rod}/d1``, ``.../d2``        Arrows3D at every ``director_every``-th edge midpoint (or node,
                                       static ``coilbench:at`` = 'edges' | 'nodes'),
                                       vectors = ``director_length`` * d1 (resp. d2), float32 [m]
``/world/belt``                        Transform3D: translation = belt origin in the lab [m]
``/world/belt/trace``                  LineStrips3D: the trace so far at z = 0, float32 [m]
``/world/belt/surface`` (static)       Boxes3D: a thin box under the final trace (written at close)
``/world/{name}``  (points)            Points3D, float32 [m]
``/world/{name}``  (strip)             LineStrips3D at z = 0, float32 [m]
``/world/{name}``  (trail)             LineStrips3D: the trail so far (e.g. the whip's tip), float32 [m]
``/world/{family}/{index:03d}``        LineStrips3D on the ``step`` timeline only (step = index)
``/series/{family}/{value_name}``      Scalars: the family parameter, step = index
``/series/{prefix}/{key}``             Scalars, float64
``/images/{name}``                     Image, uint8 (L or RGB)
=====================================  ===============================================================

Rods, strips, traces and points also carry a static colour and radius (the rod drawn at its own radius), and
``close()`` sends the scene kind's default viewer layout (:func:`default_blueprint`) as a blueprint store of the
same file (application id ``coilbench``); ``RecordOptions(blueprint=False)`` leaves it out. The metadata
document and each entity's ``coilbench:kind`` tag are written to the file before the data they describe, so a
file cut short keeps them.
"""
from __future__ import annotations

import json
import re
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .schema import ConfigError

APP_ID = "coilbench"
FORMAT = "coilbench-recording"
FORMAT_VERSION = 1
# colours (RGB) the viewer draws with
ROD_COLOR = (235, 125, 20)
TRACE_COLOR = (40, 120, 230)
PATH_COLOR = (150, 150, 160)
POINT_COLORS = {"nozzle": (120, 120, 130), "contact": (220, 40, 40), "tip": (220, 40, 40)}
_NAME_RE = re.compile(r"^[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*$")


@dataclass(frozen=True, kw_only=True)
class RecordOptions:
    """What a recording holds.

    stride: record every ``stride``-th step (``wants(step)`` is ``step % stride == 0``) [-], >= 1.
    directors: draw material-frame directors d1, d2 as arrows when a backend passes them.
    director_every: arrows at every k-th edge (0, k, 2k, ...) [-], >= 1.
    director_length: arrow length [m], > 0; None: twice the mean edge length of the first rod frame.
    trace / points / series / images / strips: record these kinds of data (False drops them).
    float64: also store the exact float64 centreline (``coilbench:positions_f64``), doubling rod size.
    block: rows buffered per entity before they are sent with ``send_columns`` [-], >= 1.
    blueprint: send the scene kind's default viewer layout (:func:`default_blueprint`) with the recording.
    """
    stride: int = 10
    directors: bool = True
    director_every: int = 4
    director_length: float | None = None
    trace: bool = True
    points: bool = True
    series: bool = True
    images: bool = True
    strips: bool = True
    float64: bool = False
    block: int = 256
    blueprint: bool = True

    def __post_init__(self):
        for key in ("stride", "director_every", "block"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ConfigError(f"record.{key}: must be an integer in [1, inf) [-], got {v!r}")
        dl = self.director_length
        if dl is not None and not (isinstance(dl, (int, float)) and np.isfinite(dl) and dl > 0):
            raise ConfigError(f"record.director_length: must be a finite number in (0, inf) [m] or None, got {dl!r}")

    @classmethod
    def from_spec(cls, spec: str | None, **kw) -> "RecordOptions":
        """Parse ``"stride=5,directors=false,director_every=2"`` (the CLI's ``--record-options``)."""
        fields = {f for f in cls.__dataclass_fields__}
        vals: dict = dict(kw)
        for item in filter(None, (s.strip() for s in (spec or "").split(","))):
            if "=" not in item:
                raise ConfigError(f"--record-options: expected KEY=VALUE items separated by commas, got {item!r}")
            k, v = (s.strip() for s in item.split("=", 1))
            if k not in fields:
                raise ConfigError(f"--record-options: unknown key {k!r} (keys: {', '.join(sorted(fields))})")
            if v.lower() in ("true", "false"):
                vals[k] = v.lower() == "true"
            elif v.lower() == "none":
                vals[k] = None
            else:
                try:
                    vals[k] = int(v)
                except ValueError:
                    try:
                        vals[k] = float(v)
                    except ValueError:
                        raise ConfigError(f"--record-options: {k} must be a number, true/false or none, "
                                          f"got {v!r}") from None
        return cls(**vals)


def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


def _check_name(what: str, name: str) -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ConfigError(f"{what}: must be a name of letters, digits, '_', '-' and '/', got {name!r}")
    return name


def _array(what: str, a, shape_text: str, ndim: int, last: int | None, dtype=np.float64) -> np.ndarray:
    arr = np.asarray(a, dtype=dtype)
    if arr.ndim != ndim or (last is not None and arr.shape[-1] != last):
        raise ConfigError(f"{what}: must have shape {shape_text}, got shape {arr.shape}")
    return arr


def _offsets(arrays: list) -> np.ndarray:
    return np.concatenate([[0], np.cumsum([len(a) for a in arrays])]).astype(np.int32)


def _vec3(batch_cls, arrays: list):
    """Concatenate (k_i, 3) float32 arrays into an Arrow fixed_size_list<float>[3] of rerun's own type."""
    import pyarrow as pa
    flat = np.ascontiguousarray(np.concatenate(arrays), dtype=np.float32).reshape(-1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float32()), type=batch_cls._ARROW_DATATYPE)


def _strips_array(batch_cls, arrays: list):
    """One line strip per array: list<fixed_size_list<float>[3]> with rerun's own field types."""
    import pyarrow as pa
    typ = batch_cls._ARROW_DATATYPE
    flat = np.ascontiguousarray(np.concatenate(arrays), dtype=np.float32).reshape(-1)
    vals = pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float32()), type=typ.value_type)
    return pa.ListArray.from_arrays(pa.array(_offsets(arrays)), vals, type=typ)


def _list_array(arrays: list):
    import pyarrow as pa
    flat = np.concatenate(arrays).astype(np.float64)
    return pa.ListArray.from_arrays(pa.array(_offsets(arrays)), pa.array(flat, type=pa.float64()))


def _column(descriptor, batch_cls, pa_array, offsets):
    import rerun as rr
    return rr.ComponentColumn(descriptor, batch_cls(pa_array), offsets=np.asarray(offsets, dtype=np.int32))


# ------------------------------------------------------------------------------------ default layout

# plots of each scene kind: (title, entity paths), a path ending in /** meaning everything under it
_PLOTS = {
    "belt": [("energy [J]", ["/series/energy/**"]),
             ("heel twist rate x L_gb [-]", ["/series/heel/heel_twist_bar"]),
             ("heel twist [rad]", ["/series/mujoco/heel_twist"]),
             ("max strain [-]", ["/series/mujoco/max_strain"]),
             ("nodes hanging [-]", ["/series/heel/n_active"])],
    "cantilever": [("energy [J]", ["/series/energy/**"])],
    "whip": [("energy [J]", ["/series/whip/energy_J/**"]), ("tip speed [m/s]", ["/series/whip/tip/**"])],
    "perversion": [("tension T / T_c [-]", ["/series/perversion/T_over_Tc"]),
                   ("tension [N]", ["/series/perversion/T_N"]),
                   ("far-field curvature, torsion [1/m]", ["/series/perversion/kappa_inf",
                                                           "/series/perversion/tau_inf"])],
}
_DOCS = ["/scene", "/coilbench/meta", "/coilbench/result"]


def _present(paths: list, entities) -> bool:
    if entities is None:
        return True
    for q in paths:
        if q.endswith("/**") and any(e.startswith(q[:-2]) for e in entities):
            return True
        if q in entities:
            return True
    return False


def _eye(target, direction, distance: float, up=(0.0, 0.0, 1.0)):
    import rerun.blueprint as rrb
    t = np.asarray(target, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=(t + distance * d).tolist(),
                             look_target=t.tolist(), eye_up=list(up))


def default_blueprint(kind: str | None, *, lgb: float | None = None, height: float | None = None,
                      belt_travel: float | None = None, extents: dict | None = None,
                      trace_extent=None, entities=None, docs=()):
    """The layout a recording opens with in the rerun viewer (a rerun blueprint), per scene kind.

    belt: a large 3-D view of rod, belt, nozzle and trace with the camera on the heel (the contact points'
    extent if recorded, else a few L_gb downstream of the nozzle's foot); beside it a top view of the
    deposited trace in the belt frame (``/world/belt``) and the energy and heel plots in one column.
    cantilever, perversion: the rod framed from the side; whip: the plane of the whip from above;
    each with its plots. The text documents (scene, metadata, result, notes) are in a hidden tab group:
    the blueprint panel shows them.
    kind: the scene kind; lgb: L_gb [m]; height: the nozzle's height [m]; belt_travel: how far the belt moves
    in the run [m]; extents: entity -> (lo (3,), hi (3,)) of what was recorded [m]; trace_extent: (lo (2,),
    hi (2,)) of the trace in the belt frame [m]; entities: the entity paths recorded (None: not known yet,
    every plot of the kind is laid out); docs: further text document entities.
    """
    import rerun.blueprint as rrb
    extents = extents or {}

    def box(names):
        got = [extents[n] for n in names if n in extents]
        if not got:
            return None
        return np.min([g[0] for g in got], axis=0), np.max([g[1] for g in got], axis=0)

    views = []
    side = None
    world = [e for e in (entities or ()) if e.startswith("/world/")]
    if kind == "belt":
        L = lgb or 0.03
        H = height or 4 * L
        heel = box(["/world/contact"])
        if heel is not None:
            c = 0.5 * (heel[0] + heel[1])
            target, span = (c[0], c[1], min(H, 3 * L) / 2), float(np.max(heel[1] - heel[0]))
        else:
            target, span = (L, 0.0, min(H, 3 * L) / 2), 0.0
        views.append(rrb.Spatial3DView(name="rod, belt, nozzle and trace (lab frame)", origin="/world",
                                       contents="/world/**",
                                       eye_controls=_eye(target, (0.9, -2.0, 0.9), max(7 * L, 2.5 * span))))
        if trace_extent is not None:
            lo, hi = (np.asarray(a, dtype=float) for a in trace_extent)
        else:
            run = belt_travel or 10 * L
            lo, hi = np.array([-run, -3 * L]), np.array([0.0, 3 * L])
        c = 0.5 * (lo + hi)
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], 4 * L))
        side = rrb.Spatial3DView(name="deposited trace, belt frame, from above", origin="/world/belt",
                                 contents=["/world/belt/trace", "/world/belt/surface"],
                                 eye_controls=_eye((c[0], c[1], 0.0), (0.0, 0.0, 1.0), 1.05 * span,
                                                   up=(0.0, 1.0, 0.0)))
    else:
        b = box(world) if world else None
        if b is None:
            c, span = np.zeros(3), float(lgb or 0.1) * 4
        else:
            c, span = 0.5 * (b[0] + b[1]), float(max(np.max(b[1] - b[0]), 1e-3))
        if kind == "whip":  # planar: the x-y plane from above
            eye = _eye(c, (0.0, 0.0, 1.0), 1.1 * span, up=(0.0, 1.0, 0.0))
            name = "whip, tip path and shock fronts (x-y plane)"
        else:
            eye = _eye(c, (0.35, -1.0, 0.3), 1.4 * span)
            name = "rod" if kind == "cantilever" else "perversion family"
        views.append(rrb.Spatial3DView(name=name, origin="/world", contents="/world/**", eye_controls=eye))
    plots = [rrb.TimeSeriesView(name=title, origin="/series", contents=paths)
             for title, paths in _PLOTS.get(kind, []) if _present(paths, entities)]
    if kind not in _PLOTS and entities:
        prefixes = sorted({"/".join(e.split("/")[:3]) for e in entities if e.startswith("/series/")})
        plots = [rrb.TimeSeriesView(name=q[len("/series/"):], origin=q) for q in prefixes]
    docs = [rrb.TextDocumentView(name=d.rsplit("/", 1)[-1], origin=d) for d in [*_DOCS, *docs]]
    right = [v for v in [side] if v is not None]
    if plots:
        right.append(rrb.Vertical(*plots, name="energy and heel" if kind == "belt" else "plots"))
    right.append(rrb.Tabs(*docs, name="documents", visible=False))
    if right[:-1]:
        shares = [1.0] * (len(right) - 1) + [0.0]
        layout = rrb.Horizontal(views[0], rrb.Vertical(*right, row_shares=shares), column_shares=[3, 2])
    else:
        layout = rrb.Horizontal(views[0], right[-1], column_shares=[1, 0])
    # the timeline the views show: sim_time where time runs, the step index for the static kinds; rerun's own
    # default (log_time) holds only the static documents of a coilbench recording
    timeline = "sim_time" if kind in ("belt", "whip") else "step"
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=timeline), auto_layout=False, auto_views=False)


class _Buffer:
    """Rows of one entity waiting to be sent: step, sim time [ns] and payload tuples."""
    __slots__ = ("steps", "times", "rows", "written")

    def __init__(self):
        self.steps: list[int] = []
        self.times: list[int | None] = []
        self.rows: list = []
        self.written = 0


class RerunRecorder:
    """Sink writing a ``.rrd`` file; see :mod:`coilbench.record` for the interface.

    path: the ``.rrd`` file to write (its folder is created); checked with
    :func:`coilbench.paths.check_record_path`. scene: the :class:`coilbench.scene.Scene`
    (its TOML is stored as a static document). backend: backend name. options: :class:`RecordOptions`.
    """

    def __init__(self, path: Path, *, scene=None, backend: str = "", options: RecordOptions | None = None,
                 stride: int | None = None):
        if options is None:
            options = RecordOptions(stride=stride) if stride is not None else RecordOptions()
        if not isinstance(options, RecordOptions):
            raise ConfigError(f"options: must be a RecordOptions, got {type(options).__name__}")
        try:
            import rerun as rr
        except ImportError as exc:
            raise ConfigError(f"--record needs rerun-sdk (pip install 'coilbench[record]'): {exc}") from None
        self._rr = rr
        from .paths import check_record_path
        self.path = check_record_path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.options = options
        self.stride = options.stride
        self._buffers: dict[tuple[str, str], _Buffer] = {}
        self._director_length = options.director_length
        self._trace_extent = None
        self._extents: dict[str, tuple] = {}  # entity -> (lo (3,), hi (3,)) of its recorded points [m]
        self._doc_entities: list[str] = []
        self._scene = scene
        params = getattr(scene, "params", {}) or {}
        radius = params.get("rod.radius") or params.get("whip.radius")
        self._radius = float(radius) if isinstance(radius, (int, float)) and radius > 0 else None  # [m]
        self._paths: dict[str, list] = {}
        self._kinds: dict[str, str] = {}
        self._director_at: dict[str, str] = {}
        self._director_problem: dict[str, str] = {}
        self._last_step: dict[str, int] = {}
        self._last_ns: dict[str, int] = {}
        self._rod_has_twist: dict[str, bool] = {}
        self._closed = False
        self._seconds = 0.0  # wall time spent inside the sink [s]
        self._cpu_seconds = 0.0  # process CPU time (all threads) while inside the sink [s]
        self._rec = rr.RecordingStream(APP_ID, send_properties=True)
        self._rec.save(str(self.path))
        meta = {
            "format": FORMAT, "version": FORMAT_VERSION, "backend": backend,
            "scene": getattr(scene, "name", None), "kind": getattr(scene, "kind", None),
            "options": asdict(options),
            "units": {"positions": "m", "sim_time": "s (stored as integer ns)", "twist": "rad",
                      "directors": "unit vectors, stored as arrows of director_length [m]"},
            "created_unix_s": time.time(),
        }
        if scene is not None:
            try:
                meta["Lgb_m"] = scene.derived().get("Lgb_m")
            except Exception:
                meta["Lgb_m"] = None
        if options.director_length is not None:
            meta["director_length_m"] = float(options.director_length)
        self._meta = meta
        self._log_static("/coilbench/meta", rr.TextDocument(json.dumps(meta, indent=1), media_type="application/json"))
        if scene is not None:
            self._log_static("/scene", rr.TextDocument(scene.to_toml(), media_type="text/plain"))
        # logged documents wait in rerun's batcher while send_columns writes at once: write them first, so that
        # a file cut short or a killed run still holds what the reader needs to make sense of its data
        self._rec.flush()

    # ------------------------------------------------------------------ plumbing
    def _send_blueprint(self) -> None:
        """Send the default layout (at close: it frames what was recorded and lays out only the entities
        recorded; rerun stores it in about 100 kB). A failure costs only the layout, noted in the metadata."""
        if not self.options.blueprint:
            return
        sc = self._scene
        kind = getattr(sc, "kind", None)
        kw = {"lgb": self._meta.get("Lgb_m")}
        try:
            params = sc.params if sc is not None else {}
            if kind == "belt":
                kw["height"] = params.get("deploy.height")
                if params.get("belt.speed") is not None and params.get("run.duration") is not None:
                    kw["belt_travel"] = abs(float(params["belt.speed"])) * float(params["run.duration"])
            kw.update(extents=self._extents, entities=set(self._kinds), docs=self._doc_entities,
                      trace_extent=self._trace_extent)
            self._rec.send_blueprint(default_blueprint(kind, **kw), make_active=True, make_default=True)
        except Exception as exc:  # the layout must never cost the run its recording
            self._meta.setdefault("notes", []).append(f"recorder: default layout not sent: "
                                                      f"{type(exc).__name__}: {exc}")
            self._log_meta()

    def _log_style(self, kind: str, entity: str) -> None:
        """Static colour and radius [m] of an entity, so that every recording of a kind looks the same: the rod
        (and the whip) drawn at its own radius in ROD_COLOR, the trace in TRACE_COLOR, points a little larger."""
        rr, r = self._rr, self._radius
        name = entity.rsplit("/", 1)[-1]
        if kind in ("rod", "strip"):
            self._log_static(entity, rr.LineStrips3D.from_fields(colors=[ROD_COLOR], radii=[r] if r else None))
        elif kind == "trace":
            self._log_static(entity, rr.LineStrips3D.from_fields(colors=[TRACE_COLOR], radii=[r] if r else None))
        elif kind == "path":
            self._log_static(entity, rr.LineStrips3D.from_fields(colors=[PATH_COLOR]))
        elif kind == "points":
            self._log_static(entity, rr.Points3D.from_fields(colors=[POINT_COLORS.get(name, PATH_COLOR)],
                                                             radii=[1.5 * r] if r else None))

    def _log_static(self, entity: str, archetype) -> None:
        self._rec.log(entity, archetype, static=True)

    def _push(self, kind: str, entity: str, step: int, t: float | None, payload) -> None:
        if self._closed:
            raise ConfigError(f"recorder: {entity} logged after close() (file {self.path})")
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
            raise ConfigError(f"step: must be an integer in [0, inf) [-], got {step!r}")
        if t is not None and not np.isfinite(t):
            raise ConfigError(f"t: must be a finite number [s], got {t!r}")
        buf = self._buffers.get((kind, entity))
        if buf is None:
            other = self._kinds.get(entity)
            if other is not None and other != kind:
                raise ConfigError(f"recorder: {entity} is already recorded as {other} data; give the "
                                  f"{kind} data another name")
            self._kinds[entity] = kind
            buf = self._buffers[(kind, entity)] = _Buffer()
            # a static tag so that the reader knows what the entity is, even in an unfinished file
            self._log_static(entity, self._rr.AnyValues(**{"coilbench:kind": kind}))
            self._log_style(kind, entity)
            self._rec.flush()  # the tag goes into the file before the entity's first block of data
        self._last_step[entity] = max(int(step), self._last_step.get(entity, -1))
        if t is not None:
            self._last_ns[entity] = max(_ns(t), self._last_ns.get(entity, -1))
        if kind in ("rod", "points", "strip", "path", "family") and len(payload[0]):
            lo, hi = payload[0].min(axis=0), payload[0].max(axis=0)
            old = self._extents.get(entity)
            self._extents[entity] = (lo, hi) if old is None else (np.minimum(old[0], lo), np.maximum(old[1], hi))
        buf.steps.append(int(step))
        buf.times.append(None if t is None else _ns(t))
        buf.rows.append(payload)
        if len(buf.rows) >= self.options.block:
            self._flush_one(kind, entity, buf)

    def _indexes(self, buf: _Buffer):
        rr = self._rr
        idx = [rr.TimeColumn("step", sequence=np.asarray(buf.steps, dtype=np.int64))]
        if buf.times and buf.times[0] is not None:
            idx.append(rr.TimeColumn("sim_time", duration=np.asarray(buf.times, dtype="timedelta64[ns]")))
        return idx

    def _flush_one(self, kind: str, entity: str, buf: _Buffer) -> None:
        """Send the buffered rows of one entity as one chunk, building the Arrow arrays directly
        (about 200x faster than letting rerun convert a list of NumPy arrays row by row)."""
        if not buf.rows:
            return
        rr = self._rr
        rows = buf.rows
        n = len(rows)
        C = rr.components
        if kind in ("rod", "strip", "trace", "family", "path"):
            cols = [_column(rr.LineStrips3D.descriptor_strips(), C.LineStrip3DBatch,
                            _strips_array(C.LineStrip3DBatch, [r[0] for r in rows]), np.arange(n + 1))]
            if kind == "rod":
                for j, comp in ((1, "coilbench:twist"), (2, "coilbench:positions_f64")):
                    if rows[0][j] is not None:  # all or none: checked when pushed
                        cols.append(rr.AnyBatchValue.column(comp, _list_array([r[j] for r in rows])))
        elif kind == "arrows":
            o = [r[0] for r in rows]
            off = _offsets(o)
            cols = [_column(rr.Arrows3D.descriptor_origins(), C.Position3DBatch, _vec3(C.Position3DBatch, o), off),
                    _column(rr.Arrows3D.descriptor_vectors(), C.Vector3DBatch,
                            _vec3(C.Vector3DBatch, [r[1] for r in rows]), off)]
        elif kind == "points":
            p = [r[0] for r in rows]
            cols = [_column(rr.Points3D.descriptor_positions(), C.Position3DBatch, _vec3(C.Position3DBatch, p),
                            _offsets(p))]
        elif kind == "scalar":
            cols = list(rr.Scalars.columns(scalars=np.asarray([r[0] for r in rows], dtype=np.float64)))
        elif kind == "belt":
            cols = list(rr.Transform3D.columns(translation=np.asarray([r[0] for r in rows])))
        else:  # pragma: no cover - programming error
            raise RuntimeError(f"unknown buffer kind {kind}")
        # strict: a conversion problem raises here instead of being dropped with a warning
        rr.send_columns(entity, indexes=self._indexes(buf), columns=cols, recording=self._rec, strict=True)
        buf.written += n
        buf.steps.clear()
        buf.times.clear()
        buf.rows.clear()

    def flush(self) -> None:
        """Send every buffered row now."""
        for (kind, entity), buf in self._buffers.items():
            self._flush_one(kind, entity, buf)

    # ------------------------------------------------------------------ sink interface
    def wants(self, step: int) -> bool:
        return step % self.stride == 0

    def rod(self, step, t, positions, directors=None, name="rod", twist=None):
        t0, c0 = time.perf_counter(), time.process_time()
        _check_name("rod name", name)
        x = _array(f"rod '{name}' positions", positions, "(n_nodes, 3) [m]", 2, 3)
        n = x.shape[0]
        if n < 2:
            raise ConfigError(f"rod '{name}' positions: must have at least 2 nodes, got shape {x.shape}")
        tw = None
        if twist is not None:
            tw = np.array(twist, dtype=np.float64).reshape(-1)
            if tw.shape[0] != n - 1:
                raise ConfigError(f"rod '{name}' twist: must have shape (n_edges,) = ({n - 1},) [rad], "
                                  f"got shape {np.shape(twist)}")
        had = self._rod_has_twist.setdefault(f"/world/{name}", tw is not None)
        if had != (tw is not None):
            raise ConfigError(f"rod '{name}' twist: pass it at every recorded step or never (step {step})")
        pf = x.reshape(-1).copy() if self.options.float64 else None
        self._push("rod", f"/world/{name}", step, t, (x.astype(np.float32), tw, pf))
        if directors is not None and self.options.directors:
            self._directors(step, t, name, x, directors)
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def _directors(self, step, t, name, x, directors) -> None:
        """Director arrows, on edge midpoints ((n_edges, 3, 3)) or nodes ((n_nodes, 3, 3)); rows d1, d2,
        tangent. The layout is checked on a rod's first frame: if row 2 is not along the centreline's
        tangent, the rod's directors are dropped with a warning (and a note in the metadata) rather than
        drawn wrong or costing the run its results."""
        ent = f"/world/{name}"
        if self._director_problem.get(ent):
            return
        n = x.shape[0]
        d = np.asarray(directors, dtype=np.float64)
        if d.shape == (n - 1, 3, 3):
            at, where = 0.5 * (x[:-1] + x[1:]), "edges"
        elif d.shape == (n, 3, 3):
            at, where = x, "nodes"
        else:
            return self._drop_directors(ent, f"directors must have shape (n_edges, 3, 3) = ({n - 1}, 3, 3) "
                                             f"or (n_nodes, 3, 3) = ({n}, 3, 3), got shape {d.shape}")
        if ent not in self._director_at:
            tan = np.diff(x, axis=0) if where == "edges" else np.gradient(x, axis=0)
            tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-300)
            along = [float(np.mean(np.abs(np.sum(d[:, r] * tan, axis=1)))) for r in range(3)]
            if along[2] < 0.9:
                best = int(np.argmax(along))
                return self._drop_directors(ent, (
                    f"row 2 of directors must be the tangent (rows d1, d2, tangent; see coilbench.record), "
                    f"but |row . tangent| averages {along[2]:.3f}; row {best} is along the tangent "
                    f"({along[best]:.3f})"))
            self._director_at[ent] = where
            self._log_static(ent + "/d1", self._rr.AnyValues(**{"coilbench:at": where}))
            self._log_static(ent + "/d2", self._rr.AnyValues(**{"coilbench:at": where}))
        elif self._director_at[ent] != where:
            return self._drop_directors(ent, f"directors switched from {self._director_at[ent]} to {where}")
        if self._director_length is None:
            self._director_length = 2.0 * float(np.mean(np.linalg.norm(np.diff(x, axis=0), axis=1)))
            if not self._director_length > 0:
                self._director_length = 1e-3
            self._meta["director_length_m"] = self._director_length
            self._log_meta()
        k = len(at)
        sel = slice(0, k, self.options.director_every)
        pts = at[sel].astype(np.float32)
        L = self._director_length
        self._push("arrows", ent + "/d1", step, t, (pts, (L * d[sel, 0]).astype(np.float32)))
        self._push("arrows", ent + "/d2", step, t, (pts, (L * d[sel, 1]).astype(np.float32)))

    def _drop_directors(self, ent: str, why: str) -> None:
        msg = f"recorder: directors of {ent} not recorded: {why}"
        self._director_problem[ent] = msg
        self._meta.setdefault("notes", []).append(msg)
        self._log_meta()
        warnings.warn(msg, stacklevel=3)

    def _log_meta(self) -> None:
        self._log_static("/coilbench/meta", self._rr.TextDocument(json.dumps(self._meta, indent=1),
                                                                  media_type="application/json"))

    def scalars(self, step, t, name_prefix, values):
        if not self.options.series:
            return
        t0, c0 = time.perf_counter(), time.process_time()
        _check_name("scalars name_prefix", name_prefix)
        for k, v in values.items():
            _check_name(f"scalars '{name_prefix}' key", k)
            self._push("scalar", f"/series/{name_prefix}/{k}", step, t, (float(v),))
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def trace(self, step, t, trace_xy):
        if not self.options.trace:
            return
        t0, c0 = time.perf_counter(), time.process_time()
        xy = _array("trace trace_xy", trace_xy, "(n, 2) [m]", 2, 2)
        p = np.zeros((xy.shape[0], 3), dtype=np.float32)
        p[:, :2] = xy
        self._push("trace", "/world/belt/trace", step, t, (p,))
        if len(xy):
            self._trace_extent = (xy.min(axis=0), xy.max(axis=0))
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def belt(self, step, t, origin_xyz):
        t0, c0 = time.perf_counter(), time.process_time()
        o = np.asarray(origin_xyz, dtype=np.float64)
        if o.shape != (3,):
            raise ConfigError(f"belt origin_xyz: must have shape (3,) [m], got shape {o.shape}")
        self._push("belt", "/world/belt", step, t, (o.astype(np.float32),))
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def points(self, step, t, name, xyz):
        if not self.options.points:
            return
        t0, c0 = time.perf_counter(), time.process_time()
        _check_name("points name", name)
        p = np.asarray(xyz, dtype=np.float64)
        if p.ndim == 1:
            p = p.reshape(1, -1)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ConfigError(f"points '{name}' xyz: must have shape (k, 3) or (3,) [m], got shape {np.shape(xyz)}")
        self._push("points", f"/world/{name}", step, t, (p.astype(np.float32),))
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def trail(self, step, t, name, xyz):
        """Append one point (3,) [m] to the trail ``name`` and record the path so far as a line."""
        if not self.options.points:
            return
        t0, c0 = time.perf_counter(), time.process_time()
        _check_name("trail name", name)
        p = np.asarray(xyz, dtype=np.float64).reshape(-1)
        if p.shape != (3,):
            raise ConfigError(f"trail '{name}' xyz: must have shape (3,) [m], got shape {np.shape(xyz)}")
        pts = self._paths.setdefault(name, [])
        pts.append(p.astype(np.float32))
        self._push("path", f"/world/{name}", step, t, (np.array(pts, dtype=np.float32),))
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def strip(self, step, t, name, xy):
        if not self.options.strips:
            return
        t0, c0 = time.perf_counter(), time.process_time()
        _check_name("strip name", name)
        a = _array(f"strip '{name}' xy", xy, "(n, 2) [m]", 2, 2)
        p = np.zeros((a.shape[0], 3), dtype=np.float32)
        p[:, :2] = a
        self._push("strip", f"/world/{name}", step, t, (p,))
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def family(self, index, value, positions, name="orbits", value_name="tension"):
        t0, c0 = time.perf_counter(), time.process_time()
        _check_name("family name", name)
        _check_name("family value_name", value_name)
        x = _array(f"family '{name}' positions", positions, "(n_nodes, 3) [m]", 2, 3)
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0 or index > 999:
            raise ConfigError(f"family '{name}' index: must be an integer in [0, 999] [-], got {index!r}")
        self._push("family", f"/world/{name}/{int(index):03d}", int(index), None, (x.astype(np.float32),))
        self._push("scalar", f"/series/{name}/{value_name}", int(index), None, (float(value),))
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def image(self, step, t, name, image):
        if not self.options.images:
            return
        _check_name("image name", name)
        img = np.asarray(image)
        if img.dtype != np.uint8 or not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)):
            raise ConfigError(f"image '{name}': must be a uint8 array of shape (h, w) or (h, w, 3), "
                              f"got {img.dtype} {img.shape}")
        rr = self._rr
        self._rec.set_time("step", sequence=int(step))
        self._rec.set_time("sim_time", duration=np.timedelta64(_ns(t), "ns"))
        self._rec.log(f"/images/{name}", rr.Image(img, color_model="L" if img.ndim == 2 else "RGB"))

    def text(self, name, text):
        _check_name("text name", name)
        if f"/docs/{name}" not in self._doc_entities:
            self._doc_entities.append(f"/docs/{name}")
        self._log_static(f"/docs/{name}", self._rr.TextDocument(str(text), media_type="text/plain"))

    def finish(self, result) -> None:
        """Record a :class:`coilbench.result.RunResult`: its status, message and metrics as the static
        JSON document ``/coilbench/result``, and its final state (positions onto ``/world/rod`` if the
        backend recorded a rod named 'rod', and the trace) at step ``result.steps``, time
        ``result.sim_time_s``, unless a frame at or after that step or time is already recorded.
        Never raises: a problem is noted in the document instead."""
        from .result import _jsonable
        doc = {"status": result.status, "message": result.message, "metrics": result.metrics,
               "sim_time_s": result.sim_time_s, "steps": result.steps}
        try:
            step, t = int(result.steps), float(result.sim_time_s)
            t_ns = _ns(t)

            def newer(entity):  # the final state is later than anything recorded on this entity
                return step > self._last_step.get(entity, -1) and t_ns > self._last_ns.get(entity, -1)

            rod = self._buffers.get(("rod", "/world/rod"))
            if result.positions is not None and rod is not None and newer("/world/rod"):
                had_twist = self._rod_has_twist.get("/world/rod", False)
                tw = result.twist if (had_twist and result.twist is not None) else None
                if had_twist and tw is None:
                    doc["final_state_note"] = "final rod state not recorded: the result has no twist"
                else:
                    self.rod(step, t, result.positions, None, name="rod", twist=tw)
                    doc["final_state_step"] = step
            if result.trace is not None and self.options.trace and newer("/world/belt/trace"):
                self.trace(step, t, np.asarray(result.trace, dtype=float).reshape(-1, 2))
                doc["final_trace_step"] = step
        except Exception as exc:  # the recording must never cost the run its results
            doc["finish_error"] = f"{type(exc).__name__}: {exc}"
        self._log_static("/coilbench/result", self._rr.TextDocument(json.dumps(_jsonable(doc), indent=1),
                                                                    media_type="application/json"))

    @property
    def seconds_in_sink(self) -> float:
        """Wall time spent in the sink so far, including sending blocks [s]."""
        return self._seconds

    @property
    def cpu_seconds_in_sink(self) -> float:
        """Process CPU time (all threads) used while inside the sink so far [s]."""
        return self._cpu_seconds

    def close(self):
        """Send everything, write the end marker and the belt surface, and finish the file."""
        if self._closed:
            return
        t0, c0 = time.perf_counter(), time.process_time()
        self.flush()
        rr = self._rr
        if self._trace_extent is not None:
            lo, hi = self._trace_extent
            pad = 0.1 * float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-3))
            c = 0.5 * (lo + hi)
            h = 0.5 * (hi - lo) + pad
            self._log_static("/world/belt/surface", rr.Boxes3D(
                centers=[[c[0], c[1], -0.0005]], half_sizes=[[h[0], h[1], 0.0005]],
                colors=[[90, 90, 110, 90]], fill_mode="solid"))
        counts = {e: b.written for (_, e), b in self._buffers.items()}
        self._log_static("/coilbench/end", rr.TextDocument(json.dumps({"rows": counts}, indent=1),
                                                           media_type="application/json"))
        self._rec.flush()  # the end marker follows the data at once; the layout comes after it
        self._send_blueprint()
        self._rec.flush()
        self._closed = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._rec.disconnect()
        self._seconds += time.perf_counter() - t0
        self._cpu_seconds += time.process_time() - c0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

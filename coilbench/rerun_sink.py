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
``/world/{rod}/d1``, ``.../d2``        Arrows3D at every ``director_every``-th edge midpoint,
                                       vectors = ``director_length`` * d1 (resp. d2), float32 [m]
``/world/belt``                        Transform3D: translation = belt origin in the lab [m]
``/world/belt/trace``                  LineStrips3D: the trace so far at z = 0, float32 [m]
``/world/belt/surface`` (static)       Boxes3D: a thin box under the final trace (written at close)
``/world/{name}``  (points)            Points3D, float32 [m]
``/world/{name}``  (strip)             LineStrips3D at z = 0, float32 [m]
``/world/{family}/{index:03d}``        LineStrips3D on the ``step`` timeline only (step = index)
``/series/{family}/{value_name}``      Scalars: the family parameter, step = index
``/series/{prefix}/{key}``             Scalars, float64
``/images/{name}``                     Image, uint8 (L or RGB)
=====================================  ===============================================================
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

    path: the ``.rrd`` file to write (its folder is created). scene: the :class:`coilbench.scene.Scene`
    (its TOML is stored as a static document). backend: backend name. options: :class:`RecordOptions`.
    """

    def __init__(self, path: Path, *, scene=None, backend: str = "", options: RecordOptions | None = None,
                 stride: int | None = None):
        if options is None:
            options = RecordOptions(stride=stride) if stride is not None else RecordOptions()
        if not isinstance(options, RecordOptions):
            raise ConfigError(f"options: must be a RecordOptions, got {type(options).__name__}")
        import rerun as rr
        self._rr = rr
        self.path = Path(path)
        if self.path.suffix != ".rrd":
            raise ConfigError(f"--record: the recording file must end in .rrd, got '{self.path}'")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.options = options
        self.stride = options.stride
        self._buffers: dict[tuple[str, str], _Buffer] = {}
        self._director_length = options.director_length
        self._trace_extent = None
        self._closed = False
        self._seconds = 0.0  # wall time spent inside the sink [s]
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
        self._meta = meta
        self._log_static("/coilbench/meta", rr.TextDocument(json.dumps(meta, indent=1), media_type="application/json"))
        if scene is not None:
            self._log_static("/scene", rr.TextDocument(scene.to_toml(), media_type="text/plain"))

    # ------------------------------------------------------------------ plumbing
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
            buf = self._buffers[(kind, entity)] = _Buffer()
            # a static tag so that the reader knows what the entity is, even in an unfinished file
            self._log_static(entity, self._rr.AnyValues(**{"coilbench:kind": kind}))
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
        if not buf.rows:
            return
        rr = self._rr
        n = len(buf.rows)
        ones = [1] * n
        rows = buf.rows
        if kind in ("rod", "strip", "trace", "family"):
            cols = list(rr.LineStrips3D.columns(strips=[r[0] for r in rows]).partition(ones))
            if kind == "rod":
                if rows[0][1] is not None:  # twist (all or none: checked when pushed)
                    tw = [r[1] for r in rows]
                    cols += list(rr.AnyValues.columns(**{"coilbench:twist": np.concatenate(tw)})
                                 .partition([len(x) for x in tw]))
                if rows[0][2] is not None:
                    pf = [r[2] for r in rows]
                    cols += list(rr.AnyValues.columns(**{"coilbench:positions_f64": np.concatenate(pf)})
                                 .partition([len(x) for x in pf]))
        elif kind == "arrows":
            o = [r[0] for r in rows]
            cols = rr.Arrows3D.columns(origins=np.concatenate(o), vectors=np.concatenate([r[1] for r in rows]))
            cols = list(cols.partition([len(x) for x in o]))
        elif kind == "points":
            p = [r[0] for r in rows]
            cols = list(rr.Points3D.columns(positions=np.concatenate(p)).partition([len(x) for x in p]))
        elif kind == "scalar":
            cols = list(rr.Scalars.columns(scalars=np.asarray([r[0] for r in rows], dtype=np.float64)))
        elif kind == "belt":
            cols = list(rr.Transform3D.columns(translation=np.asarray([r[0] for r in rows])))
        else:  # pragma: no cover - programming error
            raise RuntimeError(f"unknown buffer kind {kind}")
        rr.send_columns(entity, indexes=self._indexes(buf), columns=cols, recording=self._rec)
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
        t0 = time.perf_counter()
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
        key = ("rod", f"/world/{name}")
        buf = self._buffers.get(key)
        if buf is not None and buf.rows and (buf.rows[0][1] is None) != (tw is None):
            raise ConfigError(f"rod '{name}' twist: pass it at every recorded step or never (step {step})")
        pf = x.reshape(-1).copy() if self.options.float64 else None
        self._push("rod", f"/world/{name}", step, t, (x.astype(np.float32), tw, pf))
        if directors is not None and self.options.directors:
            d = _array(f"rod '{name}' directors", directors, f"(n_edges, 3, 3) = ({n - 1}, 3, 3)", 3, 3)
            if d.shape != (n - 1, 3, 3):
                raise ConfigError(f"rod '{name}' directors: must have shape (n_edges, 3, 3) = ({n - 1}, 3, 3), "
                                  f"got shape {d.shape}")
            if self._director_length is None:
                self._director_length = 2.0 * float(np.mean(np.linalg.norm(np.diff(x, axis=0), axis=1)))
                if not self._director_length > 0:
                    self._director_length = 1e-3
                self._meta["director_length_m"] = self._director_length
                self._log_static("/coilbench/meta", self._rr.TextDocument(json.dumps(self._meta, indent=1),
                                                                          media_type="application/json"))
            sel = slice(0, n - 1, self.options.director_every)
            mid = (0.5 * (x[:-1] + x[1:]))[sel].astype(np.float32)
            L = self._director_length
            self._push("arrows", f"/world/{name}/d1", step, t, (mid, (L * d[sel, 0]).astype(np.float32)))
            self._push("arrows", f"/world/{name}/d2", step, t, (mid, (L * d[sel, 1]).astype(np.float32)))
        self._seconds += time.perf_counter() - t0

    def scalars(self, step, t, name_prefix, values):
        if not self.options.series:
            return
        t0 = time.perf_counter()
        _check_name("scalars name_prefix", name_prefix)
        for k, v in values.items():
            _check_name(f"scalars '{name_prefix}' key", k)
            self._push("scalar", f"/series/{name_prefix}/{k}", step, t, (float(v),))
        self._seconds += time.perf_counter() - t0

    def trace(self, step, t, trace_xy):
        if not self.options.trace:
            return
        t0 = time.perf_counter()
        xy = _array("trace trace_xy", trace_xy, "(n, 2) [m]", 2, 2)
        p = np.zeros((xy.shape[0], 3), dtype=np.float32)
        p[:, :2] = xy
        self._push("trace", "/world/belt/trace", step, t, (p,))
        if len(xy):
            self._trace_extent = (xy.min(axis=0), xy.max(axis=0))
        self._seconds += time.perf_counter() - t0

    def belt(self, step, t, origin_xyz):
        t0 = time.perf_counter()
        o = np.asarray(origin_xyz, dtype=np.float64)
        if o.shape != (3,):
            raise ConfigError(f"belt origin_xyz: must have shape (3,) [m], got shape {o.shape}")
        self._push("belt", "/world/belt", step, t, (o.astype(np.float32),))
        self._seconds += time.perf_counter() - t0

    def points(self, step, t, name, xyz):
        if not self.options.points:
            return
        t0 = time.perf_counter()
        _check_name("points name", name)
        p = np.asarray(xyz, dtype=np.float64)
        if p.ndim == 1:
            p = p.reshape(1, -1)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ConfigError(f"points '{name}' xyz: must have shape (k, 3) or (3,) [m], got shape {np.shape(xyz)}")
        self._push("points", f"/world/{name}", step, t, (p.astype(np.float32),))
        self._seconds += time.perf_counter() - t0

    def strip(self, step, t, name, xy):
        if not self.options.strips:
            return
        t0 = time.perf_counter()
        _check_name("strip name", name)
        a = _array(f"strip '{name}' xy", xy, "(n, 2) [m]", 2, 2)
        p = np.zeros((a.shape[0], 3), dtype=np.float32)
        p[:, :2] = a
        self._push("strip", f"/world/{name}", step, t, (p,))
        self._seconds += time.perf_counter() - t0

    def family(self, index, value, positions, name="orbits", value_name="tension"):
        t0 = time.perf_counter()
        _check_name("family name", name)
        _check_name("family value_name", value_name)
        x = _array(f"family '{name}' positions", positions, "(n_nodes, 3) [m]", 2, 3)
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0 or index > 999:
            raise ConfigError(f"family '{name}' index: must be an integer in [0, 999] [-], got {index!r}")
        self._push("family", f"/world/{name}/{int(index):03d}", int(index), None, (x.astype(np.float32),))
        self._push("scalar", f"/series/{name}/{value_name}", int(index), None, (float(value),))
        self._seconds += time.perf_counter() - t0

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
        self._log_static(f"/docs/{name}", self._rr.TextDocument(str(text), media_type="text/plain"))

    @property
    def seconds_in_sink(self) -> float:
        """Wall time spent in the sink so far, including sending blocks [s]."""
        return self._seconds

    def close(self):
        """Send everything, write the end marker and the belt surface, and finish the file."""
        if self._closed:
            return
        t0 = time.perf_counter()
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
        self._rec.flush()
        self._closed = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._rec.disconnect()
        self._seconds += time.perf_counter() - t0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

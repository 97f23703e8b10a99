"""Reading a coilbench ``.rrd`` recording back into arrays, headless (no viewer, no extra packages).

:func:`read_recording` returns a :class:`Recording`; :func:`export_recording` writes it as ``.npz``
files and re-runs the trace metrics and the classifier on the recovered trace.

Precision of what comes back (the writer is :mod:`coilbench.rerun_sink`):
- positions, trace, points, strips, director arrows: float32, i.e. ``np.float32(x)`` of what was logged
  (relative error <= 2**-24 per coordinate); the exact float64 centreline too if recorded with
  ``float64=True``;
- directors: ``float32(L * d) / float32(L)`` with L = director_length, error <= 2**-23 per component;
- twist and scalar series: float64, bit-exact;
- sim time: stored as integer nanoseconds, so ``|t_read - t| <= 0.5e-9 s`` (plus float64 rounding);
  steps: exact.
Frames come back sorted by step.
"""
from __future__ import annotations

import json
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .schema import ConfigError

FORMAT = "coilbench-recording"
SUPPORTED_VERSIONS = (1,)


@dataclass
class Frames:
    """Ragged frames of one entity, sorted by step.

    steps: (n_frames,) int64. t: (n_frames,) [s] or None (entities on the step timeline only).
    data: list of n_frames arrays, each (k_i, 3) [m] (or (k_i, 2) for traces and strips).
    extra: other per-frame components, name -> list of n_frames arrays (e.g. 'twist', 'positions_f64').
    """
    steps: np.ndarray
    t: np.ndarray | None
    data: list
    extra: dict = field(default_factory=dict)

    def stacked(self) -> np.ndarray | None:
        """(n_frames, k, d) if every frame has the same length, else None."""
        if not self.data or len({a.shape for a in self.data}) != 1:
            return None
        return np.stack(self.data)


@dataclass
class Rod:
    """A rod over time: positions (Frames of (n_nodes, 3) [m]) and, if recorded, its director arrows.

    director_steps: (m,) the steps at which directors were recorded (usually every rod frame).
    director_at: 'edges' (arrows on edge midpoints) or 'nodes'.
    director_edges: list per director frame of the edge (or node) indices the arrows sit on. d1, d2: lists per
    director frame of (k, 3) unit vectors (float32 precision), or None if directors were not recorded.
    twist: list per frame of (n_edges,) [rad] float64, or None.
    """
    positions: Frames
    twist: list | None = None
    d1: list | None = None
    d2: list | None = None
    director_edges: list | None = None
    director_steps: np.ndarray | None = None
    director_at: str | None = None


@dataclass
class Recording:
    """Everything a coilbench recording holds, as NumPy arrays (SI units)."""
    path: Path
    meta: dict
    complete: bool
    scene_toml: str | None
    rods: dict = field(default_factory=dict)        # name -> Rod
    strips: dict = field(default_factory=dict)      # name -> Frames of (n, 2) [m]
    points: dict = field(default_factory=dict)      # name -> Frames of (k, 3) [m]
    trails: dict = field(default_factory=dict)      # name -> Frames of the trail so far, (k, 3) [m]
    trace: Frames | None = None                     # trace so far per frame, (n, 2) [m], belt frame
    belt: Frames | None = None                      # belt origin per frame, data (1, 3) [m]
    series: dict = field(default_factory=dict)      # "prefix/key" -> (steps, t or None, values)
    families: dict = field(default_factory=dict)    # name -> {"index": (m,), "value": (m,), "value_name",
                                                    #          "positions": list of (n_i, 3) [m]}
    images: dict = field(default_factory=dict)      # name -> list of (step, t, uint8 array)
    docs: dict = field(default_factory=dict)        # name -> text
    result: dict | None = None                      # the run's status, message, metrics (from finish())
    note: str | None = None                         # where the file was cut, if it was (read with allow_incomplete)

    @property
    def final_trace(self) -> np.ndarray | None:
        """The trace at the last recorded frame, (n, 2) [m], or None."""
        if self.trace is None or not self.trace.data:
            return None
        return self.trace.data[-1]

    @property
    def lgb(self) -> float | None:
        """L_gb [m] of the recorded scene (from the metadata, else recomputed from the scene TOML)."""
        v = self.meta.get("Lgb_m")
        if v:
            return float(v)
        scene = self.scene()
        if scene is None:
            return None
        return scene.derived().get("Lgb_m")

    def scene(self):
        """The recorded scene rebuilt as a :class:`coilbench.scene.Scene`, or None."""
        if not self.scene_toml:
            return None
        import tomllib
        from .scene import build_scene
        tables = tomllib.loads(self.scene_toml)
        return build_scene(tables, {}, source=f"recording:{self.path}", name=tables.get("scene", {}).get("name", "?"))


# ------------------------------------------------------------------------------------ arrow helpers

def _np(arr) -> np.ndarray:
    return arr.to_numpy(zero_copy_only=False)


def _split(flat: np.ndarray, lengths: np.ndarray) -> list:
    return np.split(flat, np.cumsum(lengths)[:-1]) if len(lengths) else []


def _vec3_lists(col) -> list:
    """list<fixed_size_list<float>[3]> -> one (k, 3) array per row (slice offsets respected)."""
    lens = _np(col.value_lengths()).astype(np.int64)
    flat = _np(col.flatten().flatten()).reshape(-1, 3)
    return _split(flat, lens)


def _strip_lists(col, entity: str) -> list:
    """list<list<fixed_size_list<float>[3]>> with one strip per row -> one (n, 3) array per row."""
    per_row = _np(col.value_lengths())
    if np.any(per_row != 1):
        raise ConfigError(f"{entity}: expected one line strip per row, got {sorted(set(per_row.tolist()))}")
    return _vec3_lists(col.flatten())


def _float_lists(col) -> list:
    lens = _np(col.value_lengths()).astype(np.int64)
    return _split(_np(col.flatten()).astype(np.float64), lens)


def _first(col):
    """The latest value of a static column: its last non-null row (the last write wins; rows of a
    merged static chunk that set other components are null here)."""
    vals = [v for v in col.to_pylist() if v is not None]
    v = vals[-1] if vals else None
    return v[0] if isinstance(v, list) and v else v


# ------------------------------------------------------------------------------------ reading

class IncompleteRecordingError(ConfigError):
    """A recording that holds less than its run wrote: no end marker (the run was stopped before the
    recorder was closed) or bytes cut off the end of the file. ``str()`` names the Python option
    (``allow_incomplete=True``); :meth:`message` names another spelling (the CLI's ``--partial``)."""

    def __init__(self, path: Path, reason: str):
        self.path, self.reason = Path(path), reason
        super().__init__(self.message("allow_incomplete=True"))

    def message(self, option: str) -> str:
        return f"recording '{self.path}': {self.reason}; use {option} to read what is there"


@dataclass(frozen=True)
class _RrdLayout:
    """How far an .rrd file holds whole messages. size: file size [bytes]; whole: end of the last whole data
    message [bytes]; n_messages: whole data messages; cut: None, or (start, length) of the message the file
    ends inside [bytes]; footer_only: the cut lies in rerun's footer, after every data message."""
    size: int
    whole: int
    n_messages: int
    cut: tuple | None
    footer_only: bool


_RRD_MAGIC = b"RRF2"
_RRD_HEADER = 12          # magic, format version (4 bytes), encoding options (4 bytes)
_RRD_MSG_HEADER = 16      # message kind (u64 little-endian: 0 end, 1 store info, 2 data, 3 blueprint), length (u64)
_RRD_END = 0


def _rrd_layout(path: Path) -> _RrdLayout | None:
    """Walk the message headers of an .rrd stream (no payload is read); None if it does not start like one
    (rerun's reader then names the problem). What follows a whole end message is rerun's footer."""
    import struct
    size = path.stat().st_size
    with path.open("rb") as fh:
        if fh.read(4) != _RRD_MAGIC:
            return None
        pos, whole, n = _RRD_HEADER, _RRD_HEADER, 0
        while True:
            fh.seek(pos)
            head = fh.read(_RRD_MSG_HEADER)
            if not head:
                return _RrdLayout(size, whole, n, None, False)
            if len(head) < _RRD_MSG_HEADER:
                return _RrdLayout(size, whole, n, (pos, None), False)
            kind, length = struct.unpack("<QQ", head)
            if kind > 3 or length > size:
                return _RrdLayout(size, whole, n, None, False)  # not a message header: rerun's reader decides
            end = pos + _RRD_MSG_HEADER + length
            if end > size:
                return _RrdLayout(size, whole, n, (pos, length), kind == _RRD_END)
            if kind == _RRD_END:
                return _RrdLayout(size, whole, n, None, False)
            whole, n, pos = end, n + 1, end


def resolve_recording(path) -> Path:
    """The .rrd file that ``path`` names: ``path`` itself, or ``path/recording.rrd`` when ``path`` is a run's
    output folder holding one (what ``coilbench run --record`` writes). ConfigError otherwise."""
    p = Path(path)
    if p.is_dir():
        inner = p / "recording.rrd"
        if inner.is_file():
            return inner
        found = sorted(q.name for q in p.glob("*.rrd") if q.is_file())
        hint = (f"; it holds {', '.join(found[:3])}{' ...' if len(found) > 3 else ''}: name one of them"
                if found else "; it holds no .rrd file (a run writes OUT/recording.rrd with --record)")
        raise ConfigError(f"recording '{p}' is a folder, not a .rrd file{hint}")
    if not p.exists():
        raise ConfigError(f"recording '{p}' does not exist")
    if not p.is_file():
        raise ConfigError(f"recording '{p}' is not a regular file")
    return p


def check_recording(path, *, allow_incomplete: bool = False) -> Path:
    """The .rrd file ``path`` names (see :func:`resolve_recording`), if it is readable and holds a coilbench
    recording; cheap: no data read. A file cut short raises :class:`IncompleteRecordingError` unless
    ``allow_incomplete``. ConfigError otherwise."""
    path = resolve_recording(path)
    with readable_recording(path, allow_incomplete) as (readable, _):
        _open_reader(path, readable)
    return path


def _truncation(lay: _RrdLayout) -> str:
    start, length = lay.cut
    if lay.footer_only:
        return f"truncated at byte {lay.size}, inside rerun's footer after all {lay.n_messages} data messages"
    where = "a message header" if length is None else f"a message of {length} bytes starting at byte {start}"
    return (f"truncated at byte {lay.size}, inside {where}; the {lay.n_messages} whole messages before it "
            f"({lay.whole} bytes) can be read")


@contextmanager
def readable_recording(path, allow_incomplete: bool = False):
    """Context manager giving (a path rerun's reader and viewer can open, a note or None): ``path`` itself, or,
    for a file cut inside a message (rerun refuses such a file), a temporary copy of its whole data messages
    (removed on exit) with a note saying where the file was cut. IncompleteRecordingError for a cut file unless
    ``allow_incomplete``."""
    path = Path(path)
    try:
        lay = _rrd_layout(path)
    except OSError as exc:
        raise ConfigError(f"recording '{path}': cannot be read ({exc.strerror or exc})") from None
    if lay is None or lay.cut is None:
        yield path, None
        return
    what = _truncation(lay)
    if not allow_incomplete:
        raise IncompleteRecordingError(path, what)
    import tempfile
    with tempfile.TemporaryDirectory(prefix="coilbench-replay-") as tmp:
        copy = Path(tmp) / path.name
        with path.open("rb") as src, copy.open("wb") as dst:
            remaining = lay.whole
            while remaining > 0:
                block = src.read(min(remaining, 1 << 20))
                if not block:
                    break
                dst.write(block)
                remaining -= len(block)
        yield copy, what


def _open_reader(path: Path, readable: Path | None = None):
    """(reader, store) for the coilbench recording in ``path`` (read from ``readable``, a repaired copy, if
    given); ConfigError naming the file otherwise."""
    try:
        import rerun.chunk as rrc
    except ImportError as exc:  # pragma: no cover - rerun is an extra
        raise ConfigError(f"reading a recording needs rerun-sdk (pip install 'coilbench[record]'): {exc}") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            reader = rrc.RrdReader(str(readable or path))
            recs = reader.recordings()
        except Exception as exc:  # rerun raises RuntimeError on truncated, corrupt or foreign files
            raise _unreadable(path, exc) from None
    if not recs:
        raise ConfigError(f"recording '{path}': the file holds no recording store")
    apps = [r.application_id for r in recs]
    if "coilbench" not in apps:
        raise ConfigError(f"recording '{path}': not a coilbench recording (application id "
                          f"{', '.join(repr(a) for a in apps)}; expected 'coilbench')")
    return reader, recs[apps.index("coilbench")]


def _unreadable(path: Path, exc: Exception) -> ConfigError:
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return ConfigError(f"recording '{path}': cannot be read as a .rrd file (truncated, corrupt or "
                       f"not an .rrd): {msg}")


def _open_chunks(path: Path, readable: Path):
    reader, store = _open_reader(path, readable)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return reader.stream(store=store).to_chunks()
        except Exception as exc:
            raise _unreadable(path, exc) from None


def read_recording(path, *, allow_incomplete: bool = False) -> Recording:
    """Read a coilbench ``.rrd`` back into arrays.

    path: the .rrd file, or a run's output folder holding ``recording.rrd``. allow_incomplete: read what a
    recording holds when it is incomplete, instead of raising :class:`IncompleteRecordingError`: a file whose
    run never called ``close()`` (no end marker, e.g. a killed run) or a file cut short (its whole messages are
    read; ``Recording.note`` says where it was cut).
    Raises ConfigError for a missing, truncated, corrupt or foreign file, naming the file and the reason.
    """
    path = resolve_recording(path)
    with readable_recording(path, allow_incomplete) as (readable, note):
        chunks = _open_chunks(path, readable)
    try:
        rec = _parse(path, chunks, allow_incomplete)
    except ConfigError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(f"recording '{path}': damaged or unexpected content ({type(exc).__name__}: {exc})") from None
    rec.note = note
    return rec


def _parse(path: Path, chunks, allow_incomplete: bool) -> Recording:
    static: dict[str, dict] = {}
    temporal: dict[str, list] = {}
    for ch in chunks:
        rb = ch.to_record_batch()
        if ch.is_static:
            d = static.setdefault(ch.entity_path, {})
            for name in rb.schema.names:
                if name != "rerun.controls.RowId" and rb.num_rows:
                    d[name] = rb.column(name)
        elif rb.num_rows:
            temporal.setdefault(ch.entity_path, []).append(rb)
    meta_col = static.get("/coilbench/meta", {}).get("TextDocument:text")
    if meta_col is None:
        raise ConfigError(f"recording '{path}': no /coilbench/meta document; the file is truncated or damaged "
                          "or it was not written by coilbench's recorder")
    try:
        meta = json.loads(_first(meta_col))
    except (json.JSONDecodeError, TypeError) as exc:
        raise ConfigError(f"recording '{path}': unreadable /coilbench/meta document ({exc})") from None
    if meta.get("format") != FORMAT or meta.get("version") not in SUPPORTED_VERSIONS:
        raise ConfigError(f"recording '{path}': format {meta.get('format')!r} version {meta.get('version')!r} "
                          f"is not supported (this coilbench reads {FORMAT} versions {SUPPORTED_VERSIONS})")
    end_col = static.get("/coilbench/end", {}).get("TextDocument:text")
    complete = end_col is not None
    if not complete and not allow_incomplete:
        raise IncompleteRecordingError(path, "incomplete (no end marker: the run was stopped before the "
                                             "recorder was closed, or the file was cut)")
    expected_rows = json.loads(_first(end_col)).get("rows", {}) if complete else {}
    scene_col = static.get("/scene", {}).get("TextDocument:text")
    out = Recording(path=path, meta=meta, complete=complete,
                    scene_toml=_first(scene_col) if scene_col is not None else None)
    res_col = static.get("/coilbench/result", {}).get("TextDocument:text")
    if res_col is not None:
        out.result = json.loads(_first(res_col))
    for ent, comps in static.items():
        if ent.startswith("/docs/") and "TextDocument:text" in comps:
            out.docs[ent[len("/docs/"):]] = _first(comps["TextDocument:text"])

    frames: dict[str, Frames] = {}
    for ent, batches in temporal.items():
        kind = static.get(ent, {}).get("coilbench:kind")
        kind = _first(kind) if kind is not None else ("image" if ent.startswith("/images/") else None)
        if kind is None:
            continue  # not ours (e.g. rerun's own properties)
        fr = _read_frames(ent, kind, batches)
        if complete and ent in expected_rows and len(fr.steps) != expected_rows[ent]:
            raise ConfigError(f"recording '{path}': {ent} has {len(fr.steps)} rows, the end marker says "
                              f"{expected_rows[ent]}; the file is damaged")
        frames[ent] = fr
        if kind == "image":
            out.images[ent[len("/images/"):]] = [(int(s), float(tt), img) for s, tt, img
                                                 in zip(fr.steps, fr.t, fr.data)]
        elif kind == "scalar":
            out.series[ent[len("/series/"):]] = (fr.steps, fr.t, np.array([a[0] for a in fr.data]))
        elif kind == "trace":
            out.trace = Frames(fr.steps, fr.t, [a[:, :2] for a in fr.data])
        elif kind == "belt":
            out.belt = fr
        elif kind == "points":
            out.points[ent[len("/world/"):]] = fr
        elif kind == "path":
            out.trails[ent[len("/world/"):]] = fr
        elif kind == "strip":
            out.strips[ent[len("/world/"):]] = Frames(fr.steps, fr.t, [a[:, :2] for a in fr.data])
    # rods, with their director arrows
    L = meta.get("director_length_m")
    for ent, fr in frames.items():
        kind = _first(static[ent]["coilbench:kind"]) if "coilbench:kind" in static.get(ent, {}) else None
        if kind != "rod":
            continue
        name = ent[len("/world/"):]
        pos = Frames(fr.steps, fr.t, fr.data)
        if "positions_f64" in fr.extra:
            pos.extra["positions_f64"] = [a.reshape(-1, 3) for a in fr.extra["positions_f64"]]
        rod = Rod(positions=pos, twist=fr.extra.get("twist"))
        a1, a2 = frames.get(ent + "/d1"), frames.get(ent + "/d2")
        if a1 is not None and a2 is not None and L:
            n_nodes = dict(zip(fr.steps.tolist(), (len(x) for x in fr.data)))
            if not np.array_equal(a1.steps, a2.steps) or any(s not in n_nodes for s in a1.steps.tolist()):
                raise ConfigError(f"recording '{path}': director arrows of {ent} are not on the rod's steps")
            every = int(meta["options"]["director_every"])
            at_col = static.get(ent + "/d1", {}).get("coilbench:at")
            rod.director_at = _first(at_col) if at_col is not None else "edges"
            minus = 1 if rod.director_at == "edges" else 0
            rod.director_steps = a1.steps
            rod.director_edges = [np.arange(0, n_nodes[s] - minus, every) for s in a1.steps.tolist()]
            L32 = float(np.float32(L))  # the arrow of a unit axis is float32(L): read back exactly 1
            rod.d1 = [v.astype(np.float64) / L32 for v in a1.extra["vectors"]]
            rod.d2 = [v.astype(np.float64) / L32 for v in a2.extra["vectors"]]
        out.rods[name] = rod
    for ent, fr in frames.items():
        kind = _first(static[ent]["coilbench:kind"]) if "coilbench:kind" in static.get(ent, {}) else None
        if kind != "family":
            continue
        fam, idx = ent[len("/world/"):].rsplit("/", 1)
        f = out.families.setdefault(fam, {"index": [], "positions": []})
        f["index"].append(int(idx))
        f["positions"].append(fr.data[-1])
    for fam, f in out.families.items():
        order = np.argsort(f["index"])
        f["index"] = np.asarray(f["index"], dtype=np.int64)[order]
        f["positions"] = [f["positions"][i] for i in order]
        vname, val = None, None
        for key, (steps, _, values) in out.series.items():
            if key.startswith(fam + "/"):
                vname = key[len(fam) + 1:]
                lookup = dict(zip(steps.tolist(), values.tolist()))
                val = np.array([lookup.get(int(i), np.nan) for i in f["index"]])
        f["value_name"], f["value"] = vname, val
    return out


def _read_frames(ent: str, kind: str, batches: list) -> Frames:
    steps, times, data = [], [], []
    extra: dict[str, list] = {}
    has_time = True
    for rb in batches:
        names = rb.schema.names
        steps.append(_np(rb.column("step")).astype(np.int64))
        if "sim_time" in names:
            times.append(_np(rb.column("sim_time")).astype("timedelta64[ns]").astype(np.int64))
        else:
            has_time = False
        if kind in ("rod", "trace", "strip", "family", "path"):
            data += _strip_lists(rb.column("LineStrips3D:strips"), ent)
            for comp in ("twist", "positions_f64"):
                if f"coilbench:{comp}" in names:
                    extra.setdefault(comp, []).extend(_float_lists(rb.column(f"coilbench:{comp}")))
        elif kind == "arrows":
            data += _vec3_lists(rb.column("Arrows3D:origins"))
            extra.setdefault("vectors", []).extend(_vec3_lists(rb.column("Arrows3D:vectors")))
        elif kind == "points":
            data += _vec3_lists(rb.column("Points3D:positions"))
        elif kind == "belt":
            data += _vec3_lists(rb.column("Transform3D:translation"))
        elif kind == "scalar":
            data += _float_lists(rb.column("Scalars:scalars"))
        elif kind == "image":
            bufs = rb.column("Image:buffer").to_pylist()
            fmts = rb.column("Image:format").to_pylist()
            for b, f in zip(bufs, fmts):
                raw = np.asarray(b[0], dtype=np.uint8)
                w, h = f[0]["width"], f[0]["height"]
                ch = raw.size // (w * h)
                data.append(raw.reshape(h, w) if ch == 1 else raw.reshape(h, w, ch))
        else:
            raise ConfigError(f"{ent}: unknown entity kind {kind!r} (written by a newer coilbench?)")
    s = np.concatenate(steps)
    t = np.concatenate(times) * 1e-9 if has_time and times else None
    order = np.argsort(s, kind="stable")
    return Frames(steps=s[order], t=None if t is None else t[order], data=[data[i] for i in order],
                  extra={k: [v[i] for i in order] for k, v in extra.items()})


# ------------------------------------------------------------------------------------ export

def _ragged(prefix: str, arrays: list, out: dict) -> None:
    """Store a list of arrays as PREFIX_flat + PREFIX_offsets (and PREFIX if all have one shape)."""
    if not arrays:
        return
    lens = np.array([len(a) for a in arrays], dtype=np.int64)
    out[f"{prefix}_offsets"] = np.concatenate([[0], np.cumsum(lens)])
    out[f"{prefix}_flat"] = np.concatenate([np.asarray(a) for a in arrays])
    if len({np.shape(a) for a in arrays}) == 1:
        out[prefix] = np.stack(arrays)


def _fname(name: str) -> str:
    return name.replace("/", "__")


def run_trace_analysis(trace_xy: np.ndarray | None, lgb: float | None) -> dict:
    """The run's trace analysis (:func:`coilbench.analysis.trace_analysis`) of a recovered trace (n, 2) [m]:
    ``metrics`` and ``classification`` (label, confidence); a ``note`` instead when it cannot be run."""
    from .analysis import trace_analysis
    out: dict = {}
    if trace_xy is None:
        out["note"] = "no belt trace in the recording: metrics and classifier not run"
        return out
    if len(trace_xy) < 2:
        out["note"] = f"the recorded trace has {len(trace_xy)} point(s), fewer than 2: metrics and classifier not run"
        return out
    if not lgb:
        out["note"] = "L_gb unknown (no rod/deploy parameters in the scene): metrics and classifier not run"
        return out
    m = trace_analysis(np.asarray(trace_xy, dtype=float), lgb)
    out["metrics"] = m
    out["classification"] = {"label": m["pattern"], "confidence": m["pattern_confidence"]}
    return out


# the files an export writes (for removing those of an earlier export into the same folder)
_EXPORT_PATTERNS = ("rod_*.npz", "strip_*.npz", "points_*.npz", "trail_*.npz", "family_*.npz", "image_*.npz",
                    "trace.npz", "series.npz", "scene.toml", "meta.json", "run_result.json", "analysis.json")


def export_recording(rec: Recording, out_dir) -> dict:
    """Write ``rec`` as .npz files (and scene.toml, meta.json, analysis.json) into ``out_dir``.

    Ragged frames are stored as ``NAME_flat`` (all frames concatenated) with ``NAME_offsets``
    (n_frames + 1; frame i is ``flat[offsets[i]:offsets[i+1]]``), plus ``NAME`` stacked to
    (n_frames, k, d) when every frame has the same length. Each file is written atomically, and the files of
    an earlier export into the same folder that this one does not rewrite are removed. Returns {"files":
    {file label: path}, "analysis": the re-run trace analysis}.
    """
    from .paths import check_out_dir, remove_stale, save_npz, write_json, write_text
    out_dir = check_out_dir(out_dir, "--export")
    old = [q for pat in _EXPORT_PATTERNS for q in out_dir.glob(pat)] if out_dir.is_dir() else []
    out_dir.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}

    def save(label: str, fname: str, arrays: dict):
        p = out_dir / fname
        save_npz(p, **arrays)
        files[label] = str(p)

    for name, rod in rec.rods.items():
        a = {"steps": rod.positions.steps}
        if rod.positions.t is not None:
            a["t"] = rod.positions.t
        _ragged("positions", rod.positions.data, a)
        if "positions_f64" in rod.positions.extra:
            _ragged("positions_f64", rod.positions.extra["positions_f64"], a)
        if rod.twist is not None:
            _ragged("twist", rod.twist, a)
        if rod.d1 is not None:
            a["director_steps"] = rod.director_steps
            _ragged("director_edges", rod.director_edges, a)
            _ragged("d1", rod.d1, a)
            _ragged("d2", rod.d2, a)
        save(f"rod:{name}", f"rod_{_fname(name)}.npz", a)
    for group, d in (("strip", rec.strips), ("points", rec.points), ("trail", rec.trails)):
        for name, fr in d.items():
            a = {"steps": fr.steps}
            if fr.t is not None:
                a["t"] = fr.t
            _ragged("xy" if group == "strip" else "xyz", fr.data, a)
            save(f"{group}:{name}", f"{group}_{_fname(name)}.npz", a)
    if rec.trace is not None:
        a = {"steps": rec.trace.steps, "t": rec.trace.t, "trace": rec.final_trace}
        _ragged("frames", rec.trace.data, a)
        if rec.belt is not None:
            a["belt_steps"] = rec.belt.steps
            a["belt_t"] = rec.belt.t
            a["belt_origin"] = np.concatenate(rec.belt.data) if rec.belt.data else np.zeros((0, 3))
        save("trace", "trace.npz", a)
    if rec.series:
        a = {}
        for key, (steps, t, values) in rec.series.items():
            k = key.replace("/", ".")
            a[k] = values
            a[k + "__steps"] = steps
            if t is not None:
                a[k + "__t"] = t
        save("series", "series.npz", a)
    for name, f in rec.families.items():
        a = {"index": f["index"]}
        if f["value"] is not None:
            a[f["value_name"]] = f["value"]
        _ragged("positions", f["positions"], a)
        save(f"family:{name}", f"family_{_fname(name)}.npz", a)
    for name, imgs in rec.images.items():
        a = {"steps": np.array([s for s, _, _ in imgs]), "t": np.array([t for _, t, _ in imgs])}
        for i, (_, _, img) in enumerate(imgs):
            a[f"image_{i}"] = img
        save(f"image:{name}", f"image_{_fname(name)}.npz", a)
    if rec.scene_toml:
        files["scene"] = str(write_text(out_dir / "scene.toml", rec.scene_toml))
    meta = {**rec.meta, "complete": rec.complete}
    if rec.note:
        meta["truncated"] = rec.note
    files["meta"] = str(write_json(out_dir / "meta.json", meta))
    if rec.result is not None:
        files["run_result"] = str(write_json(out_dir / "run_result.json", rec.result))
    analysis = run_trace_analysis(rec.final_trace, rec.lgb)
    if rec.result is not None:
        analysis["run"] = {"status": rec.result.get("status"), "message": rec.result.get("message"),
                           "pattern": (rec.result.get("metrics") or {}).get("pattern")}
    from .result import _jsonable
    files["analysis"] = str(write_json(out_dir / "analysis.json", _jsonable(analysis)))
    remove_stale(out_dir, old, files.values())
    return {"files": files, "analysis": analysis}

"""Output paths: checked before any work, written atomically.

Every command that writes checks its output paths up front with :func:`check_out_dir` (a folder) or
:func:`check_out_file` (a file), so that an unwritable, read-only or wrongly typed path is a one-line
:class:`~coilbench.schema.ConfigError` (exit code 2) before a simulation starts, never a traceback after it.

Files are written with :func:`atomic_write` (and its helpers for text, JSON, ``.npz`` and matplotlib figures): the
content goes to a temporary file in the same folder, which then replaces the target with :func:`os.replace`, so a
reader never sees a half-written file and a failed write leaves the old file in place.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

from .schema import ConfigError

__all__ = ["check_out_dir", "check_out_file", "check_record_path", "atomic_write", "write_text", "write_json", "save_npz",
           "save_figure", "remove_stale"]


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists():
        if q.parent == q:
            break
        q = q.parent
    return q


def _writable_dir(d: Path) -> bool:
    """Whether an entry can really be created in the folder ``d``: a temporary folder is made and removed, so a
    read-only mount, a pseudo-filesystem such as /proc, or permission bits that root ignores are all caught."""
    if not os.access(d, os.W_OK | os.X_OK):
        return False
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".coilbench-probe-", dir=d))
    except OSError:
        return False
    return True


def check_out_dir(path, option: str = "--out") -> Path:
    """The folder ``path`` as a Path, if it is (or can be created as) a writable folder; else ConfigError.

    option: the parameter's name as the user wrote it (e.g. ``--out``, ``out``), quoted in the message."""
    if path is None or str(path).strip() == "":
        raise ConfigError(f"{option}: must be a writable folder [path], got an empty path")
    p = Path(path).expanduser()
    if p.exists():
        if not p.is_dir():
            raise ConfigError(f"{option}: must be a writable folder [path], got {str(path)!r} (an existing file)")
        if not _writable_dir(p):
            raise ConfigError(f"{option}: must be a writable folder [path], got {str(path)!r} (not writable)")
        return p
    base = _nearest_existing(p.parent)
    if not base.is_dir():
        raise ConfigError(f"{option}: must be a writable folder [path], got {str(path)!r} "
                          f"({str(base)!r} is a file, not a folder)")
    if not _writable_dir(base):
        raise ConfigError(f"{option}: must be a writable folder [path], got {str(path)!r} "
                          f"(cannot create it: {str(base)!r} is not writable)")
    return p


def check_out_file(path, option: str, *, suffix: str | None = None) -> Path:
    """The file ``path`` as a Path, if it can be written (created or replaced); else ConfigError.

    suffix: the required file extension (e.g. ``.rrd``), or None for any."""
    if path is None or str(path).strip() == "":
        raise ConfigError(f"{option}: must be a writable file path [path], got an empty path")
    p = Path(path).expanduser()
    what = f"a writable {suffix} file" if suffix else "a writable file path"
    if suffix and p.suffix.lower() != suffix:
        raise ConfigError(f"{option}: must be {what} [path], got {str(path)!r}")
    if p.exists():
        if p.is_dir():
            raise ConfigError(f"{option}: must be {what} [path], got {str(path)!r} (an existing folder)")
        if not _writable_dir(p.parent) or not os.access(p, os.W_OK):
            raise ConfigError(f"{option}: must be {what} [path], got {str(path)!r} (not writable)")
        return p
    base = _nearest_existing(p.parent)
    if not base.is_dir():
        raise ConfigError(f"{option}: must be {what} [path], got {str(path)!r} ({str(base)!r} is a file, not a folder)")
    if not _writable_dir(base):
        raise ConfigError(f"{option}: must be {what} [path], got {str(path)!r} ({str(base)!r} is not writable)")
    return p


def check_record_path(path, option: str = "--record") -> Path:
    """The recording file ``path`` as a Path, if a ``.rrd`` file can be written there (created or replaced);
    else ConfigError naming ``option``: a path without the .rrd suffix, an existing folder, a folder part that
    is a file, or a place that is not writable. Call it before any work."""
    return check_out_file(path, option, suffix=".rrd")


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb") -> Iterator:
    """Open a temporary file beside ``path`` for writing; on success it replaces ``path`` atomically.

    On an exception the temporary file is removed and ``path`` is left as it was."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path, text: str) -> Path:
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return Path(path)


def write_json(path, obj) -> Path:
    """JSON with indent 2 and a final newline (``obj`` must already be JSON-serialisable)."""
    return write_text(path, json.dumps(obj, indent=2) + "\n")


def save_npz(path, **arrays) -> Path:
    import numpy as np
    with atomic_write(path, "wb") as fh:
        np.savez(fh, **arrays)
    return Path(path)


def save_figure(fig, path, **kw) -> Path:
    """Save a matplotlib figure atomically (the format from the suffix of ``path``)."""
    p = Path(path)
    kw.setdefault("format", p.suffix.lstrip(".") or "png")
    with atomic_write(p, "wb") as fh:
        fig.savefig(fh, **kw)
    return p


def remove_stale(folder, old_files, keep) -> list[str]:
    """Remove the files of an earlier output (``old_files``: paths) that the new output (``keep``) does not
    rewrite, when they lie inside ``folder``. Returns the removed paths."""
    folder = Path(folder).resolve()
    keep_set = {Path(k).resolve() for k in keep}
    removed = []
    for f in old_files:
        try:
            q = Path(f).resolve()
        except (OSError, RuntimeError, TypeError):
            continue
        if q in keep_set or folder not in q.parents or not q.is_file():
            continue
        with contextlib.suppress(OSError):
            q.unlink()
            removed.append(str(q))
    return removed

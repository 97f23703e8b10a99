"""Progress reporting for long runs: a callable sink written to a text stream (stderr by default).

On a terminal the line is redrawn in place (``\\r``) at most every ``interval`` seconds. Anywhere else (a log file,
a pipe, CI) redraws would make one endless line, so plain lines are printed instead, at most every
``log_interval`` seconds, and the last one at 100 %. The estimated time left is shown once some progress is made.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Progress:
    """``progress(fraction, text)``; fraction in [0, 1]. ``quiet`` silences it.

    interval [s]: least time between redraws on a terminal (0: every call, also elsewhere); log_interval [s]: least
    time between plain lines elsewhere.
    terminal: force (True) or forbid (False) in-place redraws; None: whether ``output`` is a terminal."""

    def __init__(self, label: str = "", *, output: TextIO | None = None, interval: float = 2.0,
                 log_interval: float = 10.0, quiet: bool = False, terminal: bool | None = None):
        self.label = label
        self.output = output if output is not None else sys.stderr
        self.terminal = _is_terminal(self.output) if terminal is None else terminal
        self.interval = interval if (self.terminal or interval == 0) else max(interval, log_interval)
        self.quiet = quiet
        self._t0 = time.perf_counter()
        self._last = -1e9

    def __call__(self, fraction: float, text: str = "") -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if now - self._last < self.interval and fraction < 1.0:
            return
        self._last = now
        el = now - self._t0
        frac = min(max(fraction, 0.0), 1.0)
        eta = f"eta {el * (1 - frac) / frac:6.1f}s" if frac > 1e-9 else "eta    --"
        bar = "#" * int(20 * frac)
        line = f"{self.label} [{bar:<20}] {100 * frac:5.1f}%  {el:6.1f}s elapsed, {eta}  {text}"
        if self.terminal:
            self.output.write("\r" + line + "\x1b[K" + ("\n" if frac >= 1.0 else ""))  # K: clear to the end
        else:
            self.output.write(line.rstrip() + "\n")
        self.output.flush()


def null_progress(fraction: float, text: str = "") -> None:
    return None

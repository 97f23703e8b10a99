"""Progress reporting for long runs: a callable sink written to a text stream (stderr by default)."""
from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``progress(fraction, text)``; prints at most every ``interval`` seconds. ``quiet`` silences it."""

    def __init__(self, label: str = "", *, output: TextIO | None = None, interval: float = 2.0, quiet: bool = False):
        self.label = label
        self.output = output if output is not None else sys.stderr
        self.interval = interval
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
        eta = el * (1 - fraction) / fraction if fraction > 1e-9 else float("nan")
        bar = "#" * int(20 * min(max(fraction, 0), 1))
        self.output.write(f"\r{self.label} [{bar:<20}] {100 * fraction:5.1f}%  {el:6.1f}s elapsed, eta {eta:6.1f}s  {text}")
        if fraction >= 1.0:
            self.output.write("\n")
        self.output.flush()


def null_progress(fraction: float, text: str = "") -> None:
    return None

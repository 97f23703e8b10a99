"""Matplotlib figures (Agg backend, PNG files). Only coilbench imports matplotlib."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_trace(trace: np.ndarray, path: Path, *, title: str = "", lgb: float | None = None) -> None:
    """The deposited centreline in the belt frame, in units of L_gb if given."""
    s = 1.0 / lgb if lgb else 1.0
    unit = "L_gb" if lgb else "m"
    fig, ax = plt.subplots(figsize=(10, 3.2))
    if len(trace):
        ax.plot(trace[:, 0] * s, trace[:, 1] * s, lw=0.8, color="k")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x (belt frame) [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_title(title)
    fig.tight_layout()
    from .paths import save_figure
    save_figure(fig, path, dpi=120)
    plt.close(fig)

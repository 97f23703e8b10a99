"""Whip figures (matplotlib, Agg, PNG): rod shapes, the tip path and its shock fronts (thesis Fig. 4.17).

All inputs in SI units: times [s], positions [m], speeds [m/s].
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from solvers.whip.shock import shock_fronts  # noqa: E402


def choose_times(t_half_s: np.ndarray, tip_speed_m_s: np.ndarray, sound_speed: float, n: int,
                 t_end: float) -> np.ndarray:
    """n drawing times: from the first supersonic moment of the tip to a little after its fastest moment
    (or, if the tip never goes supersonic, evenly over the run)."""
    sup = np.nonzero(tip_speed_m_s > sound_speed)[0]
    if sup.size == 0:
        return np.linspace(0.0, t_end, n)
    t0 = t_half_s[sup[0]]
    tmax = t_half_s[int(np.argmax(tip_speed_m_s))]
    t1 = min(t_end, tmax + 0.5 * (tmax - t0) + 1e-12)
    if n == 1:
        return np.array([t1])
    return np.linspace(t0 + (t1 - t0) / n, t1, n)


def plot_whip_crack(path: Path, *, t_s: np.ndarray, tip_m: np.ndarray, frames_m: np.ndarray,
                    frame_t_s: np.ndarray, times_s: np.ndarray, sound_speed: float, t_half_s: np.ndarray,
                    tip_speed_m_s: np.ndarray, title: str = "") -> None:
    """Fig. 4.17-style figure.

    t_s (k,), tip_m (k, 2): tip path; frames_m (f, n_nodes, 2) rod shapes at frame_t_s (f,);
    times_s: times at which the rod (the nearest frame) and the shock fronts are drawn;
    sound_speed [m/s]; t_half_s, tip_speed_m_s: the tip speed history for the second panel.
    """
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12.5, 5.2), gridspec_kw={"width_ratios": [1.6, 1.0]})
    cmap = plt.get_cmap("viridis")
    cols = [cmap(x) for x in np.linspace(0.05, 0.9, len(times_s))]
    ax.plot(frames_m[0, :, 0], frames_m[0, :, 1], color="0.6", lw=1.0, label="rod at t = 0")
    for tt, col in zip(times_s, cols):
        i = int(np.argmin(np.abs(frame_t_s - tt)))
        ax.plot(frames_m[i, :, 0], frames_m[i, :, 1], "-", color=col, lw=1.6,
                label=f"rod, t = {frame_t_s[i] * 1e3:.2f} ms")
        for k, fr in enumerate(shock_fronts(t_s, tip_m, frame_t_s[i], sound_speed)):
            ax.plot(fr[:, 0], fr[:, 1], "-.", color=col, lw=1.1, label="shock fronts" if (k == 0 and tt == times_s[-1]) else None)
    ax.plot(tip_m[:, 0], tip_m[:, 1], "--", color="k", lw=0.9, label="tip path")
    ax.plot([0], [0], marker=">", color="k", ms=8, ls="none", label="handle")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "whip: rod, tip path (dashed), shock fronts (dash-dot)")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    ax2.plot(t_half_s * 1e3, tip_speed_m_s, color="C3", lw=1.2, label="tip speed")
    ax2.axhline(sound_speed, color="k", ls=":", lw=1.0, label=f"sound in air, {sound_speed:g} m/s")
    for tt, col in zip(times_s, cols):
        ax2.axvline(tt * 1e3, color=col, lw=0.8)
    ax2.set_xlabel("t [ms]")
    ax2.set_ylabel("tip speed [m/s]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_loop_speed(path: Path, *, delta: np.ndarray, speed: np.ndarray, delta_curve: np.ndarray,
                    speed_curve: np.ndarray, t: np.ndarray, title: str = "") -> None:
    """Figs. 4.7/4.9-style: (a) loop speed and delta at the loop top against time, (b) speed against delta
    with the fixed-height law (4.44). Scaled units."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    a.plot(t, speed, label="loop speed c [c0]")
    a.plot(t, delta, label="delta at the loop top")
    a.set_xlabel("t [(R0/2)/c0]")
    a.legend()
    a.grid(alpha=0.3)
    b.plot(delta_curve, speed_curve, "-", color="k", label="(4.44), height fixed")
    b.plot(delta[::max(1, len(delta) // 60)], speed[::max(1, len(delta) // 60)], "x", color="C3",
           label="numerical")
    b.set_xlabel("delta at the loop top")
    b.set_ylabel("loop speed c [c0]")
    b.legend()
    b.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)

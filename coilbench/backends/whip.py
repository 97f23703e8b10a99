"""Backend 'whip': the energy-conserving planar whip solver (solvers.whip) on 'whip' scenes.

Metrics (scaled speeds are in units of the bar sound speed c0 = sqrt(E/rho)):
    max_tip_speed [c0], sigma = max_tip_speed / (2 c_i) (4.78), energy_drift_rel (case II: of energy +
    handle work), angmom_drift_rel, max_tip_speed_m_s, time_of_max_tip_speed_s, loop_speed_initial [c0],
    loop_energy_exact (4.28) and energy_initial [J], and for case I the measured loop speed [c0] and, on
    a uniform rod, max_tip_speed_exact [c0]: the closed form of max_tip_speed, the largest speed of the
    seam s = 0 = L (the 'tip' of a quasi-periodic rod) in the exact periodic loop over the run.
Files: whip.png (rod, tip path and shock fronts, as thesis Fig. 4.17). The tip path is in the series
(``tip_m``), not in ``trace`` (which means a deposited centreline in a belt frame).
Recorder: planar states as ``strip("whip")`` [m], the tip path and the current shock fronts as
``points`` [m], energies [J] and tip speed [m/s] as ``scalars``, at the steps where ``recorder.wants``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..record import NullRecorder
from ..result import RunResult, Status
from ..schema import ConfigError

SCENE_KINDS = ("whip",)


def available() -> str | None:
    try:
        import solvers.whip  # noqa: F401
    except Exception as exc:  # pragma: no cover
        return f"solvers.whip cannot be imported: {exc}"
    return None


def _setup(scene):
    from solvers import whip
    p = scene.section("whip")
    units = whip.PhysicalUnits(radius=p["radius"], young=p["young"], density=p["density"])
    L = units.to_scaled_length(p["length"])
    kw = dict(
        rod=whip.Rod(length=L, taper=p["taper"]),
        case=p["case"],
        initial=whip.TravellingLoop(speed=p["loop_speed"], gamma=units.to_scaled_length(p["loop_gamma"]),
                                    center=units.to_scaled_length(p["loop_center"])),
        duration=units.to_scaled_time(scene["run.duration"]),
        numerics=whip.Numerics(n_segments=int(p["n_segments"]), courant=p["courant"], newton_tol=p["newton_tol"]),
        handle_tension=units.to_scaled_force(p["handle_tension"]),
    )
    return units, kw, p


def fidelity_levels(scene, n: int) -> list[dict]:
    """Speed/accuracy ladder (coilbench tradeoff): ``whip.n_segments`` doubled level to level, at the
    scene's Courant number (so the time step halves too), coarse to fine; the preset's N is the
    second-finest level, so that its error is measured against a finer one. The coarsest level keeps
    at least the resolution the scene requires (loop_gamma >= 2 h); levels are dropped from the coarse end
    if needed."""
    p = scene.params
    n_min = math.ceil(p["whip.length"] / (0.5 * p["whip.loop_gamma"]) - 1e-9)
    n0 = int(p["whip.n_segments"])
    levels = [n0 * 2.0 ** (i - (n - 2)) for i in range(n)]
    levels = [int(round(x)) for x in levels if x >= n_min]
    if len(levels) < 2:
        levels = [n0, 2 * n0]
    return [{"whip.n_segments": k} for k in levels]


def run(scene, out_dir, *, recorder=None, progress=None) -> RunResult:
    from solvers import whip
    from solvers.whip.shock import shock_fronts
    rec = recorder or NullRecorder()
    out_dir = Path(out_dir)
    try:
        units, kw, p = _setup(scene)
    except whip.WhipInputError as exc:
        raise ConfigError(f"whip: {exc}") from None
    lm, ts = units.length_m, units.time_s
    n_levels = int(round(kw["duration"] / (p["courant"] * kw["rod"].length / kw["numerics"].n_segments))) + 1
    every = max(1, n_levels // 100)

    def on_level(n, t, X, th):
        if progress is not None and n % every == 0:
            progress(n / max(n_levels - 1, 1), f"t = {t * ts * 1e3:.3f} ms")
        if rec.wants(n):
            rec.strip(n, t * ts, "whip", X * lm)
            rec.points(n, t * ts, "tip", np.array([[X[-1, 0] * lm, X[-1, 1] * lm, 0.0]]))

    w = whip.simulate(**kw, n_frames=200, on_level=on_level)
    ser = w.series
    c_i = kw["initial"].speed
    vs = p["sound_speed_air"]
    t_lv = ser["t"] * ts
    tip = ser["tip"] * lm
    t_half = ser["t_half"] * ts
    tip_speed = units.to_m_s(ser["tip_speed"])
    energy_J = units.to_joules(ser["energy"])
    # recorder: energies, tip path and shock fronts at the recorded steps
    for k in range(len(t_half)):
        if rec.wants(k):
            rec.scalars(k, t_half[k], "whip/energy_J", {
                "total": float(energy_J[k]), "rotational": float(units.to_joules(ser["energy_rot"][k])),
                "translational": float(units.to_joules(ser["energy_trans"][k])),
                "bending": float(units.to_joules(ser["energy_bend"][k])),
                "handle_work": float(units.to_joules(ser["handle_work"][k]))})
            rec.scalars(k, t_half[k], "whip/tip", {"speed_m_s": float(tip_speed[k])})
            upto = slice(0, k + 2)
            rec.points(k, t_half[k], "tip_path", np.c_[tip[upto], np.zeros(k + 2)])
            if k >= 3 and tip_speed[:k].max() > vs:
                fr = shock_fronts(t_lv[upto], tip[upto], t_lv[k + 1], vs)
                if fr:
                    pts = np.concatenate(fr)
                    rec.points(k, t_half[k], "shock_fronts", np.c_[pts, np.zeros(len(pts))])
    metrics = {
        "case": p["case"],
        "max_tip_speed": w.max_tip_speed,
        "sigma": w.max_tip_speed / (2.0 * c_i) if c_i > 0 else math.nan,
        "energy_drift_rel": w.energy_drift_rel,
        "angmom_drift_rel": w.angmom_drift_rel,
        "max_tip_speed_m_s": float(units.to_m_s(w.max_tip_speed)),
        "time_of_max_tip_speed_s": float(units.to_seconds(w.time_of_max_tip_speed)),
        "loop_speed_initial": c_i,
        "energy_initial_J": float(energy_J[0]),
        "loop_energy_exact_J": float(units.to_joules(whip.loop_energy(c_i, kw["initial"].gamma))),
        "scaled_length": kw["rod"].length,
        "scaled_duration": kw["duration"],
        "newton_iterations_mean": float(np.mean(ser["newton_iterations"])) if w.steps else math.nan,
        "tip_supersonic": bool(np.any(tip_speed > vs)),
    }
    if p["case"] == "I":
        ls, tt = ser["loop_s"], ser["t"]
        ok = np.isfinite(ls)
        if ok.sum() > 4:
            metrics["loop_speed_measured"] = float(np.polyfit(tt[ok], ls[ok], 1)[0])
        if p["taper"] == 0.0:
            lp = kw["initial"]
            metrics["max_tip_speed_exact"] = whip.seam_speed_max(
                float(ser["t"][-1]), speed=lp.speed, gamma=lp.gamma, center=lp.center, period=kw["rod"].length)[0]
    files = {}
    if w.frames is not None and len(t_half) > 3:
        try:
            from ..plots_whip import choose_times, plot_whip_crack
            times = choose_times(t_half, tip_speed, vs, int(p["n_shock_times"]), float(t_lv[-1]))
            f = out_dir / "whip.png"
            plot_whip_crack(f, t_s=t_lv, tip_m=tip, frames_m=w.frames * lm, frame_t_s=w.frame_t * ts,
                            times_s=times, sound_speed=vs, t_half_s=t_half, tip_speed_m_s=tip_speed,
                            title=f"{scene.name}: case {p['case']}, A = {p['taper']:g}, c_i = {c_i:g} c0")
            files["whip_png"] = str(f)
        except Exception as exc:  # a figure failure must not lose the results
            files["whip_png_error"] = repr(exc)
    status = Status.OK if w.status == whip.Status.OK else Status.DIVERGED
    pos = np.zeros((w.positions.shape[0], 3))
    pos[:, :2] = w.positions * lm
    series = {"t_half_s": t_half, "energy_J": energy_J, "tip_speed_m_s": tip_speed,
              "angmom_scaled": ser["angmom"], "t_s": t_lv, "tip_m": tip, "handle_m": ser["handle"] * lm,
              "loop_s_m": ser["loop_s"] * lm, "loop_height_m": ser["loop_height"] * lm,
              "loop_speed": ser["loop_speed"], "handle_work_J": units.to_joules(ser["handle_work"])}
    return RunResult(status=status, message=w.message, metrics=metrics, sim_time_s=float(t_lv[-1]),
                     steps=w.steps, positions=pos, trace=None, series=series, files=files)

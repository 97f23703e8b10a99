"""Figures of the perversion backend (PNG, Agg): the orbit family in the (kappa, tau) plane (thesis Fig. 3.14),
perversion centrelines (Fig. 3.15), and the spring law / self-contact boundary (Figs. 3.5, 3.7).

Inputs are in the solver's scaled units (lengths in 1/kappa_hat), so the figures look the same for any rod.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_family_kappa_tau(orbits, path: Path, *, kappa_hat: float, Gamma: float, T_c: float, title: str = "") -> None:
    """Each orbit projected on (kappa = sqrt(kappa1^2 + kappa2^2), kappa3), coloured by T/T_c, with the ellipse
    Gamma tau^2 + kappa (kappa - kappa_hat) = 0 of asymptotic helices (dashed) and the end helices (dots)."""
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    cmap = plt.get_cmap("viridis")
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(kappa_hat / 2 * (1 + np.cos(th)), kappa_hat / (2 * np.sqrt(Gamma)) * np.sin(th), "k--", lw=0.8,
            label="ellipse of asymptotic helices")
    for o in orbits:
        c = cmap(o.T / T_c)
        k = np.hypot(o.X[3], o.X[4])
        ax.plot(k, o.X[5], color=c, lw=0.9)
        ax.plot([o.helix.kappa] * 2, [o.helix.tau, -o.helix.tau], "o", color=c, ms=2.5)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(sm, ax=ax, label="T / T_c")
    ax.set_xlabel(r"curvature $\sqrt{\kappa_1^2+\kappa_2^2}$  [$\hat\kappa$]")
    ax.set_ylabel(r"twist density $\kappa_3$  [$\hat\kappa$]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title or f"perversion family ({len(orbits)} orbits), Gamma = {Gamma:g}")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_centrelines(curves, path: Path, *, title: str = "") -> None:
    """curves: list of (label, x (n, 3) [1/kappa_hat]); one 3-D panel per curve, helix axis vertical."""
    n = len(curves)
    fig = plt.figure(figsize=(2.4 * n + 0.6, 5.6))
    for i, (label, x) in enumerate(curves):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        ax.plot(x[:, 0], x[:, 1], x[:, 2], lw=0.9, color="C0")
        mid = len(x) // 2
        ax.plot([x[mid, 0]], [x[mid, 1]], [x[mid, 2]], "o", color="C3", ms=3)
        # equal scales in the plane, the axis stretched to fit (at most 4 x the width)
        r = max(np.ptp(x[:, 0]), np.ptp(x[:, 1]), 1e-9) / 2
        c = x.mean(axis=0)
        rz = max(np.ptp(x[:, 2]) / 2, r)
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - rz, c[2] + rz)
        ax.set_box_aspect((1, 1, min(rz / r, 4.0)))
        ax.view_init(elev=8, azim=-60)
        ax.set_title(label, fontsize=9)
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.tick_params(labelsize=6)
    fig.suptitle(title or "perversions (red dot: the centre, axis vertical)")
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def plot_spring_and_contact(path: Path, *, Gamma: float, kappa_hat: float, diameters, D_rod: float | None = None,
                            tau0_over_kappa: float = 0.4) -> None:
    """Left: T/h against d for a perversion, a helical rod (tau0 = tau0_over_kappa kappa_hat) and Hooke's law
    (Fig. 3.5). Right: the allowed (kappa, tau) region for several diameters with the ellipse (Fig. 3.7)."""
    from solvers.perversion import contact_curve, optimal_helix, springs
    from solvers.perversion.contact import XI_MAX
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.6))
    d = np.linspace(0, 1, 400)
    hp = springs.perversion_hooke_constant(kappa_hat=kappa_hat, Gamma=Gamma, EI1=1.0)
    a.plot(d, springs.perversion_spring_tension(d, kappa_hat=kappa_hat, Gamma=Gamma, EI1=1.0) / hp, "-.",
           label=f"perversion (T(1) = h/Gamma^2 = {1 / Gamma ** 2:.3g} h)")
    tau0 = tau0_over_kappa * kappa_hat
    d0 = springs.helical_spring_rest_fraction(kappa_hat=kappa_hat, tau0=tau0)
    dh = np.linspace(d0, 0.995, 300)
    a.plot(dh, springs.helical_spring_tension(dh, kappa_hat=kappa_hat, tau0=tau0, EI1=1.0) / hp, "-",
           label=f"helix, tau0 = {tau0_over_kappa:g} kappa_hat (d0 = {d0:.3f})")
    a.plot(d, d, "--", label="Hooke's law T = h d")
    a.set_ylim(0, 2.2 / Gamma ** 2)
    a.set_xlabel("d (axial length / stretched length)")
    a.set_ylabel("T / h,  h = Gamma kappa_hat^2 E I1")
    a.legend(fontsize=8)
    a.set_title("spring characteristics (Fig. 3.5)")
    th = np.linspace(0, 2 * np.pi, 400)
    b.plot(kappa_hat / 2 * (1 + np.cos(th)), kappa_hat / (2 * np.sqrt(Gamma)) * np.sin(th), "k--", lw=0.8,
           label="ellipse")
    xi = np.linspace(XI_MAX, 2 * np.pi - 1e-6, 400)
    o = optimal_helix()
    for D in diameters:
        k, t = contact_curve(xi, D)
        keep = k <= 2.0 / D
        kk = np.concatenate([k[keep], [2.0 / D, 2.0 / D]])
        tt = np.concatenate([t[keep], [o.tau_D / D, 3.0]])
        order = np.argsort(tt[:-2])
        line, = b.plot(np.concatenate([kk[:-2][order], kk[-2:]]), np.concatenate([tt[:-2][order], tt[-2:]]),
                       lw=1.2, label=f"D = {D:.3g} / kappa_hat" + (" (this rod)" if D_rod and abs(D - D_rod) < 1e-12
                                                                    else ""))
        b.plot(2.0 / D, o.tau_D / D, "o", color=line.get_color(), ms=4)
    b.set_xlim(0, 1.4 * kappa_hat)
    b.set_ylim(0, 1.2 * kappa_hat / np.sqrt(Gamma))
    b.set_xlabel("kappa [kappa_hat]")
    b.set_ylabel("tau [kappa_hat]")
    b.set_title("allowed helices: left of / above each boundary (Fig. 3.7)")
    b.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)

"""Figures a person would rather look at than read."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from pipeline.physics.velocity import VelocityStudy


def plot_velocity_study(
    study: VelocityStudy, path: str | Path, *, mark_speed_kmh: float | None = None
) -> Path:
    """DAF against the paper's alpha, one curve per damping ratio (the paper's Fig. 13).

    Resonances of forces spaced L_v sit at alpha = 1/i; the passage speed is marked.
    """
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for c in study.curves:
        ax.plot(c.alpha, c.daf, lw=1.2, label=f"zeta = {c.zeta:g}")
    for i in range(1, 6):
        ax.axvline(1 / i, color="0.8", lw=0.8, zorder=0)
    if mark_speed_kmh is not None:
        a = mark_speed_kmh / 3.6 / (study.L_v_m * study.f1_Hz)
        ax.axvline(a, color="k", ls="--", lw=1)
        ax.annotate(f"{mark_speed_kmh:g} km/h", (a, ax.get_ylim()[1]), ha="left", va="top")
    ax.set_xlabel(f"alpha = v / (L_v f1)   (L_v = {study.L_v_m:g} m, f1 = {study.f1_Hz:.3f} Hz)")
    ax.set_ylabel("dynamic amplification max|w| / max|w_static|")
    ax.legend(fontsize=8, ncols=2)
    ax.set_title(f"Velocity study at x = {study.x_m:.2f} m (grey: resonances alpha = 1/i)")
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_deflections(t_s, curves: dict[str, object], path: str | Path, *, title: str = "") -> Path:
    """Deflection histories (mm) on one time axis, one line per model."""
    fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
    for label, w in curves.items():
        ax.plot(t_s, 1e3 * w, lw=1.0, label=label)
    ax.set_xlabel("time from the train front's entry (s)")
    ax.set_ylabel("midspan deflection w (mm, up)")
    ax.legend(fontsize=8)
    ax.set_title(title)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_stabilization(result, y, fs: float, path: str | Path) -> Path:
    """Stabilization diagram over the spectrum: poles per model order, stable ones filled, and
    the identified modes as vertical lines (look for columns of filled dots on the peaks)."""
    import numpy as np
    import scipy.signal

    est = result.estimator
    fig, ax = plt.subplots(figsize=(9, 4.8), constrained_layout=True)
    f_psd, p = scipy.signal.welch(y, fs, nperseg=min(4096, y.shape[1]), axis=1)
    ax2 = ax.twinx()
    ax2.semilogy(f_psd, p.sum(axis=0), color="0.75", lw=1, zorder=0)
    ax2.set_ylabel("summed PSD ((m/s^2)^2/Hz)")
    for poles, stable in zip(est.poles_, est.stable_, strict=True):
        ax.scatter(
            poles.f_Hz[~stable],
            np.full((~stable).sum(), poles.order),
            s=8,
            c="0.6",
            marker="x",
            lw=0.6,
        )
        ax.scatter(poles.f_Hz[stable], np.full(stable.sum(), poles.order), s=14, c="k")
    for m in result.modes:
        ax.axvline(m.f_Hz, color="tab:red", lw=0.8)
        ax.annotate(
            f"{m.kind[0].upper()}{m.kind_order} {m.f_Hz:.2f} Hz",
            (m.f_Hz, ax.get_ylim()[1]),
            rotation=90,
            va="top",
            ha="right",
            fontsize=7,
            color="tab:red",
        )
    ax.set_xlim(0, est.fs_ / 2)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("model order")
    ax.set_zorder(ax2.get_zorder() + 1)
    ax.patch.set_visible(False)
    ax.set_title("SSI-COV stabilization diagram (filled: stable; red: selected modes)")
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_objective(update, path: str | Path) -> Path:
    """The updating objective J(EI) of the paper's Eq. 17 (its Fig. 7) with the minimum."""
    fig, ax = plt.subplots(figsize=(6, 3.6), constrained_layout=True)
    ax.plot(update.EI_grid_Nm2, update.objective, color="k", lw=1.2)
    ax.axvline(update.EI_Nm2, color="tab:red", lw=1)
    ax.set_xlabel("EI (N m^2)")
    ax.set_ylabel("J(EI) = sum w eps^2")
    ax.set_title(f"Beam updating: EI = {update.EI_Nm2:.4e} N m^2")
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

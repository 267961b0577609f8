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

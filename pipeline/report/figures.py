"""Figures a person would rather look at than read."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from pipeline.physics.velocity import VelocityStudy


def _save(fig, path: str | Path) -> Path:
    """Write the figure atomically (a partial PNG never takes the name) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
    return path


def plot_velocity_study(
    study: VelocityStudy,
    path: str | Path,
    *,
    mark_speed_kmh: float | None = None,
    marks: dict[str, float] | None = None,
    title: str = "",
) -> Path:
    """DAF against the paper's alpha, one curve per damping ratio (the paper's Fig. 13).

    Resonances of forces spaced L_v sit at alpha = 1/i; the passage speed is marked
    (``marks``: several, by label).
    """
    marks = dict(marks or {})
    if mark_speed_kmh is not None:
        marks[f"{mark_speed_kmh:g} km/h"] = mark_speed_kmh
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for c in study.curves:
        ax.plot(c.alpha, c.daf, lw=1.2, label=f"zeta = {c.zeta:g}")
    for i in range(1, 6):
        ax.axvline(1 / i, color="0.8", lw=0.8, zorder=0)
    top = ax.get_ylim()[1]
    for i, (label, speed) in enumerate(sorted(marks.items(), key=lambda kv: kv[1])):
        a = speed / 3.6 / (study.L_v_m * study.f1_Hz)
        ax.axvline(a, color="k", ls="--", lw=1)
        ax.annotate(
            label,
            (a, top),
            xytext=(3, -3 - 14 * i),
            textcoords="offset points",
            ha="left",
            va="top",
            fontsize=8,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )
    alpha_max = max(float(c.alpha.max()) for c in study.curves)
    ax.set_xlim(0, 1.05 * alpha_max)
    ax.set_xlabel(f"alpha = v / (L_v f1)   (L_v = {study.L_v_m:g} m, f1 = {study.f1_Hz:.3f} Hz)")
    ax.set_ylabel("dynamic amplification max|w| / max|w_static|")
    ax.legend(fontsize=8, ncols=2)
    ax.set_title(title or f"Velocity study at x = {study.x_m:.2f} m (grey: resonances alpha = 1/i)")
    return _save(fig, path)


def plot_deflections(t_s, curves: dict[str, object], path: str | Path, *, title: str = "") -> Path:
    """Deflection histories (mm) on one time axis, one line per model."""
    fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
    for label, w in curves.items():
        ax.plot(t_s, 1e3 * w, lw=1.0, label=label)
    ax.set_xlabel("time from the train front's entry (s)")
    ax.set_ylabel("midspan deflection w (mm, up)")
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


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
    ax.set_title(
        "SSI-COV stabilization diagram (filled: stable; red: selected modes)\n"
        + result.settings_text(),
        fontsize=10,
    )
    return _save(fig, path)


def plot_objective(update, path: str | Path) -> Path:
    """The updating objective J(EI) of the paper's Eq. 17 (its Fig. 7) with the minimum."""
    fig, ax = plt.subplots(figsize=(6, 3.6), constrained_layout=True)
    ax.plot(update.EI_grid_Nm2, update.objective, color="k", lw=1.2)
    ax.axvline(update.EI_Nm2, color="tab:red", lw=1)
    ax.set_xlabel("EI (N m^2)")
    ax.set_ylabel("J(EI) = sum w eps^2")
    ax.set_title(f"Beam updating: EI = {update.EI_Nm2:.4e} N m^2")
    return _save(fig, path)


def plot_calibration(
    t_s, measured_m, simulated_m, noise_std_m: float, path: str | Path, *, title: str = ""
) -> Path:
    """Measured and simulated deflection with the residual beneath (the paper's Fig. 11).

    The residual panel shades +- 2 noise standard deviations: a model that explains the record
    leaves a residual inside the band with no shape in it.
    """
    import numpy as np

    fig, (ax, ax_r) = plt.subplots(
        2,
        1,
        figsize=(9, 5.2),
        sharex=True,
        gridspec_kw={"height_ratios": [2.2, 1]},
        constrained_layout=True,
    )
    ax.plot(t_s, 1e3 * measured_m, color="0.45", lw=0.8, label="measured")
    ax.plot(t_s, 1e3 * simulated_m, color="tab:red", lw=1.0, label="calibrated model")
    ax.set_ylabel("midspan w (mm, up)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title)
    r = 1e6 * (np.asarray(measured_m) - np.asarray(simulated_m))
    ax_r.axhspan(-2e6 * noise_std_m, 2e6 * noise_std_m, color="tab:blue", alpha=0.15, lw=0)
    ax_r.plot(t_s, r, color="k", lw=0.5)
    ax_r.set_ylabel("residual (um)")
    ax_r.set_xlabel("time in the passage window (s)")
    ax_r.annotate(
        f"band: +-2 sigma noise ({1e6 * noise_std_m:.2f} um)",
        (0.01, 0.95),
        xycoords="axes fraction",
        va="top",
        fontsize=8,
    )
    return _save(fig, path)


def plot_sobol(indices: dict, path: str | Path, *, title: str = "") -> Path:
    """Sobol S1 and ST with their 95 % intervals, one panel per output (the paper's Table 4 as
    bars): a parameter with ST near zero does not move that output over its range."""
    import numpy as np

    outputs = list(indices)
    fig, axes = plt.subplots(
        1, len(outputs), figsize=(4.6 * len(outputs), 3.8), squeeze=False, constrained_layout=True
    )
    for ax, out in zip(axes[0], outputs, strict=True):
        keys = list(indices[out])
        x = np.arange(len(keys))
        for dx, q, color in ((-0.2, "S1", "tab:blue"), (0.2, "ST", "tab:orange")):
            vals = [indices[out][k][q] for k in keys]
            conf = [indices[out][k][f"{q}_conf"] for k in keys]
            ax.bar(x + dx, vals, 0.4, yerr=conf, color=color, capsize=3, label=q)
        ax.set_xticks(x, [k.replace(".", "\n", 1) for k in keys], fontsize=7)
        ax.set_ylim(min(0.0, ax.get_ylim()[0]), max(1.05, ax.get_ylim()[1]))
        ax.axhline(0, color="k", lw=0.6)
        ax.set_title(out)
        ax.legend(fontsize=8)
    fig.suptitle(title or "Sobol indices (bars: estimate, whiskers: 95 % interval)")
    return _save(fig, path)


def plot_diagnosis(diagnosis, record, simulated_m, path: str | Path, *, title: str = "") -> Path:
    """Measured, simulated and the best candidate's refit above; the residual with the windows
    shaded below (the window names on top: where the model fails, the residual leaves the
    +-2 sigma band)."""
    import numpy as np

    t = diagnosis.t_rel_s
    fig, (ax, ax_r) = plt.subplots(
        2,
        1,
        figsize=(10, 5.6),
        sharex=True,
        gridspec_kw={"height_ratios": [2, 1.2]},
        constrained_layout=True,
    )
    ax.plot(t, 1e3 * record.w_m, color="0.45", lw=0.8, label="measured")
    ax.plot(t, 1e3 * simulated_m, color="tab:red", lw=1.0, label="model")
    best = diagnosis.best_refit
    if best is not None:
        ax.plot(
            t,
            1e3 * best.simulated_m,
            color="tab:green",
            lw=1.0,
            ls="--",
            label=f"with {diagnosis.verdict} (refit)",
        )
    ax.set_ylabel("midspan w (mm, up)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title or f"verdict: {diagnosis.verdict}")
    r = 1e6 * diagnosis.residual_m
    sigma = 1e6 * record.noise_std_m
    ax_r.axhspan(-2 * sigma, 2 * sigma, color="tab:blue", alpha=0.15, lw=0)
    for i, w in enumerate(diagnosis.windows):
        if w.name.startswith("transit") and i % 2:
            ax_r.axvspan(w.t_start_s, w.t_end_s, color="0.9", lw=0, zorder=0)
    ax_r.plot(t, r, color="k", lw=0.5)
    worst = max((w for w in diagnosis.windows if np.isfinite(w.error)), key=lambda w: w.error)
    ax_r.axvspan(worst.t_start_s, worst.t_end_s, color="tab:orange", alpha=0.2, lw=0)
    ax_r.annotate(
        f"largest window error: {worst.name}",
        (worst.t_start_s, ax_r.get_ylim()[1]),
        va="top",
        fontsize=8,
    )
    ax_r.set_ylabel("residual (um)")
    ax_r.set_xlabel("time from the train's entry (s)")
    return _save(fig, path)


def plot_ledger(rows: list[dict], path: str | Path, *, noise_floor: dict | None = None) -> Path:
    """Eq. 25 error of each model version per passage, in the order they were calibrated: the
    error should fall towards the noise floor (dotted) version after version."""
    passages = sorted({r["passage"] for r in rows})
    fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
    for pid in passages:
        mine = sorted((r for r in rows if r["passage"] == pid), key=lambda r: r["created_at"])
        xs = range(1, len(mine) + 1)
        line = ax.plot(xs, [r["error"] for r in mine], marker="o", label=pid)[0]
        for x, r in zip(xs, mine, strict=True):
            ax.annotate(
                r["model_name"] or r["model_version"][:8],
                (x, r["error"]),
                fontsize=7,
                rotation=20,
                xytext=(3, 3),
                textcoords="offset points",
            )
        if noise_floor and pid in noise_floor:
            ax.axhline(noise_floor[pid], color=line.get_color(), ls=":", lw=1)
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_xlabel("model version (in calibration order)")
    ax.set_ylabel("Eq. 25 error")
    ax.legend(fontsize=8)
    ax.set_title("Ledger: error per version (dotted: the noise floor)")
    return _save(fig, path)


def plot_stabilization_rows(
    poles: list[dict], modes: list[dict], f_psd, psd, path: str | Path, *, f_max_Hz: float
) -> Path:
    """The stabilization diagram from stored rows: poles per model order (filled: stable)
    over the summed spectrum, the identified modes as red lines. Look for columns of filled
    dots standing on the spectrum's peaks."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(9, 4.8), constrained_layout=True)
    ax2 = ax.twinx()
    keep = np.asarray(f_psd) <= f_max_Hz
    ax2.semilogy(np.asarray(f_psd)[keep], np.asarray(psd)[keep], color="0.7", lw=1, zorder=0)
    ax2.set_ylabel("summed PSD ((m/s^2)^2/Hz)")
    f = np.array([p["f_Hz"] for p in poles])
    order = np.array([p["order"] for p in poles])
    stable = np.array([p["stable"] for p in poles], dtype=bool)
    ax.scatter(f[~stable], order[~stable], s=8, c="0.6", marker="x", lw=0.6, label="pole")
    ax.scatter(f[stable], order[stable], s=14, c="k", label="stable pole")
    for m in modes:
        ax.axvline(m["f_Hz"], color="tab:red", lw=0.8)
        ax.annotate(
            f"{m['kind'][0].upper()}{m['order']} {m['f_Hz']:.2f} Hz",
            (m["f_Hz"], order.max() if len(order) else 1),
            rotation=90,
            va="top",
            ha="right",
            fontsize=7,
            color="tab:red",
        )
    ax.set_xlim(0, f_max_Hz)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("model order")
    ax.set_zorder(ax2.get_zorder() + 1)
    ax.patch.set_visible(False)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("SSI-COV stabilization diagram over the spectrum (red: identified modes)")
    return _save(fig, path)


def plot_mode_shapes(modes: list[dict], sensors: list[dict], span_m: float, path) -> Path:
    """Each identified mode's shape along the span, one line per row of sensors (by their
    transverse position y): bending modes have both rows in phase, torsion modes in
    opposition; the dotted lines are sin(n pi x / L) scaled to the measured peak."""
    import numpy as np

    n = max(len(modes), 1)
    fig, axes = plt.subplots(
        1, n, figsize=(3.2 * n, 3.2), squeeze=False, sharey=True, constrained_layout=True
    )
    rows = sorted({s["y_m"] for s in sensors})
    x_fine = np.linspace(0, span_m, 200)
    for ax, m in zip(axes[0], modes, strict=False):
        shape = m["shape"]
        for y, style in zip(rows, ("-o", "-s", "-^", "-v"), strict=False):
            mine = sorted(
                (s for s in sensors if s["y_m"] == y and s["id"] in shape), key=lambda s: s["x_m"]
            )
            xs = [0.0] + [s["x_m"] for s in mine] + [span_m]
            vs = [0.0] + [shape[s["id"]] for s in mine] + [0.0]
            ax.plot(xs, vs, style, ms=4, lw=1.2, label=f"row y = {y:+g} m")
        ref = np.sin(m["order"] * np.pi * x_fine / span_m)
        if m["kind"] == "bending":
            peak = max(abs(v) for v in shape.values())
            at = {s["id"]: np.sin(m["order"] * np.pi * s["x_m"] / span_m) for s in sensors}
            sign = 1.0 if sum(v * at.get(k, 0.0) for k, v in shape.items()) >= 0 else -1.0
            ax.plot(x_fine, sign * peak * ref, ":", color="0.4", lw=1)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(f"{m['kind']} {m['order']}: {m['f_Hz']:.3f} Hz", fontsize=9)
        ax.set_xlabel("x along the span (m)")
    axes[0][0].set_ylabel("mode shape (largest = 1)")
    axes[0][0].legend(fontsize=7)
    return _save(fig, path)

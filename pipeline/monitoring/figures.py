"""The monitoring page's figure: each parameter over the campaigns, with error bars."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

#: (``campaigns`` key of ``Monitoring.as_json``, axis label, scale to the plotted unit)
PANELS = (
    ("EI_Nm2", "EI (1e11 N m^2)", 1e-11),
    ("bearing_compliance_m_N", "bearing compliance (1e-10 m/N)", 1e10),
    ("zeta1", "zeta1 (%)", 100.0),
    ("f1_Hz", "f1 (Hz)", 1.0),
    ("f2_f1", "f2 / f1", 1.0),
    ("deck_temperature_C", "deck temperature (C)", 1.0),
)


def _panel(ax, campaigns: list[dict], key: str, label: str, scale: float, changed: set) -> None:
    xs, ys, es, cs = [], [], [], []
    for k, c in enumerate(campaigns):
        v = c.get(key)
        if key == "bearing_compliance_m_N" and v is None and c.get(f"{key}_std") is not None:
            v = 0.0  # pinned: 0, with the softest compliance one sigma hides
        if v is None:
            continue
        xs.append(k)
        ys.append(v * scale)
        es.append((c.get(f"{key}_std") or 0.0) * scale)
        cs.append("C3" if (c["campaign_id"], key) in changed else "C0")
    ax.errorbar(xs, ys, yerr=es, fmt="none", ecolor="0.4", capsize=3, lw=1)
    ax.scatter(xs, ys, c=cs, zorder=3, s=22)
    ax.set_ylabel(label, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)


def plot_trends(
    campaigns: list[dict], changed: set[tuple[str, str]], path: str | Path, *, title: str = ""
) -> Path:
    """One panel per parameter (:data:`PANELS`) over the campaigns in time order, error bars of
    one standard deviation; a campaign whose value changed for real against the previous one
    is red (``changed``: ``(campaign id, key)`` pairs).

    Parameters
    ----------
    campaigns : list of dict
        ``Monitoring.as_json()["campaigns"]`` (SI units; ``*_std`` the standard deviations).
    changed : set of (str, str)
        The campaign ids and ``campaigns`` keys of the real changes.
    path : str or Path
        The PNG to write.
    title : str
        Figure title.

    Returns
    -------
    Path
    """
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(7.5, 1.6 * len(PANELS)), sharex=True)
    for ax, (key, label, scale) in zip(axes, PANELS, strict=True):
        _panel(ax, campaigns, key, label, scale, changed)
    ticks = [f"{c['campaign_id']}\n{c['date'] or ''}" for c in campaigns]
    axes[-1].set_xticks(range(len(campaigns)), ticks, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

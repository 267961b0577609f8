"""From accelerometer records to identified, classified modes (a plain function)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.oma.auto import PERIODS, Choice, plan
from pipeline.oma.estimator import IdentifiedMode, SSICov, classify


@dataclass
class OMAResult:
    """Modes, the stabilization diagram's poles, and the settings used."""

    modes: list[IdentifiedMode]
    sensor_ids: list[str]
    estimator: SSICov
    settings: dict[str, object]
    findings: list[dict[str, object]] = field(default_factory=list)

    def settings_text(self) -> str:
        """One line for a figure or a terminal: the settings and where they came from."""
        s = self.settings
        return (
            f"{s['preset']}: {s['rate_Hz']:g} Hz (decimate {s['decimate']}), i = {s['i']}, "
            f"orders <= {s['max_order']}, n_b = {s['n_blocks']}"
        )

    def modes_json(self) -> list[dict[str, object]]:
        """``ballast oma --json`` modes (docs/tutorial.md), sorted by frequency."""
        return [
            {
                "f_Hz": m.f_Hz,
                "f_std_Hz": m.f_std_Hz,
                "zeta": m.zeta,
                "zeta_std": m.zeta_std,
                "kind": m.kind,
                "order": m.kind_order,
                "mpc": m.mpc,
                "mpd": m.mpd,
                "shape": {k: float(v) for k, v in zip(self.sensor_ids, m.shape, strict=True)},
            }
            for m in self.modes
        ]

    def mac_matrix(self) -> list[list[float]]:
        """MAC between every pair of identified modes (ones on the diagonal)."""
        from pipeline.oma.ssi import mac

        return [[mac(a.shape_complex, b.shape_complex) for b in self.modes] for a in self.modes]

    def pole_rows(self) -> list[dict[str, object]]:
        """Every pole of the diagram with its stability (the ``poles`` table)."""
        rows = []
        for p, stable in zip(self.estimator.poles_, self.estimator.stable_, strict=True):
            for k in range(len(p.lam)):
                rows.append(
                    {
                        "order": p.order,
                        "f_Hz": float(p.f_Hz[k]),
                        "zeta": float(p.zeta[k]),
                        "stable": bool(stable[k]),
                        "mode_id": -1,
                    }
                )
        return rows


def identify_modes(
    y: np.ndarray,
    fs: float,
    sensor_ids: list[str],
    y_m: np.ndarray,
    delays_s: np.ndarray | None = None,
    *,
    i: int | None = None,
    max_order: int | None = None,
    n_blocks: int | None = None,
    decimate: int | None = None,
    band_Hz: tuple[float, float] | None = (0.3, 40.0),
    f_range_Hz: tuple[float, float] | None = None,
    max_rate_Hz: float | None = None,
    preset: str = "auto",
    sources: dict[str, str] | None = None,
) -> OMAResult:
    """Run SSI-COV, select the modes, classify them with the rows' transverse positions.

    Settings left None are chosen from the record (:func:`pipeline.oma.auto.plan`): the
    decimation from the highest frequency of interest (or to at most ``max_rate_Hz``), the
    block rows ``i`` from the lowest, the blocks from the record's length, the largest order
    grown until the modes stop changing.
    ``sources`` names where each given setting came from (``"given"`` or ``"preset"``).
    Every choice and its reason is in ``settings["choices"]``; when no mode comes out,
    ``findings`` says what was tried and what to try.
    """
    sources = sources or {}
    p = plan(
        y,
        fs,
        n_blocks=n_blocks,
        band_Hz=band_Hz,
        i=i,
        decimate=decimate,
        f_range_Hz=f_range_Hz,
        max_rate_Hz=max_rate_Hz,
        sources=sources,
    )
    est = SSICov(
        i=int(p.i.value),
        max_order=max_order,
        n_blocks=int(p.n_blocks.value),
        decimate=int(p.decimate.value),
        band_Hz=band_Hz,
    )
    est.fit(y, fs, delays_s=delays_s)
    modes = classify(est.modes_, np.asarray(y_m))
    order = Choice(
        "max_order",
        int(est.max_order_),
        sources.get("max_order", "given") if max_order is not None else "auto",
        est.order_reason_ if max_order is None else "",
    )
    choices = [p.decimate, p.i, order, p.n_blocks]
    settings = {
        "preset": preset,
        "i": int(p.i.value),
        "max_order": int(est.max_order_),
        "n_blocks": int(p.n_blocks.value),
        "decimate": int(p.decimate.value),
        "band_Hz": list(band_Hz) if band_Hz is not None else None,
        "fs_Hz": float(fs),
        "rate_Hz": float(est.fs_),
        "spectral_peaks_Hz": [round(float(f), 4) for f in p.peaks_Hz],
        "orders_tried": [n for n, _ in est.order_search_],
        "choices": [c.as_dict() for c in choices],
    }
    findings = [] if modes else [nothing_found(settings, est)]
    return OMAResult(modes, list(sensor_ids), est, settings, findings)


def nothing_found(settings: dict, est: SSICov) -> dict[str, object]:
    """The finding of an identification without modes: what was tried, what to try."""
    n_stable = int(sum(st.sum() for st in est.stable_))
    peaks = settings["spectral_peaks_Hz"]
    tried = (
        f"SSI-COV at {settings['rate_Hz']:g} Hz (decimate {settings['decimate']}), "
        f"i = {settings['i']} block rows "
        f"(lags to {2 * settings['i'] / settings['rate_Hz']:.3g} s), "
        f"orders up to {settings['max_order']}"
        + (f" (tried {settings['orders_tried']})" if settings["orders_tried"] else "")
        + f", band {settings['band_Hz']} Hz: {n_stable} stable poles, none in a cluster of "
        f"enough orders"
    )
    spectrum = (
        f"the spectrum peaks at {peaks} Hz" if peaks else "no peak stands out of the spectrum"
    )
    advice = [
        "more block rows (--i) so that the lags span a few periods of the slowest mode"
        + (
            f" (i >= {int(np.ceil(PERIODS / 2 * settings['rate_Hz'] / peaks[0]))} "
            f"for {peaks[0]} Hz)"
            if peaks
            else ""
        ),
        "a higher largest order (--order)",
        "the frequency range of interest (--f-min, --f-max) if the peaks are not the modes",
        "a longer record, or fewer blocks (--blocks) if the record is short",
    ]
    check = "check the sensors (units, gain, a dead channel): the record may hold only noise"
    if not peaks:
        advice.insert(0, check)
    if settings["preset"] != "auto":
        advice.insert(0, "the automatic settings (no --preset)")
    return {
        "severity": "warning",
        "stream": "oma",
        "check": "no_modes",
        "message": f"no mode identified: tried {tried}; {spectrum}. Try " + "; ".join(advice),
    }

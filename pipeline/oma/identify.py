"""From accelerometer records to identified, classified modes (a plain function)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.oma.estimator import IdentifiedMode, SSICov, classify


@dataclass
class OMAResult:
    """Modes, the stabilization diagram's poles, and the settings used."""

    modes: list[IdentifiedMode]
    sensor_ids: list[str]
    estimator: SSICov
    settings: dict[str, object]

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
    i: int = 7,
    max_order: int = 20,
    n_blocks: int = 70,
    decimate: int | None = None,
    band_Hz: tuple[float, float] | None = (0.3, 40.0),
) -> OMAResult:
    """Run SSI-COV, select the modes, classify them with the rows' transverse positions.

    ``decimate`` defaults to the factor that brings the rate to at most 100 Hz, so that the
    Toeplitz lags span the periods of the first modes.
    """
    dec = decimate if decimate is not None else max(1, int(fs // 100))
    est = SSICov(i=i, max_order=max_order, n_blocks=n_blocks, decimate=dec, band_Hz=band_Hz)
    est.fit(y, fs, delays_s=delays_s)
    modes = classify(est.modes_, np.asarray(y_m))
    settings = {
        "i": i,
        "max_order": max_order,
        "n_blocks": n_blocks,
        "decimate": dec,
        "band_Hz": band_Hz,
        "fs_Hz": fs,
    }
    return OMAResult(modes, list(sensor_ids), est, settings)

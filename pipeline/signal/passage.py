"""The passage record: bending and twist of the deck from the lasers (a plain function).

Each laser reads the distance d; the deck's upward deflection there is ``sign (d - d_ref)``
with ``d_ref`` the median of the quiet record before the train (docs/formats.md section 3).  With
lasers at transverse positions ``y_k`` the deflection is ``w(y) = w_b + theta y`` (bending plus
twist), solved by least squares at every sample; for two lasers placed symmetrically that is
the mean and the half-difference over their spacing, as the paper does.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


class PassageError(ValueError):
    """A passage record that cannot be used; the message says why."""


@dataclass
class PassageRecord:
    """A passage's measured response on a uniform time axis.

    Attributes
    ----------
    t_s : numpy.ndarray
        Times (s) from the window's start.
    w_m : numpy.ndarray
        Bending deflection (m, up).
    twist_rad : numpy.ndarray
        Rotation of the deck section (rad), the torsional response.
    fs_hz : float
        Sample rate.
    t0_ns : int
        UTC ns of ``t_s = 0``.
    quiet : slice
        The quiet record before the train used for the baseline and the noise.
    noise_std_m : float
        Standard deviation of ``w_m`` over the quiet record.
    x_m : float
        Where along the span the lasers are.
    """

    t_s: np.ndarray
    w_m: np.ndarray
    twist_rad: np.ndarray
    fs_hz: float
    t0_ns: int
    quiet: slice
    noise_std_m: float
    x_m: float

    def with_w(self, w_m: np.ndarray) -> PassageRecord:
        """The same record with another bending deflection (a bootstrap replicate)."""
        return replace(self, w_m=np.asarray(w_m, float))

    def entry_guess_s(self, k_sigma: float = 8.0) -> float:
        """When the deflection first leaves the noise (a start for fitting ``base.t_entry_s``)."""
        below = np.flatnonzero(self.w_m < -k_sigma * self.noise_std_m)
        if not len(below):
            raise PassageError("the deflection never leaves the noise: the window holds no train")
        return float(self.t_s[below[0]])


def passage_record(
    t_ns: list[np.ndarray],
    d_m: list[np.ndarray],
    y_m: list[float],
    sign: list[int],
    x_m: list[float],
    *,
    window_ns: tuple[int, int] | None = None,
    quiet_s: float = 1.0,
) -> PassageRecord:
    """Bending and twist from the lasers of one passage.

    Parameters
    ----------
    t_ns, d_m : lists of numpy.ndarray
        Each laser's sample times (UTC ns) and distances (m, NaN where invalid), all on one
        clock (same recorder).
    y_m, sign, x_m : lists
        Each laser's transverse position, sign (``w_up = sign (d - d_ref)``) and position along
        the span.
    window_ns : (start, end), optional
        The passage window [start, end); the whole record otherwise.
    quiet_s : float
        Length of the quiet record at the window's start (s).

    Raises
    ------
    PassageError
        When the lasers disagree in time, a laser is all NaN, the quiet record is not quiet, or
        the lasers are not at one section.
    """
    if len({float(x) for x in x_m}) != 1:
        raise PassageError(f"the lasers are not at one section along the span: x = {x_m}")
    t = np.asarray(t_ns[0])
    for k, tk in enumerate(t_ns[1:], start=1):
        if len(tk) != len(t) or np.any(tk != t):
            raise PassageError(f"laser {k} is not sampled on the same clock as laser 0")
    if window_ns is not None:
        keep = (t >= window_ns[0]) & (t < window_ns[1])
        t = t[keep]
        d = np.array([np.asarray(x)[keep] for x in d_m])
    else:
        d = np.array([np.asarray(x) for x in d_m])
    if len(t) < 10:
        raise PassageError(f"the window holds {len(t)} samples")
    for k in range(len(d)):
        if not np.isfinite(d[k]).any():
            raise PassageError(f"laser {k} has no valid sample in the window (all NaN)")
    dt_ns = np.diff(t)
    if np.any(dt_ns != dt_ns[0]):
        raise PassageError("the record has gaps in the window; cut the window around them")
    fs = 1e9 / float(dt_ns[0])
    n_quiet = max(10, round(quiet_s * fs))
    quiet = slice(0, n_quiet)
    w = np.array(sign, float)[:, None] * (d - np.nanmedian(d[:, quiet], axis=1)[:, None])
    y = np.asarray(y_m, float)
    a = np.column_stack([np.ones_like(y), y])
    if np.linalg.matrix_rank(a) < 2:
        coef = np.vstack([np.nanmean(w, axis=0), np.zeros(w.shape[1])])
    else:
        # least squares per sample; NaN lasers drop out of that sample's fit
        coef = np.full((2, w.shape[1]), np.nan)
        ok = np.isfinite(w)
        full = ok.all(axis=0)
        coef[:, full] = np.linalg.lstsq(a, w[:, full], rcond=None)[0]
        for j in np.flatnonzero(~full & ok.any(axis=0)):
            rows = ok[:, j]
            coef[0, j] = w[rows, j].mean()
            coef[1, j] = np.nan
    wb = coef[0]
    noise = _quiet_noise(wb[quiet])
    if not noise > 0:
        raise PassageError("the quiet record has no noise at all: is the laser reading?")
    if np.nanmax(np.abs(wb[quiet] - np.nanmedian(wb[quiet]))) > 8 * noise + _trend(wb[quiet]):
        raise PassageError("the quiet record at the window's start is not quiet (a train?)")
    return PassageRecord((t - t[0]) / 1e9, wb, coef[1], fs, int(t[0]), quiet, noise, float(x_m[0]))


def _quiet_fit(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i = np.flatnonzero(np.isfinite(w))
    return i, np.polyval(np.polyfit(i, w[i], 1), i) if len(i) > 2 else w[i]


def _quiet_noise(w: np.ndarray) -> float:
    """Standard deviation (m) of the quiet record about its straight line: a laser drifting
    while the bridge is at rest is a signal (``sensor_drift``), not noise."""
    i, line = _quiet_fit(w)
    return float(np.std(w[i] - line)) if len(i) > 2 else float(np.nanstd(w))


def _trend(w: np.ndarray) -> float:
    """How far (m) the quiet record's straight line moves over it."""
    _, line = _quiet_fit(w)
    return float(np.ptp(line)) if len(line) else 0.0


def campaign_record(campaign, passage_id: str) -> PassageRecord:
    """The record of one passage of a campaign read from its folder
    (:func:`pipeline.ingest.campaign.read_campaign`), windowed by the manifest."""
    from pipeline.ingest.records import datetime_ns

    m = campaign.manifest
    passages = {p.id: p for p in m.passages}
    if passage_id not in passages:
        raise PassageError(f"no passage {passage_id!r}; the manifest has {sorted(passages)}")
    p = passages[passage_id]
    lasers = {x.id: x for x in m.lasers}
    streams = [s for s in campaign.streams if s.meta.get("passage") == passage_id]
    if not streams:
        raise PassageError(f"passage {passage_id!r} has no laser samples")
    window = (datetime_ns(p.start), datetime_ns(p.end)) if p.start else None
    return passage_record(
        [s.t_ns for s in streams],
        [s.value for s in streams],
        [lasers[s.sensor_id].y_m for s in streams],
        [lasers[s.sensor_id].sign for s in streams],
        [lasers[s.sensor_id].x_m for s in streams],
        window_ns=window,
    )

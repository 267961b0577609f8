"""SSI-COV settings chosen from the record: the frequencies of interest from the spectrum's
peaks, the decimation from the highest, the block rows from the lowest and the record's length.

Each choice is a :class:`Choice` with its value and the reason, written into the result.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.signal

from pipeline.oma.ssi import OMAError, preprocess

#: Toeplitz lags (up to 2i samples) cover this many periods of the slowest mode.
PERIODS = 4.0
#: The decimated rate is at least this many times the highest frequency of interest (the
#: decimation filter's corner, 0.8 of the new Nyquist, then lies 10 % above it).
RATE_OVER_F_HI = 2.75
#: Peaks must stand this far (dB) above their surroundings in the spectrum's first singular
#: value: several times the scatter (under 1 dB) of a Welch estimate from 30 segments.
PROMINENCE_DB = 6.0
#: Peaks whose half-power width is below this fraction of their frequency are harmonic lines
#: (machinery, electrical), not modes: a mode's is 2 zeta (0.006 for zeta = 0.3 %). Where the
#: resolution cannot tell (a few bins), the peak counts.
MIN_REL_WIDTH = 0.006
#: Peaks wider than this fraction (2 zeta for zeta = 15 %) are humps (a filter's edge), not
#: modes.
MAX_REL_WIDTH = 0.3
#: A peak within this factor of the high-pass corner is the filter's edge on a falling
#: spectrum, not a mode.
EDGE_FACTOR = 2.0
#: Largest Toeplitz matrix (rows = channels x block rows): it is factorised once for the
#: record and once per block for the uncertainty.
MAX_ROWS = 600
#: Blocks for the uncertainty: at least ``BLOCK_OVER_LAG`` times the largest lag long (so that
#: most of a block's samples enter each lag's correlation), between these numbers (the
#: paper's n_b = 70 at most).
BLOCK_OVER_LAG = 5
MIN_BLOCKS = 20
MAX_BLOCKS = 70


def _half_power_width(db: np.ndarray, k: int) -> int:
    """Samples between the points 3 dB below the peak at ``k`` on either side."""
    below = db < db[k] - 3.0
    left = np.flatnonzero(below[:k])
    right = np.flatnonzero(below[k:])
    lo = left[-1] if len(left) else 0
    hi = k + right[0] if len(right) else len(db) - 1
    return int(hi - lo)


@dataclass(frozen=True)
class Choice:
    """One setting: its value, ``"auto"``, ``"preset"`` or ``"given"``, and why."""

    name: str
    value: object
    source: str
    reason: str

    def as_dict(self) -> dict:
        """The choice as plain JSON."""
        return asdict(self)


def spectral_peaks(
    y: np.ndarray, fs: float, band_Hz: tuple[float, float] | None
) -> tuple[np.ndarray, float]:
    """Frequencies (Hz) of the peaks of the spectral matrix's first singular value, and the
    frequency resolution (Hz) of the estimate.

    The spectral matrix is a Welch estimate from at least 30 half-overlapping Hann segments.
    Peaks qualify by prominence (:data:`PROMINENCE_DB`) and half-power width
    (:data:`MIN_REL_WIDTH`, :data:`MAX_REL_WIDTH`), inside the band and away from its
    high-pass edge (:data:`EDGE_FACTOR`).
    """
    y, fs = preprocess(y, fs, band_Hz=band_Hz)
    n = y.shape[1]
    nper = int(2 ** np.floor(np.log2(max(n / 15, 16))))
    f, _, z = scipy.signal.stft(
        y, fs, nperseg=nper, noverlap=nper // 2, boundary=None, padded=False
    )
    zf = np.moveaxis(z, 1, 0)  # (frequency, channel, segment)
    g = zf @ zf.conj().transpose(0, 2, 1) / z.shape[2]
    s1 = np.linalg.eigvalsh(g)[:, -1]
    db = 10 * np.log10(np.maximum(s1, s1.max() * 1e-30))
    lo, hi = band_Hz if band_Hz is not None else (0.0, np.inf)
    inside = (f > EDGE_FACTOR * lo) & (f > 0) & (f < min(hi, 0.95 * fs / 2))
    if not inside.any():
        return np.array([]), f[1] - f[0]
    k, _ = scipy.signal.find_peaks(db, prominence=PROMINENCE_DB)
    df = f[1] - f[0]
    width = np.array([_half_power_width(db, j) for j in k]) * df
    ok = inside[k] & (width >= MIN_REL_WIDTH * f[k]) & (width <= MAX_REL_WIDTH * f[k] + 3 * df)
    return f[k[ok]], float(f[1] - f[0])


@dataclass(frozen=True)
class Plan:
    """The decimation, block rows and blocks of an identification, each with its reason, and
    the spectral peaks (Hz) and resolution (Hz) they came from."""

    i: Choice
    decimate: Choice
    n_blocks: Choice
    peaks_Hz: np.ndarray
    df_Hz: float


def _range(peaks: np.ndarray, f_range_Hz) -> tuple[float | None, float | None, str]:
    if f_range_Hz is not None and all(v is not None for v in f_range_Hz):
        return float(f_range_Hz[0]), float(f_range_Hz[1]), "the frequency range given"
    if not len(peaks):
        return None, None, "no peak stands out of the spectrum"
    listed = ", ".join(f"{p:.3g}" for p in peaks[:12]) + (" ..." if len(peaks) > 12 else "")
    return float(peaks[0]), float(peaks[-1]), f"spectral peaks at {listed} Hz"


def _decimate(fs: float, f_hi: float | None, max_rate_Hz, why: str, dec_max: int) -> Choice:
    if max_rate_Hz is not None:
        dec = max(1, int(fs // max_rate_Hz))
        return Choice("decimate", dec, "preset", f"to at most {max_rate_Hz:g} Hz")
    if f_hi is None:
        return Choice("decimate", 1, "auto", f"{why}: the record's rate kept")
    dec = max(1, int(fs // (RATE_OVER_F_HI * f_hi)))
    reason = (
        f"highest frequency of interest {f_hi:.3g} Hz ({why}): {fs / dec:g} Hz is at least "
        f"{RATE_OVER_F_HI:g} x {f_hi:.3g} Hz"
    )
    if dec > dec_max:
        dec, reason = dec_max, f"{reason}, but a shorter record would be too short to identify"
    return Choice("decimate", dec, "auto", reason)


def _fewest_rows(n_ch: int) -> int:
    """Block rows for orders up to 20 at least."""
    return max(2, -(-20 // n_ch))


def _block_rows(n_ch: int, n_dec: int, rate: float, f_lo, why: str, n_blocks) -> Choice:
    by_cost = MAX_ROWS // n_ch
    by_record = (
        n_dec // (MIN_BLOCKS * 2 * BLOCK_OVER_LAG)
        if n_blocks is None
        else (n_dec // n_blocks - 2) // 4
    )
    cap, cap_why = min(
        (by_cost, f"the Toeplitz matrix is kept to {MAX_ROWS} rows ({n_ch} channels)"),
        (by_record, f"the record ({n_dec} samples at {rate:g} Hz) allows at most {by_record}"),
    )
    floor = _fewest_rows(n_ch)
    if f_lo is None:
        return Choice("i", max(floor, cap), "auto", f"{why}: as many block rows as {cap_why}")
    want = int(np.ceil(PERIODS / 2 * rate / f_lo))
    reason = (
        f"lowest frequency of interest {f_lo:.3g} Hz ({why}): lags up to 2i = {2 * want} "
        f"samples at {rate:g} Hz cover {PERIODS:g} periods"
    )
    if want > cap:
        return Choice("i", max(floor, cap), "auto", f"{reason}, but {cap_why}")
    if want < floor:
        return Choice("i", floor, "auto", f"{reason}; {floor} for orders up to 20")
    return Choice("i", want, "auto", reason)


def _blocks(n_dec: int, i: int) -> Choice:
    nb = int(np.clip(n_dec // (BLOCK_OVER_LAG * 2 * i), MIN_BLOCKS, MAX_BLOCKS))
    return Choice(
        "n_blocks",
        nb,
        "auto",
        f"blocks of {n_dec // nb} samples, at least {BLOCK_OVER_LAG} x the largest lag "
        f"(2i = {2 * i}), between {MIN_BLOCKS} and {MAX_BLOCKS}",
    )


def plan(
    y: np.ndarray,
    fs: float,
    *,
    n_blocks: int | None,
    band_Hz: tuple[float, float] | None,
    i: int | None = None,
    decimate: int | None = None,
    f_range_Hz: tuple[float, float] | None = None,
    max_rate_Hz: float | None = None,
    sources: dict[str, str] | None = None,
) -> Plan:
    """Block rows, blocks and decimation of an identification of ``y`` (channels x samples)
    at ``fs`` (Hz): the given ones where given, else from the frequencies of interest
    (``f_range_Hz``, default the spectrum's peaks, :func:`spectral_peaks`). ``sources``
    names where each given setting came from (``"given"`` or ``"preset"``).

    Raises
    ------
    OMAError
        ``f_range_Hz`` is not (low, high) with 0 < low < high.
    """
    if f_range_Hz is not None and not 0 < f_range_Hz[0] < f_range_Hz[1]:
        raise OMAError(
            f"the frequency range must be (low, high) with 0 < low < high, got {f_range_Hz}"
        )
    peaks, df = spectral_peaks(y, fs, band_Hz)
    f_lo, f_hi, why = _range(peaks, f_range_Hz)
    sources = sources or {}
    if decimate is not None:
        dec = Choice("decimate", int(decimate), sources.get("decimate", "given"), "")
    else:
        n_ch, n = np.shape(y)
        least = MIN_BLOCKS * 2 * BLOCK_OVER_LAG * _fewest_rows(n_ch)
        dec = _decimate(fs, f_hi, max_rate_Hz, why, max(1, n // least))
    n_ch, n = np.shape(y)
    n_dec, rate = n // int(dec.value), fs / int(dec.value)
    if i is not None:
        rows = Choice("i", int(i), sources.get("i", "given"), "")
    else:
        rows = _block_rows(n_ch, n_dec, rate, f_lo, why, n_blocks)
    if n_blocks is not None:
        blocks = Choice("n_blocks", int(n_blocks), sources.get("n_blocks", "given"), "")
    else:
        blocks = _blocks(n_dec, int(rows.value))
    return Plan(i=rows, decimate=dec, n_blocks=blocks, peaks_Hz=peaks, df_Hz=df)

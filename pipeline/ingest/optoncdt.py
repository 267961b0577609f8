"""optoNCDT 1420 raw codes to distance (docs/formats.md section 3).

``d_mm = (x * 102 / 65520 - 1) * MR / 100`` for the 18-bit code x; valid codes are
643..64877, the reserves 0..642 and 64878..65520 still convert; 65521..262072 are invalid and
262073 and above are error codes (Micro-Epsilon, optoNCDT 1420 operating instructions, digital
output).
"""

from __future__ import annotations

import numpy as np

VALID = (643, 64877)
RESERVE_MAX = 65520
FIRST_ERROR = 262073
CODE_BITS = 0x3FFFF
ERRORS = {
    262075: "too_much_data",
    262076: "no_target",
    262077: "too_close",
    262078: "too_far",
    262080: "cannot_calculate",
    262081: "peak_too_large",
    262082: "laser_off",
}


def code_to_mm(code: np.ndarray, range_mm: float) -> np.ndarray:
    """Distance (mm from the start of the range) of raw codes; no validity check."""
    return (np.asarray(code, dtype=float) * 102.0 / 65520.0 - 1.0) * range_mm / 100.0


def mm_to_code(d_mm: np.ndarray, range_mm: float) -> np.ndarray:
    """The (real-valued) code that :func:`code_to_mm` maps to ``d_mm``."""
    return (np.asarray(d_mm, dtype=float) * 100.0 / range_mm + 1.0) * 65520.0 / 102.0


def decode(raw: np.ndarray, range_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance in metres and a status per raw 32-bit value.

    Returns
    -------
    d_m : numpy.ndarray
        Distance (m); NaN where the code is invalid or an error.
    status : numpy.ndarray
        ``ok``, ``reserve`` (still converted), ``out_of_range``, an error name, ``error_<code>``
        or ``bad_padding`` (bits above the 18 of the code set).
    """
    raw = np.asarray(raw, dtype=np.int64)
    code = raw & CODE_BITS
    status = np.full(raw.shape, "ok", dtype=object)
    status[(code < VALID[0]) | ((code > VALID[1]) & (code <= RESERVE_MAX))] = "reserve"
    invalid = (code > RESERVE_MAX) & (code < FIRST_ERROR)
    status[invalid] = "out_of_range"
    err = code >= FIRST_ERROR
    for i in np.flatnonzero(err):
        status[i] = ERRORS.get(int(code[i]), f"error_{int(code[i])}")
    padding = (raw >> 18) != 0
    status[padding] = "bad_padding"
    d_m = code_to_mm(code, range_mm) / 1e3
    d_m[invalid | err | padding] = np.nan
    return d_m, status

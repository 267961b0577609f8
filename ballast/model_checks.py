"""The checks of a model file that need no simulation, run by ``ballast model check`` and by
``ballast calibrate`` before its first simulation (one function, so both refuse the same).

- the grid: ``dx_m`` over the span gives the grid's node count; the assembly forms dense
  ``(n, n)`` float64 matrices, so a step far below the default (``dx_m = 1e-6`` on a 20 m span:
  2.8 PiB) is refused with its memory estimate instead of a MemoryError;
- every fitted parameter's bounds have a width (``low < high``): the search has nowhere to go
  in a zero-width interval (fix the value with ``fit = false`` instead);
- ``[base] EI_Nm2`` lies in :data:`EI_RANGE_NM2` (bridge decks, a footbridge to the stiffest
  box girders); on a campaign's case the model's build checks it against that case's range.
"""

from __future__ import annotations

import os

from schemas.model_spec import ModelFileError

#: plausible bending stiffness of a bridge deck (N m^2), checked without a campaign's case
EI_RANGE_NM2 = (1e6, 1e15)
#: bytes per element of the dense matrices the assembly forms, and how many it holds at once
BYTES_PER_ELEMENT, MATRICES = 8, 3


def memory_limit_bytes() -> int:
    """This machine's physical memory (bytes), or 16 GiB where the system does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 16 * 2**30


def grid_bytes(span_m: float, dx_m: float) -> float:
    """Memory (bytes) of the dense matrices on a grid of step ``dx_m`` over ``span_m``."""
    n = span_m / dx_m + 3.0  # nodes, with the ghost nodes
    return float(MATRICES * BYTES_PER_ELEMENT * n * n)


def _size(n_bytes: float) -> str:
    for unit, scale in (("PiB", 2**50), ("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.1f} {unit}"
    return f"{n_bytes:.0f} B"


def check_grid(where: str, dx_m: float | None, span_m: float) -> None:
    """Refuse a grid step whose matrices would not fit in memory (naming ``dx_m``)."""
    if dx_m is None:
        return
    need, have = grid_bytes(span_m, dx_m), memory_limit_bytes()
    if need > have / 2:
        finest = span_m / ((have / 2 / (MATRICES * BYTES_PER_ELEMENT)) ** 0.5 - 3.0)
        raise ModelFileError(
            f"{where}: dx_m: {dx_m:g} m over the {span_m:g} m span needs about {_size(need)} "
            f"for the model's matrices, more than half of this machine's {_size(have)}; "
            f"use dx_m >= {finest:.3g} m (or leave it out for the default)"
        )


def check_bounds(where: str, version) -> None:
    """Refuse a fitted parameter whose bounds have no width (``[base]`` and effects)."""
    fitted = [(f"base.{k}", e.bounds) for k, e in version.spec.base.items() if e.fit and e.bounds]
    for cls, settings in version.effects:
        fitted += [(f"effects.{cls.name}.{k}", s.bounds) for k, s in settings.items() if s.fit]
    for key, (lo, hi) in fitted:
        if not lo < hi:
            raise ModelFileError(
                f"{where}: {key}.bounds: [{lo:g}, {hi:g}] has no width, so there is nothing to "
                "search; give low < high, or fix the value with fit = false"
            )


def check_ei(where: str, version) -> None:
    """Refuse a ``[base] EI_Nm2`` value or bound outside :data:`EI_RANGE_NM2`."""
    entry = version.spec.base.get("EI_Nm2")
    if entry is None:
        return
    lo, hi = EI_RANGE_NM2
    values = [entry.value] if entry.value is not None else []
    values += list(entry.bounds or ())
    for v in values:
        if not lo <= v <= hi:
            raise ModelFileError(
                f"{where}: base.EI_Nm2: {v:g} N m^2 is outside [{lo:g}, {hi:g}] N m^2, the "
                "bending stiffness of any bridge deck (a unit slip? EI is in N m^2)"
            )


def check_model(version, span_m: float) -> None:
    """Every check calibration makes before its first simulation that needs no record.

    Parameters
    ----------
    version : pipeline.physics.model_file.ModelVersion
        The loaded model file.
    span_m : float
        The span the grid covers (m): the campaign's, or the paper's for ``model check``.

    Raises
    ------
    ModelFileError
        Naming the file and the key (``dx_m``, ``...bounds``, ``base.EI_Nm2``).
    """
    where = str(version.spec.path or "<model>")
    check_grid(where, version.spec.dx_m, span_m)
    check_bounds(where, version)
    check_ei(where, version)

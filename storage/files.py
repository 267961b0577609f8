"""The results seam's files: where a campaign's figures go, and how any file is written whole
or not at all (docs/design.md, "The results seam").

A write goes through a temporary name beside the file (``.NAME.PID-THREAD.tmp``: two writers
of one file never share it), renamed over the file when complete and removed when the write
fails (a full disk, a folder in the file's place), so a failed write leaves nothing behind.
The temporaries a killed writer left are removed by the next write of the same file.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

from storage.delta import Store


def temporary_name(out: Path) -> Path:
    """The temporary file this process's thread writes ``out`` through."""
    return out.with_name(f".{out.name}.{os.getpid()}-{threading.get_ident()}.tmp")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    elif path.is_file() or path.is_symlink():
        path.unlink(missing_ok=True)


def _writer_alive(tmp: Path) -> bool:
    """Whether the process named in a temporary's name still runs (True when unsure)."""
    try:
        pid = int(tmp.name.rsplit(".", 2)[-2].split("-")[0])
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (ValueError, PermissionError, OverflowError):
        return True
    return True


def remove_stale_temporaries(out: Path) -> None:
    """Delete the temporaries of ``out`` whose writer no longer runs (a killed write)."""
    if not out.parent.is_dir():
        return
    for tmp in out.parent.glob(f".{out.name}.*.tmp"):
        if not _writer_alive(tmp):
            _remove(tmp)


def write_via_temporary(out: str | Path, write: Callable[[Path], object]) -> Path:
    """Write ``out`` atomically: a file, or a folder that does not exist yet.

    Parameters
    ----------
    out : str or Path
        The file (or new folder) to write.
    write : callable
        ``write(tmp)`` writes the whole content to the path it is given.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    OSError
        The write or the rename failed; the temporary is removed and ``out`` is as it was.
    """
    out = Path(out)
    remove_stale_temporaries(out)
    tmp = temporary_name(out)
    try:
        write(tmp)
        tmp.replace(out)
    finally:
        _remove(tmp)
    return out


def write_text_via_temporary(out: str | Path, text: str) -> Path:
    """:func:`write_via_temporary` of a text file (UTF-8)."""
    return write_via_temporary(out, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def figure_folder(store: Store, campaign: str) -> Path:
    """``<files>/figures/<campaign>``: every figure of a campaign (not made here)."""
    return Path(store.files_root) / "figures" / campaign


def figure_path(
    store: Store,
    campaign: str,
    kind: str,
    *,
    passage: str | None = None,
    model_version: str | None = None,
) -> Path:
    """Where a figure of a campaign goes (the one rule; the report reads them back by it).

    Parameters
    ----------
    store : Store
        The store (its ``files_root``).
    campaign : str
        The campaign.
    kind : str
        What the figure shows (``stabilization``, ``objective``, ``ledger``; for a passage
        and model version ``calibration``, ``diagnosis``, ``sobol``).
    passage, model_version : str, optional
        Give both for a passage's figure under one model version.

    Returns
    -------
    Path
        ``<folder>/<kind>.png``, or ``<folder>/<passage>-<version[:12]>-<kind>.png``.
    """
    stem = kind if passage is None else f"{passage}-{model_version[:12]}-{kind}"
    return figure_folder(store, campaign) / f"{stem}.png"


def writable_figure_folder(store: Store, campaign: str) -> Path:
    """The campaign's figure folder, made and checked writable (a file created and removed in
    it), so that a stage can refuse before its first commit.

    Raises
    ------
    OSError
        The folder cannot be made or written to (read-only, full, a file in its place).
    """
    folder = figure_folder(store, campaign)
    folder.mkdir(parents=True, exist_ok=True)
    fd, probe = tempfile.mkstemp(prefix=".write-check-", dir=folder)
    os.close(fd)
    os.unlink(probe)
    return folder

"""Files written whole or not at all: through a temporary name beside the file, renamed over
it when complete, and removed when the write fails (a full disk, a folder in the file's place),
so a failed write leaves nothing behind."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path


def temporary_name(out: Path) -> Path:
    """The temporary file a write of ``out`` goes through (``.NAME.tmp`` beside it)."""
    return out.with_name(f".{out.name}.tmp")


def write_via_temporary(out: str | Path, write: Callable[[Path], object]) -> Path:
    """Write ``out`` atomically.

    Parameters
    ----------
    out : str or Path
        The file to write.
    write : callable
        ``write(tmp)`` writes the whole content to the path it is given.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    OSError
        The write or the rename failed; the temporary file is removed and ``out`` is as it was.
    """
    out = Path(out)
    tmp = temporary_name(out)
    try:
        write(tmp)
        tmp.replace(out)
    finally:
        if tmp.is_file() or tmp.is_symlink():
            tmp.unlink()
    return out


def write_text_via_temporary(out: str | Path, text: str) -> Path:
    """:func:`write_via_temporary` of a text file (UTF-8)."""
    return write_via_temporary(out, lambda tmp: tmp.write_text(text, encoding="utf-8"))

"""What the commands print: one JSON object on stdout with ``--json``, text otherwise, progress
on stderr."""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import re
import sys
import tempfile
import traceback
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from tqdm import tqdm


class InputError(Exception):
    """Bad input: the command exits 2 with this message on stderr."""


def _clean(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def emit_json(obj: dict[str, Any]) -> None:
    """Print ``obj`` as one JSON object on stdout (non-finite floats become null)."""
    sys.stdout.write(json.dumps(_clean(obj), allow_nan=False) + "\n")


def progress_bar(total: int, desc: str) -> tqdm:
    """A progress bar on stderr, silent when stderr is not a terminal."""
    return tqdm(
        total=total, desc=desc, file=sys.stderr, disable=not sys.stderr.isatty(), leave=False
    )


def add_store_argument(parser) -> None:
    """``--store DIR``, defaulting to ``$BALLAST_STORE`` or ``./ballast-store``."""
    parser.add_argument("--store", help="store folder (default $BALLAST_STORE or ./ballast-store)")


def check_store(store: str | None, *, writes: bool) -> None:
    """Refuse, before any work, a store path that is a file or (for a command that writes)
    a store that cannot be written.

    Parameters
    ----------
    store : str or None
        ``--store`` as given (None: ``$BALLAST_STORE`` or ``./ballast-store``).
    writes : bool
        Whether the command writes to the store.

    Raises
    ------
    InputError
        Naming the path and what is wrong with it.
    """
    from storage.delta import default_root, is_remote

    root = store if store is not None else default_root()
    if is_remote(root):
        return
    path = Path(root)
    if path.exists() and not path.is_dir():
        raise InputError(f"--store {root}: is a file, not a store folder")
    if not writes:
        return
    at = path
    while not at.exists() and at != at.parent:
        at = at.parent
    if not at.is_dir():
        raise InputError(f"--store {root}: {at} is a file, so the store folder cannot be made")
    for folder in [at, *(path / sub for sub in ("raw", "results", "mcap", "figures"))]:
        if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(
                f"--store {root}: {folder} is read-only; nothing was computed or written "
                "(give a writable --store)"
            )


_OS_ERROR_IN_TEXT = re.compile(r"os error (\d+)")


def os_errno(exc: BaseException) -> int | None:
    """The errno of an OSError, or the ``(os error N)`` a Delta Lake error quotes."""
    if isinstance(exc, OSError) and exc.errno is not None:
        return exc.errno
    m = _OS_ERROR_IN_TEXT.search(str(exc))
    return int(m.group(1)) if m else None


def _short(name: object) -> str:
    text = os.fsdecode(name) if isinstance(name, str | bytes) else str(name)
    if len(text) <= 120:
        return text
    return f"{text[:60]}...{text[-40:]} ({len(text)} characters)"


def describe_os_error(exc: BaseException, store: str | None = None) -> str:
    """What an operating-system failure means for the user, naming the file (or, when the
    error names none, the store being written)."""
    code = os_errno(exc)
    name = getattr(exc, "filename", None)
    if name is None and store is not None:
        name = f"writing to the store {store}"
    where = f"{_short(name)}: " if name is not None else ""
    reasons = {
        errno.ENAMETOOLONG: "file name too long (at most 255 bytes a name, 4096 a path)",
        errno.ENOSPC: "no space left on the device",
        errno.EDQUOT: "disk quota exceeded",
        errno.EROFS: "read-only file system",
        errno.EACCES: "permission denied",
        errno.EPERM: "operation not permitted",
        errno.ENOTDIR: "a part of this path is a file, not a folder",
        errno.EISDIR: "is a folder, not a file",
        errno.ENOENT: "no such file or folder",
        errno.EEXIST: "already exists (and is not what was expected)",
    }
    reason = reasons.get(code) or getattr(exc, "strerror", None) or str(exc).splitlines()[0]
    tail = ""
    if code in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM):
        tail = "; the store keeps its last complete version (fix this and re-run)"
    return f"{where}{reason}{tail}"


def crash_log_dir() -> Path:
    """Where internal-error tracebacks go: ``$BALLAST_LOG_DIR`` or ``<tmp>/ballast-logs``."""
    return Path(os.environ.get("BALLAST_LOG_DIR") or Path(tempfile.gettempdir()) / "ballast-logs")


def write_crash_log(command: str, argv: Sequence[str]) -> Path | str:
    """Write the current exception's traceback to a new log file; returns its path."""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S")
    text = f"{command} {' '.join(map(str, argv))}\n\n{traceback.format_exc()}"
    try:
        folder = crash_log_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"crash-{stamp}-{os.getpid()}.log"
        path.write_text(text)
        return path
    except OSError:
        fd, name = tempfile.mkstemp(prefix=f"ballast-crash-{stamp}-", suffix=".log")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        return name


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An ``argparse`` type: an integer of at least 1 (argparse names the option and exits 2)."""
    return _int_at_least(text, 1)


def output_file(text: str) -> Path:
    """An ``argparse`` type: a file to write (``--out``), not an existing folder (it would be
    refused only after the work, by the rename over it)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(
            f"{text} is a folder; give the file to write, e.g. {path / 'NAME'}"
        )
    return path


def power_of_two(text: str) -> int:
    """An ``argparse`` type: a power of 2 of at least 2 (Saltelli's base sample)."""
    value = positive_int(text)
    if value < 2 or value & (value - 1):
        raise argparse.ArgumentTypeError(f"must be a power of 2 of at least 2, got {value}")
    return value


def nonnegative_int(text: str) -> int:
    """An ``argparse`` type: an integer of at least 0 (a seed)."""
    return _int_at_least(text, 0)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """An ``argparse`` type: a finite number above 0 (a step in km/h, a frequency in Hz)."""
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be above 0, got {value:g}")
    return value


def damping_ratio(text: str) -> float:
    """An ``argparse`` type: a damping ratio zeta, 0 <= zeta < 1 (dimensionless)."""
    value = _finite_float(text)
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(
            f"a damping ratio is at least 0 and below 1, got {value:g}"
        )
    return value


class SpeedGrid(argparse.Action):
    """``--speeds FROM TO STEP`` (km/h): 0 < FROM < TO and 0 < STEP <= TO - FROM, else
    argparse's exit 2 naming the option."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            start, stop, step = (positive_float(v) for v in values)
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentError(self, str(exc)) from None
        if not stop > start:
            raise argparse.ArgumentError(self, f"TO ({stop:g}) must be above FROM ({start:g})")
        if step > stop - start:
            raise argparse.ArgumentError(
                self, f"STEP ({step:g}) must be at most TO - FROM ({stop - start:g})"
            )
        setattr(namespace, self.dest, (start, stop, step))

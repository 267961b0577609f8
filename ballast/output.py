"""What the commands print: one JSON object on stdout with ``--json``, text otherwise, progress
on stderr."""

from __future__ import annotations

import json
import math
import sys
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

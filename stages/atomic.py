"""Files written whole or not at all: the results seam's writer, :mod:`storage.files` (kept
here for the modules that import it from ``stages``)."""

from storage.files import temporary_name, write_text_via_temporary, write_via_temporary

__all__ = ["temporary_name", "write_text_via_temporary", "write_via_temporary"]

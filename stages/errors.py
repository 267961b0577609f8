"""The one error a stage raises for bad input."""

from __future__ import annotations


class StageInputError(ValueError):
    """The stage's input is bad (a file, key or stored record it names); nothing was written.

    The command line exits 2 with this message; a flow run ends Failed with it.
    """

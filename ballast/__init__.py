"""ballast: railway-bridge field campaigns to calibrated, explainable structural models.

This package is the user-facing layer (the ``ballast`` command); the domain logic lives in
``pipeline``, the formats in ``schemas``, persistence in ``storage`` and Prefect in ``flows``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ballast")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

"""Where a model fails on a passage and which effect is missing (docs/diagnosis.md)."""

from pipeline.diagnosis.diagnose import Diagnosis, diagnose
from pipeline.diagnosis.residual import Band, Whitener, Window, residual_bands, residual_windows

__all__ = [
    "Band",
    "Diagnosis",
    "Whitener",
    "Window",
    "diagnose",
    "residual_bands",
    "residual_windows",
]

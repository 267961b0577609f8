"""What the passage commands share; it lives in :mod:`stages.jobs` (the flows use it too)."""

from stages.jobs import (  # noqa: F401
    PassageJob,
    beam_EI,
    find_passage,
    latest_calibration,
    latest_calibration_params,
    passage_case,
    read_record,
    write_calibration,
    write_diagnosis,
    write_sensitivity,
)

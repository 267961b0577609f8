"""Arrow schemas of every table (docs/queries.md).

Raw layer: ``accel`` and ``laser`` samples.  Results: every row carries the provenance columns
``run_id``, ``campaign``, ``passage``, ``model_version``, ``input_hash``, ``code_version``,
``created_at``.  ``KEYS`` gives each table's natural key (writes merge on it).
"""

from __future__ import annotations

import pyarrow as pa

SAMPLES = pa.schema(
    [
        ("campaign", pa.string()),
        ("sensor_id", pa.string()),
        ("stream_id", pa.string()),
        ("t_ns", pa.int64()),
        ("raw", pa.int64()),
        ("value", pa.float64()),
        ("status", pa.string()),
        ("source", pa.string()),
        ("input_hash", pa.string()),
    ]
)

PROVENANCE = [
    ("run_id", pa.string()),
    ("campaign", pa.string()),
    ("passage", pa.string()),
    ("model_version", pa.string()),
    ("input_hash", pa.string()),
    ("code_version", pa.string()),
    ("created_at", pa.timestamp("us", tz="UTC")),
]


def _results(*fields: tuple[str, pa.DataType]) -> pa.Schema:
    return pa.schema([*PROVENANCE, *fields])


RESULTS = {
    "qa": _results(
        ("stream", pa.string()),
        ("check", pa.string()),
        ("value", pa.float64()),
        ("unit", pa.string()),
        ("severity", pa.string()),
        ("message", pa.string()),
    ),
    "runs": _results(
        ("stage", pa.string()),
        ("status", pa.string()),
        ("files", pa.string()),
        ("parameters", pa.string()),
    ),
    "poles": _results(
        ("order", pa.int32()),
        ("f_Hz", pa.float64()),
        ("zeta", pa.float64()),
        ("stable", pa.bool_()),
        ("mode_id", pa.int32()),
    ),
    "modes": _results(
        ("mode_id", pa.int32()),
        ("f_Hz", pa.float64()),
        ("f_std_Hz", pa.float64()),
        ("zeta", pa.float64()),
        ("zeta_std", pa.float64()),
        ("kind", pa.string()),
        ("order", pa.int32()),
        ("mpc", pa.float64()),
        ("shape", pa.string()),
    ),
    "beam_updates": _results(
        ("EI_Nm2", pa.float64()),
        ("EI_std_Nm2", pa.float64()),
        ("f_theo_Hz", pa.string()),
        ("mac", pa.string()),
        ("modes_used", pa.string()),
    ),
    "sensitivity": _results(
        ("output", pa.string()),
        ("param", pa.string()),
        ("S1", pa.float64()),
        ("S1_conf", pa.float64()),
        ("ST", pa.float64()),
        ("ST_conf", pa.float64()),
    ),
    "calibrations": _results(
        ("params", pa.string()),
        ("error", pa.float64()),
        ("correlation", pa.float64()),
        ("noise_floor", pa.float64()),
    ),
    "diagnoses": _results(
        ("error", pa.float64()),
        ("correlation", pa.float64()),
        ("noise_floor", pa.float64()),
        ("verdict", pa.string()),
        ("report", pa.string()),
    ),
    "ledger": _results(
        ("model_name", pa.string()),
        ("parent", pa.string()),
        ("error", pa.float64()),
        ("correlation", pa.float64()),
    ),
    # ballast monitor (docs/monitoring.md): one row per pair of campaigns and parameter;
    # ``campaign`` is the later campaign of the pair
    "changes": _results(
        ("structure", pa.string()),
        ("from_campaign", pa.string()),
        ("to_campaign", pa.string()),
        ("kind", pa.string()),
        ("param", pa.string()),
        ("named", pa.bool_()),
        ("unit", pa.string()),
        ("before", pa.float64()),
        ("after", pa.float64()),
        ("delta", pa.float64()),
        ("delta_std", pa.float64()),
        ("temperature_part", pa.float64()),
        ("z", pa.float64()),
        ("real", pa.bool_()),
        ("alpha", pa.float64()),
        ("z_crit", pa.float64()),
        ("verdict", pa.string()),
        ("changed", pa.string()),
        ("notes", pa.string()),
    ),
}

KEYS = {
    "qa": ["campaign", "input_hash", "stream", "check", "message"],
    "runs": ["run_id", "stage"],
    "poles": ["campaign", "input_hash", "order", "f_Hz"],
    "modes": ["campaign", "input_hash", "mode_id"],
    "beam_updates": ["campaign", "input_hash"],
    "sensitivity": ["campaign", "passage", "model_version", "input_hash", "output", "param"],
    "calibrations": ["campaign", "passage", "model_version", "input_hash"],
    "diagnoses": ["campaign", "passage", "model_version", "input_hash"],
    "ledger": ["campaign", "passage", "model_version"],
    "changes": ["structure", "from_campaign", "to_campaign", "input_hash", "param"],
}

"""The simulate stage: a model version's deflection for a passage at every laser
(``ballast simulate``), aligned to the record when the version was calibrated on it."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from pipeline.ingest.records import datetime_ns
from pipeline.physics.model_file import load_model_version
from stages.jobs import find_passage, latest_calibration, passage_case
from storage.delta import Store
from storage.files import write_via_temporary
from storage.raw import campaign_manifest

#: Record length (s) when the passage gives no window.
DEFAULT_DURATION_S = 15.0
#: Output rate (Hz), the lasers' rate.
RATE_HZ = 1000.0


@dataclass(frozen=True)
class Simulation:
    """A simulated passage: ``table`` has ``t_s`` (s from the first axle's entry) and one
    ``w_m_<laser>`` column (m, positive up) per laser; its schema metadata carries the
    provenance (campaign, passage, model version, the parameter values used)."""

    table: pa.Table
    lasers: tuple[str, ...]
    aligned: bool

    def write(self, out: Path) -> Path:
        """Write the table as Parquet, to a temporary name renamed when whole."""
        import pyarrow.parquet as pq

        return write_via_temporary(out, lambda tmp: pq.write_table(self.table, tmp))


def simulate_passage(store: Store, campaign: str, passage: str, model: str | Path) -> Simulation:
    """Simulate ``passage`` with the model version in the file ``model``.

    The values are the version's latest calibration on this passage (``aligned``), else its
    declared values with the entry time at 0.

    Raises
    ------
    storage.raw.NotInStore
        The campaign has not been ingested, or has no such passage.
    """
    manifest = campaign_manifest(store, campaign)
    p = find_passage(manifest, campaign, passage)
    version = load_model_version(model)
    x_out = tuple(sorted({x.x_m for x in manifest.lasers}))
    built = version.build(passage_case(store, campaign, manifest, p, x_out))
    values = latest_calibration(store, campaign, passage, version) or {}
    duration = (datetime_ns(p.end) - datetime_ns(p.start)) / 1e9 if p.start else DEFAULT_DURATION_S
    t_record = np.arange(round(duration * RATE_HZ)) / RATE_HZ
    w = built.simulate(t_record, values)
    used = built.values(values)
    columns = {"t_s": t_record - used["base.t_entry_s"]}
    for x in manifest.lasers:
        columns[f"w_m_{x.id}"] = w[x_out.index(x.x_m)]
    table = pa.table(columns).replace_schema_metadata(
        {
            "model_version": version.version_id,
            "passage": passage,
            "campaign": campaign,
            "aligned_to_record": str(bool(values)),
            "values": json.dumps(used),
        }
    )
    return Simulation(
        table=table, lasers=tuple(x.id for x in manifest.lasers), aligned=bool(values)
    )

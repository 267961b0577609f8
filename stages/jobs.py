"""What the passage stages share, for the CLI and the flows alike (docs/design.md): passages
from the store and their results back into it:
a passage's record, case and model, the latest calibration of a model version, the provenance
of result rows, the ``calibrations``, ``ledger`` and ``diagnoses`` rows, and where figures go
(the rows and paths themselves are built by the results seam, storage/rows.py and
storage/files.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.compute as pc

from pipeline.calibration.fit import Calibration
from pipeline.ingest.records import datetime_ns
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.model_file import ModelVersion, load_model_version
from pipeline.report.figures import plot_calibration
from pipeline.signal.passage import PassageRecord, passage_record
from storage.delta import Store
from storage.files import figure_path
from storage.raw import NotInStore, campaign_manifest, latest_ingest, latest_samples
from storage.rows import Provenance, latest, result_table


def beam_EI(store: Store, campaign: str, manifest) -> float:
    """EI (N m^2) from the campaign's latest beam update, else the manifest's."""
    row = latest(store, "beam_updates", campaign)
    if row is not None:
        return float(row["EI_Nm2"])
    if manifest.bridge.EI_Nm2 is not None:
        return float(manifest.bridge.EI_Nm2)
    raise NotInStore(
        f"campaign {campaign!r} has no EI: run ballast oma and ballast update-beam, "
        "or give [bridge] EI_Nm2 in campaign.toml"
    )


def find_passage(manifest, campaign: str, passage_id: str):
    """The manifest's passage entry, or a clear error listing the passages."""
    passages = {p.id: p for p in manifest.passages}
    if passage_id not in passages:
        raise NotInStore(
            f"campaign {campaign!r} has no passage {passage_id!r}; passages: {sorted(passages)}"
        )
    return passages[passage_id]


def read_record(store: Store, campaign: str, manifest, passage) -> PassageRecord:
    """The passage record from the store's laser table."""
    lasers = {x.id: x for x in manifest.lasers}
    t = latest_samples(store, "laser", campaign, pc.field("source").isin(passage.laser_files))
    if t.num_rows == 0:
        raise NotInStore(f"passage {passage.id!r} has no laser samples in the store")
    t = t.sort_by([("sensor_id", "ascending"), ("t_ns", "ascending")])
    ids = sorted(set(t["sensor_id"].to_pylist()))
    cols = {k: t.filter(pc.equal(t["sensor_id"], k)) for k in ids}
    window = (datetime_ns(passage.start), datetime_ns(passage.end)) if passage.start else None
    return passage_record(
        [cols[k]["t_ns"].to_numpy() for k in ids],
        [cols[k]["value"].to_numpy(zero_copy_only=False) for k in ids],
        [lasers[k].y_m for k in ids],
        [lasers[k].sign for k in ids],
        [lasers[k].x_m for k in ids],
        window_ns=window,
    )


def passage_case(
    store: Store, campaign: str, manifest, passage, x_out_m: tuple[float, ...]
) -> BridgeCase:
    """The passage's base case: the manifest's bridge, track and train, EI from updating."""
    ei = beam_EI(store, campaign, manifest)
    return BridgeCase.for_passage(manifest, passage.id, ei, x_out_m)


class PassageJob:
    """One passage and one model version, loaded from the store and the model file."""

    def __init__(
        self,
        store: Store,
        campaign: str,
        passage_id: str,
        model_path: Path,
        run_id: str | None = None,
    ) -> None:
        self.store = store
        self.run_id = run_id
        self.campaign = campaign
        self.manifest = campaign_manifest(store, campaign)
        self.passage = find_passage(self.manifest, campaign, passage_id)
        self.version: ModelVersion = load_model_version(model_path)
        self.record = read_record(store, campaign, self.manifest, self.passage)
        case = passage_case(store, campaign, self.manifest, self.passage, (self.record.x_m,))
        self.model: Model = self.version.build(case)

    def provenance(self) -> Provenance:
        """The provenance of this passage's and version's result rows (now, the latest
        ingest's input hash)."""
        return Provenance.of(
            campaign=self.campaign,
            input_hash=latest_ingest(self.store, self.campaign)["input_hash"],
            run_id=self.run_id,
            passage=self.passage.id,
            model_version=self.version.version_id,
        )

    def latest_calibration(self) -> dict[str, float] | None:
        """Parameter values of this version's latest calibration on this passage."""
        return latest_calibration(self.store, self.campaign, self.passage.id, self.version)

    def figure_path(self, kind: str) -> Path:
        """Where this passage's and version's figure of ``kind`` goes
        (:func:`storage.files.figure_path`)."""
        return figure_path(
            self.store,
            self.campaign,
            kind,
            passage=self.passage.id,
            model_version=self.version.version_id,
        )


def latest_calibration_params(
    store: Store, campaign: str, passage_id: str, version_id: str
) -> dict[str, dict] | None:
    """The ``params`` of a version's latest calibration on a passage (``{key: {value, std,
    ...}}``), or ``None``."""
    row = latest(store, "calibrations", campaign, passage=passage_id, model_version=version_id)
    return None if row is None else json.loads(row["params"])


def latest_calibration(
    store: Store, campaign: str, passage_id: str, version: ModelVersion
) -> dict[str, float] | None:
    """Parameter values of a version's latest calibration on a passage, or ``None``."""
    params = latest_calibration_params(store, campaign, passage_id, version.version_id)
    return None if params is None else {k: v["value"] for k, v in params.items()}


def write_calibration(job: PassageJob, cal: Calibration, *, joint: bool = False) -> dict:
    """Write one passage's ``calibrations`` and ``ledger`` rows and its figure; the JSON entry."""
    prov = job.provenance()
    params = cal.params_json()
    figure = plot_calibration(
        job.record.t_s,
        job.record.w_m,
        cal.simulated_m,
        job.record.noise_std_m,
        job.figure_path("calibration"),
        title=(
            f"{job.campaign} {job.passage.id}, model {job.version.name} "
            f"({job.version.version_id[:12]}): Eq. 25 error {cal.error:.4f}, "
            f"noise floor {cal.noise_floor:.4f}"
        ),
    )
    row = {
        "params": json.dumps(params),
        "error": cal.error,
        "correlation": cal.correlation,
        "noise_floor": cal.noise_floor,
    }
    job.store.merge("calibrations", result_table("calibrations", [row], prov))
    ledger = {
        "model_name": job.version.name,
        "parent": job.version.parent,
        "error": cal.error,
        "correlation": cal.correlation,
    }
    job.store.merge("ledger", result_table("ledger", [ledger], prov))
    return {
        "passage": job.passage.id,
        "model_version": job.version.version_id,
        "params": params,
        "error": cal.error,
        "correlation": cal.correlation,
        "noise_floor": cal.noise_floor,
        "fitted": cal.fitted,
        "notes": cal.notes,
        "joint": joint,
        "figure": str(figure),
    }


def write_diagnosis(job: PassageJob, diagnosis) -> dict:
    """Write one passage's ``diagnoses`` row; returns the diagnosis as JSON."""
    body = diagnosis.as_json()
    row = {
        "error": diagnosis.error,
        "correlation": diagnosis.correlation,
        "noise_floor": diagnosis.noise_floor,
        "verdict": diagnosis.verdict,
        "report": json.dumps(body, default=float),
    }
    job.store.merge("diagnoses", result_table("diagnoses", [row], job.provenance()))
    return body


def write_sensitivity(job: PassageJob, indices: dict[str, dict[str, dict[str, float]]]) -> int:
    """Write a Sobol study's ``sensitivity`` rows (``indices[output][param]``); rows written."""
    rows = [{"output": out, "param": k, **v} for out, d in indices.items() for k, v in d.items()]
    return job.store.merge("sensitivity", result_table("sensitivity", rows, job.provenance()))

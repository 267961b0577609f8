"""What the passage commands share: a passage's record, case and model from the store, the
latest calibration of a model version, provenance of result rows, and where figures go."""

from __future__ import annotations

import json
import uuid
from datetime import UTC, datetime
from pathlib import Path

import pyarrow.compute as pc

from ballast.output import InputError
from pipeline.ingest.records import datetime_ns
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.model_file import ModelVersion, load_model_version
from pipeline.signal.passage import PassageRecord, passage_record
from storage.delta import Store
from storage.raw import campaign_manifest, code_version, latest_ingest


def beam_EI(store: Store, campaign: str, manifest) -> float:
    """EI (N m^2) from the campaign's latest beam update, else the manifest's."""
    rows = [r for r in store.read("beam_updates").to_pylist() if r["campaign"] == campaign]
    if rows:
        return float(max(rows, key=lambda r: r["created_at"])["EI_Nm2"])
    if manifest.bridge.EI_Nm2 is not None:
        return float(manifest.bridge.EI_Nm2)
    raise InputError(
        f"campaign {campaign!r} has no EI: run ballast oma and ballast update-beam, "
        "or give [bridge] EI_Nm2 in campaign.toml"
    )


def find_passage(manifest, campaign: str, passage_id: str):
    """The manifest's passage entry, or a clear error listing the passages."""
    passages = {p.id: p for p in manifest.passages}
    if passage_id not in passages:
        raise InputError(
            f"campaign {campaign!r} has no passage {passage_id!r}; passages: {sorted(passages)}"
        )
    return passages[passage_id]


def read_record(store: Store, campaign: str, manifest, passage) -> PassageRecord:
    """The passage record from the store's laser table."""
    lasers = {x.id: x for x in manifest.lasers}
    t = store.read(
        "laser",
        filters=(pc.field("campaign") == campaign) & pc.field("source").isin(passage.laser_files),
    )
    if t.num_rows == 0:
        raise InputError(f"passage {passage.id!r} has no laser samples in the store")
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

    def __init__(self, store: Store, campaign: str, passage_id: str, model_path: Path) -> None:
        self.store = store
        self.campaign = campaign
        self.manifest = campaign_manifest(store, campaign)
        self.passage = find_passage(self.manifest, campaign, passage_id)
        self.version: ModelVersion = load_model_version(model_path)
        self.record = read_record(store, campaign, self.manifest, self.passage)
        case = passage_case(store, campaign, self.manifest, self.passage, (self.record.x_m,))
        self.model: Model = self.version.build(case)

    def provenance(self) -> dict:
        """The provenance columns of a result row."""
        return {
            "run_id": uuid.uuid4().hex[:12],
            "campaign": self.campaign,
            "passage": self.passage.id,
            "model_version": self.version.version_id,
            "input_hash": latest_ingest(self.store, self.campaign)["input_hash"],
            "code_version": code_version(),
            "created_at": datetime.now(UTC),
        }

    def latest_calibration(self) -> dict[str, float] | None:
        """Parameter values of this version's latest calibration on this passage."""
        return latest_calibration(self.store, self.campaign, self.passage.id, self.version)

    def figure_path(self, kind: str) -> Path:
        """``<store>/figures/<campaign>/<passage>-<version>-<kind>.png``."""
        name = f"{self.passage.id}-{self.version.version_id[:12]}-{kind}.png"
        return self.store.root / "figures" / self.campaign / name


def latest_calibration_params(
    store: Store, campaign: str, passage_id: str, version_id: str
) -> dict[str, dict] | None:
    """The ``params`` of a version's latest calibration on a passage (``{key: {value, std,
    ...}}``), or ``None``."""
    rows = [
        r
        for r in store.read("calibrations").to_pylist()
        if r["campaign"] == campaign
        and r["passage"] == passage_id
        and r["model_version"] == version_id
    ]
    if not rows:
        return None
    return json.loads(max(rows, key=lambda r: r["created_at"])["params"])


def latest_calibration(
    store: Store, campaign: str, passage_id: str, version: ModelVersion
) -> dict[str, float] | None:
    """Parameter values of a version's latest calibration on a passage, or ``None``."""
    params = latest_calibration_params(store, campaign, passage_id, version.version_id)
    return None if params is None else {k: v["value"] for k, v in params.items()}

"""The loop on the track reference set (tests/track_reference/data: the rail continuous onto the
approaches, real axles, non-Rayleigh damping, 1/f laser wander; made by a code that shares
nothing with ours), run as a user runs it: the campaign folder ingested into a store, the
modes identified and the beam updated where the campaign has ambient records, then the
product's loop (:func:`pipeline.diagnosis.loop.diagnose_until_done`) from the tutorial's base
model (``[base] EI_Nm2 = { fit = true }``, EI from beam updating), with the structure's own
evidence (:func:`stages.passages.structure_evidence`)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.diagnosis.loop import Round, diagnose_until_done, version_from_text
from pipeline.physics.model import BridgeCase
from pipeline.signal.passage import PassageRecord
from stages.beam import update_beam
from stages.ingest import ingest
from stages.jobs import beam_EI, read_record
from stages.modes import identify
from stages.passages import structure_evidence
from storage.delta import Store
from storage.raw import campaign_manifest

DATA = Path(__file__).resolve().parents[1] / "track_reference" / "data"
#: Where the loop starts EI when the campaign has no ambient record (the truth is 1.3068e11):
#: about what beam updating gives.
EI_START = 1.30e11
BASE_TOML = 'name = "base"\n[base]\nEI_Nm2 = { fit = true }\n'


@dataclass
class TrackCase:
    """One case of the track set, read through the store as a user's campaign."""

    name: str
    truth: dict
    record: PassageRecord
    case: BridgeCase
    evidence: dict = field(default_factory=dict)
    beam: dict = field(default_factory=dict)

    @property
    def hidden(self) -> list[str]:
        return list(self.truth["hidden_effects"])

    @property
    def true_values(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.truth["params"].items()}


def cases() -> list[str]:
    """The committed cases, by name."""
    return sorted(p.name for p in DATA.iterdir() if (p / "truth.json").is_file())


def open_case(name: str, store_dir: Path) -> TrackCase:
    """Ingest the case's campaign into a store at ``store_dir``; identify the modes and update
    the beam when it has accelerometer records."""
    folder = DATA / name
    truth = json.loads((folder / "truth.json").read_text())
    store = Store(str(store_dir))
    result = ingest(store, folder / "campaign")
    campaign = result.campaign.manifest.campaign.id
    manifest = campaign_manifest(store, campaign)
    beam, evidence = {}, {}
    if (folder / "campaign" / "accel").is_dir():
        identify(store, campaign)
        beam = update_beam(store, campaign).as_json()
        evidence = structure_evidence(store, campaign, manifest)
    passage = manifest.passages[0]
    record = read_record(store, campaign, manifest, passage)
    ei = beam_EI(store, campaign, manifest) if beam else EI_START
    case = BridgeCase.for_passage(manifest, passage.id, ei, (record.x_m,))
    return TrackCase(name, truth, record, case, evidence, beam)


def run_loop(
    tc: TrackCase,
    folder: Path,
    *,
    time_varying: bool = True,
    max_rounds: int = 4,
    workers: int = 1,
) -> tuple[list[Round], float]:
    """The product's loop from the tutorial's base model; the rounds and the seconds it took."""
    version = version_from_text(BASE_TOML, folder / "base.toml")

    def child_path(parent, effect: str) -> Path:
        return folder / f"{parent.name or 'model'}+{effect}.toml"

    t0 = time.perf_counter()
    rounds = diagnose_until_done(
        version,
        tc.case,
        tc.record,
        child_path=child_path,
        identify=False,
        time_varying=time_varying,
        max_rounds=max_rounds,
        evidence=tc.evidence,
        workers=workers,
    )
    return rounds, time.perf_counter() - t0


def summary(tc: TrackCase, rounds: list[Round], seconds: float) -> dict:
    """What a results table needs: verdicts, errors over the floor, fitted values beside the
    truth's, and the time."""
    last = rounds[-1]
    truth = tc.true_values
    fitted = {k: last.calibration.values[k] for k in last.calibration.fitted}
    return {
        "case": tc.name,
        "hidden": tc.hidden,
        "verdicts": [r.diagnosis.verdict for r in rounds],
        "ratios": [r.diagnosis.error / r.diagnosis.noise_floor for r in rounds],
        "fitted": fitted,
        "truth": {k: truth[k] for k in fitted if k in truth},
        "evidence": tc.evidence,
        "seconds": seconds,
    }

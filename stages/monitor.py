"""The monitoring stage: every campaign of one structure in the store, compared
(``ballast monitor``; docs/monitoring.md).

Per campaign it reads the manifest of the latest ingest (``[campaign] structure``, ``date``,
``deck_temperature_C``) and the latest identification's bending modes, renumbers them by their
shapes (:func:`pipeline.monitoring.estimates.track_modes`), redoes beam updating on them
(:func:`stages.beam.update_beam_from_modes`, the same pure function ``update-beam`` runs; where
the identification numbered a spurious pole in a mode's place, the campaign's notes say so and
its EI and supports finding differ from those ``update-beam`` wrote), and hands the estimates
to :func:`pipeline.monitoring.compare.compare_campaigns`. Where both campaigns of a pair
(consecutive, or against the first) have a passage in the store (their manifests' first
passage, by id), the earlier campaign's beam is aligned on both passages
(:func:`pipeline.monitoring.passages.passage_evidence`) and the pair's notes say whether the
passage agrees with the modes. The ``changes`` rows carry the provenance of every campaign
compared (their identifications' input hashes, hashed together with the settings).
"""

from __future__ import annotations

import hashlib
import json
import uuid
from dataclasses import asdict, dataclass

from pipeline.monitoring.compare import ALPHA, Monitoring, PairResult, compare_campaigns
from pipeline.monitoring.estimates import (
    NAMED,
    CampaignEstimate,
    Value,
    campaign_estimate,
    pinned_ei_value,
    track_modes,
)
from pipeline.monitoring.passages import Passage, passage_evidence
from pipeline.signal.passage import PassageError
from stages.beam import ModeMismatch, update_beam_from_modes
from stages.errors import StageInputError
from stages.jobs import read_record
from storage.delta import Store
from storage.raw import NotInStore, campaign_manifest
from storage.results import identified_bending, result_rows


@dataclass(frozen=True)
class MonitorSettings:
    """How campaigns are compared.

    Parameters
    ----------
    alpha : float
        Family-wise false-alarm level per pair of campaigns, over the named parameters.
    temperature : bool
        Fit the temperature trend where the manifests give the deck's temperature.
    passages : bool
        Add the passage evidence of each pair whose campaigns both have a passage
        (two local fits a pair, seconds each).
    """

    alpha: float = ALPHA
    temperature: bool = True
    passages: bool = True


@dataclass
class MonitorResult:
    """What the stage gives: the structure, its comparison and the rows written."""

    structure: str
    monitoring: Monitoring
    rows_written: int
    input_hash: str

    def as_json(self) -> dict:
        """The ``ballast monitor --json`` object."""
        return {"structure": self.structure, **self.monitoring.as_json()}


def structure_campaigns(store: Store, structure: str) -> list[tuple[str, object]]:
    """The campaigns whose latest ingest's manifest names ``structure``, as
    ``(campaign id, manifest)`` in time order (by ``date``; undated ones last, by id)."""
    runs = [r for r in store.read("runs").to_pylist() if r["stage"] == "ingest"]
    found = []
    for cid in sorted({r["campaign"] for r in runs}):
        manifest = campaign_manifest(store, cid)
        if manifest.campaign.structure == structure:
            found.append((cid, manifest))
    return sorted(found, key=lambda cm: (cm[1].campaign.date is None, cm[1].campaign.date, cm[0]))


def _known_structures(store: Store) -> list[str]:
    runs = [r for r in store.read("runs").to_pylist() if r["stage"] == "ingest"]
    ids = {r["campaign"] for r in runs}
    return sorted({campaign_manifest(store, c).campaign.structure for c in ids})


def _estimate(store: Store, cid: str, manifest) -> CampaignEstimate:
    from pipeline.physics.assembly import Beam

    latest, identified = identified_bending(store, cid)
    x_by_id = {a.id: a.x_m for a in manifest.accelerometers}
    bending, notes = track_modes(identified, x_by_id, manifest.bridge.span_m)
    stage = update_beam_from_modes(manifest, bending or identified, cid)
    b, info = manifest.bridge, manifest.campaign
    est = campaign_estimate(
        cid,
        bending,
        supports=stage.supports.verdict,
        pinned_EI=_pinned_ei(stage.update, bending),
        span_m=b.span_m,
        mass_kg_m=b.mass_per_length_kg_m,
        track=Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None,
        date=None if info.date is None else info.date.isoformat(),
        temperature_C=info.deck_temperature_C,
        input_hash=latest,
    )
    est.notes += notes
    return est


def _pinned_ei(update, bending: list[dict]) -> Value:
    used = [next(m for m in bending if m["order"] == n) for n in update.modes_used]
    return pinned_ei_value(
        update.EI_Nm2,
        update.EI_std_Nm2,
        [m["f_Hz"] for m in used],
        [m["f_std_Hz"] for m in used],
        update.residuals,
    )


def _passage(store: Store, cid: str, manifest) -> Passage | str:
    """The campaign's first passage (by id) with its record, or why there is none."""
    if not manifest.passages:
        return f"{cid} has no passage in its manifest"
    passage = min(manifest.passages, key=lambda p: p.id)
    try:
        record = read_record(store, cid, manifest, passage)
    except (NotInStore, PassageError) as exc:
        return f"{cid}'s passage {passage.id}: {exc}"
    return Passage(cid, passage.id, manifest, record)


def add_passage_evidence(store: Store, found: list, estimates: list, mon: Monitoring) -> None:
    """Each pair's passage evidence and its note (or why there is none)."""
    passages = {cid: _passage(store, cid, m) for cid, m in found}
    by_id = {e.campaign_id: e for e in estimates}
    for pair in mon.pairs:
        own, new = passages[pair.before], passages[pair.after]
        missing = [x for x in (own, new) if isinstance(x, str)]
        if missing:
            pair.notes.append("no passage evidence: " + "; ".join(missing))
            continue
        pair.passage = passage_evidence(pair, by_id[pair.before], own, new)
        pair.notes.append(pair.passage.note(pair.changed))


def _input_hash(estimates: list[CampaignEstimate], settings: MonitorSettings) -> str:
    parts = [(e.campaign_id, e.input_hash) for e in estimates]
    text = json.dumps({"campaigns": parts, "settings": asdict(settings)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _rows(structure: str, pair: PairResult) -> list[dict]:
    common = {
        "campaign": pair.after,
        "structure": structure,
        "from_campaign": pair.before,
        "to_campaign": pair.after,
        "kind": pair.kind,
        "verdict": pair.verdict,
        "changed": json.dumps(pair.changed),
        "notes": json.dumps(pair.notes),
        "alpha": pair.alpha,
        "z_crit": pair.z_crit,
    }
    rows = [
        {
            **common,
            **{k: v for k, v in p.as_json().items() if k not in ("name",)},
            "param": p.name,
            "named": p.name in NAMED,
        }
        for p in pair.params + pair.evidence
    ]
    return rows + ([{**common, **_passage_row(pair.passage)}] if pair.passage else [])


PASSAGE_PARAM = "passage.excess_floors"
"""The ``changes`` row of a pair's passage evidence (docs/monitoring.md)."""


def _passage_row(ev) -> dict:
    """``before``/``after``: the earlier beam's error over the noise floor on its own passage and
    on the later one; ``delta``: the excess in floors, tested against one floor."""
    return {
        "param": PASSAGE_PARAM,
        "named": False,
        "unit": "noise floors",
        "before": ev.own.ratio,
        "after": ev.new.ratio,
        "delta": ev.excess,
        "delta_std": 1.0,
        "temperature_part": 0.0,
        "z": ev.excess,
        "real": ev.changed,
    }


def write_changes(store: Store, result: MonitorResult, run_id: str) -> int:
    """Write the ``changes`` rows (one per pair and parameter); returns the rows written."""
    rows = [r for p in result.monitoring.pairs for r in _rows(result.structure, p)]
    if not rows:
        return 0
    table = result_rows(  # each row's campaign is its pair's later one (_rows)
        "changes", rows, run_id=run_id, campaign=result.structure, input_hash=result.input_hash
    )
    return store.merge("changes", table)


def monitor(
    store: Store,
    structure: str,
    settings: MonitorSettings = MonitorSettings(),
    *,
    run_id: str | None = None,
) -> MonitorResult:
    """Compare every campaign of ``structure`` in the store and write the ``changes`` rows.

    Raises
    ------
    StageInputError
        No campaign of that structure, or one without identified bending modes (run
        ``ballast oma``) or without a mode to fit the beam to.
    """
    run_id = run_id or uuid.uuid4().hex[:12]
    found = structure_campaigns(store, structure)
    if not found:
        known = _known_structures(store)
        raise StageInputError(
            f"no campaign of structure {structure!r} in {store.root} "
            f"([campaign] structure in campaign.toml; structures there: {known or 'none'})"
        )
    try:
        estimates = [_estimate(store, cid, m) for cid, m in found]
    except (NotInStore, ModeMismatch) as exc:
        raise StageInputError(str(exc)) from None
    mon = compare_campaigns(estimates, alpha=settings.alpha, temperature=settings.temperature)
    if settings.passages:
        add_passage_evidence(store, found, estimates, mon)
    result = MonitorResult(structure, mon, 0, _input_hash(estimates, settings))
    result.rows_written = write_changes(store, result, run_id)
    return result

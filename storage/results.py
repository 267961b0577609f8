"""The identification and beam-updating stages between the store and the pipeline, for the
CLI and the flows alike: their inputs read from the store, their rows written back."""

from __future__ import annotations

import hashlib
import json
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np
import pyarrow as pa

from schemas.tables import RESULTS
from storage.delta import Store
from storage.raw import NotInStore, accel_records, campaign_manifest, code_version, latest_ingest


def result_rows(
    table: str, rows: list[dict], *, run_id: str, campaign: str, input_hash: str
) -> pa.Table:
    """Campaign-level result rows (no passage, no model version) with their provenance."""
    prov = {
        "run_id": run_id,
        "campaign": campaign,
        "passage": None,
        "model_version": None,
        "input_hash": input_hash,
        "code_version": code_version(),
        "created_at": datetime.now(UTC),
    }
    return pa.Table.from_pylist([{**prov, **r} for r in rows], schema=RESULTS[table])


def settings_hash(ingest_hash: str, settings: dict) -> str:
    """The input hash of a stage: the ingest's input hash and the stage's settings."""
    return hashlib.sha256((ingest_hash + json.dumps(settings, sort_keys=True)).encode()).hexdigest()


@dataclass
class OMAInput:
    """What identification reads: the vertical accelerometers' records and their positions."""

    sensors: list
    y: np.ndarray
    fs: float
    delays_s: np.ndarray
    ingest_hash: str

    @property
    def ids(self) -> list[str]:
        """Sensor ids, in the order of the rows of ``y``."""
        return [a.id for a in self.sensors]

    @property
    def y_m(self) -> np.ndarray:
        """Transverse positions (m) of the sensors."""
        return np.array([a.y_m for a in self.sensors])


def oma_input(store: Store, campaign: str) -> OMAInput:
    """The campaign's vertical accelerometer records from the store."""
    manifest = campaign_manifest(store, campaign)
    ingest = latest_ingest(store, campaign)
    sensors = [a for a in manifest.accelerometers if a.direction == "z"]
    y, fs, delays = accel_records(store, campaign, [a.id for a in sensors])
    return OMAInput(sensors, y, fs, delays, ingest["input_hash"])


def write_modes(
    store: Store, campaign: str, result, ingest_hash: str, run_id: str | None = None
) -> tuple[str, list[dict]]:
    """Write the ``poles`` and ``modes`` rows of an identification.

    Returns the stage's input hash (ingest and settings) and the modes as JSON.
    """
    run_id = run_id or uuid.uuid4().hex[:12]
    input_hash = settings_hash(ingest_hash, result.settings)
    modes = result.modes_json()
    store.merge(
        "poles",
        result_rows(
            "poles", result.pole_rows(), run_id=run_id, campaign=campaign, input_hash=input_hash
        ),
    )
    rows = [
        {
            "mode_id": k,
            "f_Hz": m["f_Hz"],
            "f_std_Hz": m["f_std_Hz"],
            "zeta": m["zeta"],
            "zeta_std": m["zeta_std"],
            "kind": m["kind"],
            "order": m["order"],
            "mpc": m["mpc"],
            "shape": json.dumps(m["shape"]),
        }
        for k, m in enumerate(modes)
    ]
    store.merge(
        "modes", result_rows("modes", rows, run_id=run_id, campaign=campaign, input_hash=input_hash)
    )
    return input_hash, modes


def identified_bending(
    store: Store, campaign: str, orders: list[int] | None = None
) -> tuple[str, list[dict]]:
    """The bending modes of the campaign's latest identification (``orders``: only these).

    Returns that identification's input hash and its bending ``modes`` rows by order.
    """
    mine = [m for m in store.read("modes").to_pylist() if m["campaign"] == campaign]
    if not mine:
        raise NotInStore(f"campaign {campaign!r} has no identified modes; run ballast oma first")
    latest = max(mine, key=lambda m: m["created_at"])["input_hash"]
    bending = sorted(
        (m for m in mine if m["input_hash"] == latest and m["kind"] == "bending"),
        key=lambda m: m["order"],
    )
    if orders:
        bending = [m for m in bending if m["order"] in orders]
    if not bending:
        raise NotInStore(f"campaign {campaign!r}: no bending mode to update the beam with")
    return latest, bending


class ModeMismatch(ValueError):
    """No identified bending mode is the pinned beam's mode of its order: nothing to fit EI to."""


@dataclass
class BeamStage:
    """What beam updating gives (:func:`update_beam_from_modes`).

    Attributes
    ----------
    update : BeamUpdate
        EI fitted to the modes consistent with the pinned beam.
    macs : list of float
        MACs of the used modes' shapes against the sines, aligned with ``update.modes_used``.
    supports : SupportAssessment
        Every identified mode's check and what they say about the supports.
    findings : list of Finding
        QA/updating findings (modes left out, support conditions); none for pinned supports.
    f_exp_Hz : list of float
        The used modes' identified frequencies (Hz).
    """

    update: object
    macs: list[float]
    supports: object
    findings: list
    f_exp_Hz: list[float]


def _mode_shapes(manifest, bending: list[dict]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each mode's shape at the manifest's accelerometers and their positions x (m)."""
    sensors = {a.id: a for a in manifest.accelerometers}
    shapes, xs = [], []
    for m in bending:
        shape = json.loads(m["shape"])
        ids = [k for k in shape if k in sensors]
        shapes.append(np.array([shape[k] for k in ids]))
        xs.append(np.array([sensors[k].x_m for k in ids]))
    return shapes, xs


def update_beam_from_modes(manifest, bending: list[dict], campaign: str = "") -> BeamStage:
    """Beam updating from identified bending ``modes`` rows.

    The modes whose shape is not the pinned beam's mode of their order (MAC below
    :data:`pipeline.updating.beam.MAC_MIN`) are left out with a finding that says whether they
    are that mode of a beam whose supports are not pinned or not a mode of the beam at all (a
    short ambient record can miss a mode and number the next in its place); when ``f2 / f1``
    departs from the pinned beam's, EI comes from mode 1 alone (:mod:`pipeline.updating.supports`).
    Raises :class:`ModeMismatch` when no mode is left.
    """
    from pipeline.physics.assembly import Beam
    from pipeline.updating.supports import assess_supports, support_findings

    b = manifest.bridge
    track = Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None
    stds = [m["f_std_Hz"] for m in bending]
    f_std = stds if all(np.isfinite(stds)) else None
    shapes, xs = _mode_shapes(manifest, bending)
    supports = assess_supports(
        [m["order"] for m in bending],
        [m["f_Hz"] for m in bending],
        shapes,
        xs,
        span_m=b.span_m,
        mass_kg_m=b.mass_per_length_kg_m,
        f_std_Hz=f_std,
        track=track,
    )
    use = supports.use()
    if not use:
        lines = "; ".join(f.message for f in support_findings(supports, float("nan"), []))
        raise ModeMismatch(f"campaign {campaign!r}: no mode to fit EI to: {lines}")
    update = _pinned_update(bending, use, f_std, b, track)
    return BeamStage(
        update=update,
        macs=[supports.checks[i].mac_pinned for i in use],
        supports=supports,
        findings=support_findings(supports, update.EI_Nm2, update.modes_used),
        f_exp_Hz=[bending[i]["f_Hz"] for i in use],
    )


def _pinned_update(bending: list[dict], use: list[int], f_std, bridge, track):
    """The pinned beam's EI from the modes ``use`` (indices into ``bending``)."""
    from pipeline.updating.beam import update_beam

    return update_beam(
        [bending[i]["f_Hz"] for i in use],
        span_m=bridge.span_m,
        mass_kg_m=bridge.mass_per_length_kg_m,
        modes=[bending[i]["order"] for i in use],
        f_std_Hz=None if f_std is None else [f_std[i] for i in use],
        track=track,
    )


def beam_update_stage(
    store: Store, campaign: str, modes: list[int] | None = None, run_id: str | None = None
) -> tuple[str, BeamStage]:
    """The update-beam stage, for the CLI and the flows alike: reads the campaign's latest
    bending modes (``modes``: only these orders), fits the beam, writes the ``beam_updates`` row
    and the findings' ``qa`` rows (provenance: the identification's input hash).

    Returns that input hash and the :class:`BeamStage`. Raises ``NotInStore`` or
    :class:`ModeMismatch`.
    """
    run_id = run_id or uuid.uuid4().hex[:12]
    manifest = campaign_manifest(store, campaign)
    latest, bending = identified_bending(store, campaign, modes)
    stage = update_beam_from_modes(manifest, bending, campaign)
    write_beam_update(store, campaign, stage.update, stage.macs, latest, run_id)
    write_beam_findings(store, campaign, stage.findings, latest, run_id)
    return latest, stage


def write_beam_findings(
    store: Store, campaign: str, findings: list, input_hash: str, run_id: str | None
) -> int:
    """Write the beam updating's findings as ``qa`` rows; returns the rows written."""
    if not findings:
        return 0
    return store.merge(
        "qa",
        result_rows(
            "qa",
            [f.as_dict() for f in findings],
            run_id=run_id or uuid.uuid4().hex[:12],
            campaign=campaign,
            input_hash=input_hash,
        ),
    )


def write_beam_update(
    store: Store, campaign: str, update, macs: list[float], input_hash: str, run_id: str | None
) -> int:
    """Write the ``beam_updates`` row; returns the rows written (0: already there)."""
    return store.merge(
        "beam_updates",
        result_rows(
            "beam_updates",
            [
                {
                    "EI_Nm2": update.EI_Nm2,
                    "EI_std_Nm2": update.EI_std_Nm2,
                    "f_theo_Hz": json.dumps(update.f_theo_Hz),
                    "mac": json.dumps(macs),
                    "modes_used": json.dumps(update.modes_used),
                }
            ],
            run_id=run_id or uuid.uuid4().hex[:12],
            campaign=campaign,
            input_hash=input_hash,
        ),
    )

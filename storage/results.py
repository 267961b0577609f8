"""The identification's and beam updating's tables: their inputs read from the store, their
rows written back (the stages themselves are in stages/modes.py and stages/beam.py)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from storage.delta import Store
from storage.raw import NotInStore, accel_records, campaign_manifest, latest_ingest
from storage.rows import Provenance, latest_run, result_table


def result_rows(
    table: str, rows: list[dict], *, run_id: str | None, campaign: str, input_hash: str
) -> pa.Table:
    """Campaign-level result rows (no passage, no model version) with their provenance
    (:func:`storage.rows.result_table`)."""
    prov = Provenance.of(campaign=campaign, input_hash=input_hash, run_id=run_id)
    return result_table(table, rows, prov)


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
    input_hash = settings_hash(ingest_hash, result.settings)
    prov = Provenance.of(campaign=campaign, input_hash=input_hash, run_id=run_id)
    modes = result.modes_json()
    store.merge("poles", result_table("poles", result.pole_rows(), prov))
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
    store.merge("modes", result_table("modes", rows, prov))
    return input_hash, modes


def identified_bending(
    store: Store, campaign: str, orders: list[int] | None = None
) -> tuple[str, list[dict]]:
    """The bending modes of the campaign's latest identification (``orders``: only these).

    Returns that identification's input hash and its bending ``modes`` rows by order.
    """
    run = latest_run(store, "modes", campaign)
    if not run:
        raise NotInStore(f"campaign {campaign!r} has no identified modes; run ballast oma first")
    latest = run[0]["input_hash"]
    bending = sorted((m for m in run if m["kind"] == "bending"), key=lambda m: m["order"])
    if orders:
        bending = [m for m in bending if m["order"] in orders]
    if not bending:
        raise NotInStore(f"campaign {campaign!r}: no bending mode to update the beam with")
    return latest, bending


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
            run_id=run_id,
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
            run_id=run_id,
            campaign=campaign,
            input_hash=input_hash,
        ),
    )

"""The series' campaigns through the product: ingest, modes, beam updating (shared by the
monitoring tests)."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.monitoring.estimates import COMPLIANCE, EI, ZETA
from stages.beam import update_beam
from stages.ingest import ingest
from stages.modes import identify
from storage.delta import Store
from tests.track_reference import series

DATA = series.ROOT


def process(store: Store, folders: list[Path], *, beam: bool = True) -> list[str]:
    """Ingest each campaign folder, identify its modes and update its beam; the ids."""
    ids = []
    for folder in folders:
        cid = ingest(store, folder).campaign.id
        identify(store, cid)
        if beam:
            update_beam(store, cid)
        ids.append(cid)
    return ids


def truth(name: str, root: Path = DATA) -> dict:
    return json.loads((root / name / "truth.json").read_text())


def structural_changes(a: dict, b: dict) -> list[str]:
    """The named parameters whose true value differs between two truth files, temperature
    aside (the deck's EI at the reference temperature)."""
    pa, pb = a["physics"], b["physics"]
    out = []
    if abs(pb["deck_EI_at_T_ref_Nm2"] / pa["deck_EI_at_T_ref_Nm2"] - 1) > 1e-6:
        out.append(EI)
    if a["params"][COMPLIANCE] != b["params"][COMPLIANCE]:
        out.append(COMPLIANCE)
    if a["params"][ZETA] != b["params"][ZETA]:
        out.append(ZETA)
    return out

"""One structure over the years: a series of ambient campaigns of the track reference span with
known changes between them (issue 24), from the independent FE code :mod:`.fe` and the ambient
writer of :mod:`.generate` (nothing from the product is imported).

    python -m tests.track_reference.series                  # the committed series
    python -m tests.track_reference.series --pairs DIR -n 10  # unchanged pairs, seeds 0..9

Each campaign goes to ``tests/track_reference/series_data/<name>/``: ``campaign/``
(``campaign.toml`` with ``[campaign] structure``, ``date`` and ``deck_temperature_C``;
``accel/BRC1.mseed``, ``BRC2.mseed``: 10 minutes of ambient record) and ``truth.json``.

The deck's temperature changes its stiffness by the law :func:`deck_EI`
(``EI(T) = EI_ref (1 + ALPHA_PER_K (T - T_REF_C))``, a stand-in for the seasonal stiffening of
concrete and asphalt: frequencies move by about ``ALPHA_PER_K / 2`` per kelvin, 1.5 % over
10 K); the bearings and the damping do not depend on it.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from tests.track_reference import fe, generate

ROOT = Path(__file__).resolve().parent / "series_data"
STRUCTURE_ID = "track-reference-series"
EI_REF_NM2 = fe.Structure().deck_EI_Nm2
T_REF_C = 10.0
ALPHA_PER_K = -3.0e-3
"""Relative change of the deck's EI per kelvin (1/K)."""
BEARING_K_N_M = 1.0e10
"""Per support, when the bearings have softened (c2)."""
ZETA_BASE = 0.01
ZETA_CHANGED = 0.025


def deck_EI(temperature_C: float, EI_ref_Nm2: float = EI_REF_NM2) -> float:
    """The deck's EI (N m^2) at ``temperature_C`` (degrees C), ``EI_ref_Nm2`` at T_REF_C."""
    return EI_ref_Nm2 * (1.0 + ALPHA_PER_K * (temperature_C - T_REF_C))


@dataclass(frozen=True)
class Campaign:
    """One campaign of the series: the structure's state, the day and the noise seed."""

    name: str
    date: str
    temperature_C: float | None
    seed: int
    EI_ref_Nm2: float = EI_REF_NM2  # the deck's at T_REF_C (damage lowers it)
    bearing_k_N_m: float = math.inf
    zeta1: float = ZETA_BASE
    changes: tuple[str, ...] = ()  # structural, against the previous campaign
    note: str = ""
    structure_id: str = STRUCTURE_ID

    @property
    def EI_Nm2(self) -> float:
        """The deck's EI on the day (N m^2)."""
        t = T_REF_C if self.temperature_C is None else self.temperature_C
        return deck_EI(t, self.EI_ref_Nm2)

    def structure(self) -> fe.Structure:
        z = self.zeta1
        return replace(
            generate.STRUCTURE,
            deck_EI_Nm2=self.EI_Nm2,
            bearing_k_N_m=self.bearing_k_N_m,
            zeta_modes=(z, 1.25 * z),
            zeta_rest=1.5 * z,
        )


def _series() -> list[Campaign]:
    damaged = 0.93 * EI_REF_NM2
    return [
        Campaign("c0", "2021-05-12", 10.0, 200, note="baseline: pinned, zeta 1 %"),
        Campaign("c1", "2022-05-10", 14.0, 201, note="nothing changed (other day, other noise)"),
        Campaign(
            "c2",
            "2023-05-16",
            7.0,
            202,
            bearing_k_N_m=BEARING_K_N_M,
            changes=("elastic_bearings",),
            note="the bearings soften: pinned -> 1e10 N/m per support",
        ),
        Campaign(
            "c3",
            "2024-05-14",
            12.0,
            203,
            EI_ref_Nm2=damaged,
            changes=("base.EI_Nm2", "elastic_bearings"),
            note="the deck loses 7 % of its EI; the bearings are repaired (pinned)",
        ),
        Campaign(
            "c4",
            "2025-05-13",
            16.0,
            204,
            EI_ref_Nm2=damaged,
            zeta1=ZETA_CHANGED,
            changes=("bridge_damping",),
            note="damping 1 % -> 2.5 %",
        ),
        Campaign(
            "c5",
            "2026-08-04",
            30.0,
            205,
            EI_ref_Nm2=damaged,
            zeta1=ZETA_CHANGED,
            note="a hot day (+14 K), nothing else",
        ),
    ]


SERIES = _series()


def unchanged_pair(k: int) -> tuple[Campaign, Campaign]:
    """Two campaigns of the baseline state (structure ``series-pair-<k>``), no temperature
    given, noise seeds ``1000 + 2k`` and ``1001 + 2k``: nothing changed between them."""
    base = replace(
        SERIES[0], temperature_C=None, note="unchanged pair", structure_id=f"series-pair-{k:02d}"
    )
    a = replace(base, name=f"s{k:02d}a", seed=1000 + 2 * k)
    b = replace(base, name=f"s{k:02d}b", date="2022-05-10", seed=1001 + 2 * k)
    return a, b


def campaign_id(c: Campaign) -> str:
    return f"series-{c.name}"


def write_manifest(path: Path, c: Campaign) -> None:
    """campaign.toml by string formatting: ambient accelerometers only."""
    lines = [
        "[campaign]",
        f'id = "{campaign_id(c)}"',
        f'structure = "{c.structure_id}"',
        'timezone = "Europe/Rome"',
        f'date = "{c.date}"',
    ]
    if c.temperature_C is not None:
        lines.append(f"deck_temperature_C = {c.temperature_C}")
    s = generate.STRUCTURE
    lines += [
        "",
        "[bridge]",
        f"span_m = {s.span_m}",
        f"mass_per_length_kg_m = {s.deck_mass_kg_m}",
        "",
        "[bridge.track]  # two UIC60 rails",
        f"mass_per_length_kg_m = {s.rail_mass_kg_m}",
        f"EI_Nm2 = {s.rail_EI_Nm2:.6g}",
        "",
    ]
    for a in generate.accel_sensors():
        lines += [
            "[[accelerometers]]",
            f'id = "{a["id"]}"',
            f'nslc = "{a["nslc"]}"',
            f"x_m = {a['x_m']}",
            f"y_m = {a['y_m']}",
            'direction = "z"',
            f"sensitivity_counts_per_ms2 = {generate.ACCEL_COUNTS_PER_MS2}",
            "",
        ]
    path.write_text("\n".join(lines), encoding="utf-8")


def truth(c: Campaign, amb: dict) -> dict:
    k = c.bearing_k_N_m
    return {
        "campaign": campaign_id(c),
        "name": c.name,
        "structure": c.structure_id,
        "date": c.date,
        "deck_temperature_C": c.temperature_C,
        "seed": c.seed,
        "note": c.note,
        "changes_from_previous": list(c.changes),
        "params": {
            "base.EI_Nm2": c.EI_Nm2,
            "elastic_bearings.compliance_m_N": 0.0 if math.isinf(k) else 1.0 / k,
            "bridge_damping.zeta": c.zeta1,
        },
        "physics": {
            "deck_EI_Nm2": c.EI_Nm2,
            "deck_EI_at_T_ref_Nm2": c.EI_ref_Nm2,
            "bearing_k_N_m_per_support": None if math.isinf(k) else k,
            "deck_damping": {
                "kind": "modal (deck alone on its bearings)",
                "zeta_mode1": c.zeta1,
                "zeta_mode2": 1.25 * c.zeta1,
                "zeta_higher": 1.5 * c.zeta1,
            },
            "temperature_law": {
                "EI": "EI_ref (1 + alpha (T - T_ref))",
                "alpha_per_K": ALPHA_PER_K,
                "T_ref_C": T_REF_C,
            },
            "rail_EI_Nm2": generate.STRUCTURE.rail_EI_Nm2,
            "rail_mass_kg_m": generate.STRUCTURE.rail_mass_kg_m,
            "deck_mass_kg_m": generate.STRUCTURE.deck_mass_kg_m,
            "span_m": generate.STRUCTURE.span_m,
        },
        "ambient": amb,
    }


def write_campaign(c: Campaign, root: Path = ROOT) -> dict:
    """Write one campaign's folder and truth under ``root / c.name``; returns the truth."""
    folder = root / c.name
    accel = folder / "campaign" / "accel"
    accel.mkdir(parents=True, exist_ok=True)
    structure = c.structure()
    # generate.ambient reads only case.physics.structure() and writes BRC1/BRC2.mseed
    case = SimpleNamespace(physics=SimpleNamespace(structure=lambda: structure))
    amb = generate.ambient(case, np.random.default_rng(c.seed), accel)
    write_manifest(folder / "campaign" / "campaign.toml", c)
    tr = truth(c, amb)
    (folder / "truth.json").write_text(json.dumps(tr, indent=1) + "\n")
    return tr


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--pairs", type=Path, help="write unchanged pairs under this folder instead")
    ap.add_argument("-n", type=int, default=10, help="how many unchanged pairs")
    args = ap.parse_args(argv)
    t0 = time.time()
    todo = SERIES if args.pairs is None else [c for k in range(args.n) for c in unchanged_pair(k)]
    for c in todo:
        tr = write_campaign(c, args.pairs or ROOT)
        f = [round(m["f_Hz"], 4) for m in tr["ambient"]["modes"]]
        print(f"{c.name}: FE modes {f} Hz, EI {c.EI_Nm2:.5g}", flush=True)
    print(f"done in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()

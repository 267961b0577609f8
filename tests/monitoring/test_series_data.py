"""The committed series (tests/track_reference/series_data): independent of the product, small,
read by the product's ingest, and what the generator writes."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

from pipeline.ingest.campaign import read_campaign
from tests.track_reference import series

FORBIDDEN = ("pipeline", "stages", "storage", "schemas", "ballast", "tests.reference")


def test_the_generator_imports_nothing_from_the_product():
    tree = ast.parse(Path(series.__file__).read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
    assert not [m for m in names if m.split(".")[0] in FORBIDDEN or m.startswith(FORBIDDEN)]


def test_the_series_is_committed_and_small():
    files = [p for p in series.ROOT.rglob("*") if p.is_file()]
    assert {p.parent.parent.name for p in files if p.name == "campaign.toml"} == {
        c.name for c in series.SERIES
    }
    assert sum(p.stat().st_size for p in files) < 5_000_000


def test_every_campaign_reads_with_its_structure_date_and_temperature():
    for c in series.SERIES:
        m = read_campaign(series.ROOT / c.name / "campaign").manifest
        assert m.campaign.structure == series.STRUCTURE_ID
        assert m.campaign.date.isoformat() == c.date
        assert m.campaign.deck_temperature_C == c.temperature_C


def test_the_generator_still_writes_what_is_committed(tmp_path):
    c = series.SERIES[0]
    series.write_campaign(c, tmp_path)
    for rel in ("campaign/campaign.toml", "campaign/accel/BRC1.mseed", "campaign/accel/BRC2.mseed"):
        assert (tmp_path / c.name / rel).read_bytes() == (series.ROOT / c.name / rel).read_bytes()
    new = json.loads((tmp_path / c.name / "truth.json").read_text())
    old = json.loads((series.ROOT / c.name / "truth.json").read_text())
    # the FE's eigenvectors may differ in the last bits between BLAS builds and threads (a
    # shape's component at a node of the mode, 1e-10 of its unit peak, by 1e-10)
    assert _close(new, old)


def _close(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)
    return a == b

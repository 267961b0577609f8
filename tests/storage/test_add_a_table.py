"""Issue 26: a result table added from outside the package (docs/design.md, "Adding a
table"): declared with :func:`storage.rows.register_table`, its rows written with their
provenance by :func:`storage.rows.result_table` and :meth:`storage.delta.Store.merge`, read
back with :func:`storage.rows.latest`, its figure placed by :func:`storage.files.figure_path`
and written whole by :func:`storage.files.write_via_temporary`. Nothing in the package
names it."""

from __future__ import annotations

import pyarrow as pa
import pytest

from storage.delta import Store
from storage.files import figure_path, write_text_via_temporary
from storage.rows import Provenance, latest, latest_per, register_table, result_table

TABLE = "bearing_temperatures_test"
COLUMNS = [("bearing", pa.string()), ("temperature_C", pa.float64())]


@pytest.fixture
def store(tmp_path):
    register_table(TABLE, COLUMNS, ["campaign", "input_hash", "bearing"])
    yield Store(tmp_path)
    from schemas.tables import KEYS, RESULTS
    from storage.delta import TABLES

    for registry in (KEYS, RESULTS, TABLES):  # other tests see the package's tables only
        registry.pop(TABLE)


def write(store: Store, input_hash: str, temperatures: dict[str, float]) -> int:
    rows = [{"bearing": b, "temperature_C": t} for b, t in temperatures.items()]
    prov = Provenance.of(campaign="c1", input_hash=input_hash, run_id=None)
    return store.merge(TABLE, result_table(TABLE, rows, prov))


def test_a_table_from_outside_is_written_read_and_idempotent(store):
    assert latest(store, TABLE, "c1") is None
    assert write(store, "h1", {"north": 12.5, "south": 13.0}) == 2
    assert write(store, "h1", {"north": 12.5, "south": 13.0}) == 0  # the same rows again
    assert write(store, "h2", {"north": 14.0}) == 1
    row = latest(store, TABLE, "c1")
    assert row["temperature_C"] == 14.0 and row["code_version"] and len(row["run_id"]) == 12
    per = latest_per(store, TABLE, "c1", "bearing")
    assert {k: r["temperature_C"] for k, r in per.items()} == {("north",): 14.0, ("south",): 13.0}
    assert latest(store, TABLE, "c1", bearing="south")["input_hash"] == "h1"


def test_its_figure_follows_the_rule_and_a_clash_is_refused(store):
    out = figure_path(store, "c1", "bearings")
    out.parent.mkdir(parents=True)
    write_text_via_temporary(out, "not really a PNG")
    assert out.read_text() == "not really a PNG" and out.parent.name == "c1"
    with pytest.raises(ValueError, match="another schema"):
        register_table(TABLE, [("bearing", pa.string())], ["campaign"])

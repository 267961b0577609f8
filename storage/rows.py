"""Row queries every stage needs: a campaign's rows of a table, the latest of them.

Rows are the dictionaries of :meth:`storage.delta.Store.read` (``to_pylist``); every result
table carries ``campaign``, ``created_at`` and ``input_hash`` (storage/delta.py).
"""

from __future__ import annotations

from storage.delta import Store


def campaign_rows(store: Store, table: str, campaign: str) -> list[dict]:
    """Every row of ``table`` for ``campaign`` (empty when the table does not exist yet)."""
    return [r for r in store.read(table).to_pylist() if r["campaign"] == campaign]


def latest(rows: list[dict]) -> dict | None:
    """The most recently written row (``None`` for no rows)."""
    return max(rows, key=lambda r: r["created_at"]) if rows else None


def latest_run(rows: list[dict]) -> list[dict]:
    """The rows written with the latest row's ``input_hash``: one run's output (modes, poles)."""
    last = latest(rows)
    return [] if last is None else [r for r in rows if r["input_hash"] == last["input_hash"]]


def latest_per(rows: list[dict], *keys: str) -> dict[tuple, dict]:
    """The latest row for each value of ``keys`` (e.g. per passage and model version)."""
    out: dict[tuple, dict] = {}
    for r in sorted(rows, key=lambda r: r["created_at"]):
        out[tuple(r[k] for k in keys)] = r
    return out

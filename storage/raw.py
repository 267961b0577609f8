"""Writing an ingested campaign to the store: sample tables, QA rows and the run record."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa

from pipeline.ingest.campaign import Campaign
from storage.delta import Store, code_version
from storage.rows import Provenance, campaign_ids, latest, result_table

__all__ = ["NotInStore", "Store", "code_version", "latest_ingest", "write_campaign"]


def samples_table(campaign: Campaign, kind: str) -> pa.Table:
    """One Arrow table of every sample of one kind (``accel`` or ``laser``)."""
    streams = [s for s in campaign.streams if s.kind == kind]
    n = [len(s) for s in streams]

    def rep(values: list[str]) -> pa.Array:
        return pa.DictionaryArray.from_arrays(
            pa.array(np.repeat(np.arange(len(values), dtype=np.int32), n)), pa.array(values)
        ).cast(pa.string())

    if not streams:
        return pa.table({"campaign": pa.array([], pa.string())}).select([])
    return pa.table(
        {
            "campaign": rep([campaign.id] * len(streams)),
            "sensor_id": rep([s.sensor_id for s in streams]),
            "stream_id": rep([s.stream_id for s in streams]),
            "t_ns": np.concatenate([s.t_ns for s in streams]),
            "raw": np.concatenate([s.raw for s in streams]),
            "value": np.concatenate([s.value for s in streams]),
            "status": pa.array(np.concatenate([s.status for s in streams]), pa.string()),
            "source": rep([s.source for s in streams]),
            "input_hash": rep([campaign.input_hash] * len(streams)),
        }
    )


@dataclass
class IngestOutcome:
    """What an ingest wrote: the run id and, per table, whether it committed."""

    run_id: str
    written: dict[str, int] = field(default_factory=dict)
    previous_files: dict[str, str] | None = None


def write_campaign(
    store: Store,
    campaign: Campaign,
    run_id: str | None = None,
    renew: Callable[[], None] | None = None,
) -> IngestOutcome:
    """Write a read campaign: ``accel`` and ``laser`` rows, ``qa`` rows, a ``runs`` row.

    The samples are staged beside the previous ingest's, the ``runs`` row commits the ingest,
    and only then are the previous samples pruned: a crash at any point leaves the latest
    committed ingest whole (readers select its ``input_hash``), and a re-run completes.
    Idempotent: the same inputs again commit nothing. Old table versions stay readable.

    The caller holds the campaign's lease (:meth:`Store.lease`): two writers of one campaign
    would prune each other's staged samples. ``renew`` (the lease's) runs before every commit
    and raises when the lease was lost, so a writer that lost it commits nothing more.
    """
    renew = renew or (lambda: None)
    store.check("accel", "laser", "qa", "runs")
    prov = Provenance.of(campaign=campaign.id, input_hash=campaign.input_hash, run_id=run_id)
    outcome = IngestOutcome(prov.run_id)
    last = latest(store, "runs", campaign.id, stage="ingest")
    if last is not None:
        outcome.previous_files = {f["path"]: f["sha256"] for f in json.loads(last["files"])}
    tables = {kind: samples_table(campaign, kind) for kind in ("accel", "laser")}
    for kind, table in tables.items():
        renew()
        if table.num_columns and store.stage_campaign(kind, campaign.id, table):
            outcome.written[kind] = table.num_rows
    qa = [
        {k: q[k] for k in ("stream", "check", "value", "unit", "severity", "message")}
        for q in (f.as_dict() for f in campaign.findings)
    ]
    renew()
    outcome.written["qa"] = store.merge("qa", result_table("qa", qa, prov))
    outcome.written["runs"] = 0
    if last is None or last["input_hash"] != campaign.input_hash:
        renew()
        outcome.written["runs"] = store.merge(
            "runs", result_table("runs", [_run_row(campaign)], prov)
        )
    for kind, table in tables.items():
        store.prune_campaign(kind, campaign.id, campaign.input_hash if table.num_columns else None)
    return outcome


def _run_row(campaign: Campaign) -> dict:
    """The ``runs`` row's own columns of an ingest."""
    parameters = {
        "folder": str(campaign.folder),
        "manifest": campaign.manifest.model_dump(mode="json"),
    }
    return {
        "stage": "ingest",
        "status": "completed",
        "files": json.dumps([vars(f) for f in campaign.files]),
        "parameters": json.dumps(parameters),
    }


def latest_samples(store: Store, kind: str, campaign: str, *more) -> pa.Table:
    """A campaign's samples of its latest committed ingest (``more``: further filters).

    One ingest whole: a newer ingest that commits while we read prunes the rows of the one we
    chose, so the latest ``runs`` row is read again after the samples; when it changed, the
    read is redone for the newer ingest (whose samples were staged before its ``runs`` row).
    """
    import pyarrow.compute as pc

    chosen = latest_ingest(store, campaign)["input_hash"]
    for _ in range(10):
        where = (pc.field("campaign") == campaign) & (pc.field("input_hash") == chosen)
        for f in more:
            where = where & f
        rows = store.read(kind, filters=where)
        now = latest_ingest(store, campaign)["input_hash"]
        if now == chosen:
            return rows
        chosen = now
    return rows


def read_stream(store: Store, kind: str, campaign: str, sensor_id: str) -> dict[str, np.ndarray]:
    """A stream back as arrays (``t_ns``, ``raw``, ``value``, ``status``), in time order."""
    import pyarrow.compute as pc

    t = latest_samples(store, kind, campaign, pc.field("sensor_id") == sensor_id)
    if t.num_rows == 0:
        raise KeyError(f"no {kind} samples for sensor {sensor_id!r} of campaign {campaign!r}")
    t = t.sort_by("t_ns")
    return {c: t[c].to_numpy(zero_copy_only=False) for c in ("t_ns", "raw", "value", "status")}


class NotInStore(KeyError):
    """The store has nothing for the campaign asked for."""

    def __str__(self) -> str:
        return str(self.args[0])


def latest_ingest(store: Store, campaign: str) -> dict:
    """The campaign's most recent ingest run row."""
    row = latest(store, "runs", campaign, stage="ingest")
    if row is None:
        known = campaign_ids(store, "runs")
        raise NotInStore(
            f"campaign {campaign!r} has not been ingested into {store.root} "
            f"(campaigns there: {known or 'none'}); run ballast ingest first"
        )
    return row


def campaign_manifest(store: Store, campaign: str):
    """The manifest of the campaign's latest ingest."""
    from schemas.campaign import Manifest

    return Manifest.model_validate(
        json.loads(latest_ingest(store, campaign)["parameters"])["manifest"]
    )


def _refuse_non_finite(t: pa.Table, rows: np.ndarray, val: np.ndarray, sensor: str) -> None:
    """Refuse a sensor whose samples hold NaN or infinity (the QA error ``not_finite``),
    naming the file and the first such sample's UTC time.

    Raises
    ------
    ValueError
        Some of ``val[rows]`` are not finite.
    """
    bad = rows[~np.isfinite(val[rows])]
    if not len(bad):
        return
    first = bad[0]
    when = np.datetime64(int(t["t_ns"][int(first)].as_py()), "ns")
    raise ValueError(
        f"sensor {sensor!r}: {len(bad)} samples of {t['source'][int(first)].as_py()} are NaN or "
        f"infinite (QA error not_finite), the first at {when} UTC; identification needs "
        "finite records (re-export the file, or cut the record)"
    )


def accel_records(
    store: Store, campaign: str, sensor_ids: list[str]
) -> tuple[np.ndarray, float, np.ndarray]:
    """Accelerometer channels as one ``(n_ch, n)`` array on each channel's own sample times.

    Returns ``(y, fs, delays_s)``: channels start within one sample of each other after whole
    samples are dropped from the early ones; ``delays_s`` is what is left (the sub-sample chain
    offset, never snapped).
    """
    t = latest_samples(store, "accel", campaign)
    if t.num_rows == 0:
        raise NotInStore(f"campaign {campaign!r} has no accelerometer samples in {store.root}")
    t = t.sort_by([("sensor_id", "ascending"), ("t_ns", "ascending")])
    sid = t["sensor_id"].to_numpy(zero_copy_only=False)
    tn = t["t_ns"].to_numpy()
    val = t["value"].to_numpy()
    chans = []
    for k in sensor_ids:
        rows = np.flatnonzero(sid == k)
        if not len(rows):
            raise NotInStore(f"sensor {k!r} of campaign {campaign!r} has no samples")
        _refuse_non_finite(t, rows, val, k)
        steps = np.diff(tn[rows])
        if len(np.unique(steps)) > 2 or steps.max() - steps.min() > 1:
            raise ValueError(
                f"sensor {k!r} has gaps; identification needs gap-free records "
                "(cut the record at the gap)"
            )
        chans.append((tn[rows], val[rows]))
    steps = {k: float(np.median(np.diff(c[0]))) for k, c in zip(sensor_ids, chans, strict=True)}
    if len({round(v) for v in steps.values()}) > 1:
        rates = {k: round(1e9 / v, 6) for k, v in steps.items()}
        common = max(set(rates.values()), key=list(rates.values()).count)
        odd = {k: r for k, r in rates.items() if r != common}
        raise ValueError(
            f"sensor(s) {sorted(odd)} sample at {sorted(set(odd.values()))} Hz, the others "
            f"at {common} Hz: resample them or leave them out"
        )
    dt_ns = steps[sensor_ids[0]]
    fs = 1e9 / dt_ns
    start = max(c[0][0] for c in chans)
    first = [int(np.searchsorted(c[0], start - dt_ns / 2)) for c in chans]
    n = min(len(c[0]) - f for c, f in zip(chans, first, strict=True))
    y = np.array([c[1][f : f + n] for c, f in zip(chans, first, strict=True)])
    t0 = np.array([c[0][f] for c, f in zip(chans, first, strict=True)], dtype=np.int64)
    return y, fs, (t0 - t0.min()) / 1e9

"""``ballast calibrate CAMPAIGN_ID (--passage ID | --all) --model MODEL.toml`` (a first cut:
bounded least squares from the detected entry; see pipeline/calibration/fit.py) and
``ballast simulate``."""

from __future__ import annotations

import argparse
import json
import uuid
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from ballast.output import InputError, add_store_argument, emit_json
from pipeline.calibration.fit import calibrate
from pipeline.ingest.records import datetime_ns
from pipeline.physics.assembly import Beam
from pipeline.physics.model import BridgeCase
from pipeline.physics.model_file import load_model_version
from pipeline.physics.trains import Train
from pipeline.signal.passage import PassageError, passage_record
from schemas.tables import RESULTS
from storage.delta import Store
from storage.raw import NotInStore, campaign_manifest, code_version, latest_ingest


def _beam_EI(store: Store, campaign: str, manifest) -> float:
    rows = [r for r in store.read("beam_updates").to_pylist() if r["campaign"] == campaign]
    if rows:
        return float(max(rows, key=lambda r: r["created_at"])["EI_Nm2"])
    if manifest.bridge.EI_Nm2 is not None:
        return float(manifest.bridge.EI_Nm2)
    raise InputError(
        f"campaign {campaign!r} has no EI: run ballast oma and ballast update-beam, "
        "or give [bridge] EI_Nm2 in campaign.toml"
    )


def _record(store: Store, campaign: str, manifest, passage):
    lasers = {x.id: x for x in manifest.lasers}
    t = store.read(
        "laser",
        filters=(pc.field("campaign") == campaign) & pc.field("source").isin(passage.laser_files),
    )
    if t.num_rows == 0:
        raise InputError(f"passage {passage.id!r} has no laser samples in the store")
    t = t.sort_by([("sensor_id", "ascending"), ("t_ns", "ascending")])
    ids = sorted(set(t["sensor_id"].to_pylist()))
    cols = {k: t.filter(pc.equal(t["sensor_id"], k)) for k in ids}
    window = (datetime_ns(passage.start), datetime_ns(passage.end)) if passage.start else None
    return passage_record(
        [cols[k]["t_ns"].to_numpy() for k in ids],
        [cols[k]["value"].to_numpy(zero_copy_only=False) for k in ids],
        [lasers[k].y_m for k in ids],
        [lasers[k].sign for k in ids],
        [lasers[k].x_m for k in ids],
        window_ns=window,
    )


def _passage(manifest, campaign: str, passage_id: str):
    passages = {p.id: p for p in manifest.passages}
    if passage_id not in passages:
        raise InputError(
            f"campaign {campaign!r} has no passage {passage_id!r}; passages: {sorted(passages)}"
        )
    return passages[passage_id]


def _case(store: Store, campaign: str, manifest, passage, x_out_m: tuple[float, ...]) -> BridgeCase:
    """The passage's base case: the manifest's bridge, track and train, EI from updating."""
    b = manifest.bridge
    track = Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None
    train = Train.from_manifest(passage.train, manifest.trains[passage.train].model_dump())
    return BridgeCase(
        b.span_m,
        b.mass_per_length_kg_m,
        _beam_EI(store, campaign, manifest),
        train,
        passage.speed_kmh / 3.6,
        x_out_m,
        track,
    )


def calibrate_passage(store: Store, campaign: str, passage_id: str, model_path: Path) -> dict:
    """Calibrate one passage and write its ``calibrations`` and ``ledger`` rows."""
    manifest = campaign_manifest(store, campaign)
    p = _passage(manifest, campaign, passage_id)
    version = load_model_version(model_path)
    rec = _record(store, campaign, manifest, p)
    case = _case(store, campaign, manifest, p, (rec.x_m,))
    model = version.build(case)
    cal = calibrate(model, rec)
    ingest = latest_ingest(store, campaign)
    now = datetime.now(UTC)
    prov = {
        "run_id": uuid.uuid4().hex[:12],
        "campaign": campaign,
        "passage": passage_id,
        "model_version": version.version_id,
        "input_hash": ingest["input_hash"],
        "code_version": code_version(),
        "created_at": now,
    }
    params = {
        k: {"value": v, "std": cal.std.get(k), "identifiable": None} for k, v in cal.values.items()
    }
    store.merge(
        "calibrations",
        pa.Table.from_pylist(
            [
                {
                    **prov,
                    "params": json.dumps(params),
                    "error": cal.error,
                    "correlation": cal.correlation,
                    "noise_floor": cal.noise_floor,
                }
            ],
            schema=RESULTS["calibrations"],
        ),
    )
    store.merge(
        "ledger",
        pa.Table.from_pylist(
            [
                {
                    **prov,
                    "model_name": version.name,
                    "parent": version.parent,
                    "error": cal.error,
                    "correlation": cal.correlation,
                }
            ],
            schema=RESULTS["ledger"],
        ),
    )
    return {
        "passage": passage_id,
        "model_version": version.version_id,
        "params": params,
        "error": cal.error,
        "correlation": cal.correlation,
        "noise_floor": cal.noise_floor,
        "fitted": cal.fitted,
    }


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Calibrate one passage or all of them."""
    store = Store(args.store)
    try:
        manifest = campaign_manifest(store, args.campaign)
        ids = [p.id for p in manifest.passages] if args.all else [args.passage]
        out = [calibrate_passage(store, args.campaign, pid, args.model) for pid in ids]
    except (NotInStore, PassageError) as exc:
        raise InputError(str(exc)) from None
    if args.json:
        emit_json({"passages": out} if args.all else out[0])
        return 0
    for r in out:
        print(
            f"passage {r['passage']} model {r['model_version']}: error {r['error']:.5f} "
            f"(noise floor {r['noise_floor']:.5f}, ratio {r['error'] / r['noise_floor']:.2f}), "
            f"Eq. 19 cosine {r['correlation']:.5f}"
        )
        for k in r["fitted"]:
            v = r["params"][k]
            print(f"    {k:<28} {v['value']:.6g} +- {v['std']:.2g}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast calibrate``."""
    p = sub.add_parser("calibrate", help="calibrate a model version against passages")
    p.add_argument("campaign")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--passage", help="passage id")
    g.add_argument("--all", action="store_true", help="every passage of the campaign")
    p.add_argument("--model", type=Path, required=True, help="MODEL.toml")
    add_store_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("simulate", help="simulate a passage with a model version")
    p.add_argument("campaign")
    p.add_argument("--passage", required=True, help="passage id")
    p.add_argument("--model", type=Path, required=True, help="MODEL.toml")
    add_store_argument(p)
    p.add_argument("--out", required=True, help="FILE.parquet: t_s and w_m at each laser")
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate a passage with a model version; aligned to the record when it was calibrated."""
    import pyarrow.parquet as pq

    store = Store(args.store)
    try:
        manifest = campaign_manifest(store, args.campaign)
    except NotInStore as exc:
        raise InputError(str(exc)) from None
    p = _passage(manifest, args.campaign, args.passage)
    version = load_model_version(args.model)
    x_out = tuple(sorted({x.x_m for x in manifest.lasers}))
    case = _case(store, args.campaign, manifest, p, x_out)
    model = version.build(case)
    cals = [
        r
        for r in store.read("calibrations").to_pylist()
        if r["campaign"] == args.campaign
        and r["passage"] == args.passage
        and r["model_version"] == version.version_id
    ]
    values, aligned = {}, False
    if cals:
        latest = max(cals, key=lambda r: r["created_at"])
        values = {k: v["value"] for k, v in json.loads(latest["params"]).items()}
        aligned = True
    duration = (datetime_ns(p.end) - datetime_ns(p.start)) / 1e9 if p.start else 15.0
    t_record = np.arange(round(duration * 1000)) / 1000.0
    w = model.simulate(t_record, values)
    t_s = t_record - model.values(values)["base.t_entry_s"]
    columns = {"t_s": t_s}
    for x in manifest.lasers:
        columns[f"w_m_{x.id}"] = w[x_out.index(x.x_m)]
    table = pa.table(columns)
    table = table.replace_schema_metadata(
        {
            "model_version": version.version_id,
            "passage": args.passage,
            "campaign": args.campaign,
            "aligned_to_record": str(aligned),
            "values": json.dumps(model.values(values)),
        }
    )
    out = Path(args.out)
    tmp = out.with_name(f".{out.name}.tmp")
    pq.write_table(table, tmp)
    tmp.replace(out)
    print(
        f"{out}: {len(t_s)} samples at {', '.join(x.id for x in manifest.lasers)}; "
        f"{'aligned to the calibrated record' if aligned else 'not calibrated: t_entry at 0'}"
    )
    return 0

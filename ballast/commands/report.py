"""``ballast report CAMPAIGN_ID [--store DIR] --out report.html``: the campaign on one page.

Reads what the stages wrote to the store (QA, poles and modes, the beam update, ledger,
calibrations, diagnoses, sensitivity, and the diagnosis figures under ``figures/``), recomputes
the spectrum, the updating objective and the velocity study, and writes one self-contained
HTML file (pipeline/report/campaign.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import scipy.signal

from ballast.output import InputError, add_store_argument, emit_json, progress_bar
from pipeline.physics.assembly import Beam
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.velocity import velocity_study
from pipeline.report.campaign import PassageData, ReportData, VersionData, build_report
from pipeline.updating.beam import update_beam
from storage.delta import Store
from storage.raw import NotInStore, accel_records, campaign_manifest, latest_ingest

#: Damping ratios of the report's velocity study (the calibrated one is added).
VELOCITY_ZETAS = (0.0, 0.01, 0.05)


def _mine(store: Store, table: str, campaign: str) -> list[dict]:
    return [r for r in store.read(table).to_pylist() if r["campaign"] == campaign]


def _latest_hash(rows: list[dict]) -> list[dict]:
    if not rows:
        return []
    latest = max(rows, key=lambda r: r["created_at"])["input_hash"]
    return [r for r in rows if r["input_hash"] == latest]


def _latest_per(rows: list[dict], *keys: str) -> dict[tuple, dict]:
    out: dict[tuple, dict] = {}
    for r in sorted(rows, key=lambda r: r["created_at"]):
        out[tuple(r[k] for k in keys)] = r
    return out


def gather(store: Store, campaign: str, *, velocity_step_kmh: float = 5.0) -> ReportData:
    """Read a campaign's results from the store into :class:`ReportData`."""
    try:
        manifest = campaign_manifest(store, campaign)
        ingest = latest_ingest(store, campaign)
    except NotInStore as exc:
        raise InputError(str(exc)) from None
    files = json.loads(ingest["files"]) if ingest.get("files") else []
    qa = [r for r in _mine(store, "qa", campaign) if r["input_hash"] == ingest["input_hash"]]
    modes = sorted(_latest_hash(_mine(store, "modes", campaign)), key=lambda m: m["f_Hz"])
    for m in modes:
        m["shape"] = json.loads(m["shape"])
    poles = _latest_hash(_mine(store, "poles", campaign))
    sensors = [
        {"id": a.id, "x_m": a.x_m, "y_m": a.y_m}
        for a in manifest.accelerometers
        if a.direction == "z"
    ]
    psd, f_max = (np.zeros(0), np.zeros(0)), 50.0
    if sensors and poles:
        y, fs, _ = accel_records(store, campaign, [s["id"] for s in sensors])
        f_psd, p = scipy.signal.welch(y, fs, nperseg=min(4096, y.shape[1]), axis=1)
        psd = (f_psd, p.sum(axis=0))
        f_max = min(fs / 2, 1.15 * max(r["f_Hz"] for r in poles))
    b = manifest.bridge
    track = Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None
    beams = _mine(store, "beam_updates", campaign)
    beam = update = None
    if beams:
        row = max(beams, key=lambda r: r["created_at"])
        used = json.loads(row["modes_used"])
        bending = {m["order"]: m for m in modes if m["kind"] == "bending"}
        f_exp = [bending[n]["f_Hz"] for n in used if n in bending]
        beam = {
            "EI_Nm2": row["EI_Nm2"],
            "EI_std_Nm2": row["EI_std_Nm2"],
            "f_theo_Hz": json.loads(row["f_theo_Hz"]),
            "mac": json.loads(row["mac"]),
            "modes_used": used,
            "f_exp_Hz": f_exp,
        }
        stds = [bending[n]["f_std_Hz"] for n in used if n in bending]
        if len(f_exp) == len(used):
            update = update_beam(
                f_exp,
                span_m=b.span_m,
                mass_kg_m=b.mass_per_length_kg_m,
                modes=used,
                f_std_Hz=stds if all(np.isfinite(stds)) else None,
                track=track,
            )
    ledger = _mine(store, "ledger", campaign)
    cals = _latest_per(_mine(store, "calibrations", campaign), "passage", "model_version")
    diags = _latest_per(_mine(store, "diagnoses", campaign), "passage", "model_version")
    sens = _mine(store, "sensitivity", campaign)
    figures = store.files_root / "figures" / campaign
    passages = []
    for mp in manifest.passages:
        rows = sorted((r for r in ledger if r["passage"] == mp.id), key=lambda r: r["created_at"])
        versions = []
        for r in rows:
            cal = cals.get((mp.id, r["model_version"]))
            diag = diags.get((mp.id, r["model_version"]))
            fig = figures / f"{mp.id}-{r['model_version'][:12]}-diagnosis.png"
            if not fig.is_file():
                fig = figures / f"{mp.id}-{r['model_version'][:12]}-calibration.png"
            versions.append(
                VersionData(
                    r["model_version"],
                    r["model_name"] or r["model_version"],
                    r["parent"],
                    r["error"],
                    cal["noise_floor"] if cal else float("nan"),
                    r["correlation"],
                    json.loads(cal["params"]) if cal else {},
                    json.loads(diag["report"]) if diag else None,
                    fig.read_bytes() if fig.is_file() else None,
                )
            )
        mine = [s for s in sens if s["passage"] == mp.id]
        sobol, sobol_version = None, None
        if mine:
            latest = max(mine, key=lambda s: s["created_at"])
            sobol_version = latest["model_version"]
            sobol = {}
            for s in mine:
                if s["model_version"] == sobol_version and s["input_hash"] == latest["input_hash"]:
                    sobol.setdefault(s["output"], {})[s["param"]] = {
                        k: s[k] for k in ("S1", "S1_conf", "ST", "ST_conf")
                    }
        passages.append(
            PassageData(
                mp.id,
                mp.train,
                mp.speed_kmh,
                manifest.trains[mp.train].weights_known,
                versions,
                sobol,
                sobol_version,
            )
        )
    velocity = []
    ei = beam["EI_Nm2"] if beam else b.EI_Nm2
    zetas = [
        v.params["bridge_damping.zeta"]["value"]
        for p in passages
        if p.versions
        for v in p.versions[-1:]
        if "bridge_damping.zeta" in v.params
    ]
    study_zetas = sorted({*VELOCITY_ZETAS, *([round(float(np.mean(zetas)), 4)] if zetas else [])})
    speeds = np.arange(20.0, 300.0 + 1e-9, velocity_step_kmh)
    trains = sorted({p.train for p in passages})
    if ei is not None:
        with progress_bar(len(trains) * len(speeds) * len(study_zetas), "velocity study") as bar:
            for train in trains:
                first = next(p for p in manifest.passages if p.train == train)
                case = BridgeCase.for_passage(manifest, first.id, float(ei), (b.span_m / 2,))
                study = velocity_study(
                    Model(case),
                    zetas=study_zetas,
                    speeds_kmh=speeds,
                    progress=lambda done, total: bar.update(1),
                )
                marks = {
                    f"{p.id} {p.speed_kmh:g} km/h": p.speed_kmh
                    for p in manifest.passages
                    if p.train == train
                }
                velocity.append((train, study, marks))
    notes = []
    if zetas:
        notes.append(
            f"The velocity study includes the calibrated damping ratio (mean over the passages' "
            f"final versions: {np.mean(zetas):.4f})."
        )
    return ReportData(
        campaign,
        b.span_m,
        qa,
        files,
        modes,
        poles,
        psd,
        f_max,
        sensors,
        beam,
        update,
        passages,
        velocity,
        notes,
    )


def write_report(
    store: Store, campaign: str, out: str | Path, *, velocity_step_kmh: float = 5.0
) -> Path:
    """Build the report of a campaign and write it atomically to ``out``."""
    out = Path(out)
    text = build_report(gather(store, campaign, velocity_step_kmh=velocity_step_kmh))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    return out


def cmd_report(args: argparse.Namespace) -> int:
    """Write the campaign's HTML report."""
    store = Store(args.store)
    path = write_report(store, args.campaign, args.out, velocity_step_kmh=args.velocity_step)
    size = path.stat().st_size
    if args.json:
        emit_json({"campaign": args.campaign, "report": str(path.resolve()), "bytes": size})
    else:
        print(f"report of {args.campaign}: {path.resolve()} ({size / 1e6:.1f} MB, self-contained)")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast report``."""
    p = sub.add_parser("report", help="the campaign's HTML report (one self-contained file)")
    p.add_argument("campaign")
    add_store_argument(p)
    p.add_argument("--out", required=True, help="report.html")
    p.add_argument(
        "--velocity-step", type=float, default=5.0, help="velocity study step, km/h (default 5)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_report)

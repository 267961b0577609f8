"""``ballast oma CAMPAIGN_ID`` and ``ballast update-beam CAMPAIGN_ID``."""

from __future__ import annotations

import argparse
import hashlib
import json
import uuid
from datetime import UTC, datetime

import numpy as np
import pyarrow as pa

from ballast.output import InputError, add_store_argument, emit_json
from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import OMAError
from pipeline.physics.assembly import Beam
from pipeline.updating.beam import beam_mac, mismatched_shapes, update_beam
from schemas.tables import RESULTS
from storage.delta import Store
from storage.raw import NotInStore, accel_records, campaign_manifest, code_version, latest_ingest


def _rows(table: str, rows: list[dict], *, run_id: str, campaign: str, input_hash: str) -> pa.Table:
    now = datetime.now(UTC)
    prov = {
        "run_id": run_id,
        "campaign": campaign,
        "passage": None,
        "model_version": None,
        "input_hash": input_hash,
        "code_version": code_version(),
        "created_at": now,
    }
    return pa.Table.from_pylist([{**prov, **r} for r in rows], schema=RESULTS[table])


def _settings_hash(ingest_hash: str, settings: dict) -> str:
    return hashlib.sha256((ingest_hash + json.dumps(settings, sort_keys=True)).encode()).hexdigest()


def cmd_oma(args: argparse.Namespace) -> int:
    """Identify modes from the campaign's ambient records; write ``poles`` and ``modes``."""
    store = Store(args.store)
    try:
        manifest = campaign_manifest(store, args.campaign)
        ingest = latest_ingest(store, args.campaign)
        sensors = [a for a in manifest.accelerometers if a.direction == "z"]
        y, fs, delays = accel_records(store, args.campaign, [a.id for a in sensors])
        result = identify_modes(
            y,
            fs,
            [a.id for a in sensors],
            np.array([a.y_m for a in sensors]),
            delays,
            i=args.i,
            max_order=args.order,
            n_blocks=args.blocks,
            decimate=args.decimate,
        )
    except (NotInStore, OMAError, ValueError) as exc:
        raise InputError(str(exc)) from None
    input_hash = _settings_hash(ingest["input_hash"], result.settings)
    run_id = uuid.uuid4().hex[:12]
    modes = result.modes_json()
    store.merge(
        "poles",
        _rows(
            "poles",
            result.pole_rows(),
            run_id=run_id,
            campaign=args.campaign,
            input_hash=input_hash,
        ),
    )
    store.merge(
        "modes",
        _rows(
            "modes",
            [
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
            ],
            run_id=run_id,
            campaign=args.campaign,
            input_hash=input_hash,
        ),
    )
    figures = store.root / "figures" / args.campaign
    figures.mkdir(parents=True, exist_ok=True)
    from pipeline.report.figures import plot_stabilization

    fig = plot_stabilization(result, y, fs, figures / "stabilization.png")
    if args.json:
        emit_json(
            {
                "campaign": args.campaign,
                "modes": modes,
                "settings": result.settings,
                "mac_matrix": result.mac_matrix(),
                "chain_delays_s": {a.id: float(d) for a, d in zip(sensors, delays, strict=True)},
                "figure": str(fig),
            }
        )
        return 0
    print(
        f"campaign {args.campaign}: {len(modes)} modes "
        f"(SSI-COV i={result.settings['i']}, n<={result.settings['max_order']}, "
        f"n_b={result.settings['n_blocks']}, at {fs / result.settings['decimate']:g} Hz)"
    )
    for m in modes:
        print(
            f"  {m['kind']:<8} {m['order']}  f = {m['f_Hz']:8.4f} +- {m['f_std_Hz']:.4f} Hz   "
            f"zeta = {100 * m['zeta']:5.2f} +- {100 * m['zeta_std']:.2f} %   MPC {m['mpc']:.3f}"
        )
    print(f"figure: {fig}")
    return 0


def cmd_update_beam(args: argparse.Namespace) -> int:
    """EI of the equivalent beam from the identified bending modes; writes ``beam_updates``."""
    store = Store(args.store)
    try:
        manifest = campaign_manifest(store, args.campaign)
    except NotInStore as exc:
        raise InputError(str(exc)) from None
    modes = store.read("modes").to_pylist()
    mine = [m for m in modes if m["campaign"] == args.campaign]
    if not mine:
        raise InputError(
            f"campaign {args.campaign!r} has no identified modes; run ballast oma first"
        )
    latest = max(mine, key=lambda m: m["created_at"])["input_hash"]
    bending = sorted(
        (m for m in mine if m["input_hash"] == latest and m["kind"] == "bending"),
        key=lambda m: m["order"],
    )
    if args.modes:
        bending = [m for m in bending if m["order"] in args.modes]
    if not bending:
        raise InputError(f"campaign {args.campaign!r}: no bending mode to update the beam with")
    b = manifest.bridge
    track = Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None
    stds = [m["f_std_Hz"] for m in bending]
    update = update_beam(
        [m["f_Hz"] for m in bending],
        span_m=b.span_m,
        mass_kg_m=b.mass_per_length_kg_m,
        modes=[m["order"] for m in bending],
        f_std_Hz=stds if all(np.isfinite(stds)) else None,
        track=track,
    )
    sensors = {a.id: a for a in manifest.accelerometers}
    macs = []
    for m in bending:
        shape = json.loads(m["shape"])
        ids = [k for k in shape if k in sensors]
        macs.append(
            beam_mac(
                np.array([shape[k] for k in ids]),
                np.array([sensors[k].x_m for k in ids]),
                m["order"],
                b.span_m,
            )
        )
    bad = mismatched_shapes([m["order"] for m in bending], [m["f_Hz"] for m in bending], macs)
    if bad:
        raise InputError(
            f"campaign {args.campaign!r}: " + "; ".join(bad) + ": its shape is not that beam "
            "mode (the ambient record may have missed a mode); choose the modes with --modes"
        )
    run_id = uuid.uuid4().hex[:12]
    store.merge(
        "beam_updates",
        _rows(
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
            campaign=args.campaign,
            input_hash=latest,
        ),
    )
    from pipeline.report.figures import plot_objective

    figures = store.root / "figures" / args.campaign
    figures.mkdir(parents=True, exist_ok=True)
    fig = plot_objective(update, figures / "objective.png")
    out = {
        "campaign": args.campaign,
        "EI_Nm2": update.EI_Nm2,
        "EI_std_Nm2": update.EI_std_Nm2,
        "f_theo_Hz": update.f_theo_Hz,
        "mac": macs,
        "modes_used": update.modes_used,
        "f_exp_Hz": [m["f_Hz"] for m in bending],
        "h_m": update.h_m,
        "figure": str(fig),
    }
    if args.json:
        emit_json(out)
        return 0
    print(
        f"campaign {args.campaign}: EI = {update.EI_Nm2:.5e} +- {update.EI_std_Nm2:.2e} N m^2 "
        f"from bending mode(s) {update.modes_used} (grid h = {update.h_m:.4f} m)"
    )
    for n, fe, ft, mc in zip(
        update.modes_used, out["f_exp_Hz"], update.f_theo_Hz, macs, strict=True
    ):
        print(
            f"  mode {n}: f_exp {fe:.4f} Hz, f_theo {ft:.4f} Hz ({100 * (fe - ft) / fe:+.3f} %), "
            f"MAC vs sin {mc:.4f}"
        )
    print(f"figure: {fig}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``oma`` and ``update-beam``."""
    p = sub.add_parser("oma", help="identify modes (SSI-COV) from the ambient records")
    p.add_argument("campaign")
    add_store_argument(p)
    p.add_argument("--i", type=int, default=7, help="Toeplitz block rows (default 7, the paper's)")
    p.add_argument("--order", type=int, default=20, help="largest model order (default 20)")
    p.add_argument("--blocks", type=int, default=70, help="blocks for the uncertainty (default 70)")
    p.add_argument("--decimate", type=int, help="decimation factor (default: to at most 100 Hz)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_oma)
    p = sub.add_parser("update-beam", help="EI of the equivalent beam from the bending modes")
    p.add_argument("campaign")
    add_store_argument(p)
    p.add_argument("--modes", type=int, nargs="+", help="bending mode numbers to use (default all)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_update_beam)

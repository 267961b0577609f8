"""``ballast oma CAMPAIGN_ID`` and ``ballast update-beam CAMPAIGN_ID``."""

from __future__ import annotations

import argparse
import hashlib
import json
import uuid
from datetime import UTC, datetime
from types import SimpleNamespace

import numpy as np
import pyarrow as pa

from ballast.output import InputError, add_store_argument, emit_json
from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import OMAError
from pipeline.physics.assembly import Beam
from pipeline.updating.beam import beam_mac, update_beam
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


def oma_stage(
    store: Store,
    campaign: str,
    *,
    i: int = 7,
    order: int = 20,
    blocks: int = 70,
    decimate: int | None = None,
) -> dict:
    """Identify modes from the campaign's ambient records; write ``poles`` and ``modes`` and
    the stabilization figure; returns the ``ballast oma --json`` object."""
    try:
        manifest = campaign_manifest(store, campaign)
        ingest = latest_ingest(store, campaign)
        sensors = [a for a in manifest.accelerometers if a.direction == "z"]
        y, fs, delays = accel_records(store, campaign, [a.id for a in sensors])
        result = identify_modes(
            y,
            fs,
            [a.id for a in sensors],
            np.array([a.y_m for a in sensors]),
            delays,
            i=i,
            max_order=order,
            n_blocks=blocks,
            decimate=decimate,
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
            campaign=campaign,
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
            campaign=campaign,
            input_hash=input_hash,
        ),
    )
    figures = store.root / "figures" / campaign
    figures.mkdir(parents=True, exist_ok=True)
    from pipeline.report.figures import plot_stabilization

    fig = plot_stabilization(result, y, fs, figures / "stabilization.png")
    return {
        "campaign": campaign,
        "modes": modes,
        "settings": result.settings,
        "mac_matrix": result.mac_matrix(),
        "chain_delays_s": {a.id: float(d) for a, d in zip(sensors, delays, strict=True)},
        "figure": str(fig),
        "fs_Hz": fs,
    }


def cmd_oma(args: argparse.Namespace) -> int:
    """Identify modes from the campaign's ambient records; write ``poles`` and ``modes``."""
    out = oma_stage(
        Store(args.store),
        args.campaign,
        i=args.i,
        order=args.order,
        blocks=args.blocks,
        decimate=args.decimate,
    )
    if args.json:
        emit_json({k: v for k, v in out.items() if k != "fs_Hz"})
        return 0
    modes, settings, fs, fig = out["modes"], out["settings"], out["fs_Hz"], out["figure"]
    print(
        f"campaign {args.campaign}: {len(modes)} modes "
        f"(SSI-COV i={settings['i']}, n<={settings['max_order']}, "
        f"n_b={settings['n_blocks']}, at {fs / settings['decimate']:g} Hz)"
    )
    for m in modes:
        print(
            f"  {m['kind']:<8} {m['order']}  f = {m['f_Hz']:8.4f} +- {m['f_std_Hz']:.4f} Hz   "
            f"zeta = {100 * m['zeta']:5.2f} +- {100 * m['zeta_std']:.2f} %   MPC {m['mpc']:.3f}"
        )
    print(f"figure: {fig}")
    return 0


def update_beam_stage(store: Store, campaign: str, modes: list[int] | None = None) -> dict:
    """EI of the equivalent beam from the identified bending modes; writes ``beam_updates``
    and the objective figure; returns the ``ballast update-beam --json`` object."""
    try:
        manifest = campaign_manifest(store, campaign)
    except NotInStore as exc:
        raise InputError(str(exc)) from None
    mine = [m for m in store.read("modes").to_pylist() if m["campaign"] == campaign]
    if not mine:
        raise InputError(f"campaign {campaign!r} has no identified modes; run ballast oma first")
    latest = max(mine, key=lambda m: m["created_at"])["input_hash"]
    bending = sorted(
        (m for m in mine if m["input_hash"] == latest and m["kind"] == "bending"),
        key=lambda m: m["order"],
    )
    if modes:
        bending = [m for m in bending if m["order"] in modes]
    if not bending:
        raise InputError(f"campaign {campaign!r}: no bending mode to update the beam with")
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
            campaign=campaign,
            input_hash=latest,
        ),
    )
    from pipeline.report.figures import plot_objective

    figures = store.root / "figures" / campaign
    figures.mkdir(parents=True, exist_ok=True)
    fig = plot_objective(update, figures / "objective.png")
    out = {
        "campaign": campaign,
        "EI_Nm2": update.EI_Nm2,
        "EI_std_Nm2": update.EI_std_Nm2,
        "f_theo_Hz": update.f_theo_Hz,
        "mac": macs,
        "modes_used": update.modes_used,
        "f_exp_Hz": [m["f_Hz"] for m in bending],
        "h_m": update.h_m,
        "figure": str(fig),
    }
    return out


def cmd_update_beam(args: argparse.Namespace) -> int:
    """EI of the equivalent beam from the identified bending modes; writes ``beam_updates``."""
    out = update_beam_stage(Store(args.store), args.campaign, args.modes)
    if args.json:
        emit_json(out)
        return 0
    update, macs, fig = SimpleNamespace(**out), out["mac"], out["figure"]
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

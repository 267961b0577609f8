"""``ballast oma CAMPAIGN_ID`` and ``ballast update-beam CAMPAIGN_ID``."""

from __future__ import annotations

import argparse
from types import SimpleNamespace

from ballast.output import InputError, add_store_argument, emit_json
from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import OMAError
from storage.delta import Store
from storage.raw import NotInStore
from storage.results import ModeMismatch, beam_update_stage, oma_input, write_modes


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
        data = oma_input(store, campaign)
        result = identify_modes(
            data.y,
            data.fs,
            data.ids,
            data.y_m,
            data.delays_s,
            i=i,
            max_order=order,
            n_blocks=blocks,
            decimate=decimate,
        )
    except (NotInStore, OMAError, ValueError) as exc:
        raise InputError(str(exc)) from None
    y, fs, sensors, delays = data.y, data.fs, data.sensors, data.delays_s
    _, modes = write_modes(store, campaign, result, data.ingest_hash)
    figures = store.files_root / "figures" / campaign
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
    """EI of the equivalent beam from the identified bending modes; writes ``beam_updates``,
    the findings' ``qa`` rows and the objective figure; returns the ``ballast update-beam
    --json`` object."""
    try:
        _, stage = beam_update_stage(store, campaign, modes)
    except (NotInStore, ModeMismatch) as exc:
        raise InputError(str(exc)) from None
    update = stage.update
    from pipeline.report.figures import plot_objective

    figures = store.files_root / "figures" / campaign
    figures.mkdir(parents=True, exist_ok=True)
    fig = plot_objective(update, figures / "objective.png")
    return {
        "campaign": campaign,
        "EI_Nm2": update.EI_Nm2,
        "EI_std_Nm2": update.EI_std_Nm2,
        "f_theo_Hz": update.f_theo_Hz,
        "mac": stage.macs,
        "modes_used": update.modes_used,
        "f_exp_Hz": stage.f_exp_Hz,
        "h_m": update.h_m,
        "figure": str(fig),
        "mode_checks": [c.as_dict() for c in stage.supports.checks],
        "supports": stage.supports.as_dict(),
        "findings": [f.as_dict() for f in stage.findings],
    }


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
    for f in out["findings"]:
        print(f"  {f['severity']}: {f['stream']}: {f['check']}: {f['message']}")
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

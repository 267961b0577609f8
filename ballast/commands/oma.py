"""``ballast oma CAMPAIGN_ID`` and ``ballast update-beam CAMPAIGN_ID``."""

from __future__ import annotations

import argparse
from types import SimpleNamespace

from ballast.output import add_store_argument, emit_json, positive_float, positive_int
from stages.beam import BeamSettings, update_beam
from stages.modes import PRESETS, OmaSettings, identify
from storage.delta import Store

DEFAULTS = OmaSettings()


def oma_stage(store: Store, campaign: str, settings: OmaSettings = DEFAULTS) -> dict:
    """The identification stage (:func:`stages.modes.identify`) as ``ballast oma --json``
    gives it, with the record's rate."""
    result = identify(store, campaign, settings)
    return {**result.as_json(), "fs_Hz": result.fs_Hz}


def cmd_oma(args: argparse.Namespace) -> int:
    """Identify modes from the campaign's ambient records; write ``poles`` and ``modes``."""
    settings = OmaSettings(
        i=args.i,
        max_order=args.order,
        n_blocks=args.blocks,
        decimate=args.decimate,
        preset=args.preset,
        f_min_Hz=args.f_min,
        f_max_Hz=args.f_max,
    )
    out = oma_stage(Store(args.store), args.campaign, settings)
    if args.json:
        emit_json({k: v for k, v in out.items() if k != "fs_Hz"})
        return 0
    modes, settings, fig = out["modes"], out["settings"], out["figure"]
    print(
        f"campaign {args.campaign}: {len(modes)} modes "
        f"(SSI-COV {settings['preset']}: i={settings['i']}, n<={settings['max_order']}, "
        f"n_b={settings['n_blocks']}, at {settings['rate_Hz']:g} Hz)"
    )
    for c in settings["choices"]:
        why = f": {c['reason']}" if c["reason"] else ""
        print(f"  {c['name']} = {c['value']} ({c['source']}{why})")
    for m in modes:
        print(
            f"  {m['kind']:<8} {m['order']}  f = {m['f_Hz']:8.4f} +- {m['f_std_Hz']:.4f} Hz   "
            f"zeta = {100 * m['zeta']:5.2f} +- {100 * m['zeta_std']:.2f} %   MPC {m['mpc']:.3f}"
        )
    for f in out["findings"]:
        print(f"  {f['severity']}: {f['stream']}: {f['check']}: {f['message']}")
    print(f"figure: {fig}")
    return 0


def update_beam_stage(store: Store, campaign: str, modes: list[int] | None = None) -> dict:
    """The beam-updating stage (:func:`stages.beam.update_beam`) as ``ballast update-beam
    --json`` gives it."""
    settings = BeamSettings(modes=tuple(modes) if modes else None)
    return update_beam(store, campaign, settings).as_json()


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
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default=DEFAULTS.preset,
        help="auto: every setting chosen from the record (default); paper: i = 7, orders up "
        "to 20, n_b = 70, at most 100 Hz",
    )
    p.add_argument("--i", type=positive_int, help="Toeplitz block rows (default: from the preset)")
    p.add_argument(
        "--order", type=positive_int, help="largest model order (default: from the preset)"
    )
    p.add_argument(
        "--blocks", type=positive_int, help="blocks for the uncertainty (default: from the preset)"
    )
    p.add_argument(
        "--decimate", type=positive_int, help="decimation factor (default: from the preset)"
    )
    p.add_argument(
        "--f-min",
        type=positive_float,
        help="lowest frequency of interest, Hz (default: the spectrum's)",
    )
    p.add_argument(
        "--f-max",
        type=positive_float,
        help="highest frequency of interest, Hz (default: the spectrum's)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_oma)
    p = sub.add_parser("update-beam", help="EI of the equivalent beam from the bending modes")
    p.add_argument("campaign")
    add_store_argument(p)
    p.add_argument(
        "--modes", type=positive_int, nargs="+", help="bending mode numbers to use (default all)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_update_beam)

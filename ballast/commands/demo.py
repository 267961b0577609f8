"""``ballast demo``: what the pipeline can do today, on the paper's case.

The full demo (an embedded synthetic campaign through ingest, identification, updating,
diagnosis and calibration) follows the stages as they are built; today it runs the physics
core: the TTBI model of the seed paper, its checks against closed forms, and the velocity
study.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ballast.output import emit_json, progress_bar
from pipeline.physics import paper
from pipeline.physics.assembly import natural_frequencies
from pipeline.physics.closed_forms import beam_frequency_hz
from pipeline.physics.model import Model
from pipeline.physics.trains import clearing_time_s
from pipeline.physics.velocity import velocity_study
from pipeline.report.figures import plot_deflections, plot_velocity_study


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the demo and write its figures to ``--out``."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    case = paper.paper_case()
    base_label = "base (rigid layer, undamped)"
    models = {
        base_label: Model(case),
        "base + bridge_damping (2 %)": Model(case, ["bridge_damping"]),
        "base + ballast_coupling (Eq. 26)": Model(case, ["ballast_coupling"]),
    }
    f1_fd = float(natural_frequencies(Model(paper.paper_case()).system(), 1)[0])
    f1_cf = float(
        beam_frequency_hz(
            1, case.span_m, case.EI_Nm2 + case.track.EI_Nm2, case.mass_kg_m + case.track.mass_kg_m
        )
    )
    t_end = clearing_time_s(case.train.lumped(), case.speed_m_s, case.span_m) + 1.0
    t = np.arange(-0.5, t_end, 1e-3)
    curves, rows = {}, []
    for label, model in models.items():
        t0 = time.perf_counter()
        w = model.simulate(t)[0]
        ms = 1e3 * (time.perf_counter() - t0)
        curves[label] = w
        rows.append({"model": label, "peak_mm": float(-w.min() * 1e3), "ms": ms})
    fig1 = plot_deflections(
        t,
        curves,
        out / "passage_paper_case.png",
        title=f"Paper's case, 110 km/h, midspan (h = {models[base_label].grid.h:.4f} m)",
    )
    speeds = np.arange(10.0, 1500.0 + 1e-9, 10.0)
    zetas = (0.0, 0.02, 0.1, 0.5)
    with progress_bar(len(speeds) * len(zetas), "velocity study") as bar:
        study = velocity_study(
            models[base_label],
            zetas=zetas,
            speeds_kmh=speeds,
            progress=lambda d, n: bar.update(1),
        )
    fig2 = plot_velocity_study(study, out / "velocity_study.png", mark_speed_kmh=110.0)
    summary = {
        "f1_fd_Hz": f1_fd,
        "f1_closed_form_Hz": f1_cf,
        "passage": rows,
        "velocity_study": [
            {
                "zeta": c.zeta,
                "max_daf": float(c.daf.max()),
                "at_kmh": float(c.speed_kmh[int(np.argmax(c.daf))]),
            }
            for c in study.curves
        ],
        "figures": [str(fig1), str(fig2)],
    }
    if args.json:
        emit_json(summary)
        return 0
    print("ballast demo: the seed paper's bridge and train (Table 3) at 110 km/h")
    print(f"  f1: {f1_fd:.4f} Hz on the FD grid, {f1_cf:.4f} Hz closed form (track mass included)")
    for r in rows:
        print(f"  {r['model']:<34} midspan peak {r['peak_mm']:.4f} mm   ({r['ms']:.0f} ms)")
    print("  velocity study (max DAF and where):")
    for v in summary["velocity_study"]:
        print(f"    zeta {v['zeta']:<4g} {v['max_daf']:6.3f} at {v['at_kmh']:.0f} km/h")
    print("  the ballast layer with the paper's light rail barely changes the bridge's peak:")
    print("  see docs/physics.md for why the paper's damping claim is not reproduced.")
    print(f"figures: {fig1}\n         {fig2}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast demo``."""
    p = sub.add_parser("demo", help="run the pipeline on the embedded case")
    p.add_argument(
        "--out", default="ballast-demo", help="folder for the figures (default ./ballast-demo)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_demo)

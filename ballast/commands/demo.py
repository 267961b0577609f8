"""``ballast demo [--out DIR]``: the whole pipeline on the embedded synthetic campaign.

Generates the campaign (pipeline/synth/demo.py: an ambient record and three passages with
hidden effects), ingests it, identifies the modes, updates the beam, and for each passage runs
the loop from the base model (diagnose, add the verdict's effect, calibrate, until ``none`` or
``unexplained``), then the Sobol study of each final version and the report.  Everything goes to
``DIR``: the campaign folder and its truth, the store, the model versions, ``report.html`` and
``summary.json`` (what ``--json`` prints).
Re-running on the same folder reuses the campaign and writes nothing new to the store.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from functools import partial
from pathlib import Path

from ballast.output import (
    InputError,
    emit_json,
    positive_float,
    positive_int,
    power_of_two,
    progress_bar,
)
from pipeline.diagnosis.diagnose import effects_of
from pipeline.diagnosis.loop import Round, diagnose_until_done
from pipeline.synth.campaign import write_synthetic_campaign
from pipeline.synth.demo import BASE_MODEL_TOML, DEMO_CAMPAIGN, demo_spec, hidden_effects
from stages.beam import BeamSettings, update_beam
from stages.ingest import ingest as ingest_stage
from stages.jobs import PassageJob
from stages.loop import write_atomic, write_rounds
from stages.modes import OmaSettings, identify
from stages.passages import structure_evidence
from stages.report import ReportSettings, write_report
from stages.sensitivity import SensitivitySettings, sensitivity
from storage.delta import Store
from storage.files import write_via_temporary


def _campaign(out: Path, spec, seed: int) -> tuple[Path, dict]:
    """The campaign folder and truth under ``out`` (made once; reused when already there)."""
    folder, truth_path = out / "campaign", out / "truth.json"
    if folder.is_dir() and truth_path.is_file():
        truth = json.loads(truth_path.read_text())
        if (
            set(truth["passages"]) == {p.id for p in spec.passages}
            and truth.get("ambient_minutes", spec.ambient_minutes) == spec.ambient_minutes
        ):
            return folder, truth
        raise InputError(
            f"{out} holds a demo campaign made with other settings; give another --out"
        )
    truth: dict = {}

    def write_truth(truth_tmp: Path) -> None:
        def write_folder(tmp: Path) -> None:
            truth.update(write_synthetic_campaign(tmp, truth_tmp, spec, seed=seed))

        write_via_temporary(folder, write_folder)  # the folder first, then its truth
        truth["ambient_minutes"] = spec.ambient_minutes
        truth_tmp.write_text(json.dumps(truth, indent=1))

    write_via_temporary(truth_path, write_truth)
    return folder, truth


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the worker processes)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _passage_loop(
    version, case, record, *, models: Path, seed: int, evidence: dict | None = None
) -> list[Round]:
    """One passage's loop from the base model (in a worker process)."""
    return diagnose_until_done(
        version,
        case,
        record,
        child_path=partial(_child_path, models),
        seed=seed,
        time_varying=False,
        evidence=evidence,
    )


def _child_path(models: Path, parent, effect: str) -> Path:
    return models / f"{parent.name}+{effect}.toml"


class _Clock:
    """Wall and CPU seconds per stage of the demo."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self.cpu_s: dict[str, float] = {}
        self._wall, self._cpu = time.perf_counter(), _cpu()
        self.start = self._wall

    def lap(self, name: str) -> None:
        now, cpu = time.perf_counter(), _cpu()
        self.timings[name] = now - self._wall
        self.cpu_s[name] = cpu - self._cpu
        self._wall, self._cpu = now, cpu


def _run_loops(jobs: list[PassageJob], models: Path, seed: int, workers: int | None) -> list:
    """Every passage's loop from the base model, the passages in worker processes."""
    first = jobs[0] if jobs else None
    evidence = structure_evidence(first.store, first.campaign, first.manifest) if first else {}
    loop = partial(_passage_loop, models=models, seed=seed, evidence=evidence)
    with (
        progress_bar(len(jobs), "passages: diagnose, add, calibrate") as bar,
        ProcessPoolExecutor(max_workers=min(len(jobs), workers or os.cpu_count() or 1)) as pool,
    ):
        futures = [pool.submit(loop, j.version, j.model.case, j.record) for j in jobs]
        for f in as_completed(futures):
            f.result()
            bar.update(1)
        return [f.result() for f in futures]


def _passage_row(p, job: PassageJob, rounds: list[Round], sobol: SensitivitySettings) -> dict:
    """Write a passage's rounds and the Sobol study of its final version; its summary row."""
    steps = write_rounds(job, rounds)
    final = PassageJob(job.store, DEMO_CAMPAIGN, p.id, Path(rounds[-1].version.spec.path))
    return {
        "passage": p.id,
        "train": p.train,
        "weights_known": job.model.case.train.weights_known,
        "speed_kmh": p.speed_kmh,
        "steps": steps,
        "effects_found": [e for s in steps[:-1] for e in effects_of(s["verdict"])],
        "final_verdict": steps[-1]["verdict"],
        "hidden_effects": hidden_effects(p),
        "sobol": sensitivity(final, sobol).outputs,
    }


def run_demo(
    out: Path,
    *,
    ambient_minutes: float = 20.0,
    passages: list[str] | None = None,
    sobol_n: int = 32,
    velocity_step_kmh: float = 10.0,
    seed: int = 0,
    workers: int | None = None,
) -> dict:
    """Run the demo into ``out``; returns the summary (the ``--json`` object)."""
    clock = _Clock()
    try:
        spec = demo_spec(ambient_minutes=ambient_minutes, passages=passages)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    out.mkdir(parents=True, exist_ok=True)
    folder, truth = _campaign(out, spec, seed)
    store = Store(out / "store")
    models = out / "models"
    models.mkdir(exist_ok=True)
    base_path = models / "base.toml"
    write_atomic(base_path, BASE_MODEL_TOML)
    clock.lap("generate")
    ingest = ingest_stage(store, folder).as_json()
    clock.lap("ingest")
    oma = identify(store, DEMO_CAMPAIGN, OmaSettings()).as_json()
    beam = update_beam(store, DEMO_CAMPAIGN, BeamSettings()).as_json()
    clock.lap("oma+update")
    jobs = [PassageJob(store, DEMO_CAMPAIGN, p.id, base_path) for p in spec.passages]
    all_rounds = _run_loops(jobs, models, seed, workers)
    clock.lap("passages")
    sobol = SensitivitySettings(n=sobol_n, seed=seed, workers=workers)
    with progress_bar(len(jobs), "store, figures, Sobol") as bar:
        rows = []
        for p, job, rounds in zip(spec.passages, jobs, all_rounds, strict=True):
            rows.append(_passage_row(p, job, rounds, sobol))
            bar.update(1)
    clock.lap("store+sobol")
    report = ReportSettings(
        campaign=DEMO_CAMPAIGN, out=out / "report.html", velocity_step_kmh=velocity_step_kmh
    )
    report = write_report(store, report).path
    clock.lap("report")
    truth_modes = {(m["kind"], m["order"]): m["f_Hz"] for m in truth.get("modes", [])}
    return {
        "campaign": DEMO_CAMPAIGN,
        "out": str(out),
        "store": str(store.root),
        "report": str(report),
        "files": len(ingest["files"]),
        "qa_warnings": sum(q["severity"] != "info" for q in ingest["qa"]),
        "modes": [
            {**m, "f_true_Hz": truth_modes.get((m["kind"], m["order"]))} for m in oma["modes"]
        ],
        "EI_Nm2": beam["EI_Nm2"],
        "EI_std_Nm2": beam["EI_std_Nm2"],
        "EI_true_Nm2": truth["structure"]["EI"],
        "modes_used": beam["modes_used"],
        "passages": rows,
        "timings_s": clock.timings,
        "cpu_s": clock.cpu_s,
        "elapsed_s": time.perf_counter() - clock.start,
    }


def _print(s: dict) -> None:
    print(f"ballast demo: synthetic campaign {s['campaign']} in {s['out']}")
    print(f"  ingest: {s['files']} files, {s['qa_warnings']} QA warning(s)")
    print("  modes (SSI-COV), with the synthetic truth a field campaign would not have:")
    for m in s["modes"]:
        truth = (
            f"truth {m['f_true_Hz']:.4f} Hz ({100 * (m['f_Hz'] / m['f_true_Hz'] - 1):+.2f} %)"
            if m["f_true_Hz"]
            else ""
        )
        print(
            f"    {m['kind']:<8} {m['order']}  {m['f_Hz']:8.4f} +- {m['f_std_Hz']:.4f} Hz  "
            f"zeta {100 * m['zeta']:.2f} %   {truth}"
        )
    rel = 100 * (s["EI_Nm2"] / s["EI_true_Nm2"] - 1)
    print(
        f"  beam: EI = {s['EI_Nm2']:.5e} +- {s['EI_std_Nm2']:.1e} N m^2 from bending modes "
        f"{s['modes_used']} (truth {s['EI_true_Nm2']:.5e}, {rel:+.2f} %)"
    )
    for p in s["passages"]:
        weights = "known weights" if p["weights_known"] else "unknown weights"
        print(f"  passage {p['passage']} ({p['train']}, {weights}, {p['speed_kmh']:g} km/h):")
        for st in p["steps"]:
            print(
                f"    {st['model_version']}  {st['model_name']:<34} error {st['error']:.5f} = "
                f"{st['error'] / st['noise_floor']:5.2f} x noise floor  -> {st['verdict']}"
            )
        found = ", ".join(p["effects_found"]) or "nothing"
        print(f"    found: {found}   (hidden: {', '.join(p['hidden_effects'])})")
    print(f"  report: {s['report']}")
    print(f"  store:  {s['store']}  (e.g. ballast ledger {s['campaign']} --store {s['store']})")
    print(
        f"  time:   {s['elapsed_s']:.0f} s ({sum(s['cpu_s'].values()):.0f} s of CPU); "
        "the time-stepping effects are left out of the demo's candidates"
    )


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the demo and print its summary."""
    summary = run_demo(
        Path(args.out),
        ambient_minutes=args.ambient_minutes,
        passages=args.passages,
        sobol_n=args.sobol_n,
        velocity_step_kmh=args.velocity_step,
        workers=args.workers,
    )
    Path(args.out, "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    if args.json:
        emit_json(summary)
    else:
        _print(summary)
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``ballast demo``."""
    p = sub.add_parser("demo", help="the whole pipeline on the embedded synthetic campaign")
    p.add_argument(
        "--out", default="ballast-demo", help="folder for everything (default ./ballast-demo)"
    )
    p.add_argument(
        "--ambient-minutes",
        type=positive_float,
        default=20.0,
        help="length of the ambient record (default 20)",
    )
    p.add_argument("--passages", nargs="+", help="passages to run (default P1 P2 P3)")
    p.add_argument(
        "--sobol-n", type=power_of_two, default=32, help="Saltelli base sample (default 32)"
    )
    p.add_argument(
        "--velocity-step",
        type=positive_float,
        default=10.0,
        help="velocity study step, km/h (default 10)",
    )
    p.add_argument(
        "--workers", type=positive_int, default=None, help="processes (default: every CPU)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_demo)

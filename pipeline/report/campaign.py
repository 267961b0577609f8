"""The campaign report: the whole story of a campaign on one self-contained HTML page.

Sections: data quality; modes (stabilization diagram over the spectrum, mode shapes along the
span for both rows of sensors); beam updating (the objective); one section per passage (the
ledger of model versions, each version's measured and simulated record with the residual and
its windows, the diagnosis ranking, the ledger plot); sensitivity and identifiability (Sobol
bars, the verdict of every fitted parameter); the velocity study with the passages' speeds.
:func:`build_report` takes the data already read (the CLI reads it from the store).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.physics.velocity import VelocityStudy
from pipeline.report import figures
from pipeline.report.html import Figure, Heading, Paragraph, Section, Table, render_page

#: Section ids, in page order (a test checks each is there).
SECTIONS = ("qa", "modes", "beam", "passages", "sensitivity", "velocity")


@dataclass
class VersionData:
    """One model version on one passage: its ledger entry, calibration and diagnosis."""

    model_version: str
    model_name: str
    parent: str | None
    error: float
    noise_floor: float
    correlation: float
    params: dict[str, dict]
    diagnosis: dict | None = None
    figure_png: bytes | None = None


@dataclass
class PassageData:
    """A passage and the versions calibrated on it, in calibration order."""

    id: str
    train: str
    speed_kmh: float
    weights_known: bool
    versions: list[VersionData]
    sobol: dict | None = None
    sobol_version: str | None = None


@dataclass
class ReportData:
    """Everything the report shows, read from the store."""

    campaign: str
    span_m: float
    qa: list[dict]
    files: list[dict]
    modes: list[dict]
    poles: list[dict]
    psd: tuple[object, object]
    f_max_Hz: float
    sensors: list[dict]
    beam: dict | None
    beam_update: object | None
    passages: list[PassageData]
    velocity: list[tuple[str, VelocityStudy, dict[str, float]]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _png(make, *args, **kwargs) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = make(*args, Path(tmp) / "figure.png", **kwargs)
        return Path(path).read_bytes()


def _qa_section(d: ReportData) -> Section:
    sev = {"error": 0, "warning": 1, "info": 2}
    rows = sorted(d.qa, key=lambda q: (sev.get(q["severity"], 3), q["stream"], q["check"]))
    n_warn = sum(q["severity"] == "warning" for q in rows)
    n_err = sum(q["severity"] == "error" for q in rows)
    items = [
        Paragraph(
            f"{len(d.files)} files ingested; {len(rows)} QA findings: {n_err} error(s), "
            f"{n_warn} warning(s). Look at the shaded rows first: warnings (yellow) say what was "
            "corrected or assumed, errors (red) what could not be used."
        ),
        Table(
            ["severity", "stream", "check", "value", "unit", "message"],
            [
                [q["severity"], q["stream"], q["check"], q["value"], q["unit"], q["message"]]
                for q in rows
            ],
            row_class=[q["severity"] if q["severity"] != "info" else "" for q in rows],
        ),
    ]
    if d.files:
        items.append(
            Table(
                ["file", "kind", "samples", "sha256"],
                [[f["path"], f["kind"], f["samples"], f["sha256"][:16]] for f in d.files],
            )
        )
    return Section("qa", "Data quality", items)


def _modes_section(d: ReportData) -> Section:
    items: list = [
        Table(
            ["kind", "order", "f (Hz)", "std f (Hz)", "zeta (%)", "std zeta (%)", "MPC"],
            [
                [
                    m["kind"],
                    m["order"],
                    m["f_Hz"],
                    m["f_std_Hz"],
                    100 * m["zeta"],
                    100 * m["zeta_std"],
                    m["mpc"],
                ]
                for m in d.modes
            ],
        )
    ]
    if d.poles:
        items.append(
            Figure(
                _png(
                    figures.plot_stabilization_rows,
                    d.poles,
                    d.modes,
                    d.psd[0],
                    d.psd[1],
                    f_max_Hz=d.f_max_Hz,
                ),
                "Stabilization diagram: every pole of the SSI-COV estimator by model order, "
                "filled where it is stable from one order to the next, over the summed spectrum "
                "of the accelerometers (grey, right axis). Look for vertical columns of filled "
                "dots standing on the spectrum's peaks: those are the identified modes (red); "
                "scattered crosses are noise poles.",
                "stabilization diagram",
            )
        )
    if d.modes and d.sensors:
        items.append(
            Figure(
                _png(figures.plot_mode_shapes, d.modes, d.sensors, d.span_m),
                "Mode shapes along the span, one line per row of accelerometers (by transverse "
                "position y), pinned ends added at x = 0 and L. Bending modes have both rows in "
                "phase and follow sin(n pi x / L) (dotted); torsion modes have the rows in "
                "opposition. Look for a row that departs from the other in a bending mode: it "
                "points at a sensor or a clock problem.",
                "mode shapes",
            )
        )
    return Section("modes", "Modes (operational modal analysis)", items)


def _beam_section(d: ReportData) -> Section:
    if d.beam is None:
        return Section("beam", "Beam updating", [Paragraph("No beam update in the store.")])
    b = d.beam
    rows = [
        [n, fe, ft, 100 * (fe - ft) / fe, mac]
        for n, fe, ft, mac in zip(
            b["modes_used"], b["f_exp_Hz"], b["f_theo_Hz"], b["mac"], strict=False
        )
    ]
    items: list = [
        Paragraph(
            f"EI = {b['EI_Nm2']:.5e} +- {b['EI_std_Nm2']:.2e} N m^2 of the equivalent "
            f"Euler-Bernoulli beam from bending mode(s) {b['modes_used']}."
        ),
        Table(
            ["bending mode", "f identified (Hz)", "f model (Hz)", "diff (%)", "MAC vs sin"], rows
        ),
    ]
    if d.beam_update is not None:
        items.append(
            Figure(
                _png(figures.plot_objective, d.beam_update),
                "The updating objective J(EI), the weighted squared relative frequency errors "
                "(the paper's Eq. 17), against EI. Look for one sharp minimum (red line): a "
                "flat or double-welled curve would mean the modes disagree about EI.",
                "beam updating objective",
            )
        )
    return Section("beam", "Beam updating", items)


def _candidates_table(diag: dict) -> Table:
    rows, classes = [], []
    for c in diag["candidates"]:
        params = ", ".join(f"{k} = {v:.4g}" for k, v in (c.get("params") or {}).items())
        rows.append(
            [
                c["effect"],
                c["p_value"],
                c["expected_error"],
                c["refit_error"],
                c["bic_drop"],
                params,
            ]
        )
        classes.append("warning" if c["effect"] == diag["verdict"] else "")
    return Table(
        ["candidate", "score p-value", "expected error", "refit error", "BIC drop", "refit params"],
        rows,
        row_class=classes,
    )


def _passage_section(d: ReportData, p: PassageData) -> list:
    weights = "known weights" if p.weights_known else "unknown weights (load_scale in the base)"
    items: list = [
        Heading(f"Passage {p.id}: {p.train}, {weights}, {p.speed_kmh:g} km/h"),
        Table(
            ["#", "version", "name", "parent", "error", "error / noise floor", "cosine", "verdict"],
            [
                [
                    i + 1,
                    v.model_version,
                    v.model_name,
                    v.parent or "-",
                    v.error,
                    v.error / v.noise_floor,
                    v.correlation,
                    v.diagnosis["verdict"] if v.diagnosis else "(not diagnosed)",
                ]
                for i, v in enumerate(p.versions)
            ],
        ),
    ]
    for v in p.versions:
        items.append(Heading(f"{p.id}, version {v.model_version} ({v.model_name})"))
        if v.diagnosis is not None:
            items.append(Paragraph(f"Verdict: {v.diagnosis['verdict']}. {v.diagnosis['reason']}"))
        if v.figure_png:
            items.append(
                Figure(
                    v.figure_png,
                    f"Passage {p.id} under {v.model_name}: measured (grey) and simulated (red) "
                    "midspan deflection, with the best candidate's refit (green, dashed) when "
                    "the diagnosis found one; below, the residual with the +-2 sigma noise band "
                    "(blue), alternate vehicle transit windows shaded grey and the window with "
                    "the largest error in orange. Look at whether the residual leaves the band "
                    "and where: a model that explains the record leaves only noise.",
                    f"passage {p.id} version {v.model_version}",
                )
            )
        else:
            items.append(Paragraph("No figure of this version in the store.", note=True))
        if v.diagnosis is not None and v.diagnosis["candidates"]:
            items.append(
                Paragraph(
                    "Diagnosis ranking (refitted candidates by BIC drop, then the others by "
                    "score p-value; the verdict's row is shaded). The expected error is what the "
                    "linearised step predicts, the refit error what the fit reached.",
                    note=True,
                )
            )
            items.append(_candidates_table(v.diagnosis))
    ledger_rows = [
        {
            "passage": p.id,
            "model_version": v.model_version,
            "model_name": v.model_name,
            "error": v.error,
            "created_at": i,
        }
        for i, v in enumerate(p.versions)
    ]
    if ledger_rows:
        items.append(
            Figure(
                _png(
                    figures.plot_ledger,
                    ledger_rows,
                    noise_floor={p.id: p.versions[-1].noise_floor},
                ),
                f"Ledger of passage {p.id}: the Eq. 25 error of each model version in the order "
                "they were calibrated (log scale), the dotted line the noise floor. Look at "
                "whether the error falls version after version and ends near the floor; a last "
                "version well above it is what the library cannot explain.",
                f"ledger {p.id}",
            )
        )
    return items


def _sensitivity_section(d: ReportData) -> Section:
    items: list = [
        Paragraph(
            "Sobol indices of each passage's final version over the declared parameter ranges, "
            "for the peak deflection and the Eq. 19 cosine with the measured record; then the "
            "identifiability verdict of every fitted parameter from its calibration (curvature "
            "and a local Sobol study of the misfit: both must say constrained)."
        )
    ]
    for p in d.passages:
        items.append(Heading(f"Passage {p.id}"))
        if p.sobol:
            items.append(
                Figure(
                    _png(
                        figures.plot_sobol,
                        p.sobol,
                        title=f"{p.id}, version {p.sobol_version}: Sobol indices",
                    ),
                    f"Sobol first-order (S1, blue) and total (ST, orange) indices for passage "
                    f"{p.id}, with 95 % intervals. Look for parameters whose ST is near zero: "
                    "they do not move that output over their range; ST well above S1 means a "
                    "parameter acts through interactions.",
                    f"sobol {p.id}",
                )
            )
        if p.versions:
            final = p.versions[-1]
            rows, classes = [], []
            for k, v in final.params.items():
                if not v.get("fitted", v.get("std") is not None):
                    continue
                ident = v.get("identifiable")
                rows.append(
                    [
                        k,
                        v["value"],
                        v.get("std") if v.get("std") is not None else math.nan,
                        "yes" if ident else ("no" if ident is False else "-"),
                        v.get("verdict") or "-",
                        v.get("reason") or "",
                    ]
                )
                classes.append("warning" if ident is False else "")
            items.append(
                Table(
                    ["parameter", "value", "std", "identifiable", "verdict", "reason"],
                    rows,
                    caption=f"{p.id}, final version {final.model_version} ({final.model_name})",
                    row_class=classes,
                )
            )
    return Section("sensitivity", "Sensitivity and identifiability", items)


def _velocity_section(d: ReportData) -> Section:
    items: list = []
    for train, study, marks in d.velocity:
        items.append(
            Figure(
                _png(
                    figures.plot_velocity_study,
                    study,
                    marks=marks,
                    title=f"Velocity study, train {train}, f1 = {study.f1_Hz:.3f} Hz",
                ),
                f"Dynamic amplification of the midspan deflection against the paper's alpha = "
                f"v / (L_v f1) for train {train} (L_v = {study.L_v_m:g} m), one curve per bridge "
                "damping ratio; the dashed lines mark the passages' speeds, the grey ones the "
                "resonances alpha = 1/i. Look at how far each passage sits from a resonance and "
                "how much the damping changes the amplification there.",
                f"velocity study {train}",
            )
        )
    if not items:
        items.append(Paragraph("No passage: no velocity study."))
    return Section("velocity", "Velocity study", items)


def build_report(d: ReportData) -> str:
    """The report's HTML (one self-contained page)."""
    n_versions = sum(len(p.versions) for p in d.passages)
    intro = [
        f"Campaign {d.campaign}: span {d.span_m:g} m, {len(d.modes)} identified modes, "
        f"{len(d.passages)} passage(s), {n_versions} calibrated model version(s).",
        *d.notes,
    ]
    passages: list = []
    for p in d.passages:
        passages.extend(_passage_section(d, p))
    if not passages:
        passages.append(Paragraph("No passage has been calibrated yet."))
    sections = [
        _qa_section(d),
        _modes_section(d),
        _beam_section(d),
        Section("passages", "Passages: model versions and diagnoses", passages),
        _sensitivity_section(d),
        _velocity_section(d),
    ]
    return render_page(f"ballast report: {d.campaign}", intro, sections)

"""The monitoring page of the HTML report: one structure over its campaigns
(``ballast monitor STRUCTURE --report FILE.html``; docs/monitoring.md).

The page shows each parameter's trend over the campaigns with one-sigma error bars (the real
changes against the previous campaign in red), the campaigns' table, the temperature trends,
and per pair of campaigns what changed, its size, its uncertainty and its z, with the notes
(agreements, disagreements, what the temperature data allow, the passage evidence).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from pipeline.monitoring.estimates import COMPLIANCE, EI, ZETA
from pipeline.monitoring.figures import plot_trends
from pipeline.report.html import Figure, Heading, Paragraph, Section, Table, render_page
from stages.monitor import MonitorResult
from storage.files import write_text_via_temporary

#: The named and evidence parameters' keys in ``Monitoring.as_json()["campaigns"]``.
CAMPAIGN_KEY = {EI: "EI_Nm2", COMPLIANCE: "bearing_compliance_m_N", ZETA: "zeta1"}


def _changed(out: dict) -> set[tuple[str, str]]:
    return {
        (p["to"], CAMPAIGN_KEY.get(q["name"], q["name"]))
        for p in out["changes"]
        if p["kind"] == "consecutive"
        for q in p["params"] + p["evidence"]
        if q["real"]
    }


def _figure(out: dict) -> Figure:
    with tempfile.TemporaryDirectory() as tmp:
        path = plot_trends(out["campaigns"], _changed(out), Path(tmp) / "trends.png")
        png = path.read_bytes()
    return Figure(
        png,
        "Each parameter over the campaigns (time order), error bars one standard deviation; "
        "red: changed against the previous campaign beyond the test's threshold (the "
        "temperature trend removed where one is identified). Pinned supports are drawn at "
        "compliance 0 with the softest compliance one sigma hides.",
        "parameter trends over the campaigns",
    )


def _campaigns_table(out: dict) -> Table:
    cols = ["campaign", "date", "T (C)", "supports", "EI (N m^2)", "sigma", "compliance (m/N)"]
    cols += ["sigma", "zeta1", "f1 (Hz)", "f2/f1"]
    rows = [
        [
            c["campaign_id"],
            c["date"],
            c["deck_temperature_C"],
            c["supports"],
            c["EI_Nm2"],
            c["EI_Nm2_std"],
            c["bearing_compliance_m_N"],
            c["bearing_compliance_m_N_std"],
            c["zeta1"],
            c["f1_Hz"],
            c["f2_f1"],
        ]
        for c in out["campaigns"]
    ]
    return Table(cols, rows)


def _pair_items(p: dict) -> list:
    head = f"{p['from']} -> {p['to']} ({p['kind']}): {p['verdict']}"
    rows = [
        [q["name"], q["before"], q["after"], q["delta"], q["delta_std"], q["z"], q["real"]]
        for q in p["params"] + p["evidence"]
    ]
    classes = ["warning" if q["real"] else "" for q in p["params"] + p["evidence"]]
    items = [Heading(head + (": " + ", ".join(p["changed"]) if p["changed"] else ""))]
    items.append(
        Table(["parameter", "before", "after", "change", "sigma", "z", "real"], rows, "", classes)
    )
    items += [Paragraph(n, note=True) for n in p["notes"]]
    return items


def build_monitor_page(result: MonitorResult) -> str:
    """The structure's monitoring page (self-contained HTML)."""
    out = result.as_json()
    intro = [
        f"Structure {out['structure']}: {len(out['campaigns'])} campaign(s). A change is real "
        f"when |z| > {out['z_crit']:.2f}: a family-wise false-alarm level of {out['alpha']:g} "
        "per pair of campaigns over the named parameters (docs/monitoring.md).",
        *out["notes"],
    ]
    trends = [
        Paragraph(
            f"{name}: "
            + (f"{100 * t['slope_rel_per_K']:+.3f} %/K" if t["identified"] else "not identified")
            + f" ({t['note']})"
        )
        for name, t in out["trends"].items()
    ]
    pairs = [i for p in out["changes"] for i in _pair_items(p)]
    sections = [
        Section("trends", "Parameters over the campaigns", [_figure(out), _campaigns_table(out)]),
        Section("temperature", "Temperature trends", trends),
        Section(
            "changes", "What changed", pairs or [Paragraph("One campaign: nothing to compare.")]
        ),
    ]
    return render_page(f"Monitoring: {out['structure']}", intro, sections)


def write_monitor_page(result: MonitorResult, out: Path) -> Path:
    """Write the page atomically to ``out``; returns the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_text_via_temporary(out, build_monitor_page(result))

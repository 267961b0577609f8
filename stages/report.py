"""The report stage: read what the other stages wrote for a campaign and write its HTML page.

``ballast report`` calls :func:`write_report`; :func:`gather` reads the store into
:class:`pipeline.report.campaign.ReportData` (QA, poles and modes, the beam update, ledger,
calibrations, diagnoses, sensitivity, the diagnosis figures under ``figures/``) and recomputes
the spectrum, the updating objective and the velocity study.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.signal

from pipeline.physics.assembly import Beam
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.velocity import velocity_study
from pipeline.report.campaign import PassageData, ReportData, VersionData, build_report
from pipeline.updating.beam import update_beam
from schemas.campaign import Manifest
from stages.errors import StageInputError
from storage.delta import Store
from storage.files import figure_path, write_text_via_temporary
from storage.raw import NotInStore, accel_records, campaign_manifest, latest_ingest
from storage.rows import campaign_rows, latest, latest_per, latest_run, written_order

#: Damping ratios of the report's velocity study (the calibrated one is added).
VELOCITY_ZETAS = (0.0, 0.01, 0.05)
#: What one sensitivity run shares: the model version and the input hash.
SOBOL_RUN = ("model_version", "input_hash")


@dataclass(frozen=True)
class ReportSettings:
    """What ``ballast report`` asks for."""

    campaign: str
    out: Path
    velocity_step_kmh: float = 5.0


@dataclass(frozen=True)
class ReportResult:
    """The written page."""

    path: Path
    bytes: int


def _spectrum(store: Store, campaign: str, sensors: list[dict], poles: list[dict]):
    """The summed Welch spectrum of the vertical accelerometers, and the plot's top frequency."""
    if not (sensors and poles):
        return (np.zeros(0), np.zeros(0)), 50.0
    try:
        y, fs, _ = accel_records(store, campaign, [s["id"] for s in sensors])
    except (NotInStore, ValueError):  # gaps or mixed rates: the page goes without a spectrum
        return (np.zeros(0), np.zeros(0)), 50.0
    f_psd, p = scipy.signal.welch(y, fs, nperseg=min(4096, y.shape[1]), axis=1)
    return (f_psd, p.sum(axis=0)), min(fs / 2, 1.15 * max(r["f_Hz"] for r in poles))


def _beam(row: dict | None, modes: list[dict], manifest: Manifest):
    """The latest beam update (``row``) as the report shows it, and the updating objective
    recomputed."""
    if row is None:
        return None, None
    b = manifest.bridge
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
    if len(f_exp) != len(used):
        return beam, None
    stds = [bending[n]["f_std_Hz"] for n in used]
    update = update_beam(
        f_exp,
        span_m=b.span_m,
        mass_kg_m=b.mass_per_length_kg_m,
        modes=used,
        f_std_Hz=stds if all(np.isfinite(stds)) else None,
        track=Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None,
    )
    return beam, update


def _versions(store: Store, campaign: str, passage: str) -> list[VersionData]:
    """The passage's model versions in calibration order, each with its calibration,
    diagnosis and figure."""
    ledger = campaign_rows(store, "ledger", campaign, passage=passage)
    cals = latest_per(store, "calibrations", campaign, "passage", "model_version")
    diags = latest_per(store, "diagnoses", campaign, "passage", "model_version")
    out = []
    for r in written_order(ledger):
        cal = cals.get((passage, r["model_version"]))
        diag = diags.get((passage, r["model_version"]))
        version = {"passage": passage, "model_version": r["model_version"]}
        fig = figure_path(store, campaign, "diagnosis", **version)
        if not fig.is_file():
            fig = figure_path(store, campaign, "calibration", **version)
        out.append(
            VersionData(
                model_version=r["model_version"],
                model_name=r["model_name"] or r["model_version"],
                parent=r["parent"],
                error=r["error"],
                noise_floor=cal["noise_floor"] if cal else float("nan"),
                correlation=r["correlation"],
                params=json.loads(cal["params"]) if cal else {},
                diagnosis=json.loads(diag["report"]) if diag else None,
                figure_png=fig.read_bytes() if fig.is_file() else None,
            )
        )
    return out


def _sobol(store: Store, campaign: str, passage: str) -> tuple[dict | None, str | None]:
    """The latest sensitivity run of a passage (one model version and input hash): indices per
    output and parameter, and the version."""
    run = latest_run(store, "sensitivity", campaign, same=SOBOL_RUN, passage=passage)
    if not run:
        return None, None
    sobol: dict = {}
    for s in run:
        sobol.setdefault(s["output"], {})[s["param"]] = {
            k: s[k] for k in ("S1", "S1_conf", "ST", "ST_conf")
        }
    return sobol, run[0]["model_version"]


def _passages(store: Store, campaign: str, manifest: Manifest) -> list[PassageData]:
    out = []
    for mp in manifest.passages:
        sobol, sobol_version = _sobol(store, campaign, mp.id)
        out.append(
            PassageData(
                id=mp.id,
                train=mp.train,
                speed_kmh=mp.speed_kmh,
                weights_known=manifest.trains[mp.train].weights_known,
                versions=_versions(store, campaign, mp.id),
                sobol=sobol,
                sobol_version=sobol_version,
            )
        )
    return out


def _velocity(
    manifest: Manifest,
    ei: float,
    zetas: list[float],
    step_kmh: float,
    progress: Callable[[int, int], None] | None,
) -> list:
    """The velocity study of each train on the updated beam, the passages' speeds marked."""
    b = manifest.bridge
    speeds = np.arange(20.0, 300.0 + 1e-9, step_kmh)
    trains = sorted({p.train for p in manifest.passages})
    total, done = len(trains) * len(speeds) * len(zetas), 0

    def tick(_d: int, _t: int) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    out = []
    for train in trains:
        first = next(p for p in manifest.passages if p.train == train)
        case = BridgeCase.for_passage(manifest, first.id, float(ei), (b.span_m / 2,))
        study = velocity_study(Model(case), zetas=zetas, speeds_kmh=speeds, progress=tick)
        marks = {
            f"{p.id} {p.speed_kmh:g} km/h": p.speed_kmh
            for p in manifest.passages
            if p.train == train
        }
        out.append((train, study, marks))
    return out


def gather(
    store: Store,
    campaign: str,
    *,
    velocity_step_kmh: float = 5.0,
    progress: Callable[[int, int], None] | None = None,
) -> ReportData:
    """Read a campaign's results from the store into :class:`ReportData`.

    Raises
    ------
    StageInputError
        When the campaign was never ingested into ``store``.
    """
    try:
        manifest = campaign_manifest(store, campaign)
        ingest = latest_ingest(store, campaign)
    except NotInStore as exc:
        raise StageInputError(str(exc)) from None
    qa = campaign_rows(store, "qa", campaign, input_hash=ingest["input_hash"])
    modes = sorted(latest_run(store, "modes", campaign), key=lambda m: m["f_Hz"])
    for m in modes:
        m["shape"] = json.loads(m["shape"])
    poles = latest_run(store, "poles", campaign)
    sensors = [
        {"id": a.id, "x_m": a.x_m, "y_m": a.y_m}
        for a in manifest.accelerometers
        if a.direction == "z"
    ]
    psd, f_max = _spectrum(store, campaign, sensors, poles)
    beam, update = _beam(latest(store, "beam_updates", campaign), modes, manifest)
    passages = _passages(store, campaign, manifest)
    zetas = [
        p.versions[-1].params["bridge_damping.zeta"]["value"]
        for p in passages
        if p.versions and "bridge_damping.zeta" in p.versions[-1].params
    ]
    mean_zeta = [round(float(np.mean(zetas)), 4)] if zetas else []
    ei = beam["EI_Nm2"] if beam else manifest.bridge.EI_Nm2
    velocity = []
    if ei is not None:
        study_zetas = sorted({*VELOCITY_ZETAS, *mean_zeta})
        velocity = _velocity(manifest, ei, study_zetas, velocity_step_kmh, progress)
    notes = []
    if zetas:
        notes.append(
            f"The velocity study includes the calibrated damping ratio (mean over the passages' "
            f"final versions: {np.mean(zetas):.4f})."
        )
    return ReportData(
        campaign=campaign,
        span_m=manifest.bridge.span_m,
        qa=qa,
        files=json.loads(ingest["files"]) if ingest.get("files") else [],
        modes=modes,
        poles=poles,
        psd=psd,
        f_max_Hz=f_max,
        sensors=sensors,
        beam=beam,
        beam_update=update,
        passages=passages,
        velocity=velocity,
        notes=notes,
    )


def write_report(
    store: Store,
    settings: ReportSettings,
    progress: Callable[[int, int], None] | None = None,
) -> ReportResult:
    """Build the campaign's report and write it atomically to ``settings.out``."""
    data = gather(
        store, settings.campaign, velocity_step_kmh=settings.velocity_step_kmh, progress=progress
    )
    text = build_report(data)
    out = Path(settings.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_via_temporary(out, text)
    return ReportResult(path=out, bytes=out.stat().st_size)

"""The beam-updating stage: EI of the equivalent beam from a campaign's identified bending
modes, with what the modes say about the supports (``ballast update-beam``, the
``update-beam`` flow)."""

from __future__ import annotations

import json
import uuid
from dataclasses import dataclass

import numpy as np

from stages.errors import StageInputError
from stages.modes import figure_dir
from storage.delta import Store
from storage.files import figure_path
from storage.raw import NotInStore, campaign_manifest
from storage.results import identified_bending, write_beam_findings, write_beam_update


class ModeMismatch(ValueError):
    """No identified bending mode is the pinned beam's mode of its order: nothing to fit EI to."""


@dataclass
class BeamStage:
    """What beam updating gives (:func:`update_beam_from_modes`).

    Attributes
    ----------
    update : BeamUpdate
        EI fitted to the modes consistent with the pinned beam.
    macs : list of float
        MACs of the used modes' shapes against the sines, aligned with ``update.modes_used``.
    supports : SupportAssessment
        Every identified mode's check and what they say about the supports.
    findings : list of Finding
        QA/updating findings (modes left out, support conditions); none for pinned supports.
    f_exp_Hz : list of float
        The used modes' identified frequencies (Hz).
    """

    update: object
    macs: list[float]
    supports: object
    findings: list
    f_exp_Hz: list[float]


def _mode_shapes(manifest, bending: list[dict]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each mode's shape at the manifest's accelerometers and their positions x (m)."""
    sensors = {a.id: a for a in manifest.accelerometers}
    shapes, xs = [], []
    for m in bending:
        shape = json.loads(m["shape"])
        ids = [k for k in shape if k in sensors]
        shapes.append(np.array([shape[k] for k in ids]))
        xs.append(np.array([sensors[k].x_m for k in ids]))
    return shapes, xs


def update_beam_from_modes(manifest, bending: list[dict], campaign: str = "") -> BeamStage:
    """Beam updating from identified bending ``modes`` rows.

    The modes whose shape is not the pinned beam's mode of their order (MAC below
    :data:`pipeline.updating.beam.MAC_MIN`) are left out with a finding that says whether they
    are that mode of a beam whose supports are not pinned or not a mode of the beam at all (a
    short ambient record can miss a mode and number the next in its place); when ``f2 / f1``
    departs from the pinned beam's, EI comes from mode 1 alone (:mod:`pipeline.updating.supports`).
    Raises :class:`ModeMismatch` when no mode is left.
    """
    from pipeline.physics.assembly import Beam
    from pipeline.updating.supports import assess_supports, support_findings

    b = manifest.bridge
    track = Beam(b.track.mass_per_length_kg_m, b.track.EI_Nm2) if b.track else None
    stds = [m["f_std_Hz"] for m in bending]
    f_std = stds if all(np.isfinite(stds)) else None
    shapes, xs = _mode_shapes(manifest, bending)
    supports = assess_supports(
        [m["order"] for m in bending],
        [m["f_Hz"] for m in bending],
        shapes,
        xs,
        span_m=b.span_m,
        mass_kg_m=b.mass_per_length_kg_m,
        f_std_Hz=f_std,
        track=track,
    )
    use = supports.use()
    if not use:
        lines = "; ".join(f.message for f in support_findings(supports, float("nan"), []))
        raise ModeMismatch(f"campaign {campaign!r}: no mode to fit EI to: {lines}")
    update = _pinned_update(bending, use, f_std, b, track)
    return BeamStage(
        update=update,
        macs=[supports.checks[i].mac_pinned for i in use],
        supports=supports,
        findings=support_findings(supports, update.EI_Nm2, update.modes_used),
        f_exp_Hz=[bending[i]["f_Hz"] for i in use],
    )


def _pinned_update(bending: list[dict], use: list[int], f_std, bridge, track):
    """The pinned beam's EI from the modes ``use`` (indices into ``bending``)."""
    from pipeline.updating.beam import update_beam

    return update_beam(
        [bending[i]["f_Hz"] for i in use],
        span_m=bridge.span_m,
        mass_kg_m=bridge.mass_per_length_kg_m,
        modes=[bending[i]["order"] for i in use],
        f_std_Hz=None if f_std is None else [f_std[i] for i in use],
        track=track,
    )


@dataclass(frozen=True)
class BeamSettings:
    """Which identified modes update the beam.

    Parameters
    ----------
    modes : tuple of int, optional
        Bending mode orders to use (default: every identified one).
    """

    modes: tuple[int, ...] | None = None


@dataclass
class BeamResult:
    """A beam update as written: the identification it came from and the stage's record."""

    campaign: str
    input_hash: str
    stage: BeamStage
    figure: str

    def as_json(self) -> dict:
        """The ``ballast update-beam --json`` object."""
        update, stage = self.stage.update, self.stage
        return {
            "campaign": self.campaign,
            "EI_Nm2": update.EI_Nm2,
            "EI_std_Nm2": update.EI_std_Nm2,
            "f_theo_Hz": update.f_theo_Hz,
            "mac": stage.macs,
            "modes_used": update.modes_used,
            "f_exp_Hz": stage.f_exp_Hz,
            "h_m": update.h_m,
            "figure": self.figure,
            "mode_checks": [c.as_dict() for c in stage.supports.checks],
            "supports": stage.supports.as_dict(),
            "findings": [f.as_dict() for f in stage.findings],
        }


def update_beam(
    store: Store,
    campaign: str,
    settings: BeamSettings = BeamSettings(),
    *,
    run_id: str | None = None,
) -> BeamResult:
    """Read the campaign's latest bending modes, fit the beam, write the ``beam_updates`` row,
    the findings' ``qa`` rows (provenance: the identification's input hash) and the objective
    figure.

    Raises
    ------
    StageInputError
        No identified modes, or none consistent with the pinned beam.
    """
    run_id = run_id or uuid.uuid4().hex[:12]
    modes = list(settings.modes) if settings.modes else None
    try:
        manifest = campaign_manifest(store, campaign)
        latest, bending = identified_bending(store, campaign, modes)
        figure_dir(store, campaign)  # before any commit: the figure is written last
        stage = update_beam_from_modes(manifest, bending, campaign)
    except (NotInStore, ModeMismatch) as exc:
        raise StageInputError(str(exc)) from None
    write_beam_update(store, campaign, stage.update, stage.macs, latest, run_id)
    write_beam_findings(store, campaign, stage.findings, latest, run_id)
    from pipeline.report.figures import plot_objective

    fig = plot_objective(stage.update, figure_path(store, campaign, "objective"))
    return BeamResult(campaign=campaign, input_hash=latest, stage=stage, figure=str(fig))

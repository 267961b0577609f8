"""Passage evidence: the earlier campaign's beam, as its modes found it, on the later
campaign's train passage, against the same beam on its own campaign's passage.

The model is the equivalent beam of campaign i (EI, the bearings' compliance where the supports
finding says ``elastic_bearings``, pinned otherwise, and ``bridge_damping`` at the identified
zeta1) with the record's own form (``axle_loads``: the manifest's axles; ``held_track`` at its
declared embankment: the rail continuous onto the approaches). The record's alignment is fitted
(``base.t_entry_s``, ``base.offset_m``) and EI within the interval the modal z-test accepts as
no change (``EI +- z_crit sigma_d``, sigma_d the pair's standard deviation of the EI change);
the bearings and the damping stay as the modes found them: a local least-squares fit, seconds.
On the later campaign's passage the interval's centre is moved by the temperature trend to that
day's deck temperature where the trend is identified. The earlier passage gets the same
interval about the earlier EI.

Each fit leaves an Eq. 25 error over its noise floor, ``r``. What the beam misses on its own
passage (model form, its parameters' errors, the noise) it misses on an unchanged bridge's next
passage too; a change adds a misfit. The excess ``sqrt(max(r_new^2 - r_own^2, 0))`` is that
added misfit in noise floors (the misfits add in quadrature, roughly, for independent parts);
the passage says the bridge changed when it exceeds :data:`EXCESS_FLOORS`, the diagnosis's own
rule for a misfit worth explaining (``PRACTICAL_FLOORS``, docs/diagnosis.md). The windows and
bands carrying the excess say where (docs/monitoring.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pipeline.calibration.fit import calibrate
from pipeline.diagnosis.diagnose import PRACTICAL_FLOORS, where_it_misses
from pipeline.diagnosis.loop import version_from_text
from pipeline.monitoring.compare import PairResult
from pipeline.monitoring.estimates import COMPLIANCE, EI, ZETA, CampaignEstimate
from pipeline.physics.model import BridgeCase, Model
from pipeline.signal.passage import PassageRecord

ALIGN = ("base.t_entry_s", "base.offset_m")
"""The parameters always fitted on a passage: where the record sits."""
EXCESS_FLOORS = PRACTICAL_FLOORS
"""Added misfit (noise floors) above which the passage says the bridge changed."""


@dataclass(frozen=True)
class BeamState:
    """The structure as a campaign's modes found it (SI units).

    Attributes
    ----------
    EI_Nm2 : float
        The deck's bending stiffness (N m^2).
    compliance_m_N : float
        The bearings' vertical compliance per support (m/N); 0: pinned.
    zeta : float
        The first mode's damping ratio.
    EI_halfwidth_Nm2 : float
        EI is fitted within ``EI_Nm2 +- EI_halfwidth_Nm2`` (0: held).
    """

    EI_Nm2: float
    compliance_m_N: float
    zeta: float
    EI_halfwidth_Nm2: float = 0.0

    def model_text(self) -> str:
        """The model file (TOML) of this beam with the record's form."""
        text = 'name = "monitor-beam"\n[base]\n'
        if self.EI_halfwidth_Nm2 > 0:
            lo, hi = self.EI_Nm2 - self.EI_halfwidth_Nm2, self.EI_Nm2 + self.EI_halfwidth_Nm2
            text += (
                f"EI_Nm2 = {{ value = {self.EI_Nm2!r}, fit = true, bounds = [{lo!r}, {hi!r}] }}\n"
            )
        text += "[effects.axle_loads]\n[effects.held_track]\n"
        if self.compliance_m_N > 0:
            text += f"[effects.elastic_bearings]\ncompliance_m_N = {self.compliance_m_N!r}\n"
        if self.zeta > 0:
            text += f"[effects.bridge_damping]\nzeta = {self.zeta!r}\n"
        return text

    def describe(self) -> str:
        """The state in words (for the notes)."""
        sup = "pinned" if self.compliance_m_N <= 0 else f"bearings {self.compliance_m_N:.3g} m/N"
        ei = f"EI {self.EI_Nm2:.5g}"
        if self.EI_halfwidth_Nm2 > 0:
            ei += f" +- {self.EI_halfwidth_Nm2:.2g}"
        return f"{ei} N m^2, {sup}, zeta {100 * self.zeta:.2f} %"


def beam_model(manifest, passage_id: str, state: BeamState, x_m: float) -> Model:
    """The model of ``state`` on one passage of ``manifest`` (a campaign manifest), output at
    ``x_m`` (m along the span)."""
    version = version_from_text(state.model_text(), "monitor-beam.toml")
    return version.build(BridgeCase.for_passage(manifest, passage_id, state.EI_Nm2, (x_m,)))


@dataclass(frozen=True)
class PassageFit:
    """One beam aligned on one passage.

    Attributes
    ----------
    campaign_id, passage_id : str
        Whose passage.
    ratio : float
        Eq. 25 error over the noise floor.
    windows, bands : dict of str to float
        Each window's (``before``, ``transit_k``, ``after``) and band's (``quasi_static``,
        ``first_mode``, ``higher``) error over its noise floor.
    t_entry_s : float
        The fitted entry time (s from the window's start).
    EI_Nm2 : float
        The fitted (or held) EI (N m^2).
    """

    campaign_id: str
    passage_id: str
    ratio: float
    windows: dict[str, float]
    bands: dict[str, float]
    t_entry_s: float
    EI_Nm2: float

    def as_json(self) -> dict:
        return {
            "campaign": self.campaign_id,
            "passage": self.passage_id,
            "error_over_floor": self.ratio,
            "windows": self.windows,
            "bands": self.bands,
            "t_entry_s": self.t_entry_s,
            "EI_Nm2": self.EI_Nm2,
        }


def fit_passage(model: Model, record: PassageRecord, campaign_id: str, passage_id: str):
    """Align ``model`` on ``record`` (:data:`ALIGN`, and EI where the model file frees it
    within bounds) and measure what it leaves.

    Returns
    -------
    PassageFit
    """
    free = [q.key for q in model.parameters if q.fit and q.key == "base.EI_Nm2"]
    cal = calibrate(
        model,
        record,
        fit=[*ALIGN, *free],
        method="local",
        identify=False,
        richardson=False,
        exact_polish=False,
    )
    v = cal.values
    windows, bands = where_it_misses(model, record, v, record.w_m - cal.simulated_m)
    return PassageFit(
        campaign_id,
        passage_id,
        cal.error / cal.noise_floor,
        {w.name: w.error / w.noise_floor for w in windows},
        {b.name: b.error / b.noise_floor for b in bands},
        float(v["base.t_entry_s"]),
        float(v["base.EI_Nm2"]),
    )


def _excess(new: float, own: float) -> float:
    return math.sqrt(max(new**2 - own**2, 0.0)) if np.isfinite(new + own) else float("nan")


@dataclass(frozen=True)
class PassageEvidence:
    """Campaign ``before``'s beam on its own passage and on campaign ``after``'s.

    Attributes
    ----------
    before, after : str
        Campaign ids.
    state : BeamState
        The earlier campaign's beam as used on the later passage (EI at the later deck
        temperature when the trend is known).
    temperature_part_Nm2 : float
        What the temperature trend moved EI by (N m^2; 0 without a trend).
    own, new : PassageFit
        The beam on the earlier campaign's passage and on the later one's.
    """

    before: str
    after: str
    state: BeamState
    temperature_part_Nm2: float
    own: PassageFit
    new: PassageFit

    @property
    def excess(self) -> float:
        """The misfit the later passage adds, in noise floors (module docstring)."""
        return _excess(self.new.ratio, self.own.ratio)

    @property
    def changed(self) -> bool:
        """The later passage says the bridge changed (``excess > EXCESS_FLOORS``)."""
        return bool(self.excess > EXCESS_FLOORS)

    def where(self) -> tuple[str, str]:
        """The window and the band whose error grew most (in noise floors)."""
        w = max(self.new.windows, key=lambda k: _gain(self.new.windows, self.own.windows, k))
        b = max(self.new.bands, key=lambda k: _gain(self.new.bands, self.own.bands, k))
        return w, b

    def note(self, named: list[str]) -> str:
        """Whether the passage agrees with the modes' named changes, in words."""
        window, band = self.where()
        said = (
            f"{self.before}'s beam ({self.state.describe()}) leaves {self.new.ratio:.2f}x "
            f"the noise floor on {self.after}'s passage {self.new.passage_id} against "
            f"{self.own.ratio:.2f}x on its own: {self.excess:.2f} floors added"
        )
        if self.changed:
            said += f", most in the window {window} and the band {band}"
        if self.temperature_part_Nm2:
            said += f" (EI moved {self.temperature_part_Nm2:+.3g} N m^2 by the temperature trend)"
        agree = self.changed == bool(named)
        if agree:
            what = "a change" if named else "no change"
            return f"passage evidence agrees ({what}): {said}"
        if named:
            return (
                f"disagreement: the modes name {', '.join(named)} but the passage adds less "
                f"than {EXCESS_FLOORS:g} noise floor: {said}"
            )
        return f"disagreement: the modes name no change but the passage does: {said}"

    def as_json(self, named: list[str]) -> dict:
        """The pair's ``passage`` object; ``agrees``: with the modes' ``named`` changes."""
        window, band = self.where()
        return {
            "from": self.before,
            "to": self.after,
            "model": self.state.model_text(),
            "temperature_part_Nm2": self.temperature_part_Nm2,
            "own": self.own.as_json(),
            "new": self.new.as_json(),
            "excess_floors": self.excess,
            "threshold_floors": EXCESS_FLOORS,
            "changed": self.changed,
            "window": window,
            "band": band,
            "agrees": self.changed == bool(named),
        }


def _gain(new: dict[str, float], own: dict[str, float], key: str) -> float:
    e = _excess(new[key], own.get(key, float("nan")))
    return e if np.isfinite(e) else -1.0


@dataclass(frozen=True)
class Passage:
    """One campaign's passage record, with what its model needs.

    Attributes
    ----------
    campaign_id, passage_id : str
        Whose passage.
    manifest : schemas.campaign.Manifest
        The campaign's manifest (bridge, track, train, speed).
    record : PassageRecord
        The measured bending deflection.
    """

    campaign_id: str
    passage_id: str
    manifest: object
    record: PassageRecord

    def fit(self, state: BeamState) -> PassageFit:
        """``state``'s beam aligned on this passage (:func:`fit_passage`)."""
        model = beam_model(self.manifest, self.passage_id, state, self.record.x_m)
        return fit_passage(model, self.record, self.campaign_id, self.passage_id)


def beam_state(estimate: CampaignEstimate, pair: PairResult) -> BeamState:
    """The earlier campaign's beam as its modes found it, EI free within the pair's
    acceptance interval (``z_crit`` times the standard deviation of the EI change)."""
    comp = estimate.get(COMPLIANCE)
    zeta = estimate.get(ZETA)
    change = next(p for p in pair.params if p.name == EI)
    return BeamState(
        estimate.get(EI).value,
        comp.value if comp is not None and estimate.supports == "elastic_bearings" else 0.0,
        zeta.value if zeta is not None else 0.0,
        pair.z_crit * change.delta_std,
    )


def passage_evidence(
    pair: PairResult, before: CampaignEstimate, own: Passage, new: Passage
) -> PassageEvidence:
    """The earlier campaign's beam on its own passage and on the later campaign's (module
    docstring): two local fits.

    Parameters
    ----------
    pair : PairResult
        The modal comparison of the two campaigns (its EI test gives the interval and the
        temperature trend's share).
    before : CampaignEstimate
        The earlier campaign's estimates.
    own, new : Passage
        The earlier and the later campaign's passages.

    Returns
    -------
    PassageEvidence
    """
    state = beam_state(before, pair)
    part = next(p for p in pair.params if p.name == EI).temperature_part
    moved = replace(state, EI_Nm2=state.EI_Nm2 + part)
    return PassageEvidence(
        pair.before, pair.after, moved, float(part), own.fit(state), new.fit(moved)
    )

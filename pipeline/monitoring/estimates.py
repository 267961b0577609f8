"""Per-campaign estimates that the comparison reads: modes with standard deviations, and the
equivalent beam with the supports as the modes found them (pinned, or on elastic bearings)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pipeline.physics.assembly import Beam
from pipeline.updating.beam import MAC_MIN, beam_mac
from pipeline.updating.uncertainty import bearing_estimate, pinned_compliance_std

EI = "base.EI_Nm2"
COMPLIANCE = "elastic_bearings.compliance_m_N"
ZETA = "bridge_damping.zeta"
NAMED = (EI, COMPLIANCE, ZETA)
"""The parameters whose changes are named (the effect library's and the base model's keys)."""
EVIDENCE = ("f1_Hz", "f2_Hz", "f2_f1", "zeta2")
"""Modal quantities reported beside them: what the named changes must agree with."""
UNITS = {
    EI: "N m^2",
    COMPLIANCE: "m/N",
    ZETA: "1",
    "f1_Hz": "Hz",
    "f2_Hz": "Hz",
    "f2_f1": "1",
    "zeta2": "1",
}


@dataclass(frozen=True)
class Value:
    """An estimate and its standard deviation (SI units)."""

    value: float
    std: float


@dataclass
class CampaignEstimate:
    """What one campaign says about the structure.

    Attributes
    ----------
    campaign_id : str
        The campaign's id.
    date : str or None
        ISO 8601 date.
    temperature_C : float or None
        The deck's temperature (degrees C), when the manifest gives it.
    supports : str
        The supports finding's verdict (``pinned``, ``elastic_bearings``, ...).
    values : dict of str to Value
        The named parameters (:data:`NAMED`) and the modal evidence (:data:`EVIDENCE`) that
        the campaign gives. ``base.EI_Nm2`` is the deck's with the supports as found (the
        pinned beam's, or the beam on elastic bearings'); the compliance of pinned supports
        is 0 with the standard deviation of :func:`pinned_compliance_std`.
    input_hash : str
        The identification's input hash (provenance).
    notes : list of str
        How the estimates were made where it matters (modes renumbered by their shapes).
    """

    campaign_id: str
    date: str | None
    temperature_C: float | None
    supports: str
    values: dict[str, Value] = field(default_factory=dict)
    input_hash: str = ""
    notes: list[str] = field(default_factory=list)

    def get(self, name: str) -> Value | None:
        """The estimate of ``name`` (None when the campaign gives none)."""
        return self.values.get(name)

    def as_json(self) -> dict:
        """The ``campaigns`` entry of ``ballast monitor --json``."""
        out = {
            "campaign_id": self.campaign_id,
            "date": self.date,
            "deck_temperature_C": self.temperature_C,
            "supports": self.supports,
            "notes": self.notes,
        }
        for key, name in (
            ("EI_Nm2", EI),
            ("bearing_compliance_m_N", COMPLIANCE),
            ("zeta1", ZETA),
            *((k, k) for k in EVIDENCE),
        ):
            v = self.get(name)
            pinned = name == COMPLIANCE and self.supports == "pinned"
            out[key] = None if v is None or pinned else v.value
            out[f"{key}_std"] = None if v is None else v.std
        return out


def pinned_ei_value(
    EI_Nm2: float,
    EI_std_Nm2: float,
    f_Hz: Sequence[float],
    f_std_Hz: Sequence[float],
    residuals: Sequence[float],
) -> Value:
    """The pinned beam's EI with its standard deviation scaled by the Birge ratio.

    Beam updating's standard deviation of EI follows from the frequencies' alone. When two or
    more modes are fitted, their relative eigenvalue residuals ``r_n`` (standard deviation
    ``2 sigma_n / f_n``) test that: ``chi2 = sum (r_n f_n / (2 sigma_n))^2`` on ``n - 1``
    degrees of freedom. A ``chi2 / dof`` above 1 says the modes disagree with one pinned beam
    by more than their standard deviations allow (a damped mode's frequency is biased by more
    than its sigma, docs/monitoring.md), and the standard deviation is multiplied by
    ``sqrt(chi2 / dof)``.

    Parameters
    ----------
    EI_Nm2, EI_std_Nm2 : float
        Beam updating's EI and standard deviation (N m^2).
    f_Hz, f_std_Hz : sequence of float
        The fitted modes' frequencies and standard deviations (Hz).
    residuals : sequence of float
        Beam updating's relative eigenvalue residuals of those modes.

    Returns
    -------
    Value
    """
    f, s, r = (np.asarray(x, float) for x in (f_Hz, f_std_Hz, residuals))
    dof = len(f) - 1
    if dof < 1 or not np.all(s > 0):
        return Value(EI_Nm2, EI_std_Nm2)
    chi2 = float(np.sum((r * f / (2 * s)) ** 2))
    return Value(EI_Nm2, EI_std_Nm2 * max(1.0, float(np.sqrt(chi2 / dof))))


def _sine_mac(row: dict, x_by_id: dict[str, float], n: int, span_m: float) -> float:
    shape = json.loads(row["shape"]) if isinstance(row["shape"], str) else row["shape"]
    ids = [k for k in shape if k in x_by_id]
    if not ids:
        return 0.0
    return beam_mac(
        np.array([shape[k] for k in ids]), np.array([x_by_id[k] for k in ids]), n, span_m
    )


def track_modes(
    bending: Sequence[dict], x_by_id: dict[str, float], span_m: float, orders=(1, 2, 3)
) -> tuple[list[dict], list[str]]:
    """The bending modes renumbered by their shapes: mode n is, among the identified modes
    whose shape has MAC at least :data:`~pipeline.updating.beam.MAC_MIN` with
    ``sin(n pi x / L)``, the sharpest (least relative standard deviation of f); where none
    has, the identification's own mode n is kept (a beam on soft bearings rocks in mode 2).

    An identification may number a spurious pole fitted to a mode's broad background (wider,
    less certain, often below the mode) as mode n and the mode itself as n + 1; the sharpest
    pole of the shape is the mode.

    Parameters
    ----------
    bending : sequence of dict
        Identified bending modes (``order``, ``f_Hz``, ``f_std_Hz``, ``shape``: JSON object of
        sensor id to amplitude, or that object).
    x_by_id : dict of str to float
        Sensor positions along the span (m).
    span_m : float
        Span L (m).
    orders : sequence of int
        The mode numbers wanted.

    Returns
    -------
    list of dict, list of str
        The rows with their ``order`` set (by order), and one note per renumbered mode.
    """
    out, notes, used = [], [], set()
    for n in orders:
        free = [m for m in bending if id(m) not in used]
        cand = [m for m in free if _sine_mac(m, x_by_id, n, span_m) >= MAC_MIN]
        own = _mode(free, n)
        pick = min(cand, key=lambda m: m["f_std_Hz"] / m["f_Hz"]) if cand else own
        if pick is None:
            continue
        used.add(id(pick))
        if own is not None and pick is not own:
            notes.append(
                f"bending mode {n} tracked by its shape to {pick['f_Hz']:.3f} Hz (the "
                f"identification's mode {pick['order']}), not {own['f_Hz']:.3f} Hz"
            )
        out.append({**pick, "order": n})
    return out, notes


def _mode(bending: Sequence[dict], order: int) -> dict | None:
    return next((m for m in bending if m["order"] == order), None)


def _modal_values(m1: dict | None, m2: dict | None) -> dict[str, Value]:
    out = {}
    if m1 is not None:
        out["f1_Hz"] = Value(m1["f_Hz"], m1["f_std_Hz"])
        out[ZETA] = Value(m1["zeta"], m1["zeta_std"])
    if m2 is not None:
        out["f2_Hz"] = Value(m2["f_Hz"], m2["f_std_Hz"])
        out["zeta2"] = Value(m2["zeta"], m2["zeta_std"])
    if m1 is not None and m2 is not None:
        r = m2["f_Hz"] / m1["f_Hz"]
        rel = np.hypot(m1["f_std_Hz"] / m1["f_Hz"], m2["f_std_Hz"] / m2["f_Hz"])
        out["f2_f1"] = Value(float(r), float(r * rel))
    return out


def campaign_estimate(
    campaign_id: str,
    bending: Sequence[dict],
    *,
    supports: str,
    pinned_EI: Value,
    span_m: float,
    mass_kg_m: float,
    track: Beam | None = None,
    date: str | None = None,
    temperature_C: float | None = None,
    input_hash: str = "",
) -> CampaignEstimate:
    """One campaign's estimates from its identified bending modes and its beam update.

    Parameters
    ----------
    campaign_id : str
        The campaign's id.
    bending : sequence of dict
        The identified bending modes (``order``, ``f_Hz``, ``f_std_Hz``, ``zeta``,
        ``zeta_std``; frequencies in Hz, ratios of critical).
    supports : str
        The supports finding's verdict.
    pinned_EI : Value
        The pinned beam's EI and its standard deviation (N m^2), beam updating's.
    span_m, mass_kg_m : float
        Span (m) and the bridge's mass per length (kg/m).
    track : Beam, optional
        The rails, as in beam updating.
    date : str, optional
        ISO 8601 date.
    temperature_C : float, optional
        The deck's temperature (degrees C).
    input_hash : str
        Provenance: the identification's input hash.

    Returns
    -------
    CampaignEstimate
        With ``base.EI_Nm2`` the beam on elastic bearings' when the supports finding says
        ``elastic_bearings`` and modes 1 and 2 allow the fit, else the pinned beam's. The
        compliance comes from ``f2 / f1`` whatever the finding (0 at or above the pinned
        beam's ratio), so that its change is tested as a number, not as a verdict.
    """
    m1, m2 = _mode(bending, 1), _mode(bending, 2)
    values = _modal_values(m1, m2)
    values[EI] = pinned_EI
    kw = dict(span_m=span_m, mass_kg_m=mass_kg_m, track=track)
    if m1 is not None and m2 is not None:
        f = (m1["f_Hz"], m2["f_Hz"], m1["f_std_Hz"], m2["f_std_Hz"])
        fit = bearing_estimate(*f, **kw)
        if fit is None:  # f2/f1 at or above the pinned beam's
            values[COMPLIANCE] = Value(0.0, pinned_compliance_std(*f, **kw))
        else:
            values[COMPLIANCE] = Value(fit.compliance_m_N, fit.compliance_std_m_N)
        if fit is not None and supports == "elastic_bearings":
            values[EI] = Value(fit.EI_Nm2, fit.EI_std_Nm2)
    return CampaignEstimate(
        campaign_id=campaign_id,
        date=date,
        temperature_C=temperature_C,
        supports=supports,
        values=values,
        input_hash=input_hash,
    )

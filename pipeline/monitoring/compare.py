"""What changed between two campaigns of one structure, and whether it is real.

For each parameter the change between campaigns i and j is ``d = p_j - p_i`` (less the
temperature trend's ``g (T_j - T_i)`` for the parameters that follow one, :mod:`.trend`), its
standard deviation that of the linear combination of the campaigns' independent estimates
(``sigma_i``, ``sigma_j`` and the slope's dependence on every campaign), and ``z = d / sigma``.
A change is real when ``|z| > z_crit``; ``z_crit = Phi^-1(1 - alpha / (2 m))`` holds the
family-wise false-alarm level ``alpha`` over the ``m`` named parameters of a pair (Bonferroni).
The modal evidence (f1, f2, f2/f1, zeta2) is tested the same way and reported beside, not named.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from pipeline.monitoring.estimates import (
    COMPLIANCE,
    EI,
    EVIDENCE,
    NAMED,
    UNITS,
    ZETA,
    CampaignEstimate,
)
from pipeline.monitoring.trend import Trend, fit_trend

ALPHA = 0.01
"""Family-wise false-alarm level per pair of campaigns (over the named parameters)."""
TREND_PARAMS = (EI, "f1_Hz")
"""Parameters given a temperature trend (the deck's stiffness and the first frequency); the
bearings' compliance, the damping and the other modal evidence are taken as independent of the
temperature (f2 and f2/f1 are reported without a trend)."""
MEANING = {
    EI: "the deck's bending stiffness (base.EI_Nm2)",
    COMPLIANCE: "the bearings' vertical compliance (elastic_bearings)",
    ZETA: "the bridge's damping (bridge_damping)",
}


def z_critical(alpha: float = ALPHA, m: int = len(NAMED)) -> float:
    """Two-sided Bonferroni threshold on ``|z|`` for ``m`` tests at family-wise ``alpha``."""
    return float(scipy.stats.norm.isf(alpha / (2 * m)))


@dataclass(frozen=True)
class ParamChange:
    """One parameter's change between two campaigns (SI units).

    Attributes
    ----------
    name : str
        Parameter key (``base.EI_Nm2``, ``elastic_bearings.compliance_m_N``, ...).
    before, after : float
        The two campaigns' values.
    delta, delta_std : float
        The change, less the temperature trend where one is applied, and its standard
        deviation.
    temperature_part : float
        The temperature trend's share of ``after - before`` (0 without a trend).
    z : float
        ``delta / delta_std``.
    real : bool
        ``|z| > z_crit``.
    """

    name: str
    before: float
    after: float
    delta: float
    delta_std: float
    temperature_part: float
    z: float
    real: bool

    @property
    def relative(self) -> float:
        """``delta / before`` (nan for a zero ``before``)."""
        return self.delta / self.before if self.before else float("nan")

    def as_json(self) -> dict:
        return {
            "name": self.name,
            "unit": UNITS[self.name],
            "before": self.before,
            "after": self.after,
            "delta": self.delta,
            "delta_std": self.delta_std,
            "temperature_part": self.temperature_part,
            "z": self.z,
            "real": self.real,
        }


@dataclass
class PairResult:
    """What changed from campaign ``before`` to ``after``.

    Attributes
    ----------
    before, after : str
        Campaign ids.
    kind : str
        ``consecutive`` or ``against_first``.
    params : list of ParamChange
        The named parameters' tests.
    evidence : list of ParamChange
        The modal evidence's tests (not named).
    notes : list of str
        Agreements, disagreements, and what the temperature data allow.
    z_crit : float
        The threshold on ``|z|``.
    alpha : float
        The family-wise false-alarm level.
    environmental_possible : bool
        A named parameter with a temperature trend (the deck's EI) changed with no trend to
        test it against: it could be environmental. A frequency that moved is only noted.
    passage : PassageEvidence or None
        The earlier campaign's beam on the later campaign's passage
        (:mod:`pipeline.monitoring.passages`), where both campaigns have one.
    """

    before: str
    after: str
    kind: str
    params: list[ParamChange]
    evidence: list[ParamChange]
    z_crit: float
    alpha: float
    notes: list[str] = field(default_factory=list)
    environmental_possible: bool = False
    passage: object | None = None

    @property
    def changed(self) -> list[str]:
        """The named parameters whose change is real."""
        return [p.name for p in self.params if p.real]

    @property
    def verdict(self) -> str:
        """``none`` (nothing beyond the noise), ``changed``, or ``changed_or_environmental``."""
        if not self.changed:
            return "none"
        return "changed_or_environmental" if self.environmental_possible else "changed"

    def as_json(self) -> dict:
        return {
            "from": self.before,
            "to": self.after,
            "kind": self.kind,
            "changed": self.changed,
            "verdict": self.verdict,
            "alpha": self.alpha,
            "z_crit": self.z_crit,
            "environmental_possible": self.environmental_possible,
            "params": [p.as_json() for p in self.params],
            "evidence": [p.as_json() for p in self.evidence],
            "passage": None if self.passage is None else self.passage.as_json(self.changed),
            "notes": self.notes,
        }


@dataclass
class Monitoring:
    """Every comparison over one structure's campaigns (:func:`compare_campaigns`)."""

    campaigns: list[CampaignEstimate]
    trends: dict[str, Trend]
    pairs: list[PairResult]
    alpha: float
    notes: list[str]

    def as_json(self) -> dict:
        """``{"campaigns": [...], "changes": [...], "trends": {...}, ...}``."""
        return {
            "campaigns": [c.as_json() for c in self.campaigns],
            "changes": [p.as_json() for p in self.pairs],
            "trends": {k: _trend_json(t) for k, t in self.trends.items()},
            "alpha": self.alpha,
            "z_crit": z_critical(self.alpha),
            "notes": self.notes,
        }


def _trend_json(t: Trend) -> dict:
    return {
        "identified": t.identified,
        "slope_per_K": t.slope,
        "slope_std_per_K": t.slope_std,
        "slope_rel_per_K": t.slope_rel_per_K,
        "change_points": list(t.change_points),
        "chi2": t.chi2,
        "dof": t.dof,
        "note": t.note,
    }


def _with_temperature(campaigns: Sequence[CampaignEstimate], name: str) -> list[int]:
    return [
        i
        for i, c in enumerate(campaigns)
        if c.temperature_C is not None and c.get(name) is not None and np.isfinite(c.get(name).std)
    ]


def fit_trends(campaigns: Sequence[CampaignEstimate], alpha: float = ALPHA) -> dict:
    """Per parameter of :data:`TREND_PARAMS`, the temperature trend over the campaigns that give
    the deck's temperature: ``{name: (indices, Trend)}``."""
    out = {}
    for name in TREND_PARAMS:
        idx = _with_temperature(campaigns, name)
        vals = [campaigns[i].get(name) for i in idx]
        temps = [campaigns[i].temperature_C for i in idx]
        trend = fit_trend(temps, [v.value for v in vals], [v.std for v in vals], alpha)
        out[name] = (idx, trend)
    return out


def _param_change(name, campaigns, i, j, trends, z_crit) -> ParamChange | None:
    a, b = campaigns[i].get(name), campaigns[j].get(name)
    if a is None or b is None:
        return None
    coef = {i: -1.0, j: 1.0}
    part = 0.0
    idx, trend = trends.get(name, ([], None))
    if trend is not None and trend.identified and i in idx and j in idx:
        dt = campaigns[j].temperature_C - campaigns[i].temperature_C
        part = trend.slope * dt
        for k, h in zip(idx, trend.gain, strict=True):
            coef[k] = coef.get(k, 0.0) - dt * h
    var = sum(c**2 * campaigns[k].get(name).std ** 2 for k, c in coef.items())
    delta, std = b.value - a.value - part, float(np.sqrt(var))
    z = delta / std if std > 0 else float("inf") * np.sign(delta)
    return ParamChange(name, a.value, b.value, delta, std, part, float(z), bool(abs(z) > z_crit))


def _trend_applies(trends, name, i, j) -> bool:
    idx, trend = trends.get(name, ([], None))
    return trend is not None and trend.identified and i in idx and j in idx


def _agreement(params: list[ParamChange], evidence: list[ParamChange], a, b) -> list[str]:
    """Whether the named changes and the modal evidence agree, in words."""
    names = {p.name for p in params if p.real}
    ev = {e.name: e for e in evidence}
    notes = []
    ratio = ev.get("f2_f1")
    if COMPLIANCE in names and ratio is not None and not ratio.real:
        notes.append("disagreement: the compliance changed but f2/f1 did not")
    if ratio is not None and ratio.real and COMPLIANCE not in names:
        notes.append("disagreement: f2/f1 changed but the bearings' compliance did not")
    if a.supports != b.supports:
        notes.append(f"the supports finding changed: {a.supports} -> {b.supports}")
    f1 = ev.get("f1_Hz")
    if names & {EI, COMPLIANCE} and f1 is not None and not f1.real:
        notes.append("the stiffness changes leave f1 within its uncertainty")
    return notes


def compare_pair(
    campaigns: Sequence[CampaignEstimate],
    i: int,
    j: int,
    trends: dict,
    *,
    alpha: float = ALPHA,
    kind: str = "consecutive",
) -> PairResult:
    """The tests of every parameter between campaigns ``i`` and ``j`` (module docstring).

    Parameters
    ----------
    campaigns : sequence of CampaignEstimate
        In time order.
    i, j : int
        The earlier and the later campaign.
    trends : dict
        From :func:`fit_trends` (``{}``: no temperature correction).
    alpha : float
        Family-wise false-alarm level over the named parameters.
    kind : str
        ``consecutive`` or ``against_first``.

    Returns
    -------
    PairResult
    """
    z_crit = z_critical(alpha, len(NAMED))
    params = [_param_change(n, campaigns, i, j, trends, z_crit) for n in NAMED]
    evidence = [_param_change(n, campaigns, i, j, trends, z_crit) for n in EVIDENCE]
    params = [p for p in params if p is not None]
    evidence = [e for e in evidence if e is not None]
    a, b = campaigns[i], campaigns[j]
    notes = _agreement(params, evidence, a, b)
    env = [
        p.name
        for p in params + evidence
        if p.real and p.name in TREND_PARAMS and not _trend_applies(trends, p.name, i, j)
    ]
    if env:
        notes.append(
            "could be environmental: "
            + ", ".join(env)
            + " changed with no temperature trend to test against "
            + _why_no_trend(a, b, trends, env[0])
        )
    # a frequency's move alone does not make a named change environmental: the named
    # parameters (the bearings, say) explain it
    named_env = [p.name for p in params if p.name in env]
    return PairResult(
        before=a.campaign_id,
        after=b.campaign_id,
        kind=kind,
        params=params,
        evidence=evidence,
        z_crit=z_crit,
        alpha=alpha,
        notes=notes,
        environmental_possible=bool(named_env),
    )


def _why_no_trend(a: CampaignEstimate, b: CampaignEstimate, trends: dict, name: str) -> str:
    if a.temperature_C is None or b.temperature_C is None:
        return "(the deck's temperature is not given for both campaigns)"
    _, trend = trends.get(name, ([], None))
    return f"({trend.note})" if trend is not None else "(the temperature trend is switched off)"


def compare_campaigns(
    campaigns: Sequence[CampaignEstimate], *, alpha: float = ALPHA, temperature: bool = True
) -> Monitoring:
    """Compare every consecutive pair of campaigns and each with the first.

    Parameters
    ----------
    campaigns : sequence of CampaignEstimate
        One structure's campaigns in time order.
    alpha : float
        Family-wise false-alarm level per pair.
    temperature : bool
        Fit and apply the temperature trends (False: compare the raw values).

    Returns
    -------
    Monitoring
    """
    campaigns = list(campaigns)
    trends = fit_trends(campaigns, alpha) if temperature else {}
    pairs = [
        compare_pair(campaigns, k - 1, k, trends, alpha=alpha) for k in range(1, len(campaigns))
    ]
    pairs += [
        compare_pair(campaigns, 0, k, trends, alpha=alpha, kind="against_first")
        for k in range(2, len(campaigns))
    ]
    given = sum(c.temperature_C is not None for c in campaigns)
    notes = [f"{given} of {len(campaigns)} campaigns give the deck's temperature"]
    return Monitoring(campaigns, {k: t for k, (_, t) in trends.items()}, pairs, alpha, notes)

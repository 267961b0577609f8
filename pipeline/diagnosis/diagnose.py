"""Diagnose one passage under one calibrated model version (docs/diagnosis.md)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import scipy.stats

from pipeline.calibration.fit import Calibration, calibrate
from pipeline.calibration.parallel import map_calls
from pipeline.calibration.profile import profile_start
from pipeline.diagnosis.held import is_parameter, refit_held, scan_held
from pipeline.diagnosis.ranking import Candidate, scan
from pipeline.diagnosis.residual import (
    Band,
    Whitener,
    Window,
    residual_bands,
    residual_windows,
)
from pipeline.physics.assembly import natural_frequencies
from pipeline.physics.effects import EffectError, get_effect
from pipeline.physics.model import Model
from pipeline.signal.passage import PassageRecord

#: Family-wise false-alarm level of the verdict (Bonferroni over the candidates scanned).
ALPHA = 0.01
#: Candidates whose score test gives a p-value above this are not refitted (nothing to gain).
REFIT_P = 0.05
#: A candidate must remove at least this fraction of the error above the noise floor: with
#: ten thousand samples almost any extra parameter lowers the chi-square "significantly",
#: but an effect that is really missing explains most of what the model misses.
EXPLAIN_FRACTION = 0.5
#: Above this multiple of the noise floor a model is never declared complete.
COMPLETE_RATIO = 1.5
#: What a candidate must explain, at least, as a multiple of the white laser noise: the part of
#: the residual its refit removes, ``sqrt(E0^2 - E1^2)`` in Eq. 25 units, must reach this many
#: noise floors.  Below it the effect changes the prediction by less than the sensor's noise
#: does: a laser that wanders, or a model-form misfit of a real bridge, always leaves such a
#: residue, and some stand-in always finds a "significant" share of it.
PRACTICAL_FLOORS = 1.0

#: Near the noise (below COMPLETE_RATIO) a candidate is refitted only when its linearised step
#: explains at least this share of PRACTICAL_FLOORS: the refit's gain is then close to the
#: linearised one, and a candidate that cannot reach the practical rule need not be refitted
#: (on a time-stepping parent each refit costs a minute).
LINEAR_MARGIN = 0.5

#: Time-stepping candidates refitted at most: the best-ranked one, and only when no
#: time-invariant candidate's refit has reached COMPLETE_RATIO times the noise floor (a refit
#: on the time-varying path at 0.25 ms steps costs about a hundred runs of half a second;
#: docs/diagnosis.md, "Time").
N_TIME_VARYING = 1

#: A pair is built from this many candidates by score and this many by refit error
#: (:func:`pair_pool`), when no single effect brings the record within COMPLETE_RATIO.
PAIR_POOL = 2

GLOBAL_RETRIES = 2
"""Far from the noise, when no local refit brings the record within COMPLETE_RATIO of the
noise floor, the best-ranked candidates (at
most this many, plus every candidate with a profiled parameter) are refitted globally: the
parent's values can sit in a local minimum of the new model (on an undamped bridge the free
vibration's phase makes the misfit multimodal in EI, a speed error in the speed)."""


@dataclass
class Diagnosis:
    """What the residual says: where the model fails and which effect is missing."""

    error: float
    correlation: float
    noise_floor: float
    windows: list[Window]
    bands: list[Band]
    candidates: list[Candidate]
    verdict: str
    reason: str
    residual_m: np.ndarray
    t_rel_s: np.ndarray
    best_refit: Calibration | None = None
    whitener: Whitener | None = None
    notes: list[str] = field(default_factory=list)

    def as_json(self) -> dict:
        """The ``ballast diagnose --json`` keys (without passage and model_version)."""
        return {
            "error": self.error,
            "correlation": self.correlation,
            "noise_floor": self.noise_floor,
            "windows": [vars(w) for w in self.windows],
            "bands": [vars(b) for b in self.bands],
            "candidates": [c.as_json() for c in self.candidates],
            "verdict": self.verdict,
            "reason": self.reason,
        }


def explained_floors(error: float, refit_error: float, floor: float) -> float:
    """The part of the residual a refit removes, ``sqrt(E0^2 - E1^2)``, in noise floors (0 when
    the refit is no better)."""
    gain = error**2 - refit_error**2
    return math.sqrt(gain) / floor if gain > 0 else 0.0


def nested_start(child: Model, effect: str, values: dict[str, float]) -> dict[str, float]:
    """Start values for a refit with ``effect`` added: the parent's optimum, and the effect's
    parameters at their neutral values where those are finite and admissible, so the search
    starts from the parent's own response and can only improve on it (from the defaults a
    local search may settle in a worse minimum of the larger model)."""
    start = dict(values)
    settings = {p.key: p for p in child.parameters}
    for p in get_effect(effect).params:
        key = f"{effect}.{p.name}"
        lo, hi = settings[key].bounds
        if math.isfinite(p.neutral) and lo <= p.neutral <= hi:
            start[key] = p.neutral
    return start


def _may_be_practical(cand: Candidate, calibration: Calibration) -> bool:
    """Whether the candidate's linearised step (:func:`pipeline.diagnosis.ranking.scan`)
    explains at least ``LINEAR_MARGIN`` of what the practical rule asks."""
    floors = explained_floors(calibration.error, cand.expected_error, calibration.noise_floor)
    return floors >= LINEAR_MARGIN * PRACTICAL_FLOORS


def _profiled(effect: str) -> bool:
    if is_parameter(effect):
        return False
    return any(p.profile_step > 0 for p in get_effect(effect).params)


def _time_varying(effect: str) -> bool:
    return not is_parameter(effect) and get_effect(effect).time_varying


def effects_of(verdict: str) -> tuple[str, ...]:
    """The effects a verdict names: one, or a pair written ``"a+b"`` (empty for ``none`` and
    ``unexplained``, and for a held parameter the record disputes, ``base.EI_Nm2``:
    :mod:`pipeline.diagnosis.held`)."""
    if verdict in ("none", "unexplained"):
        return ()
    return tuple(name for name in verdict.split("+") if not is_parameter(name))


def with_effects(model: Model, effects: tuple[str, ...]) -> Model:
    """``model`` with each of ``effects`` appended."""
    for effect in effects:
        model = model.with_effect(effect)
    return model


def global_refit(
    model: Model,
    effect: str | tuple[str, ...],
    record: PassageRecord,
    values: dict[str, float],
    seed: int,
) -> Calibration:
    """A refit with ``effect`` (or several) added that does not rely on the parent's basin: a
    profile scan over each multimodal parameter (one that declares ``profile_step``), else a
    differential evolution, each followed by a local search."""
    effects = (effect,) if isinstance(effect, str) else effect
    child = with_effects(model, effects)
    start = dict(values)
    for e in effects:
        start = nested_start(child, e, start)
    # the profile's other parameters start from the model's EI, not the parent's (biased by
    # what was missing)
    start["base.EI_Nm2"] = child.values()["base.EI_Nm2"]
    steps = {f"{e}.{p.name}": p.profile_step for e in effects for p in get_effect(e).params}
    steps = {k: v for k, v in steps.items() if v > 0 and k in child.values()}
    method = "global"
    for key, step in steps.items():
        start = profile_start(child, record, key, step, start)
        method = "local"
    return calibrate(
        child,
        record,
        method=method,
        identify=False,
        start_values=start,
        seed=seed,
        exact_polish=False,
    )


def _whitened_chi2(whiten: Whitener, residual_m: np.ndarray) -> float:
    e = whiten(residual_m)
    return float(e @ e) / whiten.sigma_m**2


def lr_p_value(drop: float, parent: Calibration, refit: Calibration) -> float:
    """The likelihood-ratio p-value of a refit's chi-square drop against its parent: chi-square
    with one degree of freedom per added parameter, halved when the parent sits on the
    boundary of the added parameters' space (Self and Liang 1987: an effect without
    parameters, in or out; a neutral value on a bound or infinite), not for a parameter free
    on both sides (a speed factor, a drift, a held parameter freed)."""
    if drop <= 0:
        return 1.0
    added = [k for k in refit.fitted if k not in parent.fitted]
    p = float(scipy.stats.chi2.sf(drop, max(len(added), 1)))
    return 0.5 * p if _on_boundary(added) else p


def _on_boundary(keys: list[str]) -> bool:
    if not keys:
        return True
    for key in keys:
        owner, name = key.split(".", 1)
        if owner == "base":
            continue
        declared = {p.name: p for p in get_effect(owner).params}.get(name)
        if declared is None:
            continue
        lo, hi = declared.bounds
        if not math.isfinite(declared.neutral) or not lo < declared.neutral < hi:
            return True
    return False


@dataclass
class _Judge:
    """The significance rules of docs/diagnosis.md, applied to each refit against the parent
    calibration; keeps the best significant refit (by BIC drop)."""

    record: PassageRecord
    calibration: Calibration
    whiten: Whitener
    m: int
    alpha: float
    best: tuple[float, Candidate, Calibration] | None = None
    #: the best single effect's, when pairs are judged
    single: tuple[float, Candidate, Calibration] | None = None

    def __post_init__(self) -> None:
        self.chi0 = _whitened_chi2(self.whiten, self.record.w_m - self.calibration.simulated_m)
        self.log_n = math.log(max(len(self.record.w_m) - 1, 1))

    def chi2(self, refit: Calibration) -> float:
        return _whitened_chi2(self.whiten, self.record.w_m - refit.simulated_m)

    def significant(self, parent: Calibration, chi_parent: float, refit: Calibration) -> bool:
        """Whether ``refit`` beats ``parent`` by the likelihood ratio, BIC, the share of the
        excess it explains and the practical rule."""
        drop = chi_parent - self.chi2(refit)
        k = max(len(refit.fitted) - len(parent.fitted), 1)
        p = lr_p_value(drop, parent, refit)
        excess = parent.error - self.calibration.noise_floor
        return (
            p < self.alpha / self.m
            and drop - k * self.log_n > 0
            and parent.error - refit.error >= EXPLAIN_FRACTION * excess
            and explained_floors(parent.error, refit.error, self.calibration.noise_floor)
            >= PRACTICAL_FLOORS
        )

    def __call__(self, cand: Candidate, refit: Calibration) -> None:
        """Record a candidate's refit and keep it as the verdict if it is the best so far."""
        drop = self.chi0 - self.chi2(refit)
        k = max(len(refit.fitted) - len(self.calibration.fitted), 1)
        cand.refit_error = refit.error
        cand.params = _own(refit.values, cand.effect)
        cand.std = _own(refit.std, cand.effect)
        cand.refit_p_value = lr_p_value(drop, self.calibration, refit)
        cand.bic_drop = drop - k * self.log_n
        if not self.significant(self.calibration, self.chi0, refit):
            return
        if self.best is None or cand.bic_drop > self.best[0]:
            self.best = (cand.bic_drop, cand, refit)

    def pair(self, cand: Candidate, refit: Calibration) -> None:
        """A pair's refit: named only if it is significant against the parent and, as well,
        against the best single effect's refit (the second effect earns its place)."""
        before = self.best
        self(cand, refit)
        single = self.single
        if self.best is not before and single is not None:
            if not self.significant(single[2], self.chi2(single[2]), refit):
                self.best = before

    @property
    def complete(self) -> bool:
        """Whether the best refit so far reaches COMPLETE_RATIO times the noise floor."""
        ratio = COMPLETE_RATIO * self.calibration.noise_floor
        return self.best is not None and self.best[2].error <= ratio


def _own(values: dict[str, float], verdict: str) -> dict[str, float]:
    """The values of the verdict's own parameters: keyed by parameter name for one effect, by
    ``effect.parameter`` for a pair."""
    if is_parameter(verdict):
        return {verdict: values[verdict]} if verdict in values else {}
    effects = effects_of(verdict)
    mine = {k: v for k, v in values.items() if k.split(".", 1)[0] in effects}
    if len(effects) == 1:
        return {k.split(".", 1)[1]: v for k, v in mine.items()}
    return mine


def _local(child: Model, record: PassageRecord, start, seed: int) -> Calibration:
    """A diagnosis refit: a local search from ``start`` on the truncated solver."""
    return calibrate(
        child,
        record,
        method="local",
        identify=False,
        start_values=start,
        seed=seed,
        exact_polish=False,
    )


def _refit(
    model: Model, effect: str, record, values, seed: int, evidence: Mapping | None = None
) -> Calibration:
    """The local refit with ``effect`` added, from the parent's optimum, and also from the
    structure's own evidence for it where there is some (:func:`evidence_start`); the better."""
    child = model.with_effect(effect)
    start = nested_start(child, effect, values)
    best = _local(child, record, start, seed)
    other = evidence_start(child, effect, start, evidence)
    if other is not None:
        alt = _local(child, record, other, seed)
        if alt.error < best.error:
            alt.notes.append(f"started from the structure's evidence: {evidence[effect]}")
            best = alt
    return best


def evidence_start(
    child: Model, effect: str, start: dict[str, float], evidence: Mapping | None
) -> dict[str, float] | None:
    """``start`` with the structure's evidence for ``effect`` applied (e.g. beam updating's
    beam on elastic bearings: its compliance and EI), only to keys the child fits and within
    their bounds; None when there is no such evidence."""
    given = (evidence or {}).get(effect)
    if not given:
        return None
    settings = {p.key: p for p in child.parameters}
    out = dict(start)
    for key, value in given.items():
        s = settings.get(key)
        if s is None or not s.fit or not s.bounds[0] <= value <= s.bounds[1]:
            continue
        out[key] = float(value)
    return out if out != start else None


def pair_pool(candidates: list[Candidate], evidence: Mapping | None = None) -> list[Candidate]:
    """The time-invariant candidates a pair is built from: the PAIR_POOL best by score, the
    PAIR_POOL best by their single refit's error, and every candidate the structure's own
    evidence names (beam updating's supports finding: the modes say the bearings are there,
    whatever a record dominated by another missing effect says of them).  An effect missing
    together with another may point the residual its way strongly but refit poorly alone
    (elastic bearings under an undamped bridge's ringing), or refit well alone at an
    implausible value (a damping ratio of 80 % imitating the bearings' settlement)."""
    fixed = [
        c
        for c in candidates
        if c.p_value < REFIT_P
        and c.dof > 0
        and not is_parameter(c.effect)
        and not _time_varying(c.effect)
    ]
    by_score = sorted(fixed, key=lambda c: -c.score)[:PAIR_POOL]
    refitted = [c for c in fixed if math.isfinite(c.refit_error)]
    by_refit = sorted(refitted, key=lambda c: c.refit_error)[:PAIR_POOL]
    named = [c for c in fixed if c.effect in (evidence or {})]
    return list({c.effect: c for c in by_score + by_refit + named}.values())


def _pairs(model: Model, pool: list[Candidate]) -> list[tuple[str, str]]:
    """The pool's pairs that make a valid model (no conflicting effects)."""
    out = []
    for a, b in itertools.combinations(pool, 2):
        try:
            with_effects(model, (a.effect, b.effect))
        except EffectError:
            continue
        out.append(tuple(sorted((a.effect, b.effect))))
    return out


def _pair_start(child: Model, singles: list[Candidate], values) -> dict[str, float]:
    """A pair's local start: the parent's optimum with each member at its own single refit's
    values (neutral where it was not refitted)."""
    start = dict(values)
    for c in singles:
        start = nested_start(child, c.effect, start)
        start.update({f"{c.effect}.{k}": v for k, v in c.params.items()})
    return start


def _forward_pairs(
    model: Model, record: PassageRecord, judge: _Judge, by_name: dict[str, Candidate]
) -> list[tuple[str, str]]:
    """The best single effect paired with the PAIR_POOL effects that score best against its
    own refit's residual (forward selection: the score test given the first effect, each
    ranked by the error its linearised step would leave).  A record far from the model holds
    one dominant missing effect (the real axles against lumped loads) that hides the second
    from every score taken at the parent: alone, the second refits to nonsense (a damping
    ratio on its bound imitating the axles), so neither its score nor its refit puts it in
    the pool."""
    if judge.single is None or is_parameter(judge.single[1].effect):
        return []
    first, refit = judge.single[1].effect, judge.single[2]
    child = model.with_effect(first)
    given = scan(
        child,
        record,
        refit.values,
        refit.fitted,
        record.w_m - refit.simulated_m,
        judge.whiten,
        time_varying=False,
    )
    keep = [c for c in given if c.p_value < REFIT_P and c.dof > 0 and c.effect in by_name]
    out = []
    for c in keep[:PAIR_POOL]:
        pair = tuple(sorted((first, c.effect)))
        try:
            with_effects(model, pair)
        except EffectError:
            continue
        out.append(pair)
    return out


def _refit_pairs(
    model: Model,
    record: PassageRecord,
    values: dict[str, float],
    candidates: list[Candidate],
    judge: _Judge,
    seed: int,
    workers: int = 1,
    evidence: Mapping | None = None,
) -> list[Candidate]:
    """Refit the pool's pairs: locally from the members' single refits first (cheap, and
    enough where each member alone found its own value), then globally, each pair, when no
    local one has brought the record within COMPLETE_RATIO."""
    by_name = {c.effect: c for c in candidates}
    pairs, calls = [], []
    chosen = _pairs(model, pair_pool(candidates, evidence))
    chosen += [p for p in _forward_pairs(model, record, judge, by_name) if p not in chosen]
    for a, b in chosen:
        pairs.append(
            Candidate(
                effect=f"{a}+{b}",
                score=float("nan"),
                p_value=float("nan"),
                dof=sum(len(get_effect(e).params) for e in (a, b)),
                expected_error=float("nan"),
            )
        )
        child = with_effects(model, (a, b))
        start = _pair_start(child, [by_name[a], by_name[b]], values)
        for e in (a, b):
            start = evidence_start(child, e, start, evidence) or start
        calls.append(partial(_local, child, record, start, seed))
    for cand, refit in zip(pairs, map_calls(calls, workers), strict=True):
        judge.pair(cand, refit)
    if not judge.complete:
        _global_pairs(model, record, values, pairs, judge, seed, workers)
    return pairs


def _global_pairs(model, record, values, pairs: list[Candidate], judge: _Judge, seed, workers):
    """The pairs' global refits, best local refit first, ``workers`` at a time, until one
    brings the record within COMPLETE_RATIO of the noise floor: each costs tens of local
    searches, and a pair whose local refit stopped nearer the noise is the likelier to be
    complete once out of its basin."""
    order = sorted(pairs, key=lambda c: c.refit_error if math.isfinite(c.refit_error) else math.inf)
    step = max(int(workers), 1)
    for i in range(0, len(order), step):
        batch = order[i : i + step]
        calls = [
            partial(global_refit, model, effects_of(c.effect), record, values, seed) for c in batch
        ]
        for cand, wide in zip(batch, map_calls(calls, workers), strict=True):
            if wide.error < cand.refit_error:
                judge.pair(cand, wide)
        if judge.complete:
            return


def _reason(judge: _Judge, windows, bands) -> tuple[str, str]:
    """The verdict and the sentence that says why."""
    cal = judge.calibration
    ratio = cal.error / cal.noise_floor
    if judge.best is not None:
        cand = judge.best[1]
        together = " together (neither alone reaches the noise)" if "+" in cand.effect else ""
        what = f"adding {' and '.join(effects_of(cand.effect))}{together}"
        if is_parameter(cand.effect):
            held = cal.values.get(cand.effect, float("nan"))
            what = (
                f"the record disputes the held {cand.effect} = {held:.5g}: freed, it goes to "
                f"{cand.params.get(cand.effect, float('nan')):.5g}, which"
            )
        return cand.effect, (
            f"{what} lowers the error from "
            f"{cal.error:.4g} to {cand.refit_error:.4g} (noise floor {cal.noise_floor:.4g}); "
            f"likelihood ratio p = {cand.refit_p_value:.2g} against {judge.alpha / judge.m:.2g} "
            f"({judge.alpha:g} over {judge.m} candidates), BIC drop {cand.bic_drop:.1f}"
        )
    if ratio > COMPLETE_RATIO:
        worst = max(
            (w for w in windows if math.isfinite(w.error)), key=lambda w: w.error - w.noise_floor
        )
        band = max(bands, key=lambda b: b.error - b.noise_floor)
        return "unexplained", (
            f"error {ratio:.2f} x the noise floor and no library effect lowers it "
            f"significantly; the residual sits in window {worst.name} "
            f"({worst.t_start_s:.2f} to {worst.t_end_s:.2f} s, error {worst.error:.4g}) and in "
            f"the {band.name} band"
        )
    return "none", (
        f"error {ratio:.2f} x the noise floor and no effect lowers it significantly "
        f"(family-wise level {judge.alpha:g})"
    )


def _refit_one(model, cand: Candidate, record, calibration: Calibration, seed, evidence):
    """A candidate's local refit: an absent effect added, or a held parameter freed."""
    values = dict(calibration.values)
    if is_parameter(cand.effect):
        return refit_held(model, cand.effect, record, values, calibration.fitted, seed)
    return _refit(model, cand.effect, record, values, seed, evidence)


def _refit_candidates(
    model: Model,
    record: PassageRecord,
    calibration: Calibration,
    candidates: list[Candidate],
    judge: _Judge,
    n_refit: int,
    seed: int,
    evidence: Mapping | None = None,
    workers: int = 1,
) -> list[Candidate]:
    """Refit the promising candidates (time-invariant first, a time-stepping one last, pairs
    when no single effect reaches the noise) and judge each; returns the pairs tried."""
    values = dict(calibration.values)
    far = calibration.error > COMPLETE_RATIO * calibration.noise_floor
    promising = [c for c in candidates if c.p_value < REFIT_P]
    if far:
        promising = promising or candidates  # far from the noise: the best few, whatever
    else:
        # near the noise the steps are small and the linearised one predicts the refit
        promising = [c for c in promising if _may_be_practical(c, calibration)]
    varying = [c for c in promising if _time_varying(c.effect)]
    fixed = [c for c in promising if not _time_varying(c.effect)]
    # a multimodal effect's linearised score says little about what its refit will find
    chosen = fixed[:n_refit] + [c for c in fixed[n_refit:] if _profiled(c.effect)]
    # the structure's evidence names its effect whatever its rank
    chosen += [c for c in fixed if c.effect in (evidence or {}) and c not in chosen]
    refits = map_calls(
        [partial(_refit_one, model, c, record, calibration, seed, evidence) for c in chosen],
        workers,
    )
    for cand, refit in zip(chosen, refits, strict=True):
        judge(cand, refit)
    if far and not judge.complete:
        # a local refit can stop in another basin of a multimodal parameter (the speed), and
        # a pair is searched only once the singles have had their global refit; the best
        # few are refitted globally too when none is significant (EI's basins)
        profiled = [c for c in chosen if _profiled(c.effect)]
        others = [c for c in chosen if c not in profiled and not is_parameter(c.effect)]
        retry = profiled + (others[:GLOBAL_RETRIES] if judge.best is None else [])
        wides = map_calls(
            [partial(global_refit, model, c.effect, record, values, seed) for c in retry], workers
        )
        for cand, wide in zip(retry, wides, strict=True):
            if wide.error < cand.refit_error:
                judge(cand, wide)
    # a time-stepping refit costs about a hundred runs of half a second: only when no
    # time-invariant effect has brought the record to the noise
    if not judge.complete:
        for cand in varying[:N_TIME_VARYING]:
            judge(cand, _refit(model, cand.effect, record, values, seed))
    pairs: list[Candidate] = []
    if far and not judge.complete:
        judge.single = judge.best
        pairs = _refit_pairs(model, record, values, candidates, judge, seed, workers, evidence)
    return pairs


def where_it_misses(
    model: Model, record: PassageRecord, values: Mapping[str, float], residual_m: np.ndarray
) -> tuple[list[Window], list[Band]]:
    """The residual by window along the train (:func:`residual_windows`) and by band about the
    model's first frequency (:func:`residual_bands`), for ``model`` at ``values``."""
    windows = residual_windows(
        record.t_s - values["base.t_entry_s"],
        record.w_m,
        residual_m,
        record.noise_std_m,
        model.case.train,
        model.load_case(values).speed_m_s,
        model.case.span_m,
    )
    f1 = float(natural_frequencies(model.system(values), 1)[0])
    bands = residual_bands(residual_m, record.fs_hz, f1, record.w_m, record.noise_std_m)
    return windows, bands


def diagnose(
    model: Model,
    record: PassageRecord,
    calibration: Calibration,
    *,
    n_refit: int = 6,
    alpha: float = ALPHA,
    seed: int = 0,
    time_varying: bool = True,
    evidence: Mapping[str, Mapping[str, float]] | None = None,
    workers: int = 1,
) -> Diagnosis:
    """Residual windows and bands, the ranking of absent effects, and the verdict.

    Parameters
    ----------
    model : Model
        The model version, calibrated.
    record : PassageRecord
        The passage.
    calibration : Calibration
        The model's calibration on this record (its values and simulated record).
    n_refit : int
        Candidates refitted (the best by score p-value).
    alpha : float
        Family-wise false-alarm level of the verdict.
    time_varying : bool
        Consider the time-stepping effects (``train_mass``, ``vehicle_suspension``) as
        candidates; their sensitivities cost seconds and a refit a minute.
    evidence : mapping, optional
        What the structure's own records say, by effect: start values of its refit
        (``{"elastic_bearings": {"elastic_bearings.compliance_m_N": ..., "base.EI_Nm2":
        ...}}``, from beam updating's supports finding: ``stages.passages.structure_evidence``);
        the candidate is refitted from the parent's optimum and from there, and keeps the
        better.
    workers : int
        Processes the independent refits are spread over (forked; 1: in this process).  The
        verdict does not depend on it.

    Returns
    -------
    Diagnosis
        With ``verdict`` an effect name, two joined by ``+`` (a pair that only together
        explains the record; :func:`effects_of`), ``"none"`` (the model explains the record to
        the noise) or ``"unexplained"`` (the error stays above the noise but no library effect
        reduces it significantly; ``reason`` says where the residual sits).
    """
    values = dict(calibration.values)
    residual = record.w_m - calibration.simulated_m
    whiten = Whitener.from_quiet(record.w_m[record.quiet])
    t_rel = record.t_s - values["base.t_entry_s"]
    windows, bands = where_it_misses(model, record, values, residual)
    notes: list[str] = []
    if not time_varying:
        notes.append("the time-stepping effects (train_mass, vehicle_suspension) were not scanned")
    candidates = scan(
        model, record, values, calibration.fitted, residual, whiten, notes, time_varying
    )
    candidates += scan_held(model, record, values, calibration.fitted, residual, whiten)
    candidates.sort(key=lambda c: (c.p_value, c.expected_error))
    judge = _Judge(record, calibration, whiten, m=max(len(candidates), 1), alpha=alpha)
    pairs = _refit_candidates(
        model, record, calibration, candidates, judge, n_refit, seed, evidence, workers
    )
    refitted = [c for c in candidates + pairs if math.isfinite(c.bic_drop)]
    rest = [c for c in candidates if not math.isfinite(c.bic_drop)]
    verdict, reason = _reason(judge, windows, bands)
    return Diagnosis(
        error=calibration.error,
        correlation=calibration.correlation,
        noise_floor=calibration.noise_floor,
        windows=windows,
        bands=bands,
        candidates=sorted(refitted, key=lambda c: -c.bic_drop) + rest,
        verdict=verdict,
        reason=reason,
        residual_m=residual,
        t_rel_s=t_rel,
        best_refit=judge.best[2] if judge.best else None,
        whitener=whiten,
        notes=notes,
    )

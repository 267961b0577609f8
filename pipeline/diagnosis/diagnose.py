"""Diagnose one passage under one calibrated model version (docs/diagnosis.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from pipeline.calibration.fit import Calibration, calibrate
from pipeline.calibration.profile import profile_start
from pipeline.diagnosis.ranking import Candidate, scan
from pipeline.diagnosis.residual import (
    Band,
    Whitener,
    Window,
    residual_bands,
    residual_windows,
)
from pipeline.physics.assembly import natural_frequencies
from pipeline.physics.effects import get_effect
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

GLOBAL_RETRIES = 2
"""Far from the noise, when no local refit explains the record, the best-ranked candidates (at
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
    return any(p.profile_step > 0 for p in get_effect(effect).params)


def global_refit(
    model: Model, effect: str, record: PassageRecord, values: dict[str, float], seed: int
) -> Calibration:
    """A refit with ``effect`` added that does not rely on the parent's basin: a profile scan
    over the effect's multimodal parameter (one that declares ``profile_step``), else a
    differential evolution, each followed by a local search."""
    child = model.with_effect(effect)
    start = nested_start(child, effect, values)
    # the profile's other parameters start from the model's EI, not the parent's (biased by
    # what was missing)
    start["base.EI_Nm2"] = child.values()["base.EI_Nm2"]
    steps = {f"{effect}.{p.name}": p.profile_step for p in get_effect(effect).params}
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


def diagnose(
    model: Model,
    record: PassageRecord,
    calibration: Calibration,
    *,
    n_refit: int = 6,
    alpha: float = ALPHA,
    seed: int = 0,
    time_varying: bool = True,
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

    Returns
    -------
    Diagnosis
        With ``verdict`` an effect name, ``"none"`` (the model explains the record to the noise)
        or ``"unexplained"`` (the error stays above the noise but no library effect reduces it
        significantly; ``reason`` says where the residual sits).
    """
    values = dict(calibration.values)
    residual = record.w_m - calibration.simulated_m
    whiten = Whitener.from_quiet(record.w_m[record.quiet])
    lc = model.load_case(values)
    t_rel = record.t_s - values["base.t_entry_s"]
    windows = residual_windows(
        t_rel,
        record.w_m,
        residual,
        record.noise_std_m,
        model.case.train,
        lc.speed_m_s,
        model.case.span_m,
    )
    f1 = float(natural_frequencies(model.system(values), 1)[0])
    bands = residual_bands(residual, record.fs_hz, f1, record.w_m, record.noise_std_m)
    notes: list[str] = []
    if not time_varying:
        notes.append("the time-stepping effects (train_mass, vehicle_suspension) were not scanned")
    candidates = scan(
        model, record, values, calibration.fitted, residual, whiten, notes, time_varying
    )
    m = max(len(candidates), 1)
    chi0 = _whitened_chi2(whiten, residual)
    n_eff = max(len(residual) - 1, 1)
    best: tuple[float, Candidate, Calibration] | None = None
    complete = COMPLETE_RATIO * calibration.noise_floor
    far = calibration.error > complete
    promising = [c for c in candidates if c.p_value < REFIT_P]
    if far:
        promising = promising or candidates  # far from the noise: the best few, whatever
    else:
        # near the noise the steps are small and the linearised one predicts the refit
        promising = [c for c in promising if _may_be_practical(c, calibration)]
    # the time-stepping candidates are refitted last (below), the best-ranked one at most
    varying = [c for c in promising if get_effect(c.effect).time_varying]
    fixed = [c for c in promising if not get_effect(c.effect).time_varying]
    # a multimodal effect's linearised score says little about what its refit will find
    chosen = fixed[:n_refit] + [c for c in fixed[n_refit:] if _profiled(c.effect)]
    excess = calibration.error - calibration.noise_floor

    def judge(cand: Candidate, refit: Calibration) -> None:
        """Record a candidate's refit and keep it as the verdict if it is the best so far."""
        nonlocal best
        drop = chi0 - _whitened_chi2(whiten, record.w_m - refit.simulated_m)
        k = max(len(refit.fitted) - len(calibration.fitted), 1)
        cand.refit_error = refit.error
        prefix = f"{cand.effect}."
        cand.params = {
            key[len(prefix) :]: v for key, v in refit.values.items() if key.startswith(prefix)
        }
        cand.std = {key[len(prefix) :]: v for key, v in refit.std.items() if key.startswith(prefix)}
        cand.refit_p_value = (
            float(scipy.stats.chi2.sf(max(drop, 0.0), k)) * 0.5 if drop > 0 else 1.0
        )
        cand.bic_drop = drop - k * math.log(n_eff)
        explains = calibration.error - refit.error >= EXPLAIN_FRACTION * excess
        practical = explained_floors(calibration.error, refit.error, calibration.noise_floor)
        significant = (
            cand.refit_p_value < alpha / m
            and cand.bic_drop > 0
            and explains
            and practical >= PRACTICAL_FLOORS
        )
        if significant and (best is None or cand.bic_drop > best[0]):
            best = (cand.bic_drop, cand, refit)

    def refit_with(cand: Candidate, method: str) -> Calibration:
        child = model.with_effect(cand.effect)
        return calibrate(
            child,
            record,
            method=method,
            identify=False,
            start_values=nested_start(child, cand.effect, values),
            seed=seed,
            exact_polish=False,
        )

    for cand in chosen:
        judge(cand, refit_with(cand, "local"))
    if best is None and far:
        profiled = [c for c in chosen if _profiled(c.effect)]  # chosen: time-invariant only
        retry = profiled + [c for c in chosen if c not in profiled][:GLOBAL_RETRIES]
        for cand in retry:
            wide = global_refit(model, cand.effect, record, values, seed)
            if wide.error < cand.refit_error:
                judge(cand, wide)
    # a time-stepping refit costs about a hundred runs of half a second: only when no
    # time-invariant effect has brought the record to the noise
    if best is None or best[2].error > complete:
        for cand in varying[:N_TIME_VARYING]:
            judge(cand, refit_with(cand, "local"))
    refitted = [c for c in candidates if math.isfinite(c.bic_drop)]
    rest = [c for c in candidates if not math.isfinite(c.bic_drop)]
    candidates = sorted(refitted, key=lambda c: -c.bic_drop) + rest
    ratio = calibration.error / calibration.noise_floor
    if best is not None:
        cand = best[1]
        verdict = cand.effect
        reason = (
            f"adding {cand.effect} lowers the error from {calibration.error:.4g} to "
            f"{cand.refit_error:.4g} (noise floor {calibration.noise_floor:.4g}); likelihood "
            f"ratio p = {cand.refit_p_value:.2g} against {alpha / m:.2g} "
            f"({alpha:g} over {m} candidates), BIC drop {cand.bic_drop:.1f}"
        )
    elif ratio > COMPLETE_RATIO:
        worst = max(
            (w for w in windows if math.isfinite(w.error)), key=lambda w: w.error - w.noise_floor
        )
        band = max(bands, key=lambda b: b.error - b.noise_floor)
        verdict = "unexplained"
        reason = (
            f"error {ratio:.2f} x the noise floor and no library effect lowers it "
            f"significantly; the residual sits in window {worst.name} "
            f"({worst.t_start_s:.2f} to {worst.t_end_s:.2f} s, error {worst.error:.4g}) and in "
            f"the {band.name} band"
        )
    else:
        verdict = "none"
        reason = (
            f"error {ratio:.2f} x the noise floor and no effect lowers it significantly "
            f"(family-wise level {alpha:g})"
        )
    return Diagnosis(
        error=calibration.error,
        correlation=calibration.correlation,
        noise_floor=calibration.noise_floor,
        windows=windows,
        bands=bands,
        candidates=candidates,
        verdict=verdict,
        reason=reason,
        residual_m=residual,
        t_rel_s=t_rel,
        best_refit=best[2] if best else None,
        whitener=whiten,
        notes=notes,
    )

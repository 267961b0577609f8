"""Which absent effect would explain the residual: score tests, then refits ranked by BIC.

For each registered effect the model lacks, the response's sensitivity to the effect's
parameters at their neutral values (finite differences, stepping into the bounds; a parameter
whose neutral value is infinite, like a rigid layer, or an effect without parameters, gives one
direction: the response with the effect at its defaults minus without).  The sensitivities are
projected off what the model's own fitted parameters already explain, everything is whitened by
the noise's AR(1) fitted to the quiet record, and the score statistic

    S = r'^T P_b r' / sigma_e^2,   P_b the projector on the projected sensitivities,

is chi-square with one degree of freedom per direction under "nothing missing" (Rao's score
test; Cox and Hinkley, *Theoretical Statistics*, 1974, section 9.3).  A neutral value on a bound
(a compliance, a spread, a damping ratio) is the boundary case: the statistic counts only a
score pointing into the admissible side and its p-value is halved (the chi-bar-square of Self
and Liang, J. Am. Stat. Assoc. 82, 1987).  The best candidates are then refitted; their error
drop is tested by the likelihood ratio and they are ranked by BIC on the whitened Gaussian
likelihood, ``chi2 + k ln N``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from pipeline.diagnosis.residual import Whitener
from pipeline.physics.effects import Effect, EffectError, registered_effects
from pipeline.physics.effects.contract import check_effect
from pipeline.physics.model import FAST, Model
from pipeline.signal.passage import PassageRecord

#: Relative step of the finite-difference sensitivities, as a fraction of the parameter range.
STEP_FRACTION = 1e-3


@dataclass
class Candidate:
    """One absent effect's case for being added."""

    effect: str
    score: float
    p_value: float
    dof: int
    expected_error: float
    refit_error: float = float("nan")
    refit_p_value: float = float("nan")
    bic_drop: float = float("nan")
    params: dict[str, float] = field(default_factory=dict)
    std: dict[str, float] = field(default_factory=dict)
    signature: str = ""

    def as_json(self) -> dict:
        """The ``candidates`` entry of ``ballast diagnose --json``."""
        return {
            "effect": self.effect,
            "score": self.score,
            "p_value": self.p_value,
            "dof": self.dof,
            "expected_error": self.expected_error,
            "refit_error": self.refit_error,
            "refit_p_value": self.refit_p_value,
            "bic_drop": self.bic_drop,
            "params": self.params,
            "signature": self.signature,
        }


def absent_effects(model: Model, notes: list[str] | None = None) -> list[type[Effect]]:
    """Registered effects the model lacks and could take (requirements met); a user's effect
    (from a plugin or an entry point) must first keep the contract, else it is left out with a
    note."""
    have = {cls.name for cls in model.effects}
    out = []
    for cls in sorted(registered_effects(), key=lambda c: c.name):
        if cls.name in have:
            continue
        try:
            model.with_effect(cls)
        except EffectError:
            continue
        if not cls.builtin:
            problems = check_effect(cls, model.case)
            if problems:
                if notes is not None:
                    notes.append(f"user effect {cls.name!r} left out: " + "; ".join(problems))
                continue
        out.append(cls)
    return out


def _directions(
    model: Model, cls: type[Effect], values: dict[str, float], t_s: np.ndarray
) -> tuple[np.ndarray, list[int]]:
    """``(n, k)`` sensitivity columns of effect ``cls`` at neutral (each scaled to its
    parameter's range), and each one's admissible side: +1 (the neutral value is a lower
    bound: only a positive step is admissible), -1 (an upper bound), 0 (both)."""
    base = model.with_truncation(FAST)
    trial = base.with_effect(cls)
    settings = {p.key: p for p in trial.parameters}
    finite, held = {}, {}
    for p in cls.params:
        key = f"{cls.name}.{p.name}"
        if math.isfinite(p.neutral):
            finite[key] = p.neutral
        else:
            held[key] = settings[key].value
    at = {**values, **finite, **held}
    cols, one_sided = [], []
    if finite:
        y0 = trial.simulate(t_s, at)[0]
        for key, v0 in finite.items():
            lo, hi = settings[key].bounds
            step = STEP_FRACTION * (hi - lo)
            if v0 + step > hi:
                step = -step
            y1 = trial.simulate(t_s, {**at, key: v0 + step})[0]
            cols.append((y1 - y0) / step * (hi - lo))
            one_sided.append(1 if v0 <= lo else (-1 if v0 >= hi else 0))
    if held or not cls.params:
        cols.append(trial.simulate(t_s, at)[0] - base.simulate(t_s, values)[0])
        one_sided.append(1)  # the effect is either in (weight 1) or out (0)
    return np.column_stack(cols), one_sided


def own_jacobian(model: Model, values: dict[str, float], keys: list[str], t_s) -> np.ndarray:
    """``(n, p)`` sensitivities of the response to the model's fitted parameters (central
    differences, scaled to each parameter's range)."""
    fast = model.with_truncation(FAST)
    settings = {p.key: p for p in model.parameters}
    cols = []
    for k in keys:
        lo, hi = settings[k].bounds
        if k == "base.t_entry_s":
            lo, hi = values[k] - 1.0, values[k] + 1.0
        h = STEP_FRACTION * (hi - lo) * 0.1
        y_plus = fast.simulate(t_s, {**values, k: values[k] + h})[0]
        y_minus = fast.simulate(t_s, {**values, k: values[k] - h})[0]
        cols.append((y_plus - y_minus) / (2 * h) * (hi - lo))
    return np.column_stack(cols) if cols else np.zeros((len(t_s), 0))


def score_test(
    residual_m: np.ndarray,
    own: np.ndarray,
    directions: np.ndarray,
    sides: list[int],
    whiten: Whitener,
) -> tuple[float, float, int, np.ndarray]:
    """Score statistic, p-value, degrees of freedom and the fitted step of the directions
    (in their units) for one candidate, after projecting off the model's own parameters."""
    r = whiten(residual_m)
    a = whiten(own)
    b = whiten(directions)
    if a.shape[1]:
        q, _ = np.linalg.qr(a)
        b = b - q @ (q.T @ b)
    keep = np.linalg.norm(b, axis=0) > 1e-12 * max(np.linalg.norm(r), 1e-300)
    side = np.array(sides)
    if keep.any():
        # a one-sided direction whose best step points out of the admissible side counts nothing
        coef, *_ = np.linalg.lstsq(b[:, keep], r, rcond=None)
        for j, idx in enumerate(np.flatnonzero(keep)):
            if side[idx] * coef[j] < 0:
                keep[idx] = False
    if not keep.any():
        return 0.0, 1.0, 0, np.zeros(directions.shape[1])
    bk = b[:, keep]
    coef, *_ = np.linalg.lstsq(bk, r, rcond=None)
    fitted = bk @ coef
    s = float(fitted @ fitted) / whiten.sigma_m**2
    dof = int(keep.sum())
    p = float(scipy.stats.chi2.sf(s, dof)) * 0.5 ** int(np.count_nonzero(side[keep]))
    step = np.zeros(directions.shape[1])
    step[keep] = coef
    return s, p, dof, step


def expected_error(measured_m: np.ndarray, residual_m: np.ndarray, directions, step) -> float:
    """Eq. 25 error after the linearised step: what adding the effect is expected to leave."""
    r = residual_m - directions @ step
    ok = np.isfinite(measured_m)
    return float(np.sum(np.abs(r[ok])) / np.sum(np.abs(measured_m[ok])))


def scan(
    model: Model,
    record: PassageRecord,
    values: dict[str, float],
    fitted: list[str],
    residual_m: np.ndarray,
    whiten: Whitener,
    notes: list[str] | None = None,
    time_varying: bool = True,
) -> list[Candidate]:
    """Score every absent effect (without the time-stepping ones if ``time_varying`` is
    False); candidates sorted by p-value, then by the error the linearised step is expected to
    leave (smallest first)."""
    own = own_jacobian(model, values, fitted, record.t_s)
    out = []
    for cls in absent_effects(model, notes):
        if cls.time_varying and not time_varying:
            continue
        try:
            dirs, sides = _directions(model, cls, values, record.t_s)
        except EffectError as exc:
            if notes is not None:
                notes.append(f"{cls.name} not scanned: {exc}")
            continue
        s, p, dof, step = score_test(residual_m, own, dirs, sides, whiten)
        out.append(
            Candidate(
                cls.name,
                s,
                p,
                dof,
                expected_error(record.w_m, residual_m, dirs, step),
                signature=cls.signature,
            )
        )
    out.sort(key=lambda c: (c.p_value, c.expected_error))
    return out

"""The diagnosis's p-values on records where nothing is hidden (issue 23, item 2).

One passage of the product's own model (the base model, regional train at 110 km/h, 13 s at
1 kHz) is simulated once; the records add laser noise to it: two lasers, each white 2 um plus a
wander, quantized to the optoNCDT 1420's 0.78 um codes, averaged, the baseline taken as the
median of the first (quiet) second.  Three noise spectra:

- ``white``: no wander;
- ``ou``: an Ornstein-Uhlenbeck wander of 1 um and 1 s per laser (an AR(1) at 1 kHz);
- ``pink``: a 1/f-like wander of 1 um per laser made by shaping white noise's FFT (flat below
  0.02 Hz), which no AR of finite order is.

The calibration is linearised (exact for a linear model): the model's own fitted parameters
(entry time, baseline offset, EI) enter through their Jacobian (``ranking.own_jacobian``), the
fit is generalized least squares in the whitened metric, first with the quiet record's noise
model, then with the one re-estimated from that fit's residual (``Whitener.from_record``), the
metric of the tests (``pipeline.calibration.fit.calibrate`` fits in it when given ``noise=``;
by default it fits in the quiet record's and takes the residual's for its deviations).  Three absent effects are tested with their
directions from ``ranking._directions``: ``bridge_damping`` and ``elastic_bearings`` (neutral
on a bound: one-sided) and ``sensor_drift`` (two-sided); the score test is
``ranking.score_test``, the likelihood ratio a linear refit with the direction added, its
chi-square drop in the same metric, halved for a one-sided parameter, ``scipy.stats.chi2.sf``
(``diagnose._Judge``'s rule, except that _Judge halves for every candidate).

With the former noise model (an AR(1) fitted to the quiet second, a white-weighted fit) the
``sensor_drift`` p-values on the 1/f record are far too small; the test asserts that too, so it
guards the change.  The measured numbers are in docs/diagnosis.md, "The noise model".
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.signal
import scipy.stats

from pipeline.diagnosis import ranking
from pipeline.diagnosis.residual import Whitener
from pipeline.physics.effects import get_effect
from pipeline.physics.model import BridgeCase, Model
from pipeline.physics.trains import Train
from pipeline.synth.campaign import TRAIN_TABLES
from tests.support.synthetic import SPEC

FS = 1000.0
DURATION_S = 13.0
QUIET = slice(0, 1000)
CODE_M = 0.78e-6
N_RECORDS = 200
CANDIDATES = ("bridge_damping", "sensor_drift", "elastic_bearings")
SPECTRA = ("white", "ou", "pink")
LEVELS = (0.05, 0.01)


@functools.cache
def passage():
    """The noise-free record, the own parameters' Jacobian and the candidates' directions."""
    train = Train.from_manifest("regional-2L7C", TRAIN_TABLES["regional-2L7C"])
    case = BridgeCase(
        SPEC.span_m, SPEC.mass_kg_m, SPEC.EI_Nm2, train, 110 / 3.6, (SPEC.span_m / 2,), SPEC.track
    )
    model = Model(case, [])
    t = np.arange(0.0, DURATION_S, 1 / FS)
    values = model.values({"base.t_entry_s": 3.0})
    y0 = model.simulate(t, values)[0]
    own = ranking.own_jacobian(model, values, ["base.t_entry_s", "base.offset_m", "base.EI_Nm2"], t)
    dirs = {c: ranking._directions(model, get_effect(c), values, t) for c in CANDIDATES}
    return y0, own, dirs


def _pink(rng, n, sd, f_min=0.02):
    m = 4 * n  # longer than the record, so the record is not periodic
    f = np.fft.rfftfreq(m, 1 / FS)
    shape = np.zeros_like(f)
    shape[1:] = 1 / np.sqrt(np.maximum(f[1:], f_min))
    x = np.fft.irfft((rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) * shape, m)
    x = x[:n]
    return x / np.std(x) * sd


def _ou(rng, n, sd, tau_s=1.0):
    phi = np.exp(-1 / (FS * tau_s))
    drive = sd * np.sqrt(1 - phi**2) * rng.standard_normal(n)
    drive[0] = sd * rng.standard_normal()
    return scipy.signal.lfilter([1.0], [1.0, -phi], drive)


def record(rng, y0, spectrum):
    """What the two lasers give for the bending deflection ``y0`` (m)."""
    lasers = []
    for _ in range(2):
        x = y0 + 2e-6 * rng.standard_normal(y0.size)
        if spectrum == "ou":
            x = x + _ou(rng, y0.size, 1e-6)
        elif spectrum == "pink":
            x = x + _pink(rng, y0.size, 1e-6)
        lasers.append(np.round(x / CODE_M) * CODE_M)
    w = np.mean(lasers, axis=0)
    return w - np.median(w[QUIET])


def _gls(whiten, r0, a):
    coef, *_ = np.linalg.lstsq(whiten(a), whiten(r0), rcond=None)
    return r0 - a @ coef


def lr_p_values(whiten, residual, own, dirs) -> dict[str, float]:
    """The likelihood ratio of a linear refit with each candidate's direction added (on its
    admissible side), as ``diagnose._Judge`` computes it from the chi-square drop; the
    columns are whitened once (the whitening is linear)."""
    names = list(dirs)
    cols = np.column_stack([own, *(dirs[c][0][:, 0] for c in names), residual])
    w = whiten(cols)
    k = own.shape[1]
    w_own, w_r = w[:, :k], w[:, -1]
    chi0 = float(w_r @ w_r)
    out = {}
    for j, c in enumerate(names):
        side = dirs[c][1][0]
        a = np.column_stack([w_own, w[:, k + j]])
        coef, *_ = np.linalg.lstsq(a, w_r, rcond=None)
        e1 = w_r - a @ coef
        drop = (chi0 - float(e1 @ e1)) / whiten.sigma_m**2
        if side * coef[-1] < 0 or drop <= 0:
            out[c] = 1.0  # the best admissible step is none
        else:
            out[c] = float(scipy.stats.chi2.sf(drop, 1)) * (0.5 if side else 1.0)
    return out


def study(spectrum: str, method: str, n_records: int = N_RECORDS, seed: int = 0):
    """``{candidate: (score p-values, LR p-values)}`` over ``n_records`` nothing-hidden records.

    ``method`` ``"new"``: the fit in the quiet record's AR(p) metric, the noise re-estimated
    from its residual, the fit repeated and both tests in that metric; ``"old"``: the former
    pipeline, a white-weighted fit and the tests whitened by the quiet second's AR(1);
    ``"quiet"``: the fit and the tests in the quiet second's AR(p) metric alone (what
    ``Whitener.from_quiet`` gives).
    """
    y0, own, dirs = passage()
    rng = np.random.default_rng(seed)
    out = {c: ([], []) for c in CANDIDATES}
    for _ in range(n_records):
        w = record(rng, y0, spectrum)
        r0 = w - y0
        if method == "old":
            r = r0 - own @ np.linalg.lstsq(own, r0, rcond=None)[0]
            whiten = Whitener.ar1(w[QUIET])
        elif method == "quiet":
            whiten = Whitener.from_quiet(w[QUIET])
            r = _gls(whiten, r0, own)
        else:
            r = _gls(Whitener.from_quiet(w[QUIET]), r0, own)
            whiten = Whitener.from_record(w[QUIET], r)
            r = _gls(whiten, r0, own)
        lr = lr_p_values(whiten, r, own, dirs)
        for c, (b, sides) in dirs.items():
            out[c][0].append(ranking.score_test(r, own, b, sides, whiten)[1])
            out[c][1].append(lr[c])
    return {c: (np.array(s), np.array(lr)) for c, (s, lr) in out.items()}


def ks_uniform(p: np.ndarray, one_sided: bool, seed: int = 0) -> float:
    """Kolmogorov-Smirnov p-value of ``p`` against the uniform law.  A one-sided test's
    p-value is 1 when the score points out of the admissible side (half the records under the
    null: the chi-bar-square's atom); that atom is spread uniformly over (0.5, 1) first."""
    if one_sided:
        rng = np.random.default_rng(seed)
        p = np.where(p >= 1.0, rng.uniform(0.5, 1.0, p.size), p)
    return float(scipy.stats.kstest(p, "uniform").pvalue)


def within_binomial(p: np.ndarray, level: float) -> bool:
    """Whether the false-alarm count at ``level`` is no more than the level allows within
    binomial error (one-sided binomial test at 0.001: with 36 such checks per run)."""
    k = int(np.sum(p < level))
    return scipy.stats.binom.sf(k - 1, p.size, level) > 1e-3


def summary(result) -> dict:
    """KS p-values and false-alarm rates by candidate and test (for the docs)."""
    dirs = passage()[2]
    out = {}
    for c, (score, lr) in result.items():
        one = bool(dirs[c][1][0])
        out[c] = {
            name: (round(ks_uniform(p, one), 3), *(float(np.mean(p < a)) for a in LEVELS))
            for name, p in (("score", score), ("lr", lr))
        }
    return out


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_p_values_are_uniform_and_false_alarms_at_the_level(spectrum):
    result = study(spectrum, "new")
    print(spectrum, summary(result))
    dirs = passage()[2]
    for c, (score, lr) in result.items():
        one = bool(dirs[c][1][0])
        for name, p in (("score", score), ("lr", lr)):
            assert ks_uniform(p, one) > 0.01, (spectrum, c, name, summary(result)[c])
            for level in LEVELS:
                assert within_binomial(p, level), (spectrum, c, name, level, np.mean(p < level))
    pooled = np.concatenate([s for s, _ in result.values()])
    for level in LEVELS:
        # all candidates together: at or below the level within two binomial standard errors
        bound = level + 2 * np.sqrt(level * (1 - level) / pooled.size)
        assert np.mean(pooled < level) <= bound, (level, np.mean(pooled < level))


def test_the_former_ar1_whitening_fails_on_the_1f_spectrum():
    """The guard: with the quiet second's AR(1) the drift test rejects far too often."""
    result = study("pink", "old")
    print("pink, old", summary(result))
    score, lr = result["sensor_drift"]
    for p in (score, lr):
        assert ks_uniform(p, False) < 0.01
        assert not within_binomial(p, 0.05) and np.mean(p < 0.05) > 0.3

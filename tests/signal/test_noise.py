"""The noise model (pipeline/signal/noise.py): Burg and AIC on AR records, the exact whitening
of the relaxation spectrum, NaN handling, and the whitened residual's correlation on a record
with a slow laser wander, before (the former AR(1) of the quiet second) and after."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from pipeline.diagnosis.residual import Whitener
from pipeline.signal.noise import ARNoise, SpectralNoise, autocorrelation, levinson, noise_model

FS = 1000.0


def wander_record(rng, n=13000, tau_s=1.0):
    """The bending record's noise: two lasers of 2 um white plus a 1 um Ornstein-Uhlenbeck
    wander of ``tau_s``, each quantized to 0.78 um codes, averaged."""
    phi = np.exp(-1 / (FS * tau_s))
    out = []
    for _ in range(2):
        drive = 1e-6 * np.sqrt(1 - phi**2) * rng.standard_normal(n)
        drive[0] = 1e-6 * rng.standard_normal()
        x = 2e-6 * rng.standard_normal(n) + scipy.signal.lfilter([1.0], [1.0, -phi], drive)
        out.append(np.round(x / 0.78e-6) * 0.78e-6)
    return np.mean(out, axis=0)


def test_burg_and_aic_recover_an_ar2():
    rng = np.random.default_rng(0)
    e = rng.standard_normal(20000)
    x = scipy.signal.lfilter([1.0], [1.0, -1.5, 0.7], e)
    m = ARNoise.fit(x)  # AIC may keep a few negligible extra coefficients (it is not consistent)
    assert m.order >= 2 and np.abs(m.a[3:]).max(initial=0.0) < 0.05
    assert m.a[1] == pytest.approx(-1.5, abs=0.02) and m.a[2] == pytest.approx(0.7, abs=0.02)
    assert m.sigma_m == pytest.approx(1.0, rel=0.02)
    assert ARNoise.fit(x, criterion="bic").order == 2
    assert ARNoise.fit(x, order=2).order == 2


def test_white_noise_gets_order_zero_and_a_plain_scaling():
    rng = np.random.default_rng(1)
    x = 2e-6 * rng.standard_normal(1000)
    m = ARNoise.fit(x)
    assert m.order == 0
    np.testing.assert_allclose(m.whiten(x), x)
    assert m.sigma_m == pytest.approx(np.std(x, ddof=1), rel=1e-6)


def test_whitening_keeps_shapes_and_takes_nan_as_zero():
    rng = np.random.default_rng(2)
    x = scipy.signal.lfilter([1.0], [1.0, -0.8], rng.standard_normal(3000))
    w = Whitener.from_quiet(x)
    two = np.column_stack([x, 2 * x])
    assert w(two).shape == (3000 - w.order, 2) and w(x).shape == (3000 - w.order,)
    np.testing.assert_allclose(w(two)[:, 1], 2 * w(x))
    y = x.copy()
    y[100:110] = np.nan
    z = x.copy()
    z[100:110] = 0.0
    np.testing.assert_allclose(w(y), w(z))
    # a NaN stretch splits the estimate, it does not poison it
    assert np.isfinite(Whitener.from_quiet(y).sigma_m)
    s = SpectralNoise.fit(y)
    assert s.whiten(y).shape == (3000,) and np.isfinite(s.whiten(y)).all()


def test_levinson_whitening_is_exact_for_its_covariance():
    g = 0.5 * 0.99 ** np.arange(401)
    g[0] += 1.0
    head, _, var = levinson(g)
    sigma = np.linalg.cholesky(scipy.linalg.toeplitz(g[:400]))
    w = head * np.sqrt(1.0 / var[:-1])[:, None]
    np.testing.assert_allclose(w @ sigma @ sigma.T @ w.T, np.eye(400), atol=1e-10)
    rng = np.random.default_rng(3)
    m = SpectralNoise.fit(wander_record(rng, 4000), FS, order=300)
    lags = np.arange(4000)
    gamma = np.array(m.q) @ (np.array(m.phi)[:, None] ** lags[None, :])
    gamma[0] += m.s0
    cov = scipy.linalg.toeplitz(gamma[:600])
    ww = m.whiten(np.eye(600))
    c = ww @ cov @ ww.T / m.sigma_m**2
    assert np.abs(np.diag(c) - 1).max() < 1e-8  # the first rows: the exact Cholesky factor
    assert np.abs(c - np.eye(600)).max() < 0.02  # the converged filter after row 300


def test_relaxation_spectrum_holds_white_noise_and_a_wander():
    rng = np.random.default_rng(4)
    white = SpectralNoise.fit(1.41e-6 * rng.standard_normal(13000), FS)
    assert sum(white.q) / white.s0 < 0.02
    wander = SpectralNoise.fit(wander_record(rng), FS)
    share = sum(wander.q) / (wander.s0 + sum(wander.q))
    assert 0.1 < share < 0.4  # 0.71^2 / (1.41^2 + 0.71^2) = 0.20 of the variance is the wander
    assert isinstance(noise_model(np.zeros(1000) + rng.standard_normal(1000)), ARNoise)


def test_whitened_autocorrelation_on_a_wander_record_before_and_after():
    """On the record with a 1 s wander the former AR(1) of the quiet second leaves the whitened
    noise correlated at lags 10 and 100 (every p-value too small); the AR(p) of the quiet
    second (order by AIC) lowers that, the relaxation spectrum fitted to the whole record
    removes it.  Mean over 10 records; the numbers are in docs/diagnosis.md."""
    rng = np.random.default_rng(5)
    lags = (1, 10, 100)
    old, quiet, record = [], [], []
    for _ in range(10):
        x = wander_record(rng)
        x = x - np.median(x[:1000])
        for out, w in (
            (old, Whitener.ar1(x[:1000])),
            (quiet, Whitener.from_quiet(x[:1000])),
            (record, Whitener.from_record(x[:1000], x)),
        ):
            out.append([autocorrelation(w(x), lags)[k] for k in lags])
    old, quiet, record = (np.mean(v, axis=0) for v in (old, quiet, record))
    print(
        "lags",
        lags,
        "AR(1)",
        old.round(3),
        "AR(p) quiet",
        quiet.round(3),
        "record",
        record.round(3),
    )
    assert old[1] > 0.08 and old[2] > 0.08
    assert np.abs(record).max() < 0.01


def test_adjoints_and_the_covariance_product():
    """``adjoint`` is the transpose of ``whiten`` (the calibration's sandwich covariance uses
    it) and ``covariance_times`` the Toeplitz product of the fitted spectrum."""
    rng = np.random.default_rng(6)
    x = wander_record(rng, 3000)
    ar = ARNoise.fit(x)
    sp = SpectralNoise.fit(x, FS, order=200)
    u = rng.standard_normal((3000, 2))
    for m in (ar, sp):
        e = rng.standard_normal((3000 - (m.order if m is ar else 0), 2))
        assert np.sum(m.whiten(u) * e) == pytest.approx(np.sum(u * m.adjoint(e)), rel=1e-9)
    cov = scipy.linalg.toeplitz(sp.autocovariance(3000))
    np.testing.assert_allclose(sp.covariance_times(u), cov @ u, rtol=1e-8, atol=1e-24)

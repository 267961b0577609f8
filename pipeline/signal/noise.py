"""The laser noise as the data show it: an autoregressive model, its order chosen from the record.

A laser's noise is not white: besides the white read-out noise (about 2 um per laser on the
optoNCDT 1420) and the code quantization (0.78 um a code, nearly white), the reading wanders
slowly (thermal, the target's surface, the mount), with a spectrum that rises toward low
frequencies (an Ornstein-Uhlenbeck-like wander, or a 1/f-like one).  Every test statistic of the
diagnosis and the calibration's likelihood assume a known noise covariance; when they take the
noise as white, or as an AR(1) fitted to the quiet second before the train, the whitened
residual keeps a correlation at long lags (0.13 at lag 10 and 0.11 at lag 100 on a record with
a 1 s wander) and every p-value is far too small.

The model (:class:`ARNoise`)
----------------------------
An autoregression of order ``p`` on the samples (``fs`` = the record's rate),

    x_t = -(a_1 x_{t-1} + ... + a_p x_{t-p}) + e_t,    e_t white, std ``sigma_m`` (m),

fitted by Burg's method (Burg 1975; Kay, *Modern Spectral Estimation*, 1988, section 7.3): the
reflection coefficients minimise the forward and backward prediction errors together, so the
fitted filter is always minimum phase (stable) and, unlike Yule-Walker, not biased by the
implicit zero padding of the autocovariance on short records.  ``p`` is chosen by Akaike's
criterion ``AIC(p) = N ln sigma_p^2 + 2 p`` over ``0..p_max``: the noise is not an AR of any
finite order (white plus a wander is an ARMA with a near-unit moving-average root), and AIC is
the criterion that is asymptotically efficient for such an AR(inf) approximation (Shibata,
Ann. Stat. 8, 1980), where BIC would keep the order too low.  On a white record the criterion
chooses ``p = 0`` (or a few negligible coefficients) and the whitening is a plain scaling.

The prediction-error filter ``A(z) = 1 + a_1 z^-1 + ... + a_p z^-p`` whitens: ``e = A x``,
taken as exact from the ``p``-th sample on (the conditional likelihood; the first ``p`` rows are
dropped), for an ``(n,)`` or ``(n, k)`` array alike (:meth:`ARNoise.whiten`).  Applied to the
residual *and* to the sensitivities, it turns every least-squares statistic into a generalized
least-squares one (``r^T Sigma^-1 r`` with ``Sigma`` the AR's covariance).

What it is estimated from
-------------------------
- :meth:`ARNoise.fit` on the quiet record alone (about a second, 1000 samples at 1 kHz): the
  noise with no model in it, but too short to see a wander slower than about 1 Hz (it looks like
  a random offset and slope there).
- :meth:`SpectralNoise.fit` on a calibrated model's residual over the whole record (10 to 15
  s): noise plus what the model misses.  Under the null hypothesis of a test (the model is
  complete) that *is* the noise, seen with ten times the samples and down to a tenth of a
  hertz; the fitted parameters remove ``k`` of its ``N`` degrees of freedom (negligible).  A
  smooth model-form misfit (a bridge that is not quite the model's beam) enters the estimate
  as low-frequency "noise", so a test against it asks whether an effect's signature stands
  out of the residual's own spectrum:
  conservative by design (docs/diagnosis.md, "The noise model").  An AR is not used there: a
  drift ramp's information lies in the record's lowest two or three periodogram ordinates,
  which an AR of modest order (AIC chose about 80 on such residuals) does not follow, and the
  drift test stayed far too liberal (18 % false alarms at the 5 % level with a 1 s wander).
  :class:`SpectralNoise` is a smooth, parametric spectrum (white plus relaxation components)
  fitted by Whittle's likelihood, whitened exactly in the time domain (:func:`levinson`).

A nonparametric spectral whitener, the periodogram smoothed and divided out in the frequency
domain, was considered and not used: it treats the record as periodic, so the directions that
matter most at low frequency (an offset, a drift ramp) get a wrap-around jump whose broadband
content it misweights.  The time-domain filters have no such edge.

:func:`noise_model` picks the estimate: the residual's when one is given, else the quiet
record's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal

#: Largest AR order searched on the quiet record (about 1000 samples).
P_MAX_QUIET = 40
#: Largest AR order searched on a whole record's residual (about 10 000 samples or more): the
#: wander's slow correlation needs a long filter once the record is long enough to see it.
P_MAX_RECORD = 200
#: At most one order per this many samples (AIC's penalty is too weak on short records).
SAMPLES_PER_ORDER = 20
CRITERIA = ("aic", "bic")


def _segments(x: np.ndarray) -> list[np.ndarray]:
    """The contiguous finite stretches of ``x`` (NaN splits it)."""
    ok = np.isfinite(x)
    if ok.all():
        return [x]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    return [x[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a > 1]


def burg(segments: Sequence[np.ndarray], p_max: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Burg's recursion over one or several stretches of a zero-mean series.

    Parameters
    ----------
    segments : sequence of numpy.ndarray
        Contiguous stretches (m); their prediction errors are pooled, none crosses a gap.
    p_max : int
        Largest order.

    Returns
    -------
    filters : list of numpy.ndarray
        ``filters[p]`` the prediction-error filter ``[1, a_1, ..., a_p]`` of order ``p``.
    variance : numpy.ndarray
        ``variance[p]`` Burg's innovation variance of order ``p`` (m^2).
    """
    segs = [np.asarray(s, float) for s in segments if len(s) > 1]
    n = sum(len(s) for s in segs)
    e0 = sum(float(s @ s) for s in segs) / max(n, 1)
    a = np.array([1.0])
    filters, variance = [a], [e0]
    f = [s[1:].copy() for s in segs]
    b = [s[:-1].copy() for s in segs]
    e = e0
    for _ in range(p_max):
        num = sum(float(fi @ bi) for fi, bi in zip(f, b, strict=True))
        den = sum(float(fi @ fi + bi @ bi) for fi, bi in zip(f, b, strict=True))
        if den <= 0:
            break
        k = -2.0 * num / den
        a = np.concatenate([a, [0.0]]) + k * np.concatenate([[0.0], a[::-1]])
        e *= 1.0 - k * k
        filters.append(a)
        variance.append(e)
        nf = [(fi + k * bi)[1:] for fi, bi in zip(f, b, strict=True)]
        nb = [(bi + k * fi)[:-1] for fi, bi in zip(f, b, strict=True)]
        keep = [len(x) > 0 for x in nf]
        f = [x for x, ok in zip(nf, keep, strict=True) if ok]
        b = [x for x, ok in zip(nb, keep, strict=True) if ok]
        if not f:
            break
    return filters, np.array(variance)


@dataclass(frozen=True)
class ARNoise:
    """An AR(p) noise model and its whitening filter.

    Attributes
    ----------
    a : tuple of float
        The prediction-error filter ``(1, a_1, ..., a_p)``: ``e_t = sum_j a_j x_{t-j}``.
    sigma_m : float
        Standard deviation of the innovations ``e`` (m): of the whitened noise.
    n : int
        Samples the model was estimated from.
    criterion : str
        How ``p`` was chosen (``"aic"``, ``"bic"`` or ``"fixed"``).
    source : str
        What it was estimated from (``"quiet"``, ``"residual"``, ``"white"``).
    """

    a: tuple[float, ...]
    sigma_m: float
    n: int = 0
    criterion: str = "aic"
    source: str = "quiet"

    @property
    def order(self) -> int:
        """The AR order ``p``."""
        return len(self.a) - 1

    @classmethod
    def white(cls, sigma_m: float) -> ARNoise:
        """White noise of standard deviation ``sigma_m`` (order 0)."""
        return cls((1.0,), float(sigma_m), 0, "fixed", "white")

    @classmethod
    def fit(
        cls,
        x_m: np.ndarray,
        *,
        p_max: int | None = None,
        criterion: str = "aic",
        order: int | None = None,
        source: str = "quiet",
    ) -> ARNoise:
        """Fit to a record of noise (its mean removed; NaN samples split it into stretches).

        Parameters
        ----------
        x_m : numpy.ndarray
            The noise (m): the quiet record, or a residual.
        p_max : int, optional
            Largest order searched; by default :data:`P_MAX_QUIET` for up to 2000 samples and
            :data:`P_MAX_RECORD` above, never more than one per :data:`SAMPLES_PER_ORDER`
            samples.
        criterion : {"aic", "bic"}
            Order selection: ``N ln sigma_p^2 + c p``, ``c = 2`` (AIC) or ``ln N`` (BIC).
        order : int, optional
            A fixed order instead (``order=1`` is the former AR(1) whitening, by Burg).
        source : str
            Recorded in :attr:`source`.
        """
        if criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
        x = np.asarray(x_m, float)
        if x.ndim != 1:
            raise ValueError(f"the noise record must be one-dimensional, got shape {x.shape}")
        finite = x[np.isfinite(x)]
        n = finite.size
        if n < 3:
            sd = float(np.std(finite)) if n else float("nan")
            return cls((1.0,), sd, n, "fixed", source)
        segs = _segments(x - float(np.mean(finite)))
        if p_max is None:
            p_max = P_MAX_QUIET if n <= 2000 else P_MAX_RECORD
        p_max = int(min(p_max, max(n // SAMPLES_PER_ORDER, 1)))
        if order is not None:
            p_max = int(order)
        filters, var = burg(segs, p_max)
        if order is not None:
            p = min(int(order), len(filters) - 1)
            criterion = "fixed"
        else:
            penalty = 2.0 if criterion == "aic" else math.log(n)
            with np.errstate(divide="ignore"):
                ic = n * np.log(np.maximum(var, 1e-300)) + penalty * np.arange(len(var))
            p = int(np.argmin(ic))
        model = cls(tuple(float(c) for c in filters[p]), 1.0, n, criterion, source)
        # the innovation std from the whitened samples themselves (the conditional likelihood's
        # estimate, degrees of freedom for the p coefficients and the mean)
        e = np.concatenate([model._filter(s) for s in segs if len(s) > p])
        dof = max(e.size - p - 1, 1)
        return cls(model.a, float(math.sqrt(float(e @ e) / dof)), n, criterion, source)

    def _filter(self, x: np.ndarray) -> np.ndarray:
        """``A x`` along axis 0, the first ``p`` rows dropped."""
        if self.order == 0:
            return x * 1.0
        return scipy.signal.lfilter(np.asarray(self.a), [1.0], x, axis=0)[self.order :]

    def whiten(self, x: np.ndarray) -> np.ndarray:
        """The innovations ``A x`` along the first axis of an ``(n,)`` or ``(n, k)`` array, in
        its units; ``n - p`` rows (the first ``p`` need the samples before the record).  NaN
        samples are taken as 0 (they then add nothing of their own), as the former AR(1)
        whitening did."""
        x = np.asarray(x, float)
        return self._filter(np.where(np.isfinite(x), x, 0.0))

    __call__ = whiten

    def adjoint(self, e: np.ndarray) -> np.ndarray:
        """The transpose of :meth:`whiten`: ``W^T e`` for ``e`` of ``n - p`` rows, ``n`` rows
        out (so ``W^T W x`` is ``Sigma^-1 x`` times ``sigma_m^2``)."""
        e = np.asarray(e, float)
        if self.order == 0:
            return e * 1.0
        full = np.zeros((e.shape[0] + self.order, *e.shape[1:]))
        full[self.order :] = e
        return scipy.signal.lfilter(np.asarray(self.a), [1.0], full[::-1], axis=0)[::-1]

    def psd(self, f_hz: np.ndarray, fs_hz: float) -> np.ndarray:
        """The model's one-sided power spectral density (m^2/Hz) at ``f_hz``."""
        w = 2 * np.pi * np.asarray(f_hz, float) / fs_hz
        z = np.exp(-1j * np.outer(w, np.arange(self.order + 1)))
        return 2 * self.sigma_m**2 / fs_hz / np.abs(z @ np.asarray(self.a)) ** 2

    def describe(self) -> str:
        """One line for notes and reports."""
        return (
            f"AR({self.order}) by Burg, order by {self.criterion.upper()}, from the "
            f"{self.source} ({self.n} samples): innovation sigma {self.sigma_m * 1e6:.3f} um"
        )


def autocorrelation(x: np.ndarray, lags: Sequence[int]) -> dict[int, float]:
    """Sample autocorrelation of ``x`` (NaN dropped pairwise, mean removed) at ``lags``."""
    x = np.asarray(x, float)
    x = x - np.nanmean(x)
    var = float(np.nanmean(x * x))
    out = {}
    for lag in lags:
        prod = x[lag:] * x[:-lag] if lag else x * x
        out[int(lag)] = float(np.nanmean(prod) / var)
    return out


#: Iterations of the Whittle fit and its stopping tolerance (relative change of the negative
#: log-likelihood).
WHITTLE_ITERATIONS = 200
WHITTLE_TOL = 1e-10


def whittle_weights(
    basis: np.ndarray, periodogram: np.ndarray, counts: np.ndarray | None = None
) -> np.ndarray:
    """Non-negative weights ``c`` of spectral components ``basis`` (``(J, K)``, per frequency)
    that minimise Whittle's negative log-likelihood ``sum_k n_k (ln S_k + I_k / S_k)``,
    ``S = c @ basis``, ``n_k`` = ``counts`` the ordinates each column averages (1 each by
    default): bounded quasi-Newton (L-BFGS-B) on ``ln c``, from every slow component at a
    hundredth of the white level, so one the record does not hold goes to a negligible
    weight."""
    per = np.asarray(periodogram, float)
    n_k = np.ones_like(per) if counts is None else np.asarray(counts, float)
    level = float(np.sum(n_k * per) / np.sum(n_k))
    scale = float(np.sum(n_k))

    def nll(theta: np.ndarray) -> tuple[float, np.ndarray]:
        c = np.exp(theta)
        s = c @ basis
        f = float(np.sum(n_k * (np.log(s) + per / s))) / scale
        grad = (basis @ (n_k * (1.0 / s - per / s**2))) * c / scale
        return f, grad

    theta0 = np.full(basis.shape[0], math.log(0.01 * level))
    theta0[0] = math.log(level)
    bounds = [(math.log(level) - 35.0, math.log(level) + 25.0)] * basis.shape[0]
    res = scipy.optimize.minimize(
        nll,
        theta0,
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        options={"maxiter": WHITTLE_ITERATIONS, "ftol": WHITTLE_TOL, "gtol": 1e-9},
    )
    return np.exp(res.x)


def levinson(gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Levinson-Durbin on an autocovariance ``gamma[0..m]``.

    Returns
    -------
    head : numpy.ndarray
        ``(m, m)`` lower-triangular, row ``t`` the order-``t`` prediction-error filter applied
        to ``x_0..x_t`` (``head[t, t - j] = a^(t)_j``), so ``head @ x[:m]`` are the exact
        prediction errors of the first ``m`` samples (the inverse Cholesky factor, unscaled).
    tail : numpy.ndarray
        The order-``m`` filter ``(1, a_1, ..., a_m)``.
    variance : numpy.ndarray
        ``variance[t]`` the order-``t`` prediction-error variance, ``t = 0..m``.
    """
    g = np.asarray(gamma, float)
    m = g.size - 1
    head = np.zeros((m, m))
    var = np.empty(m + 1)
    var[0] = g[0]
    a = np.zeros(m + 1)
    a[0] = 1.0
    if m:
        head[0, 0] = 1.0
    for t in range(1, m + 1):
        k = -float(a[:t] @ g[t:0:-1]) / var[t - 1]
        a[1 : t + 1] = a[1 : t + 1] + k * a[t - 1 :: -1][:t]
        var[t] = var[t - 1] * (1.0 - k * k)
        if t < m:
            head[t, : t + 1] = a[t::-1]
    return head, a, var


#: Correlation times (s) of the relaxation components of :class:`SpectralNoise`: half a decade
#: apart from a few samples to the record's length (a sum of such Lorentzians, weights free, is
#: the classical model of a 1/f-like wander: Dutta and Horn, Rev. Mod. Phys. 53, 1981).
TAU_PER_DECADE = 2
#: The slowest component's correlation time, as a fraction of the record's length: a slower one
#: is fitted to the record's lowest two or three periodogram ordinates alone, where the
#: directions a drift test looks along live, and absorbs them (the test turns conservative).
TAU_MAX_FRACTION = 0.2
#: Order of the exact whitening filter of :class:`SpectralNoise` (samples): rows before it use
#: the exact time-varying filters (the Cholesky factor of the covariance), rows after it the
#: converged one.
WHITENING_ORDER = 800
#: The Whittle fit keeps the first this many periodogram ordinates apart, and averages the
#: others in this many groups of geometric widths.
GROUP_FROM = 40
GROUPS = 120


@dataclass(frozen=True, eq=False)
class SpectralNoise:
    """White noise plus slow relaxation components, fitted to a long residual by Whittle's
    likelihood, and its exact whitening.

    ``S(w) = s_0 + sum_j q_j (1 - phi_j^2) / |1 - phi_j e^{-iw}|^2`` (per sample), the
    ``phi_j = exp(-1 / (fs tau_j))`` on a fixed grid of correlation times ``tau_j``
    (:data:`TAU_PER_DECADE` a decade, from 2 samples to :data:`TAU_MAX_FRACTION` of the
    record) and the weights
    ``s_0, q_j >= 0`` maximising Whittle's approximation of the Gaussian likelihood,
    ``-sum_k (ln S(w_k) + I(w_k) / S(w_k))`` over the periodogram ``I`` of the residual (Whittle
    1953; Brockwell and Davis, *Time Series: Theory and Methods*, 1991, section 10.8).  An AR of
    modest order cannot follow a wander whose spectrum climbs over the record's lowest few
    frequencies (there are only a handful of periodogram ordinates below 0.2 Hz in 13 s, and a
    drift ramp's information lies exactly there); the relaxation spectrum is smooth by
    construction and carries the shape seen between 0.2 and a few hertz down to the record's
    lowest frequencies, and it holds white noise (all ``q_j = 0``), an Ornstein-Uhlenbeck wander
    (one ``tau``, or two neighbours) and a 1/f-like one (equal weights per decade).

    The whitening is exact for that covariance (the rows of the Cholesky factor of its
    inverse, from :func:`levinson`): row ``t < m`` is the order-``t`` prediction error, the rows
    after ``m = WHITENING_ORDER`` the order-``m`` one, each scaled to the common innovation
    variance ``sigma_m^2``; the output has as many rows as the input.
    """

    s0: float
    q: tuple[float, ...]
    phi: tuple[float, ...]
    fs_hz: float
    n: int
    head: np.ndarray
    tail: np.ndarray
    sigma_m: float
    source: str = "residual"

    @property
    def order(self) -> int:
        """Length of the converged whitening filter (samples)."""
        return self.tail.size - 1

    @property
    def tau_s(self) -> tuple[float, ...]:
        """The components' correlation times (s)."""
        return tuple(-1.0 / (self.fs_hz * math.log(p)) for p in self.phi)

    @staticmethod
    def _basis(phi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Periodogram frequencies (rad/sample, 0 and Nyquist left out) and each component's
        unit-variance spectrum there, the white one first."""
        k = np.arange(1, (n - 1) // 2 + 1)
        w = 2 * np.pi * k / n
        z = np.exp(-1j * w)
        comps = [np.ones_like(w)]
        for p in phi:
            comps.append((1 - p * p) / np.abs(1 - p * z) ** 2)
        return w, np.array(comps)

    @classmethod
    def fit(
        cls,
        x_m: np.ndarray,
        fs_hz: float = 1.0,
        *,
        tau_s: Sequence[float] | None = None,
        order: int = WHITENING_ORDER,
        source: str = "residual",
    ) -> SpectralNoise:
        """Fit to a residual (m, sampled at ``fs_hz``; NaN samples taken as its mean); the
        correlation times ``tau_s`` (s) default to the grid of the class docstring (in samples,
        so the default needs no ``fs_hz``)."""
        x = np.asarray(x_m, float)
        ok = np.isfinite(x)
        x = np.where(ok, x - float(np.mean(x[ok])), 0.0)
        n = x.size
        if tau_s is None:
            lo, hi = math.log10(2.0 / fs_hz), math.log10(TAU_MAX_FRACTION * n / fs_hz)
            count = max(math.floor((hi - lo) * TAU_PER_DECADE) + 1, 1)
            tau_s = 10 ** np.linspace(lo, hi, count)
        phi = np.exp(-1.0 / (fs_hz * np.asarray(tau_s, float)))
        _, basis = cls._basis(phi, n)
        spec = np.fft.rfft(x)[1 : (n - 1) // 2 + 1]
        per = np.abs(spec) ** 2 / max(ok.sum(), 1)
        # above the lowest ordinates the spectrum is smooth on the scale of a few per cent of
        # the frequency: ordinates averaged in groups that wide (the likelihood of the group's
        # mean, each ordinate counted), which leaves the slow components' information intact
        edges = np.unique(
            np.concatenate(
                [np.arange(GROUP_FROM), np.geomspace(GROUP_FROM, per.size, GROUPS)]
            ).astype(int)
        )
        edges = np.append(edges[edges < per.size], per.size)
        counts = np.diff(edges)
        per_g = np.add.reduceat(per, edges[:-1]) / counts
        basis_g = np.add.reduceat(basis, edges[:-1], axis=1) / counts

        c = whittle_weights(basis_g, per_g, counts)
        s0, q = float(c[0]), c[1:]
        m = int(min(order, n - 1))
        lags = np.arange(m + 1)
        gamma = q @ (phi[:, None] ** lags[None, :]) if q.size else np.zeros(m + 1)
        gamma = gamma + np.where(lags == 0, s0, 0.0)
        head, tail, var = levinson(gamma)
        head *= np.sqrt(var[-1] / var[:-1])[:, None]
        return cls(
            s0,
            tuple(float(v) for v in q),
            tuple(float(p) for p in phi),
            float(fs_hz),
            n,
            head,
            tail,
            float(math.sqrt(var[-1])),
            source,
        )

    def whiten(self, x: np.ndarray) -> np.ndarray:
        """The exact innovations of ``x`` along its first axis (``(n,)`` or ``(n, k)``, in its
        units, each row of variance ``sigma_m^2``); NaN samples are taken as 0."""
        x = np.asarray(x, float)
        x = np.where(np.isfinite(x), x, 0.0)
        vec = x.ndim == 1
        x2 = x[:, None] if vec else x
        n, m = x2.shape[0], self.order
        head = min(n, m)
        out = np.empty_like(x2)
        # rows t < m: the order-t filter on x_t, ..., x_0 (a row of the Cholesky factor)
        out[:head] = self.head[:head, :head] @ x2[:head]
        if n > m:
            conv = scipy.signal.oaconvolve(x2, self.tail[:, None], mode="full", axes=0)[:n]
            out[m:] = conv[m:]
        return out[:, 0] if vec else out

    __call__ = whiten

    def adjoint(self, e: np.ndarray) -> np.ndarray:
        """The transpose of :meth:`whiten`: ``W^T e`` (as many rows as ``e``)."""
        e = np.asarray(e, float)
        vec = e.ndim == 1
        e2 = e[:, None] if vec else e
        n, m = e2.shape[0], self.order
        head = min(n, m)
        out = np.zeros_like(e2)
        out[:head] = self.head[:head, :head].T @ e2[:head]
        if n > m:
            tail = np.zeros_like(e2)
            tail[m:] = e2[m:]
            corr = scipy.signal.oaconvolve(tail[::-1], self.tail[:, None], mode="full", axes=0)
            out += corr[:n][::-1]
        return out[:, 0] if vec else out

    def autocovariance(self, n: int) -> np.ndarray:
        """``gamma[0..n-1]`` (m^2) of the fitted spectrum."""
        lags = np.arange(n)
        gamma = np.array(self.q) @ (np.array(self.phi)[:, None] ** lags[None, :])
        gamma[0] += self.s0
        return gamma

    def covariance_times(self, x: np.ndarray) -> np.ndarray:
        """``Sigma x`` along the first axis (the Toeplitz covariance by a circulant embedding;
        NaN samples taken as 0)."""
        x = np.asarray(x, float)
        x = np.where(np.isfinite(x), x, 0.0)
        n = x.shape[0]
        gamma = self.autocovariance(n)
        c = np.concatenate([gamma, [0.0], gamma[:0:-1]])
        xs = x.reshape(n, -1)
        y = np.fft.irfft(np.fft.rfft(c)[:, None] * np.fft.rfft(xs, 2 * n, axis=0), 2 * n, axis=0)
        return y[:n].reshape(x.shape)

    def describe(self) -> str:
        """One line for notes and reports."""
        share = sum(self.q) / (self.s0 + sum(self.q))
        return (
            f"white + {len(self.q)} relaxation components (Whittle, {self.n} samples of the "
            f"{self.source}): {100 * share:.0f} % of the variance slow, innovation sigma "
            f"{self.sigma_m * 1e6:.3f} um"
        )


#: What :func:`noise_model` returns: both whiten along axis 0 and carry ``sigma_m``.
NoiseModel = ARNoise | SpectralNoise


def noise_model(
    quiet_m: np.ndarray, residual_m: np.ndarray | None = None, fs_hz: float = 1.0
) -> NoiseModel:
    """The record's noise model: from a calibrated model's residual over the whole record
    (:class:`SpectralNoise`, white plus slow relaxation components, Whittle) when one is given
    and longer than the quiet record, else from the quiet record alone (:class:`ARNoise`,
    Burg, the order by AIC up to :data:`P_MAX_QUIET`)."""
    q = np.asarray(quiet_m, float)
    if residual_m is not None:
        r = np.asarray(residual_m, float)
        if np.isfinite(r).sum() > np.isfinite(q).sum():
            return SpectralNoise.fit(r, fs_hz, source="residual")
    return ARNoise.fit(q, p_max=P_MAX_QUIET, source="quiet")

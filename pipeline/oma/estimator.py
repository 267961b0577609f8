"""``SSICov``: SSI-COV with a stabilization diagram, automatic mode selection and uncertainty,
in the scikit-learn estimator shape (settings in ``__init__``, ``fit`` returns self, learned
results end in ``_``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.cluster.hierarchy as sch

from pipeline.blas import single_blas_thread
from pipeline.oma.ssi import (
    OMAError,
    Poles,
    block_correlations,
    leading_svd,
    mac,
    mpc,
    mpd,
    poles_from_svd,
    preprocess,
    real_shape,
    toeplitz,
)


@dataclass
class IdentifiedMode:
    """A physical mode: mean and standard deviation of f and zeta, shape, quality indicators."""

    f_Hz: float
    f_std_Hz: float
    zeta: float
    zeta_std: float
    shape: np.ndarray
    shape_complex: np.ndarray = field(repr=False)
    mpc: float
    mpd: float
    n_poles: int
    order: int
    kind: str = "other"
    kind_order: int = 0


#: Largest orders tried in turn when ``max_order`` is None.
ORDER_STEPS = (20, 30, 40, 60, 80, 120, 160)


def _same_modes(a: list[float], b: list[float], f_tol: float) -> bool:
    return len(a) == len(b) and all(abs(x - y) < f_tol * y for x, y in zip(a, b, strict=True))


def _check_int(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise OMAError(
            f"The {name!r} parameter of SSICov must be an int >= {low}. Got {value!r} instead."
        )
    return int(value)


class SSICov:
    """Reference-based covariance-driven SSI.

    Parameters
    ----------
    i : int
        Block rows of the Toeplitz matrix (lags up to 2i); the paper's 7.
    max_order : int or None
        Largest model order of the stabilization diagram (the paper's n = 20); None grows it
        (:data:`ORDER_STEPS`, from one SVD) until the selected modes stop changing.
    n_blocks : int
        Blocks the record is cut into for the uncertainty; the paper's n_b = 70.
    refs : sequence of int, optional
        Reference channels (default: all).
    band_Hz : tuple, optional
        Zero-phase band-pass before identification (default 0.3 to 40 Hz); None for none.
    decimate : int
        Decimation factor after filtering.
    f_tol, zeta_tol, mac_min : float
        Stability between consecutive orders: relative frequency and damping change, MAC.
    zeta_max : float
        Poles damped more than this are not physical.
    mpc_min : float
        Poles whose shape's modal phase collinearity is below this are not physical.
    min_poles : int
        Stable poles a cluster needs to be a mode (default: a third of the orders).
    """

    def __init__(
        self,
        i: int = 7,
        max_order: int | None = 20,
        n_blocks: int = 70,
        refs=None,
        band_Hz: tuple[float, float] | None = (0.3, 40.0),
        decimate: int = 1,
        f_tol: float = 0.01,
        zeta_tol: float = 0.05,
        mac_min: float = 0.98,
        zeta_max: float = 0.2,
        mpc_min: float = 0.5,
        min_poles: int | None = None,
    ) -> None:
        self.i = i
        self.max_order = max_order
        self.n_blocks = n_blocks
        self.refs = refs
        self.band_Hz = band_Hz
        self.decimate = decimate
        self.f_tol = f_tol
        self.zeta_tol = zeta_tol
        self.mac_min = mac_min
        self.zeta_max = zeta_max
        self.mpc_min = mpc_min
        self.min_poles = min_poles

    def _validate(self, y: np.ndarray) -> None:
        _check_int("i", self.i, 2)
        if self.max_order is not None:
            _check_int("max_order", self.max_order, 2)
        _check_int("n_blocks", self.n_blocks, 2)
        _check_int("decimate", self.decimate, 1)
        n_ch, n = y.shape
        if self.max_order is not None and self.max_order > n_ch * self.i:
            raise OMAError(
                f"The 'max_order' parameter of SSICov must be <= n_ch * i = {n_ch * self.i} "
                f"(channels x block rows). Got {self.max_order} instead."
            )
        bad = [k for k in range(n_ch) if not np.all(np.isfinite(y[k]))]
        if bad:
            raise OMAError(
                f"channel(s) {bad} hold NaN or infinite samples; drop or fill them first"
            )
        flat = [k for k in range(n_ch) if np.ptp(y[k]) == 0]
        if flat:
            raise OMAError(f"channel(s) {flat} are constant: no vibration to identify")
        need = self.n_blocks * (4 * self.i + 2) * self.decimate
        if n < need:
            raise OMAError(
                f"the record has {n} samples; i = {self.i} and n_blocks = {self.n_blocks} "
                f"need at least {need}"
            )

    def fit(self, y: np.ndarray, fs: float, delays_s: np.ndarray | None = None) -> SSICov:
        """Identify the modes of ``y`` (channels x samples, m/s^2) sampled at ``fs`` (Hz).

        ``delays_s`` gives each channel's sampling delay (the chain offset): the shapes are
        corrected by ``exp(-lam tau)`` before they are formed. BLAS runs on one thread: the
        factorisations of a few hundred rows are faster so on a shared two-core machine, and
        the other core stays free.
        """
        with single_blas_thread():
            return self._fit(y, fs, delays_s)

    def _fit(self, y: np.ndarray, fs: float, delays_s: np.ndarray | None) -> SSICov:
        y = np.asarray(y, dtype=float)
        if y.ndim != 2:
            raise OMAError(f"records must be (channels, samples), got shape {y.shape}")
        self._validate(y)
        y, fs = preprocess(y, fs, band_Hz=self.band_Hz, decimate=self.decimate)
        n_ch = y.shape[0]
        refs = np.arange(n_ch) if self.refs is None else np.asarray(self.refs)
        r_blocks = block_correlations(y, refs, 2 * self.i, self.n_blocks)
        t = toeplitz(r_blocks.mean(axis=0), self.i)
        u, s, _ = np.linalg.svd(t)
        delays = np.zeros(n_ch) if delays_s is None else np.asarray(delays_s, float)
        self.fs_ = fs
        self.singular_values_ = s
        self._poles_of = lambda n: self._correct(poles_from_svd(u, s, n_ch, n, fs), delays)
        self.poles_ = []
        if self.max_order is None:
            self._grow_order(n_ch * self.i)
        else:
            self._identify(self.max_order)
            self.max_order_ = self.max_order
            self.order_search_ = []
            self.order_reason_ = "given"
        self._uncertainty(r_blocks, n_ch, delays)
        return self

    def _identify(self, max_order: int) -> None:
        """Poles, stability and modes up to ``max_order`` (the poles of smaller orders are
        kept from earlier calls: every order comes from the same SVD)."""
        orders = list(range(2, max_order + 1, 2))
        known = {p.order: p for p in self.poles_}
        self.poles_ = [known.get(n) or self._poles_of(n) for n in orders]
        self.stable_ = self._stability()
        self.modes_ = self._select(orders)

    def _grow_order(self, cap: int) -> None:
        """Grow the largest order through :data:`ORDER_STEPS` until the modes of one step are
        those of the step before (same number, each within ``f_tol``); keep the smaller."""
        steps = [n for n in ORDER_STEPS if n <= cap] or [cap - cap % 2]
        self.order_search_ = []
        prev = None
        for n in steps:
            self._identify(n)
            f = [m.f_Hz for m in self.modes_]
            self.order_search_.append((n, f))
            if prev is not None and f and _same_modes(prev[1], f, self.f_tol):
                self._identify(prev[0])
                self.max_order_ = prev[0]
                self.order_reason_ = (
                    f"the {len(f)} modes at orders up to {prev[0]} are those up to {n}"
                )
                return
            prev = (n, f)
        self.max_order_ = steps[-1]
        limit = f" (channels x i = {cap} allow no more)" if cap < ORDER_STEPS[-1] else ""
        self.order_reason_ = (
            f"the modes still changed at the largest order tried, {steps[-1]}{limit}"
            if self.modes_
            else f"no mode at any order tried, up to {steps[-1]}{limit}"
        )

    @staticmethod
    def _correct(p: Poles, delays: np.ndarray) -> Poles:
        return Poles(p.order, p.lam, p.shapes * np.exp(-np.outer(delays, p.lam)))

    def _physical(self, p: Poles) -> np.ndarray:
        lo = self.band_Hz[0] if self.band_Hz else 0.0
        return (
            (p.zeta > 0) & (p.zeta < self.zeta_max) & (p.f_Hz > lo) & (p.f_Hz < 0.95 * self.fs_ / 2)
        )

    def _stability(self) -> list[np.ndarray]:
        out = [np.zeros(len(self.poles_[0].lam), bool)]
        for prev, cur in zip(self.poles_[:-1], self.poles_[1:], strict=True):
            ok = np.zeros(len(cur.lam), bool)
            phys = self._physical(cur)
            for k in np.flatnonzero(phys):
                df = np.abs(prev.f_Hz - cur.f_Hz[k]) / cur.f_Hz[k]
                if not len(df):
                    continue
                j = int(np.argmin(df))
                dz = abs(prev.zeta[j] - cur.zeta[k]) / max(cur.zeta[k], 1e-12)
                ok[k] = (
                    df[j] < self.f_tol
                    and dz < self.zeta_tol
                    and mac(prev.shapes[:, j], cur.shapes[:, k]) > self.mac_min
                )
            out.append(ok)
        return out

    def _select(self, orders: list[int]) -> list[IdentifiedMode]:
        items = [
            (p, k)
            for p, st in zip(self.poles_, self.stable_, strict=True)
            for k in np.flatnonzero(st)
        ]
        if len(items) < 2:
            return []
        f = np.array([p.f_Hz[k] for p, k in items])
        shapes = [p.shapes[:, k] for p, k in items]
        n = len(items)
        d = np.zeros((n, n))
        for a in range(n):
            for b in range(a + 1, n):
                d[a, b] = d[b, a] = abs(f[a] - f[b]) / max(f[a], f[b]) + (
                    1 - mac(shapes[a], shapes[b])
                )
        z = sch.linkage(d[np.triu_indices(n, 1)], method="average")
        labels = sch.fcluster(z, t=0.05, criterion="distance")
        need = self.min_poles or max(2, len(orders) // 3)
        modes = []
        for lab in np.unique(labels):
            members = [items[m] for m in np.flatnonzero(labels == lab)]
            if len(members) < need:
                continue
            p, k = max(members, key=lambda pk: pk[0].order)
            phi = p.shapes[:, k]
            modes.append(
                IdentifiedMode(
                    f_Hz=float(p.f_Hz[k]),
                    f_std_Hz=float("nan"),
                    zeta=float(p.zeta[k]),
                    zeta_std=float("nan"),
                    shape=real_shape(phi),
                    shape_complex=phi,
                    mpc=mpc(phi),
                    mpd=mpd(phi),
                    n_poles=len(members),
                    order=p.order,
                )
            )
        return sorted(modes, key=lambda m: m.f_Hz)

    def _uncertainty(self, r_blocks: np.ndarray, n_ch: int, delays: np.ndarray) -> None:
        per_mode: list[list[tuple[float, float]]] = [[] for _ in self.modes_]
        top = max((m.order for m in self.modes_), default=0)
        for b in range(len(r_blocks) if top else 0):
            u, s = leading_svd(toeplitz(r_blocks[b], self.i), top)
            cache: dict[int, Poles] = {}
            for m, mode in enumerate(self.modes_):
                if mode.order not in cache:
                    cache[mode.order] = self._correct(
                        poles_from_svd(u, s, n_ch, mode.order, self.fs_), delays
                    )
                p = cache[mode.order]
                if not len(p.lam):
                    continue
                score = [
                    abs(p.f_Hz[k] - mode.f_Hz) / mode.f_Hz
                    + (1 - mac(p.shapes[:, k], mode.shape_complex))
                    for k in range(len(p.lam))
                ]
                k = int(np.argmin(score))
                if score[k] < 0.1:
                    per_mode[m].append((p.f_Hz[k], p.zeta[k]))
        for mode, est in zip(self.modes_, per_mode, strict=True):
            if len(est) >= 3:
                a = np.array(est)
                # a short block now and then lands far off: a robust (MAD) scale of the blocks
                scale = 1.4826 * np.median(np.abs(a - np.median(a, axis=0)), axis=0)
                mode.f_std_Hz = float(scale[0] / np.sqrt(len(a)))
                mode.zeta_std = float(scale[1] / np.sqrt(len(a)))


def classify(modes: list[IdentifiedMode], y_m: np.ndarray) -> list[IdentifiedMode]:
    """Bending (rows in phase) or torsion (rows in opposition) from the sensors' transverse
    positions; ``kind_order`` counts modes of a kind by frequency (1 = first bending)."""
    y_m = np.asarray(y_m, float)
    left, right = y_m < 0, y_m > 0
    counts: dict[str, int] = {}
    for m in modes:
        a, b = m.shape[left], m.shape[right]
        if not (left.any() and right.any()) or len(a) != len(b):
            m.kind = "other"
        else:
            energy = np.abs(a).sum() + np.abs(b).sum()
            same, opposite = np.abs(a - b).sum() / energy, np.abs(a + b).sum() / energy
            m.kind = "bending" if same < 0.25 else "torsion" if opposite < 0.25 else "other"
        counts[m.kind] = counts.get(m.kind, 0) + 1
        m.kind_order = counts[m.kind]
    return modes

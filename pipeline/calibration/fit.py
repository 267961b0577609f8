"""Calibration of a model version against passage records.

The fit minimises the generalized-least-squares misfit: the residual whitened by the record's
own noise model (:mod:`pipeline.signal.noise`: an AR(p) fitted to the quiet record by Burg,
its order by AIC; order 0, a plain scaling, on white noise).  The paper's Eq. 25 error and
Eq. 19 cosine are reported, on the unwhitened record.  The search is global: differential
evolution over the declared bounds (scipy, seeded, so a run is reproducible) on the truncated
solver (``Model.with_truncation(FAST)``; on the decimated record, in the white metric: it only
picks the basin), then bounded least squares, last on the exact solver.  Standard deviations
come from the whitened Jacobian: once the fit explains the record to the noise, the noise is
re-estimated from its residual over the whole record (white plus slow relaxation components,
Whittle's likelihood), which sees a wander the quiet second cannot, and the deviations are the
covariance that noise gives the estimator as fitted (a sandwich); else ``s^2 (J_w^T J_w)^-1``.
Or from a moving-block bootstrap of the residual.  Every fitted parameter gets an
identifiability verdict (:mod:`pipeline.calibration.identifiability`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.optimize

from pipeline.calibration.identifiability import Verdict, identifiability
from pipeline.calibration.objectives import cosine_eq19, error_eq25, noise_floor
from pipeline.calibration.space import ParameterSpace
from pipeline.physics.assembly import natural_frequencies
from pipeline.physics.effects import Effect
from pipeline.physics.model import FAST, Model
from pipeline.physics.trains import APPROACH_M
from pipeline.signal.free_vibration import free_vibration
from pipeline.signal.noise import NoiseModel, SpectralNoise, noise_model
from pipeline.signal.passage import PassageRecord

METHODS = ("global", "local")
#: Sample rate (Hz) of the record the global search sees.
SEARCH_FS_HZ = 200.0
UNCERTAINTY = ("curvature", "bootstrap")
#: The noise is re-estimated from the fit's residual over the whole record (for the standard
#: deviations) only when the fit's Eq. 25 error is within this multiple of the noise floor: the
#: residual is then the noise plus a misfit no larger than it, the null hypothesis's estimate;
#: far from the noise it is mostly the missing effect, which a noise model would take for a
#: wander.  The same 1.5 as the diagnosis's ``COMPLETE_RATIO``.
RESIDUAL_NOISE_RATIO = 1.5


@dataclass
class Calibration:
    """A calibrated model: values and standard deviations by key, and the error measures."""

    values: dict[str, float]
    std: dict[str, float]
    fitted: list[str]
    error: float
    correlation: float
    noise_floor: float
    simulated_m: np.ndarray
    n_eff: float
    nfev: int
    method: str = "global"
    seed: int = 0
    uncertainty: str = "curvature"
    verdicts: dict[str, Verdict] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    discretization_shift: dict[str, float] = field(default_factory=dict)

    def params_json(self) -> dict[str, dict[str, object]]:
        """``{"effect.param": {value, std, identifiable, verdict}}`` (docs/tutorial.md);
        parameters that were not fitted carry ``std`` NaN and no verdict."""
        out: dict[str, dict[str, object]] = {}
        for k, v in self.values.items():
            verdict = self.verdicts.get(k)
            out[k] = {
                "value": v,
                "std": self.std.get(k, float("nan")),
                "fitted": k in self.fitted,
                "identifiable": verdict.identifiable if verdict else None,
                "verdict": verdict.verdict if verdict else None,
                "reason": verdict.reason if verdict else None,
            }
        return out


class ResponseNotFinite(ArithmeticError):
    """The model's response is NaN or inf at some parameter values; the message names the
    model's effects (an ``ArithmeticError``, not a ``ValueError``, so that scipy's optimisers
    pass it on instead of wrapping it)."""


def raise_not_finite(model: Model, values: Mapping[str, float]) -> None:
    """Raise :class:`ResponseNotFinite` naming the model's user effects (all its effects when
    it has none)."""
    user = [cls.name for cls in model.effects if not cls.builtin]
    names = user or [cls.name for cls in model.effects] or ["the base model"]
    at = ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
    raise ResponseNotFinite(
        f"the model's response is not finite (NaN or inf) at {at}: effect(s) {names} "
        f"{'(user code) ' if user else ''}return(s) a non-finite value; calibration stopped"
    )


class _Residual:
    """Whitened residual of one or several records (picklable for worker processes): each
    record's ``sim - w`` through its noise model's whitening over its innovation sigma (the
    generalized least-squares residual), or over ``noise_std_m`` where the model is ``None``
    (white noise: the decimated record of the global search)."""

    def __init__(
        self,
        models: Sequence[Model],
        records: Sequence[PassageRecord],
        space: ParameterSpace,
        assign: Callable[[np.ndarray], list[dict[str, float]]],
        noise: Sequence[NoiseModel | None] | None = None,
    ) -> None:
        self.models = list(models)
        self.records = list(records)
        self.space = space
        self.assign = assign
        self.noise = list(noise) if noise is not None else [None] * len(self.records)

    def with_noise(self, noise: Sequence[NoiseModel | None]) -> _Residual:
        """The same residual in another metric."""
        return _Residual(self.models, self.records, self.space, self.assign, noise)

    def weigh(self, record: PassageRecord, noise: NoiseModel | None, d: np.ndarray):
        """One record's misfit ``sim - w`` in the metric (whitened, in noise units)."""
        if noise is None:
            return d[np.isfinite(record.w_m)] / record.noise_std_m
        return noise.whiten(d) / noise.sigma_m

    def simulate(self, x_unit: np.ndarray) -> list[np.ndarray]:
        values = self.assign(self.space.from_unit(x_unit))
        out = []
        for m, r, v in zip(self.models, self.records, values, strict=True):
            sim = m.simulate(r.t_s, v)[0]
            if not np.isfinite(sim).all():
                raise_not_finite(m, v)
            out.append(sim)
        return out

    def __call__(self, x_unit: np.ndarray) -> np.ndarray:
        sims = self.simulate(x_unit)
        self._last = (np.array(x_unit, dtype=float), sims)
        parts = []
        for sim, r, w in zip(sims, self.records, self.noise, strict=True):
            parts.append(self.weigh(r, w, sim - r.w_m))
        return np.concatenate(parts)

    def jacobian(self, x_unit: np.ndarray) -> np.ndarray:
        """The residual's forward-difference Jacobian in the unit cube (steps of
        :data:`DIFF_STEP`, into the cube at its faces), one record only; the columns of the
        record's baseline and of the train's entry need no simulation (:func:`_free_column`)."""
        (record,), (noise,) = self.records, self.noise
        x = np.asarray(x_unit, dtype=float)
        last = getattr(self, "_last", None)
        sim = last[1][0] if last is not None and np.array_equal(last[0], x) else None
        if sim is None:
            sim = self.simulate(x)[0]
        r0 = self.weigh(record, noise, sim - record.w_m)
        jac = np.empty((r0.size, x.size))
        width = self.space.width
        shifts = _shifts_with_entry(self.models[0])
        for j, key in enumerate(self.space.keys):
            free = _free_column(key, sim, record) if shifts else None
            if free is not None:
                jac[:, j] = self.weigh(record, noise, free) * width[j]
                continue
            h = DIFF_STEP if x[j] + DIFF_STEP <= 1.0 else -DIFF_STEP
            xj = x.copy()
            xj[j] += h
            jac[:, j] = (self.weigh(record, noise, self.simulate(xj)[0] - record.w_m) - r0) / h
        return jac

    def cost(self, x_unit: np.ndarray) -> float:
        r = self(x_unit)
        return float(r @ r)


def _n_eff(r: np.ndarray) -> float:
    n = r.size
    rho = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if n > 2 else 0.0
    return n * (1 - rho) / (1 + rho) if rho > 0 else float(n)


#: Forward-difference step of the residual's Jacobian in the unit cube.
DIFF_STEP = 1e-4


def _shifts_with_entry(model: Model) -> bool:
    """Whether the model's record is its response plus the baseline, shifted with the entry
    time: every effect's output hook is the default or additive
    (:attr:`pipeline.physics.effects.base.Effect.additive_output`)."""
    return all(cls.output is Effect.output or cls.additive_output for cls in model.effects)


def _free_column(key: str, sim: np.ndarray, record: PassageRecord) -> np.ndarray | None:
    """The response's derivative (SI) with respect to the record's baseline (one everywhere)
    or to the train's entry time (the response is a function of ``t - t_entry``, so its
    derivative is ``-dy/dt``, here by second-order central differences of the simulated record:
    relative error ``(2 pi f dt)^2 / 6``, 4e-4 for the first mode at 1 kHz); None for any other
    parameter."""
    if key == "base.offset_m":
        col = np.ones_like(sim)
    elif key == "base.t_entry_s":
        col = -np.gradient(sim, record.t_s)
    else:
        return None
    return np.where(np.isfinite(record.w_m), col, np.nan)  # weighed as the misfit is


def _least_squares(fun: _Residual, x0: np.ndarray, max_nfev: int | None = None):
    single = len(fun.records) == 1
    return scipy.optimize.least_squares(
        fun,
        np.clip(x0, 0.0, 1.0),
        jac=fun.jacobian if single else "2-point",
        bounds=(0.0, 1.0),
        x_scale="jac",
        diff_step=DIFF_STEP,
        xtol=1e-10,
        ftol=1e-10,
        max_nfev=max_nfev,
    )


def _curvature(
    res,
    space: ParameterSpace,
    ratio: float = 1.0,
    metric: NoiseModel | None = None,
    noise: SpectralNoise | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Marginal and conditional standard deviations of a fit on the whitened residual.

    ``res`` is a least-squares result on the whitened residual (:class:`_Residual`), so its
    ``J`` is the whitened Jacobian.  Without ``noise``: the generalized least-squares
    covariance ``s^2 (J^T J)^-1`` times ``ratio`` (1; it was ``N / N_eff`` for the lag-one
    correlation of a white-weighted residual), ``s^2`` the whitened residual's variance (1 when
    the fit's noise model holds; above 1 it inflates the deviations by what the model misses).
    With ``noise``, the covariance the residual's noise model ``Sigma`` gives the estimator
    that minimised the misfit in ``metric``'s metric ``V`` (the sandwich
    ``(J^T V^-1 J)^-1 J^T V^-1 Sigma V^-1 J (J^T V^-1 J)^-1``): exact for the fit as made, and
    it carries a wander that the quiet second's model is too short to see.  Computed in the
    unit cube (where the columns are of comparable size) and scaled back to SI; the conditional
    one is the spread with the others held fixed.
    """
    jac, r = res.jac, res.fun
    info = jac.T @ jac
    if noise is not None and metric is not None:
        a = metric.adjoint(jac) / metric.sigma_m  # V^-1 J (unit cube, m^-1)
        meat = a.T @ noise.covariance_times(a)
        s2 = 1.0
    else:
        meat = None
        s2 = float(r @ r) / max(r.size - space.dim, 1) * ratio
    diag = np.diag(info)
    with np.errstate(divide="ignore", invalid="ignore"):
        if meat is None:
            conditional = np.sqrt(s2 / diag) * space.width
        else:
            conditional = np.sqrt(np.diag(meat)) / diag * space.width
    # a parameter the record does not move (on a bound where its column vanishes) is not
    # determined, and leaves the others' covariance as it is
    seen = diag > 1e-12 * max(float(np.max(diag, initial=0.0)), 1e-300)
    marginal = np.full(space.dim, np.inf)
    try:
        inv = np.linalg.inv(info[np.ix_(seen, seen)])
    except np.linalg.LinAlgError:
        return marginal, conditional
    cov = inv * s2 if meat is None else inv @ meat[np.ix_(seen, seen)] @ inv
    marginal[seen] = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return marginal * space.width, conditional


def _bootstrap_std(
    fun: _Residual, x_best: np.ndarray, n_boot: int, seed: int, block: int
) -> np.ndarray:
    """Standard deviations over refits to the best simulation plus moving blocks of the
    residual (Kunsch 1989), which keeps its correlation."""
    rng = np.random.default_rng(seed)
    sims = fun.simulate(x_best)
    records = fun.records
    resid = [
        np.where(np.isfinite(r.w_m), r.w_m - s, 0.0) for r, s in zip(records, sims, strict=True)
    ]
    out = []
    for _ in range(n_boot):
        fake = []
        for r, s, e in zip(records, sims, resid, strict=True):
            n = e.size
            starts = rng.integers(0, max(n - block, 1), size=-(-n // block))
            idx = (starts[:, None] + np.arange(block)[None, :]).ravel()[:n]
            fake.append(r.with_w(np.where(np.isfinite(r.w_m), s + e[idx], np.nan)))
        refit = _Residual(fun.models, fake, fun.space, fun.assign, fun.noise)
        res = _least_squares(refit, x_best, max_nfev=30)
        out.append(fun.space.from_unit(res.x))
    return np.std(np.array(out), axis=0, ddof=1)


def _decimated(record: PassageRecord, fs_max_hz: float = SEARCH_FS_HZ) -> PassageRecord:
    """Every k-th sample, for the global search only (the solver is exact at any rate)."""
    k = max(1, int(record.fs_hz // fs_max_hz))
    return replace(record, t_s=record.t_s[::k], w_m=record.w_m[::k], fs_hz=record.fs_hz / k)


def _richardson_shift(fun: _Residual, res, h_m: float) -> np.ndarray:
    """Parameter shift (SI) from the grid's optimum to the converged model's.

    The grid's response converges at second order (docs/physics.md), so the converged one is
    ``y_0 ~ y_h + (4/3) (y_{h/2} - y_h)`` (Richardson); one Gauss-Newton step from the optimum
    (where ``J^T r = 0``) to fit ``y_0`` instead of ``y_h`` moves the parameters by
    ``-(J^T J)^-1 J^T e`` with ``e = y_0 - y_h`` in noise units.
    """
    half = _Residual(
        [m.with_dx(h_m / 2) for m in fun.models], fun.records, fun.space, fun.assign, fun.noise
    )
    e = (4.0 / 3.0) * (half(res.x) - res.fun)
    step, *_ = np.linalg.lstsq(res.jac, -e, rcond=None)
    return step * fun.space.width


#: Gauss-Newton steps on the Richardson-extrapolated misfit after the first shift, their
#: finite-difference step (unit cube) and the step fractions tried along each.
RICHARDSON_STEPS = 2
RICHARDSON_FD = 1e-4
RICHARDSON_FRACTIONS = (1.0, 0.5, 0.25, 0.125)


def _richardson_polish(
    exact: _Residual, fine: _Residual, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The values (SI) and the extrapolated response ``(4 y_{h/2} - y_h) / 3`` after up to
    :data:`RICHARDSON_STEPS` Gauss-Newton steps on the extrapolated misfit itself (its own
    forward-difference Jacobian, each step shortened until it lowers the misfit, else none).

    The first shift (:func:`_richardson_shift`) is one step from the grid's optimum with the
    grid's Jacobian.  Where the extrapolation is not exactly second order (the time-stepping
    path also carries Newmark's error in time) that step stops short of the extrapolated
    misfit's minimum, and a calibration with a parameter held could report a smaller error than
    the free one: on the reference record ``train_mass``, 0.55 % smaller with EI held.  Used for
    time-stepping models only: on the exact solver's path (second order in h) the polish left
    the error of ``damping_2`` unchanged to seven digits.
    """
    record = exact.records[0]

    def extrapolated(x_unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sim = (4.0 * fine.simulate(x_unit)[0] - exact.simulate(x_unit)[0]) / 3.0
        return sim, exact.weigh(record, exact.noise[0], sim - record.w_m)

    x = np.clip(x, 0.0, 1.0)
    sim, r = extrapolated(x)
    for _ in range(RICHARDSON_STEPS):
        jac = np.empty((r.size, x.size))
        for j in range(x.size):
            h = RICHARDSON_FD if x[j] + RICHARDSON_FD <= 1.0 else -RICHARDSON_FD
            xj = x.copy()
            xj[j] += h
            jac[:, j] = (extrapolated(xj)[1] - r) / h
        step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
        for a in RICHARDSON_FRACTIONS:
            x_new = np.clip(x + a * step, 0.0, 1.0)
            sim_new, r_new = extrapolated(x_new)
            if r_new @ r_new < r @ r:
                break
        else:
            break
        x, sim, r = x_new, sim_new, r_new
    return exact.space.from_unit(x), sim


def _search(
    fun_coarse: _Residual,
    fun_fast: _Residual,
    fun_exact: _Residual | None,
    x0: np.ndarray,
    method: str,
    seed: int,
    de_options: Mapping[str, object] | None,
    polish_start: bool = False,
    extra_starts: Sequence[np.ndarray] = (),
):
    nfev = 0
    if method == "global":
        opts = {"popsize": 6, "maxiter": 40, "tol": 1e-2, "mutation": (0.5, 1.0)}
        opts.update(de_options or {})
        de = scipy.optimize.differential_evolution(
            fun_coarse.cost,
            [(0.0, 1.0)] * len(x0),
            x0=np.clip(x0, 0.0, 1.0),
            seed=seed,
            polish=False,
            init="sobol",
            **opts,
        )
        nfev += de.nfev
        starts = [de.x]
        if polish_start:
            starts.append(np.clip(x0, 0.0, 1.0))
    else:
        starts = [x0]
    # the start (a parent's optimum) is polished too: the search's best on the decimated record
    # can lie in another basin, and a calibration should never end worse than where it began;
    # so is each extra start (the EI of the record's own free vibration)
    starts += [np.clip(x, 0.0, 1.0) for x in extra_starts]
    unique = [x for i, x in enumerate(starts) if not any(np.allclose(x, y) for y in starts[:i])]
    fits = [_least_squares(fun_fast, x) for x in unique]
    nfev += sum(f.nfev for f in fits)
    res = min(fits, key=lambda f: f.cost)
    if fun_exact is not None:
        res = _least_squares(fun_exact, res.x, max_nfev=50)
        nfev += res.nfev
    return res, nfev


def _residual_noise(fun: _Residual, res, record: PassageRecord) -> SpectralNoise | None:
    """The noise re-estimated from the fit's residual over the whole record
    (:class:`pipeline.signal.noise.SpectralNoise`) when the fit is within
    :data:`RESIDUAL_NOISE_RATIO` of the noise floor, else ``None``."""
    sim = fun.simulate(res.x)[0]
    floor = noise_floor(record.w_m, record.noise_std_m)
    if error_eq25(record.w_m, sim) > RESIDUAL_NOISE_RATIO * floor:
        return None
    return SpectralNoise.fit(record.w_m - sim, record.fs_hz, source="residual")


def calibrate(
    model: Model,
    record: PassageRecord,
    *,
    fit: Sequence[str] | None = None,
    method: str = "global",
    seed: int = 0,
    uncertainty: str = "curvature",
    n_bootstrap: int = 40,
    t_entry_window_s: float = 1.0,
    identify: bool = True,
    sobol_n: int = 32,
    de_options: Mapping[str, object] | None = None,
    richardson: bool = True,
    start_values: Mapping[str, float] | None = None,
    exact_polish: bool = True,
    noise: NoiseModel | None = None,
) -> Calibration:
    """Fit a model's free parameters to a passage record.

    Parameters
    ----------
    model : Model
        The model version; its ``fit = true`` parameters are fitted unless ``fit`` names them.
    record : PassageRecord
        The measured bending deflection.
    fit : sequence of str, optional
        Keys to fit (``"effect.param"``, ``"base.NAME"``).
    method : {"global", "local"}
        Differential evolution then least squares, or least squares from the declared values
        and the detected entry.
    seed : int
        Seed of the differential evolution and the bootstrap.
    uncertainty : {"curvature", "bootstrap"}
        How the standard deviations are estimated.
    n_bootstrap : int
        Bootstrap refits.
    t_entry_window_s : float
        ``base.t_entry_s`` is searched within this distance of the detected entry (s).
    identify : bool
        Give every fitted parameter an identifiability verdict (a local Sobol study of
        ``sobol_n (2 D + 2)`` runs).
    de_options : mapping, optional
        Overrides of the differential evolution settings.
    richardson : bool
        Remove the grid's leading discretization error from the values (see
        :func:`_richardson_shift`); the simulated record and the error measures are then the
        Richardson extrapolation ``(4 y_{h/2} - y_h) / 3`` at those values.
    start_values : mapping, optional
        Starting values (e.g. a parent version's calibration); keys the model lacks are ignored.
    exact_polish : bool
        End the search on the untruncated solver (else the truncated one, whose error is a
        hundredth of the laser noise: enough for a diagnosis refit).
    noise : ARNoise or SpectralNoise, optional
        The metric of the fit (whitening and innovation sigma): by default the quiet record's
        AR(p) (:func:`pipeline.signal.noise.noise_model`).  A diagnosis that judges refits by
        the likelihood ratio in its own whitening can fit parent and refits in that metric.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if uncertainty not in UNCERTAINTY:
        raise ValueError(f"uncertainty must be one of {UNCERTAINTY}, got {uncertainty!r}")
    start, space = _start_and_space(model, record, fit, t_entry_window_s)
    start.update({k: float(v) for k, v in (start_values or {}).items() if k in start})
    notes = list(model.notes)
    varying = any(cls.time_varying for cls in model.effects)
    if varying:
        # one run of the time-stepping path costs a second: no global search, and the
        # truncated solver is the same path, so no second polish either
        if method == "global":
            notes.append(
                "time-varying model: local search from the start values (a global search "
                "would take a thousand time-stepping runs)"
            )
        method, exact_polish = "local", False

    def assign(x: np.ndarray) -> list[dict[str, float]]:
        return [{**start, **space.as_dict(x)}]

    quiet = noise if noise is not None else noise_model(record.w_m[record.quiet])
    fast = _Residual([model.with_truncation(FAST)], [record], space, assign, [quiet])
    coarse = _Residual([model.with_truncation(FAST)], [_decimated(record)], space, assign)
    exact = _Residual([model], [record], space, assign, [quiet])
    x0 = space.to_unit([start[k] for k in space.keys])
    anchored = anchored_start(model, record, start, space)
    res, nfev = _search(
        coarse,
        fast,
        exact if exact_polish else None,
        x0,
        method,
        seed,
        de_options,
        polish_start=bool(start_values),
        extra_starts=[space.to_unit([anchored[k] for k in space.keys])] if anchored else [],
    )
    last = exact if exact_polish else fast
    # the residual's noise model for the standard deviations (a time-stepping run costs a
    # second: there the quiet record's)
    seen = None if varying else _residual_noise(last, res, record)
    notes.append(f"noise model of the fit: {quiet.describe()}")
    if seen is not None:
        notes.append(f"noise model of the standard deviations: {seen.describe()}")
    shift = _richardson_shift(exact, res, model.grid.h) if richardson else np.zeros(space.dim)
    best = np.clip(space.from_unit(res.x) + shift, space.lower, space.upper)
    ok = np.isfinite(record.w_m)
    if richardson:
        fine = _Residual([model.with_dx(model.grid.h / 2)], [record], space, assign)
        if varying:
            best, sim = _richardson_polish(exact, fine, space.to_unit(best))
            shift = best - space.from_unit(res.x)
        else:  # second order in h: the one step is enough (docs/calibration.md)
            x_best = space.to_unit(best)
            sim = (4.0 * fine.simulate(x_best)[0] - exact.simulate(x_best)[0]) / 3.0
    else:
        sim = exact.simulate(res.x)[0]
    values = {**start, **space.as_dict(best)}
    n_eff = _n_eff((sim - record.w_m)[ok])
    std, conditional = _curvature(res, space, metric=quiet, noise=seen)
    if uncertainty == "bootstrap":
        block = max(10, round(5 * ok.sum() / n_eff))  # several correlation lengths
        std = _bootstrap_std(fast, res.x, n_bootstrap, seed, block)
    std_d = space.as_dict(std)
    verdicts = {}
    if identify:
        verdicts = identifiability(
            model.with_truncation(FAST),
            _decimated(record) if varying else record,  # a time-stepping run costs a second
            space,
            {**start, **space.as_dict(space.from_unit(res.x))},  # the grid's own optimum
            std_d,
            space.as_dict(conditional),
            n=min(sobol_n, 8) if varying else sobol_n,
            seed=seed,
        )
    return Calibration(
        values=values,
        std=std_d,
        fitted=list(space.keys),
        error=error_eq25(record.w_m, sim),
        correlation=cosine_eq19(record.w_m, sim),
        noise_floor=noise_floor(record.w_m, record.noise_std_m),
        simulated_m=sim,
        n_eff=n_eff,
        nfev=nfev,
        method=method,
        seed=seed,
        uncertainty=uncertainty,
        verdicts=verdicts,
        notes=notes,
        discretization_shift=space.as_dict(shift),
    )


def evaluate(
    model: Model,
    record: PassageRecord,
    values: Mapping[str, float],
    fitted: Sequence[str],
    std: Mapping[str, float] | None = None,
) -> Calibration:
    """A stored calibration brought back: the Richardson-extrapolated record at ``values``
    (as :func:`calibrate` reports it) and its error measures, without searching."""
    v = model.values({k: x for k, x in values.items() if k in model.values()})
    sim = model.simulate(record.t_s, v)[0]
    sim = (4.0 * model.with_dx(model.grid.h / 2).simulate(record.t_s, v)[0] - sim) / 3.0
    ok = np.isfinite(record.w_m)
    return Calibration(
        values=v,
        std=dict(std or {}),
        fitted=list(fitted),
        error=error_eq25(record.w_m, sim),
        correlation=cosine_eq19(record.w_m, sim),
        noise_floor=noise_floor(record.w_m, record.noise_std_m),
        simulated_m=sim,
        n_eff=_n_eff((sim - record.w_m)[ok]),
        nfev=2,
        notes=list(model.notes),
    )


#: The extra start is left out when the start's first mode is within this many of the tail's
#: frequency standard deviations of it: a search from there is the same search (the basins of
#: the ringing's phase are ``1 / T`` apart in frequency, T the tail's length, many sigmas).
ANCHOR_SIGMAS = 3.0


def anchored_start(
    model: Model, record: PassageRecord, start: Mapping[str, float], space: ParameterSpace
) -> dict[str, float] | None:
    """``start`` with EI moved to match the first-mode frequency of the record's own free
    vibration (:mod:`pipeline.signal.free_vibration`), when EI is searched and the record has
    a ringing tail that the start does not already match (:data:`ANCHOR_SIGMAS`); else
    ``None``.

    The tail starts once the last axle has left the span at up to 10 % below the model's speed.
    """
    key = "base.EI_Nm2"
    if key not in space.keys:
        return None
    lc = model.load_case(dict(start))
    span = model.case.span_m
    t_from = start["base.t_entry_s"] + (lc.forces.length_m + span + APPROACH_M) / (
        0.9 * lc.speed_m_s
    )
    f_model = float(natural_frequencies(model.system(dict(start)), 1)[0])
    tail = free_vibration(record, t_from + 0.1, f_model)
    if tail is None or abs(tail.f_Hz - f_model) <= ANCHOR_SIGMAS * tail.f_std_Hz:
        return None  # no tail, or the start already rings at its frequency: the same basin
    anchored = dict(start)
    j = space.keys.index(key)
    ei = start[key] * (tail.f_Hz / f_model) ** 2
    anchored[key] = float(np.clip(ei, space.lower[j], space.upper[j]))
    return anchored


def _start_and_space(
    model: Model, record: PassageRecord, fit: Sequence[str] | None, window_s: float
) -> tuple[dict[str, float], ParameterSpace]:
    guess = record.entry_guess_s()
    start = model.values()
    # the first force reaches midspan's influence within a few tenths of a second of entry
    start["base.t_entry_s"] = guess - 0.15
    keys = list(fit) if fit is not None else None
    probe = ParameterSpace.from_model(model, keys, None) if keys is None else None
    searched = list(probe.keys) if probe is not None else keys
    bounds = {}
    if "base.t_entry_s" in (searched or []):
        bounds["base.t_entry_s"] = (guess - window_s, guess + window_s)
    return start, ParameterSpace.from_model(model, searched, bounds)


@dataclass
class JointCalibration:
    """Several passages calibrated together: shared structural parameters, the rest per
    passage.  ``passages[i]`` is each passage's :class:`Calibration` at the joint optimum."""

    shared: list[str]
    values: dict[str, float]
    std: dict[str, float]
    passages: list[Calibration]
    nfev: int


def calibrate_joint(
    models: Sequence[Model],
    records: Sequence[PassageRecord],
    *,
    shared: Sequence[str] | None = None,
    method: str = "global",
    seed: int = 0,
    t_entry_window_s: float = 1.0,
) -> JointCalibration:
    """Calibrate passages over one bridge together.

    Each passage is first calibrated alone; then one least-squares fit over all records shares
    the structural parameters (``Model.shared_keys``, or ``shared``) and keeps a copy of every
    other fitted parameter (entry time, speed, loads, sensor) per passage.

    Parameters
    ----------
    models, records : sequence
        One model (same version, each passage's case) and record per passage.
    shared : sequence of str, optional
        Keys to share; by default the fitted structural ones.
    """
    if len(models) != len(records) or not models:
        raise ValueError("give one model per record, at least one")
    singles = [
        calibrate(m, r, method=method, seed=seed, t_entry_window_s=t_entry_window_s, identify=False)
        for m, r in zip(models, records, strict=True)
    ]
    fitted = singles[0].fitted
    shared = [k for k in (shared or models[0].shared_keys()) if k in fitted]
    own = [k for k in fitted if k not in shared]
    spaces = [
        _start_and_space(m, r, fitted, t_entry_window_s)
        for m, r in zip(models, records, strict=True)
    ]
    sp0 = spaces[0][1]
    keys = list(shared) + [f"{i}:{k}" for i in range(len(models)) for k in own]
    lo = [sp0.lower[sp0.keys.index(k)] for k in shared]
    hi = [sp0.upper[sp0.keys.index(k)] for k in shared]
    for _, sp in spaces:
        lo += [sp.lower[sp.keys.index(k)] for k in own]
        hi += [sp.upper[sp.keys.index(k)] for k in own]
    space = ParameterSpace(tuple(keys), np.array(lo), np.array(hi), ("",) * len(keys))

    def assign(x: np.ndarray) -> list[dict[str, float]]:
        d = space.as_dict(x)
        out = []
        for i, (start, _) in enumerate(spaces):
            v = {**start, **{k: d[k] for k in shared}}
            v.update({k: d[f"{i}:{k}"] for k in own})
            out.append(v)
        return out

    x_start = [np.mean([c.values[k] for c in singles]) for k in shared]
    x_start += [c.values[k] for c in singles for k in own]
    # each passage in its own quiet record's noise metric
    noises = [noise_model(r.w_m[r.quiet]) for r in records]
    exact = _Residual(models, records, space, assign, noises)
    fast = _Residual([m.with_truncation(FAST) for m in models], records, space, assign, noises)
    res = _least_squares(fast, space.to_unit(x_start))
    res = _least_squares(exact, res.x, max_nfev=50)
    sims = exact.simulate(res.x)
    std = space.as_dict(_curvature(res, space)[0])
    values = assign(space.from_unit(res.x))
    passages = []
    for i, (r, s, v) in enumerate(zip(records, sims, values, strict=True)):
        sd = {k: std[k] for k in shared} | {k: std[f"{i}:{k}"] for k in own}
        ok = np.isfinite(r.w_m)
        passages.append(
            Calibration(
                values=v,
                std=sd,
                fitted=list(fitted),
                error=error_eq25(r.w_m, s),
                correlation=cosine_eq19(r.w_m, s),
                noise_floor=noise_floor(r.w_m, r.noise_std_m),
                simulated_m=s,
                n_eff=_n_eff((s - r.w_m)[ok]),
                nfev=res.nfev,
                method=method,
                seed=seed,
            )
        )
    return JointCalibration(
        shared=shared,
        values=space.as_dict(space.from_unit(res.x)),
        std=std,
        passages=passages,
        nfev=res.nfev,
    )

"""Are the supports pinned?  What the identified bending modes say, and what they may mean.

The equivalent beam of :mod:`pipeline.updating.beam` is pinned-pinned: its mode n is
``sin(n pi x / L)`` and ``f2 / f1`` is 4 (3.998 on the simulator's grid).  Supports that are
not pinned leave three marks on the modes:

- elastic bearings (vertical springs) move the supports (a non-zero shape amplitude at the
  support sensors, most in mode 2, which tends to rocking) and lower every frequency, mode 2's
  most: ``f2 / f1 < 4`` (3.30 for the sample structure on 5e9 N/m per support);
- rotational restraint (partial fixity) keeps the supports still, raises every frequency,
  mode 1's most: ``f2 / f1 < 4`` too (2.76 when clamped), with shapes that stay close to the
  sines (MAC > 0.99);
- a mode numbered in place of a missed one has the shape of another order (MAC near 0).

Both support conditions lower ``f2 / f1``; only bearings move the supports.  The fits use the
simulator's own operator (:func:`pipeline.physics.assembly.assemble` with
``bearing_compliance_m_N`` or ``k_theta_Nm_rad``) in the nondimensional stiffness
``K = k L^3 / EI`` (bearings) or ``R = k_theta L / EI`` (restraint): the frequency ratio and the
shapes depend on it alone, and EI then follows from f1, so the suggested values are starting
values of the library's ``elastic_bearings`` and ``rotational_restraint`` effects as they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.optimize

from pipeline.ingest.records import Finding
from pipeline.physics.assembly import Beam, StructureSpec, assemble
from pipeline.physics.fd import Grid, d4_eigenvalues
from pipeline.physics.model import default_dx
from pipeline.updating.beam import MAC_MIN, beam_mac

SUPPORTS_MAC_MIN = 0.95
"""Least MAC between a mode left out by :data:`~pipeline.updating.beam.MAC_MIN` and the mode of
the same order of a beam on elastic bearings (best stiffness) for it to be called that beam's
mode with supports that are not pinned; below it the mode is not a bending mode of the beam of
its order (misnumbered, or another kind)."""

SUPPORT_AMPLITUDE_MIN = 0.03
"""Least shape amplitude at a support sensor, as a fraction of the shape's largest, taken as
support motion (pinned synthetic campaigns identify at most 0.01, see docs/oma.md)."""

RATIO_RTOL = 0.01
"""Least relative departure of ``f2 / f1`` from the pinned beam's (and three standard
deviations) taken as a sign that the supports are not pinned."""

SUPPORT_TOL = 0.02
"""Sensors within this fraction of the span from an end are support sensors."""

_LOG_K = (-1.0, 8.0)  # log10 K = k L^3 / EI searched (8: pinned to 1e-7 in f2 / f1)
_LOG_R = (-3.0, 6.0)  # log10 R = k_theta L / EI searched (6: clamped)


@dataclass(frozen=True)
class ModeCheck:
    """What one identified bending mode says about the supports.

    Attributes
    ----------
    order : int
        Its number n among the bending modes.
    f_Hz : float
        Its frequency (Hz).
    mac_pinned : float
        MAC of its shape with ``sin(n pi x / L)``.
    support_amplitude : float or None
        Largest ``|shape|`` at a support sensor over the shape's largest (None: no sensor at a
        support).
    verdict : str
        ``"pinned"`` (used for EI), ``"supports"`` (left out: the mode n of a beam whose
        supports are not pinned) or ``"not_beam_mode"`` (left out: not the beam's mode n).
    mac_elastic : float or None
        Best MAC with mode n of the beam on elastic bearings, for the modes left out.
    best_sine : tuple of (int, float)
        The order whose sine matches the shape best, and that MAC.
    """

    order: int
    f_Hz: float
    mac_pinned: float
    support_amplitude: float | None
    verdict: str
    mac_elastic: float | None = None
    best_sine: tuple[int, float] = (0, 0.0)

    def as_dict(self) -> dict:
        """JSON-ready form (``ballast update-beam --json``: ``mode_checks``)."""
        return {
            "order": self.order,
            "f_Hz": self.f_Hz,
            "mac_pinned": self.mac_pinned,
            "support_amplitude": self.support_amplitude,
            "verdict": self.verdict,
            "mac_elastic": self.mac_elastic,
            "best_sine_order": self.best_sine[0],
            "best_sine_mac": self.best_sine[1],
        }


@dataclass(frozen=True)
class SupportFit:
    """A beam with non-pinned supports fitted to the modes.

    Attributes
    ----------
    kind : str
        ``"elastic_bearings"`` or ``"rotational_restraint"``.
    source : str
        ``"f2/f1"`` (the frequency ratio) or ``"shapes"`` (the MAC of the identified shapes).
    stiffness : float
        ``K = k L^3 / EI`` (bearings) or ``R = k_theta L / EI`` (restraint), EI the beam's
        total (with the rigidly bonded rails).
    EI_Nm2 : float
        The bridge's EI of that beam (N m^2), from f1.
    value : float
        ``compliance_m_N`` (m/N per support) or ``k_theta_Nm_rad`` (N m/rad per support).
    """

    kind: str
    source: str
    stiffness: float
    EI_Nm2: float
    value: float

    @property
    def param(self) -> str:
        """The effect parameter ``value`` starts."""
        return "compliance_m_N" if self.kind == "elastic_bearings" else "k_theta_Nm_rad"

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "kind": self.kind,
            "source": self.source,
            "stiffness": self.stiffness,
            "EI_Nm2": self.EI_Nm2,
            self.param: self.value,
        }


@dataclass
class SupportAssessment:
    """The supports as the modes see them (:func:`assess_supports`).

    Attributes
    ----------
    checks : list of ModeCheck
        One per identified bending mode, in the given order.
    ratio, ratio_std : float or None
        ``f2 / f1`` of the modes 1 and 2 that are the beam's (None without both) and its
        standard deviation.
    ratio_pinned : float
        The pinned beam's on the grid.
    EI_pinned_Nm2 : dict
        Per mode order, the pinned beam's bridge EI from that mode alone (N m^2).
    verdict : str
        ``"pinned"``, ``"elastic_bearings"``, ``"rotational_restraint"``, ``"supports"``
        (either, no support sensor to tell) or ``"unexplained"`` (``f2 / f1`` above the
        pinned beam's).
    fits : list of SupportFit
        Beams with non-pinned supports fitted to the modes (empty when pinned).
    """

    checks: list[ModeCheck]
    ratio: float | None
    ratio_std: float | None
    ratio_pinned: float
    EI_pinned_Nm2: dict[int, float]
    verdict: str
    fits: list[SupportFit] = field(default_factory=list)

    @property
    def ratio_off(self) -> bool:
        """True when ``f2 / f1`` departs from the pinned beam's (:data:`RATIO_RTOL`, 3 sigma)."""
        if self.ratio is None:
            return False
        dev = abs(self.ratio - self.ratio_pinned)
        sig = 3 * self.ratio_std if self.ratio_std is not None else 0.0
        return dev > max(RATIO_RTOL * self.ratio_pinned, sig)

    def use(self) -> list[int]:
        """Indices (into :attr:`checks`) of the modes to fit the pinned beam's EI to.

        The modes whose shape is the pinned beam's; when ``f2 / f1`` says the frequencies are
        not those of one pinned beam, only the lowest of them (the base model then reproduces
        f1, which the passages' response follows).
        """
        ok = [i for i, c in enumerate(self.checks) if c.verdict == "pinned"]
        if ok and self.verdict != "pinned" and self.ratio_off:
            return [min(ok, key=lambda i: self.checks[i].order)]
        return ok

    def as_dict(self) -> dict:
        """JSON-ready form (``ballast update-beam --json``: ``supports``)."""
        return {
            "verdict": self.verdict,
            "f2_f1": self.ratio,
            "f2_f1_std": self.ratio_std,
            "f2_f1_pinned": self.ratio_pinned,
            "EI_pinned_by_mode_Nm2": {str(k): v for k, v in self.EI_pinned_Nm2.items()},
            "fits": [f.as_dict() for f in self.fits],
        }


@lru_cache(maxsize=4096)
def _unit_modes(
    n_intervals: int, span_m: float, kind: str, log_s: float, x_m: tuple[float, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues ``kappa`` (1/m^4, ``omega^2 = EI kappa / m``) and shapes at ``x_m`` of the
    first three modes of the unit beam (``EI = m = 1``) with nondimensional support stiffness
    ``10**log_s``."""
    s = 10.0**log_s
    spec = StructureSpec(Grid(span_m, n_intervals), Beam(1.0, 1.0))
    if kind == "elastic_bearings":
        spec = spec.with_(bearing_compliance_m_N=span_m**3 / s)
    else:
        spec = spec.with_(k_theta_Nm_rad=s / span_m)
    sys_ = assemble(spec)
    kappa, vec = scipy.linalg.eigh(sys_.K, sys_.M, subset_by_index=[0, 2])
    return kappa, (sys_.output_matrix(np.array(x_m)) @ vec).T


def _mac(a: np.ndarray, b: np.ndarray) -> float:
    return float((a @ b) ** 2 / ((a @ a) * (b @ b)))


def _family_ratio(grid: Grid, kind: str, log_s: float) -> float:
    kappa, _ = _unit_modes(grid.n_intervals, grid.span_m, kind, log_s, (grid.span_m / 2,))
    return float(np.sqrt(kappa[1] / kappa[0]))


def _ratio_fit(grid: Grid, kind: str, ratio: float) -> float | None:
    """``log10`` of the stiffness whose ``f2 / f1`` is ``ratio`` (None: out of the family's
    range)."""
    lo, hi = _LOG_K if kind == "elastic_bearings" else _LOG_R
    if kind == "rotational_restraint":  # the ratio falls as R grows
        lo, hi = hi, lo
    g = lambda t: _family_ratio(grid, kind, t) - ratio  # noqa: E731
    if g(lo) * g(hi) > 0:
        return None
    return float(scipy.optimize.brentq(g, min(lo, hi), max(lo, hi), xtol=1e-6))


def _shape_fit(
    grid: Grid, kind: str, shapes: Sequence[tuple[int, np.ndarray, np.ndarray]]
) -> tuple[float, list[float]]:
    """``log10`` of the stiffness whose modes match the shapes best (largest summed MAC) and
    each shape's MAC there; ``shapes``: ``(order, x_m, shape)``, order at most 3."""

    def macs(t: float) -> list[float]:
        out = []
        for n, x, s in shapes:
            _, ref = _unit_modes(grid.n_intervals, grid.span_m, kind, t, tuple(np.round(x, 9)))
            out.append(_mac(ref[n - 1], s))
        return out

    lo, hi = _LOG_K if kind == "elastic_bearings" else _LOG_R
    ts = np.linspace(lo, hi, 37)
    best = float(ts[int(np.argmax([sum(macs(t)) for t in ts]))])
    step = ts[1] - ts[0]
    res = scipy.optimize.minimize_scalar(
        lambda t: -sum(macs(t)),
        bounds=(max(lo, best - step), min(hi, best + step)),
        method="bounded",
        options={"xatol": 1e-4},
    )
    return float(res.x), macs(float(res.x))


def support_amplitude(shape: np.ndarray, x_m: np.ndarray, span_m: float) -> float | None:
    """Largest ``|shape|`` at the support sensors over the largest ``|shape|`` (None: no
    sensor within :data:`SUPPORT_TOL` of the span from an end)."""
    x, s = np.asarray(x_m, float), np.abs(np.asarray(shape, float))
    at = (x <= SUPPORT_TOL * span_m) | (x >= (1 - SUPPORT_TOL) * span_m)
    return float(s[at].max() / s.max()) if at.any() and s.max() > 0 else None


def _check(
    n: int, f: float, shape: np.ndarray, x: np.ndarray, span: float, grid: Grid
) -> ModeCheck:
    mac_n = beam_mac(shape, x, n, span)
    sines = {k: beam_mac(shape, x, k, span) for k in range(1, max(n, 2) + 3)}
    best = max(sines, key=lambda k: sines[k])
    amp = support_amplitude(shape, x, span)
    if mac_n >= MAC_MIN:
        return ModeCheck(n, f, mac_n, amp, "pinned", None, (best, sines[best]))
    mac_el = None
    if n <= 3:
        mac_el = _shape_fit(grid, "elastic_bearings", [(n, x, shape)])[1][0]
    verdict = "supports" if mac_el is not None and mac_el >= SUPPORTS_MAC_MIN else "not_beam_mode"
    return ModeCheck(n, f, mac_n, amp, verdict, mac_el, (best, sines[best]))


def _pinned_ei(n: int, f_Hz: float, m: float, grid: Grid) -> float:
    """The pinned beam's total EI (N m^2) whose mode n on the grid has ``f_Hz``."""
    kappa = d4_eigenvalues(grid.n_intervals, grid.h, np.array([n]))[0]
    return float(m * (2 * np.pi * f_Hz) ** 2 / kappa)


def _first_of(checks: list[ModeCheck], order: int) -> int | None:
    return next(
        (i for i, c in enumerate(checks) if c.order == order and c.verdict != "not_beam_mode"),
        None,
    )


def _verdict(a: SupportAssessment) -> str:
    amps = [c.support_amplitude for c in a.checks if c.verdict != "not_beam_mode"]
    moving = any(v is not None and v > SUPPORT_AMPLITUDE_MIN for v in amps)
    measured = any(v is not None for v in amps)
    low = a.ratio_off and a.ratio < a.ratio_pinned
    if moving or any(c.verdict == "supports" for c in a.checks):
        return "elastic_bearings"
    if low:
        return "rotational_restraint" if measured else "supports"
    return "unexplained" if a.ratio_off else "pinned"


def _fit(kind: str, source: str, log_s: float, f1: float, m: float, ei_rail: float, grid: Grid):
    kappa, _ = _unit_modes(grid.n_intervals, grid.span_m, kind, log_s, (grid.span_m / 2,))
    ei_total = m * (2 * np.pi * f1) ** 2 / kappa[0]
    s = 10.0**log_s
    L = grid.span_m
    value = L**3 / (s * ei_total) if kind == "elastic_bearings" else s * ei_total / L
    return SupportFit(kind, source, s, float(ei_total - ei_rail), float(value))


def _fits(a: SupportAssessment, shapes, f1: float, m: float, ei_rail: float, grid: Grid):
    kinds = {
        "elastic_bearings": ["elastic_bearings"],
        "rotational_restraint": ["rotational_restraint"],
        "supports": ["elastic_bearings", "rotational_restraint"],
    }.get(a.verdict, [])
    out = []
    for kind in kinds:
        if a.ratio is not None:
            t = _ratio_fit(grid, kind, a.ratio)
            if t is not None:
                out.append(_fit(kind, "f2/f1", t, f1, m, ei_rail, grid))
        if kind == "elastic_bearings" and shapes:
            t, _ = _shape_fit(grid, kind, shapes)
            out.append(_fit(kind, "shapes", t, f1, m, ei_rail, grid))
    return out


def assess_supports(
    orders: Sequence[int],
    f_Hz: Sequence[float],
    shapes: Sequence[np.ndarray],
    x_m: Sequence[np.ndarray],
    *,
    span_m: float,
    mass_kg_m: float,
    f_std_Hz: Sequence[float] | None = None,
    track: Beam | None = None,
    dx_m: float | None = None,
) -> SupportAssessment:
    """What the identified bending modes say about the supports.

    Parameters
    ----------
    orders : sequence of int
        The modes' numbers n among the bending modes.
    f_Hz : sequence of float
        Their frequencies (Hz).
    shapes, x_m : sequences of numpy.ndarray
        Each mode's real shape at its sensors and the sensors' positions along the span (m).
    span_m : float
        Span L (m).
    mass_kg_m : float
        The bridge's mass per length (kg/m); the rails', when given, are added.
    f_std_Hz : sequence of float, optional
        The frequencies' standard deviations (Hz), for the ratio's.
    track : Beam, optional
        Rails bonded rigidly, as in the base model.
    dx_m : float, optional
        Grid spacing (m); default that of the simulator.

    Returns
    -------
    SupportAssessment
        Per mode its check, ``f2 / f1`` against the pinned beam's, the pinned EI per mode, a
        verdict and, unless pinned, beams with elastic bearings or rotational restraint fitted.
    """
    grid = Grid.from_dx(span_m, default_dx(span_m) if dx_m is None else dx_m)
    m = mass_kg_m + (track.mass_kg_m if track else 0.0)
    ei_rail = track.EI_Nm2 if track else 0.0
    xs = [np.asarray(x, float) for x in x_m]
    ss = [np.asarray(s, float) for s in shapes]
    checks = [
        _check(int(n), float(f), s, x, span_m, grid)
        for n, f, s, x in zip(orders, f_Hz, ss, xs, strict=True)
    ]
    kappa_pinned = d4_eigenvalues(grid.n_intervals, grid.h, np.array([1, 2]))
    ei_by_mode = {
        c.order: _pinned_ei(c.order, c.f_Hz, m, grid) - ei_rail
        for c in reversed(checks)
        if c.verdict != "not_beam_mode"
    }
    i1, i2 = _first_of(checks, 1), _first_of(checks, 2)
    ratio = ratio_std = None
    if i1 is not None and i2 is not None:
        ratio = checks[i2].f_Hz / checks[i1].f_Hz
        if f_std_Hz is not None and np.all(np.isfinite([f_std_Hz[i1], f_std_Hz[i2]])):
            rel = np.hypot(f_std_Hz[i1] / checks[i1].f_Hz, f_std_Hz[i2] / checks[i2].f_Hz)
            ratio_std = float(ratio * rel)
    a = SupportAssessment(
        checks,
        ratio,
        ratio_std,
        float(np.sqrt(kappa_pinned[1] / kappa_pinned[0])),
        ei_by_mode,
        "pinned",
    )
    a.verdict = _verdict(a)
    if a.verdict != "pinned" and i1 is not None:
        fit_shapes = [
            (c.order, xs[i], ss[i])
            for i, c in enumerate(checks)
            if c.verdict != "not_beam_mode" and c.order <= 3
        ]
        a.fits = _fits(a, fit_shapes, checks[i1].f_Hz, m, ei_rail, grid)
    return a


def _excluded_finding(c: ModeCheck) -> Finding:
    head = (
        f"bending mode {c.order} ({c.f_Hz:.3f} Hz) has MAC {c.mac_pinned:.3g} with "
        f"sin({c.order} pi x / L), below {MAC_MIN}: left out of EI"
    )
    amp = "" if c.support_amplitude is None else f", support amplitude {c.support_amplitude:.2f}"
    if c.verdict == "supports":
        tail = (
            f"; its shape is bending mode {c.order} of a beam on elastic bearings "
            f"(MAC {c.mac_elastic:.3f}{amp}): the supports are not pinned (see the supports "
            "finding)"
        )
    else:
        el = "" if c.mac_elastic is None else f" (best MAC {c.mac_elastic:.3g})"
        tail = (
            f"; it is not bending mode {c.order} of a beam on elastic bearings either{el} and "
            f"is closest to sin({c.best_sine[0]} pi x / L) (MAC {c.best_sine[1]:.3g}): the "
            "ambient record may have missed a mode and numbered this one in its place, or it is "
            "another kind of mode (choose the modes with --modes; flows: modes)"
        )
    return Finding(
        stream=f"bending mode {c.order}",
        check="beam_mode_shape",
        value=c.mac_pinned,
        unit="MAC",
        severity="warning",
        message=head + tail,
    )


def _frequency_finding(a: SupportAssessment, c: ModeCheck, first: int) -> Finding:
    ei, ei1 = a.EI_pinned_Nm2[c.order], a.EI_pinned_Nm2[first]
    return Finding(
        stream=f"bending mode {c.order}",
        check="beam_mode_frequency",
        value=ei / ei1,
        unit="EI ratio",
        severity="warning",
        message=(
            f"bending mode {c.order} ({c.f_Hz:.3f} Hz) gives the pinned beam EI = {ei:.4g} N m^2, "
            f"{100 * ei / ei1:.0f} % of mode {first}'s {ei1:.4g}: not the same pinned beam, left "
            "out of EI (see the supports finding)"
        ),
    )


_MEANING = {
    "elastic_bearings": (
        "the supports move: elastic bearings (vertical support compliance; rotational restraint "
        "would keep them still, and both lower f2/f1). The EI used, {used}, is the pinned "
        "equivalent beam's: it takes the bearings' softness as the beam's (too low)"
    ),
    "rotational_restraint": (
        "the supports stay still and f2/f1 is below the pinned beam's: rotational restraint "
        "(partial fixity), which stiffens mode 1 most. The EI used, {used}, is the pinned "
        "equivalent beam's: it takes the restraint's stiffness as the beam's (too high)"
    ),
    "supports": (
        "f2/f1 below the pinned beam's: elastic bearings or rotational restraint; no sensor at a "
        "support to tell them apart (bearings move the supports, restraint does not); the EI used, "
        "{used}, is the pinned equivalent beam's"
    ),
    "unexplained": (
        "f2/f1 above the pinned beam's, which neither elastic bearings nor rotational restraint "
        "give (both lower it): check the mode numbering and the mass per length; the EI used, "
        "{used}, is the pinned equivalent beam's"
    ),
}


_CONFIRM = {
    "elastic_bearings": "a deeper quasi-static trough, the settlement at the supports",
    "rotational_restraint": "a shallower quasi-static trough, hogging near the supports",
}


def _observed(a: SupportAssessment) -> str:
    parts = []
    if a.ratio is not None:
        std = "" if a.ratio_std is None else f" +- {a.ratio_std:.3f}"
        parts.append(
            f"f2/f1 = {a.ratio:.3f}{std} against the pinned beam's {a.ratio_pinned:.3f} "
            "(4 for the continuous beam)"
        )
    used = [c for c in a.checks if c.verdict != "not_beam_mode"]
    amps = [f"{c.support_amplitude:.2f} (mode {c.order})" for c in used if c.support_amplitude]
    if amps:
        parts.append("support sensors move " + ", ".join(amps) + " of the largest amplitude")
    parts.append(
        "MAC with the pinned sines "
        + ", ".join(f"{c.mac_pinned:.3f} (mode {c.order})" for c in used)
    )
    parts.append(
        "pinned-beam EI "
        + ", ".join(f"{v:.4g} (mode {k})" for k, v in sorted(a.EI_pinned_Nm2.items()))
        + " N m^2"
    )
    return "; ".join(parts)


def _suggestion(a: SupportAssessment) -> str:
    out = []
    for f in a.fits:
        to = "f1 and f2/f1" if f.source == "f2/f1" else "f1 and the shapes"
        if f.kind == "elastic_bearings":
            out.append(
                f"a beam on elastic bearings fitted to {to} has EI = {f.EI_Nm2:.4g} N m^2 and "
                f"compliance {f.value:.3g} m/N per support (k = {1 / f.value:.3g} N/m)"
            )
        else:
            out.append(
                f"a beam with rotational restraint fitted to {to} has EI = {f.EI_Nm2:.4g} N m^2 "
                f"and k_theta = {f.value:.3g} N m/rad per support"
            )
    if not a.fits:
        return ""
    start = a.fits[0]
    confirm = _CONFIRM[start.kind]
    return (
        ". Fitted: " + "; ".join(out) + f"; a starting value for {start.kind}.{start.param} "
        f"= {start.value:.3g}, which the passages' diagnosis can confirm ({confirm})"
    )


def support_findings(a: SupportAssessment, EI_Nm2: float, modes_used: Sequence[int]) -> list:
    """The QA/updating findings of an assessment (none for pinned supports).

    Parameters
    ----------
    a : SupportAssessment
        From :func:`assess_supports`.
    EI_Nm2 : float
        The bridge EI the pinned beam was given (N m^2).
    modes_used : sequence of int
        The orders of the modes it was fitted to.

    Returns
    -------
    list of Finding
        One per mode left out (``beam_mode_shape`` or ``beam_mode_frequency``) and, unless the
        supports look pinned, one ``support_conditions`` finding on stream ``supports`` whose
        value is ``f2 / f1`` (NaN without both modes).
    """
    out = [_excluded_finding(c) for c in a.checks if c.verdict != "pinned"]
    kept = set(a.use())
    first = min(modes_used) if modes_used else 1
    out += [
        _frequency_finding(a, c, first)
        for i, c in enumerate(a.checks)
        if c.verdict == "pinned" and i not in kept and first in a.EI_pinned_Nm2
    ]
    if a.verdict == "pinned":
        return out
    used = f"EI = {EI_Nm2:.4g} N m^2 from mode(s) {list(modes_used)}"
    meaning = _MEANING[a.verdict].format(used=used)
    message = f"supports not pinned? {_observed(a)}: {meaning}{_suggestion(a)}"
    out.append(
        Finding(
            stream="supports",
            check="support_conditions",
            value=float("nan") if a.ratio is None else a.ratio,
            unit="f2/f1",
            severity="warning",
            message=message,
        )
    )
    return out

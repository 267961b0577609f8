"""The comparison's statistics on estimates with known errors (pure functions, fast)."""

from __future__ import annotations

import json

import numpy as np
import scipy.stats

from pipeline.monitoring.compare import ALPHA, compare_campaigns, z_critical
from pipeline.monitoring.estimates import (
    COMPLIANCE,
    EI,
    ZETA,
    CampaignEstimate,
    Value,
    pinned_ei_value,
)
from pipeline.monitoring.trend import fit_trend

SIG = {EI: 2e8, COMPLIANCE: 1e-12, ZETA: 8e-4, "f1_Hz": 0.006}


def estimate(cid, rng, *, EI_Nm2=1.3e11, comp=0.0, zeta=0.01, T=None, f1=8.6):
    """An estimate drawn around the truth with the stated standard deviations."""
    truth = {EI: EI_Nm2, COMPLIANCE: comp, ZETA: zeta, "f1_Hz": f1}
    values = {k: Value(v + SIG[k] * rng.standard_normal(), SIG[k]) for k, v in truth.items()}
    supports = "pinned" if comp == 0 else "elastic_bearings"
    return CampaignEstimate(cid, None, T, supports, values)


def test_the_threshold_is_bonferroni_over_the_named_parameters():
    assert np.isclose(z_critical(0.01, 3), scipy.stats.norm.isf(0.01 / 6))
    assert 2.93 < z_critical() < 2.94


def test_false_alarms_on_unchanged_pairs_hold_the_level():
    rng = np.random.default_rng(1)
    n = 4000
    alarms = sum(
        compare_campaigns([estimate("a", rng), estimate("b", rng)]).pairs[0].verdict != "none"
        for _ in range(n)
    )
    # Bonferroni is conservative (3 independent tests: 1 - (1 - alpha/3)^3 < alpha)
    assert alarms / n <= ALPHA + 3 * np.sqrt(ALPHA * (1 - ALPHA) / n)


def test_a_change_of_eight_sigma_is_named_and_nothing_else():
    rng = np.random.default_rng(2)
    a = estimate("a", rng)
    b = estimate("b", rng, zeta=0.01 + 8 * np.sqrt(2) * SIG[ZETA])
    pair = compare_campaigns([a, b]).pairs[0]
    assert pair.changed == [ZETA] and pair.verdict == "changed"


def test_a_stiffness_change_without_temperature_could_be_environmental():
    rng = np.random.default_rng(3)
    pair = compare_campaigns([estimate("a", rng), estimate("b", rng, EI_Nm2=1.2e11)]).pairs[0]
    assert pair.changed == [EI]
    assert pair.verdict == "changed_or_environmental" and pair.environmental_possible
    assert any("could be environmental" in n for n in pair.notes)


def test_the_trend_recovers_its_slope_beside_a_step():
    rng = np.random.default_rng(4)
    T = np.array([10.0, 14.0, 7.0, 12.0, 16.0, 30.0])
    level = np.where(np.arange(6) < 3, 1.3e11, 1.2e11)
    g = -0.003 * 1.3e11
    p = level + g * (T - 10) + SIG[EI] * rng.standard_normal(6)
    tr = fit_trend(T, p, np.full(6, SIG[EI]), ALPHA)
    assert tr.identified and tr.change_points == (3,)
    assert abs(tr.slope - g) < 4 * tr.slope_std


def test_a_temperature_swing_alone_is_not_a_change_once_the_trend_is_known():
    rng = np.random.default_rng(5)
    T = [10.0, 14.0, 7.0, 30.0]
    camps = [
        estimate(f"c{i}", rng, EI_Nm2=1.3e11 * (1 - 0.003 * (t - 10)), T=t, f1=8.6)
        for i, t in enumerate(T)
    ]
    mon = compare_campaigns(camps)
    assert mon.trends[EI].identified
    assert [p.verdict for p in mon.pairs] == ["none"] * len(mon.pairs)
    raw = compare_campaigns(camps, temperature=False)
    assert EI in raw.pairs[2].changed and raw.pairs[2].environmental_possible


def test_too_few_temperatures_say_so():
    tr = fit_trend([10.0, 20.0], [1.3e11, 1.26e11], [2e8, 2e8], ALPHA)
    assert not tr.identified and "3 are needed" in tr.note


def test_the_birge_ratio_widens_ei_only_when_the_modes_disagree():
    ok = pinned_ei_value(1.3e11, 1e8, [8.6, 34.4], [0.006, 0.02], [1e-4, -1e-4])
    assert ok.std == 1e8
    off = pinned_ei_value(1.3e11, 1e8, [8.6, 34.4], [0.006, 0.02], [6e-3, -6e-3])
    chi2 = (6e-3 * 8.6 / 0.012) ** 2 + (6e-3 * 34.4 / 0.04) ** 2
    assert np.isclose(off.std, 1e8 * np.sqrt(chi2))


def test_a_spurious_pole_numbered_in_a_modes_place_is_tracked_by_its_shape():
    from pipeline.monitoring.estimates import track_modes

    L = 19.85
    x = {f"A{i}": i * L / 6 for i in range(7)}

    def row(order, f, std, n):
        shape = {k: float(np.sin(n * np.pi * v / L)) for k, v in x.items()}
        return {"order": order, "f_Hz": f, "f_std_Hz": std, "shape": json.dumps(shape)}

    ident = [row(1, 8.6, 0.007, 1), row(2, 31.3, 0.08, 2), row(3, 34.37, 0.028, 2)]
    tracked, notes = track_modes(ident, x, L)
    assert [(m["order"], m["f_Hz"]) for m in tracked] == [(1, 8.6), (2, 34.37)]
    assert len(notes) == 1 and "34.370 Hz" in notes[0]
    same, none = track_modes(ident[:2], x, L)
    assert [m["f_Hz"] for m in same] == [8.6, 31.3] and not none

"""Settings chosen from the record (pipeline/oma/auto.py), the order grown from one SVD, the
paper's preset, and the finding when nothing is found."""

import numpy as np
import pytest

from pipeline.oma import auto
from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import (
    OMAError,
    block_correlations,
    leading_svd,
    poles_from_svd,
    preprocess,
    toeplitz,
)
from pipeline.synth.ambient import DECK_MODES as MODES
from stages.errors import StageInputError
from stages.modes import OmaSettings
from tests.oma.test_ssi import DELAYS, Y, synthetic


@pytest.fixture(scope="module")
def record():
    return synthetic(0)


def test_plan_follows_the_records_modes(record):
    """The deck's modes span 8.61-34.44 Hz at 200 Hz: decimation 2 (100 Hz >= 2.75 x 34.4)
    and i = 24 (lags to 48 samples, four periods of 8.6 Hz at 100 Hz)."""
    p = auto.plan(record, 200.0, n_blocks=None, band_Hz=(0.3, 40.0))
    first, last = MODES[0], MODES[-1]
    # a peak of a noisy spectrum lies within a fraction of its half-power width (2 zeta f)
    assert p.peaks_Hz[0] == pytest.approx(first.f_Hz, abs=first.zeta * first.f_Hz)
    assert p.peaks_Hz[-1] == pytest.approx(last.f_Hz, abs=last.zeta * last.f_Hz)
    assert p.decimate.value == int(200.0 // (auto.RATE_OVER_F_HI * p.peaks_Hz[-1])) == 2
    assert p.i.value == int(np.ceil(auto.PERIODS / 2 * 100.0 / p.peaks_Hz[0])) == 24
    assert "8.59 Hz" in p.i.reason and "4 periods" in p.i.reason
    assert p.n_blocks.value == 70
    # an eighth of the record: fewer blocks first, then fewer rows
    short = auto.plan(record[:, : record.shape[1] // 8], 200.0, n_blocks=None, band_Hz=(0.3, 40))
    assert short.n_blocks.value < 70 and short.i.value == 24


def test_one_svd_serves_every_order(record, monkeypatch):
    """Growing the order costs no factorisation beyond the one SVD of the Toeplitz matrix;
    the blocks' (for the uncertainty) are one each, of their leading part only."""
    import scipy.linalg

    calls = []
    svd, eigh = np.linalg.svd, scipy.linalg.eigh

    def counting(name, fn):
        def wrapped(a, *args, **kwargs):
            calls.append((name, np.shape(a)))
            return fn(a, *args, **kwargs)

        return wrapped

    monkeypatch.setattr(np.linalg, "svd", counting("svd", svd))
    monkeypatch.setattr(scipy.linalg, "eigh", counting("eigh", eigh))
    r = identify_modes(record, 200.0, [str(k) for k in range(14)], Y, DELAYS)
    rows = 14 * r.settings["i"]
    assert len(r.settings["orders_tried"]) >= 2
    assert calls.count(("svd", (rows, rows))) == 1
    assert calls.count(("eigh", (rows, rows))) == r.settings["n_blocks"]
    assert len(r.modes) == 4
    names = [c["name"] for c in r.settings["choices"]]
    assert names == ["decimate", "i", "max_order", "n_blocks"]
    order = r.settings["choices"][2]
    assert order["source"] == "auto" and "are those up to" in order["reason"]


def test_given_settings_win_and_the_paper_preset():
    paper = OmaSettings(preset="paper").resolved()
    assert {k: paper[k] for k in ("i", "max_order", "n_blocks")} == {
        "i": 7,
        "max_order": 20,
        "n_blocks": 70,
    }
    assert paper["max_rate_Hz"] == 100.0 and set(paper["sources"].values()) == {"preset"}
    mixed = OmaSettings(preset="paper", i=15, decimate=1).resolved()
    assert mixed["i"] == 15 and mixed["sources"]["i"] == "given"
    assert "max_rate_Hz" not in mixed and mixed["max_order"] == 20
    assert OmaSettings().resolved() == {"preset": "auto", "sources": {}}
    with pytest.raises(StageInputError, match=r"unknown preset 'fast'"):
        OmaSettings(preset="fast").resolved()
    with pytest.raises(StageInputError, match=r"both ends"):
        OmaSettings(f_min_Hz=1.0).resolved()


def test_paper_preset_result_records_its_settings(record):
    kw = OmaSettings(preset="paper").resolved()
    r = identify_modes(record, 200.0, [str(k) for k in range(14)], Y, DELAYS, **kw)
    s = r.settings
    assert (s["preset"], s["i"], s["max_order"], s["n_blocks"], s["rate_Hz"]) == (
        "paper",
        7,
        20,
        70,
        100.0,
    )
    assert all(c["source"] == "preset" for c in s["choices"])
    assert r.settings_text().startswith("paper: 100 Hz (decimate 2), i = 7")


def test_nothing_found_says_what_was_tried_and_what_to_try():
    """White noise: no peak, no mode; the finding names the settings tried and the next
    steps instead of a bare 0."""
    y = np.random.default_rng(1).standard_normal((6, 12000))
    r = identify_modes(y, 100.0, list("abcdef"), np.zeros(6))
    assert r.modes == [] and r.settings["spectral_peaks_Hz"] == []
    (finding,) = r.findings
    msg = finding["message"]
    assert finding["check"] == "no_modes"
    assert f"i = {r.settings['i']} block rows" in msg
    assert f"orders up to {r.settings['max_order']}" in msg
    assert "no peak stands out" in msg and "check the sensors" in msg and "--i" in msg


def test_leading_svd_gives_the_full_svds_poles(record):
    """The blocks' factorisation (eigenvectors of T T^T, the leading part only) gives the
    poles of a full SVD."""
    y, fs = preprocess(record, 200.0, decimate=2)
    r = block_correlations(y, np.arange(14), 48, 70)[0]
    t = toeplitz(r, 24)
    u, s, _ = np.linalg.svd(t)
    ul, sl = leading_svd(t, 20)
    np.testing.assert_allclose(sl, s[:20], rtol=1e-9)
    for n in (10, 20):
        full = np.sort_complex(poles_from_svd(u, s, 14, n, fs).lam)
        lead = np.sort_complex(poles_from_svd(ul, sl, 14, n, fs).lam)
        np.testing.assert_allclose(lead, full, rtol=1e-8)


def test_a_given_frequency_range_sets_rate_and_rows(record):
    """Only the first pair of interest (8-9.5 Hz): 200 / (2.75 x 9.5) -> decimate 7, and
    four periods of 8 Hz at 28.6 Hz -> i = 8."""
    p = auto.plan(record, 200.0, n_blocks=None, band_Hz=(0.3, 40.0), f_range_Hz=(8.0, 9.5))
    assert p.decimate.value == 7 and "the frequency range given" in p.decimate.reason
    assert p.i.value == int(np.ceil(auto.PERIODS / 2 * 200.0 / 7 / 8.0)) == 8
    with pytest.raises(OMAError, match=r"0 < low < high"):
        auto.plan(record, 200.0, n_blocks=None, band_Hz=None, f_range_Hz=(9.0, 8.0))

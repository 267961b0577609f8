"""SSI-COV on synthetic ambient records with known modes, and on the real Palisaden record."""

import numpy as np
import pytest

from pipeline.oma.estimator import SSICov, classify
from pipeline.oma.ssi import OMAError, mac
from pipeline.synth.ambient import DECK_MODES as MODES
from pipeline.synth.ambient import chain_records, two_rows

X, Y, CHAIN = two_rows()
OFFSET = 0.0015
DELAYS = np.where(CHAIN == 1, OFFSET, 0.0)


def synthetic(seed: int) -> np.ndarray:
    """20 minutes of the two chains at 200 Hz, chain 2 sampling 1.5 ms late."""
    return chain_records(
        MODES,
        X,
        Y,
        19.85,
        fs_hz=200.0,
        n=200 * 1200,
        offset_s=OFFSET,
        chain_of=CHAIN,
        noise_ms2=2e-5,
        rng=np.random.default_rng(seed),
    )


@pytest.fixture(scope="module")
def record():
    return synthetic(0)


def test_identifies_close_bending_and_torsion_modes(record):
    est = SSICov(i=15, max_order=30, decimate=2).fit(record, 200.0, delays_s=DELAYS)
    modes = classify(est.modes_, Y)
    assert len(modes) == 4
    for true, m in zip(MODES, modes, strict=True):
        assert m.f_Hz == pytest.approx(true.f_Hz, rel=1.5e-3)
        assert m.zeta == pytest.approx(true.zeta, rel=0.25)
        assert (m.kind, m.kind_order) == (true.kind, true.order)
        assert mac(m.shape, true.shape(X, Y, 19.85)) > 0.98
        assert m.f_std_Hz > 0 and m.zeta_std > 0
        assert m.mpc > 0.95


def test_bad_records_are_refused_with_the_reason(record):
    with pytest.raises(OMAError, match=r"too short|need at least"):
        SSICov().fit(record[:, :500], 200.0)
    bad = record.copy()
    bad[3] = np.nan
    with pytest.raises(OMAError, match=r"channel\(s\) \[3\] hold NaN"):
        SSICov().fit(bad, 200.0)
    flat = record.copy()
    flat[5] = 1.0
    with pytest.raises(OMAError, match=r"channel\(s\) \[5\] are constant"):
        SSICov().fit(flat, 200.0)
    with pytest.raises(
        OMAError, match=r"The 'i' parameter of SSICov must be an int >= 2. Got 1 instead"
    ):
        SSICov(i=1).fit(record, 200.0)


def test_ten_realisations_accuracy_and_predicted_scatter():
    """f within 0.15 %, zeta within 15 %, MAC > 0.98 in every realisation (docs/oma.md: 0.13 % and
    11 % measured over these ten); the predicted standard
    deviations within a factor 2 of the scatter across realisations (whose own relative error
    over 10 draws is about 1 / sqrt(18) = 24 %)."""
    results = []
    for seed in range(10):
        rec = synthetic(100 + seed)
        est = SSICov(i=15, max_order=30, decimate=2).fit(rec, 200.0, delays_s=DELAYS)
        modes = classify(est.modes_, Y)
        assert len(modes) == 4, seed
        for true, m in zip(MODES, modes, strict=True):
            assert m.f_Hz == pytest.approx(true.f_Hz, rel=1.5e-3)
            assert m.zeta == pytest.approx(true.zeta, rel=0.15)
            assert (m.kind, m.kind_order) == (true.kind, true.order)
            assert mac(m.shape, true.shape(X, Y, 19.85)) > 0.98
        results.append([(m.f_Hz, m.f_std_Hz, m.zeta, m.zeta_std) for m in modes])
    a = np.array(results)
    for k in range(4):
        for value, std in ((0, 1), (2, 3)):
            ratio = a[:, k, std].mean() / a[:, k, value].std(ddof=1)
            assert 0.5 < ratio < 2.0, (MODES[k], value, ratio)


def test_palisaden_published_modes(shared_data):
    """A real record (pyOMA2's example): 1.882, 2.421, 2.689 Hz, selected automatically."""
    d = np.load(shared_data / "palisaden" / "Palisaden_dataset.npy").T
    est = SSICov(i=30, max_order=30, decimate=5, band_Hz=(0.1, 8.0)).fit(d, 100.0)
    f = np.array([m.f_Hz for m in est.modes_])
    for published in (1.882, 2.421, 2.689):
        assert np.min(np.abs(f / published - 1)) < 5e-3
    first = est.modes_[0]
    assert first.f_Hz == pytest.approx(1.882, rel=5e-3) and 0.01 < first.zeta < 0.02

"""SSI-COV with the automatic settings on synthetic ambient records with known modes, and on
the real Palisaden record."""

import numpy as np
import pytest

from pipeline.oma.estimator import SSICov
from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import OMAError, mac
from pipeline.synth.ambient import DECK_MODES as MODES
from pipeline.synth.ambient import chain_records, two_rows

X, Y, CHAIN = two_rows()
OFFSET = 0.0015
DELAYS = np.where(CHAIN == 1, OFFSET, 0.0)
#: pyOMA2's SSI-cov result on Palisaden (its "Example2 - Real dataset"; the data's README).
PALISADEN_HZ = (1.88205, 2.42116, 2.68851)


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


def defaults(rec: np.ndarray):
    """The identification as ``ballast oma`` runs it without options."""
    return identify_modes(rec, 200.0, [str(k) for k in range(14)], Y, DELAYS).modes


def check_modes(modes, seed) -> None:
    """f within 0.2 %, zeta within 20 %, kinds and shapes right, the 8.61 / 9.0 Hz pair two
    modes (the spec of issue 15)."""
    assert len(modes) == 4, (seed, [m.f_Hz for m in modes])
    for true, m in zip(MODES, modes, strict=True):
        assert m.f_Hz == pytest.approx(true.f_Hz, rel=2e-3), (seed, true)
        assert m.zeta == pytest.approx(true.zeta, rel=0.2), (seed, true)
        assert (m.kind, m.kind_order) == (true.kind, true.order), seed
        assert mac(m.shape, true.shape(X, Y, 19.85)) > 0.98, seed
        assert m.f_std_Hz > 0 and m.zeta_std > 0 and m.mpc > 0.95


def test_identifies_close_bending_and_torsion_modes(record):
    """One realisation with the automatic settings (the ten of the slow test below)."""
    check_modes(defaults(record), 0)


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


@pytest.mark.slow
def test_ten_realisations_accuracy_and_predicted_scatter():
    """Ten noise seeds with the automatic settings: every one within the spec of
    :func:`check_modes`, and the predicted standard deviations within a factor 2 of the
    scatter across realisations (whose own relative error over 10 draws is about
    1 / sqrt(18) = 24 %)."""
    results = []
    for seed in range(10):
        modes = defaults(synthetic(100 + seed))
        check_modes(modes, seed)
        results.append([(m.f_Hz, m.f_std_Hz, m.zeta, m.zeta_std) for m in modes])
    a = np.array(results)
    for k in range(4):
        for value, std in ((0, 1), (2, 3)):
            ratio = a[:, k, std].mean() / a[:, k, value].std(ddof=1)
            assert 0.5 < ratio < 2.0, (MODES[k], value, ratio)


def test_palisaden_published_modes(shared_data):
    """A real record (pyOMA2's example) with the automatic settings: the published 1.882,
    2.421, 2.689 Hz within 0.2 %, damping about 1.5 %, nothing else below 2.689 Hz."""
    d = np.load(shared_data / "palisaden" / "Palisaden_dataset.npy").T
    r = identify_modes(d, 100.0, [str(k) for k in range(6)], np.zeros(6))
    f = np.array([m.f_Hz for m in r.modes])
    for published in PALISADEN_HZ:
        assert np.min(np.abs(f / published - 1)) < 2e-3, (published, f)
    assert np.sum(f < PALISADEN_HZ[-1] * 1.002) == len(PALISADEN_HZ), f
    for m in r.modes[:3]:
        assert 0.01 < m.zeta < 0.02

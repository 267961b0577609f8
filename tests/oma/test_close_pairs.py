"""Issue 15's first case, rebuilt: ten channels at 100 Hz, 10 minutes, nine modes between 2.6
and 17.4 Hz with three close bending-torsion pairs, identified with the automatic settings
(the paper's i = 7 at 100 Hz spans 0.18 periods of the slowest mode there)."""

import numpy as np

from pipeline.oma.identify import identify_modes
from pipeline.oma.ssi import mac
from pipeline.synth.ambient import Mode, chain_records

SPAN = 30.0
#: two rows of five sensors at the sixths of the span (none over a support, where every
#: mode's shape is zero, nor on a node of modes 1-5 in both rows)
X = np.tile(SPAN * np.arange(1, 6) / 6, 2)
Y = np.repeat([-2.0, 2.0], 5)
CHAIN = np.repeat([0, 1], 5)
#: three pairs 3-4 % apart (bending n and torsion n share the sine along the span)
MODES = (
    Mode("bending", 1, 2.6, 0.01),
    Mode("torsion", 1, 2.7, 0.012),
    Mode("bending", 2, 6.0, 0.01),
    Mode("torsion", 2, 6.24, 0.012),
    Mode("bending", 3, 10.5, 0.01),
    Mode("torsion", 3, 10.9, 0.012),
    Mode("bending", 4, 13.6, 0.01),
    Mode("torsion", 4, 15.5, 0.012),
    Mode("bending", 5, 17.4, 0.01),
)


def record(seed: int) -> np.ndarray:
    return chain_records(
        MODES,
        X,
        Y,
        SPAN,
        fs_hz=100.0,
        n=100 * 600,
        offset_s=0.0,
        chain_of=CHAIN,
        noise_ms2=2e-5,
        rng=np.random.default_rng(seed),
    )


def test_nine_modes_in_three_close_pairs_with_the_automatic_settings():
    """Every mode, each of a pair with its own shape and kind, within four of its predicted
    standard deviations (about 0.1 % on 10 minutes), and nothing else below 17.4 Hz."""
    y = record(7)
    r = identify_modes(y, 100.0, [str(k) for k in range(len(X))], Y)
    for true in MODES:
        m = min(r.modes, key=lambda m: abs(m.f_Hz - true.f_Hz))
        assert 0 < m.f_std_Hz < 5e-3 * true.f_Hz, true
        assert abs(m.f_Hz - true.f_Hz) < 4 * m.f_std_Hz, (true, m.f_Hz, m.f_std_Hz)
        assert mac(m.shape, true.shape(X, Y, SPAN)) > 0.95, true
        assert (m.kind, m.kind_order) == (true.kind, true.order), true
    f = np.array([m.f_Hz for m in r.modes])
    assert np.sum(f < MODES[-1].f_Hz * 1.005) == len(MODES), f
    # the paper's settings (i = 7 at 100 Hz: lags to 0.14 s) miss the slowest pair
    paper = identify_modes(
        y, 100.0, [str(k) for k in range(len(X))], Y, i=7, max_order=20, decimate=1
    )
    assert min(m.f_Hz for m in paper.modes) > MODES[1].f_Hz * 1.1

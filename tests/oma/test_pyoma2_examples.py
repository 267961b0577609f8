"""The example record that pyOMA2 ships, with the automatic settings.

pyOMA2 1.4 (pip ``pyoma-2``) ships no data files: its examples download theirs at run time
(``pyoma2.support.utils.sample_data``), except the first, whose record comes from the
package's own generator, ``pyoma2.functions.gen.example_data``: a 5-storey shear frame under
white noise, 300 s at 100 Hz, 2 % damping, 10 % noise, a fixed seed. The example compares its
SSI result with the generator's exact frequencies; so does this test. (Its second example,
Palisaden, which pyOMA2 0.6 shipped, is in tests/oma/test_ssi.py.)
"""

import numpy as np
import pytest

from pipeline.oma.identify import identify_modes

gen = pytest.importorskip(
    "pyoma2.functions.gen", reason="pyoma-2 is not installed (pip install -e '.[bench]')"
)


def test_five_storey_frame_every_mode_within_half_a_percent():
    y, _, (fn, xi, _) = gen.example_data()
    r = identify_modes(y.T, 100.0, [f"storey{k + 1}" for k in range(5)], np.zeros(5))
    f = np.array([m.f_Hz for m in r.modes])
    for true in fn:
        assert np.min(np.abs(f / true - 1)) < 5e-3, (true, f)
    assert np.sum(f < fn.max() * 1.005) == len(fn), f  # no extra mode below the highest
    for m in r.modes:
        assert 0.5 * xi < m.zeta < 1.5 * xi  # 5 minutes of record: zeta within 50 %

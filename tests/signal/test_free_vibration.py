"""The first mode's frequency from a record's tail (no bridge model): recovered from a damped
sine in white noise within its own reported deviation, and refused when there is no ringing."""

import numpy as np
import pytest

from pipeline.signal.free_vibration import free_vibration
from pipeline.signal.passage import PassageRecord


def record(w, fs=1000.0, noise=2e-6):
    t = np.arange(len(w)) / fs
    return PassageRecord(t, w, np.zeros_like(w), fs, 0, slice(0, 1000), noise, 9.925)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frequency_and_damping_of_a_ringing_tail(seed):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 6.0, 1e-3)
    f, z = 8.6101, 0.012
    wn = 2 * np.pi * f
    ring = 40e-6 * np.exp(-z * wn * (t - 3.0)) * np.cos(wn * np.sqrt(1 - z * z) * (t - 3.0) + 0.4)
    w = np.where(t > 3.0, ring, 0.0) + 2e-6 * rng.standard_normal(len(t))
    tail = free_vibration(record(w), 3.0, 8.3)
    assert tail is not None
    assert abs(tail.f_Hz - f) < 4 * tail.f_std_Hz
    assert tail.f_std_Hz < 1e-3 * f
    assert tail.zeta == pytest.approx(z, abs=0.002)


def test_no_estimate_without_ringing_or_tail():
    rng = np.random.default_rng(0)
    quiet = 2e-6 * rng.standard_normal(6000)
    assert free_vibration(record(quiet), 3.0, 8.6) is None  # noise only
    assert free_vibration(record(quiet), 5.5, 8.6) is None  # half a second of tail

"""The differentiator's window in seconds (``meii-model dynamics --window``)."""

from __future__ import annotations

import numpy as np
import pytest

from meii_model.commands.motion.derivatives import window_samples
from meii_model.errors import InputError


def test_window_in_seconds_becomes_an_odd_number_of_samples():
    time = np.arange(1000) * 0.001
    assert window_samples(time, 0.05) == 51  # 50 samples, one more to be odd
    assert window_samples(time[::10], 0.05) == 5
    assert window_samples(time[::10], 0.001) == 3  # at least a quadratic's three
    gaps = np.delete(time, [10, 11, 500])  # rows left out: the median step still holds
    assert window_samples(gaps, 0.02) == 21


def test_bad_windows_and_times_are_refused():
    with pytest.raises(InputError, match="positive"):
        window_samples(np.arange(10.0), 0.0)
    with pytest.raises(InputError, match="increasing"):
        window_samples(np.array([0.0, 0.1, 0.1, 0.2]), 0.1)

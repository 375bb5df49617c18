"""The Savitzky-Golay differentiator."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from meii_model.commands.motion.derivatives import differentiate


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5), st.integers(0, 1000))
def test_a_quadratic_is_differentiated_exactly_on_any_sampling(a, b, c, seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.005, 0.02, 40))
    v, acc = differentiate(t, a + b * t + c * t * t, window=7)
    assert np.allclose(v, b + 2 * c * t, atol=1e-7)
    assert np.allclose(acc, 2 * c, atol=1e-5)


def test_noise_is_smoothed_and_bad_input_refused():
    t = np.linspace(0, 1, 101)
    y = np.sin(2 * np.pi * t) + np.random.default_rng(0).normal(0, 1e-4, t.size)
    v, _ = differentiate(t, y, window=11)
    # the bias of a quadratic fit over +-0.05 s is x''' h^2 / 10 ~ 0.06 here
    assert np.max(np.abs(v[5:-5] - 2 * np.pi * np.cos(2 * np.pi * t[5:-5]))) < 0.1
    with pytest.raises(ValueError):
        differentiate(t, y, window=4)
    with pytest.raises(ValueError):
        differentiate(t[::-1], y)

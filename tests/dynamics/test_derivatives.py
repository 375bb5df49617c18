"""The Savitzky-Golay differentiator of recordings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.errors import InputError
from meii_model.motion.derivatives import differentiate, differentiate_rows, window_samples


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=4, max_size=4), st.floats(0.001, 0.02),
       st.floats(0.02, 0.1))  # fmt: skip
def test_cubics_are_differentiated_exactly(coefficients, dt, window):
    """A cubic is its own least-squares cubic: exact derivatives, ends included."""
    time = 1.0 + dt * np.arange(150)
    poly = np.polynomial.Polynomial(coefficients)
    velocity, acceleration = differentiate(time, poly(time), window=max(window, 5 * dt))
    scale = 1.0 + np.max(np.abs(poly.deriv(1)(time)))
    assert np.max(np.abs(velocity - poly.deriv(1)(time))) < 1e-7 * scale
    assert np.max(np.abs(acceleration - poly.deriv(2)(time))) < 1e-5 * (
        1.0 + np.max(np.abs(poly.deriv(2)(time))))


def test_window_is_in_seconds():
    time = np.arange(1000) * 0.001
    assert window_samples(time, 0.05) == 51  # 50 samples rounded up to odd
    assert window_samples(time[::10], 0.05) == 5
    assert window_samples(time[::10], 0.001) == 5  # at least a cubic's minimum


def test_columns_and_gaps():
    time = np.arange(200) * 0.01
    values = np.column_stack([np.sin(time), time**2])
    v, a = differentiate(time, values)
    assert v.shape == a.shape == values.shape
    keep = np.ones(200, bool)
    keep[[40, 41, 90]] = False
    vg, ag = differentiate_rows(time[keep], values[keep])
    far = np.abs(time[keep][:, None] - time[[40, 41, 90]][None]).min(axis=1) > 0.03
    assert np.max(np.abs(vg[far, 1] - 2 * time[keep][far])) < 1e-9  # exact away from gaps
    assert np.max(np.abs(vg - v[keep])) < 2e-2  # bridged by straight lines across them


def test_bad_time_is_refused():
    with pytest.raises(InputError, match="uniformly spaced"):
        differentiate([0.0, 0.01, 0.025, 0.03, 0.04, 0.05], np.zeros(6))
    with pytest.raises(InputError, match="increasing"):
        differentiate([0.0, 0.0, 0.0], np.zeros(3))
    with pytest.raises(InputError, match="more than"):
        differentiate(np.arange(4) * 0.01, np.zeros(4))
    with pytest.raises(InputError, match="window"):
        differentiate(np.arange(40) * 0.01, np.zeros(40), window=0.0)

"""Velocities and accelerations of a recording: a Savitzky-Golay differentiator.

:func:`differentiate` fits, at every sample, a polynomial of degree ``order`` (default 3)
by least squares to the samples within ``window`` seconds centred on it (default
:data:`DEFAULT_WINDOW`, 0.05 s), and returns the fit's first and second derivatives
(``scipy.signal.savgol_filter`` with ``deriv=1`` and ``2``; near the ends the polynomial
fitted to the first or last window, ``mode="interp"``). A polynomial of degree ``order`` or
less is differentiated exactly; noise is smoothed over the window.

The samples must be uniformly spaced in time (a recording at a fixed rate); the window in
samples is ``window / dt`` rounded to the nearest odd number, at least ``order + 2``. The
choice and its reasons: docs/dynamics.md.
"""

from __future__ import annotations

import numpy as np

from meii_model.errors import InputError

#: Window of the fit (s): 0.05 s is 50 samples at the robot's 1 kHz, short against the
#: closed-loop bandwidths of Table 3 (2.8-13.3 Hz, periods of 75 ms or more).
DEFAULT_WINDOW = 0.05
DEFAULT_ORDER = 3
#: Largest spread of the sampling steps accepted as uniform, relative to the mean step.
UNIFORM_TOLERANCE = 1e-3


def window_samples(time, window: float = DEFAULT_WINDOW, order: int = DEFAULT_ORDER) -> int:
    """The window in samples: ``window / dt`` to the nearest odd number, at least order + 2
    (odd), for uniformly spaced ``time`` (s). InputError when that does not fit the data."""
    time = np.asarray(time, dtype=float)
    if time.ndim != 1 or time.size < 2:
        raise InputError(f"time: {time.size} samples; at least 2 are needed to differentiate")
    if not (np.isfinite(window) and window > 0):
        raise InputError(f"window = {window!r} s: must be a positive number of seconds")
    steps = np.diff(time)
    dt = float(np.mean(steps))
    if not np.all(np.isfinite(steps)) or not dt > 0:
        raise InputError("time: must be finite and increasing")
    spread = float(np.max(np.abs(steps - dt)))
    if spread > UNIFORM_TOLERANCE * dt:
        k = int(np.argmax(np.abs(steps - dt)))
        raise InputError(
            f"time: samples are not uniformly spaced (step {steps[k]:.9g} s after "
            f"t = {time[k]:.9g} s; mean step {dt:.9g} s); the differentiator needs a "
            "fixed sampling rate"
        )
    samples = int(round(window / dt))
    samples += 1 - samples % 2  # odd
    minimum = order + 2 if order % 2 else order + 3
    samples = max(samples, minimum)
    if samples > time.size:
        raise InputError(
            f"window = {window:g} s is {samples} samples at dt = {dt:.6g} s, more than the "
            f"{time.size} samples of the recording"
        )
    return samples


def differentiate(time, values, window: float = DEFAULT_WINDOW, order: int = DEFAULT_ORDER):
    """(velocity, acceleration) of ``values`` (N,) or (N, k) sampled at ``time`` (N,) s.

    Savitzky-Golay: a least-squares polynomial of degree ``order`` over ``window`` seconds
    around each sample, differentiated once and twice. Same shape as ``values``, in its
    units per s and per s^2.
    """
    from scipy.signal import savgol_filter

    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.shape[0] != time.shape[0]:
        raise InputError(f"values: {values.shape[0]} rows for {time.shape[0]} times")
    if order < 2:
        raise InputError(f"order = {order}: at least 2 is needed for an acceleration")
    samples = window_samples(time, window, order)
    dt = float((time[-1] - time[0]) / (time.size - 1))
    velocity = savgol_filter(values, samples, order, deriv=1, delta=dt, axis=0, mode="interp")
    acceleration = savgol_filter(values, samples, order, deriv=2, delta=dt, axis=0,
                                 mode="interp")  # fmt: skip
    return velocity, acceleration





def differentiate_rows(time, values, window: float = DEFAULT_WINDOW, order: int = DEFAULT_ORDER):
    """:func:`differentiate` for the rows kept of a uniformly sampled recording (rows left
    out leave gaps in ``time``): the kept samples must lie on one uniform grid; the missing
    grid points are bridged by linear interpolation for the fit only, and the derivatives
    are returned at the kept rows."""
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if time.size < 2:
        raise InputError(f"time: {time.size} samples; at least 2 are needed to differentiate")
    steps = np.diff(time)
    dt = float(np.min(steps)) if steps.size else 0.0
    if not dt > 0:
        raise InputError("time: must be finite and increasing")
    ticks = np.rint((time - time[0]) / dt)
    on_grid = np.max(np.abs(time - time[0] - ticks * dt)) <= UNIFORM_TOLERANCE * dt
    if not on_grid or ticks[-1] + 1 == time.size:  # no gaps (or not uniform: it says so)
        return differentiate(time, values, window, order)
    grid = time[0] + dt * np.arange(int(ticks[-1]) + 1)
    filled = np.column_stack([np.interp(grid, time, v) for v in np.atleast_2d(values.T)])
    velocity, acceleration = differentiate(grid, filled.reshape((grid.size,) + values.shape[1:]),
                                           window, order)  # fmt: skip
    index = ticks.astype(int)
    return velocity[index], acceleration[index]
__all__ = ["DEFAULT_ORDER", "DEFAULT_WINDOW", "differentiate", "differentiate_rows",
           "window_samples"]

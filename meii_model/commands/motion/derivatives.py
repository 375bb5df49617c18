"""Speeds and accelerations of recorded signals: a Savitzky-Golay differentiator.

:func:`differentiate` fits a quadratic by least squares to every window of ``window``
consecutive samples (centred where it can be, shifted at both ends so that every fit uses
``window`` real samples) and returns the fit's first and second derivatives at the sample.
Times need not be equally spaced (each window is fitted in its own times), so this is the
Savitzky-Golay filter of degree 2 generalised to any sampling. A quadratic is reproduced
exactly (velocity and acceleration), a linear signal's acceleration is 0.

:func:`window_samples` turns a window given in seconds (``meii-model dynamics --window``)
into that odd number of samples, by the recording's median sampling step.
"""

from __future__ import annotations

import numpy as np

#: Samples per fit (odd): 11 samples at 100 Hz span 0.1 s.
DEFAULT_WINDOW = 11
DEGREE = 2
#: Fewest samples a quadratic fit differentiates.
MIN_SAMPLES = 3


def differentiate(time, values, window: int = DEFAULT_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """(velocity, acceleration) of ``values`` (N,) or (N, k) sampled at increasing ``time``
    (N,) s, by local quadratic least squares over ``window`` samples (odd, >= 3)."""
    t = np.asarray(time, dtype=float)
    y = np.asarray(values, dtype=float)
    flat = y.ndim == 1
    y2 = y[:, None] if flat else y
    n = t.shape[0]
    if window < 3 or window % 2 == 0:
        raise ValueError(f"window = {window}: an odd number of samples >= 3 is needed")
    if y2.shape[0] != n:
        raise ValueError(f"values have {y2.shape[0]} rows for {n} times")
    if n < MIN_SAMPLES:
        raise ValueError(f"{n} samples: at least {MIN_SAMPLES} are needed to differentiate")
    if not np.all(np.diff(t) > 0):
        raise ValueError("time must be strictly increasing")
    w = min(window, n if n % 2 else n - 1)
    velocity = np.empty((n, y2.shape[1]))
    acceleration = np.empty((n, y2.shape[1]))
    step = max(1, FIT_ELEMENTS // w)  # frames fitted at a time: memory ~ step * w, bounded
    for first in range(0, n, step):
        rows = np.arange(first, min(n, first + step))
        velocity[rows], acceleration[rows] = _fits(t, y2, rows, w)
    if flat:
        return velocity[:, 0], acceleration[:, 0]
    return velocity, acceleration


#: Samples of all the fits computed at once (frames times the window): about 100 MB of work
#: arrays, whatever the window.
FIT_ELEMENTS = 1 << 20


def _fits(t: np.ndarray, y2: np.ndarray, rows: np.ndarray, w: int):
    """Velocity and acceleration at the frames ``rows``, each by the quadratic fitted to its
    ``w`` samples (centred where it can be)."""
    n = t.shape[0]
    start = np.clip(rows - w // 2, 0, n - w)
    index = start[:, None] + np.arange(w)  # (rows, w)
    dt = t[index] - t[rows, None]  # times relative to the sample: derivatives at dt = 0
    scale = np.max(np.abs(dt), axis=1, keepdims=True)
    x = dt / scale
    vander = np.stack([np.ones_like(x), x, x * x], axis=-1)  # (rows, w, 3)
    normal = np.einsum("nwi,nwj->nij", vander, vander)
    rhs = np.einsum("nwi,nwk->nik", vander, y2[index])  # (rows, 3, k)
    coef = np.linalg.solve(normal, rhs)
    return coef[:, 1, :] / scale, 2.0 * coef[:, 2, :] / scale**2


#: A window in seconds (``meii-model dynamics --window``): 0.05 s is 50 samples at the
#: robot's 1 kHz and short against the closed-loop bandwidths of Table 3 (2.8-13.3 Hz).
DEFAULT_WINDOW_SECONDS = 0.05


#: The longest window (s): ten times the longest period of Table 3's bandwidths; a longer
#: one would average the motion away.
MAX_WINDOW_SECONDS = 10.0
#: The most samples one fit may span: each fit costs its samples, for every frame.
MAX_WINDOW_SAMPLES = 1001


def check_window(seconds) -> float:
    """A window in seconds: finite, positive, at most :data:`MAX_WINDOW_SECONDS`
    (InputError otherwise, before any work)."""
    from meii_model.errors import InputError

    try:
        value = float(seconds)
    except (TypeError, ValueError, OverflowError):
        value = float("nan")
    if not (np.isfinite(value) and 0 < value <= MAX_WINDOW_SECONDS):
        raise InputError(f"--window {seconds!r}: must be a positive number of seconds, at "
                         f"most {MAX_WINDOW_SECONDS:g}")  # fmt: skip
    return value


def window_samples(time, seconds: float = DEFAULT_WINDOW_SECONDS) -> int:
    """The odd number of samples (at least 3) spanning ``seconds`` at the median step of
    ``time`` (s): ``seconds / dt`` rounded to the nearest integer, made odd by one more; at
    most :data:`MAX_WINDOW_SAMPLES` (InputError beyond)."""
    from meii_model.errors import InputError

    t = np.asarray(time, dtype=float)
    seconds = check_window(seconds)
    steps = np.diff(t)
    if t.size < 3 or not np.all(steps > 0):
        raise InputError(f"time: {t.size} samples, strictly increasing and at least 3, are "
                         "needed to differentiate")  # fmt: skip
    ratio = seconds / float(np.median(steps))
    if not ratio <= MAX_WINDOW_SAMPLES:
        raise InputError(f"--window {seconds:g}: {ratio:.3g} samples at this recording's "
                         f"median step of {float(np.median(steps)):.3g} s; at most "
                         f"{MAX_WINDOW_SAMPLES} samples per fit")  # fmt: skip
    samples = int(round(ratio))
    samples += 1 - samples % 2
    return max(samples, 3)


__all__ = ["DEFAULT_WINDOW", "DEFAULT_WINDOW_SECONDS", "MAX_WINDOW_SAMPLES", "MAX_WINDOW_SECONDS",
           "MIN_SAMPLES", "check_window", "differentiate", "window_samples"]

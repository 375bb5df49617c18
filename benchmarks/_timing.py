"""Timing shared by the benchmarks: wall-clock seconds, best of a few runs."""

from __future__ import annotations

import time


def best_of(fn, repeats: int = 3) -> tuple[float, object]:
    """(fastest wall-clock seconds of ``repeats`` calls of ``fn``, the last result)."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result

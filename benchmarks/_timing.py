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


def machine() -> str:
    """The machine the figures are measured on, for the first line of every run: CPU model,
    logical CPUs, load average, Python and numpy versions."""
    import os
    import platform

    import numpy as np

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        model = names[0] if names else model
    except OSError:
        pass
    try:
        load = f"load {os.getloadavg()[0]:.2f}"
    except OSError:
        load = "load unknown"
    return (f"{model}, {os.cpu_count()} logical CPUs, {load}; {platform.system()} "
            f"{platform.release()}; Python {platform.python_version()}, numpy {np.__version__}")

"""What every benchmark shares: wall-clock seconds (best of a few runs), the one description
of the machine the figures are measured on, and capture of what a library prints at the C
level (file descriptors 1 and 2)."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Iterator


def best_of(fn, repeats: int = 3) -> tuple[float, object]:
    """(fastest wall-clock seconds of ``repeats`` calls of ``fn``, the last result)."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def _cpu_model() -> str:
    import platform

    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine() -> str:
    """The machine the figures are measured on, as measured now: CPU model, logical CPUs,
    load average (1, 5, 15 min), OS, Python and numpy versions."""
    import platform

    import numpy as np

    try:
        load = "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # not on every OS
        load = "load average unknown"
    return (f"{_cpu_model()}, {os.cpu_count()} logical CPUs, {load}; {platform.system()} "
            f"{platform.release()}; Python {platform.python_version()}, numpy {np.__version__}")


def print_machine() -> str:
    """Print ``machine: ...`` (:func:`machine`): the first line of every benchmark's run, so
    that the load average is the one at its start. Returns the line."""
    line = f"machine: {machine()}"
    print(line, flush=True)
    return line


class Captured:
    """What was written to file descriptors 1 and 2 inside :func:`fd_output` (``text``)."""

    text: str = ""

    def count(self, marker: str) -> int:
        return self.text.count(marker)


@contextlib.contextmanager
def fd_output() -> Iterator[Captured]:
    """Capture everything written to file descriptors 1 and 2 (C libraries' printf and
    fprintf included, which ``contextlib.redirect_stdout`` does not see) into a temporary
    file; its text is ``captured.text`` after the block."""
    captured = Captured()
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield captured
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            _flush_c_streams()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            captured.text = sink.read().decode("utf-8", "replace")


def _flush_c_streams() -> None:
    """fflush(NULL): what the C library still buffers goes to the capture, not after it."""
    import ctypes
    import ctypes.util

    with contextlib.suppress(OSError, AttributeError, TypeError):
        ctypes.CDLL(ctypes.util.find_library("c")).fflush(None)

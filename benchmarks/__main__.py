"""Run every ``benchmarks/bench_*.py`` module that has a ``run()`` function, in sorted order.

Usage (from the repo root): ``python -m benchmarks [NAME ...]``; a NAME keeps only the modules
whose name contains it. A ``run()`` may return its targets as ``[(description, met), ...]``;
they are listed at the end. Exits 1 if any benchmark raised or missed a target, after running
the others. Each benchmark prints the machine first (``_timing.print_machine``: the load
average at its own start).
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time
import traceback

import benchmarks


def discover() -> list[str]:
    """Module names ``bench_*`` in this package, sorted."""
    return sorted(
        info.name
        for info in pkgutil.iter_modules(benchmarks.__path__)
        if info.name.startswith("bench_") and not info.ispkg
    )


def main(argv: list[str] | None = None) -> int:
    filters = sys.argv[1:] if argv is None else argv
    names = [n for n in discover() if not filters or any(f in n for f in filters)]
    if not names:
        print("no benchmarks found (benchmarks/bench_*.py)")
        return 0
    failed: list[str] = []
    targets: list[tuple[str, str, bool]] = []  # (benchmark, target, met)
    for name in names:
        print(f"=== {name} ===", flush=True)
        start = time.perf_counter()
        try:
            module = importlib.import_module(f"benchmarks.{name}")
            run = getattr(module, "run", None)
            if not callable(run):
                print(f"skipped: {name} has no run() function")
                continue
            for target, met in run() or ():
                targets.append((name, target, met))
        except Exception:
            traceback.print_exc()
            failed.append(name)
        print(f"--- {name}: {time.perf_counter() - start:.2f} s ---", flush=True)
    if targets:
        print("=== targets ===")
        for name, target, met in targets:
            print(f"  {'met    ' if met else 'NOT MET'}  {name}: {target}")
    missed = [f"{name}: {target}" for name, target, met in targets if not met]
    if failed or missed:
        print(f"failed: {', '.join(failed + missed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

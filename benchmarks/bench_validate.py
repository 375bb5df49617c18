"""Validation speed: 200 configurations across every format, target under 10 s.

Builds both arms into a temporary folder, then times:

- ``meii-model validate DIR`` as a user runs it (a fresh process: imports included);
- :func:`meii_model.validate.validate_build` in this process, per step (loading each
  engine once, posing all 200 configurations in one call per engine, each check; the
  dynamics check per source, M(q) and g(q) at its ``DYNAMICS_SAMPLES`` configurations);
- beside it, the baseline: what validation costs when every configuration loads the files
  again (timed on a few configurations, per configuration).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._timing import print_machine
from meii_model.commands.build import build
from meii_model.validate import tolerances, validate_build
from meii_model.validate.context import Context
from meii_model.validate.loading import ENGINES, open_engine, parse_files
from meii_model.validate.sampling import sample_configurations
from meii_model.writers.build_folder import BuildFolder

SAMPLES = 200
TARGET_S = 10.0
BASELINE_CONFIGURATIONS = 3


def _cli_seconds(folder: Path) -> tuple[float, int]:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "meii_model_cli.main", "validate", str(folder),
         "--samples", str(SAMPLES), "--no-progress"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    return time.perf_counter() - start, done.returncode


def _baseline_per_configuration(folder: Path) -> dict[str, float]:
    """Seconds per configuration when each configuration loads the engine again."""
    opened = BuildFolder.open(folder)  # as validate_build opens it
    q = sample_configurations(opened.manifest, BASELINE_CONFIGURATIONS, 0)
    ctx = Context(folder, opened.manifest, q, files=opened.format_files)
    parse_files(ctx)
    out = {}
    for spec in ENGINES:
        start = time.perf_counter()
        for row in q:
            open_engine(ctx, spec).link_poses(row[None])
        out[spec.key] = (time.perf_counter() - start) / len(q)
    return out


def _steps(report, prefix: str) -> dict[str, float]:
    return {k[len(prefix) :]: v for k, v in report.timings.items() if k.startswith(prefix)}


def run() -> list[tuple[str, bool]]:
    print_machine()
    targets = []
    with tempfile.TemporaryDirectory() as tmp:
        folders = {arm: build(arm, out=Path(tmp) / arm).out_dir for arm in ("right", "left")}
        for arm, folder in folders.items():
            cli_s, code = _cli_seconds(folder)
            start = time.perf_counter()
            report = validate_build(folder, samples=SAMPLES)
            warm_s = time.perf_counter() - start
            verdict = "passed" if report.passed else "FAILED"
            targets.append((f"{arm} arm: meii-model validate, {SAMPLES} configurations, passes "
                            f"in < {TARGET_S:.0f} s ({cli_s:.2f} s)",
                            code == 0 and cli_s < TARGET_S))  # fmt: skip
            print(f"{arm} arm, {SAMPLES} configurations, {len(report.checks)} checks: {verdict}")
            print(f"  meii-model validate (fresh process) {cli_s:7.2f} s   exit {code}   "
                  f"target < {TARGET_S:.0f} s")  # fmt: skip
            print(f"  validate_build (in process)         {warm_s:7.2f} s")
            loads, poses = _steps(report, "load "), _steps(report, "poses ")
            baseline = _baseline_per_configuration(folder)
            print(
                "  per engine            load (once)   per configuration   baseline: reload "
                "per configuration"
            )
            for key in loads:
                per = poses.get(key, np.nan) / SAMPLES * 1e3
                print(
                    f"    {key:<18} {loads[key] * 1e3:9.1f} ms   {per:12.3f} ms"
                    f"   {baseline[key] * 1e3:14.1f} ms  ({baseline[key] * 1e3 / per:,.0f}x)"
                )
            checks = _steps(report, "check ")
            other = {k: v for k, v in report.timings.items() if not k.startswith(
                ("load ", "poses ", "check ", "dynamics "))}  # fmt: skip
            print("  checks: " + ", ".join(f"{k} {v:.3f} s" for k, v in checks.items()))
            dynamics = _steps(report, "dynamics ")
            count = min(SAMPLES, tolerances.DYNAMICS_SAMPLES)
            print(f"  dynamics check {checks.get('dynamics', np.nan):.3f} s, M(q) and g(q) at "
                  f"{count} configurations: " + ", ".join(
                      f"{k} {v / count * 1e3:.3f} ms" for k, v in dynamics.items())
                  + " per configuration")  # fmt: skip
            print("  other: " + ", ".join(f"{k} {v:.3f} s" for k, v in other.items()))
            estimate = sum(baseline.values()) * SAMPLES
            print(
                f"  baseline for {SAMPLES} configurations (reload per configuration): "
                f"~{estimate:.0f} s"
            )
    return targets


if __name__ == "__main__":
    run()

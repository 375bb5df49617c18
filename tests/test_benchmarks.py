"""The benchmarks still import against the library (``make bench`` runs them; no timing here)."""

from __future__ import annotations

import importlib

import pytest

from benchmarks.__main__ import discover


@pytest.mark.parametrize("name", discover())
def test_every_benchmark_imports_and_has_a_run_function(name):
    module = importlib.import_module(f"benchmarks.{name}")
    assert callable(getattr(module, "run", None)), name


def test_make_bench_fetches_the_human_models_bench_couple_reads_first(tmp_path):
    """A fresh clone's `make bench` must not fail in bench_couple for want of the models."""
    import shutil
    import subprocess
    from pathlib import Path

    if shutil.which("make") is None:
        pytest.skip("GNU make is not installed")
    repo = Path(__file__).resolve().parents[1]
    missing = tmp_path / "human-models"  # as in a clone that never ran make human-models
    plan = subprocess.run(["make", "-n", "-C", str(repo), "bench", f"HUMAN_MODELS={missing}"],
                          capture_output=True, text=True, check=True).stdout  # fmt: skip
    assert "pose2sim" in plan and "-m benchmarks" in plan
    assert plan.index("pose2sim") < plan.index("-m benchmarks")
    assert not missing.exists()  # a dry run

"""The benchmarks still import against the library (``make bench`` runs them; no timing here)."""

from __future__ import annotations

import importlib

import numpy as np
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


class _MachinePrinted(Exception):
    """Raised by the stand-in for print_machine: run() got that far and no further."""


@pytest.mark.parametrize("name", discover())
def test_every_benchmark_starts_by_printing_the_measured_machine(name, monkeypatch):
    """The first thing each run() does is print the one machine description (its load
    average is the one at the benchmark's start); nothing else is run here."""
    module = importlib.import_module(f"benchmarks.{name}")

    def printed():
        raise _MachinePrinted

    monkeypatch.setattr(module, "print_machine", printed)  # raises if the module has none
    with pytest.raises(_MachinePrinted):
        module.run()


def test_the_machine_description_is_measured(capsys):
    import os
    import platform
    import re

    import numpy as np

    from benchmarks._timing import print_machine

    line = print_machine()
    assert capsys.readouterr().out == line + "\n"
    assert line.startswith("machine: ")
    assert f", {os.cpu_count()} logical CPUs, " in line
    assert re.search(r"load average \d+\.\d\d \d+\.\d\d \d+\.\d\d;", line), line
    assert f"; {platform.system()} {platform.release()}; " in line
    assert line.endswith(f"Python {platform.python_version()}, numpy {np.__version__}")


def test_no_benchmark_prints_a_claim_about_the_machine_it_did_not_measure():
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "benchmarks"
    for path in sorted(folder.glob("*.py")):
        text = path.read_text(encoding="utf-8").lower()
        for claim in ("inflated", "shared 2-core", "(shared", "loaded by", "other developers"):
            assert claim not in text, f"{path.name}: {claim!r}"
        if path.name != "_timing.py":
            assert "/proc/cpuinfo" not in text and "platform." not in text, path.name


def test_fd_output_captures_what_c_code_writes_to_descriptors_1_and_2(capfd):
    import ctypes
    import os

    from benchmarks._timing import fd_output

    with fd_output() as out:
        os.write(1, b"[CPODES WARNING] one\n")
        os.write(2, b"[CPODES WARNING] two\n")
        ctypes.CDLL(None).printf(b"from printf\n")  # buffered by the C library
    print("after")
    assert out.count("[CPODES WARNING]") == 2 and "from printf" in out.text
    seen = capfd.readouterr()
    assert "CPODES" not in seen.out + seen.err and "from printf" not in seen.out
    assert seen.out == "after\n"


def test_bench_opensim_counts_cpodes_warnings_in_one_line(monkeypatch, capfd):
    import os

    from benchmarks import bench_opensim

    def noisy(*args, **kwargs):
        for _ in range(3):
            os.write(2, b"\n[CPODES WARNING] -- CPodes::step()\n  a block of text\n")
        raise RuntimeError("Integrator step failed")

    monkeypatch.setattr(bench_opensim, "simulate", noisy)
    bench_opensim.cpodes_impact("unused.osim")
    seen = capfd.readouterr()
    assert seen.err == ""
    assert seen.out.splitlines() == [
        "CPodes 1e-8, friction off: failed (Integrator step failed); CPodes printed 3 warnings"]


def test_bench_dynamics_loads_its_osim_without_mesh_warnings(capfd):
    """The OpenSim baseline's file is written with its meshes: OpenSim finds every one."""
    from benchmarks import bench_dynamics
    from meii_model.dynamics import Dynamics
    from meii_model.robot.model import build_model

    model = build_model("right")
    dyn = Dynamics(model, friction=False)
    u, du, ddu = bench_dynamics.trajectory(dyn, 2)
    capfd.readouterr()
    seconds, mass, tau = bench_dynamics.opensim_baseline(model, dyn, u, du, ddu)
    seen = capfd.readouterr()
    assert "Couldn't find file" not in seen.out + seen.err
    assert "warning" not in (seen.out + seen.err).lower()
    assert mass.shape == (2, 5, 5) and np.isfinite(tau).all()

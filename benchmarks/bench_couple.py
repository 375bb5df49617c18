"""``meii-model couple`` on the fetched full-body model with muscles (Pose2Sim, Rajagopal
family: 45 bodies with the exo, 318 muscles): target under 10 s, as a user runs it (a fresh
process, imports included).

Beside it, in the same run: the baseline of what any OpenSim session costs on that file (a
fresh process that imports opensim, loads the model and initialises it), and the steps of
the coupling in this process (reading and measuring the arm, the fit, writing and the
OpenSim load check).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._timing import print_machine

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / ".cache" / "human-models" / "Model_Pose2Sim_muscles_flex.osim"
TARGET_S = 10.0


def _fresh(args: list[str]) -> tuple[float, int]:
    start = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, check=False)
    return time.perf_counter() - start, done.returncode


def run() -> list[tuple[str, bool]]:
    print_machine()
    if not MODEL.is_file():
        raise FileNotFoundError(f"{MODEL}: run `make human-models`")
    baseline, _ = _fresh([sys.executable, "-c",
                          "import opensim as o; o.Logger.removeFileSink(); "
                          "o.Logger.setLevelString('off'); "
                          f"m = o.Model({str(MODEL)!r}); m.initSystem()"])  # fmt: skip
    with tempfile.TemporaryDirectory() as folder:
        seconds, code = _fresh([sys.executable, "-m", "meii_model_cli.main", "couple",
                                "--human", str(MODEL), "--side", "right",
                                "--out", str(Path(folder) / "out")])  # fmt: skip
        from meii_model.commands.coupling.couple import couple
        from meii_model.commands.coupling.exo import exo_axes
        from meii_model.commands.coupling.fit import fit
        from meii_model.commands.coupling.human import read_human
        from meii_model.robot.model import build_model

        start = time.perf_counter()
        human = read_human(MODEL, "right")
        read = time.perf_counter() - start
        exo = exo_axes(build_model("right"))
        start = time.perf_counter()
        fit(exo, human, human.shoulder)
        fitting = time.perf_counter() - start
        start = time.perf_counter()
        couple(MODEL, "right", out=Path(folder) / "again")
        whole = time.perf_counter() - start
    print(f"  meii-model couple (fresh process): {seconds:6.2f} s   exit {code}")
    print(f"  baseline: import opensim + load + initSystem of the file: {baseline:6.2f} s")
    print(f"  in process: read and measure the arm {read:.2f} s, fit {fitting:.2f} s, "
          f"whole couple {whole:.2f} s")
    return [(f"couple on the full-body model < {TARGET_S:g} s ({seconds:.2f} s)",
             code == 0 and seconds < TARGET_S)]  # fmt: skip

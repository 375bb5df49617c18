"""``meii-model moco`` as a user runs it (fresh processes, imports included).

- The exo alone on examples/trial_encoders.csv (2 s at 100 Hz), the default mesh (0.02 s,
  99 Hermite-Simpson intervals): target <= 60 s. Baseline in the same run:
  ``meii-model dynamics`` on the same recording. Its agreement with the dynamics is printed
  both ways: against Table 2's law and against the Moco model's per-rail static friction.
- The assistance study over the first 1 s of that recording (the default 0.05 s mesh, two
  solves) on the built-in arm: target <= 5 min; and, for the record, on Pose2Sim's simple
  model. Baseline: ``meii-model couple`` of that arm.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._timing import print_machine

REPO = Path(__file__).resolve().parents[1]
TRIAL = REPO / "examples" / "trial_encoders.csv"
POSE2SIM = REPO / ".cache" / "human-models" / "Model_Pose2Sim_simple.osim"
EXO_TARGET_S = 60.0
ASSIST_TARGET_S = 300.0
ASSIST_SECONDS = 1.0


def _cli(*args) -> tuple[float, subprocess.CompletedProcess]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "meii_model_cli.main", *map(str, args)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"meii-model {' '.join(map(str, args))}: {done.stderr.strip()}")
    return seconds, done


def _first_second(folder: Path) -> Path:
    lines = TRIAL.read_text().splitlines()
    kept = [lines[0]] + [line for line in lines[1:]
                         if float(line.split(",")[0]) <= ASSIST_SECONDS + 1e-9]  # fmt: skip
    path = folder / "first_second.csv"
    path.write_text("\n".join(kept) + "\n")
    return path


def _percent(block: dict) -> str:
    return ", ".join(f"{k.rsplit('_', 1)[0]} {v * 100:.3f}%"
                     for k, v in block["rms_relative"].items())  # fmt: skip


def _assistance(folder: Path, label: str, human: Path | None) -> tuple[float, dict]:
    config = folder / f"{label}.toml"
    config.write_text("[neutral]\nxc_m = 0.1\n")  # the recording's xc: the grip is there
    coupled = folder / f"coupled_{label}"
    args = ["couple", "--side", "right", "--config", config, "--out", coupled]
    couple_s, _ = _cli(*args, *(["--human", human] if human else []))
    seconds, _ = _cli("moco", _first_second(folder), "--model", coupled, "-o",
                      folder / f"assist_{label}")  # fmt: skip
    report = json.loads((folder / f"assist_{label}" / "moco.json").read_text())
    print(f"  assistance on {label}, {ASSIST_SECONDS:g} s, mesh {report['mesh']['interval_s']} s "
          f"({report['mesh']['intervals']} intervals), two solves: {seconds:.1f} s "
          f"(Moco {report['wall_time_s']:.1f} s; baseline couple {couple_s:.1f} s)")
    print(f"    human effort {report['human_effort_passive_exo']:.4g} passive, "
          f"{report['human_effort_active_exo']:.4g} assisting (N^2 m^2), "
          f"reduction {report['human_effort_reduction'] * 100:.1f}%, peak motor "
          f"{report['exo_peak_force_fraction'] * 100:.1f}% of its limit")
    for solve, block in report["solves"].items():
        misfit = {k: v for k, v in (block["constraint_error"].get("by_constraint") or {}).items()
                  if k.endswith("_cuff")}  # fmt: skip
        print(f"    {solve}: {block['status']}, {block['iterations']} iterations, "
              f"{block['wall_time_s']:.1f} s; torque RMS (N m) {block['human_torque_rms_nm']}; "
              f"cuff misfit {misfit}")
    return seconds, report


def run() -> list[tuple[str, bool]]:
    print_machine()
    from meii_model.commands.build import build
    from meii_model.writers._format import WriteOptions

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        model = build("right", subject_path=REPO / "examples" / "subject.toml",
                      formats="osim,moco", out=folder / "build").out_dir  # fmt: skip
        baseline, _ = _cli("dynamics", TRIAL, "--model", model, "-o", folder / "dynamics.sto")
        exo_s, _ = _cli("moco", TRIAL, "--model", model, "-o", folder / "exo")
        report = json.loads((folder / "exo" / "moco.json").read_text())
        print(f"  exo alone, {TRIAL.name} (2 s), mesh {report['mesh']['interval_s']} s "
              f"({report['mesh']['intervals']} intervals, Hermite-Simpson): {exo_s:.1f} s "
              f"(Moco {report['wall_time_s']:.1f} s, {report['iterations']} iterations), the "
              "wrist's friction exact (the wrist body)")
        print(f"  baseline: meii-model dynamics on the same recording: {baseline:.2f} s")
        print(f"    RMS against dynamics (Table 2): {_percent(report['agreement'])}")
        print(f"    worst loop error {report['constraint_error']['position_m']:.2e} m")
        rails = build("right", subject_path=REPO / "examples" / "subject.toml",
                      formats="osim,moco", out=folder / "rails",
                      options=WriteOptions(wrist_friction="rails")).out_dir  # fmt: skip
        rails_s, _ = _cli("moco", TRIAL, "--model", rails, "-o", folder / "exo_rails")
        per_rail = json.loads((folder / "exo_rails" / "moco.json").read_text())
        print(f"  baseline: the per-rail build (--wrist-friction rails): {rails_s:.1f} s; RMS "
              f"against dynamics with its per-rail law {_percent(per_rail['agreement'])}, "
              f"against Table 2 {_percent(per_rail['agreement_table2'])}")
        assist_s, _ = _assistance(folder, "built-in arm", None)
        if POSE2SIM.is_file():
            _assistance(folder, "Pose2Sim simple", POSE2SIM)
        else:
            print(f"  {POSE2SIM} absent (make human-models): Pose2Sim left out")
    return [
        (f"exo-alone study of the 2 s trial <= {EXO_TARGET_S:g} s ({exo_s:.1f} s)",
         exo_s <= EXO_TARGET_S),
        (f"assistance study over {ASSIST_SECONDS:g} s <= {ASSIST_TARGET_S:g} s "
         f"({assist_s:.1f} s)", assist_s <= ASSIST_TARGET_S),
    ]  # fmt: skip

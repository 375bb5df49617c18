"""``meii-model solve --input/--output`` and ``meii-model motion`` on 5 million rows,
streamed: peak memory and rows per second, measured with ``/usr/bin/time -v`` on the command
itself (a child process: its whole peak resident set, interpreter and libraries included).

Targets: 5,000,000 rows in at most 500 MB peak, at 200,000 rows/s or more. Baselines measured
in the same run: the batch solve of the same poses in memory (no text at all) and a plain
copy of the input file (``cp``: the disk's floor). The machine is described in the output, with
its load average at the start: each command's rate per CPU-second (user + sys) is printed
beside its wall rate, which other load on the machine slows (the target is judged on wall
time).

Run: ``python -m benchmarks streaming``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._timing import print_machine
from meii_model.commands import motion
from meii_model.kinematics.rps import solve_rps

ROWS = int(os.environ.get("MEII_BENCH_STREAM_ROWS", 5_000_000))
TARGET_MB = 500.0
TARGET_RATE = 200_000.0
TIME = "/usr/bin/time"


def _poses(rows: int) -> list[np.ndarray]:
    t = np.arange(rows) / 1000.0
    return [t, 0.4 * np.sin(2 * np.pi * 0.5 * t), 0.3 * np.sin(2 * np.pi * 0.3 * t),
            0.085 + 0.008 * np.sin(2 * np.pi * 0.2 * t)]  # fmt: skip


def _write_csv(path: Path, header: str, columns) -> None:
    with open(path, "wb") as fh:
        fh.write((header + "\n").encode("ascii"))
        for block in motion.format_rows(columns, delimiter=","):
            fh.write(block)


def _timed(args: list[str]) -> tuple[float, float, float]:
    """(wall seconds, CPU seconds (user + sys), peak resident MB) of a command, by
    /usr/bin/time -v."""
    done = subprocess.run([TIME, "-v", *args], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {done.stderr[-2000:]}")
    peak = float(re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr)[1])
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", done.stderr)[1]
    seconds = 0.0
    for part in wall.split(":"):
        seconds = seconds * 60 + float(part)
    cpu = sum(float(re.search(rf"{kind} time \(seconds\): ([\d.]+)", done.stderr)[1])
              for kind in ("User", "System"))  # fmt: skip
    return seconds, cpu, peak / 1024


def _rates(label: str, wall: float, cpu: float, peak: float) -> float:
    """Print a command's wall and CPU rates; the wall rate (what the target judges)."""
    print(f"  {label:<36} {wall:7.2f} s ({ROWS / wall:12,.0f} rows/s wall), "
          f"{cpu:7.2f} CPU s ({ROWS / cpu:12,.0f} rows per CPU-second), peak {peak:.0f} MB")
    return ROWS / wall


def _command() -> list[str]:
    exe = Path(sys.executable).with_name("meii-model")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "meii_model_cli.main"]


def _model(folder: Path) -> Path:
    from meii_model.commands.build import build

    return build("right", out=folder / "model", formats="srdf").out_dir


def run():
    print_machine()
    if not Path(TIME).exists():
        print(f"{TIME} is not installed: no figures")
        return [("/usr/bin/time available", False)]
    print(f"{ROWS:,} rows")
    targets = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        columns = _poses(ROWS)
        poses = tmp / "poses.csv"
        _write_csv(poses, "time,alpha_rad,beta_rad,xc_m", columns)
        start, cpu = time.perf_counter(), time.process_time()
        shutil.copyfile(poses, tmp / "copy.csv")
        copy, copy_cpu = time.perf_counter() - start, time.process_time() - cpu
        (tmp / "copy.csv").unlink()
        start, cpu = time.perf_counter(), time.process_time()
        solve_rps(np.stack(columns[1:], axis=1))
        batch, batch_cpu = time.perf_counter() - start, time.process_time() - cpu
        del columns
        size = poses.stat().st_size / 2**20
        print(f"  baseline: copy of the {size:.0f} MB input   {copy:7.2f} s "
              f"({ROWS / copy:12,.0f} rows/s wall), {copy_cpu:7.2f} CPU s")
        print(f"  baseline: batch solve in memory      {batch:7.2f} s "
              f"({ROWS / batch:12,.0f} rows/s wall), {batch_cpu:7.2f} CPU s "
              f"({ROWS / max(batch_cpu, 1e-9):12,.0f} rows per CPU-second)")
        wall, cpu, peak = _timed([*_command(), "solve", "--input", str(poses), "--output",
                                  str(tmp / "solved.csv")])  # fmt: skip
        rate = _rates("meii-model solve --input/--output", wall, cpu, peak)
        targets += [(f"solve: {ROWS:,} rows in <= {TARGET_MB:.0f} MB peak ({peak:.0f} MB)",
                     peak <= TARGET_MB),
                    (f"solve: >= {TARGET_RATE:,.0f} rows/s ({rate:,.0f} rows/s)",
                     rate >= TARGET_RATE)]  # fmt: skip
        (tmp / "solved.csv").unlink()
        poses.unlink()
        recording = tmp / "rec.csv"
        t = np.arange(ROWS) / 1000.0
        _write_csv(recording, "time,elbow_rad,forearm_rad,alpha_rad,beta_rad,xc_m",
                   [t, -0.75 + 0.6 * np.sin(t), 0.8 * np.sin(0.9 * t),
                    0.4 * np.sin(2 * np.pi * 0.5 * t), 0.3 * np.sin(2 * np.pi * 0.3 * t),
                    0.085 + 0.008 * np.sin(2 * np.pi * 0.2 * t)])  # fmt: skip
        del t
        model = _model(tmp)
        wall, cpu, peak = _timed([*_command(), "motion", str(recording), "--model", str(model),
                                  "-o", str(tmp / "rec.mot")])  # fmt: skip
        rate = _rates("meii-model motion", wall, cpu, peak)
        targets += [(f"motion: {ROWS:,} rows in <= {TARGET_MB:.0f} MB peak ({peak:.0f} MB)",
                     peak <= TARGET_MB),
                    (f"motion: >= {TARGET_RATE:,.0f} rows/s ({rate:,.0f} rows/s)",
                     rate >= TARGET_RATE)]  # fmt: skip
    return targets


if __name__ == "__main__":
    for target, met in run():
        print(("met     " if met else "NOT MET ") + target)

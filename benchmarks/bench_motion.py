"""``meii-model motion`` on a 10-minute recording at 1 kHz (600,000 frames).

Targets: the encoder CSV converts end to end (read, solve, write the .mot)
in under 3 s on a 2-core machine, and in no more than 3x the time of the batch solve alone.
Printed side by side with baselines: numpy's default readers and writers for the text I/O.
Every figure is the best of ``REPEATS`` runs.

Run: ``python -m benchmarks motion``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from benchmarks._timing import best_of, print_machine
from meii_model.commands import motion
from meii_model.kinematics.rps import FORWARD, solve_rps
from meii_model.kinematics.serial_map import serial_from_rps

FRAMES = 600_000
RATE = 1000.0  # Hz
REPEATS = 3
BASELINE_ROWS = 60_000  # np.savetxt and '%' formatting are timed on a tenth, then scaled
TARGET_SECONDS = 3.0
TARGET_RATIO = 3.0


def session(frames: int = FRAMES) -> dict[str, np.ndarray]:
    """Sinusoids over the range of motion, every frame within the rails' travel."""
    t = np.arange(frames) / RATE
    return {
        "time": t,
        "elbow": -0.75 + 0.6 * np.sin(2 * np.pi * 0.25 * t),
        "forearm": 0.8 * np.sin(2 * np.pi * 0.15 * t),
        "alpha": 0.4 * np.sin(2 * np.pi * 0.5 * t),
        "beta": 0.3 * np.sin(2 * np.pi * 0.3 * t),
        "xc": 0.085 + 0.008 * np.sin(2 * np.pi * 0.2 * t),
    }


def _write_csv(path: Path, header: str, columns) -> None:
    with open(path, "wb") as fh:
        fh.write((header + "\n").encode("ascii"))
        for block in motion.format_rows(columns, delimiter=","):
            fh.write(block)


def _no_bar(stage: str, done: int, total: int) -> None:
    """A progress callback that draws nothing: what reporting costs, without a terminal."""


def _build(folder: Path) -> Path:
    from meii_model.commands.build import build

    return build("right", out=folder / "model", formats="osim").out_dir


def run() -> list[tuple[str, bool]]:
    print_machine()
    s = session()
    with tempfile.TemporaryDirectory(prefix="bench_motion_") as tmp:
        tmp = Path(tmp)
        model_dir = _build(tmp)
        info = motion.load_model_info(model_dir)
        inverse = solve_rps(np.stack([s["alpha"], s["beta"], s["xc"]], axis=1))
        assert np.all(inverse.ok), "the benchmark session must stay within the rails' travel"
        rails = inverse.q[:, 3:6]
        encoders = tmp / "session_encoders.csv"
        csv_seconds, _ = best_of(lambda: _write_csv(
            encoders, "time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m",
            [s["time"], s["elbow"], s["forearm"], rails[:, 0], rails[:, 1], rails[:, 2]]), 1)
        anatomical = tmp / "session_anatomical.csv"
        _write_csv(anatomical, "time,elbow_rad,forearm_rad,alpha_rad,beta_rad,xc_m",
                   [s["time"], s["elbow"], s["forearm"], s["alpha"], s["beta"], s["xc"]])
        out = tmp / "session.mot"

        read_seconds, recording = best_of(lambda: motion.read_recording(encoders))
        solve_seconds, solved = best_of(lambda: motion.solve_motion(recording, info))
        sliced_seconds, _ = best_of(lambda: motion.solve_motion(recording, info,
                                                              progress=_no_bar))  # fmt: skip
        raw_seconds, _ = best_of(lambda: serial_from_rps(solve_rps(rails, FORWARD).q))
        write_seconds, _ = best_of(lambda: motion.write_mot(out, recording.time, solved.q,
                                                          info.names))  # fmt: skip
        total_seconds, result = best_of(lambda: motion.convert(encoders, info, out))
        assert result.frames == FRAMES and result.skipped == 0
        anatomical_seconds, _ = best_of(lambda: motion.convert(anatomical, info, out))

        loadtxt_seconds, _ = best_of(lambda: np.loadtxt(encoders, delimiter=",", skiprows=1), 1)
        table = np.column_stack([recording.time, solved.q])
        part = table[:BASELINE_ROWS]
        savetxt_seconds, _ = best_of(lambda: np.savetxt(tmp / "b.txt", part, fmt="%.12g",
                                                      delimiter="\t"), 1)  # fmt: skip
        line = "\t".join(["%.12g"] * table.shape[1]) + "\n"
        percent_seconds, _ = best_of(lambda: (line * BASELINE_ROWS) % tuple(part.ravel()), 1)
        scale = FRAMES / BASELINE_ROWS
        mot_mb = out.stat().st_size / 1e6
        csv_mb = encoders.stat().st_size / 1e6
        error = np.max(np.abs(solved.q[:, 8:17] - serial_from_rps(inverse.q)))

    print(f"{FRAMES} frames at {RATE:g} Hz; encoder CSV {csv_mb:.1f} MB, .mot {mot_mb:.1f} MB "
          f"(19 columns); best of {REPEATS}")
    print(f"{'stage':34s} {'meii-model':>11s} {'baseline':>11s}  baseline is")
    rows = [
        ("read the CSV (600k x 6)", read_seconds, loadtxt_seconds, "np.loadtxt(path)"),
        ("batch solve + checks (600k)", solve_seconds, raw_seconds,
         "one solve_rps + serial_from_rps"),
        ("  with a progress callback", sliced_seconds, None,
         "reported as the solver's chunks finish"),
        ("write the .mot (600k x 19)", write_seconds, savetxt_seconds * scale,
         f"np.savetxt '%.12g' (x{scale:g} of {BASELINE_ROWS})"),
        ("", None, percent_seconds * scale, f"one '%' on a tuple (x{scale:g})"),
        ("end to end: convert() encoders", total_seconds, None, "the target"),
        ("end to end: convert() anatomical", anatomical_seconds, None, "closed-form solve"),
        ("(writing the input CSV)", csv_seconds, None, "not part of the conversion"),
    ]  # fmt: skip
    for label, ours, base, what in rows:
        a = f"{ours:10.3f}s" if ours is not None else " " * 11
        b = f"{base:10.3f}s" if base is not None else " " * 11
        print(f"{label:34s} {a} {b}  {what}")
    ratio = total_seconds / solve_seconds
    print(f"end to end / batch solve = {ratio:.2f} (target <= {TARGET_RATIO:g}: "
          f"{'met' if ratio <= TARGET_RATIO else 'NOT met'}); end to end {total_seconds:.2f} s "
          f"(target < {TARGET_SECONDS:g} s: "
          f"{'met' if total_seconds < TARGET_SECONDS else 'NOT met'})")
    print(f"forward solve vs closed-form inverse, q9..q17: max |difference| {error:.2e}")
    return [
        (f"600,000 frames end to end in < {TARGET_SECONDS:g} s ({total_seconds:.2f} s)",
         total_seconds < TARGET_SECONDS),
        (f"end to end <= {TARGET_RATIO:g}x the batch solve ({ratio:.2f}x)", ratio <= TARGET_RATIO),
    ]  # fmt: skip


if __name__ == "__main__":
    run()

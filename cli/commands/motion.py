"""``meii-model motion``: a recorded session (CSV) to an OpenSim motion file (.mot)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from meii_model.errors import InputError
from meii_model_cli.commands._common import NUMBER, summary

#: Recordings at least this long get a progress bar (when stderr is a terminal).
PROGRESS_MIN_ROWS = 50_000


class _ProgressBars:
    """One click progress bar per stage ("solving", "writing"), on stderr."""

    def __init__(self) -> None:
        self.stage: str | None = None
        self.bar = None
        self.done = 0

    def __call__(self, stage: str, done: int, total: int) -> None:
        if total < PROGRESS_MIN_ROWS:
            return
        if stage != self.stage:
            self.close()
            self.stage, self.done = stage, 0
            self.bar = click.progressbar(length=total, label=f"{stage:8s}", file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(done - self.done)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


@click.command("motion")
@click.argument("input_csv", metavar="INPUT.csv", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--model", "model_dir", required=True, metavar="DIR",
              type=click.Path(path_type=Path),
              help="Build folder of the model (made by meii-model build; holds manifest.json).")
@click.option("-o", "--output", "output", metavar="FILE.mot", type=click.Path(
              dir_okay=False, path_type=Path),
              help="Motion file to write; default: INPUT with the suffix .mot.")
@click.option("--from", "source", type=click.Choice(["encoders", "anatomical"]), default=None,
              help="What the CSV holds: encoders (elbow, forearm in rad or deg; rails "
                   "l1_m, l2_m, l3_m in m) or anatomical (elbow, forearm, alpha, beta in rad "
                   "or deg; xc_m in m). Default: detected from the header.")
@click.option("--skip-bad", is_flag=True,
              help="Leave out bad rows (NaN, time not increasing, pose out of reach, rail "
                   "outside its travel) and report them, instead of stopping at the first.")
@click.option("--states", "states", metavar="FILE.sto", type=click.Path(
              dir_okay=False, path_type=Path),
              help="Also write an OpenSim states file (every coordinate's value and speed) "
                   "and, beside the .mot, an AnalyzeTool setup (BodyKinematics) for it.")
@click.option("--window", type=NUMBER, default=None, metavar="SECONDS",
              help="Savitzky-Golay window of the differentiator that gives --states its "
                   "speeds, in s (default 0.05, as for meii-model dynamics --window).")
def command(input_csv: Path, model_dir: Path, output: Path | None, source: str | None,
            skip_bad: bool, states: Path | None, window: float) -> None:  # fmt: skip
    """Convert a recorded session into an OpenSim motion file of the model's coordinates.

    INPUT.csv has a time column (s) and the joints the robot measures or the anatomical
    coordinates, each column name ending in its unit (_rad, _deg, _m). The .mot file has
    a column per coordinate q1..q18 in SI units (rad, m; inDegrees=no): passive ones at the
    model's settings, the wrist solved for every frame; then, for a build with the wrist
    body (the default), its six auxiliary coordinates (the wrist's RPS variables).
    """
    from meii_model.commands.motion import convert
    from meii_model.commands.motion.derivatives import DEFAULT_WINDOW_SECONDS

    if output is None:
        if str(input_csv) == "-":
            raise InputError("INPUT.csv -: standard input needs -o FILE.mot (or -o -)")
        output = input_csv.with_suffix(".mot")
    bars = _ProgressBars() if sys.stderr.isatty() else None
    try:
        result = convert(input_csv, model_dir, output, source=source, skip_bad=skip_bad,
                         progress=bars, states_path=states,
                         window=DEFAULT_WINDOW_SECONDS if window is None else window)  # fmt: skip
    finally:
        if bars is not None:
            bars.close()
    if result.ignored:
        click.echo(f"ignored columns: {', '.join(result.ignored)}", err=True)
    if result.skipped:
        click.echo(f"skipped {result.skipped} bad rows of {result.rows}:", err=True)
        for bad in result.bad_rows:
            click.echo(f"  {bad}", err=True)
        if result.skipped > len(result.bad_rows):
            click.echo(f"  ... and {result.skipped - len(result.bad_rows)} more", err=True)
    auxiliary = len(result.info.auxiliary)
    counted = f"{len(result.info.names)} coordinates" + (
        f" and {auxiliary} auxiliary" if auxiliary else "")
    summary(f"wrote {result.path}: {result.frames} frames of {counted} "
               f"from {result.source} ({result.info.robot_name})",
               err=str(result.path) == "-")  # fmt: skip
    if states is not None:
        from meii_model.commands.motion.analysis_setup import analysis_paths

        model_file, setup = analysis_paths(result.path)
        summary(f"wrote {states}: every coordinate's value and speed; AnalyzeTool setup "
                   f"{setup} (model {model_file.name})")

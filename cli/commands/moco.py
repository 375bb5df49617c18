"""``meii-model moco``: OpenSim Moco studies of a recording (meii_model.commands.moco)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from meii_model.errors import InputError


class _Progress:
    """One line on stderr, rewritten in place, when stderr is a terminal; nothing otherwise."""

    def __init__(self) -> None:
        self.enabled = sys.stderr.isatty()
        self.width = 0

    def __call__(self, text: str) -> None:
        if not self.enabled:
            return
        line = f"moco: {text}"[:100]
        sys.stderr.write("\r" + line.ljust(self.width))
        sys.stderr.flush()
        self.width = len(line)

    def done(self) -> None:
        if self.enabled and self.width:
            sys.stderr.write("\r" + " " * self.width + "\r")
            sys.stderr.flush()


@click.command("moco")
@click.argument("recording", metavar="RECORDING.csv",
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--model", "model_dir", required=True, metavar="DIR",
              type=click.Path(path_type=Path),
              help="A build folder with the Moco model (meii-model build --formats ...,moco): "
                   "the exo alone; or a coupled folder (meii-model couple): the assistance "
                   "study.")
@click.option("-o", "--output", "out", required=True, metavar="OUT",
              type=click.Path(path_type=Path), help="Output folder (written whole or not at all).")
@click.option("--from", "source", type=click.Choice(["encoders", "anatomical"]), default=None,
              help="What the CSV holds (as for meii-model motion); default: from the header.")
@click.option("--skip-bad", is_flag=True,
              help="Leave out bad rows (as meii-model motion does) instead of stopping.")
@click.option("--human-motion", type=click.Path(dir_okay=False, path_type=Path), default=None,
              metavar="FILE.mot",
              help="Coupled folder only: the person's motion (an OpenSim .mot of the arm's "
                   "coordinates) instead of the recording's mapped through the exo.")
@click.option("--mesh-interval", type=float, default=None, metavar="SECONDS",
              help="Moco's mesh interval in s (default: 0.02 for the exo, 0.05 for the "
                   "assistance study).")
@click.option("--threads", type=click.IntRange(0, 64), default=0, show_default=True,
              help="Threads Moco evaluates the problem with (0: one).")
@click.option("--max-iterations", type=click.IntRange(1, 100000), default=None, metavar="N",
              help="IPOPT's iteration budget (default 500).")
@click.option("--force", is_flag=True, help="Replace a previous study's output folder.")
def command(recording, model_dir, out, source, skip_bad, human_motion, mesh_interval, threads,
            max_iterations, force) -> None:  # fmt: skip
    """Solve a recording with OpenSim Moco (MocoInverse: the kinematics prescribed, the
    wrist's loops as constraints, the motors within their effort limits).

    On a build: the actuator forces that reproduce the recording, OUT/forces.sto in the
    layout of meii-model dynamics, OUT/solution.sto (Moco's), OUT/forces.png (against
    meii-model dynamics) and OUT/moco.json. On a coupled folder: the person's effort with
    the motors off and assisting (OUT/moco.json, OUT/human_torques.png). Exit 1 when the
    motors cannot follow the recording or Moco fails; 2 for bad input.
    """
    from meii_model.commands.moco import run_study

    if mesh_interval is not None and not (0.001 <= mesh_interval <= 1.0):
        raise InputError(f"--mesh-interval {mesh_interval!r}: allowed 0.001 .. 1 s")
    progress = _Progress()
    options = {"source": source, "skip_bad": skip_bad, "force": force,
               "mesh_interval": mesh_interval, "threads": threads,
               "max_iterations": max_iterations,
               "progress": progress if progress.enabled else None}  # fmt: skip
    try:
        kind, target, report = run_study(recording, model_dir, out, human_motion, **options)
    finally:
        progress.done()
    if kind == "exo":
        worst = report["agreement"].get("rms_relative") or {}
        shown = ", ".join(f"{k.rsplit('_', 1)[0]} {v * 100:.2f}%" for k, v in worst.items())
        click.echo(f"wrote {target}: Moco solved {report['input']} in "
                   f"{report['wall_time_s']:.1f} s ({report['mesh']['intervals']} mesh "
                   f"intervals); RMS against meii-model dynamics: {shown or 'n/a'}")
    else:
        click.echo(f"wrote {target}: human effort {report['human_effort_passive_exo']:.4g} "
                   f"with the exo passive, {report['human_effort_active_exo']:.4g} assisted "
                   f"(N^2 m^2); peak motor force {report['exo_peak_force_fraction'] * 100:.1f}% "
                   "of its limit")

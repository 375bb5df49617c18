"""``meii-model dynamics``: closed-chain inverse dynamics of a recording, or one pose."""

from __future__ import annotations

import json
from pathlib import Path

import click

from meii_model.errors import InputError
from meii_model_cli.commands._common import NUMBER, parse_key_floats, summary


@click.command("dynamics")
@click.argument("input_csv", metavar="[INPUT.csv]", required=False,
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--model", "model_dir", required=True, metavar="DIR",
              type=click.Path(path_type=Path),
              help="Build folder of the model (made by meii-model build; holds manifest.json).")
@click.option("-o", "--output", "output", metavar="FILE.sto", type=click.Path(
              dir_okay=False, path_type=Path),
              help="Storage file to write; default: INPUT with the suffix .sto.")
@click.option("--from", "source", type=click.Choice(["encoders", "anatomical"]), default=None,
              help="What the CSV holds (as for meii-model motion); default: from the header.")
@click.option("--skip-bad", is_flag=True,
              help="Leave out bad rows (NaN, time not increasing, pose out of reach, rail "
                   "outside its travel) and report them, instead of stopping at the first.")
@click.option("--window", type=NUMBER, default=None, metavar="SECONDS",
              help="Savitzky-Golay window of the differentiator in s (default 0.05).")
@click.option("--no-friction", is_flag=True, help="Leave Table 2's friction out.")
@click.option("--pose", default=None, metavar="KEY=VALUE,...",
              help="Instead of a recording: one pose, elbow, forearm, alpha, beta in degrees "
                   "and xc in m, e.g. elbow=-45,forearm=30,alpha=10,beta=0,xc=0.095; prints "
                   "M, G, the gravity compensation and the effective inertias.")
@click.option("--json", "as_json", is_flag=True, help="With --pose: print JSON.")
def command(input_csv, model_dir, output, source, skip_bad, window, no_friction, pose,
            as_json) -> None:  # fmt: skip
    """Actuator forces of the closed chain along a recording (an OpenSim .sto laid out like
    InverseDynamicsTool's), or the dynamics at one pose (--pose).

    INPUT.csv is what meii-model motion reads. Velocities and accelerations come from a
    Savitzky-Golay differentiator (local quadratic, --window seconds); the forces are
    M u'' + C u' + G - friction for u = elbow, forearm, rails l1-l3, with the wrist's loops
    closed (unlike InverseDynamicsTool, which ignores the PointConstraints).
    """
    from meii_model.commands import inverse_dynamics as rec
    from meii_model.commands.motion.derivatives import DEFAULT_WINDOW_SECONDS

    if pose is not None:
        if input_csv is not None:
            raise InputError("give either INPUT.csv or --pose, not both")
        from meii_model.commands.render import POSE_KEYS

        values = parse_key_floats(pose, "--pose", POSE_KEYS)
        report = rec.pose_report(rec.model_for_build(model_dir), values)
        click.echo(json.dumps(report, indent=2) if as_json else rec.format_pose_report(report))
        return
    if input_csv is None:
        raise InputError("give INPUT.csv (a recording) or --pose KEY=VALUE,...")
    if as_json:
        raise InputError("--json goes with --pose")
    output = output or input_csv.with_suffix(".sto")
    result = rec.recording_forces(input_csv, model_dir, output, source=source,
                                  skip_bad=skip_bad,
                                  window=DEFAULT_WINDOW_SECONDS if window is None else window,
                                  friction=not no_friction)  # fmt: skip
    motion = result.motion
    if motion.recording.ignored:
        click.echo(f"ignored columns: {', '.join(motion.recording.ignored)}", err=True)
    if result.skipped:
        click.echo(f"skipped {result.skipped} bad rows of {len(motion.recording)}:", err=True)
        for bad in motion.bad_rows():
            click.echo(f"  {bad}", err=True)
        if result.skipped > len(motion.bad_rows()):
            click.echo(f"  ... and {result.skipped - len(motion.bad_rows())} more", err=True)
    summary(f"wrote {result.path}: {result.frames} frames of actuator forces from "
               f"{motion.recording.source} ({motion.info.robot_name}), Savitzky-Golay window "
               f"{result.window:g} s")

"""``meii-model validate``: prove that the files of a build agree (meii_model.validate)."""

from __future__ import annotations

from pathlib import Path

import click

from meii_model.errors import ValidationFailed
from meii_model.validate.sampling import MAX_SAMPLES
from meii_model_cli.commands._common import Count, summary


@click.command(name="validate")
@click.argument("build_dir", metavar="DIR", type=click.Path(path_type=Path, file_okay=False))
@click.option(
    "--samples", type=Count(min=1, max=MAX_SAMPLES), default=200, show_default=True,
    metavar="N",
    help="Number of seeded configurations across the range of motion: passive joints, elbow "
    "and forearm uniform in their ranges (rad, m); wrist alpha, beta uniform in +-30 deg and "
    "xc (m) in its feasible range.",
)  # fmt: skip
@click.option(
    "--seed", type=Count(min=0), default=0, show_default=True, metavar="S",
    help="Seed of numpy's default_rng that draws the configurations (same seed, same report).",
)  # fmt: skip
@click.option(
    "--json", "json_path", type=click.Path(path_type=Path, dir_okay=False), default=None,
    metavar="FILE", help="Where to write the report with every figure (- for standard "
    "output). Default: DIR/validation.json.",
)  # fmt: skip
@click.option(
    "--progress/--no-progress", default=True, show_default=True,
    help="Show a progress bar on stderr while the engines run.",
)  # fmt: skip
def command(build_dir: Path, samples: int, seed: int, json_path: Path | None, progress: bool):
    """Check that every file of the build folder DIR describes the same robot.

    At N seeded configurations, every Table 7 frame's pose (m, rad) is compared between the
    reference kinematics, the URDF (yourdfpy, Pinocchio, MuJoCo), the expanded xacro, the
    .osim (OpenSim) and the MJCF (MuJoCo); then the loop closures, OpenSim's assembler, the
    mass properties against the paper, M(q) and g(q) in every engine, the joint limits,
    names and defaults, the file hashes, for a left build the mirror relation, with an
    MJCF the 1 s passive drop in MuJoCo against OpenSim's simulation of it, and with the
    Moco-ready model that Moco takes it and that it agrees with the .osim. Prints a table
    (worst error vs tolerance) and writes validation.json; exit code 0 when everything
    passes, 1 when anything fails, including an engine (OpenSim, Pinocchio, MuJoCo) that is
    not installed: its checks did not run.

    Example: meii-model validate build/right --samples 500 --seed 1
    """
    from meii_model.validate import validate_build

    report = validate_build(build_dir, samples, seed, progress=progress, json_path=json_path)
    show(report, build_dir)


def show(report, build_dir: Path) -> None:
    """Print the report's table and failures; raise ValidationFailed (exit 1) if any. With
    the report on standard output (``--json -``) the table goes to stderr."""
    err = str(report.json_path) == "-"
    summary(report.table(), err=err)
    if not report.passed:
        summary("failures:", err=err)
        for line in report.failure_lines():
            summary(line, err=err)
    summary(f"report: {report.json_path}", err=err)
    if not report.passed:
        raise ValidationFailed(f"validation of {build_dir} failed: {report.summary()}")

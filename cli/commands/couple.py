"""``meii-model couple``: the exo fitted to a person's arm and joined to it
(meii_model.commands.coupling.couple.couple)."""

from __future__ import annotations

from pathlib import Path

import click

from meii_model.commands.coupling.couple import couple
from meii_model.commands.coupling.couple import summary as couple_summary
from meii_model.robot.model import ARMS
from meii_model_cli.commands._common import NUMBER, Choice, summary


@click.command(name="couple")
@click.option(
    "--human",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    metavar="MODEL.osim|MODEL.xml",
    help="An OpenSim 4.x model or a MuJoCo MJCF model (e.g. MyoSuite's MyoArm) with an arm: "
    "found by its coordinates' names and axes, or named in a --coupling file. Default: the "
    "embedded arm, sized by the [body] table of --config (de Leva 1996).",
)
@click.option("--side", type=Choice(ARMS), default="right", show_default=True,
              help="Which arm wears the exo.")  # fmt: skip
@click.option(
    "--config",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    metavar="SUBJECT.toml",
    help="Subject settings (examples/subject.toml; meii-model example subject prints it): the "
    "neutral wrist, the [body] size; the passive settings are fitted and written to the "
    "output's subject.toml.",
)
@click.option(
    "--coupling",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    metavar="COUPLING.toml",
    help="Coordinate names, reference pose, grip point and cuff stiffness, damping and "
    "positions (docs/coupling.md).",
)
@click.option("--elbow", "elbow_deg", type=NUMBER, default=90.0, show_default=True, metavar="DEG",
              help="The human's elbow flexion at the reference pose, degrees.")  # fmt: skip
@click.option("--counterweight", is_flag=True,
              help="Set the counterweight q7 to balance the forearm and hand about the elbow.")
@click.option("--compatibility", is_flag=True,
              help="Add the kinematic compatibility analysis to coupling.json (a few seconds).")
@click.option("--copy-meshes", is_flag=True,
              help="Copy the human's meshes into the output (Geometry/) instead of referencing "
              "them where the human model has them.")
@click.option("--out", type=click.Path(path_type=Path), default=None, metavar="DIR",
              help="Output folder. Default: build/couple_<side>.")  # fmt: skip
@click.option("--force", is_flag=True, help="Replace an existing output folder (a coupling).")
def command(
    human: Path | None, side: str, config: Path | None, coupling: Path | None, elbow_deg: float,
    counterweight: bool, compatibility: bool, copy_meshes: bool, out: Path | None, force: bool,
) -> None:  # fmt: skip
    """Fit the exo's passive settings to a person's arm and write the coupled model.

    Writes exo_human.osim (exo and arm, cuffs as bushings) or, for an MJCF human,
    exo_human.xml (cuffs as springs, a neutral keyframe), subject.toml (the fitted
    settings: meii-model build --config reproduces the exo), exo/ (that build) and
    coupling.json (misalignment per joint pair, the grip offset, the coordinate mapping).

    Example: meii-model couple --human Model_Pose2Sim_simple.osim --side right --out coupled
    """
    result = couple(human, side, config=config, out=out, coupling=coupling,
                    elbow_deg=elbow_deg, counterweight=counterweight, force=force,
                    compatibility=compatibility, copy_meshes=copy_meshes)  # fmt: skip
    for line in couple_summary(result):
        summary(line)

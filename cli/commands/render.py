"""``meii-model render``: a picture (PNG, JPEG, TIFF or WebP) of a built model at a pose."""

from __future__ import annotations

import re
from pathlib import Path

import click

from meii_model.errors import InputError
from meii_model.files.output import check_output
from meii_model.robot.model import ARMS
from meii_model_cli.commands._common import Choice, output_file, parse_key_floats

_SIZE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")


def parse_size(text: str) -> tuple[int, int]:
    """``"800x600"`` -> (800, 600)."""
    match = _SIZE.match(text)
    if not match:
        raise InputError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 800x600")
    return int(match.group(1)), int(match.group(2))


@click.command(name="render")
@click.argument("directory", metavar="DIR", type=click.Path(path_type=Path))
@click.option(
    "--arm",
    type=Choice(ARMS),
    default=None,
    help="Arm to draw when DIR is not a build folder (e.g. made by meii-model meshes: its "
    "meshes/ are used); with a build folder's manifest.json it must agree with its arm.",
)
@click.option(
    "--pose",
    default="",
    metavar="KEY=VALUE,...",
    help="elbow, forearm, alpha, beta in degrees and xc in m, e.g. "
    "elbow=-45,forearm=30,alpha=10,beta=0,xc=0.095; missing keys: the build's neutral pose.",
)
@click.option(
    "--size",
    "size_text",
    default="800x600",
    show_default=True,
    metavar="WxH",
    help="Picture size in pixels.",
)
@click.option("--frames", is_flag=True, help="Draw the Table 7 frames (x red, y green, z blue).")
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Picture to write, in the format of its suffix: .png, .jpg/.jpeg, .tif/.tiff or "
    ".webp (- for standard output, PNG).",
)
def command(directory, arm, pose, size_text, frames, output):
    """Draw the model built in DIR at a pose into a picture (headless, orthographic).

    The wrist is solved for alpha, beta and xc; passive coordinates stay at the build's
    settings. The view is from the front and above, so the left arm's picture is the right's
    mirror image."""
    from meii_model.commands.render import (
        POSE_KEYS,
        model_for_folder,
        picture_format,
        render_pose,
    )

    values = parse_key_floats(pose, "--pose", POSE_KEYS)
    size = parse_size(size_text)
    picture_format(output)
    if str(output) != "-":
        output_file(output, "-o")
    view = {}
    if (Path(directory) / "coupling.json").is_file():  # meii-model couple's folder
        from meii_model.commands.coupling.picture import (
            arm_overlay,
            azimuth,
            exo_folder,
            human_meshes,
        )

        view = {"overlay": arm_overlay(directory, values), "azimuth": azimuth(directory),
                "extra": human_meshes(directory)}  # fmt: skip
        directory = exo_folder(directory)
    folder = Path(directory)
    inputs = [folder / "manifest.json", *sorted((folder / "meshes").glob("*.stl"))]
    check_output(output, "-o", inputs=inputs)
    model, mesh_dir = model_for_folder(directory, arm)
    render_pose(model, values, output, size=size, show_frames=frames, mesh_dir=mesh_dir,
                inputs=tuple(inputs), **view)  # fmt: skip
    click.echo(f"{model.robot_name} -> {output}", err=str(output) == "-")

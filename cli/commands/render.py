"""``meii-model render``: a picture (PNG, JPEG, TIFF or WebP) of a built model at a pose."""

from __future__ import annotations

import os
import re
from pathlib import Path

import click

from meii_model.errors import InputError, shown
from meii_model.files.output import check_output
from meii_model.robot.model import ARMS
from meii_model_cli.commands._common import Choice, output_file, parse_key_floats, summary

_SIZE = re.compile(r"^\s*([0-9]+)\s*[xX]\s*([0-9]+)\s*$")
#: Digits a side may have: more is beyond any picture (and int() of 5,000 digits raises).
_SIDE_DIGITS = 6


def parse_size(text: str) -> tuple[int, int]:
    """``"800x600"`` -> (800, 600): ASCII digits only, each side at most six of them (the
    range itself is checked by the renderer)."""
    match = _SIZE.match(text)
    if not match:
        raise InputError(f"--size {shown(text)}: expected WIDTHxHEIGHT in pixels (digits "
                         "0-9), e.g. 800x600")  # fmt: skip
    sides = match.group(1, 2)
    if any(len(side.lstrip("0")) > _SIDE_DIGITS for side in sides):
        from meii_model.commands.render import SIZE_LIMITS

        lo, hi = SIZE_LIMITS
        raise InputError(f"--size {shown(text)}: each side must be {lo} .. {hi} pixels")
    return int(sides[0]), int(sides[1])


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
    view, given = {}, Path(directory)
    if os.path.lexists(given / "coupling.json"):  # meii-model couple's folder
        from meii_model.commands.coupling.picture import (
            arm_overlay,
            azimuth,
            exo_folder,
            human_meshes,
            read_report,
        )

        read_report(given)  # first the report, bounded, then exo/ (never through a link)
        directory = exo_folder(given)
        view = {"overlay": arm_overlay(given, values), "azimuth": azimuth(given),
                "extra": human_meshes(given)}  # fmt: skip
    folder = Path(directory)
    inputs = [folder / "manifest.json"]
    model, mesh_dir = model_for_folder(directory, arm)
    check_output(output, "-o", inputs=inputs, folders=[given])  # before the drawing
    render_pose(model, values, output, size=size, show_frames=frames, mesh_dir=mesh_dir,
                inputs=tuple(inputs), folder=given, **view)  # fmt: skip
    summary(f"{model.robot_name} -> {output}", err=str(output) == "-")

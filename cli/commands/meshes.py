"""``meii-model meshes``: regenerate the link meshes of both arms from the paper's dimensions."""

from __future__ import annotations

from pathlib import Path

import click

from meii_model.commands.meshes import write_arm_meshes
from meii_model.files.resources import require_checkout
from meii_model.robot.meshes import committed_mesh_dir
from meii_model_cli.commands._common import output_folder, summary


@click.command(name="meshes")
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Folder to write into, one subfolder per arm (right/, left/); "
    "default: the source checkout's meshes/ (the committed meshes); required when meii-model "
    "is installed (it never writes into its installed package). Lengths in the STL are metres.",
)
@click.option(
    "--force",
    is_flag=True,
    help="With --out: replace existing files of the mesh names whose content differs (by "
    "default they are kept and the command refuses).",
)
def command(out: Path | None, force: bool) -> None:
    """Write every body's visual and collision mesh (binary STL) for the right and left arm.

    Each file is written to a temporary file and renamed into place. In a folder given with
    --out, a file of a mesh's name that holds other bytes (not what this command writes) is
    not replaced without --force; no other file is touched."""
    if out is None:  # never into an installed package: its meshes/ is a checkout's only
        require_checkout("meii-model meshes without --out")
    root = output_folder(out, "--out") if out is not None else committed_mesh_dir("right").parent
    for _arm, folder, count in write_arm_meshes(root, keep=out is not None and not force):
        summary(f"{count} meshes -> {folder}")

"""``meii-model meshes``: regenerate the link meshes of both arms from the paper's dimensions."""

from __future__ import annotations

from pathlib import Path

import click

from meii_model.resources import require_checkout
from meii_model_cli.commands._common import output_folder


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
def command(out: Path | None) -> None:
    """Write every body's visual and collision mesh (binary STL) for the right and left arm."""
    if out is None:  # checked before trimesh is imported: a refusal is immediate
        require_checkout("meii-model meshes without --out")
    from meii_model.meshes import committed_mesh_dir, write_meshes
    from meii_model.model import ARMS, build_model

    root = committed_mesh_dir("right").parent if out is None else output_folder(out, "--out")
    for arm in ARMS:
        written = write_meshes(build_model(arm), root / arm)
        click.echo(f"{len(written)} meshes -> {root / arm}")

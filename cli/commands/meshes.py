"""``meii-model meshes``: regenerate the link meshes of both arms from the paper's dimensions."""

from __future__ import annotations

from pathlib import Path

import click

from meii_model.errors import InputError
from meii_model.files.output import atomic_write, check_output
from meii_model.files.resources import require_checkout
from meii_model.robot.meshes import committed_mesh_dir, generate_meshes, stl_bytes
from meii_model.robot.model import ARMS, build_model
from meii_model_cli.commands._common import output_folder

#: The most conflicting file names a refusal lists.
SHOWN = 5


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
    plans = {}
    for arm in ARMS:
        folder = root / arm
        plans[arm] = {folder / name: stl_bytes(mesh)
                      for name, mesh in generate_meshes(build_model(arm)).items()}  # fmt: skip
    conflicts = []
    for files in plans.values():
        for path, data in files.items():
            if path.parent.exists():
                check_output(path, "--out")
            if out is not None and not force and path.is_file() and path.read_bytes() != data:
                conflicts.append(str(path))
    if conflicts:
        more = f" and {len(conflicts) - SHOWN} more" if len(conflicts) > SHOWN else ""
        raise InputError(f"--out {out}: {', '.join(conflicts[:SHOWN])}{more} already exist with "
                         "other content; not replacing them (pass --force)")  # fmt: skip
    for arm, files in plans.items():
        folder = root / arm
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--out {folder}: cannot create it ({exc.strerror})") from None
        for path, data in files.items():
            atomic_write(path, data, "--out")
        click.echo(f"{len(files)} meshes -> {folder}")

"""``meii-model build``: write one arm's model files into a folder.

The work is :func:`meii_model.commands.build.build`.
"""

from __future__ import annotations

from pathlib import Path

import click

from meii_model.commands.build import build, default_up
from meii_model.errors import InputError
from meii_model.robot.model import ARMS
from meii_model.validate.sampling import MAX_SAMPLES
from meii_model.writers import (
    ALL_FORMATS,
    DEFAULT_FORMATS,
    MESH_URIS,
    WriteOptions,
    parse_formats,
)
from meii_model.writers._format import DEFAULT_PACKAGE, UP_AXES, WRIST_FRICTION
from meii_model_cli.commands._common import Choice, Count, summary

_DEFAULTS = WriteOptions()


class FormatList(click.ParamType):
    """A comma-separated list of formats, each one of ``ALL_FORMATS`` (shown in the help and
    offered by shell completion)."""

    name = "LIST"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        return parse_formats(value)

    def shell_complete(self, ctx, param, incomplete):
        from click.shell_completion import CompletionItem

        done, _, last = incomplete.rpartition(",")
        prefix = f"{done}," if done else ""
        return [CompletionItem(prefix + name) for name in ALL_FORMATS if name.startswith(last)]


@click.command(name="build")
@click.option(
    "--arm",
    type=Choice(ARMS),
    default="right",
    show_default=True,
    help="Which arm the exoskeleton is set up for; the left is the mirror image of the right "
    "through the sagittal plane z = 0 of frame 0.",
)
@click.option(
    "--config",
    "config",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    metavar="SUBJECT.toml",
    help="Subject settings: passive joints and neutral pose, keys with their unit in the name "
    "(_deg, _m); see examples/subject.toml (meii-model example subject prints it). Default: all "
    "passive joints at 0, the neutral pose.",
)
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=None,
    metavar="DIR",
    help="Output folder. Default: build/<arm>. It must not exist unless --force is given.",
)
@click.option(
    "--formats",
    type=FormatList(),
    default=",".join(DEFAULT_FORMATS),
    show_default=True,
    help=f"Comma-separated formats to write, from {', '.join(ALL_FORMATS)}; ros2 writes the "
    "ROS 2 description package meii_exo_<arm>_description/ (or --package-name; z-up unless "
    "--up y; docs/ros.md). meshes/ and "
    "manifest.json are always written (meshes only when a format uses them).",
)
@click.option(
    "--mesh-uri",
    type=Choice(MESH_URIS),
    default=_DEFAULTS.mesh_uri,
    show_default=True,
    help="How the files refer to meshes: 'relative' (meshes/<file>, beside the file) or "
    "'package' (package://NAME/meshes/<arm>/<file>, for ROS; each arm's meshes in "
    "meshes/<arm>/, so that both arms fit in one package).",
)
@click.option(
    "--package-name",
    default=None,
    metavar="NAME",
    help="ROS package name: of the ros2 format's package (default meii_exo_<arm>_description) "
    f"and of the URIs of --mesh-uri package (default {DEFAULT_PACKAGE}).",
)
@click.option(
    "--mesh-dir",
    type=click.Path(path_type=Path, file_okay=False),
    default=None,
    metavar="DIR",
    help="Use your own meshes from DIR (<link>.stl and <link>_collision.stl, in metres, in "
    "each body's frame): each file replaces the generated mesh of its name; the bodies you "
    "give no file for keep the meshes generated from the paper's dimensions.",
)
@click.option(
    "--up",
    type=Choice(UP_AXES),
    default=None,
    help="Up axis of the URDF and the MJCF: 'y' (frame 0 as the paper and OpenSim have it) or "
    "'z' (rooted in a frame turned so that +z is up, REP-103). Default: z when --formats has "
    "ros2 (ROS is z-up), else y. The .osim stays y-up.",
)
@click.option(
    "--wrist-friction",
    type=Choice(WRIST_FRICTION),
    default=_DEFAULTS.wrist_friction,
    show_default=True,
    help="Where the .osim and the MJCF carry Table 2's wrist friction (about alpha and beta): "
    "'exact', on an auxiliary body welded to the ring whose six coordinates are the RPS "
    "variables (marked auxiliary in the manifest), or 'rails', one per-rail law (the "
    "URDF's, in every file) with the 18 coordinates of Table 6 only (docs/opensim.md says "
    "what it misses).",
)
@click.option("--force", is_flag=True, help="Replace an existing output folder (a previous build).")
@click.option(
    "--human",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    metavar="MODEL.osim",
    help="Fit the exo to this OpenSim human model and write the coupled model instead: the "
    "same as meii-model couple --human MODEL.osim --side ARM (docs/coupling.md); only --arm, "
    "--config, --out and --force go with it.",
)
@click.option(
    "--validate",
    "do_validate",
    is_flag=True,
    help="Validate the built folder afterwards (as meii-model validate); exit code 1 on failure.",
)
@click.option(
    "--samples",
    type=Count(min=1, max=MAX_SAMPLES),
    default=200,
    show_default=True,
    metavar="N",
    help="Number of seeded configurations --validate checks (seed 0), as meii-model validate.",
)
def command(
    arm: str, config: Path | None, out: Path | None, formats: tuple[str, ...], mesh_uri: str,
    package_name: str | None, mesh_dir: Path | None, up: str | None, wrist_friction: str,
    force: bool, human: Path | None, do_validate: bool, samples: int,
) -> None:  # fmt: skip
    """Write the model of one arm: URDF, xacro, SRDF, OpenSim .osim, MuJoCo MJCF, meshes and a
    manifest.

    Lengths are in metres and angles in radians inside the files; the subject file gives
    angles in degrees where a key ends in _deg. The build is atomic (a failed build leaves
    nothing behind) and reproducible (the same inputs give byte-identical files).

    Example: meii-model build --arm left --config subject.toml --out build/left --force
    """
    if human is not None:
        from meii_model.commands.coupling.couple import couple
        from meii_model.commands.coupling.couple import summary as couple_summary

        _refuse_options_couple_ignores()

        for line in couple_summary(couple(human, arm, config=config, out=out, force=force)):
            summary(line)
        return
    if package_name is not None and mesh_uri != "package" and "ros2" not in formats:
        raise InputError(f"--package-name {package_name}: goes with --formats ...,ros2 (the "
                         "package's name) or --mesh-uri package (the URIs' package)")
    options = WriteOptions(mesh_uri=mesh_uri, package_name=package_name,
                           up=up or default_up(formats),
                           wrist_friction=wrist_friction)  # fmt: skip
    result = build(
        arm, subject_path=config, out=out,
        formats=formats, options=options, mesh_dir=mesh_dir, force=force,
    )  # fmt: skip
    mesh_folder = result.out_dir / options.mesh_dir
    meshes = [f for f in result.files if mesh_folder in f.parents]
    folders: dict[str, int] = {}  # other folders (the ROS 2 package): one line each
    summary(f"built the {arm} arm into {result.out_dir}:")
    for path in result.files:
        relative = path.relative_to(result.out_dir)
        if path in meshes:
            continue
        if len(relative.parts) > 1:
            folders[relative.parts[0]] = folders.get(relative.parts[0], 0) + 1
        else:
            summary(f"  {relative}")
    if meshes:
        summary(f"  {options.mesh_dir}/ ({len(meshes)} meshes)")
    for folder, count in folders.items():
        summary(f"  {folder}/ ({count} files)")
    if do_validate:
        from meii_model.validate import validate_build
        from meii_model_cli.commands.validate import show

        show(validate_build(result.out_dir, samples, seed=0, progress=True), result.out_dir)


#: build's options that a coupling (--human) does not take: its exo/ is a default build.
_NOT_WITH_HUMAN = ("formats", "mesh_uri", "package_name", "mesh_dir", "up", "wrist_friction",
                   "do_validate", "samples")  # fmt: skip


def _refuse_options_couple_ignores() -> None:
    """One line naming the first option given with --human that the coupling would ignore."""
    ctx = click.get_current_context()
    for param in ctx.command.params:
        if param.name in _NOT_WITH_HUMAN and \
                ctx.get_parameter_source(param.name) is not click.core.ParameterSource.DEFAULT:
            raise InputError(f"{param.opts[0]}: does not go with --human (the coupling's exo/ is a "
                             "build of the default formats and options; validate it with "
                             "meii-model validate OUT/exo)")  # fmt: skip

"""Build one arm's model files into a folder, atomically and reproducibly.

:func:`build` loads the subject's settings, builds the :class:`~meii_model.robot.model.RobotModel`
for the arm, runs the writers of the requested formats and the mesh writer into a temporary
folder beside the target, writes ``manifest.json`` last (it hashes every other file) and only
then moves the folder into place. Any failure removes the temporary folder: a failed build
leaves neither an output folder nor stray files, and with ``force`` the previous build stays
untouched until the new one is complete.

Nothing in the output depends on the time, the output path or the machine: the same inputs
give byte-identical files (tests/commands/test_build.py).
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path

from meii_model.errors import InputError
from meii_model.files import output_folder
from meii_model.files.output_folder import checkpoint
from meii_model.robot.model import RobotModel, build_model, check_arm
from meii_model.robot.subject import load_subject
from meii_model.writers import (
    DEFAULT_FORMATS,
    FORMATS,
    MESH_FORMATS,
    MESH_URIS,
    WriteOptions,
    parse_formats,
)
from meii_model.writers import manifest as manifest_writer
from meii_model.writers._format import UP_AXES, WRIST_FRICTION

DEFAULT_OPTIONS = WriteOptions()
#: A ROS package name (REP 144): lower case letters, digits and underscores, a letter first.
_PACKAGE_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
#: One path component of the mesh folder.
_FOLDER_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class BuildResult:
    """A finished build: its folder, every file in it (sorted) and the manifest written."""

    out_dir: Path
    files: tuple[Path, ...]
    manifest: dict


def default_out(arm: str) -> Path:
    """``build/<arm>`` (relative to the working directory)."""
    return Path("build") / arm


def default_up(formats: Iterable[str]) -> str:
    """The up axis when none is asked for: "z" (REP-103) when the ROS 2 package is among
    ``formats``, else "y" (frame 0 as the paper and OpenSim have it)."""
    return "z" if "ros2" in parse_formats(formats) else "y"


def check_options(options: WriteOptions) -> None:
    """Reject mesh URI settings that no file could use."""
    if options.mesh_uri not in MESH_URIS:
        raise InputError(
            f"--mesh-uri {options.mesh_uri!r}: allowed values are {', '.join(MESH_URIS)}"
        )
    if options.package_name is not None and not _PACKAGE_NAME.match(options.package_name):
        raise InputError(
            f"--package-name {options.package_name!r}: a ROS package name is lower case "
            "letters, digits and underscores, starting with a letter"
        )
    if not _FOLDER_NAME.match(options.mesh_dir) or options.mesh_dir in (".", ".."):
        raise InputError(f"mesh folder {options.mesh_dir!r}: must be a single folder name")
    if options.up not in UP_AXES:
        raise InputError(f"--up {options.up!r}: allowed values are {', '.join(UP_AXES)}")
    if options.wrist_friction not in WRIST_FRICTION:
        raise InputError(f"--wrist-friction {options.wrist_friction!r}: allowed values are "
                         f"{', '.join(WRIST_FRICTION)}")  # fmt: skip


def arm_options(options: WriteOptions, arm: str) -> WriteOptions:
    """``--mesh-uri package``: each arm's meshes in ``meshes/<arm>``, so that the two arms'
    files can live in one ROS package (their meshes are mirror images under the same names)."""
    if options.mesh_uri == "package":
        return replace(options, mesh_dir=f"{options.mesh_dir}/{arm}")
    return options


def _make_parents(parent: Path) -> list[Path]:
    """Create the missing ancestors of the target; return them, deepest first."""
    missing = []
    for folder in (parent, *parent.parents):
        if folder.exists():
            break
        missing.append(folder)
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create the folder {parent} ({exc.strerror})") from None
    if not parent.is_dir():
        raise InputError(f"--out: {parent} is not a folder")
    return missing


def _check_apart(target: Path, mesh_dir: Path) -> None:
    """``--out`` and ``--mesh-dir`` must not hold one another: an input folder is never
    written into, and a build replaced with ``--force`` must not take its input with it."""
    from meii_model.files.output import inside_folder

    if inside_folder(target, mesh_dir) or inside_folder(mesh_dir, target):
        raise InputError(f"--out {target}: overlaps the input folder --mesh-dir {mesh_dir}; "
                         "an input folder is never written into: build elsewhere")  # fmt: skip


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            break




def _write_formats(
    model: RobotModel, work: Path, formats: tuple[str, ...], options: WriteOptions,
    mesh_dir: Path | None,
) -> list[Path]:  # fmt: skip
    written: list[Path] = []
    for name in formats:
        writer = FORMATS[name]
        extra = {"mesh_dir": mesh_dir} if getattr(writer, "TAKES_MESH_DIR", False) else {}
        written += writer.write(model, work, options, **extra)
    if MESH_FORMATS.intersection(formats):
        from meii_model.robot import meshes  # trimesh: imported only when meshes are written

        mesh_out = work / options.mesh_dir
        mesh_out.mkdir(parents=True)
        written += meshes.write_meshes(model, mesh_out, mesh_dir)
    return written


def _relative_files(work: Path, written: list[Path]) -> list[Path]:
    """The written files relative to ``work``; each must exist inside it."""
    relative = set()
    for path in written:
        full = Path(path) if Path(path).is_absolute() else work / path
        if not full.is_file():
            raise RuntimeError(f"a writer reported {path} but did not write it")
        relative.add(full.resolve().relative_to(work.resolve()))
    return sorted(relative)


def build(
    arm: str = "right",
    subject_path: str | Path | None = None,
    out: str | Path | None = None,
    formats: str | Iterable[str] = DEFAULT_FORMATS,
    options: WriteOptions | None = None,
    mesh_dir: str | Path | None = None,
    force: bool = False,
) -> BuildResult:
    """Write ``arm``'s model (subject settings from the TOML file ``subject_path``) in the
    chosen ``formats`` with ``meshes/`` and ``manifest.json`` into ``out`` (default
    ``build/<arm>``). An existing ``out`` is replaced only with ``force``. ``options``: how
    the files refer to meshes and which way is up (default: relative meshes, up as
    :func:`default_up`). ``mesh_dir``: a folder of the user's own meshes (``<link>.stl``,
    ``<link>_collision.stl``) to use instead of the generated ones, body by body."""
    check_arm(arm)
    chosen = parse_formats(formats)
    if options is None:
        options = replace(DEFAULT_OPTIONS, up=default_up(chosen))
    check_options(options)
    options = arm_options(options, arm)
    mesh_dir = None if mesh_dir is None else Path(mesh_dir)
    if mesh_dir is not None and not mesh_dir.is_dir():
        raise InputError(f"--mesh-dir {mesh_dir}: not found or not a folder")
    model = build_model(arm, load_subject(subject_path))
    # abspath, not resolve: "build/../x" is "x", and a symlinked parent stays as named.
    target = Path(os.path.abspath(default_out(arm) if out is None else out))
    if mesh_dir is not None:
        _check_apart(target, mesh_dir)
    created = _make_parents(target.parent)
    try:
        with output_folder.build_lock(target):
            checkpoint("locked")
            output_folder.recover(target)
            checkpoint("recovered")
            output_folder.check_target(target, force)
            work = output_folder.new_work_folder(target)
            try:  # from here on, any failure or interruption removes the work folder
                checkpoint("work-created")
                written = _write_formats(model, work, chosen, options, mesh_dir)
                checkpoint("formats-written")
                relative = _relative_files(work, written)
                manifest_writer.write(model, work, options, files=relative)
                checkpoint("manifest-written")
                data = manifest_writer.read_manifest(work)
                output_folder.move_into_place(work, target, replace=force)
            except BaseException:
                shutil.rmtree(work, ignore_errors=True)
                raise
    except OSError as exc:
        _remove_empty(created)
        reason = exc.strerror or " ".join(str(exc).split())
        raise InputError(f"--out {target}: cannot write the build ({reason})") from None
    except BaseException:
        _remove_empty(created)
        raise
    files = tuple(sorted(target / rel for rel in [*relative, Path(manifest_writer.MANIFEST_NAME)]))
    return BuildResult(out_dir=target, files=files, manifest=data)


__all__ = ["BuildResult", "build", "default_out", "default_up"]

"""A built folder, as every command reads it: :class:`BuildFolder`.

``meii-model build`` writes a folder of format files, ``meshes/`` and ``manifest.json``
(:mod:`meii_model.writers.manifest`). Everything that reads such a folder (validate, render,
motion, and every later command) opens it with :meth:`BuildFolder.open`, which checks the
manifest once, and then asks it for what it needs: its :attr:`~BuildFolder.arm`, the
:attr:`~BuildFolder.model` it was written from, its :attr:`~BuildFolder.coordinates`, the
file of a role (:meth:`~BuildFolder.file`) or its meshes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from meii_model.errors import InputError
from meii_model.robot.model import CoordinateSpec, RobotModel
from meii_model.writers import FORMATS
from meii_model.writers.manifest import (
    MANIFEST_NAME,
    MESH_ROLE_PREFIX,
    file_sha256,
    model_from_manifest,
    read_manifest,
)
from meii_model.writers.manifest_check import inside

#: The keys a manifest's coordinate entry must hold (the others have defaults).
COORDINATE_KEYS = ("q", "osim_coordinate", "type", "range [lo, hi]", "default", "role")


@dataclass(frozen=True, eq=False)
class BuildFolder:
    """A folder made by ``meii-model build``: its ``path`` and its parsed ``manifest``."""

    path: Path
    manifest: dict

    @classmethod
    def open(cls, path: str | Path) -> BuildFolder:
        """The build folder ``path`` (or the folder of a ``manifest.json`` given directly);
        InputError when it is not a folder, has no manifest or an invalid one."""
        path = Path(path)
        if path.name == MANIFEST_NAME and path.is_file():
            path = path.parent
        return cls(path, read_manifest(path))

    @staticmethod
    def is_build(path: str | Path) -> bool:
        """Whether ``path`` holds a manifest (without reading it)."""
        return (Path(path) / MANIFEST_NAME).is_file()

    @property
    def manifest_path(self) -> Path:
        return self.path / MANIFEST_NAME

    @property
    def arm(self) -> str:
        return self.manifest["arm"]

    @property
    def robot_name(self) -> str | None:
        return self.manifest.get("robot_name")

    @functools.cached_property
    def model(self) -> RobotModel:
        """The model the folder was written from, rebuilt from the manifest's arm and subject
        (:func:`~meii_model.writers.manifest.model_from_manifest`)."""
        return model_from_manifest(self.manifest)

    @property
    def files(self) -> dict[str, Path]:
        """role -> full path of every file the manifest lists."""
        return {role: self.path / entry["path"] for role, entry in self.manifest["files"].items()}

    def has(self, role: str) -> bool:
        return role in self.manifest["files"]

    def file(self, role: str) -> Path:
        """The full path of the file of ``role`` ("urdf", "osim", "mesh:<file>", ...)."""
        entry = self.manifest["files"].get(role)
        if entry is None:
            files = self.manifest["files"]
            held = ", ".join(r for r in files if not r.startswith(MESH_ROLE_PREFIX))
            raise InputError(f"{self.path}: the build holds no {role} file (it has: {held})")
        return self.path / entry["path"]

    @property
    def format_files(self) -> dict[str, str]:
        """format role -> path relative to the folder, for the formats of the registry."""
        return {role: str(entry["path"]) for role, entry in self.manifest["files"].items()
                if role in FORMATS}  # fmt: skip

    @property
    def meshes(self) -> dict[str, Path]:
        """mesh file name -> full path."""
        return {role.removeprefix(MESH_ROLE_PREFIX): path for role, path in self.files.items()
                if role.startswith(MESH_ROLE_PREFIX)}  # fmt: skip

    @property
    def mesh_dir(self) -> Path | None:
        """The folder of the meshes, or None when the build has none."""
        meshes = sorted(self.meshes.values())
        return meshes[0].parent if meshes else None

    @functools.cached_property
    def coordinates(self) -> tuple[CoordinateSpec, ...]:
        """The coordinates the manifest records, sorted by q (named as the OpenSim
        coordinate: a column of a .mot file); InputError for an entry that lacks a key."""
        entries = self.manifest["coordinates"]
        if not isinstance(entries, list):
            raise InputError(
                f"{self.manifest_path}: 'coordinates' is not a list (q1..q18 expected)"
            )
        return tuple(sorted((self._coordinate(e) for e in entries), key=lambda c: c.q))

    @functools.cached_property
    def auxiliary_coordinates(self) -> tuple[str, ...]:
        """The names of the auxiliary coordinates the manifest records (the wrist body's,
        ``physics.WRIST_COORDINATES`` order; empty for a build without it)."""
        entries = self.manifest.get("auxiliary_coordinates", [])
        if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
            raise InputError(f"{self.manifest_path}: 'auxiliary_coordinates' is not a list")
        return tuple(str(e.get("osim_coordinate", e.get("name"))) for e in entries)

    def _coordinate(self, entry) -> CoordinateSpec:
        q = entry.get("q", "?") if isinstance(entry, dict) else "?"
        try:
            lower, upper = (float(v) for v in entry["range"])
            return CoordinateSpec(
                name=str(entry["osim_coordinate"]), q=int(entry["q"]), kind=str(entry["type"]),
                role=str(entry["role"]), lower=lower, upper=upper,
                default=float(entry["default"]), effort=float(entry.get("effort", 0.0)),
                velocity=float(entry.get("velocity", 0.0)),
                damping=float(entry.get("damping", 0.0)),
                friction=float(entry.get("friction", 0.0)),
                description=str(entry.get("description", "")),
            )  # fmt: skip
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"{self.manifest_path}: coordinate q{q}: {exc!r} (each needs "
                f"{', '.join(COORDINATE_KEYS)})"
            ) from None


def check_listed_meshes(directory: Path, manifest: dict, prefix: str) -> None:
    """Every mesh the manifest lists has its recorded SHA-256.

    A mesh of the other arm, or an edited one, is refused before it is drawn.
    """
    for role, entry in sorted(manifest["files"].items()):
        if not role.startswith(prefix):
            continue
        path = inside(Path(directory), entry["path"], f"files.{role}")
        if not path.is_file():
            raise InputError(f"{path}: listed in the manifest but missing; rebuild the folder")
        if file_sha256(path) != entry["sha256"]:
            raise InputError(f"{path}: differs from the mesh the build wrote (SHA-256 of "
                             "manifest.json); rebuild the folder")  # fmt: skip


__all__ = ["BuildFolder", "check_listed_meshes"]

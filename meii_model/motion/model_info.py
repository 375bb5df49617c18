"""The model a motion is for: what a build folder's ``manifest.json`` says about its
coordinates q1..q18 (Table 6), or a :class:`~meii_model.model.RobotModel` in memory."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATES, Coordinate


@dataclass(frozen=True)
class CoordinateInfo:
    """One coordinate of the built model (Table 6), SI units."""

    q: int
    name: str  # the model's (OpenSim's) name: a column of the .mot file
    kind: str  # "revolute" or "prismatic"
    role: str  # "passive", "actuated" or "dependent"
    lower: float
    upper: float
    default: float

    @property
    def unit(self) -> str:
        """SI unit of the value, "rad" or "m": :attr:`Coordinate.unit` of its kind."""
        return Coordinate(self.q, self.name, self.kind, self.role, "").unit


@dataclass(frozen=True)
class ModelInfo:
    """The coordinates q1..q18 of a built model, and where they came from."""

    coordinates: tuple[CoordinateInfo, ...]
    arm: str | None = None
    robot_name: str | None = None
    source: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)

    @property
    def defaults(self) -> np.ndarray:
        return np.array([c.default for c in self.coordinates])

    @property
    def lower(self) -> np.ndarray:
        return np.array([c.lower for c in self.coordinates])

    @property
    def upper(self) -> np.ndarray:
        return np.array([c.upper for c in self.coordinates])


def model_info(model) -> ModelInfo:
    """The :class:`ModelInfo` of a :class:`~meii_model.model.RobotModel` (no files needed)."""
    coords = tuple(
        CoordinateInfo(c.q, c.name, c.kind, c.role, c.lower, c.upper, c.default)
        for c in model.coordinates
    )
    return _checked(ModelInfo(coords, model.arm, model.robot_name, "model"))


def load_model_info(path: str | Path) -> ModelInfo:
    """The coordinates of a build folder (or of its ``manifest.json`` given directly), read
    with :func:`meii_model.writers.manifest.read_manifest`."""
    from meii_model.writers.manifest import MANIFEST_NAME, read_manifest

    path = Path(path)
    folder = path.parent if path.name == MANIFEST_NAME and path.is_file() else path
    try:
        data = read_manifest(folder)
    except InputError as exc:
        raise InputError(f"--model {exc}") from None
    manifest = folder / MANIFEST_NAME
    entries = data["coordinates"]
    if not isinstance(entries, list):
        raise InputError(f"--model {manifest}: 'coordinates' is not a list (q1..q18 expected)")
    coords = tuple(sorted((_coordinate_entry(e, manifest) for e in entries), key=lambda c: c.q))
    return _checked(ModelInfo(coords, data["arm"], data.get("robot_name"), str(manifest)))


def _coordinate_entry(entry, manifest: Path) -> CoordinateInfo:
    q = entry.get("q", "?") if isinstance(entry, dict) else "?"
    where = f"--model {manifest}: coordinate q{q}"
    try:
        lower, upper = (float(v) for v in entry["range"])
        return CoordinateInfo(
            q=int(entry["q"]), name=str(entry["osim_coordinate"]), kind=str(entry["type"]),
            role=str(entry["role"]), lower=lower, upper=upper, default=float(entry["default"]),
        )  # fmt: skip
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"{where}: {exc!r} (each needs q, osim_coordinate, type, range [lo, hi], default, "
            "role)"
        ) from None


def _checked(info: ModelInfo) -> ModelInfo:
    """The motion fills coordinates by the paper's indices: the model must agree (Table 6)."""
    where = f"--model {info.source}" if info.source != "model" else "model"
    qs = [c.q for c in info.coordinates]
    if qs != list(range(1, 19)):
        raise InputError(f"{where}: coordinates q = {qs}; expected q1..q18 once each")
    for coord, paper in zip(info.coordinates, COORDINATES, strict=True):
        if (coord.kind, coord.role) != (paper.kind, paper.role):
            raise InputError(
                f"{where}: q{coord.q} {coord.name} is {coord.role} {coord.kind}; "
                f"Table 6 has q{paper.q} {paper.role} {paper.kind}"
            )
        values = (coord.lower, coord.upper, coord.default)
        if not all(map(math.isfinite, values)) or not coord.lower <= coord.default <= coord.upper:
            raise InputError(
                f"{where}: q{coord.q} {coord.name}: range [{coord.lower}, {coord.upper}] and "
                f"default {coord.default} must be finite with lower <= default <= upper"
            )
    if len(set(info.names)) != 18:
        raise InputError(f"{where}: coordinate names repeat: {', '.join(info.names)}")
    return info

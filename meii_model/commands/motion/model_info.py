"""The model a motion is for: the coordinates q1..q18 (Table 6, as
:class:`~meii_model.robot.model.CoordinateSpec`) of a build folder or of a
:class:`~meii_model.robot.model.RobotModel` in memory."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATES

if TYPE_CHECKING:  # the model is imported only when a conversion needs it
    from meii_model.robot.model import CoordinateSpec


@dataclass(frozen=True)
class ModelInfo:
    """The coordinates q1..q18 of a built model, and where they came from."""

    coordinates: tuple[CoordinateSpec, ...]
    arm: str | None = None
    robot_name: str | None = None
    source: str = ""
    #: The auxiliary coordinates of the build's .osim (the wrist body's, in
    #: ``physics.WRIST_COORDINATES`` order): the RPS variables of each frame, after q1..q18.
    auxiliary: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)

    @property
    def columns(self) -> tuple[str, ...]:
        """Every coordinate a motion file holds: q1..q18, then the auxiliary ones."""
        return self.names + self.auxiliary

    @property
    def defaults(self) -> np.ndarray:
        return np.array([c.default for c in self.coordinates])

    @property
    def lower(self) -> np.ndarray:
        return np.array([c.lower for c in self.coordinates])

    @property
    def upper(self) -> np.ndarray:
        return np.array([c.upper for c in self.coordinates])


def model_info(model, auxiliary: bool = True) -> ModelInfo:
    """The :class:`ModelInfo` of a :class:`~meii_model.robot.model.RobotModel` (no files needed),
    with the wrist body's auxiliary coordinates (``auxiliary``, as a default build has them)."""
    from meii_model.robot.physics import WRIST_COORDINATES

    return _checked(ModelInfo(tuple(model.coordinates), model.arm, model.robot_name, "model",
                              WRIST_COORDINATES if auxiliary else ()))  # fmt: skip


def load_model_info(path: str | Path) -> ModelInfo:
    """The coordinates of a build folder (or of its ``manifest.json`` given directly), read
    with :class:`meii_model.writers.build_folder.BuildFolder`."""
    from meii_model.writers.build_folder import BuildFolder

    try:
        folder = BuildFolder.open(path)
        coords, auxiliary = folder.coordinates, folder.auxiliary_coordinates
    except InputError as exc:
        raise InputError(f"--model {exc}") from None
    return _checked(ModelInfo(coords, folder.arm, folder.robot_name, str(folder.manifest_path),
                              auxiliary))  # fmt: skip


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
    from meii_model.robot.physics import WRIST_COORDINATES

    if info.auxiliary not in ((), WRIST_COORDINATES):
        raise InputError(f"{where}: auxiliary coordinates {', '.join(info.auxiliary)}; "
                         f"expected none or {', '.join(WRIST_COORDINATES)}")  # fmt: skip
    return info

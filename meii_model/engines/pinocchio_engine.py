"""Pinocchio: forward kinematics of a URDF file with ``pin.buildModelFromUrdf``.

Every joint of the model is one-dof (revolute with limits, prismatic), so Pinocchio's
configuration has nq = 18 entries, placed by joint name (``idx_q``), not by position.
``link_poses`` runs ``forwardKinematics`` + ``updateFramePlacements`` and reads ``oMf`` of
each link's BODY frame (links behind fixed joints stay frames of their own).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.errors import InputError, require
from meii_model.kinematics.serial import COORDINATE_NAMES, as_q

NAME = "pinocchio"


def _pin():
    return require("pinocchio", "test")


@dataclass(frozen=True, eq=False)
class PinocchioEngine:
    """A Pinocchio model of the URDF, its data, and q1..q18 -> Pinocchio's q."""

    model: object  # pinocchio.Model
    data: object  # pinocchio.Data
    path: Path
    q_index: tuple[int, ...]  # q_k sits at Pinocchio q[q_index[k - 1]]
    body_frames: dict[str, int]  # link name -> frame id
    name: str = NAME

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.body_frames)

    def to_pinocchio(self, q_row) -> np.ndarray:
        """Pinocchio's configuration (nq,) for one row q1..q18."""
        out = np.zeros(self.model.nq)
        out[list(self.q_index)] = np.asarray(q_row, dtype=float)
        return out

    def from_pinocchio(self, q_pin) -> np.ndarray:
        """q1..q18 (18,) from a Pinocchio configuration."""
        return np.asarray(q_pin, dtype=float)[list(self.q_index)]

    def link_poses(self, q) -> dict[str, np.ndarray]:
        """World pose (N, 4, 4) of every link at coordinates q (N, 18)."""
        pin = _pin()
        q = as_q(q)
        out = {link: np.empty((q.shape[0], 4, 4)) for link in self.body_frames}
        for k, row in enumerate(q):
            pin.forwardKinematics(self.model, self.data, self.to_pinocchio(row))
            pin.updateFramePlacements(self.model, self.data)
            for link, frame in self.body_frames.items():
                out[link][k] = self.data.oMf[frame].homogeneous
        return out

    def collision_model(self, package_dirs: list[Path] | None = None):
        """Pinocchio's collision GeometryModel of the URDF (needs the mesh files)."""
        pin = _pin()
        dirs = [str(d) for d in (package_dirs or [self.path.parent])]
        return pin.buildGeomFromUrdf(self.model, str(self.path), pin.COLLISION, package_dirs=dirs)


def _q_index(model, path: Path) -> tuple[int, ...]:
    index = []
    for name in COORDINATE_NAMES:
        if not model.existJointName(name):
            raise InputError(f"URDF {path}: no joint named {name!r} (one per coordinate)")
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1:
            raise InputError(f"URDF {path}: joint {name!r} has {joint.nq} dofs; expected 1")
        index.append(joint.idx_q)
    return tuple(index)


def load(path: Path) -> PinocchioEngine:
    """Build the Pinocchio model of a URDF file (meshes are not needed)."""
    pin = _pin()
    path = Path(path)
    if not path.is_file():
        raise InputError(f"URDF {path}: no such file")
    model = pin.buildModelFromUrdf(str(path))
    if model.nq != len(COORDINATE_NAMES):
        raise InputError(f"URDF {path}: Pinocchio finds nq = {model.nq}; expected 18")
    frames = {f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY}
    return PinocchioEngine(model, model.createData(), path, _q_index(model, path), frames)

"""Pinocchio: forward kinematics of a URDF file with ``pin.buildModelFromUrdf``.

Every joint of the model is one-dof (revolute with limits, prismatic), so Pinocchio's
configuration has nq = 18 entries, placed by joint name (``idx_q``), not by position.
``link_poses`` runs ``forwardKinematics`` + ``updateFramePlacements`` and reads ``oMf`` of
each link's BODY frame (links behind fixed joints stay frames of their own). ``dynamics``
gives the joint-space mass matrix (``crba``) and the gravity generalized force
(``computeGeneralizedGravity``) of the tree, in the order q1..q18.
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

    def dynamics(self, q, gravity) -> tuple[np.ndarray, np.ndarray]:
        """M (N, 18, 18) and g (N, 18) of the open tree at coordinates q (N, 18), rows and
        columns q1..q18; ``gravity`` (3,) m/s^2 in the world frame, which a URDF does not
        carry (it is set on the model: Pinocchio's default is (0, 0, -9.81))."""
        pin = _pin()
        q = as_q(q)
        self.model.gravity.linear = np.asarray(gravity, dtype=float)
        v = [self.model.joints[self.model.getJointId(n)].idx_v for n in COORDINATE_NAMES]
        mass = np.empty((q.shape[0], 18, 18))
        force = np.empty((q.shape[0], 18))
        for k, row in enumerate(q):
            q_pin = self.to_pinocchio(row)
            upper = np.triu(pin.crba(self.model, self.data, q_pin))  # crba fills the upper half
            mass[k] = (upper + np.triu(upper, 1).T)[np.ix_(v, v)]
            force[k] = pin.computeGeneralizedGravity(self.model, self.data, q_pin)[v]
        return mass, force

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

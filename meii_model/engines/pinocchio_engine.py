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

from meii_model.engines._common import (
    check_size,
    coordinate_addresses,
    dynamics_per_configuration,
    native_stderr_captured,
)
from meii_model.errors import InputError, require
from meii_model.kinematics.serial import as_q

NAME = "pinocchio"


def _pin():
    return require("pinocchio", "engines")


@dataclass(frozen=True, eq=False)
class PinocchioEngine:
    """A Pinocchio model of the URDF, its data, and q1..q18 -> Pinocchio's q."""

    model: object  # pinocchio.Model
    data: object  # pinocchio.Data
    path: Path
    q_index: tuple[int, ...]  # q_k sits at Pinocchio q[q_index[k - 1]]
    v_index: tuple[int, ...]  # and its rate at v[v_index[k - 1]]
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
        self.model.gravity.linear = np.asarray(gravity, dtype=float)

        def compute(row):
            q_pin = self.to_pinocchio(row)
            upper = np.triu(pin.crba(self.model, self.data, q_pin))  # crba fills the upper half
            gravity_force = pin.computeGeneralizedGravity(self.model, self.data, q_pin)
            return upper + np.triu(upper, 1).T, gravity_force

        return dynamics_per_configuration(q, compute, self.v_index)

    def collision_model(self, package_dirs: list[Path] | None = None):
        """Pinocchio's collision GeometryModel of the URDF (needs the mesh files)."""
        pin = _pin()
        dirs = [str(d) for d in (package_dirs or [self.path.parent])]
        return pin.buildGeomFromUrdf(self.model, str(self.path), pin.COLLISION, package_dirs=dirs)


def _joint(model, source: str, name: str):
    """The one-dof joint of coordinate ``name``, or None when the model has none."""
    if not model.existJointName(name):
        return None
    joint = model.joints[model.getJointId(name)]
    if joint.nq != 1:
        raise InputError(f"{source}: joint {name!r} has {joint.nq} dofs; expected 1")
    return joint


def load(path: Path, meshes: bool = False) -> PinocchioEngine:
    """Build the Pinocchio model of a URDF file.

    ``meshes`` is accepted for the common signature and ignored: the kinematic and dynamic
    model needs no mesh file (:meth:`PinocchioEngine.collision_model` reads them)."""
    del meshes
    pin = _pin()
    path = Path(path)
    source = f"URDF {path}"
    if not path.is_file():
        raise InputError(f"{source}: no such file")
    with native_stderr_captured():  # urdfdom prints its errors on fd 2: the raise says it
        model = pin.buildModelFromUrdf(str(path))
    check_size(source, "Pinocchio", model.nq)

    def address(attribute: str):
        def of(name: str):
            joint = _joint(model, source, name)
            return None if joint is None else getattr(joint, attribute)

        return coordinate_addresses(source, "Pinocchio", of)

    frames = {f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY}
    return PinocchioEngine(
        model, model.createData(), path, address("idx_q"), address("idx_v"), frames
    )

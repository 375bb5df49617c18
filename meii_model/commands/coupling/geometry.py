"""Lines in space: joint axes as screws, and how far two axes are from coinciding."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from meii_model.kinematics.rotations import rot_axis


@dataclass(frozen=True, eq=False)
class Axis:
    """A rotation axis: unit ``direction`` (positive coordinate turns about it, right hand)
    through ``point``, both in one frame (m)."""

    direction: np.ndarray
    point: np.ndarray

    def transformed(self, pose: np.ndarray) -> Axis:
        """The same axis expressed in the frame where ``pose`` (4x4) places this one."""
        return Axis(pose[:3, :3] @ self.direction, pose[:3, :3] @ self.point + pose[:3, 3])

    def closest_point(self, other: Axis) -> np.ndarray:
        """The point of this line nearest to the line ``other``."""
        u, v = self.direction, other.direction
        w = self.point - other.point
        b = u @ v
        denom = 1.0 - b * b
        if denom < 1e-12:  # parallel: any point; take the foot of other's point
            return self.point - (w @ u) * u
        s = (b * (v @ w) - (u @ w)) / denom
        return self.point + s * u


def screw_axis(pose_minus: np.ndarray, pose_plus: np.ndarray) -> Axis:
    """The fixed axis of the rigid motion from ``pose_minus`` to ``pose_plus`` (4x4 poses of
    one body in one frame, a small rotation apart): direction along the rotation vector,
    point the one nearest the frame's origin."""
    delta = pose_plus @ np.linalg.inv(pose_minus)
    rotation, shift = delta[:3, :3], delta[:3, 3]
    rotvec = Rotation.from_matrix(rotation).as_rotvec()
    angle = np.linalg.norm(rotvec)
    if angle < 1e-12:
        raise ValueError("the motion is a translation, not a rotation")
    u = rotvec / angle
    # Points on the axis move only along it: (I - R) c = t - (u . t) u, rank 2, min-norm.
    point = np.linalg.lstsq(np.eye(3) - rotation, shift - (u @ shift) * u, rcond=None)[0]
    return Axis(u, point - (point @ u) * u)


def axis_angle(a: Axis, b: Axis) -> float:
    """Angle (rad, 0 .. pi/2) between the two lines, whatever their senses."""
    return float(np.arccos(np.clip(abs(a.direction @ b.direction), 0.0, 1.0)))


def line_distance(a: Axis, b: Axis) -> float:
    """Shortest distance (m) between the two lines."""
    w = a.point - b.point
    normal = np.cross(a.direction, b.direction)
    size = np.linalg.norm(normal)
    if size < 1e-9:  # parallel
        return float(np.linalg.norm(w - (w @ a.direction) * a.direction))
    return float(abs(w @ normal) / size)


def rotation_about(axis: Axis, angle: float) -> np.ndarray:
    """4x4 rigid motion: rotation by ``angle`` about the line ``axis``."""
    rot = rot_axis(axis.direction, angle).reshape(3, 3)
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = axis.point - rot @ axis.point
    return out

"""The open tree's joint-space dynamics: M(q) and g(q) of a joint tree, loops ignored.

The tree is a list of :class:`~meii_model.kinematics.serial.JointSpec` (parents first) and
the masses riding on its links. Each body's COM Jacobian: a revolute joint with world axis a
through p moves the COM c by a x (c - p) and turns the body by a; a prismatic one moves it by
a. Then ``M = sum_b m Jv^T Jv + Jw^T (R I R^T) Jw`` and ``g = -sum_b m Jv^T gravity``.

This is the reference validate holds every engine's M(q) and g(q) to (the model's own
tree), and what the MJCF writer needs to place MuJoCo's soft constraints (MuJoCo scales
them by the tree's inverse inertia at its reference configuration, ``dof_invweight0``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from meii_model.kinematics.serial import PRISMATIC, REVOLUTE, JointSpec, joint_motion
from meii_model.params import GRAVITY


def tree_poses(joints: Sequence[JointSpec], values: Mapping[str, np.ndarray], n: int,
               root: str = "world") -> dict[str, np.ndarray]:  # fmt: skip
    """World pose (N, 4, 4) of every link of ``joints`` (parents first) with coordinate
    values ``values`` (name -> (N,)); a coordinate not given is 0."""
    poses = {root: np.broadcast_to(np.eye(4), (n, 4, 4)).copy()}
    zero = np.zeros(n)
    for joint in joints:
        value = np.asarray(values.get(joint.coordinate, zero), float) if joint.coordinate \
            else zero  # fmt: skip
        poses[joint.child] = poses[joint.parent] @ joint.origin @ joint_motion(
            joint.kind, joint.axis, value)
    return poses


def tree_dynamics(joints: Sequence[JointSpec], masses, poses: Mapping[str, np.ndarray],
                  index: Mapping[str, int], gravity=GRAVITY) -> tuple[np.ndarray, np.ndarray]:
    """M (N, k, k) and g (N, k) of the tree ``joints`` at the link poses ``poses`` (world,
    (N, 4, 4) per link); ``masses`` are (link, Inertial) pairs (mass, COM and inertia about
    the COM in the link's frame), ``index`` maps each coordinate to its row (k = its size)."""
    gravity = np.asarray(gravity, dtype=float)
    n = next(iter(poses.values())).shape[0]
    k = len(index)
    by_child = {j.child: j for j in joints}
    axes, points = {}, {}
    for joint in joints:
        if joint.coordinate is not None:
            frame = poses[joint.parent] @ joint.origin  # the motion keeps its axis in place
            axes[joint.name] = frame[:, :3, :3] @ joint.axis
            points[joint.name] = frame[:, :3, 3]
    mass = np.zeros((n, k, k))
    force = np.zeros((n, k))
    for name, inertial in masses:
        pose = poses[name]
        rot = pose[:, :3, :3]
        com = rot @ inertial.com + pose[:, :3, 3]
        inertia = rot @ inertial.inertia @ np.swapaxes(rot, -1, -2)
        jv, jw = np.zeros((n, 3, k)), np.zeros((n, 3, k))
        link = name
        while link in by_child:
            joint = by_child[link]
            if joint.coordinate is not None:
                column, axis = index[joint.coordinate], axes[joint.name]
                if joint.kind == REVOLUTE:
                    jw[:, :, column] = axis
                    jv[:, :, column] = np.cross(axis, com - points[joint.name])
                elif joint.kind == PRISMATIC:
                    jv[:, :, column] = axis
            link = joint.parent
        jv_t, jw_t = np.swapaxes(jv, -1, -2), np.swapaxes(jw, -1, -2)
        mass += inertial.mass * jv_t @ jv + jw_t @ inertia @ jw
        force -= inertial.mass * jv_t @ gravity
    return mass, force


__all__ = ["tree_dynamics", "tree_poses"]

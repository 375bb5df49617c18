"""Elementary rotations and homogeneous transforms, vectorized over a leading axis.

Every function takes scalars or arrays of angles of shape (N,) and returns (N, 3, 3) or
(N, 4, 4) arrays (a scalar gives N = 1 only where stated).
"""

from __future__ import annotations

import numpy as np


def _cs(angle):
    a = np.asarray(angle, dtype=float)
    return np.cos(a), np.sin(a)


def rot_x(angle) -> np.ndarray:
    """R_X(angle): right-handed rotation about x; shape (..., 3, 3)."""
    c, s = _cs(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(c.shape + (3, 3))


def rot_y(angle) -> np.ndarray:
    """R_Y(angle): right-handed rotation about y; shape (..., 3, 3)."""
    c, s = _cs(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(c.shape + (3, 3))


def rot_z(angle) -> np.ndarray:
    """R_Z(angle): right-handed rotation about z; shape (..., 3, 3)."""
    c, s = _cs(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(c.shape + (3, 3))


def rot_axis(axis, angle) -> np.ndarray:
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues); shape (..., 3, 3)."""
    k = np.asarray(axis, dtype=float)
    c, s = _cs(angle)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    c = c[..., None, None]
    s = s[..., None, None]
    return c * np.eye(3) + s * kx + (1.0 - c) * np.outer(k, k)


def homogeneous(rotation=None, translation=None) -> np.ndarray:
    """4x4 transform(s) from a rotation (..., 3, 3) and a translation (..., 3)."""
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    trans = np.zeros(3) if translation is None else np.asarray(translation, dtype=float)
    shape = np.broadcast_shapes(rot.shape[:-2], trans.shape[:-1])
    out = np.zeros(shape + (4, 4))
    out[..., :3, :3] = rot
    out[..., :3, 3] = trans
    out[..., 3, 3] = 1.0
    return out


def translation(x, y, z) -> np.ndarray:
    """Pure translation(s); broadcasting over x, y, z."""
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))
    return homogeneous(None, np.stack([x, y, z], axis=-1))


def rpy_from_matrix(rot: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (R = R_Z(yaw) R_Y(pitch) R_X(roll)) of rotation matrices (..., 3, 3)."""
    r = np.asarray(rot, dtype=float)
    pitch = np.arctan2(-r[..., 2, 0], np.hypot(r[..., 0, 0], r[..., 1, 0]))
    roll = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def xyz_body_fixed_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Body-fixed X-Y-Z Euler angles (R = R_X(a) R_Y(b) R_Z(c)), as OpenSim's orientation.

    Same formulas as the paper's q15-q17 (Section 2.3).
    """
    r = np.asarray(rot, dtype=float)
    r13 = np.clip(r[..., 0, 2], -1.0, 1.0)
    a = np.arctan2(-r[..., 1, 2], r[..., 2, 2])
    b = np.arctan2(r13, np.sqrt(1.0 - r13 * r13))
    c = np.arctan2(-r[..., 0, 1], r[..., 0, 0])
    return np.stack([a, b, c], axis=-1)

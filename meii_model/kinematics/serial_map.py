"""Between the RPS variables q' (Eq. 4) and q9..q17 of the serial representation (Sec. 2.3).

- q9..q11 = theta_i - pi/2 (errata 10: the slider angle of ``5_6T`` is offset from theta),
- q12..q14 = l_i,
- q15..q17: body-fixed X-Y-Z angles of ``9_12R = 5_9R^T 5_13R 12_13R^T`` with
  ``5_9R = R_X(alpha5) R_Z(q9)`` and ``12_13R = R_Z(alpha12) R_X(-alpha13)``, by the paper's
  atan2 formulas.
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z, xyz_body_fixed_from_matrix
from meii_model.kinematics.rps import angles_from_ring_rotation, geometry, ring_rotation
from meii_model.kinematics.serial import ring_mount_rotation
from meii_model.params import DEFAULT, Params

SLIDER_OFFSET = np.pi / 2  # q9 = theta1 - pi/2 (errata 10)


def serial_from_rps(qp, params: Params = DEFAULT) -> np.ndarray:
    """q9..q17 (N, 9) of the serial chain from RPS solutions q' (N, 12) or (12,)."""
    qp = np.atleast_2d(np.asarray(qp, dtype=float))
    q9 = qp[:, 0] - SLIDER_OFFSET
    rot_5_9 = rot_x(params.kin.alpha5) @ rot_z(q9)
    rot_5_13 = ring_rotation(qp[:, 6], qp[:, 7], qp[:, 8])
    rot_9_12 = np.swapaxes(rot_5_9, -1, -2) @ rot_5_13 @ ring_mount_rotation(params.kin).T
    out = np.empty((qp.shape[0], 9))
    out[:, 0:3] = qp[:, 0:3] - SLIDER_OFFSET
    out[:, 3:6] = qp[:, 3:6]
    out[:, 6:9] = xyz_body_fixed_from_matrix(rot_9_12)
    return out


def rps_from_serial(q9_17, params: Params = DEFAULT) -> np.ndarray:
    """The reverse: q' (N, 12) from q9..q17 (N, 9).

    The ring's orientation is ``5_9R 9_12R 12_13R``; its centre is ``B_1 - 5R13 13b_1`` with
    ``B_1`` the origin of frame 9 (Eq. 1 for rail 1), so the round trip is exact.
    """
    s = np.atleast_2d(np.asarray(q9_17, dtype=float))
    geo = geometry(params)
    theta = s[:, 0:3] + SLIDER_OFFSET
    length = s[:, 3:6]
    rot_9_12 = rot_x(s[:, 6]) @ rot_y(s[:, 7]) @ rot_z(s[:, 8])  # 9_12R = R_X R_Y R_Z
    rot_5_9 = rot_x(params.kin.alpha5) @ rot_z(s[:, 0])
    rot_5_13 = rot_5_9 @ rot_9_12 @ ring_mount_rotation(params.kin)
    local = np.stack(
        [length[:, 0] * np.sin(theta[:, 0]), geo.R - length[:, 0] * np.cos(theta[:, 0]),
         np.full(s.shape[0], geo.a56)], axis=-1,
    )  # fmt: skip
    bearing1 = local @ geo.slider_rot[0].T
    centre = bearing1 - rot_5_13 @ geo.b_points[0]
    out = np.empty((s.shape[0], 12))
    out[:, 0:3], out[:, 3:6] = theta, length
    out[:, 6:9] = angles_from_ring_rotation(rot_5_13)
    out[:, 9:12] = centre
    return out


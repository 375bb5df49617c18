"""The closed chain's velocity map: how all 18 coordinates move with the independent ones.

The serial representation has 18 coordinates, but with the subject settings held the robot
moves in five: the elbow q6, the forearm q8 and the wrist's independent RPS variables
(alpha, beta, xc) of Eq. 4 (errata 5). :func:`coordinate_velocity_map` gives

    q_dot = J(q) [q6_dot, q8_dot, alpha_dot, beta_dot, xc_dot],     J (18 x 5),

analytically: the wrist columns are rho* (Eq. 12, ``rps.velocity_map``) carried to q9..q17 by
:func:`serial_velocity_map`, the derivative of ``serial_map.serial_from_rps``. The passive
coordinates (q1-q5, q7, q18) have zero rows. With it, any joint-space quantity of the open
tree becomes one of the closed chain: the mass matrix ``J^T M J`` (:func:`reduced_mass_matrix`),
a generalized force ``J^T tau``.
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.kinematics.rps import INVERSE, VARIABLE_INDEX, velocity_map
from meii_model.kinematics.serial import COORDINATE_INDEX, as_q
from meii_model.kinematics.serial_map import SLIDER_OFFSET, rps_from_serial, serial_from_rps
from meii_model.params import DEFAULT, Params

#: The independent velocities, the columns of :func:`coordinate_velocity_map`: the elbow (q6),
#: the forearm (q8), wrist flexion alpha, wrist deviation beta (rad) and the ring's xc (m).
INDEPENDENT: tuple[str, ...] = ("elbow_flexion", "forearm_pronation", *INVERSE)
INDEPENDENT_INDEX = {name: i for i, name in enumerate(INDEPENDENT)}
#: The first of q9..q17 (0-based column of q).
_Q9 = COORDINATE_INDEX["slider1_rotation"]


def _bearing_rate_matrix(q15, q16) -> np.ndarray:
    """E (N, 3, 3) with w = E [q15_dot, q16_dot, q17_dot]: the angular velocity of frame 12
    relative to frame 9, in frame 9, for 9_12R = R_X(q15) R_Y(q16) R_Z(q17)."""
    c15, s15, c16, s16 = np.cos(q15), np.sin(q15), np.cos(q16), np.sin(q16)
    out = np.zeros(q15.shape + (3, 3))
    out[:, 0, 0] = 1.0  # e_x
    out[:, 1, 1], out[:, 2, 1] = c15, s15  # R_X(q15) e_y
    out[:, 0, 2], out[:, 1, 2], out[:, 2, 2] = s16, -s15 * c16, c15 * c16  # R_X R_Y e_z
    return out


def serial_velocity_map(qp, params: Params = DEFAULT) -> np.ndarray:
    """d(q9..q17)/dq' (N, 9, 12): the derivative of ``serial_from_rps`` at q' (N, 12).

    q9..q11 = theta_i - pi/2 and q12..q14 = l_i are linear. For q15..q17, frame 12 turns with
    the ring (frame 13) and frame 9 with slider 1, so their relative angular velocity in
    frame 9 is ``5_9R^T (w_13 - w_9)``, with ``w_13 = e_y alpha_dot + R_Y(alpha) e_z beta_dot
    + R_Y(alpha) R_Z(beta) e_x gamma_dot`` (5R13 of Eq. 3) and ``w_9 = R_X(alpha5) e_z
    theta1_dot`` (5_9R = R_X(alpha5) R_Z(q9)); solving ``E(q15, q16)`` for the X-Y-Z angle
    rates gives the rows. Singular only at q16 = +-90 deg, beyond the bearing's range.
    """
    qp = np.atleast_2d(np.asarray(qp, dtype=float))
    n = qp.shape[0]
    out = np.zeros((n, 9, 12))
    for i in range(3):
        out[:, i, VARIABLE_INDEX[f"theta{i + 1}"]] = 1.0
        out[:, 3 + i, VARIABLE_INDEX[f"l{i + 1}"]] = 1.0
    alpha, beta = qp[:, VARIABLE_INDEX["alpha"]], qp[:, VARIABLE_INDEX["beta"]]
    q9 = qp[:, VARIABLE_INDEX["theta1"]] - SLIDER_OFFSET
    rot_5_9 = rot_x(params.kin.alpha5) @ rot_z(q9)
    rates = np.zeros((n, 3, 12))  # w_13 - w_9 in frame 5, per unit rate of each q'
    rates[:, :, VARIABLE_INDEX["theta1"]] = -rot_5_9[:, :, 2]  # 5_9R e_z = R_X(alpha5) e_z
    rates[:, 1, VARIABLE_INDEX["alpha"]] = 1.0
    rates[:, :, VARIABLE_INDEX["beta"]] = rot_y(alpha)[:, :, 2]
    rates[:, :, VARIABLE_INDEX["gamma"]] = (rot_y(alpha) @ rot_z(beta))[:, :, 0]
    in_9 = np.swapaxes(rot_5_9, -1, -2) @ rates
    angles = serial_from_rps(qp, params)[:, 6:9]  # q15, q16, q17
    out[:, 6:9, :] = np.linalg.solve(_bearing_rate_matrix(angles[:, 0], angles[:, 1]), in_9)
    return out


def coordinate_velocity_map(q, params: Params = DEFAULT) -> np.ndarray:
    """J (N, 18, 5) = dq/d(q6, q8, alpha, beta, xc) at coordinates q (N, 18) or (18,).

    Column k is the velocity of q1..q18 when the k-th of :data:`INDEPENDENT` moves at unit
    rate and the others (and the passive coordinates) stand still. The wrist columns are
    ``serial_velocity_map(q') @ rho*(q')`` (Eq. 12 with {alpha, beta, xc} given), q' the RPS
    variables of q9..q17 (``serial_map.rps_from_serial``): exact where the loops are closed.
    The wrist's variables are relative to frame 5, so the map does not depend on q1..q8.
    """
    q = as_q(q)
    qp = rps_from_serial(q[:, _Q9 : _Q9 + 9], params)
    out = np.zeros((q.shape[0], 18, len(INDEPENDENT)))
    for name in ("elbow_flexion", "forearm_pronation"):
        out[:, COORDINATE_INDEX[name], INDEPENDENT_INDEX[name]] = 1.0
    wrist = serial_velocity_map(qp, params) @ velocity_map(qp, INVERSE, params)
    out[:, _Q9 : _Q9 + 9, INDEPENDENT_INDEX[INVERSE[0]] :] = wrist
    return out


def reduced_mass_matrix(mass, q, params: Params = DEFAULT) -> np.ndarray:
    """J^T M J (N, 5, 5): the closed chain's mass matrix in the velocities of
    :data:`INDEPENDENT`, from the open tree's joint-space M (N, 18, 18) or (18, 18) at q.

    Its diagonal holds the effective inertia about each independent direction with the
    others held still (kg m^2 for the angles, kg for xc): the kinetic energy at unit rate
    is half of it.
    """
    jac = coordinate_velocity_map(q, params)
    mass = np.asarray(mass, dtype=float).reshape(-1, 18, 18)
    return np.swapaxes(jac, -1, -2) @ mass @ jac


def serial_rates(qp: np.ndarray, qp_dot: np.ndarray, params: Params = DEFAULT) -> np.ndarray:
    """d(q9..q17)/dt (N, 9) at RPS solutions ``qp`` (N, 12) moving at ``qp_dot`` (N, 12):
    the analytic derivative of ``serial_from_rps`` (:func:`serial_velocity_map`)."""
    return np.einsum("nij,nj->ni", serial_velocity_map(qp, params), qp_dot)


__all__ = [
    "INDEPENDENT", "INDEPENDENT_INDEX", "coordinate_velocity_map", "reduced_mass_matrix",
    "serial_rates", "serial_velocity_map",
]  # fmt: skip

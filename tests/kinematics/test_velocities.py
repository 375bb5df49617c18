"""The closed chain's velocity map dq/d(q6, q8, alpha, beta, xc) (kinematics.velocities)."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings

from meii_model.kinematics.rps import Status, solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX, COORDINATES, PASSIVE
from meii_model.kinematics.serial_map import rps_from_serial, serial_from_rps
from meii_model.kinematics.velocities import (
    INDEPENDENT,
    coordinate_velocity_map,
    serial_velocity_map,
)
from meii_model.robot.model import build_model
from tests.conftest import ALPHA_BETA, XC, configurations

RIGHT = build_model("right")
STEP = 1e-6  # central differences: truncation ~1e-12, round-off ~1e-10


def _wrist_q9_17(pose) -> np.ndarray:
    sol = solve_rps(np.atleast_2d(pose))
    assert sol.status[0] == Status.OK
    return serial_from_rps(sol.q)[0]


@settings(max_examples=15, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC)
def test_the_wrist_columns_are_the_derivative_of_the_solved_chain(alpha, beta, xc):
    """Column k of J equals the central difference of q9..q17 solved by the RPS solver at
    (alpha, beta, xc) +- a step along k."""
    pose = np.array([alpha, beta, xc])
    # The pose and its six neighbours are reachable (a pose at the end of a rail's travel
    # has no central difference).
    neighbours = pose + np.concatenate([np.zeros((1, 3)), STEP * np.eye(3), -STEP * np.eye(3)])
    assume(bool(np.all(solve_rps(neighbours).status == Status.OK)))
    q = RIGHT.default_q.copy()
    q[8:17] = _wrist_q9_17(pose)
    jac = coordinate_velocity_map(q)[0]
    for k in range(3):
        step = np.zeros(3)
        step[k] = STEP
        difference = (_wrist_q9_17(pose + step) - _wrist_q9_17(pose - step)) / (2 * STEP)
        np.testing.assert_allclose(jac[8:17, 2 + k], difference, rtol=0, atol=1e-6)


@settings(max_examples=10, deadline=None)
@given(configurations())
def test_moving_along_a_column_keeps_the_loops_closed(q):
    """The closure points of rails 2 and 3 and of the ring move together (to first order),
    and the RPS variables move as the column says: unit rate in its own, zero in the other
    independent ones."""
    jac = coordinate_velocity_map(q)[0]
    for k, name in enumerate(INDEPENDENT):
        ahead, behind = (RIGHT.link_poses(q + s * STEP * jac[:, k]) for s in (1.0, -1.0))
        for closure in RIGHT.closures:
            def gap(poses, c=closure):
                p1 = poses[c.body_1][0] @ np.append(c.point_1, 1.0)
                p2 = poses[c.body_2][0] @ np.append(c.point_2, 1.0)
                return p1[:3] - p2[:3]

            assert np.max(np.abs(gap(ahead) - gap(behind))) / (2 * STEP) < 1e-6, name
        if k >= 2:
            rates = (rps_from_serial(q[8:17] + STEP * jac[8:17, k])
                     - rps_from_serial(q[8:17] - STEP * jac[8:17, k]))[0] / (2 * STEP)  # fmt: skip
            wanted = np.zeros(3)
            wanted[k - 2] = 1.0
            np.testing.assert_allclose(rates[[6, 7, 9]], wanted, atol=1e-6)


def test_serial_velocity_map_is_the_derivative_of_serial_from_rps():
    qp = solve_rps(np.array([[0.3, -0.2, 0.08]])).q
    out = serial_velocity_map(qp)[0]
    for j in range(12):
        step = np.zeros(12)
        step[j] = STEP
        column = (serial_from_rps(qp + step) - serial_from_rps(qp - step))[0] / (2 * STEP)
        np.testing.assert_allclose(out[:, j], column, rtol=0, atol=1e-6)


def test_elbow_and_forearm_columns_and_the_passive_rows():
    jac = coordinate_velocity_map(RIGHT.default_q)[0]
    assert jac.shape == (18, len(INDEPENDENT))
    for name in ("elbow_flexion", "forearm_pronation"):
        column = np.zeros(18)
        column[COORDINATE_INDEX[name]] = 1.0
        np.testing.assert_array_equal(jac[:, INDEPENDENT.index(name)], column)
    passive = [c.q - 1 for c in COORDINATES if c.role == PASSIVE]
    assert not jac[passive].any()
    assert not jac[[COORDINATE_INDEX["elbow_flexion"], COORDINATE_INDEX["forearm_pronation"]],
                   2:].any()  # fmt: skip

"""q9..q17 of the serial chain from the RPS solution, and back (Section 2.3, errata 10)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.kinematics.rps import Status, ring_rotation, solve_rps
from meii_model.kinematics.serial_map import rps_from_serial, serial_from_rps
from meii_model.params import DEFAULT
from tests.conftest import ALPHA_BETA, XC

KIN = DEFAULT.kin


@settings(max_examples=100, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC)
def test_round_trip_is_exact(alpha, beta, xc):
    sol = solve_rps(np.array([[alpha, beta, xc]]))
    assume(sol.status[0] == Status.OK)
    serial = serial_from_rps(sol.q)
    np.testing.assert_allclose(rps_from_serial(serial), sol.q, rtol=0, atol=1e-14)


@settings(max_examples=100, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC)
def test_q15_q17_compose_the_ring_orientation(alpha, beta, xc):
    """5_9R 9_12R(q15, q16, q17) 12_13R = 5_13R, with 9_12R = R_X R_Y R_Z (successive)."""
    sol = solve_rps(np.array([[alpha, beta, xc]]))
    assume(sol.status[0] == Status.OK)
    q9, _, _, l1, _, _, q15, q16, q17 = serial_from_rps(sol.q)[0]
    assert l1 == sol.q[0, 3]
    assert q9 == sol.q[0, 0] - math.pi / 2  # errata 10
    composed = (rot_x(KIN.alpha5) @ rot_z(q9) @ rot_x(q15) @ rot_y(q16) @ rot_z(q17)
                @ rot_z(KIN.alpha12) @ rot_x(-KIN.alpha13))  # fmt: skip
    expected = ring_rotation([alpha], [beta], [sol.q[0, 8]])[0]
    np.testing.assert_allclose(composed, expected, atol=1e-14)
    assert abs(q16) < math.pi / 2  # the atan2 form keeps the middle angle in (-90, 90) deg


def test_vectorized_shapes():
    sol = solve_rps(np.array([[0.0, 0.0, 0.1], [0.1, -0.1, 0.09]]))
    assert serial_from_rps(sol.q).shape == (2, 9)
    assert serial_from_rps(sol.q[0]).shape == (1, 9)

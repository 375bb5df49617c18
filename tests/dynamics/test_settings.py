"""The arm and the subject's settings in the dynamics: the mirror, the counterweight q7,
the handle q18, the cart rotation q1 and the shoulder abduction q5; the motor currents."""

from __future__ import annotations

import re

import numpy as np
import pytest

from meii_model.dynamics import ACTUATED_COORDINATES, Dynamics
from meii_model.kinematics.rotations import rot_x, rot_y
from meii_model.params import GRAVITY, MOTORS
from meii_model.robot.model import build_model
from meii_model.robot.subject import SubjectSettings
from tests.dynamics.conftest import relative, sample_states


def test_left_arm_dynamics_equal_the_right_arms(dynamics):
    """The mirror keeps kinetic and potential energy (gravity lies in the mirror plane) and
    the coordinates: every term of the left arm equals the right arm's, computed from the
    left model's own (mirrored) joints and inertias."""
    right, left = dynamics["right"], dynamics["left"]
    u, du, ddu = sample_states(right, 30, seed=12)
    a, b = right.terms(u, du), left.terms(u, du)
    for name in ("mass", "bias", "gravity", "friction"):
        assert relative(getattr(b, name), getattr(a, name)) < 1e-12, name
    assert relative(left.inverse(u, du, ddu), right.inverse(u, du, ddu)) < 1e-12


def _distance_from_elbow_axis(model, u) -> float:
    """Distance (m) of the counterweight's COM from the elbow axis, from the model's joints."""
    dyn = Dynamics(model, friction=False)
    q = dyn.state(u).q
    poses = model.link_poses(q)
    joint = model.joint("elbow_flexion")
    frame = poses[joint.parent][0] @ joint.origin
    axis, point = frame[:3, :3] @ joint.axis, frame[:3, 3]
    body = model.body("counterweight")
    pose = poses[body.name][0]
    com = pose[:3, :3] @ body.inertial.com + pose[:3, 3]
    r = com - point
    return float(np.linalg.norm(r - (r @ axis) * axis))


@pytest.mark.parametrize("counterweight", [0.05, 0.15])
def test_counterweight_changes_the_elbow_inertia_by_its_mass_times_the_squared_distance(
        counterweight):  # fmt: skip
    """M[elbow, elbow] changes by m_4' (d(q7)^2 - d(0)^2), and no other entry changes."""
    home = build_model("right")
    moved = build_model("right", SubjectSettings(counterweight=counterweight))
    u, _, _ = sample_states(Dynamics(home), 5, seed=13)
    mass = home.body("counterweight").inertial.mass
    change = Dynamics(moved).mass_matrix(u) - Dynamics(home).mass_matrix(u)
    for k in range(len(u)):
        d0, d1 = _distance_from_elbow_axis(home, u[k]), _distance_from_elbow_axis(moved, u[k])
        expected = mass * (d1**2 - d0**2)
        assert abs(expected) > 1e-4
        assert abs(change[k, 0, 0] - expected) < 1e-12 * abs(expected) + 1e-15
        others = change[k].copy()
        others[0, 0] = 0.0
        assert np.max(np.abs(others)) < 1e-14


def test_handle_position_moves_the_wrist_masses():
    home = build_model("right")
    moved = build_model("right", SubjectSettings(handle_position=0.04))
    u, _, _ = sample_states(Dynamics(home), 5, seed=14)
    change = Dynamics(moved).mass_matrix(u) - Dynamics(home).mass_matrix(u)
    assert np.max(np.abs(change[:, 2:, 2:])) > 1e-6  # the rails carry the handle


@pytest.mark.parametrize("cart_rotation, shoulder_abduction", [(0.7, 0.0), (0.0, 0.5),
                                                               (-1.2, -0.4)])
def test_cart_rotation_and_shoulder_abduction_turn_gravity(cart_rotation, shoulder_abduction):
    """The exoskeleton turned by R_Y(q1) R_X(q5) (and moved by q2-q4) feels the gravity
    (R_Y(q1) R_X(q5))^T g of the unturned one: same M, same G."""
    subject = SubjectSettings(cart_rotation=cart_rotation, shoulder_abduction=shoulder_abduction,
                              cart_x=0.3, cart_z=-0.2, slide_height=0.25)  # fmt: skip
    turned = Dynamics(build_model("right", subject))
    rotation = rot_y(cart_rotation) @ rot_x(shoulder_abduction)
    upright = Dynamics(build_model("right"), gravity=rotation.T @ np.asarray(GRAVITY))
    u, du, _ = sample_states(upright, 10, seed=15)
    assert relative(turned.mass_matrix(u), upright.mass_matrix(u)) < 1e-12
    assert relative(turned.gravity(u), upright.gravity(u)) < 1e-12
    if shoulder_abduction:  # q5 does turn gravity relative to the exoskeleton
        plain = Dynamics(build_model("right")).gravity(u)
        assert relative(turned.gravity(u), plain) > 1e-3


def _number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match, pattern
    return float(match.group(1))


def test_motor_currents_use_the_hardware_facts(hardware_text):
    """current = tau * transmission ratio / torque constant, with the lab's figures."""
    text = " ".join(hardware_text.split())
    kt = {"elbow_flexion": _number(r"elbow ([\d.]+) N m/A", text),
          "forearm_pronation": _number(r"forearm ([\d.]+) N m/A", text),
          "rail": _number(r"each rail ([\d.]+) N m/A", text)}  # fmt: skip
    ratio = {"elbow_flexion": 0.42 / 4.5 if "elbow 0.42/4.5" in text else None,
             "forearm_pronation": _number(r"forearm ([\d.]+), rails", text),
             "rail": _number(r"rails ([\d.]+) inch", text) * 0.0254}  # fmt: skip
    dyn = Dynamics(build_model("right"))
    currents = dyn.motor_currents(np.eye(5))
    for k, name in enumerate(ACTUATED_COORDINATES):
        key = "rail" if name.startswith("rail") else name
        assert MOTORS[name].torque_constant == kt[key]
        assert currents[k, k] == pytest.approx(ratio[key] / kt[key], rel=1e-12)


def test_unsolvable_rows_give_nan_and_say_why(frictionless):
    """A batch keeps going past a row that cannot be solved: that row is NaN, the others
    are computed, and check_state names the row and the reason."""
    import warnings

    from meii_model.errors import InputError

    dyn: Dynamics = frictionless["right"]
    u = np.array([[0.0, 0.0, 0.12, 0.12, 0.12], [0.0, 0.0, np.nan, 0.12, 0.12],
                  [-0.5, 0.2, 0.11, 0.115, 0.12]])  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        terms = dyn.terms(u, np.zeros((3, 5)))
    finite = np.isfinite(terms.mass).all(axis=(1, 2))
    assert finite.tolist() == [True, False, True]
    assert relative(terms.mass[[0, 2]], dyn.mass_matrix(u[[0, 2]])) == 0.0
    with pytest.raises(InputError, match=r"row 2: .*NaN"):
        dyn.check_state(dyn.state(u))
    with pytest.raises(InputError, match=r"shape \(3, 4\)"):
        dyn.mass_matrix(np.zeros((3, 4)))

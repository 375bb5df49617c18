"""The inertias about the COM: Section 4's printed tensors converted (docs/errata.md item 18).

The reference figures are the lab's own SolidWorks mass-property exports of the same parts,
as quoted in errata item 18 (docs/errata.md): principal moments
at the COM, and the forearm with its counterweight as one body. The printed tensors taken as
the COM tensors miss every one of them; converted, they match to the printed digits.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.kinematics.serial import COORDINATE_INDEX
from meii_model.params import MASS_PROPERTIES, MassProperties
from meii_model.robot.model import MIRROR, build_model

RIGHT = build_model("right")

#: Errata 18: SolidWorks' principal moments at the COM (kg m^2), 8 decimals as quoted.
SOLIDWORKS_PRINCIPAL = {
    "5": (0.00893065, 0.00902071, 0.01746939),  # wrist base
    "9": (0.00000664, 0.00029711, 0.00029965),  # each rail
    "10": (0.00000664, 0.00029711, 0.00029965),
    "11": (0.00000664, 0.00029711, 0.00029965),
}
#: Errata 18: the forearm and counterweight (frames 4 and 4', q7 = 0) as one body, in frame 4.
SOLIDWORKS_FOREARM_MASS = 7.10726178  # kg
SOLIDWORKS_FOREARM_COM = (-0.0727238, -0.0093267, 0.1877809)  # m
SOLIDWORKS_FOREARM_INERTIA = (
    (0.09961102, 0.00880649, 0.05584725),
    (0.00880649, 0.13932454, -0.01315990),
    (0.05584725, -0.01315990, 0.06204712),
)  # kg m^2, about the combined COM
FOREARM_TOLERANCE = 2e-4  # kg m^2 (errata 18: the converted tensors match to 1.7e-4)


def _principal(inertia: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(inertia)


@pytest.mark.parametrize("frame", sorted(SOLIDWORKS_PRINCIPAL))
def test_principal_moments_at_the_com_are_solidworks_to_the_printed_digits(frame):
    props = MASS_PROPERTIES[frame]
    moments = _principal(props.com_inertia)
    np.testing.assert_array_equal(np.round(moments, 8), SOLIDWORKS_PRINCIPAL[frame])
    # The printed matrix taken as the COM tensor does not give them (the rail's is ~5x).
    assert not np.allclose(_principal(props.printed_inertia), moments, rtol=1e-3, atol=0)


def _forearm_with_counterweight(model, tensors):
    """Mass, COM and COM tensor (frame 4's axes) of frames 4 and 4' as one body at q7 = 0;
    4' placed in frame 4 by the model's joints, each body's tensor from ``tensors``."""
    q = model.default_q.copy()
    q[COORDINATE_INDEX["counterweight"]] = 0.0
    poses = model.link_poses(q)
    forearm = model.frame_bodies["4"]
    parts = []
    for frame in ("4", "4'"):
        pose = np.linalg.inv(poses[forearm][0]) @ poses[model.frame_bodies[frame]][0]
        rot, origin = pose[:3, :3], pose[:3, 3]
        props = MASS_PROPERTIES[frame]
        parts.append((props.mass, rot @ np.array(props.com) + origin,
                      rot @ tensors(props) @ rot.T))  # fmt: skip
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(i + m * (np.dot(c - com, c - com) * np.eye(3) - np.outer(c - com, c - com))
                  for m, c, i in parts)  # fmt: skip
    return mass, com, inertia


def test_forearm_and_counterweight_together_are_solidworks():
    mass, com, inertia = _forearm_with_counterweight(RIGHT, lambda p: p.com_inertia)
    assert mass == pytest.approx(SOLIDWORKS_FOREARM_MASS, abs=5e-9)
    np.testing.assert_allclose(com, SOLIDWORKS_FOREARM_COM, atol=5e-7)  # 7 decimals quoted
    worst = np.max(np.abs(inertia - np.array(SOLIDWORKS_FOREARM_INERTIA)))
    assert worst < FOREARM_TOLERANCE
    # Taken as printed, the combination misses by far more (errata 18: 7.8e-3).
    _, _, printed = _forearm_with_counterweight(RIGHT, lambda p: p.printed_inertia)
    assert np.max(np.abs(printed - np.array(SOLIDWORKS_FOREARM_INERTIA))) > 20 * worst


@pytest.mark.parametrize("arm", ["right", "left"])
def test_every_bodys_com_tensor_is_physical(arm):
    """Positive definite, and the principal moments meet the triangle inequality (each is at
    most the sum of the other two), for every massive body of the model."""
    massive = [b for b in build_model(arm).bodies if b.inertial is not None]
    assert {b.frame for b in massive} == set(MASS_PROPERTIES)
    for body in massive:
        inertia = body.inertial.inertia
        assert np.array_equal(inertia, inertia.T), body.name
        a, b, c = _principal(inertia)
        assert a > 0, body.name
        assert a + b >= c, (body.name, a, b, c)


def test_the_model_holds_the_com_tensors_mirrored_for_the_left_arm():
    left = build_model("left")
    for frame, props in MASS_PROPERTIES.items():
        right_inertia = RIGHT.body(RIGHT.frame_bodies[frame]).inertial.inertia
        left_inertia = left.body(left.frame_bodies[frame]).inertial.inertia
        assert np.array_equal(right_inertia, props.com_inertia)
        assert np.array_equal(left_inertia, MIRROR @ props.com_inertia @ MIRROR)


def test_the_handle_is_a_grip_about_its_com():
    """Errata 18: frame 14 converted is the inertia of a 36 mm by 14 cm grip about its COM,
    6.8 cm from its base: a solid cylinder along y of that size, within 10 %."""
    props = MASS_PROPERTIES["14"]
    length, radius = 2 * props.com[1], np.sqrt(2 * props.com_inertia[1, 1] / props.mass)
    assert props.com[1] == pytest.approx(0.068, abs=5e-4)
    assert 2 * radius == pytest.approx(0.036, abs=5e-4)
    assert length == pytest.approx(0.14, abs=5e-3)
    across = props.mass * (3 * radius**2 + length**2) / 12
    np.testing.assert_allclose(np.diag(props.com_inertia)[[0, 2]], across, rtol=0.1)
    assert across < 0.5 * props.printed_inertia[0, 0]  # the printed Ixx is about the base


COORD = st.floats(-0.2, 0.2)
MOMENT = st.floats(1e-4, 1e-1)


@settings(max_examples=50, deadline=None)
@given(com=st.tuples(COORD, COORD, COORD), moments=st.tuples(MOMENT, MOMENT, MOMENT),
       angles=st.tuples(*[st.floats(-3, 3)] * 3), mass=st.floats(0.05, 10.0))  # fmt: skip
def test_the_conversion_undoes_a_solidworks_export(com, moments, angles, mass):
    """A body with a known COM tensor, exported the SolidWorks way (about the origin, products
    as +integral(xy dm)), converts back to that tensor."""
    from meii_model.kinematics.rotations import rot_x, rot_y, rot_z

    rot = (rot_z(angles[2]) @ rot_y(angles[1]) @ rot_x(angles[0]))[0]
    at_com = rot @ np.diag(moments) @ rot.T
    c = np.array(com)
    at_origin = at_com + mass * (c @ c * np.eye(3) - np.outer(c, c))  # parallel axes
    solidworks = np.where(np.eye(3, dtype=bool), at_origin, -at_origin)
    props = MassProperties(mass, com, tuple(map(tuple, solidworks)))
    scale = np.max(np.abs(at_origin))
    np.testing.assert_allclose(props.com_inertia, at_com, rtol=0, atol=1e-12 * scale)

"""The format-neutral model: bodies, joints, coordinates and closures, from the sources."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from meii_model.kinematics.rps import Status, solve_rps
from meii_model.kinematics.serial import FRAMES, HELPER_LINKS, frame_poses
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import ACTUATED, MASS_PROPERTIES, TABLE2
from meii_model.robot.model import DEPENDENT_RANGES, build_model
from meii_model.robot.subject import SubjectSettings
from tests.conftest import configurations

RIGHT = build_model("right")


def test_every_table7_frame_is_a_body_with_the_paper_mass_properties():
    by_frame = RIGHT.frame_bodies
    assert set(by_frame) == {f.id for f in FRAMES}
    for frame, props in MASS_PROPERTIES.items():
        body = RIGHT.body(by_frame[frame])
        assert body.inertial.mass == props.mass
        assert tuple(body.inertial.com) == props.com
        assert np.array_equal(body.inertial.inertia, props.com_inertia)
    massless = {b.name for b in RIGHT.bodies if b.inertial is None}
    assert massless == {"world", "base", "base_block", "bearing_housing1", *HELPER_LINKS}


@settings(max_examples=40, deadline=None)
@given(configurations())
def test_link_poses_are_the_paper_frames(q):
    poses = RIGHT.link_poses(q)
    reference = frame_poses(q, RIGHT.params.kin)
    for frame, link in RIGHT.frame_bodies.items():
        np.testing.assert_allclose(poses[link], reference[frame], atol=1e-12, err_msg=frame)


@settings(max_examples=40, deadline=None)
@given(configurations())
def test_closures_coincide_at_solved_configurations(q):
    poses = RIGHT.link_poses(q)
    for closure in RIGHT.closures:
        p1 = poses[closure.body_1][0] @ np.append(closure.point_1, 1.0)
        p2 = poses[closure.body_2][0] @ np.append(closure.point_2, 1.0)
        assert np.abs(p1 - p2).max() < 1e-14, closure.name  # exact: placed from B_1


def test_coordinates_roles_limits_and_dynamics():
    specs = {c.name: c for c in RIGHT.coordinates}
    assert [c.q for c in RIGHT.coordinates] == list(range(1, 19))
    assert {n for n, c in specs.items() if c.role == "actuated"} == set(ACTUATED)
    assert {n for n, c in specs.items() if c.role == "dependent"} == set(DEPENDENT_RANGES)
    for name, lim in ACTUATED.items():
        c = specs[name]
        assert (c.lower, c.upper, c.effort, c.velocity) == (lim.lower, lim.upper, lim.effort,
                                                            lim.velocity)  # fmt: skip
    assert specs["elbow_flexion"].lower == math.radians(-91.5)
    assert specs["elbow_flexion"].damping == TABLE2["elbow"].viscous
    assert specs["forearm_pronation"].friction == TABLE2["forearm"].static_friction
    assert all(c.locked == (c.role == "passive") for c in specs.values())
    for c in specs.values():
        assert c.lower <= c.default <= c.upper, c.name
        if c.role != "actuated":
            assert c.effort == 0.0 and c.velocity == 0.0


def test_defaults_are_the_subject_and_the_solved_neutral_pose():
    subject = SubjectSettings(cart_x=0.4, shoulder_abduction=0.3, elbow_flexion=-0.5,
                              wrist_flexion=0.1, wrist_deviation=-0.05, xc=0.1)  # fmt: skip
    model = build_model("right", subject)
    q = model.default_q
    assert q[1] == 0.4 and q[4] == 0.3 and q[5] == -0.5
    expected = serial_from_rps(solve_rps([0.1, -0.05, 0.1]).q)[0]
    np.testing.assert_array_equal(q[8:17], expected)
    neutral = build_model("right").default_q
    np.testing.assert_allclose(neutral[11:14], 0.12, atol=1e-15)  # rails at the lab's neutral


def test_dependent_ranges_hold_the_working_workspace():
    rng = np.random.default_rng(7)
    n = 50_000
    poses = np.stack([rng.uniform(-0.785, 0.785, n), rng.uniform(-0.785, 0.785, n),
                      rng.uniform(0.0, 0.13, n)], axis=1)  # fmt: skip
    sol = solve_rps(poses)
    ok = sol.status == Status.OK
    assert ok.sum() > 10_000
    serial = serial_from_rps(sol.q[ok])
    names = [c.name for c in RIGHT.coordinates[8:17]]
    for column, name in enumerate(names):
        spec = RIGHT.coordinate(name)
        assert spec.lower <= serial[:, column].min() and serial[:, column].max() <= spec.upper, name


def test_unknown_arm_is_rejected():
    from meii_model.errors import InputError

    with pytest.raises(InputError, match="allowed values are right, left"):
        build_model("both")


def test_a_default_outside_its_range_is_refused_by_the_model(monkeypatch):
    """The model holds the invariant lower <= default <= upper for every coordinate, so that
    no writer has to: a range that misses the neutral pose's value stops the build."""
    from meii_model.errors import InputError
    from meii_model.robot import model as model_module

    monkeypatch.setitem(model_module.DEPENDENT_RANGES, "bearing1_pitch", (1.0, 2.0))
    with pytest.raises(InputError, match="bearing1_pitch = .*default outside its range 1.0"):
        build_model("right")

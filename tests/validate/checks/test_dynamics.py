"""The dynamics check's arithmetic: the model's own M(q) and g(q), errors, mass-matrix tests."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.engines import opensim_engine
from meii_model.kinematics.serial import (
    COORDINATE_INDEX,
    PRISMATIC,
    REVOLUTE,
    JointSpec,
    chain_poses,
)
from meii_model.params import GRAVITY
from meii_model.robot.model import Inertial, build_model
from meii_model.validate import tolerances
from meii_model.validate.checks.dynamics import (
    chosen,
    model_dynamics,
    physical_problems,
    q_ranges,
    relative_errors,
)
from meii_model.validate.sampling import sample_configurations

STANDARD_G = 9.80665


@dataclass(frozen=True, eq=False)
class _Body:
    name: str
    inertial: Inertial | None


@dataclass(frozen=True, eq=False)
class _Model:
    """Just what model_dynamics reads: joints, bodies, link_poses."""

    joints: tuple[JointSpec, ...]
    bodies: tuple[_Body, ...]

    def link_poses(self, q):
        return chain_poses(q, list(self.joints))


def _joint(name, parent, child, kind, axis, origin=None):
    return JointSpec(name, parent, child, kind, np.eye(4) if origin is None else origin,
                     np.asarray(axis, float), name)  # fmt: skip


@settings(max_examples=50, deadline=None)
@given(angle=st.floats(-math.pi, math.pi), height=st.floats(-0.5, 0.5),
       mass=st.floats(0.1, 5.0), arm=st.floats(0.01, 1.0))  # fmt: skip
def test_a_pendulum_on_a_vertical_slide(angle, height, mass, arm):
    """A slide along y (up) carrying a pendulum about z with its COM at (arm, 0, 0):
    M = [[m, m arm cos], [m arm cos, Izz + m arm^2]], g = (m g0, m g0 arm cos)."""
    izz = 0.01
    inertial = Inertial(mass, np.array([arm, 0.0, 0.0]), np.diag([0.02, 0.03, izz]))
    model = _Model(
        joints=(_joint("slide_height", "world", "carriage", PRISMATIC, (0, 1, 0)),
                _joint("elbow_flexion", "carriage", "arm", REVOLUTE, (0, 0, 1))),
        bodies=(_Body("carriage", None), _Body("arm", inertial)),
    )  # fmt: skip
    q = np.zeros((1, 18))
    s, e = COORDINATE_INDEX["slide_height"], COORDINATE_INDEX["elbow_flexion"]
    q[0, s], q[0, e] = height, angle
    mass_matrix, force = model_dynamics(model, q, GRAVITY)
    c = math.cos(angle)
    expected = np.zeros((18, 18))
    expected[s, s] = mass
    expected[s, e] = expected[e, s] = mass * arm * c
    expected[e, e] = izz + mass * arm**2
    np.testing.assert_allclose(mass_matrix[0], expected, atol=1e-14)
    expected_g = np.zeros(18)
    expected_g[s], expected_g[e] = mass * STANDARD_G, mass * STANDARD_G * arm * c
    np.testing.assert_allclose(force[0], expected_g, atol=1e-12)


def test_the_left_arm_has_the_right_arms_dynamics():
    """The mirror keeps distances and gravity lies in the mirror plane: same M and g."""
    manifest = {"coordinates": [{"name": c.name, "range": [c.lower, c.upper]}
                                for c in build_model("right").coordinates]}  # fmt: skip
    q = sample_configurations(manifest, 10, 1)
    right = model_dynamics(build_model("right"), q)
    left = model_dynamics(build_model("left"), q)
    for a, b in zip(right, left, strict=True):
        assert relative_errors(a, b).max() < 1e-15


def test_relative_errors_are_per_configuration_and_never_nan():
    a = np.array([[1.0, 100.0], [0.0, 0.0], [1.0, 0.0]])
    b = np.array([[2.0, 100.0], [0.0, 0.0], [np.nan, 0.0]])
    rel = relative_errors(a, b)
    assert rel[0].tolist() == [0.01, 0.0]  # scaled by the configuration's largest entry
    assert rel[1].tolist() == [0.0, 0.0]  # equal at zero scale: no error
    assert rel[2, 0] == np.inf
    assert relative_errors(np.array([[0.0, 1e-30]]), np.zeros((1, 2)))[0, 1] == 1.0


def test_q_ranges():
    assert q_ranges([0, 4, 5]) == "q1, q5-q6"
    assert q_ranges(range(18)) == "q1-q18"
    assert q_ranges([]) == ""


def test_physical_problems_of_a_mass_matrix():
    good = np.diag([1.0, 2.0, 3.0])
    assert physical_problems(good) == []
    asymmetric = good.copy()
    asymmetric[0, 1] = 1e-6
    assert any("symmetric" in p for p in physical_problems(asymmetric))
    singular = np.diag([1.0, 2.0, 0.0])
    assert any("positive definite" in p for p in physical_problems(singular))
    assert physical_problems(np.full((2, 2), np.nan)) == ["not finite"]


def test_the_subset_is_the_first_configurations():
    assert chosen(np.zeros((200, 18))) == list(range(tolerances.DYNAMICS_SAMPLES))
    assert chosen(np.zeros((3, 18))) == [0, 1, 2]


@pytest.mark.parametrize("arm", ["right", "left"])
def test_opensims_speeds_are_the_coordinate_rates(builds, arm):
    """Each Coordinate's speed is one u slot with qdot = u, so calcM in u order, reordered,
    is M in q1..q18 (the wrist body's six slots apart, its body following its weld); and the
    .osim carries the project's gravity."""
    engine = opensim_engine.load(builds[arm] / "meii_exo.osim")
    slots = sorted(engine.speed_index + engine.auxiliary_speed_index)
    assert slots == list(range(24)) and len(engine.auxiliary_speed_index) == 6
    assert engine.gravity.tolist() == list(GRAVITY)
    manifest = json.loads((builds[arm] / "manifest.json").read_text(encoding="utf-8"))
    q = sample_configurations(manifest, 3, 0)
    mass, force = engine.dynamics(q)
    reference = model_dynamics(build_model(arm), q)
    assert relative_errors(mass, reference[0]).max() <= tolerances.DYNAMICS
    assert relative_errors(force, reference[1]).max() <= tolerances.DYNAMICS

"""The simulated robot's laws (``robot.physics``): the one-sided stops, the ramp-smoothed
static friction, and the auxiliary wrist body that carries Table 2's wrist rows exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.kinematics.serial import joint_motion
from meii_model.params import MASS_PROPERTIES, TABLE2
from meii_model.robot import physics
from meii_model.robot.model import build_model
from tests.conftest import configurations

MODELS = {arm: build_model(arm) for arm in ("right", "left")}
STOPS = physics.hard_stops(MODELS["right"])
SPEEDS = st.floats(-2.0, 2.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(STOPS), st.floats(-0.02, 0.02, allow_nan=False), SPEEDS)
def test_a_stop_pushes_back_beyond_its_limit_and_never_pulls(stop, beyond, speed):
    """Zero within the range; beyond it, a force back towards the range (never away) that
    is the spring-damper K r + B v once the ramp is full, or nothing when the damper would
    pull the joint back in on its way out."""
    inside = stop.lower + (stop.upper - stop.lower) * 0.5
    assert stop.force(inside, speed) == 0.0
    for limit, side in ((stop.upper, 1.0), (stop.lower, -1.0)):
        q = limit + side * abs(beyond)
        force = float(stop.force(q, speed))
        assert side * force <= 0.0  # never away from the range
        r = side * (q - limit)  # the penetration as the law sees it (q - limit rounds)
        if r > stop.transition:
            push = stop.stiffness * r + stop.damping * side * speed
            assert force == pytest.approx(-side * max(0.0, push), rel=1e-12, abs=1e-12)


def test_the_stop_ramp_is_continuous_and_its_energy_is_its_spring():
    stop = STOPS[2]  # rail 1: the ramp 1e-6 m
    q = stop.upper + np.linspace(-2e-6, 4e-6, 6001)
    force = stop.force(q, 0.0)
    assert np.max(np.abs(np.diff(force))) < 2e-4  # N per 1e-9 m step: no jump at either end
    energy = stop.potential_energy(q)
    spring = -np.gradient(energy, q)
    np.testing.assert_allclose(spring[5:-5], force[5:-5], atol=1e-3)
    assert stop.potential_energy(stop.upper - 1e-3) == 0.0
    far = stop.upper + 2e-3
    assert stop.potential_energy(far) == pytest.approx(0.5 * stop.stiffness * 2e-3**2, rel=1e-3)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(MODELS["right"].friction), SPEEDS)
def test_static_friction_is_table2_ramped_over_v0(row, speed):
    """Odd in the speed; Table 2's Coulomb value plus the viscous term beyond v0; a ramp of
    slope s / v0 + b within it."""
    v0 = row.smoothing_velocity
    assert float(row.torque(-speed)) == -float(row.torque(speed))
    if abs(speed) >= v0:
        assert float(row.torque(speed)) == pytest.approx(
            -(row.viscous * speed + row.static * np.sign(speed)), rel=1e-12)
    slope = (row.torque(v0 / 4) - row.torque(-v0 / 4)) / (v0 / 2)
    assert float(slope) == pytest.approx(-(row.static / v0 + row.viscous), rel=1e-12)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_the_wrist_body_shares_the_rings_mass_exactly(arm):
    model = MODELS[arm]
    wrist = physics.wrist_body(model)
    ring = model.body(wrist.ring).inertial
    assert wrist.inertial.mass + wrist.ring_inertial.mass == pytest.approx(ring.mass, rel=1e-15)
    assert ring.mass == MASS_PROPERTIES["13"].mass
    np.testing.assert_array_equal(wrist.ring_inertial.com, ring.com)
    np.testing.assert_allclose(wrist.inertial.com + wrist.centre, ring.com, atol=1e-17)
    np.testing.assert_allclose(wrist.inertial.inertia + wrist.ring_inertial.inertia,
                               ring.inertia, rtol=1e-15, atol=1e-20)  # fmt: skip
    assert wrist.inertial.mass == pytest.approx(physics.WRIST_MASS_FRACTION * ring.mass)
    assert np.linalg.norm(wrist.centre) < 1e-9  # the RPS centre: 4.5e-10 m off (errata 11)
    rows = {row.variable: row for row in wrist.friction}
    assert set(rows) == {"wrist_alpha", "wrist_beta"}
    assert (rows["wrist_alpha"].viscous, rows["wrist_alpha"].static) == (
        TABLE2["wrist_flexion"].viscous, TABLE2["wrist_flexion"].static_friction)
    assert (rows["wrist_beta"].viscous, rows["wrist_beta"].static) == (
        TABLE2["wrist_deviation"].viscous, TABLE2["wrist_deviation"].static_friction)


@settings(max_examples=25, deadline=None)
@given(configurations(), st.sampled_from(["right", "left"]))
def test_the_wrist_body_at_the_rps_variables_is_on_the_ring(q, arm):
    """Its joints at ``wrist_values`` put its frame on the ring's, moved to the RPS centre:
    the weld holds with the body's coordinates the paper's alpha, beta, gamma, xc, yc, zc."""
    model = MODELS[arm]
    wrist = physics.wrist_body(model)
    poses = model.link_poses(q)
    pose = poses[wrist.parent][0]
    for joint, value in zip(wrist.joints, physics.wrist_values(q)[0], strict=True):
        pose = pose @ joint.origin @ joint_motion(joint.kind, joint.axis, np.array([value]))[0]
    ring = poses[wrist.ring][0].copy()
    ring[:3, 3] += ring[:3, :3] @ wrist.centre
    np.testing.assert_allclose(pose, ring, atol=1e-14)


def test_the_wrist_bodys_defaults_are_the_neutral_rps_variables():
    for model in MODELS.values():
        wrist = physics.wrist_body(model)
        values = physics.wrist_values(model.default_q)[0]
        for c, value in zip(wrist.coordinates, values, strict=True):
            assert c.default == (value if abs(value) >= 1e-15 else 0.0)
            assert c.lower < c.default < c.upper
        assert wrist.coordinate("xc").default == pytest.approx(model.neutral_xc, abs=1e-9)

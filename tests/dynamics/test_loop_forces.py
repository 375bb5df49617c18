"""The loop-closure forces and the locked joints' loads (``constraint_forces``), by physics.

Pinocchio's constraint multipliers and its open-tree RNEA are compared in
tests/dynamics/test_engines.py; here: the loop forces do no work on any motion the closed
chain allows, the open tree driven by the actuators, friction and the loop forces has the
chain's accelerations, the loads move with the settings, and bad calls are refused.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from meii_model.dynamics import ACTUATED_COORDINATES, Dynamics
from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATE_INDEX
from tests.dynamics.conftest import poses, rates, relative, sample_states

EXAMPLES = settings(max_examples=20, deadline=None)
ACTUATED = [COORDINATE_INDEX[name] for name in ACTUATED_COORDINATES]


@EXAMPLES
@given(poses(), rates(), rates(), rates())
def test_loop_forces_do_no_work_along_the_closed_chain(dynamics, u, du, ddu, motion):
    """Phi_q^T lambda . T u_dot' = 0 for every rate u_dot' the loops allow; the loop
    forces themselves are not zero."""
    dyn: Dynamics = dynamics["right"]
    loads = dyn.constraint_forces(u, du, ddu)
    qdot = dyn.velocity_map_at(dyn.state(u))[0] @ motion
    carried = loads.closure_generalized[0]
    assert np.max(np.abs(loads.closure[0])) > 1e-3
    assert abs(carried @ qdot) <= 1e-9 * np.max(np.abs(carried)) * np.max(np.abs(qdot))


@EXAMPLES
@given(poses(), rates(), rates())
def test_open_tree_driven_by_actuators_friction_and_loop_forces_has_the_chain_motion(
        dynamics, u, du, ddu):  # fmt: skip
    """On the open tree (Newton-Euler), at the chain's q, q_dot, q_ddot: the actuated rows
    carry tau + Q_friction + Phi_q^T lambda, with tau from the closed-chain (Kane)
    inverse dynamics; the dependent rows carry the loop forces alone."""
    dyn: Dynamics = dynamics["right"]
    loads = dyn.constraint_forces(u, du, ddu)
    tau = dyn.inverse(u, du, ddu)[0]
    friction = dyn.friction(u, du)[0]
    applied = loads.open_tree[0] - loads.closure_generalized[0]
    assert relative(applied[ACTUATED], tau + friction) < 1e-10
    dependent = [i for i in range(8, 17) if i not in ACTUATED]
    assert np.max(np.abs(applied[dependent])) < 1e-10 * np.max(np.abs(loads.open_tree[0]))


def test_given_forces_or_accelerations_the_same_loads_in_both_coordinate_sets(dynamics):
    dyn: Dynamics = dynamics["right"]
    u, du, ddu = sample_states(dyn, 30, seed=11)
    by_motion = dyn.constraint_forces(u, du, ddu)
    by_forces = dyn.constraint_forces(u, du, tau=dyn.inverse(u, du, ddu))
    assert by_motion.closure.shape == (30, 2, 3) and by_motion.passive.shape == (30, 7)
    assert relative(by_forces.closure, by_motion.closure) < 1e-9
    x = dyn.state(u).qp[:, [6, 7, 9]]  # alpha, beta, xc
    dx, ddx = dyn.anatomical_rates_at(dyn.state(u), du, ddu)
    xs = np.column_stack([u[:, :2], x])
    anatomical = dyn.constraint_forces(xs, dx, ddx, coordinates="anatomical")
    assert relative(anatomical.closure, by_motion.closure) < 1e-8
    assert relative(anatomical.passive, by_motion.passive) < 1e-8


def carried_mass(model, link: str) -> float:
    """The mass of the bodies at or below ``link`` in the model's joint tree."""
    parent = {joint.child: joint.parent for joint in model.joints}

    def below(name):
        while name != link and name in parent:
            name = parent[name]
        return name == link

    return sum(b.inertial.mass for b in model.bodies if b.inertial is not None
               and below(b.name))  # fmt: skip


def test_static_loads_hold_the_weight(frictionless):
    """At rest, the locked slide (vertical, q4) holds the weight of everything it carries,
    read from the model; the loop forces hold the wrist's weight alone and stay finite."""
    dyn: Dynamics = frictionless["right"]
    u, _, _ = sample_states(dyn, 5, seed=12)
    loads = dyn.constraint_forces(u, np.zeros_like(u), np.zeros_like(u))
    model = dyn.model
    weight = carried_mass(model, "base_block") * 9.80665
    slide = loads.passive_names.index("slide_height")
    assert np.allclose(loads.passive[:, slide], weight, rtol=1e-12)
    wrist = carried_mass(model, "wrist_base") * 9.80665
    assert np.max(np.linalg.norm(loads.closure, axis=2)) < 100 * wrist


def test_give_accelerations_or_forces_not_both(dynamics):
    dyn: Dynamics = dynamics["right"]
    u, du, ddu = sample_states(dyn, 2, seed=13)
    with pytest.raises(InputError, match="exactly one of ddu and tau"):
        dyn.constraint_forces(u, du)
    with pytest.raises(InputError, match="exactly one of ddu and tau"):
        dyn.constraint_forces(u, du, ddu, tau=ddu)

"""The closed-chain dynamics against two independent engines reading the written files.

- OpenSim (Simbody's constrained dynamics) on the .osim: the state set from our RPS
  solution (positions and speeds consistent with the loops, the wrist body's coordinates at
  the RPS variables and their rates, so that its weld holds), our inverse-dynamics forces
  applied through the file's CoordinateActuators, accelerations realized. Every force of the
  file acts: Table 2's friction (viscous + ramped static, the wrist rows on the wrist body's
  alpha and beta) and the hard stops, the laws our dynamics carries (the wrist rows
  reaching the rails through the velocity map; the stops zero within the travel).
- Pinocchio on the URDF: passive joints locked (``buildReducedModel``), the closure frame
  pairs as ``RigidConstraintModel``s (3D), constrained forward dynamics. The URDF's
  stand-in inertials on the model's massless links (there for Gazebo and pybullet) are
  taken out first: the model has no mass there.
"""

from __future__ import annotations

import numpy as np
import pytest

from meii_model.dynamics import ACTUATED_COORDINATES, Dynamics
from meii_model.kinematics.rps import FORWARD, VARIABLE_INDEX, velocity_map
from meii_model.kinematics.serial import COORDINATE_INDEX, COORDINATE_NAMES
from meii_model.kinematics.serial_map import rps_from_serial
from meii_model.params import GRAVITY
from meii_model.robot import physics
from meii_model.robot.model import PASSIVE
from meii_model.writers import osim as osim_writer
from meii_model.writers import urdf as urdf_writer
from tests.dynamics.conftest import relative, sample_states

STATES = 50
ARMS = ("right", "left")


# --------------------------------------------------------------------------------------
# OpenSim


class OpenSimChain:
    """An .osim loaded with its locks, CoordinateActuators overridden by given forces."""

    def __init__(self, path) -> None:
        from meii_model.engines.opensim_engine import opensim_module

        osim = opensim_module()
        self.model = osim.Model(str(path))
        self.state = self.model.initSystem()
        coords = self.model.getCoordinateSet()
        self.coordinates = [coords.get(name) for name in COORDINATE_NAMES]
        self.wrist = [coords.get(name) for name in physics.WRIST_COORDINATES]
        self.actuators = {}
        forces = self.model.getForceSet()
        for i in range(forces.getSize()):
            force = forces.get(i)
            if force.getConcreteClassName() == "CoordinateActuator":
                actuator = osim.CoordinateActuator.safeDownCast(force)
                self.actuators[actuator.get_coordinate()] = actuator
        for actuator in self.actuators.values():
            actuator.overrideActuation(self.state, True)

    def accelerations(self, q, qdot, tau) -> np.ndarray:
        """udot (18,) of every coordinate for q, qdot (18,) and actuator forces tau (5,)."""
        for coordinate, value, speed in zip(self.coordinates, q, qdot, strict=True):
            if not coordinate.getLocked(self.state):
                coordinate.setValue(self.state, float(value), False)
                coordinate.setSpeedValue(self.state, float(speed))
        qp = rps_from_serial(q[None, 8:17])
        rates = velocity_map(qp, FORWARD)[0] @ qdot[11:14]  # the RPS variables' rates
        values = physics.wrist_values(q)[0]
        speeds = [rates[VARIABLE_INDEX[v]] for v in physics.WRIST_VARIABLES]
        for coordinate, value, speed in zip(self.wrist, values, speeds, strict=True):
            coordinate.setValue(self.state, float(value), False)
            coordinate.setSpeedValue(self.state, float(speed))
        for name, force in zip(ACTUATED_COORDINATES, tau, strict=True):
            self.actuators[name].setOverrideActuation(self.state, float(force))
        self.model.realizeAcceleration(self.state)
        return np.array([c.getAccelerationValue(self.state) for c in self.coordinates])


@pytest.fixture(scope="module")
def opensim_chains(models, tmp_path_factory):
    out = {}
    for arm, model in models.items():
        (path,) = osim_writer.write(model, tmp_path_factory.mktemp(f"dyn_osim_{arm}"))
        out[arm] = OpenSimChain(path)
    return out


@pytest.mark.parametrize("arm", ARMS)
def test_the_osim_has_an_actuator_on_every_actuated_coordinate_and_locks_the_passive(
        opensim_chains, models, arm):  # fmt: skip
    chain = opensim_chains[arm]
    assert sorted(chain.actuators) == sorted(ACTUATED_COORDINATES)
    forces = chain.model.getForceSet()
    names = {forces.get(i).getName() for i in range(forces.getSize())}
    assert {"wrist_alpha_friction", "wrist_beta_friction"} <= names  # Table 2's wrist rows
    assert not any(name.startswith("rail") and name.endswith("_friction")
                   for name in names)  # fmt: skip  # no per-rail rows
    for spec, coordinate in zip(models[arm].coordinates, chain.coordinates, strict=True):
        assert coordinate.getLocked(chain.state) == (spec.role == PASSIVE)


@pytest.mark.parametrize("arm", ARMS)
def test_opensim_realizes_the_accelerations_of_our_inverse_dynamics(opensim_chains, models,
                                                                    arm):  # fmt: skip
    model = models[arm]
    dyn = Dynamics(model)
    u, du, ddu = sample_states(dyn, STATES, seed=1)
    state = dyn.state(u)
    tau = dyn.inverse(u, du, ddu)
    qdot = np.einsum("nij,nj->ni", dyn.velocity_map_at(state), du)
    chain = opensim_chains[arm]
    index = [COORDINATE_INDEX[name] for name in ACTUATED_COORDINATES]
    worst = 0.0
    for k in range(STATES):
        udot = chain.accelerations(state.q[k], qdot[k], tau[k])
        assert np.max(np.abs(chain.state.getQErr().to_numpy())) < 1e-12  # the loops are closed
        worst = max(worst, relative(udot[index], ddu[k]))
    assert worst < 1e-6


@pytest.mark.parametrize("arm", ARMS)
def test_opensim_forward_dynamics_equals_ours(opensim_chains, models, arm):
    """Forces drawn within the actuators' limits; OpenSim's accelerations of all 18
    coordinates equal ours, the dependent ones through T u_ddot + T_dot u_dot."""
    model = models[arm]
    dyn = Dynamics(model)
    u, du, _ = sample_states(dyn, STATES, seed=2)
    rng = np.random.default_rng(3)
    effort = np.array([model.coordinate(name).effort for name in ACTUATED_COORDINATES])
    tau = rng.uniform(-1, 1, (STATES, 5)) * effort
    ddu = dyn.forward(u, du, tau)
    state = dyn.state(u)
    velocity_map = dyn.velocity_map_at(state)
    qdot = np.einsum("nij,nj->ni", velocity_map, du)
    # q_ddot = T u_ddot + T_dot u_dot; T_dot u_dot from the same map at u_ddot = 0.
    qddot_bias = dyn.accelerations_at(state, du, np.zeros_like(du))
    qddot = np.einsum("nij,nj->ni", velocity_map, ddu) + qddot_bias
    chain = opensim_chains[arm]
    moving = [c.q - 1 for c in model.coordinates if c.role != PASSIVE]
    worst = 0.0
    for k in range(STATES):
        udot = chain.accelerations(state.q[k], qdot[k], tau[k])
        worst = max(worst, relative(udot[moving], qddot[k, moving]))
    assert worst < 1e-6


# --------------------------------------------------------------------------------------
# Pinocchio


def without_stand_ins(path, model) -> str:
    """The URDF's text without the stand-in inertials of the links the model holds massless
    (written so that Gazebo and pybullet load the robot; the model, and so the dynamics,
    has no mass there)."""
    from lxml import etree

    tree = etree.parse(str(path))
    massless = {b.name for b in model.bodies if b.inertial is None}
    massless |= {c.frame_1 for c in model.closures} | {c.frame_2 for c in model.closures}
    removed = 0
    for link in tree.iterfind("link"):
        if link.get("name") in massless:
            for inertial in link.findall("inertial"):
                link.remove(inertial)
                removed += 1
    assert removed > 0
    return etree.tostring(tree, encoding="unicode")


@pytest.fixture(scope="module")
def pinocchio_chains(models, tmp_path_factory):
    import pinocchio as pin

    out, open_trees = {}, {}
    for arm, model in models.items():
        (path,) = urdf_writer.write(model, tmp_path_factory.mktemp(f"dyn_urdf_{arm}"))
        full = pin.buildModelFromXML(without_stand_ins(path, model))
        q_ref = np.zeros(full.nq)
        for spec in model.coordinates:
            q_ref[full.joints[full.getJointId(spec.name)].idx_q] = spec.default
        locked = [full.getJointId(c.name) for c in model.coordinates if c.role == PASSIVE]
        reduced = pin.buildReducedModel(full, locked, q_ref)
        reduced.gravity.linear = np.asarray(GRAVITY)
        full.gravity.linear = np.asarray(GRAVITY)
        open_trees[arm] = full
        constraints = pin.StdVec_RigidConstraintModel()
        for closure in model.closures:
            one, two = (reduced.frames[reduced.getFrameId(name)]
                        for name in (closure.frame_1, closure.frame_2))  # fmt: skip
            constraints.append(pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D, reduced, one.parentJoint, one.placement,
                two.parentJoint, two.placement, pin.ReferenceFrame.LOCAL))  # fmt: skip
        datas = pin.StdVec_RigidConstraintData()
        for constraint in constraints:
            datas.append(constraint.createData())
        data = reduced.createData()
        pin.initConstraintDynamics(reduced, data, constraints, datas)
        out[arm] = (reduced, data, constraints, datas)
    out["open_tree"] = open_trees  # arm -> the full (18-joint) model, for its RNEA
    return out


@pytest.mark.parametrize("arm", ARMS)
def test_pinocchio_constrained_forward_dynamics_equals_ours(pinocchio_chains, frictionless,
                                                            arm):  # fmt: skip
    import pinocchio as pin

    reduced, data, constraints, datas = pinocchio_chains[arm]
    dyn: Dynamics = frictionless[arm]
    u, du, _ = sample_states(dyn, STATES, seed=4)
    rng = np.random.default_rng(5)
    tau = rng.uniform(-1, 1, (STATES, 5)) * np.array([5.0, 5.0, 20.0, 20.0, 20.0])
    ddu = dyn.forward(u, du, tau)
    state = dyn.state(u)
    qdot = np.einsum("nij,nj->ni", dyn.velocity_map_at(state), du)
    names = [reduced.names[j] for j in range(1, reduced.njoints)]
    assert len(names) == 11  # q6, q8 and the wrist's nine: the passive joints are locked
    joints = {name: reduced.joints[reduced.getJointId(name)] for name in names}
    settings = pin.ProximalSettings(1e-14, 0.0, 50)
    worst = 0.0
    for k in range(STATES):
        q, v, force = np.zeros(reduced.nq), np.zeros(reduced.nv), np.zeros(reduced.nv)
        for name, joint in joints.items():
            q[joint.idx_q] = state.q[k, COORDINATE_INDEX[name]]
            v[joint.idx_v] = qdot[k, COORDINATE_INDEX[name]]
        for name, value in zip(ACTUATED_COORDINATES, tau[k], strict=True):
            force[joints[name].idx_v] = value
        acc = pin.constraintDynamics(reduced, data, q, v, force, constraints, datas, settings)
        got = np.array([acc[joints[name].idx_v] for name in ACTUATED_COORDINATES])
        worst = max(worst, relative(got, ddu[k]))
    assert worst < 1e-8


@pytest.mark.parametrize("arm", ARMS)
def test_pinocchio_loop_forces_equal_ours(pinocchio_chains, frictionless, arm):
    """The loop forces of our constraint_forces(u, du, tau=...) equal Pinocchio's
    constraint multipliers (data.lambda_c: the force on frame one, the rail tip, in that
    frame's axes, LOCAL), turned to frame 0 by the tip's world rotation."""
    import pinocchio as pin

    reduced, data, constraints, datas = pinocchio_chains[arm]
    dyn: Dynamics = frictionless[arm]
    u, du, _ = sample_states(dyn, 20, seed=6)
    rng = np.random.default_rng(7)
    tau = rng.uniform(-1, 1, (20, 5)) * np.array([5.0, 5.0, 20.0, 20.0, 20.0])
    loads = dyn.constraint_forces(u, du, tau=tau)
    state = dyn.state(u)
    qdot = np.einsum("nij,nj->ni", dyn.velocity_map_at(state), du)
    joints = {reduced.names[j]: reduced.joints[j] for j in range(1, reduced.njoints)}
    settings = pin.ProximalSettings(1e-14, 0.0, 50)
    worst = 0.0
    for k in range(20):
        q, v, force = np.zeros(reduced.nq), np.zeros(reduced.nv), np.zeros(reduced.nv)
        for name, joint in joints.items():
            q[joint.idx_q] = state.q[k, COORDINATE_INDEX[name]]
            v[joint.idx_v] = qdot[k, COORDINATE_INDEX[name]]
        for name, value in zip(ACTUATED_COORDINATES, tau[k], strict=True):
            force[joints[name].idx_v] = value
        pin.constraintDynamics(reduced, data, q, v, force, constraints, datas, settings)
        theirs = []
        for i, constraint in enumerate(constraints):
            tip = data.oMi[constraint.joint1_id] * constraint.joint1_placement
            theirs.append(tip.rotation @ data.lambda_c[3 * i:3 * i + 3])
        worst = max(worst, relative(loads.closure[k], np.array(theirs)))
    assert worst < 1e-8


@pytest.mark.parametrize("arm", ARMS)
def test_pinocchio_open_tree_rnea_gives_our_locked_joint_loads(pinocchio_chains,
                                                                frictionless, arm):  # fmt: skip
    """Pinocchio's RNEA of the full 18-joint tree at the chain's q, q_dot, q_ddot equals our
    open-tree forces; on the locked joints (which the loops do not reach) it is the load
    that holds them."""
    import pinocchio as pin

    full = pinocchio_chains["open_tree"][arm]
    data = full.createData()
    dyn: Dynamics = frictionless[arm]
    u, du, ddu = sample_states(dyn, 20, seed=8)
    loads = dyn.constraint_forces(u, du, ddu)
    state = dyn.state(u)
    qdot = np.einsum("nij,nj->ni", dyn.velocity_map_at(state), du)
    qddot = dyn.accelerations_at(state, du, ddu)
    joints = [full.joints[full.getJointId(name)] for name in COORDINATE_NAMES]
    passive = [COORDINATE_INDEX[name] for name in loads.passive_names]
    worst_tree = worst_passive = 0.0
    for k in range(20):
        q, v, a = np.zeros(full.nq), np.zeros(full.nv), np.zeros(full.nv)
        for i, joint in enumerate(joints):
            q[joint.idx_q], v[joint.idx_v], a[joint.idx_v] = state.q[k, i], qdot[k, i], qddot[k, i]
        theirs = pin.rnea(full, data, q, v, a)
        theirs = np.array([theirs[joint.idx_v] for joint in joints])
        worst_tree = max(worst_tree, relative(loads.open_tree[k], theirs))
        worst_passive = max(worst_passive, relative(loads.passive[k], theirs[passive]))
    assert worst_tree < 1e-10
    assert worst_passive < 1e-10

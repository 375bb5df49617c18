"""One robot in simulation: the same stops and effort limits in OpenSim, MuJoCo and the
closed-chain dynamics, MuJoCo's loops under motor-driven impacts, and changing a passive
setting of a running MuJoCo simulation (both arms)."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from meii_model.dynamics import ACTUATED_COORDINATES, Dynamics
from meii_model.engines import mjcf_engine
from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.robot import physics
from meii_model.robot.model import ARMS, build_model
from meii_model.robot.subject import SubjectSettings
from meii_model.validate import tolerances
from meii_model.writers import mjcf

pytest.importorskip("opensim")

MODELS = {arm: build_model(arm) for arm in ARMS}
#: Penetrations (beyond the ramp) and speeds at which the stop laws are compared.
PENETRATIONS = (2e-5, 1e-3, 4e-3)
SPEEDS = (-0.6, -0.05, 0.0, 0.02, 0.4)


@pytest.fixture(scope="module")
def engines(tmp_path_factory):
    """arm -> (OpenSimEngine, MjcfEngine) of a default build (no meshes needed)."""
    from meii_model.commands.build import build
    from meii_model.engines import opensim_engine

    out = {}
    for arm in ARMS:
        folder = build(arm, out=tmp_path_factory.mktemp(f"sim_{arm}") / arm,
                       formats="osim,mjcf").out_dir  # fmt: skip
        out[arm] = (opensim_engine.load(folder / "meii_exo.osim"),
                    mjcf_engine.load(folder / "meii_exo.xml", meshes=False))  # fmt: skip
    return out


def opensim_stop_force(engine, stop, q, speed) -> float:
    """The generalized force OpenSim's stop force applies at ``q`` (the other coordinates
    at the default pose) moving at ``speed``: its inverse-dynamics residual."""
    from meii_model.engines.opensim_engine import opensim_module

    osim = opensim_module()
    state = osim.State(engine.state)
    coordinate = engine.model.getCoordinateSet().get(stop.coordinate)
    coordinate.setValue(state, float(q), False)
    coordinate.setSpeedValue(state, float(speed))
    force = engine.model.getForceSet().get(f"{stop.coordinate}_stop")
    solver = osim.InverseDynamicsSolver(engine.model)
    zero = osim.Vector(state.getNU(), 0.0)
    residual = []
    for applied in (False, True):
        force.setAppliesForce(state, applied)
        engine.model.realizeDynamics(state)
        residual.append(solver.solve(state, zero).to_numpy().copy())
    force.setAppliesForce(state, True)
    slot = engine.speed_index[COORDINATE_NAMES.index(stop.coordinate)]
    return float(residual[0][slot] - residual[1][slot])


def mujoco_stop_force(engine, stop, q, speed) -> float:
    """The limit constraint's force MuJoCo applies at ``q`` moving at ``speed`` and at rest
    otherwise: ``mj_inverse`` at zero acceleration (the soft constraint's force is then its
    spring-damper alone, without the 0.1% inertia it adds)."""
    model, data = engine.model, engine.data
    mujoco.mj_resetDataKeyframe(model, data, 0)
    joint = model.joint(stop.coordinate)
    data.qpos[joint.qposadr[0]] = q
    data.qvel[:] = 0.0
    data.qvel[joint.dofadr[0]] = speed
    data.qacc[:] = 0.0
    mujoco.mj_inverse(model, data)
    limit = (data.efc_type == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT) & (
        data.efc_id == joint.id)
    rows = np.flatnonzero(limit)
    if rows.size == 0:
        return 0.0
    side = 1.0 if q < stop.lower else -1.0  # the row's direction: back into the range
    return side * float(data.efc_force[rows[0]])


@pytest.mark.parametrize("arm", ARMS)
def test_every_engine_holds_the_stop_law(engines, arm):
    """Beyond each actuated joint's limit, the .osim's stop force (as OpenSim applies it),
    MuJoCo's limit (as its solver computes it) and the closed-chain dynamics' stop term are
    one spring-damper, K = 20000 and B = 100, that only pushes: inside the range all are 0."""
    os_engine, mj_engine = engines[arm]
    model = MODELS[arm]
    dyn = Dynamics(model, friction=False, beyond_travel=True)
    for stop in physics.hard_stops(model):
        k = ACTUATED_COORDINATES.index(stop.coordinate)
        for r in PENETRATIONS:
            for limit, side in ((stop.upper, 1.0), (stop.lower, -1.0)):
                q = limit + side * r
                for v in SPEEDS:
                    want = -side * max(0.0, stop.stiffness * r + stop.damping * side * v)
                    u, du = np.zeros((1, 5)), np.zeros((1, 5))
                    u[0, k], du[0, k] = q, v
                    dynamics = float(dyn.stop_forces(u, du)[0, k])
                    here = (stop.coordinate, q, v)
                    assert opensim_stop_force(os_engine, stop, q, v) == pytest.approx(
                        want, rel=1e-9, abs=1e-9), here
                    assert mujoco_stop_force(mj_engine, stop, q, v) == pytest.approx(
                        want, rel=1e-9, abs=1e-9), here
                    assert dynamics == pytest.approx(want, rel=1e-9, abs=1e-9), here
        inside = (stop.lower + stop.upper) / 2
        assert opensim_stop_force(os_engine, stop, inside, 1.0) == 0.0
        assert mujoco_stop_force(mj_engine, stop, inside, 1.0) == 0.0


@pytest.mark.parametrize("arm", ARMS)
def test_mujocos_loops_hold_under_motor_driven_impacts(engines, arm):
    """Every motor at its effort limit, all one way or all the other: the joints hit their
    stops (up to 50 N on a rail) and the loops stay within DROP_GAP; the motors clamp a
    control beyond the limit to it."""
    _, engine = engines[arm]
    model, data = engine.model, engine.data
    motors = [model.actuator(mjcf.motor_name(n)).id for n in ACTUATED_COORDINATES]
    efforts = np.array([MODELS[arm].coordinate(n).effort for n in ACTUATED_COORDINATES])
    pairs = engine._closure_sites()
    for sign in (1.0, -1.0):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.ctrl[motors] = 3.0 * sign * efforts  # three times the limit: clamped to it
        worst = 0.0
        for _ in range(int(round(0.3 / model.opt.timestep))):
            mujoco.mj_step(model, data)
            worst = max(worst, max(float(np.linalg.norm(data.site_xpos[a] - data.site_xpos[b]))
                                   for a, b in pairs))  # fmt: skip
        np.testing.assert_allclose(data.actuator_force[motors], sign * efforts, rtol=1e-12)
        assert sum(w.number for w in data.warning) == 0
        assert worst <= tolerances.DROP_GAP, (sign, worst)
        rail1 = data.qpos[engine.qpos_index[COORDINATE_NAMES.index("rail1_translation")]]
        assert abs(rail1 - (0.133 if sign > 0 else 0.05)) < 0.02  # driven to a stop's reach


@pytest.mark.parametrize("arm", ARMS)
def test_a_passive_setting_changed_at_run_time_is_a_rebuilt_model(tmp_path, arm):
    """``set_passive`` sets a lock's target and its joint together: the simulation then is
    the model built with the new setting, bit for bit; the lock's target alone slams the arm
    towards it and opens the loops. The holding forces come from the rebuilt model."""
    old = SubjectSettings()
    new = replace(old, shoulder_abduction=math.radians(30.0), counterweight=0.1)
    paths = {}
    for label, subject in (("old", old), ("new", new)):
        path = tmp_path / label / mjcf.FILENAME
        path.parent.mkdir()
        path.write_bytes(mjcf.to_bytes(build_model(arm, subject)))
        paths[label] = path
    runs = {}
    for label in ("changed", "rebuilt", "lock only"):
        engine = mjcf_engine.load(paths["new" if label == "rebuilt" else "old"], meshes=False)
        model, data = engine.model, engine.data
        mujoco.mj_resetDataKeyframe(model, data, 0)
        settings = {"shoulder_abduction": new.shoulder_abduction,
                    "counterweight": new.counterweight}  # fmt: skip
        if label == "changed":
            mjcf_engine.set_passive(model, data, settings)
        elif label == "lock only":
            for name, value in settings.items():
                model.eq_data[model.equality(mjcf.lock_name(name)).id][0] = value
        gaps = []
        for _ in range(200):
            mujoco.mj_step(model, data)
            gaps.append(max(float(np.linalg.norm(data.site_xpos[a] - data.site_xpos[b]))
                            for a, b in engine._closure_sites()))  # fmt: skip
        runs[label] = (data.qpos[list(engine.qpos_index)].copy(), max(gaps))
    assert np.array_equal(runs["changed"][0], runs["rebuilt"][0])
    assert runs["changed"][1] <= tolerances.DROP_GAP
    # a later reset to the keyframe starts where the new locks hold: the rebuilt keyframe
    changed = mjcf_engine.load(paths["old"], meshes=False)
    rebuilt = mjcf_engine.load(paths["new"], meshes=False)
    mjcf_engine.set_passive(changed.model, changed.data, settings)
    assert np.array_equal(changed.model.key_qpos, rebuilt.model.key_qpos)
    # the trap the helper avoids: the lock slams the arm to its target (30 deg in 50 ms),
    # which opens the loops and throws the elbow
    assert runs["lock only"][1] > 10 * tolerances.DROP_GAP
    assert np.max(np.abs(runs["lock only"][0] - runs["rebuilt"][0])) > 1e-2
    # The gravity to compensate is the rebuilt model's: the settings turn the arm's weight.
    u = np.array([[0.0, 0.0, 0.12, 0.12, 0.12]])
    before = Dynamics(build_model(arm, old)).gravity_compensation(u)
    after = Dynamics(build_model(arm, new)).gravity_compensation(u)
    assert np.max(np.abs(after - before)) > 0.1


@pytest.mark.parametrize("settings", [
    {"counterweight": 0.1, "not_a_joint": 0.0},
    {"counterweight": 0.1, "shoulder_abduction": math.radians(170.0)},
    {"counterweight": float("nan")},
    {"counterweight": "heavy"},
    {"elbow_flexion": 0.0},  # actuated: no lock
], ids=["unknown name", "beyond the range", "NaN", "not a number", "not passive"])
def test_a_bad_run_time_setting_is_refused_and_changes_nothing(tmp_path, settings):
    path = tmp_path / mjcf.FILENAME
    path.write_bytes(mjcf.to_bytes(build_model("right")))
    engine = mjcf_engine.load(path, meshes=False)
    model, data = engine.model, engine.data
    mujoco.mj_resetDataKeyframe(model, data, 0)
    before = (model.eq_data.copy(), model.key_qpos.copy(), data.qpos.copy())
    with pytest.raises(InputError, match=r"not a locked \(passive\) joint|a finite value within"):
        mjcf_engine.set_passive(model, data, settings)
    after = (model.eq_data, model.key_qpos, data.qpos)
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))

"""The MJCF in MuJoCo: the model's robot with its loops closed, for both arms and up axes."""

from __future__ import annotations

import shutil

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.engines import mjcf_engine
from meii_model.kinematics.rps import FORWARD, VARIABLE_INDEX, solve_rps
from meii_model.kinematics.serial import ACTUATED, COORDINATE_NAMES, PASSIVE
from meii_model.params import ACTUATED as HARDWARE
from meii_model.params import GRAVITY
from meii_model.robot import physics
from meii_model.robot.meshes import committed_mesh_dir
from meii_model.robot.model import ARMS, Inertial, build_model
from meii_model.robot.subject import SubjectSettings
from meii_model.validate import tolerances
from meii_model.writers import WriteOptions, mjcf, srdf
from meii_model.writers._format import Z_UP_ROTATION, fmt_vec
from tests.conftest import REPO, configurations

MODELS = {arm: build_model(arm) for arm in ARMS}
CASES = [(arm, up) for arm in ARMS for up in ("y", "z")]
Q_BATCH = st.lists(configurations(MODELS["right"]), min_size=1, max_size=3).map(np.array)


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict:
    """(arm, up) -> the MJCF file, beside a copy of the arm's committed meshes."""
    out = {}
    for arm, up in CASES:
        folder = tmp_path_factory.mktemp(f"mjcf_{arm}_{up}")
        shutil.copytree(committed_mesh_dir(arm), folder / "meshes")
        out[arm, up] = mjcf.write(MODELS[arm], folder, WriteOptions(up=up))[0]
    return out


@pytest.fixture(scope="module")
def engines(written) -> dict:
    return {case: mjcf_engine.load(path) for case, path in written.items()}


def in_frame0(engine, poses, up):
    if up == "y":
        return poses
    inverse = np.linalg.inv(poses["world_y_up"])
    return {k: inverse @ v for k, v in poses.items()}


@pytest.mark.parametrize("case", CASES)
def test_mujoco_loads_it_with_its_meshes_and_no_warning(written, case, tmp_path, monkeypatch,
                                                        capfd):  # fmt: skip
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to MUJOCO_LOG.TXT here
    model = mujoco.MjModel.from_xml_path(str(written[case]))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    for _ in range(50):
        mujoco.mj_step(model, data)
    assert model.nmesh == sum(2 for b in MODELS[case[0]].bodies if b.mesh)
    assert model.ngeom == model.nmesh
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert "WARNING" not in capfd.readouterr().out
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("case", CASES)
def test_names_and_addresses_are_the_manifests(engines, case):
    arm, up = case
    model, engine = MODELS[arm], engines[case]
    names = mjcf.qpos_coordinates(model)
    assert sorted(names[:18]) == sorted(COORDINATE_NAMES)
    assert names[18:] == physics.WRIST_COORDINATES  # the wrist body's, after q1..q18
    for k, name in enumerate(names):
        joint = engine.model.joint(name)
        assert (int(joint.qposadr[0]), int(joint.dofadr[0])) == (k, k)
    bodies = {b.name for b in model.bodies} | ({"world_y_up"} if up == "z" else set())
    assert set(engine.bodies) == bodies | {physics.WRIST_BODY}
    closure_sites = {f for c in model.closures for f in (c.frame_1, c.frame_2)}
    assert set(engine.sites) == closure_sites | {mjcf.RING_WELD_SITE, mjcf.WRIST_WELD_SITE}


@settings(max_examples=10, deadline=None)
@given(q=Q_BATCH)
def test_every_body_and_closure_site_is_where_the_model_puts_it(engines, q):
    for (arm, up), engine in engines.items():
        model = MODELS[arm]
        poses = in_frame0(engine, engine.link_poses(q), up)
        expected = model.link_poses(q)
        for body in model.bodies:
            name = WriteOptions(up=up).frame0_link() if body.name == model.root else body.name
            assert np.max(np.abs(poses[name] - expected[body.name])) < 1e-12, body.name
        for c in model.closures:
            tip, ring = poses[c.frame_1][:, :3, 3], poses[c.frame_2][:, :3, 3]
            assert np.max(np.linalg.norm(tip - ring, axis=-1)) < tolerances.CLOSURE


@pytest.mark.parametrize("case", CASES)
def test_gravity_is_minus_y_of_frame_0(engines, case):
    gravity = np.array(GRAVITY)
    expected = Z_UP_ROTATION @ gravity if case[1] == "z" else gravity
    assert np.array_equal(engines[case].model.opt.gravity, expected)
    if case[1] == "z":
        assert np.array_equal(expected, [0.0, 0.0, GRAVITY[1]])


@pytest.mark.parametrize("case", CASES)
def test_the_neutral_keyframe_closes_the_loops_and_meets_the_locks(engines, case):
    arm = case[0]
    engine, model = engines[case], MODELS[arm]
    qpos = engine.model.key("neutral").qpos
    assert np.array_equal(qpos[list(engine.qpos_index)], model.default_q)
    wrist = physics.wrist_body(model)
    assert qpos[list(engine.aux_qpos)].tolist() == [c.default for c in wrist.coordinates]
    residuals = engine.equality_residuals(None)
    assert set(residuals) == {c.name for c in model.closures} | {
        mjcf.lock_name(c.name) for c in model.coordinates if c.role == PASSIVE} | {wrist.weld}
    assert max(float(r[0]) for r in residuals.values()) <= tolerances.CLOSURE


def test_the_locks_hold_a_subjects_settings():
    subject = SubjectSettings(shoulder_abduction=0.2, slide_height=0.31, handle_position=0.01)
    model = build_model("left", subject)
    root = etree.fromstring(mjcf.to_bytes(model))
    locks = {el.get("joint1"): float(el.get("polycoef").split()[0])
             for el in root.iterfind("equality/joint")}  # fmt: skip
    assert locks == {c.name: c.default for c in model.coordinates if c.role == PASSIVE}
    assert locks["shoulder_abduction"] == 0.2


@pytest.mark.parametrize("case", CASES)
def test_motors_ranges_and_joint_friction_come_from_the_model(engines, case):
    arm = case[0]
    engine, model = engines[case], MODELS[arm]
    m = engine.model
    assert m.nu == len(HARDWARE)
    for k in range(m.nu):
        name = COORDINATE_NAMES[[i for i in range(18)
                                 if engine.dof_index[i] == m.actuator_trnid[k, 0]][0]]  # fmt: skip
        limit = HARDWARE[name]
        assert list(m.actuator_ctrlrange[k]) == [-limit.effort, limit.effort]
        assert list(m.actuator_forcerange[k]) == [-limit.effort, limit.effort]
    for c in model.coordinates:
        joint = m.joint(c.name)
        assert list(joint.range) == [c.lower, c.upper]
        assert bool(m.jnt_limited[joint.id]) == (c.role == ACTUATED)
    rows = {f.variable: f for f in model.friction}
    rows["wrist_alpha"], rows["wrist_beta"] = rows["alpha"], rows["beta"]
    for name in ("elbow_flexion", "forearm_pronation", "wrist_alpha", "wrist_beta"):
        dof = m.jnt_dofadr[m.joint(name).id]
        assert m.dof_damping[dof] == rows[name].viscous
        assert m.dof_frictionloss[dof] == rows[name].static
        # MuJoCo's frictionloss, as it compiles it, is Table 2's ramp s sat(v / v0)
        law = engine.soft_law(name)
        assert law["friction_ramp"] == pytest.approx(rows[name].static / 0.01, rel=1e-12)
    for rail in physics.RAILS:  # no wrist friction on the rails: it is on the wrist body
        dof = m.jnt_dofadr[m.joint(rail).id]
        assert (m.dof_damping[dof], m.dof_frictionloss[dof]) == (0.0, 0.0)
    assert m.ntendon == 0
    for stop in physics.hard_stops(model):  # the stops, as MuJoCo compiles them: K and B
        law = engine.soft_law(stop.coordinate)
        assert law["stiffness"] == pytest.approx(physics.STOP_STIFFNESS, rel=1e-12)
        assert law["damping"] == pytest.approx(physics.STOP_DAMPING, rel=1e-12)
        assert law["limit_inertia"] * law["weight"] < 1.1e-3  # what the soft row adds


def _compiled(data: bytes):
    """MuJoCo's compiled model of an MJCF's bytes, meshes left out (the inertials are
    explicit, so nothing the dynamics needs is in them)."""
    tree = etree.ElementTree(etree.fromstring(data))
    return mujoco.MjModel.from_xml_string(mjcf_engine.without_meshes(tree).decode())


@pytest.mark.parametrize("arm", ARMS)
def test_the_writers_inverse_weights_are_mujocos(arm):
    """The writer scales the direct-form stops and friction by the tree's inverse inertia
    at qpos0: MuJoCo's own ``dof_invweight0``, with and without the wrist body."""
    model = MODELS[arm]
    for mode in ("exact", "rails"):
        m = _compiled(mjcf.to_bytes(model, WriteOptions(wrist_friction=mode)))
        wrist = physics.wrist_body(model) if mode == "exact" else None
        for name, weight in mjcf.inverse_weights(model, wrist).items():
            dof = m.jnt_dofadr[m.joint(name).id]
            assert weight == pytest.approx(m.dof_invweight0[dof], rel=1e-12), (mode, name)


@pytest.mark.parametrize("arm", ARMS)
def test_a_rails_build_carries_the_wrist_rows_on_each_rail_as_the_urdf_does(arm, tmp_path):
    """``--wrist-friction rails``: no tendon; each rail's damping is ``sum_rows b J_row,i^2``
    and its frictionloss ``sum_rows s |J_row,i|`` with ``J = d(alpha, beta)/d(l_i)`` of a
    small rail move from the reference pose (level wrist, rails at 0.12 m; the wrist solved
    forward), the URDF's ``<dynamics>`` values; the ramp MuJoCo compiles keeps the rows'
    slope at rest through the map, ``sum_rows s |J_row,i| / (v0 / |J_row,i|)``."""
    from meii_model.writers import urdf

    model = MODELS[arm]
    path = mjcf.write(model, tmp_path, WriteOptions(wrist_friction="rails"))[0]
    engine = mjcf_engine.load(path, meshes=False)
    m = engine.model
    assert m.nq == 18 and m.ntendon == 0
    qp0 = physics.reference_rps(model)
    step = 1e-7
    rows = [f for f in model.friction if f.variable in ("alpha", "beta")]
    dynamics = {j.get("name"): j.find("dynamics") for j in urdf.to_element(model).iter("joint")}
    for i, rail in enumerate(physics.RAILS):
        move = np.zeros(3)
        move[i] = step
        qp1 = solve_rps(qp0[3:6] + move, given=FORWARD).q[0]
        jac = [(qp1[VARIABLE_INDEX[f.variable]] - qp0[VARIABLE_INDEX[f.variable]]) / step
               for f in rows]  # fmt: skip
        dof = m.jnt_dofadr[m.joint(rail).id]
        viscous = sum(f.viscous * j * j for f, j in zip(rows, jac, strict=True))
        static = sum(f.static * abs(j) for f, j in zip(rows, jac, strict=True))
        slope = sum(f.static * j * j / f.smoothing_velocity for f, j in zip(rows, jac,
                                                                             strict=True))
        assert m.dof_damping[dof] == pytest.approx(viscous, rel=1e-5)
        assert m.dof_frictionloss[dof] == pytest.approx(static, rel=1e-5)
        assert (m.dof_damping[dof], m.dof_frictionloss[dof]) == (
            float(dynamics[rail].get("damping")), float(dynamics[rail].get("friction")))
        assert engine.soft_law(rail)["friction_ramp"] == pytest.approx(slope, rel=1e-5)


@pytest.mark.parametrize("case", [("right", "y"), ("left", "z")])
def test_a_one_second_passive_drop_keeps_the_loops_closed_and_the_stops(engines, case):
    arm, _ = case
    drop = engines[case].drop(1.0, every=10)
    assert np.max(drop.gap) <= tolerances.DROP_GAP
    assert drop.warnings == 0
    for c in MODELS[arm].coordinates:
        values = drop.q[:, c.q - 1]
        if c.role == ACTUATED:
            slack = tolerances.STOP_ANGLE if c.kind == "revolute" else tolerances.STOP_LENGTH
            assert c.lower - slack <= values.min() and values.max() <= c.upper + slack, c.name
        elif c.role == PASSIVE:  # locked
            assert np.max(np.abs(values - c.default)) < 1e-4, c.name
    moved = np.ptp(drop.q, axis=0)
    assert moved[COORDINATE_NAMES.index("rail1_translation")] > 1e-3  # it does drop


@pytest.mark.parametrize("arm", ARMS)
def test_the_exo_never_touches_itself_but_touches_anything_else(arm):
    """Every pair of the exo's bodies with collision geometry is excluded (the SRDF's
    disabled pairs among them), so that its hulls, which overlap where the real parts pass
    through each other's openings, make no contact; a body that is not the exo's (a sphere
    where the wrist ring is) still touches the ring's hull."""
    model = MODELS[arm]
    root = etree.fromstring(mjcf.to_bytes(model))
    excluded = {frozenset((e.get("body1"), e.get("body2")))
                for e in root.iterfind("contact/exclude")}
    hulls = [b.name for b in model.bodies if b.collision_mesh is not None]
    assert excluded == {frozenset((a, b)) for i, a in enumerate(hulls) for b in hulls[i + 1:]}
    disabled = {frozenset((e.get("link1"), e.get("link2")))
                for e in etree.fromstring(srdf.to_bytes(model)).iterfind("disable_collisions")}
    assert {pair for pair in disabled if pair <= set(hulls)} <= excluded
    ring = model.link_poses(model.default_q[None])["wrist_ring"][0, :3, 3]
    etree.SubElement(root.find("worldbody"), "geom", name="visitor", type="sphere",
                     size="0.03", pos=fmt_vec(ring))  # fmt: skip
    root.find("compiler").set("meshdir", str(committed_mesh_dir(arm)))
    m = mujoco.MjModel.from_xml_string(etree.tostring(root).decode())
    data = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, data, 0)
    mujoco.mj_forward(m, data)
    pairs = {frozenset((m.body(m.geom_bodyid[c.geom1]).name, m.body(m.geom_bodyid[c.geom2]).name))
             for c in data.contact[: data.ncon]}  # fmt: skip
    assert pairs and all("world" in pair for pair in pairs), pairs


@pytest.mark.parametrize("case", CASES)
def test_inertials_are_the_models_and_massless_moving_bodies_get_the_stand_in(engines, case):
    arm = case[0]
    engine, model = engines[case], MODELS[arm]
    m = engine.model
    stand_in = Inertial.stand_in()
    wrist = physics.wrist_body(model)
    shares = {wrist.ring: wrist.ring_inertial, wrist.name: wrist.inertial}
    for body in [*model.bodies[1:], wrist]:
        b = m.body(body.name)
        inertial = shares.get(body.name) or body.inertial or stand_in
        assert b.mass[0] == inertial.mass
        assert np.allclose(b.ipos, inertial.com, rtol=0, atol=1e-15)
        principal = np.sort(np.linalg.eigvalsh(inertial.inertia))
        assert np.allclose(np.sort(b.inertia), principal, rtol=1e-12, atol=0)
    total = float(np.sum(m.body_mass))
    assert abs(total - model.total_mass) < tolerances.TOTAL_MASS


def test_numbers_are_written_in_full_and_the_bytes_repeat():
    model = MODELS["left"]
    assert mjcf.to_bytes(model) == mjcf.to_bytes(build_model("left"))
    root = etree.fromstring(mjcf.to_bytes(model))
    mass = float(root.find(".//body[@name='wrist_ring']/inertial").get("mass"))
    assert mass == physics.wrist_body(model).ring_inertial.mass


def test_quaternion_round_trips_every_rotation_of_the_chain():
    for joint in MODELS["left"].joints:
        rot = joint.origin[:3, :3]
        quat = mjcf.quaternion(rot)
        matrix = np.zeros(9)
        mujoco.mju_quat2Mat(matrix, quat)
        assert np.max(np.abs(matrix.reshape(3, 3) - rot)) < 1e-15, joint.name


EXAMPLE_SUBJECT = REPO / "examples" / "subject.toml"


@pytest.fixture(scope="module")
def example_engines(tmp_path_factory) -> dict:
    """arm -> the MJCF of examples/subject.toml (elbow at -45 deg, shoulder abducted 30 deg),
    loaded once, without meshes (the drop needs none: the inertials are explicit)."""
    from meii_model.robot.subject import load_subject

    subject = load_subject(EXAMPLE_SUBJECT)
    out = {}
    for arm in ("right",):
        path = tmp_path_factory.mktemp(f"mjcf_example_{arm}") / mjcf.FILENAME
        model = build_model(arm, subject)
        path.write_bytes(mjcf.to_bytes(model))
        out[arm] = (model, mjcf_engine.load(path, meshes=False))
    return out


@pytest.mark.parametrize("arm", ["right"])  # the left: the README's build, validated
def test_the_example_subjects_drop_keeps_the_loops_closed_and_the_stops(example_engines, arm):
    """The elbow falls from -45 deg onto its +3 deg stop: the hardest landing of the drop,
    where the loop gap peaks (docs/mujoco.md)."""
    model, engine = example_engines[arm]
    drop = engine.drop(1.0)
    assert np.max(drop.gap) <= tolerances.DROP_GAP
    elbow = drop.q[:, COORDINATE_NAMES.index("elbow_flexion")]
    assert np.max(elbow) > model.coordinate("elbow_flexion").upper - 0.01  # it lands on the stop
    for c in model.coordinates:
        if c.role == ACTUATED:
            values = drop.q[:, c.q - 1]
            slack = tolerances.STOP_ANGLE if c.kind == "revolute" else tolerances.STOP_LENGTH
            assert c.lower - slack <= values.min() and values.max() <= c.upper + slack, c.name

"""The written URDF in yourdfpy, Pinocchio, MuJoCo (and the xacro expansion): the same robot.

Every Table 7 frame must sit where the reference kinematics (``frame_poses``, the paper's
transforms) puts it, at configurations across the range of motion with the wrist solved by
the RPS solver; the closure frames must coincide there; the left arm must be the mirror
image of the right.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.engines import mujoco_engine, pinocchio_engine, xacro_engine, yourdfpy_engine
from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATE_NAMES, frame_poses
from meii_model.params import DEFAULT, MASS_PROPERTIES, TABLE2
from meii_model.robot.model import ARMS, MIRROR_TRANSFORM, build_model
from meii_model.writers import WriteOptions, urdf
from meii_model.writers import xacro as xacro_writer
from tests.conftest import configurations

MODELS = {arm: build_model(arm) for arm in ARMS}
M4 = MIRROR_TRANSFORM  # the left arm's mirror M = I - 2 n n^T, homogeneous
LOADERS = {
    "yourdfpy": yourdfpy_engine.load,
    "pinocchio": pinocchio_engine.load,
    "mujoco": mujoco_engine.load,
}
TOLERANCE = 1e-9  # m and rad (rotation-matrix entries)
#: 1 to 4 configurations (N, 18) across the range of motion, wrist solved (tests/conftest.py).
Q_BATCH = st.lists(configurations(MODELS["right"]), min_size=1, max_size=4).map(np.array)


def reference(q, arm: str) -> dict[str, np.ndarray]:
    """World pose of every Table 7 frame: the paper's transforms, mirrored for the left arm."""
    poses = frame_poses(q, DEFAULT.kin)
    return poses if arm == "right" else {f: M4 @ p @ M4 for f, p in poses.items()}


def frame_errors(engine, q, arm: str) -> dict[str, float]:
    """Largest deviation of each Table 7 frame from the reference."""
    poses = engine.link_poses(q)
    ref = reference(q, arm)
    return {
        frame: float(np.max(np.abs(poses[link] - ref[frame])))
        for frame, link in MODELS[arm].frame_bodies.items()
    }


def write_box_meshes(model, mesh_dir) -> int:
    """A small box for every mesh file the model names (stand-ins for meii_model.robot.meshes)."""
    mesh_dir.mkdir(parents=True, exist_ok=True)
    names = [n for b in model.bodies for n in (b.mesh, b.collision_mesh) if n is not None]
    for name in names:
        trimesh.creation.box((0.01, 0.02, 0.03)).export(mesh_dir / name)
    return len(names)


@pytest.fixture(scope="module")
def urdf_paths(tmp_path_factory):
    return {arm: urdf.write(MODELS[arm], tmp_path_factory.mktemp(arm))[0] for arm in ARMS}


@pytest.fixture(scope="module")
def engines(urdf_paths):
    return {(name, arm): load(urdf_paths[arm]) for name, load in LOADERS.items() for arm in ARMS}


def test_pinocchio_has_one_configuration_entry_per_coordinate(engines):
    engine = engines["pinocchio", "right"]
    assert engine.model.nq == engine.model.nv == 18
    assert set(engine.model.names) == {"universe", *COORDINATE_NAMES}
    assert sorted(engine.q_index) == list(range(18))


@pytest.mark.parametrize("arm", ARMS)
def test_every_engine_reports_every_link(engines, arm):
    links = set(engines["yourdfpy", arm].urdf.link_map)
    assert links == {b.name for b in MODELS[arm].bodies} | {
        f for c in MODELS[arm].closures for f in (c.frame_1, c.frame_2)
    }
    for name in LOADERS:
        assert set(engines[name, arm].link_names) == links, name


def test_mujoco_keeps_the_papers_masses_and_table2_dynamics(engines):
    engine = engines["mujoco", "right"]
    model = engine.model
    assert model.njnt == model.nq == 18
    masses = {link: float(model.body_mass[i]) for link, i in engine.bodies.items()}
    massive = {b.name: b.inertial.mass for b in MODELS["right"].bodies if b.inertial}
    assert {link: masses[link] for link in massive} == massive
    assert len(massive) == len(MASS_PROPERTIES)
    bound = float(mujoco_engine.MASS_BOUNDS["boundmass"])
    assert all(m <= bound for link, m in masses.items() if link not in massive)
    for joint, row in (("elbow_flexion", "elbow"), ("forearm_pronation", "forearm")):
        dof = model.jnt_dofadr[model.joint(joint).id]
        assert model.dof_damping[dof] == TABLE2[row].viscous
        assert model.dof_frictionloss[dof] == TABLE2[row].static_friction
    from meii_model.robot import physics

    for joint, (damping, friction) in physics.urdf_dynamics(MODELS["right"]).items():
        dof = model.jnt_dofadr[model.joint(joint).id]  # the rails: the wrist rows' share
        assert model.dof_damping[dof] == damping and model.dof_frictionloss[dof] == friction


@pytest.mark.parametrize("name", list(LOADERS))
@pytest.mark.parametrize("arm", ARMS)
@settings(max_examples=20, deadline=None)
@given(q=Q_BATCH)
def test_every_table7_frame_is_where_the_paper_puts_it(engines, name, arm, q):
    errors = frame_errors(engines[name, arm], q, arm)
    assert max(errors.values()) < TOLERANCE, errors


@pytest.mark.parametrize("arm", ARMS)
@settings(max_examples=25, deadline=None)
@given(q=Q_BATCH)
def test_closure_frames_coincide_where_the_wrist_is_solved(engines, arm, q):
    poses = engines["yourdfpy", arm].link_poses(q)
    for closure in MODELS[arm].closures:
        gap = poses[closure.frame_1][:, :3, 3] - poses[closure.frame_2][:, :3, 3]
        assert np.max(np.linalg.norm(gap, axis=1)) < TOLERANCE, closure.name


@settings(max_examples=20, deadline=None)
@given(q=Q_BATCH)
def test_the_left_arm_is_the_mirror_image_of_the_right(engines, q):
    right = engines["yourdfpy", "right"].link_poses(q)
    left = engines["yourdfpy", "left"].link_poses(q)
    assert set(left) == set(right)
    for link, pose in right.items():
        np.testing.assert_allclose(left[link], M4 @ pose @ M4, atol=TOLERANCE, err_msg=link)


@pytest.mark.parametrize("name", list(LOADERS))
def test_motions_below_10_nanometres_are_not_lost(engines, name):
    # trimesh (under yourdfpy) treats changes and transforms within 1e-8 as none at all.
    q = np.tile(MODELS["right"].default_q, (3, 1))
    q[1, 3] = 4e-9  # slide_height, m
    q[2, 3], q[2, 5] = 4e-9 + 3e-10, -2e-9  # then 0.3 nm more, and the elbow by 2 nrad
    errors = frame_errors(engines[name, "right"], q, "right")
    assert max(errors.values()) < 1e-15, errors


@pytest.mark.parametrize("name", list(LOADERS))
def test_a_moved_slider_is_caught(tmp_path, urdf_paths, name):
    # Tamper: slider 2 mounted 1 micrometre off; the frame comparison must see it.
    tree = etree.parse(str(urdf_paths["right"]))
    origin = tree.find("joint[@name='slider2_rotation']/origin")
    xyz = np.array(origin.get("xyz").split(), float) + [0.0, 1e-6, 0.0]
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    path = tmp_path / "tampered.urdf"
    tree.write(str(path))
    q = MODELS["right"].default_q[None, :]
    errors = frame_errors(LOADERS[name](path), q, "right")
    assert errors["7"] > 5e-7 and errors["10"] > 5e-7
    assert errors["6"] < TOLERANCE  # the other units are untouched


@pytest.mark.filterwarnings("ignore:.*Scene.dump.*:DeprecationWarning")  # yourdfpy's, not ours
@pytest.mark.parametrize("mesh_uri", ["relative", "package"])
def test_engines_load_the_meshes_when_asked(tmp_path, mesh_uri):
    model = MODELS["right"]
    options = WriteOptions(mesh_uri=mesh_uri)
    path = urdf.write(model, tmp_path, options)[0]
    count = write_box_meshes(model, tmp_path / options.mesh_dir)
    q = model.default_q[None, :]

    robot = yourdfpy_engine.load(path, meshes=True)
    assert len(robot.urdf.scene.geometry) + len(robot.urdf.collision_scene.geometry) == count
    mujoco = mujoco_engine.load(path, meshes=True)
    assert mujoco.model.nmesh == count // 2  # MuJoCo's URDF import keeps collision geometry
    for engine in (robot, mujoco):
        assert max(frame_errors(engine, q, "right").values()) < TOLERANCE, engine.name
    if mesh_uri == "relative":
        pin = pinocchio_engine.load(path)
        assert len(pin.collision_model().geometryObjects) == count // 2


def test_meshes_required_but_missing_is_an_input_error(urdf_paths):
    for load in (yourdfpy_engine.load, mujoco_engine.load):
        with pytest.raises(InputError, match="mesh 'meshes/base.stl' not found"):
            load(urdf_paths["right"], meshes=True)


def test_missing_files_and_missing_joints_are_refused(tmp_path, urdf_paths):
    for load in LOADERS.values():
        with pytest.raises(InputError, match="no such file"):
            load(tmp_path / "absent.urdf")
    # A URDF whose handle joint is fixed has 17 coordinates: every engine must refuse it.
    tree = etree.parse(str(urdf_paths["right"]))
    joint = tree.find("joint[@name='handle_position']")
    joint.set("type", "fixed")
    for tag in ("axis", "limit"):
        joint.remove(joint.find(tag))
    path = tmp_path / "seventeen.urdf"
    tree.write(str(path))
    for name in ("pinocchio", "mujoco"):
        with pytest.raises(InputError, match="nq = 17"):
            LOADERS[name](path)
    with pytest.raises(ValueError, match="handle_position"):
        yourdfpy_engine.load(path).link_poses(MODELS["right"].default_q)


@pytest.mark.parametrize("arm", ARMS)
@settings(max_examples=5, deadline=None)
@given(q=Q_BATCH)
def test_the_xacro_expansion_moves_like_the_reference(arm, q):
    engine = xacro_engine.load(xacro_writer.TEMPLATE, args={"arm": arm})
    assert max(frame_errors(engine, q, arm).values()) < TOLERANCE


@pytest.mark.parametrize("mesh_uri", ["relative", "package"])
def test_a_real_build_opens_as_written_with_every_mesh(tmp_path, mesh_uri):
    """No loader rewriting: MuJoCo's from_xml_path and yourdfpy read the built URDF itself
    and find every generated mesh (MuJoCo's URDF import keeps the collision geometry)."""
    import mujoco
    import yourdfpy

    from meii_model.commands.build import build
    from meii_model.writers import WriteOptions

    out = build("left", out=tmp_path / "left", options=WriteOptions(mesh_uri=mesh_uri)).out_dir
    model = build_model("left")
    with_mesh = [b for b in model.bodies if b.mesh]
    compiled = mujoco.MjModel.from_xml_path(str(out / "meii_exo.urdf"))
    assert compiled.nmesh == len(with_mesh)
    if mesh_uri == "relative":
        robot = yourdfpy.URDF.load(str(out / "meii_exo.urdf"), load_meshes=True,
                                   build_scene_graph=True)  # fmt: skip
        assert len(robot.scene.geometry) == len(with_mesh)
        assert all(len(g.faces) > 0 for g in robot.scene.geometry.values())


def test_the_xacro_template_is_parsed_once_and_safely(tmp_path):
    """A Template holds the declared arguments and expands like its path, byte for byte, as
    many times as asked; an entity reference (external or not) is refused, never fetched."""
    template = xacro_engine.read_template(xacro_writer.TEMPLATE)
    assert xacro_engine.declared_args(template) == xacro_engine.declared_args(template.path)
    for args in ({}, {"arm": "left"}, {}):
        assert xacro_engine.expand(template, args) == xacro_engine.expand(template.path, args)
    secret = tmp_path / "secret.txt"
    secret.write_text("do not read", encoding="utf-8")
    evil = tmp_path / "evil.urdf.xacro"
    evil.write_text(
        f'<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY s SYSTEM "file://{secret}">]>\n'
        '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">'
        '<xacro:arg name="arm" default="right"/><link name="a">&s;</link></robot>\n',
        encoding="utf-8",
    )  # fmt: skip
    assert xacro_engine.read_template(evil).args == {"arm": "right"}
    with pytest.raises(InputError, match="entity reference &s; is not allowed"):
        xacro_engine.expand(evil)
    broken = tmp_path / "broken.urdf.xacro"
    broken.write_text("<robot", encoding="utf-8")
    with pytest.raises(InputError, match="not well-formed XML"):
        xacro_engine.read_template(broken)


def test_every_engine_loads_with_the_common_signature(urdf_paths):
    """load(path, meshes=...) for every backend (Pinocchio accepts meshes and ignores it),
    and xacro's arguments as a keyword."""
    for load in LOADERS.values():
        assert load(urdf_paths["right"], meshes=False).link_poses(MODELS["right"].default_q)
    engine = xacro_engine.load(xacro_writer.TEMPLATE, meshes=False, args={"arm": "left"})
    assert max(frame_errors(engine, MODELS["left"].default_q[None], "left").values()) < TOLERANCE


def test_the_coordinate_addresses_name_the_file_and_the_joint():
    from meii_model.engines._common import coordinate_addresses

    index = {name: 17 - k for k, name in enumerate(COORDINATE_NAMES)}
    assert coordinate_addresses("URDF x", "E", index.get) == tuple(range(17, -1, -1))
    with pytest.raises(InputError, match="URDF x: E finds no joint named 'handle_position'"):
        coordinate_addresses("URDF x", "E", {**index, "handle_position": None}.get)
    with pytest.raises(InputError, match="two coordinates at one index"):
        coordinate_addresses("URDF x", "E", lambda name: 0)

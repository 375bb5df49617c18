"""The URDF writer: every element comes from the model, numbers exactly as it holds them."""

from __future__ import annotations

import logging
import re

import numpy as np
import pytest
import yourdfpy
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model import __version__
from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.kinematics.serial import COORDINATES, FIXED, FRAME_LINK
from meii_model.params import MASS_PROPERTIES, TABLE2
from meii_model.robot.model import ARMS, MIRROR, STAND_IN_INERTIA, STAND_IN_MASS, build_model
from meii_model.robot.subject import FIELD_RANGES, SubjectSettings
from meii_model.writers import WriteOptions, urdf

MODELS = {arm: build_model(arm) for arm in ARMS}


def parse(model, options=None) -> etree._Element:
    return etree.fromstring(urdf.to_bytes(model, options))


def floats(text: str) -> np.ndarray:
    return np.array(text.split(), dtype=float)


def children(root, tag: str) -> dict[str, etree._Element]:
    return {el.get("name"): el for el in root.findall(tag)}


def origin_matrix(el: etree._Element) -> np.ndarray:
    """The 4x4 transform of a URDF ``<origin>``: Rz(yaw) Ry(pitch) Rx(roll), then xyz."""
    roll, pitch, yaw = floats(el.get("rpy"))
    out = np.eye(4)
    out[:3, :3] = (rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)).reshape(3, 3)
    out[:3, 3] = floats(el.get("xyz"))
    return out


@pytest.mark.parametrize("arm", ARMS)
def test_one_link_per_body_and_closure_frame(arm):
    model = MODELS[arm]
    links = children(parse(model), "link")
    frames = [f for c in model.closures for f in (c.frame_1, c.frame_2)]
    assert list(links) == list(dict.fromkeys(list(links)))  # no duplicates
    assert set(links) == {b.name for b in model.bodies} | set(frames)
    assert {"cart_x_link", "cart_z_link", "bearing1_roll_link", "bearing1_yaw_link"} <= set(links)


@pytest.mark.parametrize("arm", ARMS)
def test_one_movable_joint_per_coordinate_named_as_it(arm):
    model = MODELS[arm]
    joints = children(parse(model), "joint")
    movable = {name: el for name, el in joints.items() if el.get("type") != FIXED}
    assert set(movable) == {c.name for c in COORDINATES}
    for coordinate in COORDINATES:
        assert movable[coordinate.name].get("type") == coordinate.kind
    fixed = {name for name, el in joints.items() if el.get("type") == FIXED}
    frames = {f for c in model.closures for f in (c.frame_1, c.frame_2)}
    assert fixed == {"wrist_ring_mount"} | {urdf.closure_joint_name(f) for f in frames}
    for jt in model.joints:
        el = joints[jt.name]
        assert (el.find("parent").get("link"), el.find("child").get("link")) == (
            jt.parent,
            jt.child,
        )


@pytest.mark.parametrize("arm", ARMS)
def test_joint_origins_and_axes_are_the_models(arm):
    model = MODELS[arm]
    joints = children(parse(model), "joint")
    for jt in model.joints:
        el = joints[jt.name]
        np.testing.assert_allclose(origin_matrix(el.find("origin")), jt.origin, atol=1e-15)
        if jt.kind != FIXED:
            np.testing.assert_array_equal(floats(el.find("axis").get("xyz")), jt.axis)


def mass_mismatches(root: etree._Element) -> list[str]:
    """Table 7 frames whose URDF mass properties differ in any bit from Section 4's mass and
    COM and its inertia converted to the COM."""
    links = children(root, "link")
    bad = []
    for frame, props in MASS_PROPERTIES.items():
        inertial = links[FRAME_LINK[frame]].find("inertial")
        inertia = inertial.find("inertia")
        got = (
            float(inertial.find("mass").get("value")),
            tuple(floats(inertial.find("origin").get("xyz"))),
            tuple(floats(inertial.find("origin").get("rpy"))),
            tuple(float(inertia.get(key)) for key in urdf.INERTIA_KEYS),
        )
        i = props.com_inertia  # about the COM (docs/errata.md item 18)
        want = (
            props.mass, props.com, (0.0, 0.0, 0.0),
            (i[0, 0], i[0, 1], i[0, 2], i[1, 1], i[1, 2], i[2, 2]),
        )  # fmt: skip
        if got != want:
            bad.append(frame)
    return bad


def test_mass_properties_parse_back_to_the_exact_floats_of_section_4():
    assert mass_mismatches(parse(MODELS["right"])) == []


def test_a_tampered_mass_property_is_caught():
    root = parse(MODELS["right"])
    inertia = children(root, "link")["rail2"].find("inertial/inertia")
    inertia.set("ixz", repr(float(np.nextafter(float(inertia.get("ixz")), 0.0))))  # one ulp
    assert mass_mismatches(root) == ["10"]


def test_left_arm_mass_properties_are_the_mirror_images():
    links = children(parse(MODELS["left"]), "link")
    for frame, props in MASS_PROPERTIES.items():
        inertial = links[FRAME_LINK[frame]].find("inertial")
        assert float(inertial.find("mass").get("value")) == props.mass
        np.testing.assert_array_equal(
            floats(inertial.find("origin").get("xyz")), MIRROR @ np.array(props.com)
        )
        mirrored = MIRROR @ props.com_inertia @ MIRROR
        inertia = inertial.find("inertia")
        assert float(inertia.get("ixz")) == mirrored[0, 2]
        assert float(inertia.get("iyz")) == mirrored[1, 2]
        assert float(inertia.get("ixy")) == mirrored[0, 1]


@pytest.mark.parametrize("arm", ARMS)
def test_massless_bodies_carry_the_stand_in_and_the_root_nothing(arm):
    model = MODELS[arm]
    links = children(parse(model), "link")
    with_mass = {b.name for b in model.bodies if b.inertial is not None}
    assert {FRAME_LINK[f] for f in MASS_PROPERTIES} == with_mass  # frames 0, 1, 2, 12: none
    assert links[model.root].find("inertial") is None
    for name, el in links.items():
        if name in with_mass or name == model.root:
            continue
        assert float(el.find("inertial/mass").get("value")) == STAND_IN_MASS, name
        inertia = el.find("inertial/inertia")
        assert [float(inertia.get(k)) for k in ("ixx", "iyy", "izz")] == [STAND_IN_INERTIA] * 3


@pytest.mark.parametrize("arm", ARMS)
def test_limits_and_dynamics_are_the_coordinates(arm):
    model = MODELS[arm]
    joints = children(parse(model), "joint")
    for c in model.coordinates:
        limit = joints[c.name].find("limit")
        got = [float(limit.get(k)) for k in ("lower", "upper", "effort", "velocity")]
        assert got == [c.lower, c.upper, c.effort, c.velocity], c.name
    dynamics = {n: el.find("dynamics") for n, el in joints.items()}
    dynamics = {n: el for n, el in dynamics.items() if el is not None}
    rails = [f"rail{i}_translation" for i in (1, 2, 3)]
    assert set(dynamics) == {"elbow_flexion", "forearm_pronation", *rails}
    for name, row in (("elbow_flexion", "elbow"), ("forearm_pronation", "forearm")):
        assert float(dynamics[name].get("damping")) == TABLE2[row].viscous
        assert float(dynamics[name].get("friction")) == TABLE2[row].static_friction
    # The rails: the wrist rows' per-rail equivalent. Moving one rail alone at the level
    # wrist (rails at 0.12 m), its damping dissipates what Table 2's rows about alpha and
    # beta do, and its Coulomb value is their torque's pull on it.
    from meii_model.kinematics.rps import FORWARD, solve_rps, velocity_map

    qp = solve_rps(np.array([0.12, 0.12, 0.12]), given=FORWARD).q
    rho = velocity_map(qp, FORWARD)[0]
    for i, name in enumerate(rails):
        alpha, beta = rho[6, i], rho[7, i]  # rates per m/s of rail i
        b = TABLE2["wrist_flexion"].viscous * alpha**2 + TABLE2["wrist_deviation"].viscous * beta**2
        f = (TABLE2["wrist_flexion"].static_friction * abs(alpha)
             + TABLE2["wrist_deviation"].static_friction * abs(beta))  # fmt: skip
        assert float(dynamics[name].get("damping")) == pytest.approx(b, rel=1e-12)
        assert float(dynamics[name].get("friction")) == pytest.approx(f, rel=1e-12)


@pytest.mark.parametrize("arm", ARMS)
def test_closure_frames_hang_at_the_closure_points(arm):
    model = MODELS[arm]
    joints = children(parse(model), "joint")
    for closure in model.closures:
        for body, point, frame in (
            (closure.body_1, closure.point_1, closure.frame_1),
            (closure.body_2, closure.point_2, closure.frame_2),
        ):
            el = joints[urdf.closure_joint_name(frame)]
            assert el.find("parent").get("link") == body
            assert el.find("child").get("link") == frame
            np.testing.assert_array_equal(floats(el.find("origin").get("xyz")), point)


def test_meshes_relative_by_default_and_package_uris_on_request():
    model = MODELS["right"]
    for options, prefix in (
        (WriteOptions(), "meshes/"),
        (WriteOptions(mesh_uri="package"), "package://meii_exo_description/meshes/"),
        (WriteOptions(mesh_uri="package", package_name="my_exo"), "package://my_exo/meshes/"),
    ):
        links = children(parse(model, options), "link")
        for body in model.bodies:
            visual = links[body.name].find("visual/geometry/mesh")
            collision = links[body.name].find("collision/geometry/mesh")
            if body.mesh is None:
                assert visual is None and collision is None
                continue
            assert visual.get("filename") == prefix + body.mesh
            assert collision.get("filename") == prefix + body.collision_mesh
            assert body.collision_mesh == f"{body.name}_collision.stl"


def test_declaration_and_leading_comment_without_time_stamp():
    data = urdf.to_bytes(MODELS["left"])
    assert data.startswith(b"<?xml version='1.0' encoding='UTF-8'?>\n<!--")
    comment = etree.fromstring(data).getroottree().getroot().getprevious()
    assert isinstance(comment, etree._Comment)
    assert f"meii-model {__version__}" in comment.text
    assert "left arm" in comment.text and "Dunkelberger" in comment.text
    assert not re.search(r"\d{4}-\d{2}-\d{2}|\d{1,2}:\d{2}", data.decode())


@settings(max_examples=10, deadline=None)
@given(st.fixed_dictionaries({
    name: st.floats(*FIELD_RANGES[name], allow_nan=False)
    for name in ("cart_rotation", "cart_x", "slide_height", "counterweight", "handle_position")
}))  # fmt: skip
def test_the_urdf_does_not_depend_on_the_passive_settings(values):
    # URDF holds no joint positions: the subject changes the SRDF, never the URDF.
    subject = SubjectSettings(**values)
    assert urdf.to_bytes(build_model("right", subject)) == urdf.to_bytes(MODELS["right"])


@pytest.mark.parametrize("arm", ARMS)
def test_yourdfpy_validates_it_without_warnings(tmp_path, caplog, arm):
    path = urdf.write(MODELS[arm], tmp_path)[0]
    with caplog.at_level(logging.WARNING):
        robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
        assert robot.validate(), robot._errors
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert robot.robot.name == MODELS[arm].robot_name
    assert set(robot.actuated_joint_names) == {c.name for c in COORDINATES}


def test_mujoco_extension_keeps_fixed_links_and_massless_bodies():
    compiler = parse(MODELS["right"]).find("mujoco/compiler")
    assert compiler.get("fusestatic") == "false"
    assert compiler.get("inertiafromgeom") == "false"
    assert compiler.get("meshdir") == "meshes"
    # MuJoCo's remedy for massless moving links, far below every Section 4 mass and inertia
    assert float(compiler.get("boundmass")) < 1e-6 * min(p.mass for p in MASS_PROPERTIES.values())
    assert float(compiler.get("boundinertia")) < 1e-6 * 9e-6

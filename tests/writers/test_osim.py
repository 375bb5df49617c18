"""The OpenSim writer (meii_model.writers.osim): structure, values, and OpenSim's verdict.

Values are checked against the paper's tables (Section 4 through ``params``, Table 2 and the
hardware limits as printed) and against OpenSim 4.6 itself: it loads the file without a
warning and keeps every value written (a reprint catches elements it would drop silently).
"""

from __future__ import annotations

import functools
import math
import re

import numpy as np
import pytest
import trimesh
from lxml import etree

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.kinematics.serial import FRAMES, HELPER_LINKS
from meii_model.params import MASS_PROPERTIES
from meii_model.robot import physics
from meii_model.robot.model import ACTUATED, DEPENDENT, MIRROR, PASSIVE, build_model
from meii_model.writers import WriteOptions, osim, urdf

ARMS = ("right", "left")

#: As printed: Table 2 viscous friction (N m s/rad) and the hardware effort limits.
TABLE2_VISCOUS = {"elbow_flexion": 0.1215, "forearm_pronation": 0.0167}
EFFORT = {
    "elbow_flexion": 10.0,
    "forearm_pronation": 10.0,
    "rail1_translation": 50.0,
    "rail2_translation": 50.0,
    "rail3_translation": 50.0,
}


@pytest.fixture(scope="module")
def models():
    return {arm: build_model(arm) for arm in ARMS}


@pytest.fixture(scope="module")
def trees(models):
    return {arm: osim.to_element(model) for arm, model in models.items()}


def write_dummy_meshes(model, folder) -> None:
    """A 1 cm box for every mesh the model names: what OpenSim needs to find a file."""
    folder.mkdir(parents=True, exist_ok=True)
    box = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    for body in model.bodies:
        if body.mesh:
            box.export(folder / body.mesh)


@pytest.fixture(scope="module")
def written(models, tmp_path_factory):
    """arm -> path of the written .osim, with dummy meshes in meshes/ beside it."""
    out = {}
    for arm, model in models.items():
        folder = tmp_path_factory.mktemp(f"osim_{arm}")
        (path,) = osim.write(model, folder)
        write_dummy_meshes(model, folder / "meshes")
        out[arm] = path
    return out


def floats(element) -> np.ndarray:
    return np.array(element.text.split(), dtype=float)


def bodies(tree) -> dict[str, etree._Element]:
    return {b.get("name"): b for b in tree.iterfind("Model/BodySet/objects/Body")}


def coordinates(tree) -> dict[str, etree._Element]:
    return {c.get("name"): c for c in tree.iter("Coordinate")}


def joint(tree, name) -> etree._Element:
    (element,) = tree.xpath(f"Model/JointSet/objects/*[@name='{name}']")
    return element


def transform_axes(element) -> dict[str, tuple[np.ndarray, str | None]]:
    out = {}
    for axis in element.iterfind("SpatialTransform/TransformAxis"):
        out[axis.get("name")] = (floats(axis.find("axis")), axis.findtext("coordinates") or None)
    return out


# --------------------------------------------------------------------------------------
# The document.


@pytest.mark.parametrize("arm", ARMS)
def test_header_units_gravity_and_citations(trees, models, arm):
    root = trees[arm]
    assert root.tag == "OpenSimDocument" and root.get("Version") == "40600"
    model = root.find("Model")
    assert model.get("name") == f"meii_exo_{arm}" == models[arm].robot_name
    assert model.findtext("length_units") == "meters"
    assert model.findtext("force_units") == "N"
    # World y is up (frame 0: x forward, y up, z lateral), standard gravity.
    assert floats(model.find("gravity")).tolist() == [0.0, -9.80665, 0.0]
    assert "Dunkelberger" in model.findtext("credits")
    publications = model.findtext("publications")
    assert "Kinematic and Dynamic Modeling of the MAHI Exo-II" in publications
    assert "French" in publications and "2014" in publications


# --------------------------------------------------------------------------------------
# Bodies.


@pytest.mark.parametrize("arm", ARMS)
def test_one_body_per_table7_frame_and_no_helper_links(trees, arm):
    names = set(bodies(trees[arm]))
    # frames 1..14 (and 4'); 0 is ground; and the wrist body (physics.wrist_body)
    assert names == {f.link for f in FRAMES[1:]} | {physics.WRIST_BODY}
    assert not names & set(HELPER_LINKS)
    assert trees[arm].find("Model/Ground").get("name") == "ground"
    rails = osim.to_element(build_model(arm), WriteOptions(wrist_friction="rails"))
    assert set(bodies(rails)) == {f.link for f in FRAMES[1:]}


@pytest.mark.parametrize("arm", ARMS)
def test_mass_properties_are_section_4_exactly(trees, arm):
    """Mass and COM as printed, inertia "Ixx Iyy Izz Ixy Ixz Iyz" the COM tensor converted from
    the printed one (docs/errata.md item 18), exactly (left arm: M c, M I M)."""
    mirror = np.eye(3) if arm == "right" else MIRROR
    share = physics.WRIST_MASS_FRACTION
    for mode in ("exact", "rails"):
        tree = trees[arm] if mode == "exact" else osim.to_element(
            build_model(arm), WriteOptions(wrist_friction="rails"))  # fmt: skip
        by_name = bodies(tree)
        for frame in FRAMES[1:]:
            element = by_name[frame.link]
            props = MASS_PROPERTIES.get(frame.id)
            if props is None:  # frames 1, 2 and 12 (errata 16)
                assert float(element.findtext("mass")) == 0.0
                assert not floats(element.find("inertia")).any()
                continue
            # the ring gives the wrist body its share (physics.WRIST_MASS_FRACTION)
            keep = 1.0 - share if (frame.id, mode) == ("13", "exact") else 1.0
            i = keep * (mirror @ props.com_inertia @ mirror)
            assert float(element.findtext("mass")) == keep * props.mass
            assert floats(element.find("mass_center")).tolist() == (mirror @ props.com).tolist()
            expected = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
            assert floats(element.find("inertia")).tolist() == expected
        assert float(by_name["bearing_housing1"].findtext("mass")) == 0.0
    ring = MASS_PROPERTIES["13"]
    wrist = bodies(trees[arm])[physics.WRIST_BODY]
    assert float(wrist.findtext("mass")) == pytest.approx(share * ring.mass, rel=1e-15)
    i = floats(wrist.find("inertia"))
    expected = share * (mirror @ ring.com_inertia @ mirror)
    np.testing.assert_allclose(i, [expected[0, 0], expected[1, 1], expected[2, 2],
                                   expected[0, 1], expected[0, 2], expected[1, 2]], rtol=1e-15)


def test_meshes_are_relative_to_the_model_file_whatever_the_uri_option(models):
    for options in (WriteOptions(), WriteOptions(mesh_uri="package", mesh_dir="stl")):
        tree = osim.to_element(models["right"], options)
        files = {
            b.get("name"): b.findtext("attached_geometry/Mesh/mesh_file")
            for b in tree.iterfind("Model/BodySet/objects/Body")
        }
        assert files.pop(physics.WRIST_BODY) is None  # the wrist body has no geometry
        assert files["upper_arm"] == f"{options.mesh_dir}/upper_arm.stl"
        assert len(files) == len(FRAMES) - 1 and all(files.values())


# --------------------------------------------------------------------------------------
# Joints and coordinates.


@pytest.mark.parametrize("arm", ARMS)
def test_coordinates_ranges_defaults_and_locks(trees, models, arm):
    elements = coordinates(trees[arm])
    model = models[arm]
    wrist = physics.wrist_body(model)
    assert list(elements) != [] and set(elements) == ({c.name for c in model.coordinates}
                                                      | set(wrist.names))  # fmt: skip
    for spec in wrist.coordinates:  # the wrist body's: never locked or clamped, free
        element = elements[spec.name]
        assert float(element.findtext("default_value")) == spec.default
        assert floats(element.find("range")).tolist() == [spec.lower, spec.upper]
        assert (element.findtext("clamped"), element.findtext("locked"),
                element.findtext("is_free_to_satisfy_constraints")) == ("false", "false", "true")
    for spec in model.coordinates:
        element = elements[spec.name]
        low, high = floats(element.find("range"))
        assert (low, high) == (spec.lower, spec.upper)
        assert low <= float(element.findtext("default_value")) <= high
        assert float(element.findtext("default_value")) == spec.default
        assert element.findtext("clamped") == "true"
        assert element.findtext("locked") == ("true" if spec.role == PASSIVE else "false")
        free = element.findtext("is_free_to_satisfy_constraints")
        assert free == ("true" if spec.role == DEPENDENT else "false")


@pytest.mark.parametrize("arm", ARMS)
def test_cart_is_one_custom_joint_trans_q2_q3_then_rotation_q1(trees, arm):
    """0_1T = Trans(q2, -a0, q3) R_Y(q1); left arm: the z translation and the y rotation
    reflect (M e_z = -e_z, -M e_y = -e_y)."""
    cart = joint(trees[arm], "cart")
    assert cart.tag == "CustomJoint"
    assert cart.findtext("socket_child_frame") == "/bodyset/base"
    frame = cart.find("frames/PhysicalOffsetFrame")
    assert frame.findtext("socket_parent") == "/ground"
    assert floats(frame.find("translation")).tolist() == [0.0, -0.5, 0.0]  # -a0 (Table 5)
    sign = 1.0 if arm == "right" else -1.0
    axes = transform_axes(cart)
    assert axes["rotation1"][1] == "cart_rotation"
    assert axes["rotation1"][0].tolist() == [0.0, sign, 0.0]
    assert axes["translation1"][1] == "cart_x"
    assert axes["translation1"][0].tolist() == [1.0, 0.0, 0.0]
    assert axes["translation3"][1] == "cart_z"
    assert axes["translation3"][0].tolist() == [0.0, 0.0, sign]
    for slot in ("rotation2", "rotation3", "translation2"):
        assert axes[slot][1] is None
    unused = cart.xpath("SpatialTransform/TransformAxis[not(string(coordinates))]/Constant")
    assert len(unused) == 3


@pytest.mark.parametrize("arm", ARMS)
def test_bearing_is_one_custom_joint_x_y_z_body_fixed(trees, arm):
    """9_12T = R_X(q15) R_Y(q16) R_Z(q17): three rotations of one CustomJoint, not a ball."""
    bearing = joint(trees[arm], "bearing1")
    assert bearing.tag == "CustomJoint"
    assert bearing.find("frames/PhysicalOffsetFrame").findtext("socket_parent") == "/bodyset/rail1"
    assert bearing.findtext("socket_child_frame") == "/bodyset/bearing_housing1"
    axes = transform_axes(bearing)
    sign = 1.0 if arm == "right" else -1.0  # -M a for a rotation axis
    expected = {
        "rotation1": ("bearing1_roll", [sign, 0.0, 0.0]),
        "rotation2": ("bearing1_yaw", [0.0, sign, 0.0]),
        "rotation3": ("bearing1_pitch", [0.0, 0.0, 1.0]),
    }
    for slot, (name, axis) in expected.items():
        assert axes[slot][1] == name and axes[slot][0].tolist() == axis
    names = [c.get("name") for c in bearing.iterfind("coordinates/Coordinate")]
    assert names == ["bearing1_roll", "bearing1_yaw", "bearing1_pitch"]


@pytest.mark.parametrize("arm", ARMS)
def test_every_moving_joint_carries_the_models_joint(trees, models, arm):
    """Offset frame = the joint origin (X-Y-Z Euler angles), the axis as the model holds it."""
    model = models[arm]
    for spec in model.joints:
        if spec.coordinate is None or spec.parent in HELPER_LINKS or spec.child in HELPER_LINKS:
            continue
        element = joint(trees[arm], spec.name)
        frame = element.find("frames/PhysicalOffsetFrame")
        a, b, c = floats(frame.find("orientation"))
        rotation = rot_x(a) @ rot_y(b) @ rot_z(c)
        np.testing.assert_allclose(rotation, spec.origin[:3, :3], rtol=0, atol=1e-15)
        assert floats(frame.find("translation")).tolist() == spec.origin[:3, 3].tolist()
        slot = "rotation1" if spec.kind == "revolute" else "translation"
        used = [v for k, v in transform_axes(element).items() if k.startswith(slot) and v[1]]
        assert len(used) == 1 and used[0][1] == spec.coordinate
        assert used[0][0].tolist() == spec.axis.tolist()


@pytest.mark.parametrize("arm", ARMS)
def test_ring_mount_is_a_weld_with_12_13T(trees, models, arm):
    weld = joint(trees[arm], "wrist_ring_mount")
    assert weld.tag == "WeldJoint"
    origin = models[arm].joint("wrist_ring_mount").origin
    frame = weld.find("frames/PhysicalOffsetFrame")
    assert floats(frame.find("translation")).tolist() == origin[:3, 3].tolist()
    a, b, c = floats(frame.find("orientation"))
    np.testing.assert_allclose(rot_x(a) @ rot_y(b) @ rot_z(c), origin[:3, :3], atol=1e-15)
    if arm == "right":  # 12_13R = R_Z(alpha12) R_X(-alpha13), alpha12 = 20 deg, alpha13 = 5 deg
        expected = rot_z(math.radians(20.0)) @ rot_x(-math.radians(5.0))
        np.testing.assert_allclose(rot_x(a) @ rot_y(b) @ rot_z(c), expected, atol=1e-15)


# --------------------------------------------------------------------------------------
# Constraints and forces.


@pytest.mark.parametrize("arm", ARMS)
def test_loop_closures_are_point_constraints(trees, models, arm):
    elements = trees[arm].findall("Model/ConstraintSet/objects/PointConstraint")
    closures = models[arm].closures
    assert [e.get("name") for e in elements] == [c.name for c in closures]
    assert len(elements) == 2
    for element, closure in zip(elements, closures, strict=True):
        assert element.findtext("socket_body_1") == f"/bodyset/{closure.body_1}"
        assert element.findtext("socket_body_2") == "/bodyset/wrist_ring"
        assert floats(element.find("location_body_1")).tolist() == closure.point_1.tolist()
        assert floats(element.find("location_body_2")).tolist() == closure.point_2.tolist()


@pytest.mark.parametrize("arm", ARMS)
def test_table2_friction_and_actuators_at_the_effort_limits(trees, arm):
    forces = trees[arm].find("Model/ForceSet/objects")
    friction = {
        e.get("name"): (e.findtext("coordinate"), e.findtext("expression"))
        for e in forces.iterfind("ExpressionBasedCoordinateForce")
    }
    static = {"elbow_flexion": 0.9491, "forearm_pronation": 0.139,  # Table 2, N m
              "wrist_alpha": 0.109, "wrist_beta": 0.112}  # fmt: skip
    viscous = {**TABLE2_VISCOUS, "wrist_alpha": 0.0283, "wrist_beta": 0.0225}
    for name, b in viscous.items():  # viscous plus ramped static, v0 = 0.01 rad/s
        assert friction.pop(f"{name}_friction") == (name, f"-{b}*qdot-{static[name]}"
                                                           "*min(1,max(-1,qdot/0.01))")  # fmt: skip
    assert sorted(friction) == sorted(f"{name}_stop" for name in EFFORT)  # the rest: stops
    assert not list(forces.iterfind("BushingForce"))
    rails = osim.to_element(build_model(arm), WriteOptions(wrist_friction="rails"))
    forces_rails = {e.get("name"): e.findtext("expression") for e in
                    rails.iterfind(".//ExpressionBasedCoordinateForce")}  # fmt: skip
    # with --wrist-friction rails: one row of the same law on each rail, the URDF's values
    dynamics = {j.get("name"): j.find("dynamics") for j in urdf.to_element(build_model(arm))
                .iter("joint")}  # fmt: skip
    for rail in physics.RAILS:
        b, s = dynamics[rail].get("damping"), dynamics[rail].get("friction")
        expression = forces_rails.pop(f"{rail}_friction")
        assert re.fullmatch(rf"-{b}\*qdot-{s}\*min\(1,max\(-1,qdot/[0-9.e-]+\)\)", expression)
    assert sorted(forces_rails) == sorted([f"{name}_stop" for name in EFFORT]
                                          + ["elbow_flexion_friction",
                                             "forearm_pronation_friction"])  # fmt: skip
    assert not list(rails.iterfind(".//BushingForce"))
    actuators = {e.get("name"): e for e in forces.iterfind("CoordinateActuator")}
    assert set(actuators) == {f"{name}_actuator" for name in EFFORT}
    for name, effort in EFFORT.items():
        element = actuators[f"{name}_actuator"]
        assert element.findtext("coordinate") == name
        assert float(element.findtext("optimal_force")) == effort
        assert (element.findtext("min_control"), element.findtext("max_control")) == ("-1", "1")


def test_actuated_coordinates_are_the_five_motors(models):
    actuated = [c.name for c in models["right"].coordinates if c.role == ACTUATED]
    assert actuated == list(EFFORT)


# --------------------------------------------------------------------------------------
# What the writer refuses.


def test_a_reflection_has_no_orientation():
    with pytest.raises(ValueError, match="Euler"):
        osim.orientation(MIRROR)
    np.testing.assert_allclose(osim.orientation(rot_x(0.3) @ rot_y(-0.2) @ rot_z(1.1)),
                               [0.3, -0.2, 1.1], atol=1e-15)  # fmt: skip


def test_a_translation_after_a_rotation_cannot_be_merged(models):
    model = models["right"]
    cart = [model.joint(n) for n in ("cart_rotation", "cart_x")]
    with pytest.raises(ValueError, match="translation after a rotation"):
        osim.spatial_transform(tuple(cart))


# --------------------------------------------------------------------------------------
# OpenSim's verdict.


@pytest.mark.parametrize("arm", ARMS)
def test_opensim_loads_it_without_a_warning(written, arm):
    from meii_model.engines import opensim_engine as engine
    pytest.importorskip("opensim")
    loaded = engine.load(written[arm])
    assert loaded.log == ""
    assert loaded.model.getName() == f"meii_exo_{arm}"
    assert loaded.model.getNumBodies() == len(FRAMES) - 1 + 1  # and the wrist body
    assert loaded.model.getNumCoordinates() == 18 + 6  # and its six auxiliary coordinates
    assert loaded.model.getConstraintSet().getSize() == 2 + 1  # and its weld
    assert [c.getName() for c in loaded.auxiliary] == list(physics.WRIST_COORDINATES)


def test_missing_meshes_are_warned_about(models, tmp_path):
    """The capture works: the same file without its meshes/ folder logs warnings."""
    pytest.importorskip("opensim")
    from meii_model.engines import opensim_engine

    (path,) = osim.write(models["right"], tmp_path)
    log = opensim_engine.load(path).log
    assert "meshes/upper_arm.stl" in log and "Couldn't find" in log


@pytest.mark.parametrize("arm", ARMS)
def test_opensim_keeps_every_value_written(written, arm):
    pytest.importorskip("opensim")
    from meii_model.engines import opensim_engine

    assert opensim_engine.reprint_differences(written[arm]) == []


def test_reprint_catches_what_opensim_drops_or_changes(written, tmp_path):
    """Tamper test: a misspelled element and a bad boolean are found by the round trip."""
    pytest.importorskip("opensim")
    from meii_model.engines import opensim_engine

    tree = etree.parse(str(written["right"]))
    tree.find(".//Body[@name='upper_arm']/mass_center").tag = "mass_centre"
    tree.find(".//Coordinate[@name='elbow_flexion']/clamped").text = "yes"
    bad = tmp_path / "bad.osim"
    tree.write(str(bad))
    differences = opensim_engine.reprint_differences(bad)
    assert len(differences) == 2
    assert "Body[upper_arm]/mass_centre: dropped" in differences[0]
    assert "Coordinate[elbow_flexion]/clamped" in differences[1]


def _evaluate(osim_module, function, q: float, v: float) -> float:
    return function.calcValue(osim_module.Vector([float(q), float(v)]))


@pytest.mark.parametrize("arm", ["right", "left"])
def test_hard_stops_at_the_hardware_limits_as_one_sided_expressions(trees, arm):
    """An ExpressionBasedCoordinateForce per actuated coordinate whose force, as OpenSim's
    own expression parser evaluates it, is zero within the hardware limits and beyond them
    K = 20000, B = 100 pushing back, never pulling (the lab's simulator; physics.HardStop)."""
    pytest.importorskip("opensim")
    from meii_model.engines.opensim_engine import opensim_module

    osim_module = opensim_module()
    forces = trees[arm].find("Model/ForceSet/objects")
    stops = {e.findtext("coordinate"): e.findtext("expression")
             for e in forces.iterfind("ExpressionBasedCoordinateForce")
             if e.get("name").endswith("_stop")}  # fmt: skip
    limits = {"elbow_flexion": (-91.5, 3.0), "forearm_pronation": (-99.0, 108.0)}
    assert set(stops) == set(EFFORT)
    assert not list(forces.iterfind("CoordinateLimitForce"))
    for name, expression in stops.items():
        low, high = limits.get(name, (0.05, 0.133))
        if name in limits:
            low, high = math.radians(low), math.radians(high)
        function = osim_module.ExpressionBasedFunction(expression, osim_module.StdVectorString(
            ["q", "qdot"]))
        force = functools.partial(_evaluate, osim_module, function)
        assert force((low + high) / 2, 3.0) == 0.0
        assert force(high + 1e-3, 0.0) == pytest.approx(-20000 * 1e-3, rel=1e-9)
        assert force(low - 1e-3, 0.0) == pytest.approx(20000 * 1e-3, rel=1e-9)
        assert force(high + 1e-3, 0.05) == pytest.approx(-(20 + 100 * 0.05), rel=1e-9)
        assert force(high + 1e-3, -1.0) == 0.0  # leaving fast: the damper would pull

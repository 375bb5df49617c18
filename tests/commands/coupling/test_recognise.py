"""Finding the arm in the joint graph: any parent (ground too), unusual names, axes alone,
mirrored arms; what is missing is refused in one line."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.commands.coupling.human import read_human
from meii_model.commands.coupling.recognise import name_role
from meii_model.errors import InputError
from meii_model_cli.main import cli
from tests.commands.coupling.conftest import arm_file, elbow_on_ground, rename_coordinates

EMBEDDED = {"elbow": "elbow_flex", "pro_sup": "pro_sup", "wrist_flexion": "wrist_flex",
            "wrist_deviation": "wrist_dev"}  # fmt: skip


def _names(side: str, new: dict[str, str]):
    s = side[0]
    return lambda root: rename_coordinates(root, {f"{EMBEDDED[r]}_{s}": n for r, n in new.items()})


@pytest.mark.parametrize(("name", "role", "side"), [
    ("elbow_flex_r", "elbow", "right"), ("ElbowFlexion_L", "elbow", "left"),
    ("r_elbow_flexion", "elbow", "right"), ("humeroulnar_flexion_right", "elbow", "right"),
    ("pro_sup", "pro_sup", None), ("PronationSupinationL", "pro_sup", "left"),
    ("forearm_rotation_r", "pro_sup", "right"), ("flexion", "wrist_flexion", None),
    ("WristFlexR", "wrist_flexion", "right"), ("radial_deviation_l", "wrist_deviation", "left"),
    ("deviation", "wrist_deviation", None), ("mcp2_flexion", None, None),
    ("arm_flex_r", None, "right"), ("shoulder_elv", None, None),
])  # fmt: skip
def test_names_are_read_by_family_with_their_side(name, role, side):
    assert name_role(name) == (role, side)


@pytest.mark.parametrize(("new", "how"), [
    ({"elbow": "ElbowFlexion_R", "pro_sup": "ForearmRotation_R", "wrist_flexion": "WristFlex_R",
      "wrist_deviation": "RadialDeviation_R"}, "found by name"),
    ({"elbow": "q_a", "pro_sup": "q_b", "wrist_flexion": "q_c", "wrist_deviation": "q_d"},
     "found by axes"),
    ({"elbow": "elbow_flex_r", "pro_sup": "pro_sup_r", "wrist_flexion": "wrist_flex_r",
      "wrist_deviation": "tilt"}, "found by name and axes"),
])  # fmt: skip
def test_unusual_names_are_found_by_name_or_by_axes(tmp_path, new, how):
    human = read_human(arm_file(tmp_path, edit=_names("right", new)), "right")
    assert human.family == how
    assert {role: info.name for role, info in human.coordinates.items()} == new
    assert human.bodies == {"upper_arm": "humerus_r", "forearm": "ulna_r", "radius": "radius_r",
                            "hand": "hand_r"}  # fmt: skip


def test_a_mirrored_left_arm_with_unsided_names_is_found_by_its_handedness(tmp_path):
    new = {"elbow": "EL", "pro_sup": "PS", "wrist_flexion": "WF", "wrist_deviation": "WD"}
    path = arm_file(tmp_path, "left", _names("left", new))
    left = read_human(path, "left")
    assert {r: c.name for r, c in left.coordinates.items()} == new
    right = read_human(arm_file(tmp_path, "right", _names("right", new), "r.osim"), "right")
    mirror = np.diag([1.0, 1.0, -1.0])  # z = 0, as the exo's left arm
    assert np.allclose(mirror @ right.wrist_centre, left.wrist_centre, atol=1e-12)
    result = CliRunner().invoke(cli, ["couple", "--human", str(path), "--side", "right",
                                      "--out", str(tmp_path / "out")])  # fmt: skip
    assert result.exit_code == 2
    assert result.stderr.splitlines()[0].endswith(
        "no right arm (the model has a left arm); use --side left")
    assert len(result.stderr.splitlines()) == 1


@pytest.mark.parametrize("side", ["right", "left"])
def test_an_arm_whose_elbow_hangs_from_ground_is_read(tmp_path, side):
    human = read_human(arm_file(tmp_path, side, elbow_on_ground), side)
    embedded = read_human(arm_file(tmp_path, side, None, "whole.osim"), side)
    assert human.bodies["upper_arm"] == "ground" and human.shoulder_estimated
    for role in embedded.axes:
        assert np.allclose(human.axes[role].direction, embedded.axes[role].direction, atol=1e-12)
    assert np.allclose(human.elbow_centre, embedded.elbow_centre, atol=1e-12)
    # No shoulder in the model: placed above the elbow at de Leva's upper-arm length.
    assert human.shoulder[1] - human.elbow_centre[1] == pytest.approx(
        0.2817 / 0.2689 * human.forearm_length, rel=1e-12)


def test_an_arm_whose_elbow_hangs_from_ground_is_coupled(tmp_path):
    from meii_model.commands.coupling.couple import COUPLED_NAME, couple
    from meii_model.engines.opensim_engine import captured_log, opensim_module

    result = couple(arm_file(tmp_path, "right", elbow_on_ground), "right", out=tmp_path / "out")
    report = result.report
    assert report["cuffs"]["upper_arm"]["human_body"] == "ground"
    assert report["human"]["shoulder_estimated"] is True
    assert report["misalignment"]["elbow"]["distance_m"] < 1e-6
    osim = opensim_module()
    with captured_log() as sink:
        model = osim.Model(str(result.out_dir / COUPLED_NAME))
        model.initSystem()
        assert sink.getString() == ""
    assert model.getForceSet().contains("upper_arm_cuff")


def _no_wrist(root):
    bodies = root.find(".//BodySet/objects")
    bodies.remove(bodies.find("Body[@name='hand_r']"))
    joints = root.find(".//JointSet/objects")
    joints.remove(joints.find("CustomJoint[@name='radius_hand_r']"))


def _no_forearm_rotation(root):
    """The hand on the ulna: no pronation/supination joint, no radius."""
    bodies = root.find(".//BodySet/objects")
    bodies.remove(bodies.find("Body[@name='radius_r']"))
    joints = root.find(".//JointSet/objects")
    joints.remove(joints.find("CustomJoint[@name='radioulnar_r']"))
    wrist = joints.find("CustomJoint[@name='radius_hand_r']")
    wrist.find("frames/PhysicalOffsetFrame/socket_parent").text = "/bodyset/ulna_r"


@pytest.mark.parametrize(("edit", "message"), [
    (_no_wrist, "no right wrist: no wrist flexion and no wrist deviation coordinate beyond "
                "'pro_sup_r'"),
    (_no_forearm_rotation, "no right forearm: no pronation/supination coordinate"),
])  # fmt: skip
def test_a_model_without_a_wrist_or_forearm_is_refused_in_one_line(tmp_path, edit, message):
    path = arm_file(tmp_path, "right", edit)
    result = CliRunner().invoke(cli, ["couple", "--human", str(path), "--out",
                                      str(tmp_path / "out")])  # fmt: skip
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("meii-model: error: --human ")
    assert message in lines[0]
    assert not (tmp_path / "out").exists()


_GRAPH = {}


def _embedded_graph(tmp_path_factory):
    """The embedded right arm's joint graph, names no family knows, axes measured."""
    if "graph" not in _GRAPH:
        from meii_model.commands.coupling.human import _measure_opensim, opensim_graph
        from meii_model.engines.opensim_engine import opensim_module

        new = {"elbow": "j1", "pro_sup": "j2", "wrist_flexion": "j3", "wrist_deviation": "j4"}
        path = arm_file(tmp_path_factory.mktemp("graph"), edit=_names("right", new))
        model = opensim_module().Model(str(path))
        model.finalizeConnections()
        graph = opensim_graph(model)
        _measure_opensim(model)(graph)
        _GRAPH["graph"] = graph
    return _GRAPH["graph"]


@settings(max_examples=25, deadline=None)
@given(rotation=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
       shift=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3), mirrored=st.booleans())
def test_the_arm_found_by_axes_turns_and_mirrors_with_the_model(tmp_path_factory, rotation,
                                                                shift, mirrored):  # fmt: skip
    """Moving the whole model finds the same arm; mirroring it finds the other side's (an
    axis is a pseudovector: under a reflection M it becomes -M a through M p)."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    from meii_model.commands.coupling.geometry import Axis
    from meii_model.commands.coupling.recognise import find_arm

    graph = _embedded_graph(tmp_path_factory)
    turn = Rotation.from_rotvec(rotation).as_matrix()
    reflect = np.diag([1.0, 1.0, -1.0]) if mirrored else np.eye(3)
    moved = replace(graph, axes={
        name: Axis((-1 if mirrored else 1) * turn @ reflect @ a.direction,
                   turn @ reflect @ a.point + np.array(shift))
        for name, a in graph.axes.items()})  # fmt: skip
    side = "left" if mirrored else "right"
    found = find_arm(moved, side, "--human model")
    assert found.roles == {"elbow": "j1", "pro_sup": "j2", "wrist_flexion": "j3",
                           "wrist_deviation": "j4"}  # fmt: skip
    with pytest.raises(InputError, match=f"the model has a {side} arm"):
        find_arm(moved, "right" if mirrored else "left", "--human model")

"""The output folder: the coupled model loads cleanly, the subject file reproduces the exo,
the cuffs start undeflected, names are prefixed where they clash, files are reproducible."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from meii_model.commands.build import build
from meii_model.commands.coupling.arm import arm_element
from meii_model.commands.coupling.couple import COUPLED_NAME, REPORT_NAME, SUBJECT_NAME, couple
from meii_model.engines.opensim_engine import captured_log, opensim_module
from meii_model.robot.subject import BodySize


def _load(path):
    osim = opensim_module()
    with captured_log() as sink:
        model = osim.Model(str(path))
        state = model.initSystem()
        log = sink.getString()
    return model, state, log


@pytest.mark.parametrize("which", ["embedded", "pose2sim"])
@pytest.mark.parametrize("side", ["right", "left"])
def test_the_coupled_model_loads_and_initialises_without_a_warning(
    coupled_embedded, coupled_pose2sim, which, side
):
    result = (coupled_embedded if which == "embedded" else coupled_pose2sim)[side]
    model, state, log = _load(result.out_dir / COUPLED_NAME)
    assert log == ""
    errors = [state.getQErr().get(i) for i in range(state.getQErr().size())]
    assert max(map(abs, errors), default=0.0) < 1e-9
    names = {model.getBodySet().get(i).getName() for i in range(model.getBodySet().getSize())}
    assert {"upper_arm", "forearm", "handle", "wrist_ring"} <= names  # the exo's own names
    assert result.report["human"]["bodies"]["hand"] in names


def test_the_fetched_model_s_meshes_are_referenced_where_it_has_them(coupled_pose2sim,
                                                                     simple_model):
    result = coupled_pose2sim["right"]
    human = result.report["human"]
    assert len(human["meshes_referenced"]) == 79 and human["meshes_dropped"] == []
    coupled = etree.parse(str(result.out_dir / COUPLED_NAME)).getroot()
    files = [m.text for m in coupled.iter("mesh_file") if not m.text.startswith("exo/")]
    assert len(files) == 79 and "humerus_rv.vtp" in {Path(f).name for f in files}
    for name in files:  # where the human model has them
        assert Path(name).is_absolute() and Path(name).is_file(), name
        assert Path(name).parent == simple_model.parent / "Geometry"
    assert not (result.out_dir / "Geometry").exists()


def _arm_with_meshes(tmp_path, names):
    root = arm_element("right", BodySize())
    for body_name, mesh_name in names:
        body = root.find(f".//Body[@name='{body_name}']")
        geometry = etree.SubElement(body, "attached_geometry")
        mesh = etree.SubElement(geometry, "Mesh", name=f"{body_name}_mesh")
        etree.SubElement(mesh, "socket_frame").text = ".."
        etree.SubElement(mesh, "mesh_file").text = mesh_name
    (tmp_path / "Geometry").mkdir()
    import trimesh

    trimesh.creation.box((0.08, 0.02, 0.08)).export(tmp_path / "Geometry" / "hand.stl")
    source = tmp_path / "arm.osim"
    source.write_bytes(etree.tostring(root))
    return source


@pytest.fixture(scope="module")
def with_meshes(tmp_path_factory):
    """The embedded arm with a hand mesh in its Geometry/ and an ulna mesh nowhere, coupled
    with its meshes referenced and copied: (folder of the arm, copy -> CoupleResult)."""
    folder = tmp_path_factory.mktemp("with_meshes")
    source = _arm_with_meshes(folder, [("hand_r", "hand.stl"), ("ulna_r", "ulna.vtp")])
    return folder, {copy: couple(source, "right", out=folder / f"out_{copy}", copy_meshes=copy)
                    for copy in (False, True)}  # fmt: skip


@pytest.mark.parametrize("copy", [False, True])
def test_meshes_are_referenced_or_copied_and_the_missing_ones_named(with_meshes, copy):
    from meii_model.commands.coupling.couple import summary

    folder, results = with_meshes
    result = results[copy]
    human = result.report["human"]
    assert human["meshes_dropped"] == ["ulna.vtp"]
    if copy:
        assert human["meshes_copied"] == ["hand.stl"] and human["meshes_referenced"] == []
        assert (result.out_dir / "Geometry" / "hand.stl").is_file()
    else:
        assert human["meshes_referenced"] == [(folder / "Geometry" / "hand.stl").as_posix()]
        assert not (result.out_dir / "Geometry").exists()
    assert "ulna.vtp" not in (result.out_dir / COUPLED_NAME).read_text(encoding="utf-8")
    lines = summary(result)
    assert "  human meshes not found, left out (1): ulna.vtp" in lines
    assert _load(result.out_dir / COUPLED_NAME)[2] == ""  # OpenSim finds the hand's mesh


def test_the_coupled_picture_shows_the_person(with_meshes, coupled_embedded, tmp_path):
    from click.testing import CliRunner
    from PIL import Image

    from meii_model.commands.coupling.picture import HUMAN_COLOUR
    from meii_model_cli.main import cli

    pictures = {}
    for label, out in (("with", with_meshes[1][False].out_dir),
                       ("without", coupled_embedded["right"].out_dir)):  # fmt: skip
        picture = tmp_path / f"{label}.png"
        drawn = CliRunner().invoke(cli, ["render", str(out), "--size", "160x200", "-o",
                                         str(picture)])  # fmt: skip
        assert drawn.exit_code == 0, drawn.output
        pixels = np.asarray(Image.open(picture).convert("RGB")).astype(float) / 255
        hue = pixels / np.maximum(pixels.sum(axis=2, keepdims=True), 1e-9)
        bone = np.asarray(HUMAN_COLOUR) / sum(HUMAN_COLOUR)
        pictures[label] = int((np.abs(hue - bone).max(axis=2) < 0.012).sum())
    assert pictures["with"] > 30 + pictures["without"]  # the hand's box is drawn


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_fitted_subject_file_reproduces_the_exo(coupled_embedded, tmp_path, side):
    result = coupled_embedded[side]
    again = build(side, subject_path=result.out_dir / SUBJECT_NAME, out=tmp_path / "exo")
    for name in ("meii_exo.osim", "meii_exo.urdf", "manifest.json"):
        assert (again.out_dir / name).read_bytes() == (result.out_dir / "exo" / name).read_bytes()
    # The exo inside the coupled model is the build's .osim, meshes pointing into exo/.
    coupled = etree.parse(str(result.out_dir / COUPLED_NAME)).getroot()
    exo = etree.parse(str(again.out_dir / "meii_exo.osim")).getroot()
    for body in exo.iter("Body"):
        twin = coupled.find(f".//BodySet/objects/Body[@name='{body.get('name')}']")
        for tag in ("mass", "mass_center", "inertia"):
            assert twin.find(tag).text == body.find(tag).text
        if body.find(".//mesh_file") is not None:
            assert twin.find(".//mesh_file").text == "exo/" + body.find(".//mesh_file").text
    fitted = result.report["fitted"]["values"]
    manifest = json.loads((again.out_dir / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["subject"]["slide_height"] == pytest.approx(fitted["slide_height"], abs=1e-12)
    assert math.degrees(manifest["subject"]["cart_rotation"]) == pytest.approx(
        fitted["cart_rotation"], abs=1e-9)


def _frames(model, state, name):
    osim = opensim_module()
    force = osim.BushingForce.safeDownCast(model.getForceSet().get(name))
    one = force.getComponent(f"{name.removesuffix('_cuff')}_cuff_on_exo")
    two = force.getComponent(f"{name.removesuffix('_cuff')}_cuff_on_human")
    out = []
    for frame in (one, two):
        t = osim.PhysicalFrame.safeDownCast(frame).getTransformInGround(state)
        rot = np.array([[t.R().get(r, c) for c in range(3)] for r in range(3)])
        out.append((t.p().to_numpy(), rot))
    return out


@pytest.mark.parametrize("which", ["embedded", "pose2sim"])
def test_the_cuffs_start_undeflected_at_the_stated_places(coupled_embedded, coupled_pose2sim,
                                                         which):
    result = (coupled_embedded if which == "embedded" else coupled_pose2sim)["right"]
    model, state, _ = _load(result.out_dir / COUPLED_NAME)
    model.realizePosition(state)
    for name, cuff in result.report["cuffs"].items():
        (p1, r1), (p2, r2) = _frames(model, state, f"{name}_cuff")
        assert np.allclose(p1, p2, atol=1e-9) and np.allclose(r1, r2, atol=1e-9)
        assert np.allclose(p1, cuff["point_in_ground_m"], atol=1e-9)
    force = opensim_module().BushingForce.safeDownCast(model.getForceSet().get("forearm_cuff"))
    assert force.get_translational_stiffness().get(0) == 2000.0
    assert result.report["cuffs"]["forearm"]["human_body"] == "ulna_r"


def test_cuff_settings_come_from_the_coupling_file(tmp_path):
    config = tmp_path / "coupling.toml"
    config.write_text("[cuffs.handle]\ntranslational_stiffness_n_per_m = 5000.0\n"
                      "rotational_damping_nms_per_rad = 0.9\n[cuffs.upper_arm]\nposition = 0.8\n")
    result = couple(None, "right", out=tmp_path / "out", coupling=config)
    model, _, log = _load(result.out_dir / COUPLED_NAME)
    handle = opensim_module().BushingForce.safeDownCast(model.getForceSet().get("handle_cuff"))
    assert handle.get_translational_stiffness().get(2) == 5000.0
    assert handle.get_rotational_damping().get(1) == 0.9
    report = result.report["human"]
    upper = np.array(result.report["cuffs"]["upper_arm"]["point_in_ground_m"])
    expected = np.array(report["shoulder_m"]) + 0.8 * (
        np.array(report["elbow_centre_m"]) - np.array(report["shoulder_m"]))
    assert np.allclose(upper, expected, atol=1e-12)


def test_clashing_names_are_prefixed_and_other_names_are_read_from_the_coupling_file(tmp_path):
    """An arm whose upper arm is called 'upper_arm' (the exo's name) and whose coordinates
    carry names no family uses."""
    text = etree.tostring(arm_element("right", BodySize())).decode()
    names = {"humerus_r": "upper_arm", "elbow_flex_r": "elbow_flexion", "pro_sup_r": "rot",
             "wrist_flex_r": "wf", "wrist_dev_r": "wd"}
    for old, new in names.items():
        text = text.replace(old, new)
    source = tmp_path / "arm.osim"
    source.write_text(text)
    config = tmp_path / "coupling.toml"
    config.write_text('[coordinates]\nelbow = "elbow_flexion"\npro_sup = "rot"\n'
                      'wrist_flexion = "wf"\nwrist_deviation = "wd"\n')
    result = couple(source, "right", out=tmp_path / "out", coupling=config)
    assert result.report["renamed"] == {"elbow_flexion": "exo_elbow_flexion",
                                        "upper_arm": "exo_upper_arm"}
    model, state, log = _load(result.out_dir / COUPLED_NAME)
    assert log == ""
    assert model.getCoordinateSet().contains("exo_elbow_flexion")
    assert model.getBodySet().contains("exo_upper_arm")
    assert result.report["misalignment"]["elbow"]["angle_deg"] < 1e-5


def test_a_mobl_arms_model_is_recognised_by_its_names(tmp_path):
    text = etree.tostring(arm_element("right", BodySize())).decode()
    for old, new in {"elbow_flex_r": "elbow_flexion", "pro_sup_r": "pro_sup",
                     "wrist_flex_r": "flexion", "wrist_dev_r": "deviation"}.items():
        text = text.replace(old, new)
    source = tmp_path / "mobl.osim"
    source.write_text(text)
    report = couple(source, "right", out=tmp_path / "out").report
    assert report["human"]["family"] == "MoBL-ARMS/Gonzalez"
    assert report["renamed"] == {"elbow_flexion": "exo_elbow_flexion"}


def test_a_locked_arm_coordinate_is_reported_and_unlocked(tmp_path):
    root = arm_element("right", BodySize())
    root.find(".//Coordinate[@name='wrist_dev_r']/locked").text = "true"
    source = tmp_path / "arm.osim"
    source.write_bytes(etree.tostring(root))
    result = couple(source, "right", out=tmp_path / "out")
    info = result.report["human"]["coordinates"]["wrist_deviation"]
    assert info["locked_in_file"] is True and info["handling"].startswith("unlocked")
    model, state, _ = _load(result.out_dir / COUPLED_NAME)
    assert not model.getCoordinateSet().get("wrist_dev_r").getLocked(state)


def test_the_rest_of_the_fetched_person_is_locked_and_the_arm_is_free(coupled_pose2sim):
    result = coupled_pose2sim["right"]
    model, state, _ = _load(result.out_dir / COUPLED_NAME)
    coords = model.getCoordinateSet()
    assert coords.get("pelvis_ty").getLocked(state) and coords.get("arm_add_r").getLocked(state)
    for name in ("elbow_flex_r", "pro_sup_r", "wrist_flex_r", "wrist_dev_r"):
        assert not coords.get(name).getLocked(state)
    assert coords.get("elbow_flex_r").getValue(state) == pytest.approx(math.pi / 2)
    assert "pelvis_ty" in result.report["human"]["locked_in_coupled_model"]


def test_two_couplings_give_byte_identical_files(coupled_embedded, tmp_path):
    again = couple(None, "right", out=tmp_path / "again")
    first = coupled_embedded["right"].out_dir
    for name in (COUPLED_NAME, SUBJECT_NAME, REPORT_NAME, "exo/meii_exo.osim"):
        assert (again.out_dir / name).read_bytes() == (first / name).read_bytes(), name


def _gravity_torque_about_the_elbows(path, exo_elbow, human_elbow):
    """dV/dq of gravity when the exo's and the human's elbows turn together (OpenSim)."""
    osim = opensim_module()
    model = osim.Model(str(path))
    state = model.initSystem()
    bodies = model.getBodySet()
    g = -model.getGravity().to_numpy()
    coords = model.getCoordinateSet()

    def potential(delta):
        for name in (exo_elbow, human_elbow):
            coord = coords.get(name)
            coord.setValue(state, coord.getDefaultValue() + delta, False)
        model.realizePosition(state)
        return sum(bodies.get(i).getMass() * (g @ bodies.get(i).findStationLocationInGround(
            state, bodies.get(i).getMassCenter()).to_numpy()) for i in range(bodies.getSize()))

    h = 1e-6
    return (potential(h) - potential(-h)) / (2 * h)


def test_the_counterweight_balances_the_forearm_and_hand_about_the_elbow(tmp_path,
                                                                        coupled_embedded):
    balanced = couple(None, "right", out=tmp_path / "cw", counterweight=True)
    q7 = balanced.report["fitted"]["counterweight_m"]
    assert 0.0 < q7 < 0.15  # inside its travel, so the balance is exact
    unbalanced = _gravity_torque_about_the_elbows(
        coupled_embedded["right"].out_dir / COUPLED_NAME, "elbow_flexion", "elbow_flex_r")
    torque = _gravity_torque_about_the_elbows(balanced.out_dir / COUPLED_NAME,
                                              "elbow_flexion", "elbow_flex_r")
    assert abs(unbalanced) > 0.5  # N m: without it the forearm side pulls
    assert abs(torque) < 1e-6 * abs(unbalanced) + 1e-6

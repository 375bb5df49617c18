"""Fit quality: the exo's axes on the arm's, on the fetched model and the embedded arm, and a
deliberately displaced arm gives the misalignment it should."""

from __future__ import annotations

import math

import numpy as np
import pytest
from lxml import etree

from meii_model.commands.coupling.arm import arm_element
from meii_model.commands.coupling.couple import couple
from meii_model.robot.subject import BodySize

#: The stated tolerances on the Pose2Sim (Rajagopal) model, docs/coupling.md: its elbow axis
#: is 2.2 deg off perpendicular to its pro/sup axis and its wrist axes do not cross, which the
#: exo (perpendicular, crossing axes) cannot follow exactly.
POSE2SIM_TOLERANCE = {
    "elbow": (3.0, 0.006),
    "pro_sup": (1.0, 0.003),
    "wrist_flexion": (1.0, 0.003),
    "wrist_deviation": (4.0, 0.006),
}
POSE2SIM_GRIP = 0.008


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_fetched_model_fits_within_the_stated_tolerances(coupled_pose2sim, side):
    report = coupled_pose2sim[side].report
    assert report["human"]["family"] == "Rajagopal/Hamner/Pose2Sim"
    for role, (angle, distance) in POSE2SIM_TOLERANCE.items():
        pair = report["misalignment"][role]
        assert pair["angle_deg"] <= angle, (role, pair)
        assert pair["distance_m"] <= distance, (role, pair)
    assert report["grip_offset_m"]["length"] <= POSE2SIM_GRIP
    assert report["fitted"]["at_bound"] == []


def test_both_sides_of_the_fetched_model_fit_as_mirror_images(coupled_pose2sim):
    right, left = (coupled_pose2sim[s].report for s in ("right", "left"))
    for role in POSE2SIM_TOLERANCE:
        assert right["misalignment"][role]["angle_deg"] == pytest.approx(
            left["misalignment"][role]["angle_deg"], abs=1e-3)
    for name in ("cart_rotation", "cart_x", "slide_height", "elbow_flexion"):
        assert right["fitted"]["values"][name] == pytest.approx(left["fitted"]["values"][name],
                                                                abs=1e-4)


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_embedded_arm_fits_exactly_on_both_sides(coupled_embedded, side):
    report = coupled_embedded[side].report
    for role in ("elbow", "pro_sup", "wrist_flexion", "wrist_deviation"):
        assert report["misalignment"][role]["angle_deg"] < 1e-5
    for role in ("elbow", "pro_sup"):
        assert report["misalignment"][role]["distance_m"] < 1e-7
    assert report["grip_offset_m"]["length"] < 1e-7


@pytest.mark.parametrize("side", ["right", "left"])
def test_table_4_maps_onto_the_human_coordinates_with_the_measured_signs(
    coupled_embedded, coupled_pose2sim, side
):
    """Elbow and wrist flexion keep their sense; the exo's q8 turns the thumb laterally
    (docs/conventions.md), which is supination: the opposite of pro_sup's pronation."""
    for result in (coupled_embedded[side], coupled_pose2sim[side]):
        mapping = result.report["mapping"]
        assert (mapping["elbow"]["sign"], mapping["pro_sup"]["sign"],
                mapping["wrist_flexion"]["sign"]) == (1, -1, 1)
    embedded = coupled_embedded[side].report["mapping"]
    # The embedded arm is flexed 90 deg at Table 4's 0: full extension (q6 = -90) is 0.
    assert embedded["elbow"]["human_at_full_extension_deg"] == pytest.approx(0.0, abs=1e-5)
    assert embedded["wrist_deviation"]["sign"] == 1  # radial deviation positive, as beta


def _arm_file(tmp_path, side, edit):
    root = arm_element(side, BodySize())
    edit(root)
    path = tmp_path / f"arm_{side}.osim"
    path.write_bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8"))
    return path


@pytest.mark.parametrize("tilt_deg", [2.0, 4.0])
def test_a_tilted_forearm_axis_shows_its_tilt_as_misalignment(tmp_path, tilt_deg):
    """Tilt the arm's pro/sup axis toward the elbow axis by t: the exo's axes stay
    perpendicular, so the elbow and forearm pairs together are at least t apart (the
    triangle inequality on the sphere), and the fit spreads no more
    onto them than the tilt itself (the tilted hand pulls the grip and the wrist axis too)."""
    t = math.radians(tilt_deg)

    def edit(root):
        joint = root.find(".//CustomJoint[@name='radioulnar_r']")
        axis = joint.find("SpatialTransform/TransformAxis[@name='rotation1']/axis")
        axis.text = f"0 {math.cos(t)!r} {math.sin(t)!r}"

    report = couple(_arm_file(tmp_path, "right", edit), "right", out=tmp_path / "out").report
    elbow = report["misalignment"]["elbow"]["angle_deg"]
    forearm = report["misalignment"]["pro_sup"]["angle_deg"]
    assert tilt_deg - 1e-6 <= elbow + forearm <= 2.0 * tilt_deg
    assert elbow > 0.1 * tilt_deg and forearm > 0.1 * tilt_deg


def test_a_shifted_arm_moves_the_exo_by_the_shift_and_stays_aligned(tmp_path, coupled_embedded):
    shift = np.array([0.03, -0.05, 0.02])

    def edit(root):
        weld = root.find(".//WeldJoint")
        weld.find("socket_parent_frame").text = "ground_offset"
        frames = etree.SubElement(weld, "frames")
        frame = etree.SubElement(frames, "PhysicalOffsetFrame", name="ground_offset")
        etree.SubElement(frame, "socket_parent").text = "/ground"
        etree.SubElement(frame, "translation").text = " ".join(repr(float(v)) for v in shift)
        etree.SubElement(frame, "orientation").text = "0 0 0"

    report = couple(_arm_file(tmp_path, "right", edit), "right", out=tmp_path / "out").report
    base = coupled_embedded["right"].report
    assert np.allclose(report["frame0_in_ground_m"], shift, atol=1e-12)
    assert report["misalignment"]["elbow"]["distance_m"] < 1e-7
    for name in ("cart_x", "cart_z", "slide_height"):  # frame 0 follows the shoulder
        assert report["fitted"]["values"][name] == pytest.approx(
            base["fitted"]["values"][name], abs=1e-7)


@pytest.mark.slow
def test_the_full_body_model_with_muscles_couples_like_the_simple_one(tmp_path,
                                                                     coupled_pose2sim):
    from meii_model.engines.opensim_engine import captured_log, opensim_module
    from tests.commands.coupling.conftest import MUSCLES, human_model

    result = couple(human_model(MUSCLES), "right", out=tmp_path / "muscles")
    simple = coupled_pose2sim["right"].report
    for role in POSE2SIM_TOLERANCE:
        assert result.report["misalignment"][role]["angle_deg"] == pytest.approx(
            simple["misalignment"][role]["angle_deg"], abs=1e-6)
    with captured_log() as sink:
        model = opensim_module().Model(str(result.out_dir / "exo_human.osim"))
        model.initSystem()
        assert sink.getString() == ""
    assert model.getMuscles().getSize() > 300


def test_the_reference_elbow_sets_the_exo_s_neutral_elbow(tmp_path):
    report = couple(None, "right", out=tmp_path / "out", elbow_deg=60.0).report
    assert report["fitted"]["values"]["elbow_flexion"] == pytest.approx(-30.0, abs=1e-5)
    assert report["human"]["coordinates"]["elbow"]["reference_deg"] == pytest.approx(60.0)
    assert report["mapping"]["elbow"]["human_at_full_extension_deg"] == pytest.approx(0.0,
                                                                                   abs=1e-5)

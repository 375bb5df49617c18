"""validate with an MJCF: MuJoCo joins every comparison, and the passive drop is checked."""

from __future__ import annotations

import pytest

from meii_model.commands.build import build
from meii_model.robot.model import ARMS
from meii_model.validate import tolerances, validate_build
from meii_model.writers import WriteOptions
from meii_model.writers.manifest import read_manifest
from tests.validate.conftest import SAMPLES
from tests.validate.tamper import copy_build, edit_xml, rehash, shift

MJCF = "mjcf/mujoco"


def _failed(report) -> set[str]:
    return {c.name for c in report.checks if not c.passed}


@pytest.mark.parametrize("arm", ARMS)
def test_mujoco_from_the_mjcf_joins_every_check_and_passes(clean_reports, arm):
    report = clean_reports[arm]
    assert report.passed, _failed(report)
    names = [c.name for c in report.checks]
    for name in (f"closures: {MJCF}", f"closures: {MJCF} equality residuals",
                 f"closures: {MJCF} neutral keyframe (closures and locks)",
                 "mass properties: meii_exo.xml", "total mass vs the model (every file)",
                 f"poses position: reference ~ {MJCF}", f"dynamics M(q): reference ~ {MJCF}",
                 f"drop: {MJCF} loop gap over 1 s"):  # fmt: skip
        assert name in names, name
    for check in report.checks:
        if check.group == "closures" and MJCF in check.name:
            assert check.worst <= tolerances.CLOSURE
    drop = [c for c in report.checks if c.group == "drop"]
    assert len(drop) == 6 and all(c.passed for c in drop)
    gap = report.check(f"drop: {MJCF} loop gap over 1 s")
    assert 0 < gap.worst <= tolerances.DROP_GAP
    comparison = [c for c in drop if "~ osim/opensim" in c.name]
    assert len(comparison) == 2 and all(c.worst < c.tolerance for c in comparison)


def test_a_moved_closure_site_fails_the_mjcf_closures_only(builds, tmp_path):
    copy = copy_build(builds["right"], tmp_path / "build")
    edit_xml(copy / "meii_exo.xml", "//site[@name='wrist_ring_b2']", shift("pos", 0, 1e-4))
    rehash(copy)
    report = validate_build(copy, samples=3)
    failed = {c.name for c in report.checks if not c.passed and c.group == "closures"}
    assert failed == {f"closures: {MJCF}", f"closures: {MJCF} equality residuals",
                      f"closures: {MJCF} neutral keyframe (closures and locks)"}  # fmt: skip
    failure = report.check(f"closures: {MJCF}").failures[0]
    assert failure.file == "meii_exo.xml" and "rail2_ring_closure" in failure.element
    assert not any(c.group == "poses" and not c.passed for c in report.checks)


def test_a_wrong_mjcf_gravity_fails_its_gravity_rows(builds, tmp_path):
    copy = copy_build(builds["right"], tmp_path / "build")
    edit_xml(copy / "meii_exo.xml", "option", shift("gravity", 1, 0.01))
    rehash(copy)
    report = validate_build(copy, samples=2)
    failed = {c.name for c in report.checks if not c.passed and c.group == "dynamics"}
    assert failed and all(name.startswith("dynamics g(q)") and MJCF in name for name in failed)


def test_a_rail_without_its_stop_fails_the_drop(builds, tmp_path):
    copy = copy_build(builds["left"], tmp_path / "build")

    def unlimit(el):
        el.set("limited", "false")

    edit_xml(copy / "meii_exo.xml", "//joint[@name='rail1_translation']", unlimit)
    rehash(copy)
    report = validate_build(copy, samples=2)
    check = report.check(f"drop: {MJCF} stops hold (rails)")
    assert not check.passed and check.worst > tolerances.STOP_LENGTH
    assert check.failures[0].element == "joint rail1_translation"


def test_a_z_up_build_validates_in_frame_0(tmp_path):
    out = build("left", out=tmp_path / "z", options=WriteOptions(up="z")).out_dir
    assert read_manifest(out)["up"] == "z"
    assert read_manifest(out)["frames"]["0"]["mjcf_body"] == "world_y_up"
    report = validate_build(out, samples=min(SAMPLES, 4))
    assert report.passed, _failed(report)
    assert report.check(f"poses position: urdf/pinocchio ~ {MJCF}").worst < 1e-12


def test_the_manifest_maps_every_coordinate_to_its_mujoco_joint_and_addresses(builds):
    import mujoco

    for arm, folder in builds.items():
        manifest = read_manifest(folder)
        model = mujoco.MjModel.from_xml_path(str(folder / manifest["files"]["mjcf"]["path"]))
        entries = manifest["coordinates"] + manifest["auxiliary_coordinates"]
        for entry in entries:
            joint = model.joint(entry["mjcf_joint"])
            assert entry["mjcf_qpos_address"] == int(joint.qposadr[0]), (arm, entry["name"])
            assert entry["mjcf_dof_address"] == int(joint.dofadr[0]), (arm, entry["name"])
        assert len({e["mjcf_qpos_address"] for e in entries}) == model.nq == 18 + 6
        assert {e["role"] for e in manifest["auxiliary_coordinates"]} == {"auxiliary"}


@pytest.mark.parametrize(("xpath", "attribute", "element"), [
    ("//joint[@name='elbow_flexion']", "frictionloss", "joint elbow_flexion"),
    ("actuator/motor[@joint='rail2_translation']", "ctrlrange", "motor rail2_translation"),
    ("equality/joint[@joint1='slide_height']", "polycoef", "lock slide_height"),
    ("//joint[@name='wrist_alpha']", "frictionloss", "joint wrist_alpha"),
])  # fmt: skip
def test_an_edited_mjcf_value_fails_its_coordinates_row_naming_it(builds, tmp_path, xpath,
                                                                  attribute, element):  # fmt: skip
    copy = copy_build(builds["right"], tmp_path / "build")
    edit_xml(copy / "meii_exo.xml", xpath, shift(attribute, 0, 1e-3))
    rehash(copy)
    report = validate_build(copy, samples=2)
    check = report.check("coordinates & names: meii_exo.xml")
    assert not check.passed and check.failures[0].element == element

"""The mirror relation of a left build."""

from __future__ import annotations

import shutil

from meii_model.validate import validate_build

from ..tamper import copy_build, rehash


def test_a_right_arm_urdf_in_a_left_build_fails_the_mirror_check(builds, tmp_path):
    copy = copy_build(builds["left"], tmp_path / "left")
    shutil.copyfile(builds["right"] / "meii_exo.urdf", copy / "meii_exo.urdf")
    rehash(copy)
    report = validate_build(copy, samples=4)
    mirror = report.check("mirror: left files = M T_right M")
    assert not mirror.passed
    assert {f.file for f in mirror.failures} == {"meii_exo.urdf"}
    names = report.check("coordinates & names: meii_exo.urdf")
    assert any("meii_exo_right" in f.message for f in names.failures)


def test_the_left_frames_are_proper_rotations(clean_reports):
    mirror = clean_reports["left"].check("mirror: left files = M T_right M")
    for figures in mirror.details.values():
        assert figures["det R - 1"]["worst"] < 1e-12

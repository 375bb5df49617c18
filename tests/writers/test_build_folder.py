"""``BuildFolder``: the one reader of a built folder (validate, render and motion use it)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from meii_model.errors import InputError
from meii_model.robot.model import build_model
from meii_model.writers import DEFAULT_FORMATS, FORMATS
from meii_model.writers.build_folder import BuildFolder


@pytest.mark.parametrize("arm", ["right", "left"])
def test_a_build_folder_gives_its_arm_model_coordinates_and_files(default_builds, arm):
    result = default_builds[arm]
    folder = BuildFolder.open(result.out_dir)
    assert folder.arm == arm and folder.manifest == result.manifest
    assert BuildFolder.open(result.out_dir / "manifest.json").path == result.out_dir
    expected = build_model(arm)
    assert folder.coordinates == expected.coordinates  # every field, through the JSON
    np.testing.assert_array_equal(folder.model.default_q, expected.default_q)
    for role in DEFAULT_FORMATS:  # the ROS 2 package is written on request only
        assert folder.file(role) == result.out_dir / FORMATS[role].FILENAME
        assert folder.file(role).is_file()
    assert set(folder.format_files) == set(DEFAULT_FORMATS)
    assert folder.mesh_dir == result.out_dir / "meshes"
    assert sorted(folder.meshes.values()) == sorted(p for p in result.files
                                                    if p.parent.name == "meshes")  # fmt: skip


def test_a_missing_role_or_a_folder_that_is_no_build_is_an_input_error(default_builds, tmp_path):
    copy = shutil.copytree(default_builds["right"].out_dir, tmp_path / "right")
    data = json.loads((copy / "manifest.json").read_text())
    del data["files"]["srdf"]
    (copy / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="holds no srdf file"):
        BuildFolder.open(copy).file("srdf")
    assert "srdf" not in BuildFolder.open(copy).format_files
    with pytest.raises(InputError, match="no manifest"):
        BuildFolder.open(tmp_path)
    assert not BuildFolder.is_build(tmp_path) and BuildFolder.is_build(copy)


def test_a_coordinate_entry_without_a_key_names_it(default_builds, tmp_path):
    copy = shutil.copytree(default_builds["left"].out_dir, tmp_path / "left")
    data = json.loads((copy / "manifest.json").read_text())
    del data["coordinates"][5]["default"]
    (copy / "manifest.json").write_text(json.dumps(data))
    # refused when the manifest is read (meii_model.writers.manifest_check), naming q6 and the key
    with pytest.raises(InputError, match=r"coordinate q6 elbow_flexion\.default = None"):
        _ = BuildFolder.open(copy).coordinates

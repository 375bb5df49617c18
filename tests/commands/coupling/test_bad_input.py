"""Bad input: one line, exit 2, nothing written (not the output folder, no temporary)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner
from lxml import etree

from meii_model.commands.coupling.arm import arm_element
from meii_model.robot.subject import BodySize
from meii_model_cli.main import cli


def _arm(tmp_path: Path, edit=None, name="arm.osim") -> Path:
    root = arm_element("right", BodySize())
    if edit:
        edit(root)
    path = tmp_path / name
    path.write_bytes(etree.tostring(root))
    return path


def _dangling(root):
    root.find(".//CustomJoint[@name='elbow_r']/socket_child_frame").text = "/bodyset/nothing"


def _long_forearm(root):
    joint = root.find(".//CustomJoint[@name='radius_hand_r']")
    joint.find("frames/PhysicalOffsetFrame/translation").text = "0 -0.42 0"


CASES = {
    "dangling joint": (lambda p: _arm(p, _dangling), "right", "OpenSim cannot"),
    "wrong side": (lambda p: _arm(p), "left", "no left arm (the model has a right arm)"),
    "unreachable": (lambda p: _arm(p, _long_forearm), "right", "cannot be set up for this arm"),
    "corrupt": (lambda p: _truncated(p), "right", "not an OpenSim model"),
    "not a model": (lambda p: _other_xml(p), "right", "not an OpenSim model"),
    "missing": (lambda p: p / "nothing.osim", "right", "no such file"),
}


def _truncated(tmp_path: Path) -> Path:
    path = _arm(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def _other_xml(tmp_path: Path) -> Path:
    path = tmp_path / "other.osim"
    path.write_text("<robot name='x'/>")
    return path


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_human_models_exit_2_with_one_line_and_write_nothing(tmp_path, case):
    make, side, message = CASES[case]
    source = make(tmp_path)
    out = tmp_path / "out"
    before = sorted(p.name for p in tmp_path.iterdir())
    result = CliRunner().invoke(cli, ["couple", "--human", str(source), "--side", side,
                                      "--out", str(out)])  # fmt: skip
    assert result.exit_code == 2, (result.output, result.stderr)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("meii-model: error: "), result.stderr
    assert message in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no out/, no .out.tmp-*


def test_a_bad_coupling_file_names_the_key(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("[cuffs.forearm]\ntranslational_stiffness_n_per_m = -5\n")
    result = CliRunner().invoke(cli, ["couple", "--coupling", str(config), "--out",
                                      str(tmp_path / "out")])  # fmt: skip
    assert result.exit_code == 2
    assert "cuffs.forearm.translational_stiffness_n_per_m = -5" in result.stderr
    assert not (tmp_path / "out").exists()


def test_an_existing_folder_is_kept_without_force(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    for extra in ([], ["--force"]):
        result = CliRunner().invoke(cli, ["couple", "--out", str(out), *extra])
        assert result.exit_code == 2
        assert (out / "mine.txt").read_text() == "keep"


def test_an_input_inside_the_output_folder_is_refused(tmp_path, coupled_embedded):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(coupled_embedded["right"].out_dir, out)
    source = _arm(out)
    result = CliRunner().invoke(cli, ["couple", "--human", str(source), "--out", str(out),
                                      "--force"])  # fmt: skip
    assert result.exit_code == 2 and "inside the output folder" in result.stderr
    assert source.is_file()


@pytest.mark.parametrize("human", [False, True])
def test_an_elbow_outside_the_arms_range_names_elbow_not_a_temporary_file(tmp_path, human):
    out = tmp_path / "out"
    source = ["--human", str(_arm(tmp_path))] if human else []
    before = sorted(p.name for p in tmp_path.iterdir())
    result = CliRunner().invoke(cli, ["couple", *source, "--elbow", "500", "--out", str(out)])
    assert result.exit_code == 2, (result.output, result.stderr)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("meii-model: error: --elbow 500: "), lines
    assert "elbow_flex_r = 500 deg" in lines[0] and "0 .. 150 deg" in lines[0]
    assert ".tmp-" not in lines[0] and "embedded_arm" not in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before

"""``meii-model couple`` and ``meii-model render`` of its folder, as a user runs them."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from meii_model_cli.main import cli


def test_couple_writes_the_folder_and_prints_the_summary(tmp_path):
    out = tmp_path / "coupled"
    result = CliRunner().invoke(cli, ["couple", "--side", "left", "--counterweight",
                                      "--compatibility", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [
        "coupling.json", "exo", "exo_human.osim", "subject.toml"]
    lines = result.output.splitlines()
    assert lines[0].startswith("coupled the left arm of meii_embedded_arm_left")
    assert any(line.strip().startswith("elbow") and "deg apart" in line for line in lines)
    report = json.loads((out / "coupling.json").read_text())
    assert 0.0 < report["fitted"]["counterweight_m"] <= 0.15
    assert report["load_check"]["warnings"] == 0
    assert report["compatibility"]["reverse"]["driven"] == "human"
    assert any(line.strip().startswith("reverse (human driven)") for line in lines)

    picture = tmp_path / "coupled.png"
    drawn = CliRunner().invoke(cli, ["render", str(out), "--size", "200x240", "-o",
                                     str(picture)])  # fmt: skip
    assert drawn.exit_code == 0, drawn.output
    pixels = np.asarray(Image.open(picture).convert("RGB")).astype(int)
    red = (pixels[..., 0] > 170) & (pixels[..., 1] < 110) & (pixels[..., 2] < 110)
    assert red.sum() > 50  # the arm's segments are drawn
    refused = CliRunner().invoke(cli, ["render", str(out), "--pose", "elbow=-30", "-o",
                                       str(tmp_path / "x.png")])  # fmt: skip
    assert refused.exit_code == 2 and "reference pose" in refused.stderr


def test_build_with_a_human_model_couples_it(tmp_path, simple_model):
    out = tmp_path / "coupled"
    result = CliRunner().invoke(cli, ["build", "--human", str(simple_model), "--arm", "left",
                                      "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads((out / "coupling.json").read_text())
    assert report["human"]["side"] == "left" and report["human"]["bodies"]["hand"] == "hand_l"


@pytest.mark.slow
def test_the_left_coupled_picture_is_the_right_one_mirrored(tmp_path, coupled_embedded):
    pictures = {}
    for side in ("right", "left"):
        path = tmp_path / f"{side}.png"
        result = CliRunner().invoke(cli, ["render", str(coupled_embedded[side].out_dir),
                                          "--size", "120x150", "-o", str(path)])  # fmt: skip
        assert result.exit_code == 0, result.output
        pictures[side] = np.asarray(Image.open(path).convert("L")).astype(int)
    mirrored = pictures["right"][:, ::-1]
    assert np.mean(np.abs(mirrored - pictures["left"]) > 40) < 0.01


@pytest.mark.parametrize("given", [["--formats", "urdf"], ["--mesh-uri", "package"],
                                   ["--package-name", "exo"], ["--mesh-dir", "meshes"],
                                   ["--up", "z"], ["--validate"], ["--samples", "5"]])  # fmt: skip
def test_build_with_a_human_refuses_the_options_a_coupling_ignores(tmp_path, given):
    out = tmp_path / "coupled"
    result = CliRunner().invoke(cli, ["build", "--human", str(tmp_path / "arm.osim"), *given,
                                      "--out", str(out)])  # fmt: skip
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert lines == [f"meii-model: error: {given[0]}: does not go with --human (the coupling's "
                     "exo/ is a build of the default formats and options; validate it with "
                     "meii-model validate OUT/exo)"]  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_the_summary_names_the_built_in_arm_as_such(coupled_embedded):
    from meii_model.commands.coupling.couple import summary

    for side, result in coupled_embedded.items():
        first = summary(result)[0]
        assert first == (f"coupled the {side} arm of meii_embedded_arm_{side} (the built-in arm)"
                         f" into {result.out_dir}:")  # fmt: skip
        assert json.loads((result.out_dir / "coupling.json").read_text())["human"]["built_in"]


def test_the_summary_names_a_human_models_family(coupled_pose2sim):
    from meii_model.commands.coupling.couple import summary

    for result in coupled_pose2sim.values():
        first = summary(result)[0]
        assert f"({result.report['human']['family']}) into " in first
        assert "built-in" not in first and result.report["human"]["built_in"] is False


def test_the_fitted_settings_print_at_their_stated_precision(coupled_embedded,
                                                             coupled_pose2sim):  # fmt: skip
    """0.01 deg and 0.01 mm, as the misalignment lines: no round-off such as
    ``cart_rotation -5.332e-09 deg``, no ``-0.00``; each printed value is the fitted one."""
    from meii_model.commands.coupling.couple import summary

    item = re.compile(r"^(\w+) (-?\d+\.(\d+)) (deg|m)$")
    for result in [*coupled_embedded.values(), *coupled_pose2sim.values()]:
        fitted = result.report["fitted"]
        (line,) = [x for x in summary(result) if x.startswith("  fitted: ")]
        printed = line[len("  fitted: "):].split(", ")
        assert len(printed) == len(fitted["values"])
        for text in printed:
            key, number, decimals, unit = item.match(text).groups()
            assert unit == fitted["units"][key]
            assert len(decimals) == {"deg": 2, "m": 5}[unit]
            assert not re.fullmatch(r"-0\.0+", number), text
            assert float(number) == pytest.approx(fitted["values"][key],
                                                  abs=0.51 * 10 ** -len(decimals))  # fmt: skip

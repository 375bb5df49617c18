"""The picture of the model: a PNG of the asked size, not blank, mirrored for the left arm,
with the wrist solved so that the mechanism is closed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib import image as mpimg

from meii_model.commands.render import model_for_folder, pose_coordinates, render_pose
from meii_model.errors import InputError, SolverError
from meii_model.kinematics.serial import COORDINATE_INDEX, ring_attachment_points
from meii_model.robot.meshes import committed_mesh_dir
from meii_model.robot.model import ARMS, build_model

POSE = {"elbow": -50.0, "forearm": 20.0, "alpha": 10.0, "beta": 5.0}
OTHER_POSE = {"elbow": -80.0, "forearm": -40.0, "alpha": -15.0, "beta": -10.0, "xc": 0.09}
SIZE = (240, 180)


@pytest.fixture(scope="module")
def models():
    return {arm: build_model(arm) for arm in ARMS}


def _pixels(path) -> np.ndarray:
    """RGB in 0..1, (H, W, 3)."""
    return mpimg.imread(path)[:, :, :3]


@pytest.fixture(scope="module")
def pictures(models, tmp_path_factory):
    folder = tmp_path_factory.mktemp("pictures")
    out = {}
    for key, arm, pose in (("right", "right", POSE), ("left", "left", POSE),
                           ("right_other", "right", OTHER_POSE)):  # fmt: skip
        out[key] = _pixels(render_pose(models[arm], pose, folder / f"{key}.png", size=SIZE))
    return out


def test_picture_has_the_requested_size(models, tmp_path):
    for width, height in ((240, 180), (150, 200)):
        path = render_pose(models["right"], POSE, tmp_path / "p.png", size=(width, height))
        assert _pixels(path).shape == (height, width, 3)


def test_picture_is_byte_reproducible(models, tmp_path):
    first = render_pose(models["left"], POSE, tmp_path / "a.png", size=SIZE).read_bytes()
    assert first == render_pose(models["left"], POSE, tmp_path / "b.png", size=SIZE).read_bytes()


def test_picture_is_not_blank(pictures):
    image = pictures["right"]
    background = np.all(image > 0.99, axis=-1)
    assert 0.05 < 1 - background.mean() < 0.9  # the robot covers part of the picture
    colours = np.unique((image * 255).round().astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 100  # shaded faces of several bodies, not a flat silhouette
    # The scene is centred and fills the picture in at least one direction.
    rows, cols = np.nonzero(~background)
    h, w = background.shape
    fill = max((rows.max() - rows.min()) / h, (cols.max() - cols.min()) / w)
    assert fill > 0.85
    assert abs((cols.max() + cols.min()) / 2 - w / 2) < 0.05 * w


def test_left_picture_is_the_right_one_mirrored(pictures):
    mirrored = np.abs(pictures["left"] - np.fliplr(pictures["right"])).mean()
    unmirrored = np.abs(pictures["left"] - pictures["right"]).mean()
    another_pose = np.abs(pictures["right_other"] - pictures["right"]).mean()
    assert mirrored < 0.1 * another_pose
    assert mirrored < 0.1 * unmirrored  # the left arm really is on the other side


def test_frames_are_drawn_on_request(models, tmp_path):
    plain = _pixels(render_pose(models["right"], POSE, tmp_path / "a.png", size=SIZE))
    framed = _pixels(
        render_pose(models["right"], POSE, tmp_path / "b.png", size=SIZE, show_frames=True)
    )
    changed = np.any(np.abs(framed - plain) > 0.1, axis=-1)
    assert changed.mean() > 0.002
    pure_green = (framed[:, :, 1] > 0.5) & (framed[:, :, 0] < 0.35) & (framed[:, :, 2] < 0.35)
    assert pure_green.sum() > 5  # the y axes (green); no mesh has that colour
    assert not ((plain[:, :, 1] > 0.5) & (plain[:, :, 0] < 0.35) & (plain[:, :, 2] < 0.35)).any()


def test_committed_meshes_draw_like_the_generated_ones(models, tmp_path):
    generated = _pixels(render_pose(models["left"], POSE, tmp_path / "g.png", size=SIZE))
    committed = _pixels(
        render_pose(
            models["left"], POSE, tmp_path / "c.png", size=SIZE,
            mesh_dir=committed_mesh_dir("left"),
        )
    )  # fmt: skip
    # float32 STL vs float64 meshes: a few edge pixels may round differently.
    difference = np.abs(generated - committed).max(axis=-1)
    assert (difference > 0.01).mean() < 0.002 and difference.max() < 0.1


def test_unreachable_wrist_pose_is_a_solver_error(models, tmp_path):
    with pytest.raises(SolverError, match="^--pose: cannot solve the wrist for alpha=80 deg"):
        render_pose(models["right"], {"alpha": 80.0}, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize(
    "pose, message",
    [
        ({"elbow": 40.0}, r"^--pose elbow=40: outside -91.5 \.\. 3 deg$"),
        ({"forearm": -120.0}, r"^--pose forearm=-120: outside -99 \.\. 108 deg$"),
        ({"wrist": 1.0}, "^--pose key 'wrist': allowed keys are elbow, forearm, alpha, beta, xc$"),
        ({"xc": math.nan}, "^--pose xc=nan: not a finite number$"),
    ],
)
def test_bad_pose_is_an_input_error(models, tmp_path, pose, message):
    with pytest.raises(InputError, match=message):
        render_pose(models["right"], pose, tmp_path / "x.png")


@pytest.mark.parametrize("size", [(10, 600), (800, 9000), ("a", 3), (800,)])
def test_bad_size_is_an_input_error(models, tmp_path, size):
    with pytest.raises(InputError, match="^--size "):
        render_pose(models["right"], POSE, tmp_path / "x.png", size=size)


@settings(max_examples=25, deadline=None)
@given(
    elbow=st.floats(-91.5, 3.0), forearm=st.floats(-99.0, 108.0),
    alpha=st.floats(-25.0, 25.0), beta=st.floats(-25.0, 25.0), xc=st.floats(0.08, 0.11),
    arm=st.sampled_from(ARMS),
)  # fmt: skip
def test_pose_places_the_joints_and_closes_the_wrist(elbow, forearm, alpha, beta, xc, arm):
    """Over the range of motion: q6, q8 are the asked angles, and the solved wrist puts the tips
    of rails 2 and 3 on the wrist ring's bearings 13b_2, 13b_3 (the loop closures)."""
    model = build_model(arm)
    pose = {"elbow": elbow, "forearm": forearm, "alpha": alpha, "beta": beta, "xc": xc}
    try:
        q = pose_coordinates(model, pose)
    except SolverError:
        return  # outside the rail travel: refused, which the test above covers
    assert q[COORDINATE_INDEX["elbow_flexion"]] == pytest.approx(math.radians(elbow))
    assert q[COORDINATE_INDEX["forearm_pronation"]] == pytest.approx(math.radians(forearm))
    poses = model.link_poses(q[None])
    points = ring_attachment_points(model.params.kin)
    if arm == "left":
        points = points * [1.0, 1.0, -1.0]
    ring = poses["wrist_ring"][0]
    for i in (2, 3):
        tip = poses[f"rail{i}"][0][:3, 3]
        bearing = ring[:3, :3] @ points[i - 1] + ring[:3, 3]
        assert np.linalg.norm(tip - bearing) < 1e-8


# --------------------------------------------------------------------------------------
# The command.


def _invoke(args):
    from meii_model_cli.commands.render import command

    return CliRunner().invoke(command, args)


def test_render_command_on_a_folder_without_manifest(tmp_path):
    out = tmp_path / "pose.png"
    pose = "elbow=-45,forearm=30,alpha=10,beta=0,xc=0.095"
    args = ["--arm", "left", "--pose", pose, "--size", "200x150", "--frames", "-o", str(out)]
    (tmp_path / "no_meshes").mkdir()
    result = _invoke([str(tmp_path / "no_meshes"), *args])
    assert result.exit_code == 0, result.output
    assert _pixels(out).shape == (150, 200, 3)
    assert "meii_exo_left" in result.output


def test_render_command_on_a_build_folder(tmp_path):
    from meii_model.commands.build import build

    folder = build("left", out=tmp_path / "left", formats="urdf").out_dir
    model, mesh_dir = model_for_folder(folder)
    assert model.arm == "left" and mesh_dir == folder / "meshes"
    out = tmp_path / "pose.png"
    result = _invoke([str(folder), "--size", "160x120", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert _pixels(out).shape == (120, 160, 3)
    result = _invoke([str(folder), "--arm", "right", "-o", str(out)])
    assert result.exit_code != 0 and "is the left arm" in str(result.exception)


def test_a_build_folder_gives_the_model_of_its_manifest(tmp_path):
    """model_for_folder rebuilds the model like validation does (model_from_manifest): the
    subject's settings are used, and a key that is no setting is refused, not dropped."""
    import json

    from meii_model.commands.build import build
    from meii_model.robot.subject import SubjectSettings

    config = tmp_path / "subject.toml"
    config.write_text("[passive]\ncart_x_m = 0.25\n", encoding="utf-8")
    folder = build("right", subject_path=config, out=tmp_path / "right", formats="srdf").out_dir
    model, _ = model_for_folder(folder)
    assert model.subject.cart_x == 0.25
    assert model.subject == SubjectSettings(**json.loads((folder / "manifest.json").read_text(
        encoding="utf-8"))["subject"])  # fmt: skip
    path = folder / "manifest.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    data["subject"]["knee"] = 0.1
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(InputError, match="subject: unknown key 'knee'"):
        model_for_folder(folder)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--size", "800by600"], "--size '800by600': expected WIDTHxHEIGHT"),
        (["--pose", "elbow"], "--pose: 'elbow' is not KEY=VALUE"),
        (["--pose", "knee=3"], "--pose: unknown key 'knee'"),
    ],
)
def test_render_command_rejects_bad_options(tmp_path, args, message):
    result = _invoke([str(tmp_path), *args, "-o", str(tmp_path / "x.png")])
    assert isinstance(result.exception, InputError)
    assert message in str(result.exception)


def test_render_command_rejects_a_missing_folder(tmp_path):
    result = _invoke([str(tmp_path / "nowhere"), "-o", str(tmp_path / "x.png")])
    assert isinstance(result.exception, InputError) and "not found" in str(result.exception)


def test_the_commands_messages_name_the_option_given(tmp_path, models, default_builds):
    """render and dynamics share the pose checks: one line that starts with the option."""
    from meii_model.commands.render import SIZE_LIMITS
    from meii_model_cli.main import cli

    folder = default_builds["right"].out_dir

    elbow = models["right"].coordinate("elbow_flexion")
    span = f"{math.degrees(elbow.lower):g} .. {math.degrees(elbow.upper):g} deg"
    out = tmp_path / "x.png"
    cases = [
        (["render", str(folder), "--pose", "elbow=-400", "-o", str(out)],
         f"--pose elbow=-400: outside {span}"),
        (["render", str(folder), "--size", "0x0", "-o", str(out)],
         f"--size 0x0: each side must be {SIZE_LIMITS[0]} .. {SIZE_LIMITS[1]} pixels"),
        (["dynamics", "--model", str(folder), "--pose", "elbow=-400"],
         f"--pose elbow=-400: outside {span}"),
    ]  # fmt: skip
    for args, message in cases:
        result = CliRunner().invoke(cli, args)
        assert result.exit_code == 2, result.output
        assert result.stderr == f"meii-model: error: {message}\n", args
    assert not out.exists()


def test_the_picture_is_written_in_the_format_of_its_suffix(models, pictures, tmp_path):
    from PIL import Image

    jpeg = render_pose(models["right"], POSE, tmp_path / "p.JPG", size=SIZE)
    with Image.open(jpeg) as picture:
        assert picture.format == "JPEG" and picture.size == SIZE
        pixels = np.asarray(picture.convert("RGB"), dtype=float) / 255.0
    assert np.mean(np.abs(pixels - pictures["right"])) < 0.03  # the PNG's, up to JPEG's loss
    result = _invoke([str(tmp_path), "--arm", "right", "-o", str(tmp_path / "x.bmp")])
    assert isinstance(result.exception, InputError)
    assert ".png, .jpg, .jpeg, .tif, .tiff, .webp" in str(result.exception)
    assert not (tmp_path / "x.bmp").exists()

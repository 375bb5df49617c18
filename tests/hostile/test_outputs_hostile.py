"""Hostile inputs and outputs of ``solve``, ``motion``, ``render`` and ``meshes``: no output
over an input, through a symbolic link or onto a device; bad files in one line."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import pytest

from tests.hostile.conftest import invoke, one_line_error, refused

POSES = "alpha_deg,beta_deg,xc_m\n0,0,0.1\n5,-5,0.09\n"
RECORDING = ("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m\n0,0,0,0.12,0.12,0.12\n"
             "0.1,0,0,0.12,0.12,0.12\n")


def _write(name: str, content: str | bytes):
    def make(sandbox) -> Path:
        path = sandbox.root / "user" / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return path

    return make


def _link(sandbox) -> str:
    os.symlink(sandbox.root / "user" / "thesis.tex", sandbox.root / "user" / "out.csv")
    return "user/out.csv"


def _hard_link(sandbox) -> str:
    os.link(sandbox.root / "user" / "in.csv", sandbox.root / "user" / "copy.csv")
    return "user/copy.csv"


def _fifo(sandbox) -> str:
    os.mkfifo(sandbox.root / "user" / "out.fifo")
    return "user/out.fifo"


def _device(sandbox) -> str:
    return "/dev/null"


SOLVE_OUTPUTS = {
    "output is the input": (lambda s: "user/in.csv", "is the input"),
    "output a hard link of the input": (_hard_link, "is the input"),
    "output a symlink": (_link, "symbolic link"),
    "output a FIFO": (_fifo, "FIFO"),
    "output a device": (_device, "device"),
    "output a folder": (lambda s: "user", "directory"),
    "output in a missing folder": (lambda s: "nothere/o.csv", "does not exist"),
}


@pytest.mark.parametrize("case", list(SOLVE_OUTPUTS))
def test_solve_output_refused(sandbox, case):
    make, fragment = SOLVE_OUTPUTS[case]
    _write("in.csv", POSES)(sandbox)
    target = make(sandbox)
    refused(sandbox, "solve", "--input", "user/in.csv", "--output", target,
            fragments=(fragment,))  # fmt: skip


SOLVE_INPUTS = {
    "duplicated time header": ("time,time,alpha_deg,beta_deg,xc_m\n0,0,0,0,0.1\n", "twice"),
    "duplicated column": ("alpha_deg,alpha_deg,xc_m\n0,0,0.1\n", "twice"),
    "digit separator 1_0": ("alpha_deg,beta_deg,xc_m\n1_0,0,0.1\n", "'1_0' is not a number"),
    "unknown header": ("a,b,c\n1,2,3\n", "is not one of"),
    "binary": (bytes(range(256)) * 8, "not a UTF-8"),
    "UTF-16": (POSES.encode("utf-16"), "not a UTF-8"),
    "empty": ("", "empty file"),
    "header only": ("alpha_deg,beta_deg,xc_m\n", "no data rows"),
    "short row": ("alpha_deg,beta_deg,xc_m\n0,0\n", "2 values"),
    "text value": ("alpha_deg,beta_deg,xc_m\n0,x,0.1\n", "'x' is not a number"),
}


@pytest.mark.parametrize("case", list(SOLVE_INPUTS))
def test_solve_input_refused(sandbox, case):
    content, fragment = SOLVE_INPUTS[case]
    _write("in.csv", content)(sandbox)
    refused(sandbox, "solve", "--input", "user/in.csv", "--output", "user/out.csv",
            fragments=(fragment,))  # fmt: skip


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--input", "user", "--output", "o.csv"], "directory"),
        (["--input", "/dev/zero", "--output", "o.csv"], "device"),
        (["--input", "nothere.csv", "--output", "o.csv"], "no such file"),
        (["--alpha", "nan", "--beta", "0", "--xc", "0.1"], "NaN"),
        (["--alpha", "1e308", "--beta", "0", "--xc", "0.1"], "alpha"),
        ([], "exactly one of"),
        (["--alpha", "1"], "missing --beta"),
        (["--rails", "1", "2"], "--rails"),
        (["--rails", "0.12", "0.12", "0.12", "--output", "o.csv"], "--output goes with"),
    ],
    ids=["input folder", "input device", "input missing", "alpha NaN", "alpha 1e308",
         "no mode", "missing beta", "two rails", "output without input"],
)  # fmt: skip
def test_solve_arguments_refused(sandbox, args, fragment):
    refused(sandbox, "solve", *args, fragments=(fragment,))


def test_solve_from_stdin_to_stdout(sandbox):
    """``-`` is standard input and output."""
    sandbox.seal()
    result = invoke("solve", "--input", "-", "--output", "-", stdin=POSES.encode())
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert lines[0].startswith("theta1_rad,") and len(lines) == 3
    assert not sandbox.changed()


def _motion_setup(content: str = RECORDING, name: str = "rec.csv"):
    def setup(sandbox) -> str:
        _write(name, content)(sandbox)
        return f"user/{name}"

    return setup


MOTION = {
    "output is the input": (lambda s: [_motion_setup()(s), "-o", "user/rec.csv"], "is the input"),
    "input .mot, no -o": (lambda s: [_motion_setup(name="rec.mot")(s)], "is the input"),
    "output is the model's manifest": (
        lambda s: [_motion_setup()(s), "-o", "build/manifest.json"], "is the input"),
    "output a symlink": (lambda s: [_motion_setup()(s), "-o", _link(s)], "symbolic link"),
    "output a device": (lambda s: [_motion_setup()(s), "-o", "/dev/null"], "device"),
    "output a FIFO": (lambda s: [_motion_setup()(s), "-o", _fifo(s)], "FIFO"),
    "time 1e300": (lambda s: [_motion_setup(RECORDING.replace("0.1,0,0", "1e300,0,0"))(s),
                              "-o", "user/o.mot"], "1e+300"),
    "time,time header": (lambda s: [_motion_setup(
        "time,time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m\n0,0,0,0,0.12,0.12,0.12\n")(s),
        "-o", "user/o.mot"], "twice"),
    "digit separator": (lambda s: [_motion_setup(RECORDING.replace("0.1,0,0", "0.1,1_0,0"))(s),
                                   "-o", "user/o.mot"], "'1_0' is not a number"),
    "NaN row": (lambda s: [_motion_setup(RECORDING.replace("0.1,0,0", "0.1,nan,0"))(s),
                           "-o", "user/o.mot"], "row"),
    "time not increasing": (lambda s: [_motion_setup(RECORDING.replace("0.1,0,0", "0,0,0"))(s),
                                       "-o", "user/o.mot"], "row"),
    "empty": (lambda s: [_motion_setup("")(s), "-o", "user/o.mot"], "empty"),
    "stdin without -o": (lambda s: ["-"], "needs -o"),
    "from unknown": (lambda s: [_motion_setup()(s), "--from", "x", "-o", "user/o.mot"], "x"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(MOTION))
def test_motion_refused(sandbox, case):
    make, fragment = MOTION[case]
    args = make(sandbox)
    refused(sandbox, "motion", *args, "--model", "build", fragments=(fragment,))


def _model_manifest(edit):
    def setup(sandbox) -> list[str]:
        path = sandbox.root / "build" / "manifest.json"
        data = json.loads(path.read_text())
        edit(data)
        path.write_text(json.dumps(data))
        return [_motion_setup()(sandbox), "--model", "build", "-o", "user/o.mot"]

    return setup


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (lambda d: d.update(arm="middle"), "middle"),
        (lambda d: d["coordinates"][5].update(range=[3.0, -3.0]), "inverted"),
        (lambda d: d["coordinates"][5].update(default=1e308), "default"),
        (lambda d: d.update(version="99.0.0"), "99.0.0"),
    ],
    ids=["arm middle", "inverted range", "default 1e308", "version 99"],
)
def test_motion_refuses_a_bad_model(sandbox, edit, fragment):
    args = _model_manifest(edit)(sandbox)
    refused(sandbox, "motion", *args, fragments=(fragment,))


def test_motion_stdin_to_stdout(sandbox):
    sandbox.seal()
    result = invoke("motion", "-", "--model", "build", "-o", "-", stdin=RECORDING.encode())
    assert result.exit_code == 0, result.stderr
    assert result.stdout.startswith("-\nversion=1\nnRows=2\n")
    assert not sandbox.changed()


def test_nan_input_gives_no_numpy_warnings(sandbox):
    """NaN rows are reported by the checks; numpy's RuntimeWarnings are not shown."""
    _write("rec.csv", RECORDING + "0.2,nan,0,0.12,0.12,0.12\n0.3,0,0,nan,0.12,0.12\n")(sandbox)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        result = invoke("motion", "user/rec.csv", "--model", "build", "-o", "user/o.mot",
                        "--skip-bad")  # fmt: skip
    assert result.exit_code == 0, result.stderr
    assert "Warning" not in result.stderr


def _render_manifest(edit):
    def setup(sandbox) -> list[str]:
        path = sandbox.root / "build" / "manifest.json"
        data = json.loads(path.read_text())
        edit(data)
        path.write_text(json.dumps(data).replace('"__nan__"', "NaN"))
        return ["build", "-o", "user/p.png"]

    return setup


def _mesh_folder(arm: str, corrupt: dict[str, bytes]):
    def setup(sandbox) -> list[str]:
        folder = sandbox.root / "user" / "meshes_out"
        (folder / "meshes").mkdir(parents=True)
        for source in (sandbox.root / "build" / "meshes").glob("*.stl"):
            (folder / "meshes" / source.name).write_bytes(source.read_bytes())
        for name, data in corrupt.items():
            (folder / "meshes" / name).write_bytes(data)
        return ["user/meshes_out", "--arm", arm, "-o", "user/p.png"]

    return setup


def _left_mesh() -> bytes:
    from meii_model.robot.meshes import generate_meshes, stl_bytes
    from meii_model.robot.model import build_model

    return stl_bytes(generate_meshes(build_model("left"))["forearm.stl"])


def _corrupt_build_mesh(sandbox) -> list[str]:
    (sandbox.root / "build" / "meshes" / "forearm.stl").write_bytes(b"\0" * 84)
    return ["build", "-o", "user/p.png"]


RENDER = {
    "output onto the build's manifest": (lambda s: ["build", "-o", "build/manifest.json"],
                                         ".png"),
    "output a symlink": (lambda s: (os.symlink(s.root / "user/thesis.tex", s.root / "user/l.png"),
                                    ["build", "-o", "user/l.png"])[-1], "symbolic link"),
    "output a device": (lambda s: ["build", "-o", "/dev/null"], ".png"),
    "output no picture": (lambda s: ["build", "-o", "user/p.gif"], ".png"),
    "subject cart_x NaN": (_render_manifest(lambda d: d["subject"].update(cart_x="__nan__")),
                           "NaN"),
    "arm middle": (_render_manifest(lambda d: d.update(arm="middle")), "middle"),
    "corrupt mesh in a build": (_corrupt_build_mesh, "differs from the mesh the build wrote"),
    "empty mesh in a mesh folder": (_mesh_folder("right", {"forearm.stl": b""}), "empty file"),
    "corrupt mesh in a mesh folder": (_mesh_folder("right", {"forearm.stl": b"\0" * 84}),
                                      "no triangles"),
    "left mesh in a right folder": (lambda s: _mesh_folder("right", {
        "forearm.stl": _left_mesh()})(s), "left arm's mesh"),
    "arm disagrees with the build": (lambda s: ["build", "--arm", "left", "-o", "user/p.png"],
                                     "right arm"),
    "size garbage": (lambda s: ["build", "--size", "big", "-o", "user/p.png"], "--size"),
    "pose garbage": (lambda s: ["build", "--pose", "elbow", "-o", "user/p.png"], "--pose"),
    "pose NaN": (lambda s: ["build", "--pose", "elbow=nan", "-o", "user/p.png"], "finite"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(RENDER))
def test_render_refused(sandbox, case):
    make, fragment = RENDER[case]
    args = make(sandbox)
    refused(sandbox, "render", *args, fragments=(fragment,))


def test_render_write_error_is_one_line(sandbox, monkeypatch):
    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    refused(sandbox, "render", "build", "-o", "user/p.png", fragments=("No space left",))


def test_meshes_keep_a_users_file(sandbox):
    out = sandbox.root / "user" / "m" / "right"
    out.mkdir(parents=True)
    (out / "forearm.stl").write_text("my CAD export\n")
    refused(sandbox, "meshes", "--out", "user/m", fragments=("forearm.stl", "--force"))


def test_meshes_out_a_file(sandbox):
    refused(sandbox, "meshes", "--out", "user/thesis.tex", fragments=("is a file",))


def test_meshes_write_error_is_one_line(sandbox, monkeypatch):
    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    line = refused(sandbox, "meshes", "--out", "user/m", fragments=("No space left",),
                   may_change={"user/m", "user/m/right"})  # fmt: skip
    assert "Traceback" not in line
    assert not [p for p in (sandbox.root / "user" / "m").rglob("*") if p.is_file()]


def test_a_usage_error_is_one_line():
    one_line_error(invoke("solve", "--alpha"))
    one_line_error(invoke("build", "--arm"))

"""Hostile build folders given to ``meii-model validate``: it reads nothing outside the
folder, writes its report over nothing it must not, and refuses nonsense in one line."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from tests.hostile.conftest import edited_manifest, refused


def _raw_manifest(content: bytes):
    def setup(sandbox) -> list[str]:
        (sandbox.root / "build" / "manifest.json").write_bytes(content)
        return ["build"]

    return setup


def _file_path(role: str, value):
    def edit(data, sandbox):
        data["files"][role]["path"] = value

    return edited_manifest(edit)


def _coordinate_range(index: int, bounds):
    def edit(data, sandbox):
        data["coordinates"][index]["range"] = bounds

    return edited_manifest(edit)


def _set(key, value):
    def edit(data, sandbox):
        data[key] = value

    return edited_manifest(edit)


def _symlinked(relative: str):
    def setup(sandbox) -> list[str]:
        path = sandbox.root / "build" / relative
        outside = sandbox.root / "user" / Path(relative).name
        os.replace(path, outside)
        os.symlink(outside, path)
        return ["build"]

    return setup


def _meshes_symlinked(sandbox) -> list[str]:
    meshes = sandbox.root / "build" / "meshes"
    os.replace(meshes, sandbox.root / "user" / "meshes")
    os.symlink(sandbox.root / "user" / "meshes", meshes)
    return ["build"]


def _xacro(insert: str):
    def setup(sandbox) -> list[str]:
        path = sandbox.root / "build" / "meii_exo.urdf.xacro"
        text = path.read_text()
        path.write_text(text.replace("</robot>", f"{insert}</robot>"))
        return ["build"]

    return setup


def _report_link(sandbox) -> list[str]:
    os.symlink(sandbox.root / "user" / "thesis.tex", sandbox.root / "build" / "validation.json")
    return ["build"]


def _json_to(target: str, make=None):
    def setup(sandbox) -> list[str]:
        if make is not None:
            make(sandbox)
        return ["build", "--json", target]

    return setup


def _fifo(sandbox):
    os.mkfifo(sandbox.root / "user" / "report.fifo")


def _link_out(sandbox):
    os.symlink(sandbox.root / "user" / "thesis.tex", sandbox.root / "user" / "report.json")


def _deep(data, sandbox):
    data["extra"] = json.loads("[" * 50 + "]" * 50)  # 50 deep is fine for json, > 64 is not


CASES = {
    "manifest path ../../x": (_file_path("srdf", "../user/thesis.tex"), "outside the build"),
    "manifest path /etc/passwd": (_file_path("srdf", "/etc/passwd"), "outside the build"),
    "manifest path ~": (_file_path("srdf", "~/.bashrc"), "outside the build"),
    "manifest path empty": (_file_path("srdf", ""), "relative file path"),
    "manifest path a number": (_file_path("srdf", 7), "relative file path"),
    "listed file a symlink out": (_symlinked("meii_exo.urdf"), "symbolic link"),
    "listed mesh a symlink out": (_symlinked("meshes/forearm.stl"), "symbolic link"),
    "meshes/ a symlinked folder": (_meshes_symlinked, "symbolic link"),
    "manifest.json a symlink": (_symlinked("manifest.json"), "symbolic link"),
    "manifest.json a folder": (
        lambda s: (os.remove(s.root / "build/manifest.json"),
                   os.mkdir(s.root / "build/manifest.json"), ["build"])[-1], "is a folder"),
    "files as a list": (_set("files", ["meii_exo.urdf"]), "expected an object"),
    "entry without path": (edited_manifest(lambda d, s: d["files"]["srdf"].pop("path")),
                           "no 'path'"),
    "entry not an object": (edited_manifest(lambda d, s: d["files"].update(srdf=3)), "expected"),
    "sha256 not hex": (edited_manifest(lambda d, s: d["files"]["srdf"].update(sha256="zz")),
                       "hexadecimal"),
    "inverted range": (_coordinate_range(5, [1.0, -1.0]), "inverted"),
    "range +1e308": (_coordinate_range(5, [0.0, 1e308]), "beyond"),
    "range -1e308": (_coordinate_range(5, [-1e308, 0.0]), "beyond"),
    "range one number": (_coordinate_range(5, [0.0]), "two finite numbers"),
    "range strings": (_coordinate_range(5, ["a", "b"]), "two finite numbers"),
    "coordinates an object": (_set("coordinates", {}), "list of q1..q18"),
    "version 99.0.0": (_set("version", "99.0.0"), "99.0.0"),
    "version garbage": (_set("version", "latest"), "expected a version"),
    "arm middle": (_set("arm", "middle"), "middle"),
    "tool another": (_set("tool", "other"), "tool"),
    "frames a list": (_set("frames", []), "frames"),
    "manifest JSON nested 100k deep": (_raw_manifest(b"[" * 100_000 + b"]" * 100_000),
                                       "nested deeper"),
    "manifest nested beyond the limit": (edited_manifest(
        lambda d, s: d.update(extra=json.loads("[" * 70 + "]" * 70))), "nested deeper"),
    "manifest NaN": (_raw_manifest(b'{"arm": NaN}'), "NaN"),
    "subject NaN": (edited_manifest(lambda d, s: d["subject"].update(cart_x=float("nan"))),
                    "NaN"),
    "manifest not JSON": (_raw_manifest(b"{"), "not valid JSON"),
    "manifest binary": (_raw_manifest(bytes(range(256))), "not valid JSON"),
    "manifest empty": (_raw_manifest(b""), "not valid JSON"),
    "manifest a list": (_raw_manifest(b"[]"), "expected a JSON object"),
    "manifest missing keys": (_raw_manifest(b'{"tool": "meii-model"}'), "missing keys"),
    "xacro include absolute": (_xacro('<xacro:include filename="/etc/hostname"/>'),
                               "xacro:include"),
    "xacro include ../": (_xacro('<xacro:include filename="../user/thesis.tex"/>'),
                          "xacro:include"),
    "xacro include substitution": (_xacro('<xacro:include filename="$(find x)/a.xacro"/>'),
                                   "xacro:include"),
    "xacro load_yaml": (_xacro('<xacro:property name="y" value="${load_yaml(\'/etc/x\')}"/>'),
                        "load_yaml"),
    "xacro dunder": (_xacro('<xacro:property name="y" value="${().__class__}"/>'), "__class__"),
    "report a symlink": (_report_link, "symbolic link"),
    "json onto the manifest": (_json_to("build/manifest.json"), "is the input"),
    "json onto the urdf": (_json_to("build/meii_exo.urdf"), "is the input"),
    "json onto a mesh": (_json_to("build/meshes/forearm.stl"), "is the input"),
    "json a symlink": (_json_to("user/report.json", _link_out), "symbolic link"),
    "json a FIFO": (_json_to("user/report.fifo", _fifo), "FIFO"),
    "json a device": (_json_to("/dev/null"), "device"),
    "json a folder": (_json_to("user"), "directory"),
    "json in a missing folder": (_json_to("nothere/v.json"), "does not exist"),
    "samples 1e20": (lambda s: ["build", "--samples", "1e20"], "--samples"),
    "samples 100000000": (lambda s: ["build", "--samples", "100000000"], "--samples"),
    "samples -1": (lambda s: ["build", "--samples", "-1"], "--samples"),
    "seed -1": (lambda s: ["build", "--seed", "-1"], "--seed"),
    "dir missing": (lambda s: ["nothere"], "nothere"),
    "dir a file": (lambda s: ["user/thesis.tex"], "thesis.tex"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_validate_refuses(sandbox, case):
    setup, fragment = CASES[case]
    args = setup(sandbox)
    refused(sandbox, "validate", *args, "--no-progress", fragments=(fragment,))


def test_a_xacro_bomb_is_stopped_by_the_memory_limit(small_build, tmp_path):
    """${'x' * 10**10} would take 10 GB: the subset check refuses ``**`` first; behind it,
    the child's address space limit stops the expansion, and the error says so."""
    from meii_model.engines import xacro_engine, xacro_sandbox
    from meii_model.errors import InputError

    path = tmp_path / "bomb.urdf.xacro"
    text = (small_build / "meii_exo.urdf.xacro").read_text()
    path.write_text(text.replace(
        "</robot>", '<xacro:property name="b" value="${\'x\' * (10**10)}"/><link name="${b}"/>'
        "</robot>"))  # fmt: skip
    template = xacro_engine.read_template(path)
    with pytest.raises(InputError, match=r"line \d+: not allowed .*: the operator Pow"):
        xacro_sandbox.expand_untrusted(template, {}, tmp_path)
    with pytest.raises(InputError, match=r"needs more than \d+ MB of memory"):
        xacro_sandbox.expand_limited(template, {})


@pytest.mark.slow
def test_a_xacro_busy_loop_is_stopped_by_the_cpu_limit(small_build, tmp_path, monkeypatch):
    from meii_model.engines import xacro_engine, xacro_sandbox
    from meii_model.errors import InputError

    monkeypatch.setattr(xacro_sandbox, "CPU_SECONDS", 1)
    path = tmp_path / "busy.urdf.xacro"
    text = (small_build / "meii_exo.urdf.xacro").read_text()
    path.write_text(text.replace(
        "</robot>", '<xacro:property name="b" value="${len(str(9**(9**9)))}"/><link name="${b}"/>'
        "</robot>"))  # fmt: skip
    template = xacro_engine.read_template(path)
    with pytest.raises(InputError, match=r"the call 'len"):
        xacro_sandbox.expand_untrusted(template, {}, tmp_path)
    with pytest.raises(InputError, match=r"more than 1 s of CPU time"):
        xacro_sandbox.expand_limited(template, {})


def test_the_confined_expansion_equals_the_plain_one(small_build):
    from meii_model.engines import xacro_engine, xacro_sandbox
    from meii_model.writers.manifest import read_manifest

    template = xacro_engine.read_template(small_build / "meii_exo.urdf.xacro")
    args = read_manifest(small_build)["xacro_args"]
    assert xacro_sandbox.expand_untrusted(template, args, small_build) == xacro_engine.expand(
        template, args)  # fmt: skip


def test_urdfdom_messages_do_not_reach_stderr(tmp_path, capfd):
    """Pinocchio's C++ URDF parser prints on file descriptor 2: caught, not shown."""
    pinocchio_engine = pytest.importorskip("meii_model.engines.pinocchio_engine")
    pytest.importorskip("pinocchio")
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="r"><joint name="j" type="bogus" type="x"/></robot>')
    capfd.readouterr()
    with pytest.raises(Exception):  # noqa: B017 - whatever pinocchio raises; stderr is the point
        pinocchio_engine.load(bad)
    assert capfd.readouterr().err == ""

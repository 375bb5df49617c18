"""Hostile input to ``meii-model build``: folders it must not replace, subject files it must
not hang on or crash on, meshes it must not accept."""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

import pytest

from tests.hostile.conftest import one_line_error, refused

FMT = ("--formats", "srdf")


def _fake_manifest(folder: Path, **fields) -> None:
    folder.mkdir(exist_ok=True)
    (folder / "manifest.json").write_text(json.dumps(fields))


def _with_user_file(sandbox, where: str) -> list[str]:
    path = sandbox.root / "build" / where
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("the user's own work\n")
    return ["--out", "build", "--force", *FMT]


def _symlink_inside(sandbox) -> list[str]:
    os.symlink(sandbox.root / "user" / "thesis.tex", sandbox.root / "build" / "link.tex")
    return ["--out", "build", "--force", *FMT]


def _empty_manifest(sandbox) -> list[str]:
    home = sandbox.root / "h"
    home.mkdir()
    (home / "doc1.txt").write_text("p\n")
    (home / "manifest.json").write_text("")
    return ["--out", "h", "--force", *FMT]


def _other_tool(sandbox) -> list[str]:
    _fake_manifest(sandbox.root / "o", tool="something-else", files={})
    (sandbox.root / "o" / "keep.txt").write_text("x")
    return ["--out", "o", "--force", *FMT]


def _files_as_list(sandbox) -> list[str]:
    _fake_manifest(sandbox.root / "o", tool="meii-model", files=["keep.txt"])
    (sandbox.root / "o" / "keep.txt").write_text("x")
    return ["--out", "o", "--force", *FMT]


def _manifest_folder(sandbox) -> list[str]:
    (sandbox.root / "o" / "manifest.json").mkdir(parents=True)
    (sandbox.root / "o" / "keep.txt").write_text("x")
    return ["--out", "o", "--force", *FMT]


def _listed_outside(sandbox) -> list[str]:
    _fake_manifest(sandbox.root / "o", tool="meii-model",
                   files={"x": {"path": "keep.txt", "sha256": "0" * 64}})  # fmt: skip
    (sandbox.root / "o" / "keep.txt").write_text("x")
    (sandbox.root / "o" / "more.txt").write_text("y")
    return ["--out", "o", "--force", *FMT]


def _out_is_file(sandbox) -> list[str]:
    return ["--out", "user/thesis.tex", "--force", *FMT]


def _out_is_symlink(sandbox) -> list[str]:
    os.symlink(sandbox.root / "build", sandbox.root / "link")
    return ["--out", "link", "--force", *FMT]


def _parent_is_file(sandbox) -> list[str]:
    return ["--out", "user/thesis.tex/right", *FMT]


def _exists_no_force(sandbox) -> list[str]:
    return ["--out", "build", *FMT]


def _config(content: bytes):
    def setup(sandbox) -> list[str]:
        (sandbox.root / "subject.toml").write_bytes(content)
        return ["--config", "subject.toml", "--out", "new", *FMT]

    return setup


def _config_fifo(sandbox) -> list[str]:
    os.mkfifo(sandbox.root / "fifo.toml")
    return ["--config", "fifo.toml", "--out", "new", *FMT]


def _config_path(path: str):
    return lambda sandbox: ["--config", path, "--out", "new", *FMT]


def _mesh_dir(garbage: dict[str, bytes]):
    def setup(sandbox) -> list[str]:
        mine = sandbox.root / "mine"
        mine.mkdir()
        for source in (sandbox.root / "build" / "meshes").glob("*.stl"):
            (mine / source.name).write_bytes(source.read_bytes())
        for name, data in garbage.items():
            (mine / name).write_bytes(data)
        return ["--mesh-dir", "mine", "--out", "new", "--formats", "urdf"]

    return setup


def _args(*args):
    return lambda sandbox: list(args)


CASES = {
    "force over a folder with an empty manifest.json": (_empty_manifest, "not a meii-model build"),
    "force over a build holding a user's file": (
        lambda s: _with_user_file(s, "doc1.txt"), "does not list (doc1.txt)"),
    "force over a build with a user's file in meshes/": (
        lambda s: _with_user_file(s, "meshes/notes.txt"), "meshes/notes.txt"),
    "force over a build with a user's subfolder": (
        lambda s: _with_user_file(s, "extra/a.txt"), "extra/"),
    "force over a build holding a symbolic link": (_symlink_inside, "link.tex"),
    "force over another tool's manifest": (_other_tool, "not a meii-model build"),
    "force over a manifest whose files is a list": (_files_as_list, "not a meii-model build"),
    "force over a manifest.json that is a folder": (_manifest_folder, "not a meii-model build"),
    "force over a folder with unlisted files": (_listed_outside, "more.txt"),
    "out is a file": (_out_is_file, "not a folder"),
    "out is a symbolic link": (_out_is_symlink, "not a folder"),
    "out's parent is a file": (_parent_is_file, "thesis.tex"),
    "out exists, no force": (_exists_no_force, "pass --force"),
    "config binary": (_config(bytes(range(256)) * 4), "not a UTF-8 text file"),
    "config UTF-16": (_config("[passive]\ncart_x_m = 0.1\n".encode("utf-16")), "UTF-16"),
    "config latin-1": (_config("[passive]\n# caf\xe9\n".encode("latin-1")), "not a UTF-8"),
    "config nested 100k deep": (_config(b"a = " + b"[" * 100_000 + b"]" * 100_000), "nested"),
    "config 2 MB": (_config(b"# " + b"x" * (2 << 20) + b"\n"), "larger than"),
    "config not TOML": (_config(b"[passive\n"), "not valid TOML"),
    "config unknown key": (_config(b"[passive]\nknee_deg = 1\n"), "unknown key passive.knee_deg"),
    "config NaN": (_config(b"[passive]\ncart_x_m = nan\n"), "must be finite"),
    "config out of range": (_config(b"[passive]\ncart_x_m = 1e308\n"), "outside the allowed"),
    "config a string": (_config(b'[passive]\ncart_x_m = "1"\n'), "expected a number"),
    "config a FIFO": (_config_fifo, "is a FIFO"),
    "config /dev/zero": (_config_path("/dev/zero"), "is a device"),
    "config a folder": (_config_path("user"), "directory"),
    "config missing": (_config_path("nothere.toml"), "no such file"),
    "mesh-dir garbage collision mesh": (
        _mesh_dir({"forearm_collision.stl": b"garbage" * 20}), "forearm_collision.stl"),
    "mesh-dir empty visual mesh": (_mesh_dir({"forearm.stl": b""}), "empty file"),
    "mesh-dir truncated mesh": (_mesh_dir({"forearm.stl": b"\0" * 84 + b"\1" * 10}), "forearm"),
    "mesh-dir missing": (_args("--mesh-dir", "nothere", "--out", "new"), "nothere"),
    "arm middle": (_args("--arm", "middle", "--out", "new"), "middle"),
    "formats unknown": (_args("--formats", "stl", "--out", "new"), "stl"),
    "mesh-uri unknown": (_args("--mesh-uri", "http", "--out", "new"), "http"),
    "samples 1e20": (_args("--validate", "--samples", "1e20", "--out", "new"), "--samples"),
    "samples 0": (_args("--validate", "--samples", "0", "--out", "new"), "--samples"),
    "samples 100000000": (_args("--validate", "--samples", "100000000", "--out", "new"),
                          "--samples"),
    "unknown option": (_args("--bogus"), "--bogus"),
    "package-name without package URIs": (_args("--package-name", "x", "--out", "new"),
                                          "--package-name"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_build_refuses(sandbox, case):
    setup, fragment = CASES[case]
    args = setup(sandbox)
    refused(sandbox, "build", *args, fragments=(fragment,))
    assert not (sandbox.root / "new").exists()
    assert not [p for p in sandbox.root.iterdir() if ".meii-" in p.name]


def test_a_build_held_by_another_process_is_refused_at_once(sandbox):
    """The lock another build holds (flock on .<name>.meii-lock) refuses the second."""
    lock = sandbox.root / ".build.meii-lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        sandbox.seal()
        refused(sandbox, "build", "--out", "build", "--force", *FMT,
                fragments=("another meii-model build",))  # fmt: skip
    finally:
        os.close(fd)


def test_an_oserror_while_writing_is_one_line(sandbox, monkeypatch):
    """A full disk during a build is one line, and leaves nothing behind."""

    def full(self, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_bytes", full)
    refused(sandbox, "build", "--out", "new", *FMT, fragments=("No space left",))
    assert sorted(p.name for p in sandbox.root.iterdir()) == ["build", "user"]


def test_force_replaces_a_build_with_its_validation_report(sandbox):
    """What this tool wrote (the files the manifest lists, validation.json) is replaceable."""
    (sandbox.root / "build" / "validation.json").write_text("{}")
    from tests.hostile.conftest import invoke

    result = invoke("build", "--out", "build", "--force", *FMT)
    assert result.exit_code == 0, result.stderr
    assert sorted(p.name for p in (sandbox.root / "build").iterdir()) == [
        "manifest.json", "meii_exo.srdf"]  # fmt: skip
    assert sorted(p.name for p in sandbox.root.iterdir()) == ["build", "user"]


def test_usage_errors_are_one_line(sandbox):
    from tests.hostile.conftest import invoke

    for args in (["build", "--bogus"], ["validate"], ["nosuch"], ["render", "build", "-o"],
                 ["solve", "--rails", "1", "2"], ["motion", "--from", "x"]):  # fmt: skip
        one_line_error(invoke(*args))

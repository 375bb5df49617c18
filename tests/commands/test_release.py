"""meii_model.commands.release: reproducible tarball and SHA256SUMS."""

from __future__ import annotations

import gzip
import hashlib
import io
import os
import shutil
import tarfile
import time
from pathlib import Path

import pytest

from meii_model import __version__
from meii_model.commands.release import main, make_artifacts
from meii_model.errors import InputError

VERSION = "1.2.3"
TOP = f"meii-model-models-{VERSION}"


def _make_build(root: Path, arm: str) -> Path:
    build = root / "build" / arm
    (build / "meshes" / "visual").mkdir(parents=True)
    (build / f"meii_{arm}.urdf").write_text(f"<robot name='meii_{arm}'/>\n")
    (build / "meii.srdf").write_text("<robot/>\n")
    (build / "a-b.txt").write_text("dash sorts before slash\n")
    (build / "meshes" / "visual" / "base.stl").write_bytes(bytes(range(256)) * 4)
    (build / "meshes" / "b.stl").write_bytes(b"solid b\n")
    return build


@pytest.fixture
def builds(tmp_path, monkeypatch) -> list[Path]:
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    return [_make_build(tmp_path, "right"), _make_build(tmp_path, "left")]


def _members(path: Path) -> list[tarfile.TarInfo]:
    with tarfile.open(path, "r:gz") as tar:
        return tar.getmembers()


def _read(path: Path, name: str) -> bytes:
    with tarfile.open(path, "r:gz") as tar:
        return tar.extractfile(name).read()


def test_reproducible_bytes(builds, tmp_path):
    first = make_artifacts(builds, tmp_path / "d1", VERSION).read_bytes()
    # Touch every file: times and modes on disk must not leak into the archive.
    for build in builds:
        for path in build.rglob("*"):
            os.utime(path, (time.time() + 1000, time.time() + 1000))
            if path.is_file():
                path.chmod(0o600)
    second_path = make_artifacts(builds, tmp_path / "d2", VERSION)
    assert second_path.name == f"{TOP}.tar.gz"
    assert second_path.read_bytes() == first
    assert (tmp_path / "d1" / "SHA256SUMS").read_bytes() == (
        tmp_path / "d2" / "SHA256SUMS"
    ).read_bytes()


def test_listing_sorted_and_normalised(builds, tmp_path):
    path = make_artifacts(builds, tmp_path / "dist", VERSION)
    members = _members(path)
    names = [m.name for m in members]
    assert names == sorted(names)
    assert names[0] == TOP
    assert all(n == TOP or n.startswith(TOP + "/") for n in names)
    assert f"{TOP}/right/meshes/visual/base.stl" in names
    assert f"{TOP}/left/meii_left.urdf" in names
    assert f"{TOP}/SHA256SUMS" in names
    assert {n.split("/")[1] for n in names if n.count("/") >= 1} == {"left", "right", "SHA256SUMS"}
    for m in members:
        assert (m.mtime, m.uid, m.gid, m.uname, m.gname) == (0, 0, 0, "", "")
        if m.isdir():
            assert m.mode == 0o755
        else:
            assert m.isfile() and m.mode == 0o644


def test_gzip_header_has_no_time_or_name(builds, tmp_path):
    data = make_artifacts(builds, tmp_path / "dist", VERSION).read_bytes()
    assert data[:2] == b"\x1f\x8b"
    flags = data[3]
    assert flags & 0x08 == 0  # FNAME
    assert data[4:8] == b"\x00\x00\x00\x00"  # MTIME
    with tarfile.open(fileobj=io.BytesIO(gzip.decompress(data))) as tar:  # a valid tar inside
        assert tar.getnames()


def test_checksums(builds, tmp_path):
    out = tmp_path / "dist"
    path = make_artifacts(builds, out, VERSION)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert (out / "SHA256SUMS").read_text() == f"{digest}  {path.name}\n"

    sums = _read(path, f"{TOP}/SHA256SUMS").decode().splitlines()
    files = sorted(m.name for m in _members(path) if m.isfile() and m.name != f"{TOP}/SHA256SUMS")
    assert [line.split("  ", 1)[1] for line in sums] == [f[len(TOP) + 1 :] for f in files]
    for line in sums:
        hexdigest, name = line.split("  ", 1)
        assert hashlib.sha256(_read(path, f"{TOP}/{name}")).hexdigest() == hexdigest
    source = builds[0] / "meshes" / "visual" / "base.stl"
    assert _read(path, f"{TOP}/right/meshes/visual/base.stl") == source.read_bytes()


def test_source_date_epoch(builds, tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    path = make_artifacts(builds, tmp_path / "dist", VERSION)
    assert {m.mtime for m in _members(path)} == {1700000000}
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    with pytest.raises(InputError, match="SOURCE_DATE_EPOCH"):
        make_artifacts(builds, tmp_path / "dist", VERSION)


def test_content_changes_change_bytes(builds, tmp_path):
    first = make_artifacts(builds, tmp_path / "d1", VERSION).read_bytes()
    (builds[0] / "meii.srdf").write_text("<robot name='changed'/>\n")
    assert make_artifacts(builds, tmp_path / "d2", VERSION).read_bytes() != first


def test_missing_build_dir(tmp_path):
    with pytest.raises(InputError) as info:
        make_artifacts([tmp_path / "build" / "right"], tmp_path / "dist", VERSION)
    assert "\n" not in str(info.value)
    assert "build/right" in str(info.value)
    assert not (tmp_path / "dist").exists()


@pytest.mark.parametrize(
    ("setup", "match"),
    [
        (lambda b: [], "none given"),
        (lambda b: [b[0], b[0]], "names must differ"),
    ],
)
def test_bad_build_lists(builds, tmp_path, setup, match):
    with pytest.raises(InputError, match=match):
        make_artifacts(setup(builds), tmp_path / "dist", VERSION)


def test_empty_build_dir_and_bad_version(builds, tmp_path):
    empty = tmp_path / "empty" / "right"
    empty.mkdir(parents=True)
    with pytest.raises(InputError, match="no files"):
        make_artifacts([empty], tmp_path / "dist", VERSION)
    with pytest.raises(InputError, match="version"):
        make_artifacts(builds, tmp_path / "dist", "1.0/../x")


def test_cli(builds, tmp_path):
    out = tmp_path / "dist"
    args = ["--version-from-package", "--out", str(out), *map(str, builds)]
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 0
    assert (out / f"meii-model-models-{__version__}.tar.gz").is_file()
    assert (out / "SHA256SUMS").is_file()


def test_cli_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version-from-package", "--out", str(tmp_path / "dist"), str(tmp_path / "nope")])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("meii-model: error: build dir") and err.count("\n") == 1
    with pytest.raises(SystemExit) as info:
        main(["--out", str(tmp_path / "dist"), str(tmp_path)])
    assert info.value.code == 2
    assert "exactly one of" in capsys.readouterr().err


def test_real_builds_give_the_same_archive_twice(tmp_path, monkeypatch, default_builds):
    """What `make artifacts` packs: both arms built and validated, once in this session's
    shared builds (copied) and once from scratch in another folder, give the same tarball
    bytes."""
    from meii_model.commands.build import build
    from meii_model.validate import validate_build

    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    archives = []
    for run in ("shared", "fresh"):
        dirs = []
        for arm in ("right", "left"):
            out = tmp_path / run / "build" / arm
            if run == "shared":
                shutil.copytree(default_builds[arm].out_dir, out)
            else:
                build(arm, out=out)
            assert validate_build(out, samples=5, seed=0).passed
            dirs.append(out)
        archives.append(make_artifacts(dirs, tmp_path / run / "dist", __version__).read_bytes())
    assert archives[0] == archives[1]
    with tarfile.open(fileobj=io.BytesIO(archives[0]), mode="r:gz") as tar:
        names = tar.getnames()
    top = f"meii-model-models-{__version__}"
    for arm in ("right", "left"):
        for name in ("manifest.json", "validation.json", "meii_exo.urdf", "meii_exo.osim"):
            assert f"{top}/{arm}/{name}" in names

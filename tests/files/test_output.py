"""atomic_write: complete files or none, one-line errors."""

from __future__ import annotations

import pytest

from meii_model.errors import InputError
from meii_model.files.output import atomic_write


def test_writes_bytes_and_chunks(tmp_path):
    assert atomic_write(tmp_path / "a.txt", b"abc").read_bytes() == b"abc"
    assert atomic_write(tmp_path / "b.txt", iter([b"a", b"bc"])).read_bytes() == b"abc"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


def test_a_failure_midway_leaves_nothing(tmp_path):
    def chunks():
        yield b"partial"
        raise RuntimeError("boom")

    (tmp_path / "out.txt").write_bytes(b"old")
    with pytest.raises(RuntimeError, match="boom"):
        atomic_write(tmp_path / "out.txt", chunks())
    assert (tmp_path / "out.txt").read_bytes() == b"old"  # the previous file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_unwritable_places_are_one_line_errors(tmp_path):
    with pytest.raises(InputError, match=r"-o .*nodir.*does not exist"):
        atomic_write(tmp_path / "nodir" / "x", b"", option="-o")
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="does not exist"):
        atomic_write(tmp_path / "file" / "x", b"")


# --------------------------------------------------------------------------------------
# The target: never through a link, onto a device, over an input; stale temporaries.

DEAD_PID = 2**22 + 1  # above Linux's largest pid_max: no such process


def test_a_symlink_target_is_refused_and_its_file_kept(tmp_path):
    import os

    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    os.symlink(victim, tmp_path / "out.txt")
    with pytest.raises(InputError, match="symbolic link"):
        atomic_write(tmp_path / "out.txt", b"new")
    assert victim.read_text() == "keep" and (tmp_path / "out.txt").is_symlink()


def test_a_device_or_fifo_target_is_refused(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(InputError, match="FIFO"):
        atomic_write(tmp_path / "fifo", b"x")
    with pytest.raises(InputError, match="device"):
        atomic_write("/dev/null", b"x")


def test_an_input_is_refused_by_path_and_by_inode(tmp_path):
    import os

    source = tmp_path / "in.csv"
    source.write_text("data")
    os.link(source, tmp_path / "alias.csv")
    for target in (source, tmp_path / "alias.csv", tmp_path / "." / "in.csv"):
        with pytest.raises(InputError, match="is the input"):
            atomic_write(target, b"x", inputs=[source])
    assert source.read_text() == "data"


def test_dash_is_standard_output(capfdbinary):
    atomic_write("-", [b"a", b"b"])
    assert capfdbinary.readouterr().out == b"ab"


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    import os

    stale = tmp_path / f".out.mot.meii-tmp-{DEAD_PID}-abc"
    stale.write_bytes(b"x" * 1000)
    live = tmp_path / f".out.mot.meii-tmp-{os.getpid()}-def"
    live.write_bytes(b"being written")
    other = tmp_path / ".out.mot.backup"
    other.write_bytes(b"the user's")
    atomic_write(tmp_path / "out.mot", b"new")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["out.mot", live.name, other.name])


def test_the_temporary_file_has_a_recognisable_name(tmp_path, monkeypatch):
    import os

    seen = []
    real = os.replace

    def replace(src, dst, **at):
        seen.append(os.path.basename(src))
        return real(src, dst, **at)

    monkeypatch.setattr(os, "replace", replace)
    atomic_write(tmp_path / "a.txt", b"x")
    assert seen and seen[0].startswith(f".a.txt.meii-tmp-{os.getpid()}-")

"""atomic_write: complete files or none, one-line errors."""

from __future__ import annotations

import pytest

from meii_model.errors import InputError
from meii_model.files import atomic_write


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

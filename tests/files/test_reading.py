"""Reading inputs from someone else: regular files only, within their limit, never through a
link out of their folder; TOML bounded in depth before it is parsed."""

from __future__ import annotations

import os
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.errors import InputError
from meii_model.files import reading


def _depth(value) -> int:
    """The nesting of a parsed TOML value: tables and arrays count one each."""
    if isinstance(value, dict):
        return 1 + max((_depth(v) for v in value.values()), default=0)
    if isinstance(value, list):
        return 1 + max((_depth(v) for v in value), default=0)
    return 0


NAMES = st.sampled_from(["a", "b", "c", "x_1", '"q.r"', "'s t'", "7"])
SCALARS = st.sampled_from(["1", "0.5", "-2e3", '"a.b.c"', "'x.y'", "true", '"""m.\nn"""'])


def _values(depth: int):
    if depth == 0:
        return SCALARS
    inner = _values(depth - 1)
    array = st.lists(inner, min_size=1, max_size=2).map(lambda v: "[" + ", ".join(v) + "]")
    table = st.lists(st.tuples(st.lists(NAMES, min_size=1, max_size=3), inner),
                     min_size=1, max_size=2).map(
        lambda kv: "{" + ", ".join(f"{'.'.join(k)} = {v}" for k, v in kv) + "}")  # fmt: skip
    return st.one_of(SCALARS, array, table)


@st.composite
def toml_texts(draw) -> str:
    """A TOML text of a table header, dotted keys, nested arrays and inline tables, and
    comments holding brackets and dots."""
    header = draw(st.lists(NAMES, min_size=0, max_size=3))
    lines = [f"[{'.'.join(header)}]  # [x.y]"] if header else ["# a.b.c = [[["]
    for k, key in enumerate(draw(st.lists(st.lists(NAMES, min_size=1, max_size=4),
                                          min_size=1, max_size=3))):  # fmt: skip
        lines.append(f"{'.'.join(key)}_{k} = {draw(_values(draw(st.integers(0, 3))))}")
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None)
@given(toml_texts())
def test_toml_depth_never_counts_less_than_the_real_nesting(text):
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:  # a key defined twice by the drawing: not a TOML file
        return
    assert reading.toml_depth(text) >= _depth(data), text


def test_toml_depth_of_the_subject_and_coupling_files(tmp_path):
    from tests.conftest import REPO

    text = (REPO / "examples" / "subject.toml").read_text()
    assert reading.toml_depth(text) <= 3
    assert reading.loads_toml(text, "x") == tomllib.loads(text)


def test_a_regular_file_within_its_limit_is_read_and_one_over_is_not(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"x" * 1000)
    assert reading.read_regular(path, "f", limit=1000) == b"x" * 1000
    with pytest.raises(InputError, match="1001 bytes, larger than any file"):
        os.truncate(path, 1001)
        reading.read_regular(path, "f", limit=1000)


@pytest.mark.parametrize("kind", ["fifo", "folder", "device", "missing"])
def test_what_is_not_a_regular_file_is_refused_by_name(tmp_path, kind):
    path = {"fifo": tmp_path / "p", "folder": tmp_path, "device": "/dev/zero",
            "missing": tmp_path / "none"}[kind]  # fmt: skip
    if kind == "fifo":
        os.mkfifo(path)  # no writer: a blocking open would wait forever
    reason = {"fifo": "is a FIFO", "folder": "is a folder", "device": "is a device",
              "missing": "no such file"}[kind]  # fmt: skip
    with pytest.raises(InputError, match=reason):
        reading.read_regular(path, "x")


@pytest.mark.parametrize("link", ["sub", "sub/f.txt", "f.txt"])
def test_open_inside_follows_no_link_below_the_folder(tmp_path, link):
    outside = tmp_path / "outside"
    (outside / "sub").mkdir(parents=True)
    (outside / "sub" / "f.txt").write_text("outside")
    (outside / "f.txt").write_text("outside")
    folder = tmp_path / "folder"
    (folder / "sub").mkdir(parents=True)
    (folder / "sub" / "f.txt").write_text("inside")
    (folder / "f.txt").write_text("inside")
    assert reading.read_inside(folder, "sub/f.txt", "x") == b"inside"
    target = folder / link
    if target.is_dir():
        for child in target.iterdir():
            child.unlink()
        target.rmdir()
    else:
        target.unlink()
    os.symlink(outside / link, target)
    relative = link if link != "sub" else "sub/f.txt"
    with pytest.raises(InputError, match="symbolic link"):
        reading.read_inside(folder, relative, "x")


@pytest.mark.parametrize("relative", ["../f", "/etc/hostname", "a/../../f", ""])
def test_open_inside_takes_only_relative_paths_inside(tmp_path, relative):
    with pytest.raises(InputError, match="not a relative path inside"):
        reading.read_inside(tmp_path, relative, "x")

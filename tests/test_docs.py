"""The README's and docs' examples run as written, and their outputs stay under build/.

A fenced block whose info string is ``sh runnable`` or ``python runnable`` is run here:

- the shell blocks by bash (``set -eu``), one block at a time, with ``meii-model`` on the PATH,
  in a folder laid out as a checkout after ``make build`` (``examples/``, ``build/right``,
  ``build/left``); afterwards nothing may have appeared outside ``build/``;
- the Python blocks in that folder too, the blocks of one page in one namespace, in order (a
  page is read as one session: a later block may use what an earlier one defined).

Only quick examples carry the marker; the others (a build with validation, OpenSim, ROS 2)
are run by the tests named beside them. Every ``meii-model`` line of the README's usage
writes its outputs under ``build/`` (or outside the checkout), marked or not.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

PAGES = (REPO / "README.md", *sorted((REPO / "docs").glob("*.md")))
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```$", re.M | re.S)
MARKER = "runnable"


def blocks(page: Path, language: str) -> list[str]:
    """The runnable blocks of ``language`` in ``page``, in order."""
    return [body for lang, info, body in FENCE.findall(page.read_text(encoding="utf-8"))
            if lang == language and MARKER in info.split()]  # fmt: skip


def _pages_with(language: str) -> list[Path]:
    return [page for page in PAGES if blocks(page, language)]


@pytest.fixture(scope="module")
def checkout(default_builds, tmp_path_factory) -> Path:
    """A folder as a checkout is after ``make build``: the example inputs and both arms'
    default builds under build/ (copies: the examples may write into them)."""
    root = tmp_path_factory.mktemp("checkout")
    shutil.copytree(REPO / "examples", root / "examples", symlinks=False)
    for arm, result in default_builds.items():
        shutil.copytree(result.out_dir, root / "build" / arm)
    return root


def _outside_build(root: Path) -> set[str]:
    return {p.name for p in root.iterdir()} - {"build", "examples"}


def test_the_runnable_markers_are_where_the_docs_say():
    """The marker is in use on both kinds of block (the runner has work), and no block
    carries it with another language."""
    assert _pages_with("sh") and _pages_with("python")
    for page in PAGES:
        for lang, info, _ in FENCE.findall(page.read_text(encoding="utf-8")):
            if MARKER in info.split():
                assert lang in ("sh", "python"), (page.name, lang)


@pytest.mark.parametrize("page", _pages_with("sh"), ids=lambda p: p.name)
def test_the_shell_examples_run_as_written(page, checkout):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "MPLBACKEND": "Agg"}  # fmt: skip
    for body in blocks(page, "sh"):
        proc = subprocess.run(["bash", "-c", "set -eu\n" + body], cwd=checkout, env=env,
                              capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
        assert proc.returncode == 0, f"{page.name}:\n{body}\n{proc.stdout}\n{proc.stderr}"
        assert _outside_build(checkout) == set(), body


@pytest.mark.parametrize("page", _pages_with("python"), ids=lambda p: p.name)
def test_the_python_examples_run_as_written(page, checkout, monkeypatch):
    monkeypatch.chdir(checkout)
    scope: dict = {"__name__": "__doc_example__"}
    for i, body in enumerate(blocks(page, "python")):
        exec(compile(body, f"{page.name}[{i}]", "exec"), scope)  # noqa: S102 - the docs' own
    assert _outside_build(checkout) == set()


#: Options and redirections that name a file or folder a command writes.
_OUTPUTS = {"-o", "--output", "--out", "--json", "--states", ">"}


def _usage_commands(text: str):
    """The ``meii-model`` commands of the ``sh`` blocks of ``text`` (continuations joined)."""
    for lang, _, body in FENCE.findall(text):
        if lang != "sh":
            continue
        for line in body.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            if words[:1] == ["meii-model"]:
                yield words


def test_the_readme_usage_writes_under_build():
    """A user who runs the README's commands in a checkout finds their outputs in build/
    (ignored by git), never beside the sources: solved.csv, pose.png, trial.mot, ..."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    usage = readme.split("\n## Usage\n", 1)[1].split("\n## Python API", 1)[0]
    commands = list(_usage_commands(usage))
    assert len(commands) > 10
    written = []
    for words in commands:
        for option, value in zip(words, words[1:], strict=False):
            if option in _OUTPUTS and value != "-":
                written.append(value)
                assert value.startswith(("build/", "/")), (words, value)
    assert {"build/solved.csv", "build/pose.png", "build/trial.mot", "build/forces.sto",
            "build/coupled"} <= set(written)  # fmt: skip
    assert "build/" in (REPO / ".gitignore").read_text().splitlines()


def _test_names() -> set[str]:
    names = set()
    for path in (REPO / "tests").rglob("*.py"):
        names |= set(re.findall(r"^\s*def (test_\w+)", path.read_text(encoding="utf-8"), re.M))
    return names


def test_every_test_the_docs_cite_exists():
    """"Held by `test_...`" names a test of the suite (a name cut short ends in ``...``)."""
    names = _test_names()
    cited = 0
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for name, cut in re.findall(r"`(?:[\w/]+\.py::)?(test_\w+)(\.\.\.)?`", text):
            cited += 1
            found = any(n.startswith(name) for n in names) if cut else name in names
            assert found, f"{page.name}: {name}{cut}"
    assert cited > 100


#: Shorthand a reader is never told the meaning of, and words about how the project is run
#: rather than about it.
_UNEXPLAINED = (
    re.compile(r"(?<![\w`])[PEWB]\s+`test_"),   # a letter tagging a test: P `test_...`
    re.compile(r"\(B[,;)]"),                    # (B), (B, ...): a benchmark, unnamed
    re.compile(r"\bthe (lead|brief)\b|\bissue \d+"),
)


def test_the_docs_speak_to_their_readers_in_words():
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for pattern in _UNEXPLAINED:
            found = pattern.search(text)
            assert found is None, f"{page.name}: {text[found.start() - 40:found.end() + 40]!r}"

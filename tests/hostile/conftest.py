"""The hostile-input suite's tools: one small build shared by every case, a sandbox folder
checksummed before and after each case, and the one-line error every case must end in.

Each case runs the command in-process (click's CliRunner) inside a sandbox: a copy of the
build (``build/``), a user's files (``user/``) and the case's own inputs. After the command,
every file of the sandbox must be byte-for-byte what it was (symbolic links: the same
target), except the outputs the case says may change, and the canary ``pwned`` (the file
every injected payload would create, :data:`CANARY`) must not exist: no case ran code.
Every case runs under a deadline (:func:`deadline`): a command that hangs (on a FIFO, an
endless device, a quadratic parse) fails its case instead of stalling the suite.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
import stat
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from click.testing import CliRunner

from meii_model_cli.main import cli

#: A pid that cannot be running (above Linux's largest pid_max, 2**22).
DEAD_PID = 2**22 + 1
#: The file, in the sandbox, that every code-running payload of the cases would create.
CANARY = "pwned"
#: Seconds a hostile case may take before it counts as a hang.
DEADLINE = 60


class Hang(Exception):
    """A case ran past :data:`DEADLINE`."""


@contextlib.contextmanager
def deadline(seconds: int = DEADLINE):
    """Fail (raise :class:`Hang`) instead of waiting when the body runs past ``seconds``."""
    def expired(signum, frame):
        raise Hang(f"still running after {seconds} s: a hang")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def snapshot(root: Path) -> dict[str, tuple]:
    """relative path -> what it is: (kind, sha256 | link target | mode)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in [*dirnames, *filenames]:
            path = Path(dirpath) / name
            info = os.lstat(path)
            rel = path.relative_to(root).as_posix()
            if stat.S_ISLNK(info.st_mode):
                out[rel] = ("link", os.readlink(path))
            elif stat.S_ISREG(info.st_mode):
                out[rel] = ("file", hashlib.sha256(path.read_bytes()).hexdigest())
            elif stat.S_ISDIR(info.st_mode):
                out[rel] = ("dir",)
            else:
                out[rel] = ("special", stat.S_IFMT(info.st_mode))
    return out


@dataclass
class Sandbox:
    root: Path
    before: dict = field(default_factory=dict)

    def seal(self) -> None:
        self.before = snapshot(self.root)

    def changed(self) -> set[str]:
        after = snapshot(self.root)
        keys = set(self.before) | set(after)
        return {k for k in keys if self.before.get(k) != after.get(k)}


    @property
    def canary(self) -> Path:
        return self.root / CANARY


@pytest.fixture(scope="session")
def small_build(tmp_path_factory) -> Path:
    """One right-arm build (URDF, xacro, SRDF, .osim, MJCF, meshes, manifest) for every
    hostile case, made once per session."""
    from meii_model.commands.build import build

    out = tmp_path_factory.mktemp("hostile") / "right"
    build("right", out=out, formats="urdf,xacro,srdf,osim,mjcf")
    return out


@pytest.fixture
def sandbox(tmp_path, small_build, monkeypatch) -> Sandbox:
    """tmp/{build, user} with the working directory there; seal() it after setting up."""
    root = tmp_path / "sandbox"
    root.mkdir()
    shutil.copytree(small_build, root / "build", symlinks=True)
    user = root / "user"
    user.mkdir()
    (user / "thesis.tex").write_text("precious\n")
    (user / "data.csv").write_text("alpha_deg,beta_deg,xc_m\n0,0,0.1\n")
    monkeypatch.chdir(root)
    return Sandbox(root)


def invoke(*args, stdin: bytes | None = None):
    with deadline():
        return CliRunner().invoke(cli, [str(a) for a in args], input=stdin)


def one_line_error(result, *fragments: str, code: int = 2) -> str:
    """The result is exit ``code`` with exactly one line on stderr, ``meii-model: error:
    ...`` holding every fragment, and no traceback anywhere."""
    text = result.stderr
    assert result.exit_code == code, (result.exit_code, text, result.stdout)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    assert lines[0].startswith("meii-model: error: "), text
    assert "Traceback" not in result.output and "Traceback" not in text
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def refused(sandbox: Sandbox, *args, fragments=(), code: int = 2, may_change=(), stdin=None):
    """Run a hostile case: sealed sandbox, one-line error, nothing changed but may_change."""
    if not sandbox.before:
        sandbox.seal()
    result = invoke(*args, stdin=stdin)
    line = one_line_error(result, *fragments, code=code)
    changed = sandbox.changed() - set(may_change)
    assert not changed, f"changed: {sorted(changed)} ({line})"
    assert not sandbox.canary.exists(), f"code ran: {CANARY} was created ({line})"
    return line


def update_hash(sandbox: Sandbox, relative: str) -> None:
    """Give the build's manifest the SHA-256 of ``relative`` as it now is: a tampered file
    whose hash was updated, so that only the content checks can refuse it."""
    import json

    from meii_model.writers.manifest import file_sha256

    build = sandbox.root / "build"
    manifest = json.loads((build / "manifest.json").read_text())
    for entry in manifest["files"].values():
        if entry["path"] == relative:
            entry["sha256"] = file_sha256(build / relative)
    (build / "manifest.json").write_text(json.dumps(manifest))


def user_file(name: str, content: str | bytes):
    """A case's setup: a file ``user/<name>`` with ``content`` in the sandbox; its path."""
    def make(sandbox) -> str:
        path = sandbox.root / "user" / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return f"user/{name}"

    return make


def user_fifo(sandbox) -> str:
    """A FIFO ``user/f.fifo`` in the sandbox (an input that would block a reader); its path."""
    os.mkfifo(sandbox.root / "user" / "f.fifo")
    return "user/f.fifo"


def edited_manifest(edit):
    """A case's setup: the sandbox build's manifest.json changed by ``edit(data, sandbox)``;
    the arguments naming the build."""
    def setup(sandbox) -> list[str]:
        path = sandbox.root / "build" / "manifest.json"
        data = json.loads(path.read_text())
        edit(data, sandbox)
        path.write_text(json.dumps(data))
        return ["build"]

    return setup

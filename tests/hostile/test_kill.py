"""kill -9 during a build: the old build or the new one stays, whole; the next run leaves no
temporaries. Concurrent builds into one folder cannot both win.

A forked child runs the build and sends itself SIGKILL at one of the ten named steps
(``meii_model.files.output_folder.checkpoint``): no ``finally`` and no ``except`` runs, as with a
real kill -9 at that moment.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from meii_model.commands.build import build
from meii_model.errors import InputError
from meii_model.files import output_folder
from meii_model.writers.manifest import file_sha256
from tests.hostile.conftest import DEAD_PID

STEPS = (
    "locked", "recovered", "work-created", "formats-written", "manifest-written",
    "before-unmark", "unmarked", "old-moved-aside", "new-in-place", "backup-removed",
)  # fmt: skip
FORMATS = "srdf"  # one file and the manifest: quick to build, whole or not


def _whole(folder: Path) -> bytes | None:
    """The manifest's bytes when ``folder`` is a complete build (every listed file there with
    its hash, nothing else), else None."""
    import json

    if output_folder.unexpected_entries(folder) != [] or not (folder / "manifest.json").is_file():
        return None
    manifest = (folder / "manifest.json").read_bytes()
    for entry in json.loads(manifest)["files"].values():
        if file_sha256(folder / entry["path"]) != entry["sha256"]:
            return None
    return manifest


def _killed_at(step: str, target: Path, config: Path) -> int:
    pid = os.fork()
    if pid == 0:  # the child: build, and die at the step
        try:
            def hook(name: str) -> None:
                if name == step:
                    os.kill(os.getpid(), signal.SIGKILL)

            output_folder.checkpoint_hook = hook
            build("right", subject_path=config, out=target, formats=FORMATS, force=True)
        finally:
            os._exit(0)  # the step was never reached
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return status
        time.sleep(0.01)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    pytest.fail(f"the build killed at {step} did not end")


@pytest.fixture(scope="module")
def two_builds(tmp_path_factory):
    """The manifests of an old and a new build (different subjects: different bytes)."""
    root = tmp_path_factory.mktemp("kill")
    config = root / "subject.toml"
    config.write_text("[passive]\ncart_x_m = 0.25\n")
    build("right", out=root / "old", formats=FORMATS)
    build("right", subject_path=config, out=root / "new", formats=FORMATS)
    old, new = _whole(root / "old"), _whole(root / "new")
    assert old is not None and new is not None and old != new
    return root, config, old, new


@pytest.mark.parametrize("step", STEPS)
def test_a_build_killed_at_any_step_leaves_one_whole_build(two_builds, tmp_path, step):
    root, config, old, new = two_builds
    import shutil

    target = tmp_path / "out"
    shutil.copytree(root / "old", target)
    status = _killed_at(step, target, config)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL, step
    # What the next run does first: recover under the lock.
    with output_folder.build_lock(target):
        output_folder.recover(target)
    assert _whole(target) in (old, new), step
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"], step


def test_a_kill_at_the_final_rename_is_restored_by_the_next_run(two_builds, tmp_path):
    """Between moving the old build aside and the new one in, ``out`` is missing: the next
    run (any build into it) puts the old one back before anything else."""
    root, config, old, new = two_builds
    import shutil

    target = tmp_path / "out"
    shutil.copytree(root / "old", target)
    _killed_at("old-moved-aside", target, config)
    assert not target.exists()
    with pytest.raises(InputError, match="already exists"):  # restored, then not replaced
        build("right", out=target, formats=FORMATS)
    assert _whole(target) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    # a whole next run leaves the new build and nothing else
    build("right", subject_path=config, out=target, formats=FORMATS, force=True)
    assert _whole(target) == new
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_folder_appearing_during_the_build_is_not_replaced(tmp_path, monkeypatch):
    target = tmp_path / "out"

    def appear(step: str) -> None:
        if step == "manifest-written":
            target.mkdir()
            (target / "theirs.txt").write_text("made meanwhile")

    monkeypatch.setattr(output_folder, "checkpoint_hook", appear)
    with pytest.raises(InputError, match="appeared while building"):
        build("right", out=target, formats="srdf")
    assert sorted(p.name for p in target.iterdir()) == ["theirs.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_empty_folder_appearing_is_not_replaced_either(tmp_path, monkeypatch):
    """rename(2) would replace an empty folder: RENAME_NOREPLACE (or the check under the
    lock) does not."""
    target = tmp_path / "out"
    monkeypatch.setattr(output_folder, "checkpoint_hook",
                        lambda step: target.mkdir() if step == "unmarked" else None)  # fmt: skip
    with pytest.raises(InputError, match="appeared while building"):
        build("right", out=target, formats="srdf")
    assert list(target.iterdir()) == []


def test_two_concurrent_builds_cannot_both_win(tmp_path):
    """The second build into the same folder, while the first holds the lock, is refused."""
    target = tmp_path / "out"
    with output_folder.build_lock(target), pytest.raises(InputError, match="another meii"):
        build("right", out=target, formats="srdf")
    assert not target.exists()
    build("right", out=target, formats="srdf")  # the lock is released with its holder
    assert (target / "manifest.json").is_file()


def test_stale_temporaries_are_removed_only_when_provably_ours(tmp_path):
    target = tmp_path / "out"
    ours = tmp_path / f".out.meii-tmp-{DEAD_PID}-abc"
    ours.mkdir()
    (ours / output_folder.WORK_MARKER).write_text(f"{DEAD_PID}\n")
    (ours / "meii_exo.urdf").write_text("half")
    unmarked = tmp_path / f".out.meii-tmp-{DEAD_PID}-def"
    unmarked.mkdir()
    (unmarked / "precious.txt").write_text("not ours")
    alive = tmp_path / f".out.meii-tmp-{os.getpid()}-ghi"
    alive.mkdir()
    (alive / output_folder.WORK_MARKER).write_text("running")
    build("right", out=target, formats="srdf")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert ours.name not in names
    assert unmarked.name in names and alive.name in names and "out" in names

"""Every input folder is read-only to every command: nothing under ``--model``, ``DIR`` or a
coupled folder is ever a target; the build lock and the temporary files are created, never
reused, in folders opened without following links; no command writes through a symbolic
link to a folder, nor reads through one out of an input folder."""

from __future__ import annotations

import json
import os

import pytest

from tests.hostile.conftest import DEAD_PID, invoke, refused

RECORDING = ("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m\n" + "".join(
    f"{t / 100:g},0,0,0.12,0.12,0.12\n" for t in range(5)))  # fmt: skip


def _recording(sandbox) -> str:
    (sandbox.root / "user" / "rec.csv").write_text(RECORDING)
    return "user/rec.csv"


#: (command and arguments, given the sandbox) -> a fragment of the refusal.
INSIDE = {
    "motion -o inside --model": (
        lambda s: ["motion", _recording(s), "--model", "build", "-o", "build/t.mot"],
        "inside the input folder"),
    "motion --states onto the manifest": (
        lambda s: ["motion", _recording(s), "--model", "build", "-o", "user/t.mot",
                   "--states", "build/manifest.json"], "inside the input folder"),
    "motion --states onto the .osim": (
        lambda s: ["motion", _recording(s), "--model", "build", "-o", "user/t.mot",
                   "--states", "build/meii_exo.osim"], "inside the input folder"),
    "motion --model given as its manifest": (
        lambda s: ["motion", _recording(s), "--model", "build/manifest.json",
                   "-o", "build/meshes/t.mot"], "inside the input folder"),
    "dynamics -o onto the manifest": (
        lambda s: ["dynamics", _recording(s), "--model", "build", "-o", "build/manifest.json"],
        "is the input"),
    "dynamics -o inside --model": (
        lambda s: ["dynamics", _recording(s), "--model", "build", "-o", "build/f.sto"],
        "inside the input folder"),
    "render -o inside DIR": (lambda s: ["render", "build", "-o", "build/meshes/p.png"],
                             "inside the input folder"),
    "validate --json inside DIR": (lambda s: ["validate", "build", "--json", "build/r.json",
                                              "--no-progress"], "inside the input folder"),
    "build --out inside --mesh-dir": (
        lambda s: ["build", "--mesh-dir", "build/meshes", "--out", "build/meshes/b"],
        "overlaps the input folder"),
    "build --out holding --mesh-dir": (
        lambda s: ["build", "--mesh-dir", "build/meshes", "--out", "build", "--force"],
        "overlaps the input folder"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(INSIDE))
def test_nothing_is_written_inside_an_input_folder(sandbox, case):
    make, fragment = INSIDE[case]
    args = make(sandbox)
    refused(sandbox, *args, fragments=(fragment,))
    assert not (sandbox.root / "user" / "t.mot").exists()


# --------------------------------------------------------------------------------------
# The build lock: created, never written into.


def test_a_hard_link_at_the_lock_name_is_not_written_into(sandbox):
    victim = sandbox.root / "user" / "thesis.tex"
    os.link(victim, sandbox.root / ".new.meii-lock")
    refused(sandbox, "build", "--out", "new", "--formats", "srdf",
            fragments=("not a lock this tool left",))  # fmt: skip
    assert victim.read_text() == "precious\n"


def test_a_symbolic_link_at_the_lock_name_is_not_followed(sandbox):
    os.symlink(sandbox.root / "user" / "thesis.tex", sandbox.root / ".new.meii-lock")
    refused(sandbox, "build", "--out", "new", "--formats", "srdf",
            fragments=("not a lock this tool left",))  # fmt: skip


def test_a_lock_a_killed_run_left_is_replaced(sandbox):
    (sandbox.root / ".new.meii-lock").write_text(f"{DEAD_PID}\n")
    result = invoke("build", "--out", "new", "--formats", "srdf")
    assert result.exit_code == 0, result.stderr
    assert sorted(p.name for p in sandbox.root.iterdir()) == ["build", "new", "user"]


# --------------------------------------------------------------------------------------
# Links to folders: never written through, never read through.


def test_meshes_never_write_through_a_symlinked_arm_folder(sandbox):
    elsewhere = sandbox.root / "user" / "elsewhere"
    elsewhere.mkdir()
    (sandbox.root / "out").mkdir()
    os.symlink(elsewhere, sandbox.root / "out" / "right")
    for force in ((), ("--force",)):
        refused(sandbox, "meshes", "--out", "out", *force, fragments=("symbolic link",))
    assert list(elsewhere.iterdir()) == []


def _mesh_folder(sandbox, link: str) -> list[str]:
    """A mesh folder (no manifest) whose ``link`` points out of it."""
    folder = sandbox.root / "user" / "mine"
    os.makedirs(folder / "meshes")
    for mesh in (sandbox.root / "build" / "meshes").glob("*.stl"):
        (folder / "meshes" / mesh.name).write_bytes(mesh.read_bytes())
    if link == "meshes":
        os.rename(folder / "meshes", sandbox.root / "user" / "other")
        os.symlink(sandbox.root / "user" / "other", folder / "meshes")
    else:
        (folder / link).unlink()
        os.symlink(sandbox.root / "build" / link, folder / link)
    return ["render", "user/mine", "--arm", "right", "-o", "user/p.png"]


def _coupled(sandbox) -> list[str]:
    """A coupled folder whose ``exo`` links to another build."""
    folder = sandbox.root / "user" / "coupled"
    folder.mkdir()
    point = [0.0, 0.0, 0.0]
    (folder / "coupling.json").write_text(json.dumps({
        "human": {"side": "right", "shoulder_m": point, "elbow_centre_m": point,
                  "wrist_centre_m": point, "grip_m": point},
        "frame0_in_ground_m": point}))  # fmt: skip
    os.symlink(sandbox.root / "build", folder / "exo")
    return ["render", "user/coupled", "-o", "user/p.png"]


READ_THROUGH = {
    "a mesh linked elsewhere": (lambda s: _mesh_folder(s, "meshes/forearm.stl"),
                                "symbolic link"),
    "meshes/ linked elsewhere": (lambda s: _mesh_folder(s, "meshes"), "symbolic link"),
    "a coupled folder's exo linked to another build": (_coupled, "symbolic link"),
    "a build's mesh linked elsewhere": (
        lambda s: (os.replace(s.root / "build/meshes/forearm.stl", s.root / "user/f.stl"),
                   os.symlink(s.root / "user/f.stl", s.root / "build/meshes/forearm.stl"),
                   ["render", "build", "-o", "user/p.png"])[-1], "symbolic link"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(READ_THROUGH))
def test_render_reads_nothing_through_a_link(sandbox, case):
    make, fragment = READ_THROUGH[case]
    args = make(sandbox)
    refused(sandbox, *args, fragments=(fragment,))
    assert not (sandbox.root / "user" / "p.png").exists()

"""The wheel works without the checkout, and no command writes into the installed package.

The wheel is built from a copy of the sources (as ``pip install .`` builds it: in the source
tree, offline with the project environment's setuptools), installed without dependencies into
a fresh virtual environment outside the checkout, whose dependencies come from the project
environment through a ``.pth`` file; then the commands run there from a folder outside the
checkout: build (every format, the ROS 2 package too), validate, render, motion, meshes.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import venv
from pathlib import Path

import pytest

from meii_model import __version__
from tests.conftest import REPO

#: What a wheel is built from (pyproject.toml names them: readme, license-files, packages;
#: MANIFEST.in what the sdist leaves out), and the folders an sdist must not carry.
SOURCES = ("pyproject.toml", "MANIFEST.in", "README.md", "LICENSE", "meii_model", "cli", "tests",
           "benchmarks")  # fmt: skip
_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc")


def _run(args, cwd, env, ok=True) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120, check=False)  # fmt: skip
    if ok:
        assert proc.returncode == 0, f"{args}: {proc.stdout}\n{proc.stderr}"
    return proc


def _snapshot(site: Path) -> dict[str, tuple[int, int]]:
    """Every file of the installed package: path -> (size, mtime in ns)."""
    files = {}
    for top in ("meii_model", "meii_model_cli"):
        for path in (site / top).rglob("*"):
            if path.is_file():
                stat = path.stat()
                files[path.relative_to(site).as_posix()] = (stat.st_size, stat.st_mtime_ns)
    return files


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    """A copy of what the sources hold, with a user's build folder as after ``make build``."""
    source = tmp_path_factory.mktemp("source")
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, source / name, ignore=_IGNORE)
        else:
            shutil.copy2(path, source / name)
    (source / "build" / "right").mkdir(parents=True)
    return source


def _readme_build_line() -> str:
    """The README's command that builds the sdist and the wheel in a checkout."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    (line,) = [x for x in text.splitlines() if x.startswith(".venv/bin/python -c ") and
               "build_sdist" in x]  # fmt: skip
    return line


@pytest.fixture(scope="module")
def dist(source) -> Path:
    """dist/ of the source copy, built by the README's own command (the project
    environment's python for .venv/bin/python; offline, in the source tree)."""
    code = shlex.split(_readme_build_line())[2]
    _run([sys.executable, "-c", code], source, os.environ.copy())
    # setuptools' own build folder is not build/: build/ holds only the user's builds.
    assert sorted(p.name for p in (source / "build").iterdir()) == ["right"]
    assert not any((source / "build" / "right").iterdir())
    return source / "dist"


def test_the_sdist_carries_the_package_data_and_the_licence_and_no_tests(dist):
    (sdist,) = dist.glob(f"meii_model-{__version__}.tar.gz")
    with tarfile.open(sdist) as archive:
        names = {n.split("/", 1)[1] for n in archive.getnames() if "/" in n}
    for data in ("LICENSE", "meii_model/files/schemas/manifest.schema.json",
                 "meii_model/files/schemas/validation.schema.json",
                 "meii_model/files/examples/subject.toml",
                 "meii_model/writers/ros2/package_files/display.rviz",
                 "meii_model/writers/ros2/package_files/joint_states_node.py"):  # fmt: skip
        assert data in names, data
    # No test suite that cannot run there (its conftest, benchmarks/ and a build are needed).
    assert not any(n.startswith(("tests/", "benchmarks/")) for n in names)


@pytest.fixture(scope="module")
def wheel(dist) -> Path:
    (found,) = dist.glob("meii_model-*.whl")
    return found


def test_the_wheel_runs_every_command_outside_the_checkout(wheel, tmp_path):
    env_dir = tmp_path / "env"
    venv.create(env_dir, with_pip=False, symlinks=True)
    python = env_dir / "bin" / "python"
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     tmp_path, os.environ.copy()).stdout.strip())  # fmt: skip
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    # addsitedir, not a bare path: the dependencies' own .pth files (pinocchio's) must run.
    (site / "project_dependencies.pth").write_text(
        "".join(f"import site; site.addsitedir({d!r})\n" for d in sorted(deps))
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MPLBACKEND"] = "Agg"
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index",
          "--disable-pip-version-check", "-q", wheel], tmp_path, env)  # fmt: skip
    before, listing = _snapshot(site), sorted(p.name for p in site.iterdir())
    assert "meii_model/files/schemas/manifest.schema.json" in before
    assert "meii_model/writers/ros2/package_files/display.launch.py" in before

    work = tmp_path / "user"
    work.mkdir()
    shutil.copy(REPO / "examples" / "trial_encoders.csv", work / "trial.csv")
    cli = env_dir / "bin" / "meii-model"
    assert _run([cli, "--version"], work, env).stdout == f"meii-model {__version__}\n"
    _run([cli, "build", "--arm", "left", "--out", "b", "--formats",
          "urdf,xacro,srdf,osim,ros2"], work, env)  # fmt: skip
    assert (work / "b" / "meii_exo_left_description" / "launch" / "display.launch.py").is_file()
    # The example inputs ship with the package, the very files of the checkout's examples/.
    subject = _run([cli, "example", "subject"], work, env).stdout
    assert subject == (REPO / "examples" / "subject.toml").read_text(encoding="utf-8")
    validated = _run([cli, "validate", "b", "--samples", "5"], work, env)
    assert "PASSED" in validated.stdout
    _run([cli, "render", "b", "--size", "160x120", "-o", "pose.png"], work, env)
    assert (work / "pose.png").stat().st_size > 0
    _run([cli, "motion", "trial.csv", "--model", "b", "-o", "trial.mot", "--from", "encoders"],
         work, env)  # fmt: skip
    assert "inDegrees=no" in (work / "trial.mot").read_text()
    # Without --out, `meshes` would write into the package: it refuses, in one line.
    meshes = _run([cli, "meshes"], work, env, ok=False)
    assert meshes.returncode == 2 and meshes.stdout == ""
    assert meshes.stderr.startswith("meii-model: error: meii-model meshes without --out")
    assert len(meshes.stderr.splitlines()) == 1

    # The installed copy is the one that ran, it knows it is no checkout, and its schemas
    # (package data) accept what it wrote.
    probe = _run([python, "-c", (
        "import json, jsonschema, meii_model, meii_model.files.resources as r;"
        "print(json.dumps([meii_model.__file__, r.source_checkout() is None]));"
        "[jsonschema.validate(json.load(open(f'b/{n}')), r.load_schema(n)) for n in r.SCHEMAS]"
    )], work, env)  # fmt: skip
    where, installed = json.loads(probe.stdout)
    assert Path(where).is_relative_to(site) and installed
    assert _snapshot(site) == before  # nothing written into the installed package
    assert sorted(p.name for p in site.iterdir()) == listing  # nor beside it

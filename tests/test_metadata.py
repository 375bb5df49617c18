"""The licence, the citation file, the package metadata, and the README's claims."""

from __future__ import annotations

import re
import tomllib

import numpy as np
import pytest
import yaml

import meii_model
from meii_model import Status
from meii_model.writers import xacro as xacro_writer
from tests.conftest import REPO


@pytest.fixture(scope="module")
def project() -> dict:
    with open(REPO / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)["project"]


@pytest.fixture(scope="module")
def readme() -> str:
    return (REPO / "README.md").read_text(encoding="utf-8")


def test_the_licence_is_bsd_3_clause_in_the_file_and_the_metadata(project):
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("BSD 3-Clause License")
    assert "Neither the name of the copyright holder" in text
    assert project["license"] == "BSD-3-Clause"
    assert project["license-files"] == ["LICENSE"]
    assert not any(c.startswith("License ::") for c in project["classifiers"])  # PEP 639


def test_the_metadata_names_authors_and_classifiers(project):
    assert project["authors"] and all(a.get("name") for a in project["authors"])
    assert "Programming Language :: Python :: 3.11" in project["classifiers"]
    assert "Intended Audience :: Science/Research" in project["classifiers"]
    urls = project["urls"]
    assert urls["Repository"].startswith("https://github.com/")
    assert all(url.startswith(urls["Repository"]) for url in urls.values())


def test_the_readme_pictures_work_outside_the_repository(project, readme):
    """On PyPI or in an unpacked sdist a relative picture is broken: each is the repository's
    file, by the address of [project.urls] Repository."""
    sources = re.findall(r'<img src="([^"]+)"', readme) + re.findall(r"!\[[^]]*\]\(([^)]+)\)",
                                                                     readme)  # fmt: skip
    prefix = project["urls"]["Repository"] + "/raw/main/"
    assert sources
    for source in sources:
        assert source.startswith(prefix), source
        assert (REPO / source[len(prefix):]).is_file(), source


def test_the_citation_file_cites_the_paper_and_this_software(paper_text):
    cff = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == meii_model.__version__
    assert cff["license"] == "BSD-3-Clause"
    paper = cff["preferred-citation"]
    assert paper["title"] in paper_text[:200]
    for author in paper["authors"]:
        assert author["family-names"] in paper_text[:300]
        assert f"{author['given-names']} {author['family-names']}" in paper_text[:300]
    assert str(paper["year"]) in paper_text[:300]
    assert cff["references"][0]["title"] == paper["title"]


def test_package_data_is_listed_and_present():
    with open(REPO / "pyproject.toml", "rb") as fh:
        setuptools = tomllib.load(fh)["tool"]["setuptools"]
    data = setuptools["package-data"]
    for package, patterns in data.items():
        folder = REPO.joinpath(*package.split("."))
        for pattern in patterns:
            assert list(folder.glob(pattern)), f"{package}: nothing matches {pattern}"
    # setuptools' build folder is kept out of build/ (the models' folder) and out of git.
    assert setuptools is not None
    with open(REPO / "pyproject.toml", "rb") as fh:
        distutils = tomllib.load(fh)["tool"]["distutils"]
    base = distutils["build"]["build_base"]
    assert not base.startswith("build") and distutils["bdist_wheel"]["bdist_dir"].startswith(base)
    assert f"{base}/" in (REPO / ".gitignore").read_text().splitlines()


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python[^\n]*\n(.*?)```", text, re.S)


def test_the_readme_python_example_runs_and_its_comments_hold(readme):
    (block,) = [b for b in _python_blocks(readme) if "batch.status" in b]  # the solver's
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 - the README's own example
    batch = scope["batch"]
    assert batch.status.dtype == np.int8
    assert batch.statuses == (Status.OK, Status.OK)
    assert all(type(s) is Status for s in batch.statuses)
    # "forward kinematics": the rails of the inverse solve give its pose back.
    np.testing.assert_allclose(np.ravel(scope["back"].q), np.ravel(scope["sol"].q), atol=1e-9)


def test_the_readme_says_how_to_run_the_command_after_make_build(readme):
    setup = readme[: readme.index("## Usage")]
    first = setup.index("make test")
    after = setup[first:]
    assert ".venv/bin/meii-model" in after and "source .venv/bin/activate" in after
    version = meii_model.__version__
    assert f"meii_model-{version}-py3-none-any.whl" in after  # the names pip writes
    assert f"meii_model-{version}.tar.gz" in after and "pip install" in after


def test_the_readme_describes_the_xacro_file_as_generated_not_a_copy(readme):
    assert "a copy of `templates/meii_exo.urdf.xacro`" not in readme
    # The template is the right-arm default model; a build's file is its own model's.
    assert xacro_writer.FILENAME in readme


def test_speed_figures_name_the_machine(readme):
    claim = re.search(r"converts in about [^.]*\.[^.]*\.", readme).group(0)
    assert "measured on" in claim and "AMD EPYC" in claim
    for path in (REPO / "docs").glob("*.md"):
        text = path.read_text(encoding="utf-8")
        if "\n## Speed" in text:
            section = text.split("\n## Speed", 1)[1].split("\n## ", 1)[0]
            assert "machine" in section, f"{path.name}: the speed section names no machine"


def test_the_checkout_is_recognised_as_one():
    from meii_model.files.resources import require_checkout, source_checkout

    assert source_checkout() == REPO  # the tests run on the checkout (editable install)
    assert require_checkout("regenerating") == REPO


def _complete(*words: str, cword: int | None = None, shell: str = "bash_complete") -> str:
    import os
    import subprocess
    import sys

    env = {**os.environ, "_MEII_MODEL_COMPLETE": shell, "COMP_WORDS": " ".join(words),
           "COMP_CWORD": str(len(words) - 1 if cword is None else cword)}  # fmt: skip
    proc = subprocess.run([sys.executable, "-m", "meii_model_cli.main"], env=env,
                          capture_output=True, text=True, timeout=60, check=True)  # fmt: skip
    return proc.stdout


def test_the_documented_shell_completion_completes_commands_and_choices(readme):
    assert "_MEII_MODEL_COMPLETE=bash_source meii-model" in readme
    assert "complete -o nosort -F" in _complete(shell="bash_source")
    assert "plain,build" in _complete("meii-model", "bu").splitlines()
    assert _complete("meii-model", "build", "--arm", "").splitlines() == ["plain,right",
                                                                          "plain,left"]
    assert "plain,package" in _complete("meii-model", "build", "--mesh-uri", "").splitlines()
    formats = _complete("meii-model", "build", "--formats", "urdf,").splitlines()
    assert "plain,urdf,ros2" in formats

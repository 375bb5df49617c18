"""Clean builds of both arms, made once per session with the real build, and their reports."""

from __future__ import annotations

from pathlib import Path

import pytest

from meii_model.validate import validate_build

#: Configurations per validation in the tests (the command's default is 200).
SAMPLES = 20


@pytest.fixture(scope="session")
def builds(default_builds) -> dict[str, Path]:
    """arm -> a clean build folder (never modified: tamper tests work on copies)."""
    return {arm: result.out_dir for arm, result in default_builds.items()}


@pytest.fixture(scope="session")
def clean_reports(builds, tmp_path_factory):
    """arm -> the report of validating the clean build (JSON written beside, not inside)."""
    out = tmp_path_factory.mktemp("reports")
    return {
        arm: validate_build(path, samples=SAMPLES, seed=0, json_path=out / f"{arm}.json")
        for arm, path in builds.items()
    }

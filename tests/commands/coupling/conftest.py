"""Shared couplings: the fetched Pose2Sim model, fitted once per session (the embedded arm's:
tests/commands/conftest.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.conftest import REPO

HUMAN_MODELS = REPO / ".cache" / "human-models"
SIMPLE = "Model_Pose2Sim_simple.osim"
MUSCLES = "Model_Pose2Sim_muscles_flex.osim"


def human_model(name: str) -> Path:
    """A third-party model fetched by ``make human-models``. Skipped where it is absent,
    except in CI, where it must be there."""
    path = HUMAN_MODELS / name
    if not path.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing: run `make human-models` (make test does)")
        pytest.skip(f"{path} is absent: run `make human-models`")
    return path


@pytest.fixture(scope="session")
def simple_model() -> Path:
    return human_model(SIMPLE)


@pytest.fixture(scope="session")
def coupled_pose2sim(tmp_path_factory, simple_model):
    """side -> CoupleResult of the Pose2Sim simple model."""
    from meii_model.commands.coupling.couple import couple

    root = tmp_path_factory.mktemp("pose2sim")
    return {side: couple(simple_model, side, out=root / side) for side in ("right", "left")}

"""Shared test helpers: configurations sampled over the range of motion."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

from meii_model.kinematics.rps import Status, solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX, COORDINATES
from meii_model.kinematics.serial_map import serial_from_rps

REPO = Path(__file__).resolve().parents[1]
SHARED_REFERENCE = REPO.parent / "shared" / "reference"

DEG = math.pi / 180.0
#: The wrist poses the tests sample: alpha, beta within +-30 deg, xc across its range.
ALPHA_BETA = st.floats(-30 * DEG, 30 * DEG, allow_nan=False)
#: xc up to the top of the rails (0.1226 m at alpha = beta = 0); below ~0.04 m the ring nears
#: the forward singularity at xc = 0, where the working mode meets its mirror image.
XC = st.floats(0.04, 0.1226, allow_nan=False)


def configuration(values: dict[str, float], wrist: tuple[float, float, float]) -> np.ndarray | None:
    """q (18,) from passive/elbow/forearm values and a wrist pose; None if unreachable."""
    sol = solve_rps(np.array([wrist]))
    if sol.status[0] != Status.OK:
        return None
    q = np.zeros(18)
    for name, value in values.items():
        q[COORDINATE_INDEX[name]] = value
    q[8:17] = serial_from_rps(sol.q)[0]
    return q


@st.composite
def configurations(draw, model=None):
    """Hypothesis strategy: a full q (18,) with the wrist solved by the RPS solver.

    Passive, elbow and forearm coordinates are drawn within the model's ranges.
    """
    from meii_model.model import build_model

    model = model or build_model("right")
    values = {}
    for coord in COORDINATES:
        spec = model.coordinate(coord.name)
        if spec.role != "dependent" and not coord.name.startswith("rail"):
            values[coord.name] = draw(st.floats(spec.lower, spec.upper, allow_nan=False))
    for _ in range(20):
        wrist = (draw(ALPHA_BETA), draw(ALPHA_BETA), draw(XC))
        q = configuration(values, wrist)
        if q is not None:
            return q
    from hypothesis import assume

    assume(False)


def reference_text(name: str) -> str:
    """A file of shared/reference/ (beside the clone). Skipped where it is absent, except in
    CI, where it must be there: the tests against the printed tables must not vanish."""
    import os

    path = SHARED_REFERENCE / name
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing: CI runs with shared/ beside the clone")
        pytest.skip(f"{path} is absent")
    return path.read_text(encoding="utf-8")


@pytest.fixture(scope="session")
def paper_text() -> str:
    return reference_text("meii-kinematics-and-dynamics.md")


@pytest.fixture(scope="session")
def hardware_text() -> str:
    return reference_text("hardware-facts.md")

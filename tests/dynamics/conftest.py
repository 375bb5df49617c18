"""Shared models, dynamics and written files for the dynamics tests (built once a session)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume
from hypothesis import strategies as st

from meii_model.dynamics import Dynamics
from meii_model.kinematics.rps import Status
from meii_model.robot.model import build_model
from meii_model.validate.sampling import wrist_ranges
from tests.conftest import MIN_XC

#: The tests keep clear of the wrist's forward singularity, where the rails stop
#: determining the ring and rho* grows without bound: poses whose slider rates exceed this
#: per unit rail rate (rad/m) are left out (about a tenth of the range sampled).
MAX_SLIDER_RATE = 100.0
#: Rates and accelerations drawn for a state: rad/s (rad/s^2) for q6, q8, m/s for the rails.
RATE_SCALE = np.array([1.0, 1.0, 0.05, 0.05, 0.05])


@pytest.fixture(scope="session")
def build_dir(tmp_path_factory):
    """A right-arm build folder with its .osim and manifest (meshes left out)."""
    from meii_model.commands.build import build

    return build("right", out=tmp_path_factory.mktemp("dyn_build") / "right",
                 formats="osim").out_dir  # fmt: skip


@pytest.fixture(scope="session")
def models():
    return {arm: build_model(arm) for arm in ("right", "left")}


@pytest.fixture(scope="session")
def dynamics(models):
    """arm -> Dynamics with the model's friction (Table 2) and stops. The properties hold
    everywhere, and their finite differences step past the range's edges: these dynamics
    take states beyond the travel (``beyond_travel``; the refusal has a test of its own)."""
    return {arm: Dynamics(model, beyond_travel=True) for arm, model in models.items()}


@pytest.fixture(scope="session")
def frictionless(models):
    """arm -> Dynamics with friction off (states beyond the travel taken, as above)."""
    return {arm: Dynamics(model, friction=False, beyond_travel=True)
            for arm, model in models.items()}  # fmt: skip


def anatomical_ranges(model) -> dict[str, tuple[float, float]]:
    """elbow, forearm (the model's ranges), alpha, beta, xc (the tests' wrist ranges)."""
    wrist = wrist_ranges(model, min_xc=MIN_XC)
    elbow, forearm = model.coordinate("elbow_flexion"), model.coordinate("forearm_pronation")
    return {"elbow": (elbow.lower, elbow.upper), "forearm": (forearm.lower, forearm.upper),
            **wrist}  # fmt: skip


def sample_states(dyn: Dynamics, count: int, seed: int):
    """(u, du, ddu), each (count, 5), actuated set: seeded poses across the range of motion
    (every wrist solution OK), with rates and accelerations of RATE_SCALE's size."""
    rng = np.random.default_rng(seed)
    ranges = anatomical_ranges(dyn.model)
    kept = []
    while sum(len(k) for k in kept) < count:
        poses = np.column_stack([rng.uniform(lo, hi, 4 * count) for lo, hi in ranges.values()])
        state = dyn.state(poses, "anatomical")
        kept.append(state.u[well_conditioned(dyn, state)])
    u = np.concatenate(kept)[:count]
    du = rng.normal(size=(count, 5)) * RATE_SCALE
    ddu = rng.normal(size=(count, 5)) * RATE_SCALE
    return u, du, ddu


def well_conditioned(dyn: Dynamics, state) -> np.ndarray:
    """Rows solved OK and clear of the forward singularity (MAX_SLIDER_RATE)."""
    ok = state.status == Status.OK
    with np.errstate(invalid="ignore"):
        rates = np.abs(dyn.velocity_map_at(state)[:, 8:11, 2:5]).max(axis=(1, 2))
    return ok & (rates <= MAX_SLIDER_RATE)


@st.composite
def poses(draw, model=None):
    """Hypothesis strategy: u (5,) actuated, a pose whose wrist solves OK."""
    model = model or build_model("right")
    ranges = anatomical_ranges(model)
    values = [draw(st.floats(lo, hi, allow_nan=False)) for lo, hi in ranges.values()]
    dyn = _default_dynamics()
    state = dyn.state(values, "anatomical")
    assume(bool(well_conditioned(dyn, state)[0]))
    return state.u[0]


def rates(scale=1.0):
    """Hypothesis strategy: u_dot (5,) of RATE_SCALE's size."""
    return st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=5, max_size=5).map(
        lambda v: np.array(v) * RATE_SCALE * scale)


_DYNAMICS = {}


def _default_dynamics() -> Dynamics:
    if "right" not in _DYNAMICS:
        _DYNAMICS["right"] = Dynamics(build_model("right"), beyond_travel=True)
    return _DYNAMICS["right"]


def relative(a, b, floor: float = 1e-300) -> float:
    """max|a - b| / max(max|b|, floor)."""
    scale = max(float(np.max(np.abs(b))), floor)
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / scale


DEG = math.pi / 180.0

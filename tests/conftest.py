"""Shared test helpers: configurations sampled over the range of motion."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume
from hypothesis import strategies as st

from meii_model.validate.sampling import assemble_q, free_ranges, wrist_ranges

REPO = Path(__file__).resolve().parents[1]
SHARED_REFERENCE = REPO.parent / "shared" / "reference"

#: Below this xc (m) the ring nears the forward singularity at xc = 0, where the working mode
#: meets its mirror image: the tests keep clear of it (validation samples from 0).
MIN_XC = 0.04


@pytest.fixture(scope="session")
def default_builds(tmp_path_factory) -> dict:
    """arm -> the BuildResult of a build with the default settings and every format, made
    once per session. Never modified: a test that changes files works on a copy."""
    from meii_model.commands.build import build

    root = tmp_path_factory.mktemp("default_builds")
    return {arm: build(arm, out=root / arm) for arm in ("right", "left")}


@pytest.fixture(scope="session")
def moco_build(tmp_path_factory, default_builds) -> Path:
    """A right-arm build of examples/subject.toml (every passive setting away from 0) with
    the .osim and the Moco-ready model, the default build's meshes reused. Never modified."""
    from meii_model.commands.build import build

    meshes = default_builds["right"].out_dir / "meshes"
    return build("right", subject_path=REPO / "examples" / "subject.toml",
                 formats="osim,moco", mesh_dir=meshes,
                 out=tmp_path_factory.mktemp("moco_build") / "right").out_dir  # fmt: skip


@functools.cache
def _default_model():
    from meii_model.robot.model import build_model

    return build_model("right")


_WRIST = wrist_ranges(_default_model(), min_xc=MIN_XC)
#: The wrist poses the tests sample: alpha, beta within +-30 deg, xc from MIN_XC up to the
#: top of the rails (about 0.1226 m at alpha = beta = 0), as validation samples them.
ALPHA_BETA = st.floats(*_WRIST["alpha"], allow_nan=False)
XC = st.floats(*_WRIST["xc"], allow_nan=False)


def configuration(values: dict[str, float], wrist: tuple[float, float, float]) -> np.ndarray | None:
    """q (18,) from passive/elbow/forearm values (the others 0) and a wrist pose; None if
    the default model cannot take it (``meii_model.validate.sampling.assemble_q``)."""
    return assemble_q(_default_model(), values, wrist)


@st.composite
def configurations(draw, model=None):
    """Hypothesis strategy: a full q (18,) with the wrist solved by the RPS solver.

    The free coordinates (passive, elbow, forearm) are drawn within the model's ranges and
    assembled like validation's samples (``meii_model.validate.sampling``).
    """
    model = model or _default_model()
    values = {name: draw(st.floats(lower, upper, allow_nan=False))
              for name, (lower, upper) in free_ranges(model).items()}  # fmt: skip
    for _ in range(20):
        q = assemble_q(model, values, (draw(ALPHA_BETA), draw(ALPHA_BETA), draw(XC)))
        if q is not None:
            return q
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


#: The modules whose tests load real engines or validate whole builds: ``make test`` runs them,
#: ``make test-fast`` (``-m "not slow"``) leaves them out. Single slow tests elsewhere carry
#: ``@pytest.mark.slow`` themselves.
SLOW_MODULES = frozenset({
    "tests/cli/test_validate.py", "tests/engines/test_opensim_engine.py",
    "tests/engines/test_urdf_engines.py", "tests/commands/test_release.py",
    "tests/commands/test_render.py",
    "tests/validate/checks/test_mirror.py", "tests/validate/test_tamper.py",
    "tests/validate/test_validate.py", "tests/test_install.py",
    "tests/engines/test_opensim_physics.py", "tests/validate/test_mjcf_validation.py",
})  # fmt: skip


def pytest_collection_modifyitems(config, items):
    for item in items:
        if Path(item.fspath).relative_to(REPO).as_posix() in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)

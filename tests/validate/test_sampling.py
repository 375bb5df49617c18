"""The sampled configurations: seeded, in range, and each a solved wrist."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.errors import InputError
from meii_model.kinematics.rps import INVERSE, Status, solve_rps
from meii_model.kinematics.serial import COORDINATES, DEPENDENT
from meii_model.kinematics.serial_map import rps_from_serial
from meii_model.params import ACTUATED
from meii_model.validate.sampling import feasible_xc, sample_configurations


@pytest.fixture(scope="module")
def manifest(builds):
    return json.loads((builds["right"] / "manifest.json").read_text(encoding="utf-8"))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), samples=st.integers(1, 40))
def test_samples_are_in_range_and_solved(manifest, seed, samples):
    q = sample_configurations(manifest, samples, seed)
    assert q.shape == (samples, 18)
    ranges = {c["name"]: c["range"] for c in manifest["coordinates"]}
    for coord in COORDINATES:
        lower, upper = ranges[coord.name]
        column = q[:, coord.q - 1]
        assert np.all((lower <= column) & (column <= upper)), coord.name
    qp = rps_from_serial(q[:, 8:17])
    wrist = qp[:, [6, 7, 9]]  # alpha, beta, xc
    assert np.all(np.abs(wrist[:, :2]) <= math.radians(30.0) + 1e-12)
    lo, hi = feasible_xc(ACTUATED["rail1_translation"].upper)
    assert np.all((lo <= wrist[:, 2]) & (wrist[:, 2] <= hi))
    again = solve_rps(wrist, given=INVERSE)
    assert np.all(again.status == Status.OK)
    np.testing.assert_allclose(again.q, qp, atol=1e-12)


@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_the_same_seed_gives_the_same_samples(manifest, seed):
    a = sample_configurations(manifest, 12, seed)
    assert np.array_equal(a, sample_configurations(manifest, 12, seed))
    assert not np.array_equal(a, sample_configurations(manifest, 12, seed + 1))


def test_samples_spread_over_the_ranges(manifest):
    """Uniform draws: with 400 samples every free coordinate covers most of its range."""
    q = sample_configurations(manifest, 400, 0)
    for coord in COORDINATES:
        if coord.role == DEPENDENT or coord.name.startswith("rail"):
            continue
        spec = next(c for c in manifest["coordinates"] if c["name"] == coord.name)
        lower, upper = spec["range"]
        column = q[:, coord.q - 1]
        assert column.max() - column.min() > 0.9 * (upper - lower), coord.name


def test_feasible_xc_is_where_the_level_wrist_reaches_the_rail_limit():
    """At alpha = beta = 0 every rail is sqrt(xc^2 + d^2), d = 0.0516152 m (hardware facts);
    with the 0.133 m limit xc reaches about 0.1226 m."""
    lo, hi = feasible_xc(0.133)
    assert lo == 0.0 and hi == pytest.approx(0.1226, abs=5e-4)
    rails = solve_rps([0.0, 0.0, hi]).q[0, 3:6]
    np.testing.assert_allclose(rails, 0.133, atol=1e-12)


def test_bad_manifest_ranges_are_input_errors(manifest):
    broken = dict(manifest, coordinates=[c for c in manifest["coordinates"]
                                         if c["name"] != "elbow_flexion"])  # fmt: skip
    with pytest.raises(InputError, match="elbow_flexion"):
        sample_configurations(broken, 3, 0)

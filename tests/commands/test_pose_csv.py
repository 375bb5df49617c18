"""The fast writer of ``solve --output`` (orjson, fields overwritten in place) and the
careful one (``%r`` row by row) give the same bytes, on random poses and on edge values."""

from __future__ import annotations

import numpy as np
import pytest

from meii_model.commands import pose_csv
from meii_model.kinematics.rps import INVERSE, RPSSolution, Status, solve_rps

EDGES = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e16, -1e16, 9999999999999998.0, 1e-4,
                  9.999e-5, -1e-5, 5e-324, -5e-324, 2.2250738585072014e-308,
                  1.7976931348623157e308, -1.7976931348623157e308, 1e300, 7e300,
                  -1.2345678901234568e-300, 0.1, 1 / 3, 123456789.0, 1e22, 1e23])  # fmt: skip


def _solution(rng, n: int, edges: bool) -> tuple[pose_csv.PoseTable, RPSSolution]:
    poses = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.4, 0.4, n),
                             rng.uniform(0.075, 0.095, n)])  # fmt: skip
    with np.errstate(invalid="ignore"):  # a pose out of reach: NaN, its status says so
        sol = solve_rps(poses, workers=1)
    q = sol.q.copy()
    residual = sol.residual.copy()
    time = rng.uniform(-1e6, 1e6, n) * 10.0 ** rng.integers(-20, 20, n)
    if edges:
        for array in (q, residual[:, None], time[:, None]):
            mask = rng.random(array.shape) < 0.2
            array[mask] = rng.choice(EDGES, int(mask.sum()))
    status = rng.integers(0, len(Status), n).astype(sol.status.dtype)
    iterations = rng.integers(0, 40, n).astype(sol.iterations.dtype)
    iterations[0], iterations[-1] = pose_csv._MAX_ITERATIONS - 1, 0
    return (pose_csv.PoseTable(INVERSE, poses, time),
            RPSSolution(q, iterations, residual, status))  # fmt: skip


def _edge_values():
    """The edges put +-inf into q, which no solve gives (an unreachable pose is NaN): the
    serial map's cos(inf) and sin(inf) are NaN, with numpy's "invalid value" warning."""
    return np.errstate(invalid="ignore")


@pytest.mark.parametrize("edges", [False, True])
@pytest.mark.parametrize("timed", [False, True])
def test_fast_text_is_the_careful_text(edges, timed):
    rng = np.random.default_rng(7 + edges + 2 * timed)
    table, sol = _solution(rng, 3000, edges)
    if not timed:
        table = pose_csv.PoseTable(table.given, table.values, None)
    with _edge_values():
        fast, careful = pose_csv._text(table, sol), pose_csv._text_repr(table, sol)
    assert fast == careful
    assert fast.count(b"\n") == len(sol)


def test_one_row_and_large_iteration_counts():
    rng = np.random.default_rng(1)
    table, sol = _solution(rng, 1, True)
    with _edge_values():
        assert pose_csv._text(table, sol) == pose_csv._text_repr(table, sol)
    table, sol = _solution(rng, 50, False)
    many = RPSSolution(sol.q, sol.iterations + pose_csv._MAX_ITERATIONS, sol.residual,
                       sol.status)  # fmt: skip
    assert pose_csv._text(table, many) == pose_csv._text_repr(table, many)

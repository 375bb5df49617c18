"""RPS solver speed: a 100,000-pose trajectory, inverse then forward.

The trajectory: alpha = 0.4 sin(2 pi t), beta = 0.3 sin(2 pi 1.3 t),
xc = 0.095 + 0.01 sin(2 pi 0.7 t), t in [0, 10] s. Forward kinematics takes the rails of the
inverse result. Beside it, in the same run, the baseline: the lab's algorithm, one pose at a
time (12x12 Newton-Raphson on psi, Eq. 13, from the lab's fixed initial guess, tolerance
1e-12, at most 10 iterations), timed on a slice of the same trajectory.
"""

from __future__ import annotations

import os

import numpy as np

from benchmarks._timing import best_of, print_machine
from meii_model.kinematics import rps
from meii_model.kinematics.rps import FORWARD, INVERSE, Status, solve_rps
from meii_model.params import DEFAULT

N_POSES = 100_000
N_BASELINE = 1_000


def trajectory(n: int = N_POSES) -> np.ndarray:
    t = np.linspace(0.0, 10.0, n)
    return np.stack([0.4 * np.sin(2 * np.pi * t), 0.3 * np.sin(2 * np.pi * 1.3 * t),
                     0.095 + 0.01 * np.sin(2 * np.pi * 0.7 * t)], axis=1)  # fmt: skip


def baseline_one_at_a_time(values: np.ndarray, given) -> tuple[np.ndarray, np.ndarray]:
    """The lab's solver: per pose, Newton on the 12 equations psi from a fixed guess."""
    conv = DEFAULT.solver
    guess = np.array([conv.guess_theta] * 3 + [conv.guess_l] * 3 + [0.0, 0.0, 0.0,
                     conv.guess_xc, 0.0, 0.0])  # fmt: skip
    idx = list(rps.selection_indices(given))
    out = np.empty((len(values), 12))
    residual = np.empty(len(values))
    for i, target in enumerate(values):
        q = guess.copy()
        for _ in range(conv.max_iterations):
            psi = np.concatenate([rps.constraints(q)[0], q[idx] - target])
            if np.abs(psi).max() < conv.tolerance:
                break
            q -= np.linalg.solve(rps.psi_jacobian(q, given)[0], psi)
        out[i] = q
        residual[i] = np.abs(rps.constraints(q)[0]).max()
    return out, residual


def _row(label: str, n: int, seconds: float, worst: float, note: str = "") -> str:
    return f"  {label:<44} {n / seconds:>14,.0f} poses/s   worst residual {worst:.1e} m  {note}"


TARGET_INVERSE = 3_000_000  # poses/s
TARGET_FORWARD = 500_000
TARGET_RESIDUAL = 1e-12  # m


def _one_chunk(solve):
    """``solve()`` with the whole batch as one chunk (rps.CHUNK_POSES raised): the baseline
    for the cache-sized chunks."""
    saved = rps.CHUNK_POSES
    rps.CHUNK_POSES = N_POSES
    try:
        return solve()
    finally:
        rps.CHUNK_POSES = saved


def run() -> list[tuple[str, bool]]:
    print_machine()
    poses = trajectory()
    cores = os.cpu_count() or 1
    t_inv, inv = best_of(lambda: solve_rps(poses))
    t_inv1, _ = best_of(lambda: solve_rps(poses, workers=1))
    t_inv_whole, _ = best_of(lambda: _one_chunk(lambda: solve_rps(poses, workers=1)))
    rails = inv.q[:, 3:6]
    t_fwd, fwd = best_of(lambda: solve_rps(rails, given=FORWARD))
    t_fwd1, _ = best_of(lambda: solve_rps(rails, FORWARD, workers=1))
    t_fwd_whole, _ = best_of(lambda: _one_chunk(lambda: solve_rps(rails, FORWARD, workers=1)))
    sl = slice(0, N_POSES, N_POSES // N_BASELINE)
    t_base_inv, (q_bi, r_bi) = best_of(lambda: baseline_one_at_a_time(poses[sl], INVERSE), 1)
    t_base_fwd, (q_bf, r_bf) = best_of(lambda: baseline_one_at_a_time(rails[sl], FORWARD), 1)

    ok_inv = inv.status == Status.OK
    solved = inv.status != Status.UNREACHABLE
    worst_inv = inv.residual[solved].max()
    worst_fwd = np.nanmax(fwd.residual)
    statuses, counts = np.unique(inv.status, return_counts=True)
    summary = {Status(s).name.lower(): int(c) for s, c in zip(statuses, counts, strict=True)}
    print(f"trajectory: {N_POSES:,} poses; inverse statuses {summary}")
    print("(rails outside 0.050..0.133 m are reported per pose, and solved all the same)")
    print("inverse kinematics (alpha, beta, xc given):")
    print(_row(f"meii-model closed form, {cores} threads", N_POSES, t_inv, worst_inv,
               f"target >= {TARGET_INVERSE:,}"))
    print(_row("meii-model closed form, 1 thread", N_POSES, t_inv1, worst_inv))
    print(_row("  the same, one call over the whole batch", N_POSES, t_inv_whole, worst_inv,
               f"(chunks of {rps.CHUNK_POSES:,} stay in cache)"))
    print(_row("baseline: 12x12 Newton, one pose at a time", len(q_bi), t_base_inv, r_bi.max()))
    print("forward kinematics (l1, l2, l3 given):")
    print(_row(f"meii-model Newton on theta, {cores} threads", N_POSES, t_fwd, worst_fwd,
               f"target >= {TARGET_FORWARD:,}; max iterations {fwd.iterations.max()}"))
    print(_row("meii-model Newton on theta, 1 thread", N_POSES, t_fwd1, worst_fwd))
    print(_row("  the same, one call over the whole batch", N_POSES, t_fwd_whole, worst_fwd))
    print(_row("baseline: 12x12 Newton, one pose at a time", len(q_bf), t_base_fwd, r_bf.max()))
    agree = np.abs(fwd.q[ok_inv] - inv.q[ok_inv]).max()
    base_agree = np.nanmax(np.abs(q_bi - inv.q[sl]))
    print(f"  forward vs inverse: max difference {agree:.1e}; baseline vs ours {base_agree:.1e}")
    speed_inv = (t_base_inv / len(q_bi)) / (t_inv / N_POSES)
    speed_fwd = (t_base_fwd / len(q_bf)) / (t_fwd / N_POSES)
    print(f"  speed-up over the baseline: inverse {speed_inv:,.0f}x, forward {speed_fwd:,.0f}x")
    inverse_rate, forward_rate = N_POSES / t_inv, N_POSES / t_fwd
    return [
        (f"inverse >= {TARGET_INVERSE:,} poses/s ({inverse_rate:,.0f})",
         inverse_rate >= TARGET_INVERSE),
        (f"forward >= {TARGET_FORWARD:,} poses/s ({forward_rate:,.0f})",
         forward_rate >= TARGET_FORWARD),
        (f"worst residual <= {TARGET_RESIDUAL:g} m ({max(worst_inv, worst_fwd):.1e})",
         max(worst_inv, worst_fwd) <= TARGET_RESIDUAL),
    ]  # fmt: skip


if __name__ == "__main__":
    run()

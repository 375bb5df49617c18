"""Tables of docs/dynamics.md, generated from the model (``python -m meii_model.dynamics.tables``).

:func:`effective_inertia_table`: the model's effective inertia (M's diagonal in the
anatomical set) at the neutral pose beside Table 2's identified inertias. The table of what
OpenSim's InverseDynamicsTool reports is run by an engine
(:func:`meii_model.engines.opensim_analysis.inverse_dynamics_tool_rows`).

tests/dynamics/test_docs.py holds docs/dynamics.md equal to what these print.
"""

from __future__ import annotations

import numpy as np

from meii_model.dynamics.closed_chain import ACTUATED_COORDINATES, ClosedChainDynamics
from meii_model.params import TABLE2

#: Table 2's rows and the anatomical coordinate each is about.
TABLE2_DIRECTIONS = (("elbow", 0, "elbow_flexion (q6)"), ("forearm", 1, "forearm_pronation (q8)"),
                     ("wrist_flexion", 2, "alpha"), ("wrist_deviation", 3, "beta"))  # fmt: skip


def neutral_anatomical(model) -> np.ndarray:
    """(q6, q8, alpha, beta, xc) of the model's neutral pose."""
    from meii_model.kinematics.serial_map import rps_from_serial

    q = model.default_q
    wrist = rps_from_serial(q[None, 8:17], model.params)[0, [6, 7, 9]]
    return np.concatenate([q[[5, 7]], wrist])


def effective_inertia_table(model) -> str:
    """Markdown: Table 2's inertia, the model's M_ii and 1/(M^-1)_ii at neutral, ratio."""
    dyn = ClosedChainDynamics(model, friction=False)
    mass = dyn.mass_matrix(neutral_anatomical(model), "anatomical")[0]
    held = np.diagonal(mass)
    free = 1.0 / np.diagonal(np.linalg.inv(mass))
    lines = [
        "| Table 2 row | coordinate | Table 2 inertia (kg m^2) | model M_ii (kg m^2) | "
        "model 1/(M^-1)_ii (kg m^2) | Table 2 / M_ii |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for row, k, name in TABLE2_DIRECTIONS:
        paper = TABLE2[row].inertia
        lines.append(f"| {row} | {name} | {paper:.4f} | {held[k]:.5f} | {free[k]:.5f} | "
                     f"{paper / held[k]:.1f} |")  # fmt: skip
    return "\n".join(lines)


def main() -> None:  # pragma: no cover - prints the tables for docs/dynamics.md
    from meii_model.robot.model import build_model

    print(effective_inertia_table(build_model("right")))


__all__ = ["ACTUATED_COORDINATES", "effective_inertia_table", "neutral_anatomical"]

if __name__ == "__main__":  # pragma: no cover
    main()

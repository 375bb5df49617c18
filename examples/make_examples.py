"""Regenerate the example inputs: ``python examples/make_examples.py``.

They are the package's data (``meii_model/files/examples/``, which ``meii-model example``
prints for an installed user); the files of this folder are links to them.

- ``poses.csv``: wrist poses for ``meii-model solve --input``;
- ``trial_encoders.csv``: a 2 s recording at 100 Hz of what the robot's encoders measure
  (elbow, forearm in degrees, the three rails in metres), for ``meii-model motion``. The rails
  come from the closed-form inverse solve of a smooth wrist motion.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meii_model.kinematics.rps import Status, solve_rps

#: Where the examples live: the package data, one file each (examples/ links to them).
DATA = Path(__file__).resolve().parents[1] / "meii_model" / "files" / "examples"


def motion(t: np.ndarray) -> dict[str, np.ndarray]:
    """Elbow, forearm, alpha, beta (deg) and xc (m) of a smooth session."""
    return {
        "elbow": -45 + 20 * np.sin(2 * np.pi * 0.5 * t),
        "forearm": 10 * np.sin(2 * np.pi * 0.5 * t),
        "alpha": 15 * np.sin(2 * np.pi * 1.0 * t),
        "beta": 8 * np.sin(2 * np.pi * 0.7 * t),
        "xc": np.full_like(t, 0.1),
    }


def texts() -> dict[str, str]:
    t = np.round(np.arange(0.0, 2.0, 0.01), 2)
    m = motion(t)
    sol = solve_rps(np.stack([np.radians(m["alpha"]), np.radians(m["beta"]), m["xc"]], axis=1))
    assert np.all(sol.status == Status.OK)
    encoders = ["time,elbow_deg,forearm_deg,l1_m,l2_m,l3_m"]
    encoders += [f"{t[i]:.2f},{m['elbow'][i]:.6f},{m['forearm'][i]:.6f},"
                 f"{sol.q[i, 3]:.9f},{sol.q[i, 4]:.9f},{sol.q[i, 5]:.9f}" for i in range(len(t))]
    poses = ["time,alpha_deg,beta_deg,xc_m"]
    poses += [f"{t[i]:.2f},{m['alpha'][i]:.6f},{m['beta'][i]:.6f},{m['xc'][i]:.4f}"
              for i in range(0, len(t), 10)]  # fmt: skip
    return {"trial_encoders.csv": "\n".join(encoders) + "\n", "poses.csv": "\n".join(poses) + "\n"}


if __name__ == "__main__":
    for name, text in texts().items():
        (DATA / name).write_text(text, encoding="utf-8")
        print(DATA / name)

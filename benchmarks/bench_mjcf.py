"""The MJCF's solver settings: loop gap and cost of the 1 s passive drop, per timestep.

For both arms, the MJCF is written with each candidate (integrator, timestep; the closures,
the locks and the dry friction at two timesteps, ``writers.mjcf.Simulation``) and MuJoCo runs
the 1 s passive drop from the ``neutral`` keyframe. Printed: the worst loop gap, how far the
actuated coordinates pass their stops, and the wall time per simulated second (best of 3),
beside the baseline of the same drop at MuJoCo's defaults (timestep 2 ms, solref 0.02,
solimp 0.9 0.95: what a hand-made MJCF gets), measured in the same run. Target: the chosen
settings (``SIMULATION``) keep the gap <= ``tolerances.DROP_GAP`` / :data:`MARGIN` on both
arms and the example subject, and no cheaper candidate (a longer step) does: the margin
leaves room for other subjects' settings and poses.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from lxml import etree

from benchmarks._timing import best_of, print_machine
from meii_model.engines import mjcf_engine
from meii_model.meshes import committed_mesh_dir
from meii_model.model import build_model
from meii_model.validate import tolerances
from meii_model.writers import mjcf

#: The chosen settings must keep the gap this many times below the bound.
MARGIN = 1.5
EXAMPLE_SUBJECT = Path(__file__).resolve().parents[1] / "examples" / "subject.toml"
CANDIDATES = [
    mjcf.Simulation(timestep=step, integrator=integrator)
    for integrator in ("Euler", "implicitfast")
    for step in (0.0005, 0.001, 0.0015, 0.002, 0.0025, 0.003)
]


def _defaults(data: bytes) -> bytes:
    """The same file with MuJoCo's default soft-constraint settings (the baseline)."""
    root = etree.fromstring(data)
    for el in root.iter("equality", "joint", "tendon"):
        for key in ("solref", "solimp", "solreflimit", "solreffriction", "solimpfriction"):
            el.attrib.pop(key, None)
    root.find("option").set("timestep", "0.002")
    return etree.tostring(root)


def _drop(path: Path):
    engine = mjcf_engine.load(path)
    wall, drop = best_of(lambda: engine.drop(1.0))
    return wall, drop


def _measure(model, folder: Path, data: bytes):
    path = folder / mjcf.FILENAME
    path.write_bytes(data)
    wall, drop = _drop(path)
    over = 0.0
    for c in model.coordinates:
        if c.role == "actuated":
            values = drop.q[:, c.q - 1]
            over = max(over, c.lower - values.min(), values.max() - c.upper)
    return float(np.max(drop.gap)), over, wall


def run():
    print_machine()
    from meii_model.subject import load_subject

    cases = {"right": build_model("right"), "left": build_model("left"),
             "right, examples/subject.toml": build_model("right", load_subject(EXAMPLE_SUBJECT))}
    meeting: dict[str, list] = {arm: [] for arm in cases}
    chosen = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k, (arm, model) in enumerate(cases.items()):
            folder = Path(tmp) / str(k)
            (folder / "meshes").parent.mkdir(parents=True)
            (folder / "meshes").symlink_to(committed_mesh_dir(model.arm))
            base = mjcf.to_bytes(model)
            gap, over, wall = _measure(model, folder, _defaults(base))
            print(f"{arm}: baseline (MuJoCo defaults, 2 ms): gap {gap:.2e} m, past a stop "
                  f"{over:.2e}, {wall * 1e3:.1f} ms per simulated s")  # fmt: skip
            for sim in CANDIDATES:
                gap, over, wall = _measure(model, folder, mjcf.to_bytes(model, sim=sim))
                ok = gap <= tolerances.DROP_GAP / MARGIN
                print(f"{arm}: {sim.integrator:12s} {sim.timestep * 1e3:4.1f} ms: gap {gap:.2e} m,"
                      f" past a stop {over:.2e}, {wall * 1e3:6.1f} ms per simulated s"
                      f"{'' if ok else '  (gap over the bound / margin)'}")  # fmt: skip
                if ok:
                    meeting[arm].append(sim)
                if sim == mjcf.SIMULATION:
                    chosen[arm] = gap
    both = [s for s in CANDIDATES if all(s in m for m in meeting.values())]
    longest = max(s.timestep for s in both) if both else 0.0
    print(f"chosen: {mjcf.SIMULATION.integrator}, {mjcf.SIMULATION.timestep * 1e3:g} ms; the "
          f"longest step meeting bound / {MARGIN:g} everywhere: {longest * 1e3:g} ms")  # fmt: skip
    return [
        (f"the chosen settings keep the loop gap <= {tolerances.DROP_GAP:g} m / {MARGIN:g} on "
         "both arms and the example subject",
         all(g <= tolerances.DROP_GAP / MARGIN for g in chosen.values())
         and len(chosen) == len(cases)),
        ("no candidate with a longer step meets it (the chosen is the cheapest)",
         longest <= mjcf.SIMULATION.timestep + 1e-12),
    ]  # fmt: skip


__all__ = ["CANDIDATES", "MARGIN", "run"]

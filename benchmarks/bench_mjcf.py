"""The MJCF's solver settings: loop gap, stops, accuracy and cost of the 1 s passive drop, per
integrator and timestep.

For both arms, the MJCF is written with each candidate (integrator, timestep; the closures,
the locks and the weld at two timesteps, the stops and the dry friction in direct form,
``writers.mjcf.Simulation``) and MuJoCo runs the 1 s passive drop from the ``neutral``
keyframe. Printed: the worst loop gap, how far the actuated coordinates pass their stops, how
far they are from the same drop at a tenth of the chosen step (RK4: MuJoCo's own converged
answer), and the wall time per simulated second (best of 3), beside the baseline of the same
drop at MuJoCo's defaults (timestep 2 ms, solref 0.02, solimp 0.9 0.95: what a hand-made MJCF
gets), measured in the same run. Target: the chosen settings (``SIMULATION``) keep the gap <=
``tolerances.DROP_GAP`` / :data:`MARGIN`, the stops within ``tolerances.STOP_LENGTH`` /
``STOP_ANGLE``, and the drop within :data:`ACCURACY` of the converged one (a tenth of the
drop comparison's tolerances, so that MuJoCo's own error leaves OpenSim's agreement to the
laws) on both arms, the example subject and extreme passive settings (shoulder abduction
+-86 deg; the cart turned 90 deg with the slide, counterweight and handle at their tops), and
no candidate that meets them everywhere runs faster (wall time within 15%, for the noise of a
shared machine).
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from lxml import etree

from benchmarks._timing import best_of, print_machine
from meii_model.engines import mjcf_engine
from meii_model.robot.meshes import committed_mesh_dir
from meii_model.robot.model import build_model
from meii_model.validate import tolerances
from meii_model.writers import mjcf

#: The chosen settings must keep the gap this many times below the bound.
MARGIN = 1.5
#: How far (m, rad) the chosen step's drop may be from the converged one's: a tenth of
#: ``tolerances.DROP_LENGTH`` and ``DROP_ANGLE``.
ACCURACY = {"prismatic": tolerances.DROP_LENGTH / 10, "revolute": tolerances.DROP_ANGLE / 10}
#: The converged drop: RK4 at this step (a tenth of the chosen one).
REFERENCE_STEP = mjcf.SIMULATION.timestep / 10
EXAMPLE_SUBJECT = Path(__file__).resolve().parents[1] / "examples" / "subject.toml"
#: Wall time allowance when comparing the chosen settings with the fastest that meet the bound.
NOISE = 1.15
_STEPS = {"Euler": (0.0001, 0.00025), "implicitfast": (0.00025,),
          "RK4": (0.0002, 0.00025, 0.000333, 0.0005, 0.002)}
CANDIDATES = [
    mjcf.Simulation(timestep=step, integrator=integrator)
    for integrator, steps in _STEPS.items() for step in steps
] + [mjcf.Simulation(timestep=0.00025, integrator="RK4", solimp=(0.99, 0.9999, 0.0001))]
if mjcf.SIMULATION not in CANDIDATES:
    CANDIDATES.append(mjcf.SIMULATION)


def _defaults(data: bytes) -> bytes:
    """The same file with MuJoCo's default soft-constraint settings (the baseline)."""
    root = etree.fromstring(data)
    for el in root.iter("equality", "joint", "tendon"):
        for key in ("solref", "solimp", "solreflimit", "solimplimit", "solreffriction",
                    "solimpfriction"):
            el.attrib.pop(key, None)
    root.find("option").set("timestep", "0.002")
    return etree.tostring(root)


def _drop(path: Path):
    engine = mjcf_engine.load(path)
    wall, drop = best_of(lambda: engine.drop(1.0), repeats=2)
    return wall, drop


def _measure(model, folder: Path, data: bytes, reference=None):
    """(worst gap (m), worst overshoot past a stop / its slack (1 = the bound), the
    overshoot as text (mm or deg), wall time per simulated second, the worst distance from
    the ``reference`` drop / ACCURACY, as text, and the drop)."""
    path = folder / mjcf.FILENAME
    path.write_bytes(data)
    wall, drop = _drop(path)
    off, off_text = 0.0, ""
    if reference is not None:
        for c in model.coordinates:
            if c.role == "actuated":
                mine = np.interp(reference.time, drop.time, drop.q[:, c.q - 1])
                diff = float(np.max(np.abs(mine - reference.q[:, c.q - 1])))
                diff = diff if np.isfinite(diff) else np.inf
                if diff / ACCURACY[c.kind] > off:
                    off = diff / ACCURACY[c.kind]
                    off_text = (f"{np.degrees(diff):.3f} deg" if c.kind == "revolute"
                                else f"{diff * 1e3:.3f} mm") + f" ({c.name})"  # fmt: skip
    ratio, text = 0.0, "none"
    for c in model.coordinates:
        if c.role == "actuated":
            values = drop.q[:, c.q - 1]
            over = max(c.lower - values.min(), values.max() - c.upper)
            angle = c.kind == "revolute"
            slack = tolerances.STOP_ANGLE if angle else tolerances.STOP_LENGTH
            if over / slack > ratio:
                ratio = over / slack
                text = (f"{np.degrees(over):.2f} deg" if angle else f"{over * 1e3:.2f} mm") + \
                    f" ({c.name})"
    gap = float(np.max(drop.gap)) if drop.warnings == 0 else np.inf
    return gap, ratio, text, wall, off, off_text, drop


def _extreme(subject, **values):
    import dataclasses

    return dataclasses.replace(subject, **values)


def run():
    print_machine()
    from meii_model.robot.subject import load_subject

    example = load_subject(EXAMPLE_SUBJECT)
    cases = {
        "right": build_model("right"),
        "right, examples/subject.toml": build_model("right", example),
        "left, examples/subject.toml": build_model("left", example),
        "right, abduction +86 deg": build_model("right", _extreme(example,
                                                                  shoulder_abduction=1.5)),
        "right, abduction -86 deg": build_model("right", _extreme(example,
                                                                  shoulder_abduction=-1.5)),
        "right, cart 90 deg, tops": build_model("right", _extreme(
            example, cart_rotation=1.57, shoulder_abduction=1.0, slide_height=0.6,
            counterweight=0.15, handle_position=0.05)),
    }  # fmt: skip
    meeting: dict[str, list] = {arm: [] for arm in cases}
    walls: dict = {}
    chosen = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k, (arm, model) in enumerate(cases.items()):
            folder = Path(tmp) / str(k)
            (folder / "meshes").parent.mkdir(parents=True)
            (folder / "meshes").symlink_to(committed_mesh_dir(model.arm))
            base = mjcf.to_bytes(model)
            converged = replace(mjcf.SIMULATION, timestep=REFERENCE_STEP)
            reference = _measure(model, folder, mjcf.to_bytes(model, sim=converged))[-1]
            gap, ratio, text, wall, *_ = _measure(model, folder, _defaults(base))
            print(f"{arm}: baseline (MuJoCo defaults, 2 ms): gap {gap:.2e} m, past a stop "
                  f"{text}, {wall * 1e3:.1f} ms per simulated s")  # fmt: skip
            for k, sim in enumerate(CANDIDATES):
                gap, ratio, text, wall, off, off_text, _ = _measure(
                    model, folder, mjcf.to_bytes(model, sim=sim), reference)
                ok = gap <= tolerances.DROP_GAP / MARGIN and ratio <= 1.0 and off <= 1.0
                label = f"{sim.integrator} {sim.timestep * 1e3:g} ms, solimp {sim.solimp[0]:g}"
                print(f"{arm}: {label:30s}: gap {gap:.2e} m, past a stop {text}, off the "
                      f"converged drop {off_text or 'n/a'}, {wall * 1e3:6.1f} ms per simulated s"
                      f"{'' if ok else '  (over a bound)'}")  # fmt: skip
                if ok:
                    meeting[arm].append(k)
                walls.setdefault(k, []).append(wall)
                if sim == mjcf.SIMULATION:
                    chosen[arm] = ok
    everywhere = [k for k in range(len(CANDIDATES)) if all(k in m for m in meeting.values())]
    cost = {k: float(np.mean(walls[k])) for k in everywhere}
    fastest = min(cost, key=cost.get) if cost else None
    mine = CANDIDATES.index(mjcf.SIMULATION)
    if fastest is not None:
        best = CANDIDATES[fastest]
        print(f"chosen: {mjcf.SIMULATION.integrator}, {mjcf.SIMULATION.timestep * 1e3:g} ms "
              f"({np.mean(walls[mine]) * 1e3:.1f} ms per simulated s); the fastest meeting the "
              f"bounds everywhere: {best.integrator}, {best.timestep * 1e3:g} ms "
              f"({cost[fastest] * 1e3:.1f} ms)")  # fmt: skip
    return [
        (f"the chosen settings keep the loop gap <= {tolerances.DROP_GAP:g} m / {MARGIN:g}, "
         "the stops within their bounds and the drop within a tenth of the comparison's "
         "tolerances of the converged one, on both arms, the example subject and the extremes",
         all(chosen.values()) and len(chosen) == len(cases)),
        (f"no candidate that meets them runs faster (wall within {NOISE:g}x)",
         mine in cost and cost[mine] <= NOISE * min(cost.values())),
    ]  # fmt: skip


__all__ = ["CANDIDATES", "MARGIN", "NOISE", "run"]

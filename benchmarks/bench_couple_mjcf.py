"""The exo on MyoSuite's MyoArm in MuJoCo (``meii-model couple --human myoarm.xml``): how fast
the coupled model runs, beside the exo alone and MyoArm alone measured in the same run; the
loops over 1 s with the muscles inactive and active; the cuffs holding (the human's elbow
following the exo's under the exo's elbow motor), for the cuffs as written (springs on slide
and ball joints) and for soft welds with the bushing's stiffness and damping as MuJoCo's
direct ``solref`` (-stiffness, -damping); and the integrators the timestep was chosen among.

Targets: >= 10x real time; loops within 1e-5 m with every muscle at 0 and at 30 %.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._timing import print_machine

REPO = Path(__file__).resolve().parents[1]
MYOARM = REPO / ".cache" / "human-models" / "myoarm" / "arm" / "myoarm.xml"
SPEED_TARGET = 10.0
LOOP_TARGET = 1e-5
SIMULATED = 2.0  # s of simulation per speed measurement


def _speed(mujoco, model, seconds: float = SIMULATED, repeats: int = 3) -> float:
    """Best of ``repeats``: simulated seconds per wall second, from the first keyframe (or
    the reference configuration), controls 0."""
    data = mujoco.MjData(model)
    best = 0.0
    for _ in range(repeats):
        if model.nkey:
            mujoco.mj_resetDataKeyframe(model, data, 0)
        else:
            mujoco.mj_resetData(model, data)
        steps = int(round(seconds / model.opt.timestep))
        start = time.perf_counter()
        mujoco.mj_step(model, data, nstep=steps)
        best = max(best, seconds / (time.perf_counter() - start))
    return best


def _run(mujoco, model, seconds, muscles=0.0, torque=0.0):
    """(worst loop gap m, exo elbow change, human elbow change rad, warnings)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("neutral").id)
    human = [i for i in range(model.nu) if not model.actuator(i).name.startswith("exo/")]
    data.ctrl[human] = muscles
    data.ctrl[model.actuator("exo/elbow_flexion_motor").id] = torque
    loops = [(model.eq_obj1id[i], model.eq_obj2id[i]) for i in range(model.neq)
             if model.eq(i).name.endswith("_closure")]  # fmt: skip
    exo = model.jnt_qposadr[model.joint("exo/elbow_flexion").id]
    arm = model.jnt_qposadr[model.joint("elbow_flexion").id]
    start = data.qpos[[exo, arm]].copy()
    worst = 0.0
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
        worst = max(worst, *(float(np.linalg.norm(data.site_xpos[a] - data.site_xpos[b]))
                             for a, b in loops))  # fmt: skip
    change = data.qpos[[exo, arm]] - start
    return worst, change[0], change[1], int(sum(w.number for w in data.warning))


def _follow(mujoco, model) -> tuple[float, float]:
    """The human's elbow change over the exo's under 8 N m on the exo's elbow for 0.3 s
    (against a run without), and the exo's change (deg)."""
    _, exo0, arm0, _ = _run(mujoco, model, 0.3)
    _, exo1, arm1, _ = _run(mujoco, model, 0.3, torque=8.0)
    return (arm1 - arm0) / (exo1 - exo0), float(np.degrees(exo1 - exo0))


def soft_weld_model(mujoco, path: Path, model):
    """The coupled file with each cuff a soft weld of the exo's body to the human's: the strap
    body's joints removed, the weld's ``solref`` the bushing's (-stiffness, -damping); written
    beside it (its paths are relative), its ``neutral`` keyframe the same pose."""
    from lxml import etree

    from meii_model.writers._format import fmt_vec

    root = etree.parse(str(path)).getroot()
    for body in root.iter("body"):
        if body.get("name", "").startswith("cuff/"):
            joints = body.findall("joint")
            stiffness, damping = joints[0].get("stiffness"), joints[0].get("damping")
            for joint in joints:
                body.remove(joint)
            weld = root.find(f".//equality/weld[@name='{body.get('name')}']")
            weld.set("solref", f"-{stiffness} -{damping}")
    key = root.find("keyframe/key")
    variant = path.with_name("soft_welds.xml")
    key.getparent().getparent().remove(key.getparent())
    variant.write_bytes(etree.tostring(root))
    welded = mujoco.MjModel.from_xml_path(str(variant))
    qpos = welded.qpos0.copy()
    neutral = model.key("neutral").qpos
    for j in range(welded.njnt):
        size = {0: 7, 1: 4}.get(int(welded.jnt_type[j]), 1)
        own = model.jnt_qposadr[model.joint(welded.joint(j).name).id]
        qpos[welded.jnt_qposadr[j]:welded.jnt_qposadr[j] + size] = neutral[own:own + size]
    etree.SubElement(etree.SubElement(root, "keyframe"), "key", name="neutral",
                     qpos=fmt_vec(qpos))  # fmt: skip
    variant.write_bytes(etree.tostring(root))
    return mujoco.MjModel.from_xml_path(str(variant))


def run() -> list[tuple[str, bool]]:
    print_machine()
    if not MYOARM.is_file():
        raise FileNotFoundError(f"{MYOARM}: run `make human-models`")
    import mujoco

    from meii_model.commands.coupling.assemble_mjcf import COUPLED_MJCF
    from meii_model.commands.coupling.couple import couple

    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        result = couple(MYOARM, "right", out=Path(folder) / "out")
        coupling = time.perf_counter() - start
        path = result.out_dir / COUPLED_MJCF
        model = mujoco.MjModel.from_xml_path(str(path))
        exo = mujoco.MjModel.from_xml_path(str(result.out_dir / "exo" / "meii_exo.xml"))
        human = mujoco.MjModel.from_xml_path(str(MYOARM))
        print(f"  couple MyoArm (in process): {coupling:.2f} s; the coupled model: nv {model.nv},"
              f" {result.report['load_check']['muscles']} muscles, {model.neq} equalities")
        speed = _speed(mujoco, model)
        print(f"  speed, x real time (best of 3, {SIMULATED:g} s each): coupled "
              f"{speed:.1f} (RK4 {model.opt.timestep * 1e3:g} ms); baselines: exo alone "
              f"{_speed(mujoco, exo):.1f} (its own RK4 {exo.opt.timestep * 1e3:g} ms), MyoArm "
              f"alone {_speed(mujoco, human):.1f} (its own Euler {human.opt.timestep * 1e3:g} ms)")
        gaps = {}
        for muscles in (0.0, 0.3, 1.0):
            gaps[muscles], _, _, warnings = _run(mujoco, model, 1.0, muscles)
            print(f"  loops over 1 s, every muscle at {muscles:.0%}: worst gap "
                  f"{gaps[muscles]:.2e} m, {warnings} MuJoCo warnings")
        ratio, degrees = _follow(mujoco, model)
        print(f"  cuffs as springs: human elbow / exo elbow under 8 N m = {ratio:.3f} "
              f"(exo moved {degrees:.1f} deg in 0.3 s)")
        welded = soft_weld_model(mujoco, path, model)
        ratio_weld, degrees_weld = _follow(mujoco, welded)
        gap_weld, _, _, _ = _run(mujoco, welded, 1.0, 0.3)
        print(f"  cuffs as soft welds (solref -K -B): human elbow / exo elbow = "
              f"{ratio_weld:.3f} (exo moved {degrees_weld:.1f} deg); loops at 30 % "
              f"{gap_weld:.2e} m; {_speed(mujoco, welded):.1f}x real time")
        for name, integrator, step in (("RK4 2 ms", "mjINT_RK4", 0.002),
                                       ("implicitfast 2 ms", "mjINT_IMPLICITFAST", 0.002),
                                       ("Euler 2 ms", "mjINT_EULER", 0.002)):  # fmt: skip
            other = mujoco.MjModel.from_xml_path(str(path))
            other.opt.integrator = getattr(mujoco.mjtIntegrator, integrator)
            other.opt.timestep = step
            gap, _, _, _ = _run(mujoco, other, 1.0, 0.3)
            print(f"  {name}: {_speed(mujoco, other):.1f}x real time, loops at 30 % "
                  f"{gap:.2e} m")
    return [
        (f"coupled MyoArm >= {SPEED_TARGET:g}x real time ({speed:.1f}x)", speed >= SPEED_TARGET),
        (f"loops within {LOOP_TARGET:g} m over 1 s, muscles at 0 and 30 % ({gaps[0.0]:.1e}, "
         f"{gaps[0.3]:.1e} m)", max(gaps[0.0], gaps[0.3]) < LOOP_TARGET),
    ]

"""The wrist's loop closures in every format, at every configuration.

- Reference kinematics: the bearing centres B_2, B_3 (origins of frames 10, 11) lie where the
  ring's bearing triangle puts them, ``B_1 + 5R13 (13b_i - 13b_1)`` (B_1 the origin of frame
  12), which is where the model anchors its closure points (docs/kinematics.md, Precision);
  and the ring centre (frame 13's origin, hung from B_1 through ``12_13T``) lies within the
  4.5e-10 m of errata 11 of the RPS solution's (xc, yc, zc): a7, a8 carry 9 digits.
- URDF and expanded xacro, in each engine: the closure frame links the manifest lists
  (``rail<i>_tip`` on the rail, ``wrist_ring_b<i>`` on the ring) coincide.
- OpenSim: ``State.getQErr()`` of the PointConstraints at each configuration, and of the
  default pose ``initSystem`` assembled (with the file's locks).
- MJCF in MuJoCo: the closure sites coincide at every configuration; MuJoCo's own residual of
  every ``connect`` (``efc_pos`` after ``mj_forward``) at every configuration, and of every
  equality (closures and locks) at the ``neutral`` keyframe.
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.serial import LINK_FRAME, ring_attachment_points
from meii_model.kinematics.serial_map import rps_from_serial
from meii_model.params import DEFAULT
from meii_model.robot.model import MIRROR
from meii_model.validate import tolerances
from meii_model.validate.context import REFERENCE, Context
from meii_model.validate.report import CheckResult, Failure

GROUP = "closures"
OPENSIM = "osim/opensim"
#: The rails; B_2 and B_3 must meet the ring, B_1 carries it.
RAILS = ("rail1", "rail2", "rail3")


def _q(ctx: Context, k: int) -> tuple[float, ...]:
    return tuple(map(float, ctx.q[k]))


def _result(ctx, name, file, distances: dict[str, np.ndarray], describe, extra=()):
    """One row from closure name -> (N,) distances; ``describe(name)`` names the element."""
    failures, details, worst = list(extra), {}, 0.0
    for closure, d in distances.items():
        d = np.where(np.isnan(d), np.inf, d)
        k = int(np.argmax(d))
        details[closure] = {"worst": float(d[k]), "configuration": k}
        worst = max(worst, float(d[k]))
        if d[k] > tolerances.CLOSURE:
            count = int(np.sum(d > tolerances.CLOSURE))
            failures.append(Failure(
                file=file, element=f"closure {closure}",
                message=f"{describe(closure)} open by {d[k]:.3e} m > {tolerances.CLOSURE:g} m "
                f"in {count} of {len(d)} configurations; the worst",
                configuration=k, q=_q(ctx, k),
            ))  # fmt: skip
    return CheckResult(name, GROUP, worst, tolerances.CLOSURE, "m", tuple(failures), details)


def reference_closures(ctx: Context) -> list[CheckResult]:
    """The bearing triangle and the ring centre in the reference kinematics."""
    poses = ctx.link_poses[REFERENCE]
    mirror = MIRROR if ctx.arm == "left" else np.eye(3)  # body-frame vectors of the left arm
    ring = ring_attachment_points(DEFAULT.kin) @ mirror
    ring_pose, bearing1 = poses[LINK_FRAME["wrist_ring"]], poses[LINK_FRAME["bearing_housing1"]]
    distances = {}
    for i, rail in enumerate(RAILS[1:], start=1):
        point = bearing1[:, :3, 3] + ring_pose[:, :3, :3] @ (ring[i] - ring[0])
        distances[f"{rail}_ring_closure"] = np.linalg.norm(
            poses[LINK_FRAME[rail]][:, :3, 3] - point, axis=-1
        )
    triangle = _result(
        ctx, "closures: reference", "reference kinematics", distances,
        lambda name: f"reference kinematics: {name} (B_i vs B_1 + 5R13 (13b_i - 13b_1))",
    )  # fmt: skip
    centre_5 = rps_from_serial(ctx.q[:, 8:17])[:, 9:12] @ mirror  # (xc, yc, zc) in frame 5
    wrist_base = poses[LINK_FRAME["wrist_base"]]
    centre = np.einsum("nij,nj->ni", wrist_base[:, :3, :3], centre_5) + wrist_base[:, :3, 3]
    offset = {"ring centre": np.linalg.norm(ring_pose[:, :3, 3] - centre, axis=-1)}
    residue = _result(
        ctx, "closures: reference ring centre vs RPS (errata 11)", "reference kinematics",
        offset, lambda name: "reference kinematics: frame 13's origin vs the RPS (xc, yc, zc)",
    )  # fmt: skip
    return [triangle, residue]


def urdf_closures(ctx: Context, key: str) -> CheckResult:
    """The closure frame links of one URDF source (the closure sites of the MJCF)."""
    source, poses = ctx.sources[key], ctx.link_poses[key]
    distances, missing = {}, []
    links = {}
    field = "mjcf_sites" if key.startswith("mjcf/") else "urdf_links"
    for closure in ctx.manifest["closures"]:
        tip, ring = closure.get(field, closure["urdf_links"])
        links[closure["name"]] = (tip, ring)
        absent = [link for link in (tip, ring) if link not in poses]
        if absent:
            missing.append(Failure(
                file=source.file, element=f"closure {closure['name']}",
                message=f"{source.label}: closure {closure['name']}: no link "
                f"{', '.join(absent)}",
            ))  # fmt: skip
            continue
        distances[closure["name"]] = np.linalg.norm(
            poses[tip][:, :3, 3] - poses[ring][:, :3, 3], axis=-1
        )
    return _result(
        ctx, f"closures: {key}", source.file, distances,
        lambda name: f"{source.label}: {name} (links {links[name][0]} and {links[name][1]})",
        missing,
    )  # fmt: skip


#: getQErr entries per constraint: a PointConstraint's point gap (m); a WeldConstraint's
#: (the wrist body's) three rotation errors (rad) and point gap (m).
QERR_SIZE = {"PointConstraint": 3, "WeldConstraint": 6}


def _constraints(engine) -> list[tuple[str, str]]:
    cs = engine.model.getConstraintSet()
    return [(cs.get(i).getName(), cs.get(i).getConcreteClassName()) for i in range(cs.getSize())]


def opensim_closures(ctx: Context) -> list[CheckResult]:
    """getQErr of the PointConstraints (and the wrist body's weld: its largest rotation or
    position error) at every configuration and at the default pose."""
    engine, source = ctx.engines[OPENSIM], ctx.sources[OPENSIM]
    constraints = _constraints(engine)
    names = [name for name, _ in constraints]
    qerr = ctx.timed("opensim getQErr", lambda: engine.constraint_errors(ctx.q))
    extra, distances = [], {}
    sizes = [QERR_SIZE.get(kind, 0) for _, kind in constraints]
    if qerr.shape[1] != sum(sizes) or 0 in sizes:
        extra.append(Failure(
            file=source.file, element="ConstraintSet",
            message=f"{source.file}: getQErr has {qerr.shape[1]} entries for {len(names)} "
            "constraints; expected 3 per PointConstraint and 6 per WeldConstraint",
        ))  # fmt: skip
    else:
        start = 0
        for (name, kind), size in zip(constraints, sizes, strict=True):
            block = qerr[:, start : start + size]
            start += size
            distances[name] = (np.linalg.norm(block, axis=-1) if kind == "PointConstraint"
                               else np.max(np.abs(block), axis=-1))  # fmt: skip
    for closure in ctx.manifest["closures"]:
        if closure["osim_constraint"] not in names:
            extra.append(Failure(
                file=source.file, element=f"constraint {closure['osim_constraint']}",
                message=f"{source.file}: no constraint {closure['osim_constraint']!r} "
                f"(closure {closure['name']}); the file has {', '.join(names) or 'none'}",
            ))  # fmt: skip
    moving = _result(
        ctx, f"closures: {OPENSIM} getQErr", source.file, distances,
        lambda name: f"{source.file} [opensim]: constraint {name} (getQErr)", extra,
    )  # fmt: skip
    default = np.abs(np.asarray(engine.default_constraint_errors, dtype=float))
    worst = float(np.max(default, initial=0.0))
    failures = ()
    if not worst <= tolerances.CLOSURE:
        failures = (Failure(
            file=source.file, element="default pose",
            message=f"{source.file} [opensim]: the default pose (initSystem, the file's locks) "
            f"violates its constraints by {worst:.3e} > {tolerances.CLOSURE:g} (getQErr "
            f"{np.array2string(default, precision=3)})",
        ),)  # fmt: skip
    initial = CheckResult(
        f"closures: {OPENSIM} default pose", GROUP, worst, tolerances.CLOSURE, "m", failures,
        {"qerr": default},
    )  # fmt: skip
    return [moving, initial]


MJCF = "mjcf/mujoco"


def mjcf_residuals(ctx: Context) -> list[CheckResult]:
    """MuJoCo's residual of the closures at every configuration (the locks are not
    satisfied there: the samples vary the passive settings) and of every equality at the
    ``neutral`` keyframe."""
    engine, source = ctx.engines[MJCF], ctx.sources[MJCF]
    names = {c.get("mjcf_equality", c["name"]) for c in ctx.manifest["closures"]}
    residuals = engine.equality_residuals(ctx.q)
    missing = [Failure(source.file, f"equality {name}", f"{source.file}: no equality "
                       f"{name!r} (a loop closure)") for name in sorted(names - set(residuals))]
    moving = _result(
        ctx, f"closures: {MJCF} equality residuals", source.file,
        {name: residuals[name] for name in sorted(names & set(residuals))},
        lambda name: f"{source.file} [mujoco]: connect {name} (efc_pos)", missing,
    )  # fmt: skip
    neutral = engine.equality_residuals(None)
    worst_name = max(neutral, key=lambda n: float(neutral[n][0]), default=None)
    worst = float(neutral[worst_name][0]) if worst_name else 0.0
    failures = ()
    if not worst <= tolerances.CLOSURE:
        failures = (Failure(source.file, f"equality {worst_name}",
                            f"{source.file} [mujoco]: at the neutral keyframe, equality "
                            f"{worst_name} is violated by {worst:.3e} > {tolerances.CLOSURE:g}"),)
    keyframe = CheckResult(f"closures: {MJCF} neutral keyframe (closures and locks)", GROUP,
                           worst, tolerances.CLOSURE, "m", failures,
                           {n: float(v[0]) for n, v in neutral.items()})  # fmt: skip
    return [moving, keyframe]


def run(ctx: Context) -> list[CheckResult]:
    results = []
    if REFERENCE in ctx.link_poses:
        results.extend(reference_closures(ctx))
    for key in ctx.link_poses:
        if key.startswith(("urdf/", "xacro/", "mjcf/")) and key in ctx.sources:
            results.append(urdf_closures(ctx, key))
    if MJCF in ctx.engines:
        results.extend(mjcf_residuals(ctx))
    if OPENSIM in ctx.engines:
        results.extend(opensim_closures(ctx))
    return results


__all__ = ["opensim_closures", "reference_closures", "run", "urdf_closures"]

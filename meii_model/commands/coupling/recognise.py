"""Finding the arm in a model's joint graph: elbow, pronation/supination, wrist.

Engine-neutral: the readers (:mod:`.human` for OpenSim, :mod:`.human_mjcf` for MuJoCo) give a
:class:`JointGraph` - every coordinate with the parent and child bodies of its joint, whether
it rotates, and its axis in the ground frame (measured; None until measured) - and
:func:`find_arm` returns the four coordinates and the side.

- **By name**: a coordinate's name is split into words (``_``, ``-``, ``.``, spaces,
  camelCase); a side word (``r``/``right``/``l``/``left`` at either end) gives its side, and
  the rest is matched against the name families of :data:`NAME_PATTERNS` (Rajagopal/Hamner/
  Pose2Sim ``elbow_flex_r``, MoBL-ARMS/MyoArm ``elbow_flexion``/``pro_sup``/``flexion``/
  ``deviation``, and the usual variants: ``r_elbow_flexion``, ``ElbowFlexionL``,
  ``pronation_supination``, ``radial_deviation``...).
- **By the graph**: the four must lie on one path from the base to the tip in the order
  elbow, pro/sup, wrist (the two wrist coordinates in one joint or one after the other).
  Their parent may be any body, ground included.
- **By axes**, for the roles no name gives: pro/sup is a rotation whose axis runs along the
  forearm, from the elbow axis to the wrist centre (:data:`FOREARM_LENGTH`); the elbow is the
  nearest rotation above it whose axis crosses it at a right angle (within
  :data:`CROSSING`); the wrist is the first two rotations below it whose axes cross each other
  and the forearm's; of the two, flexion is the one with the larger range.
- **Side**: from the names' side word; for unsided names from the arm's handedness, the sign
  of ``p . d`` with ``p`` the pro/sup axis (pronation positive) and ``d`` the forearm's distal
  direction (elbow centre to wrist centre): a right forearm pronates about its proximal
  direction (negative), its mirror image about its distal one (an axis is a pseudovector:
  mirroring flips it against the true vector ``d``).

A model with no forearm (no elbow followed by a pronation/supination) or no wrist beyond it
is refused in one line naming what is missing.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from meii_model.commands.coupling.geometry import Axis, line_distance
from meii_model.commands.coupling.options import ROLES
from meii_model.errors import InputError

SIDE_WORDS = {"r": "right", "right": "right", "l": "left", "left": "left"}
#: role -> regular expressions on the name's words joined by "_" (side word removed).
NAME_PATTERNS: dict[str, tuple[str, ...]] = {
    "elbow": (r"elbow(_flex(ion)?(_extension)?|_fe)?", r"(flex(ion)?_)?elbow(_flex(ion)?)?",
              r"humeroulnar(_flex(ion)?)?", r"elb(_flex(ion)?)?"),
    "pro_sup": (r"pro_?sup(ination)?", r"sup_?pro(nation)?", r"pronation(_supination)?",
                r"supination(_pronation)?", r"(forearm|radioulnar|radius)_(rot(ation)?|pro_?sup|"
                r"pronation|supination)", r"radioulnar", r"prosup"),
    "wrist_flexion": (r"(wrist|wr|radiocarpal)_?(flex(ion)?(_extension)?|fe|flx)",
                      r"flex(ion)?(_extension)?_wrist", r"flexion"),
    "wrist_deviation": (r"(wrist|wr|radiocarpal)_?(dev(iation)?|rud|radial_ulnar(_deviation)?|"
                        r"ulnar_radial(_deviation)?|abd(uction)?|add(uction)?)",
                        r"(radial|ulnar)(_deviation|_dev)", r"dev(iation)?_wrist", r"deviation"),
}  # fmt: skip
DESCRIPTION = {
    "elbow": "elbow flexion", "pro_sup": "pronation/supination",
    "wrist_flexion": "wrist flexion", "wrist_deviation": "wrist deviation",
}  # fmt: skip
#: Axes that cross "at a right angle" are at least this far from parallel (deg), and their
#: lines at most :data:`CROSSING` apart (m).
RIGHT_ANGLE_DEG = 45.0
CROSSING = 0.05
#: Forearm length (elbow centre to wrist centre) an arm found by its axes has (m).
FOREARM_LENGTH = (0.08, 0.6)


@dataclass(frozen=True)
class GraphCoordinate:
    """A coordinate of a model: its joint's parent and child bodies, its kind, its range
    (rad), its place in the joint and, once measured, its axis in ground (positive sense)."""

    name: str
    joint: str
    parent: str
    child: str
    index: int
    rotational: bool
    lower: float
    upper: float
    dependent: bool = False  # driven by a constraint of the model (a coupler)


@dataclass
class JointGraph:
    """The coordinates of a model and the parent of every body (the base's parent: None)."""

    coordinates: list[GraphCoordinate]
    parents: dict[str, str]  # body -> parent body
    axes: dict[str, Axis] = field(default_factory=dict)  # coordinate -> axis, when measured

    def depth(self, body: str) -> int:
        depth = 0
        while body in self.parents:
            body, depth = self.parents[body], depth + 1
        return depth

    def above(self, body: str, other: str) -> bool:
        """Whether ``body`` is ``other`` or one of its ancestors."""
        while True:
            if body == other:
                return True
            if other not in self.parents:
                return False
            other = self.parents[other]

    def by_name(self, name: str) -> GraphCoordinate:
        return next(c for c in self.coordinates if c.name == name)


@dataclass(frozen=True)
class FoundArm:
    family: str  # how it was found: "by name", "by name and axes", "by axes"
    side: str | None  # from the names; None when they carry no side
    roles: dict[str, str]  # role -> coordinate name


def words(name: str) -> list[str]:
    """A name's words, lower case: ``ElbowFlexion_R`` -> elbow, flexion, r."""
    spaced = re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", "_", name)
    return [w for w in re.split(r"[_\-.\s]+", spaced.lower()) if w]


def name_side(name: str) -> tuple[str, str | None]:
    """(the name's words without a side word at either end, joined by "_"; the side)."""
    parts = words(name)
    side = None
    if len(parts) > 1 and parts[-1] in SIDE_WORDS:
        side = SIDE_WORDS[parts.pop()]
    elif len(parts) > 1 and parts[0] in SIDE_WORDS:
        side = SIDE_WORDS[parts.pop(0)]
    return "_".join(parts), side


def name_role(name: str) -> tuple[str | None, str | None]:
    """(the role whose name family matches, or None; the name's side, or None)."""
    stem, side = name_side(name)
    for role, patterns in NAME_PATTERNS.items():
        if any(re.fullmatch(p, stem) for p in patterns):
            return role, side
    return None, side


def _chain_ok(graph: JointGraph, roles: dict[str, GraphCoordinate]) -> bool:
    """elbow -> pro/sup -> wrist on one path (wrist coordinates in one joint or in a row)."""
    e, p = roles["elbow"], roles["pro_sup"]
    wf, wd = roles["wrist_flexion"], roles["wrist_deviation"]
    if len({e.name, p.name, wf.name, wd.name}) < 4:
        return False
    if e.joint == p.joint or not graph.above(e.child, p.parent):
        return False
    for w in (wf, wd):
        if w.joint == p.joint or not graph.above(p.child, w.parent):
            return False
    return wf.joint == wd.joint or graph.above(wf.child, wd.parent) or \
        graph.above(wd.child, wf.parent)  # fmt: skip


def _perpendicular(a: Axis, b: Axis) -> bool:
    return abs(float(a.direction @ b.direction)) <= math.cos(math.radians(RIGHT_ANGLE_DEG))


def _crossing(a: Axis, b: Axis) -> bool:
    return _perpendicular(a, b) and line_distance(a, b) <= CROSSING


def handedness(axes: dict[str, Axis]) -> float:
    """``p . d``: negative for a right arm (module text)."""
    elbow = axes["elbow"].closest_point(axes["pro_sup"])
    wrist = axes["wrist_flexion"].closest_point(axes["wrist_deviation"])
    d = wrist - elbow
    return float(axes["pro_sup"].direction @ d) / float(np.linalg.norm(d))


def axis_side(axes: dict[str, Axis]) -> str:
    return "right" if handedness(axes) < 0 else "left"


def _wrist_pairs(graph: JointGraph, p: GraphCoordinate, fixed: dict[str, GraphCoordinate]):
    """(flexion, deviation) candidates below ``p``: the nearest two rotations whose axes cross
    each other and the forearm's, flexion the one with the larger range (or as named)."""
    axes = graph.axes
    below = sorted((c for c in graph.coordinates if c.rotational and not c.dependent
                    and c.joint != p.joint and graph.above(p.child, c.parent)
                    and c.name in axes and _perpendicular(axes[c.name], axes[p.name])),
                   key=lambda c: (graph.depth(c.child), c.index))  # fmt: skip
    for i, one in enumerate(below):
        for two in below[i + 1:]:
            if not _crossing(axes[one.name], axes[two.name]):
                continue
            pair = sorted((one, two), key=lambda c: c.upper - c.lower, reverse=True)
            flexion, deviation = fixed.get("wrist_flexion"), fixed.get("wrist_deviation")
            if flexion is not None and flexion.name in (one.name, two.name):
                pair = [flexion, two if one.name == flexion.name else one]
            elif deviation is not None and deviation.name in (one.name, two.name):
                pair = [two if one.name == deviation.name else one, deviation]
            yield pair[0], pair[1]


def _by_axes(graph: JointGraph, fixed: dict[str, GraphCoordinate]):
    """Every completion of ``fixed`` (role -> coordinate found by name) by the axes, pro/sup
    candidates in tree order (the named one alone when it is named)."""
    axes = graph.axes
    candidates = [fixed["pro_sup"]] if "pro_sup" in fixed else [
        c for c in sorted(graph.coordinates, key=lambda c: graph.depth(c.child))
        if c.rotational and not c.dependent and c.name in axes]  # fmt: skip
    for p in candidates:
        above = sorted((c for c in graph.coordinates if c.rotational and not c.dependent
                        and c.joint != p.joint and graph.above(c.child, p.parent)
                        and c.name in axes and _crossing(axes[c.name], axes[p.name])),
                       key=lambda c: (graph.depth(c.child), c.index),
                       reverse=True)  # fmt: skip
        elbows = [fixed["elbow"]] if "elbow" in fixed else above[:1]
        for e in elbows:
            for wf, wd in _wrist_pairs(graph, p, fixed):
                roles = {"elbow": e, "pro_sup": p, "wrist_flexion": wf, "wrist_deviation": wd}
                if any(fixed.get(r, c).name != c.name for r, c in roles.items()):
                    continue
                if _forearm_ok({r: axes[c.name] for r, c in roles.items()}):
                    yield roles


def _forearm_ok(found: dict[str, Axis]) -> bool:
    """The wrist centre lies on the pro/sup axis, a forearm's length from the elbow's."""
    elbow = found["elbow"].closest_point(found["pro_sup"])
    wrist = found["wrist_flexion"].closest_point(found["wrist_deviation"])
    length = float(np.linalg.norm(wrist - elbow))
    along = found["pro_sup"]
    offset = float(np.linalg.norm(np.cross(wrist - along.point, along.direction)))
    return FOREARM_LENGTH[0] <= length <= FOREARM_LENGTH[1] and offset <= CROSSING


def named(graph: JointGraph, side: str) -> tuple[dict[str, list[GraphCoordinate]], set[str]]:
    """role -> the coordinates whose names match it, on ``side`` or unsided (sided first);
    and the sides the matching names carry."""
    out: dict[str, list[GraphCoordinate]] = {role: [] for role in ROLES}
    sides = set()
    for c in graph.coordinates:
        if not c.rotational or c.dependent:
            continue
        role, own = name_role(c.name)
        if role is None:
            continue
        if own is not None:
            sides.add(own)
        if own in (side, None):
            out[role].append(c)
    for role in ROLES:
        out[role].sort(key=lambda c: name_side(c.name)[1] is None)
    return out, sides


def by_names(graph: JointGraph, candidates: dict[str, list[GraphCoordinate]]):
    """The first combination of named coordinates on one path, or None."""
    if not all(candidates.values()):
        return None
    for e in candidates["elbow"]:
        for p in candidates["pro_sup"]:
            for wf in candidates["wrist_flexion"]:
                for wd in candidates["wrist_deviation"]:
                    roles = {"elbow": e, "pro_sup": p, "wrist_flexion": wf,
                             "wrist_deviation": wd}  # fmt: skip
                    if _chain_ok(graph, roles):
                        return roles
    return None


def refuse_missing(source: str, side: str, found: dict[str, GraphCoordinate]) -> InputError:
    """The one-line refusal naming what the model lacks."""
    if "elbow" not in found or "pro_sup" not in found:
        missing = [DESCRIPTION[r] for r in ("elbow", "pro_sup") if r not in found]
        return InputError(
            f"{source}: no {side} forearm: no {' and no '.join(missing)} coordinate (by name or "
            "by axes: an elbow hinge followed by a rotation along the forearm); give the names "
            "in [coordinates] of a --coupling file"
        )
    missing = [DESCRIPTION[r] for r in ("wrist_flexion", "wrist_deviation") if r not in found]
    return InputError(
        f"{source}: no {side} wrist: no {' and no '.join(missing)} coordinate beyond "
        f"{found['pro_sup'].name!r} (by name or by axes); give the names in [coordinates] of a "
        "--coupling file"
    )


def find_arm(graph: JointGraph, side: str, source: str, measure=None) -> FoundArm:
    """The ``side`` arm of ``graph`` (module text). ``measure``: a callable that fills
    ``graph.axes`` when they are needed and absent (it may be costly: by name, none are).
    An arm found by unsided names has ``side`` None: the caller checks its handedness."""
    candidates, sides = named(graph, side)
    roles = by_names(graph, candidates)
    if roles is not None:
        sided = any(name_side(c.name)[1] for c in roles.values())
        if sided or not graph.axes or axis_side(
                {r: graph.axes[c.name] for r, c in roles.items()}) == side:  # fmt: skip
            return FoundArm("by name", side if sided else None,
                            {r: c.name for r, c in roles.items()})  # fmt: skip
    if measure is not None and not graph.axes:
        measure(graph)
    fixed = {r: cs[0] for r, cs in candidates.items() if len(cs) == 1}
    other_side = None
    for attempt in ([fixed, {}] if fixed else [{}]):
        for roles in _by_axes(graph, attempt) if graph.axes else ():
            found_side = axis_side({r: graph.axes[c.name] for r, c in roles.items()})
            if found_side == side:
                family = "by name and axes" if attempt else "by axes"
                return FoundArm(family, None, {r: c.name for r, c in roles.items()})
            other_side = found_side
    other = sides - {side}
    if other_side or (other and not any(candidates.values())):
        found_side = other_side or other.pop()
        raise InputError(f"{source}: no {side} arm (the model has a {found_side} arm); "
                         f"use --side {found_side}")  # fmt: skip
    raise refuse_missing(source, side, _partial(graph, candidates))


def _partial(graph: JointGraph, candidates) -> dict[str, GraphCoordinate]:
    """What the model has of the arm by name, for the refusal (on one path)."""
    found = {r: cs[0] for r, cs in candidates.items() if cs}
    if "elbow" in found and "pro_sup" in found and not graph.above(found["elbow"].child,
                                                                   found["pro_sup"].parent):
        found.pop("pro_sup")
    return found

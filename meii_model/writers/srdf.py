"""SRDF writer: the semantics URDF cannot hold, for MoveIt and Pinocchio.

- ``group`` ``arm``: the 18 coordinate joints (a joint list: a chain world -> handle would
  leave out the counterweight and rails 2 and 3, which the neutral state must set).
- ``group_state`` ``subject_neutral``: every coordinate at ``model.default_q``, i.e. the
  subject's passive settings and the neutral pose with the wrist solved (Pinocchio:
  ``loadReferenceConfigurations``).
- ``passive_joint`` for the passive coordinates q1-q5, q7, q18 (subject settings, locked
  in use); the dependent q9-q11, q15-q17 are set by the wrist's loop closure (a comment).
- ``disable_collisions`` reason ``Adjacent`` for every pair of links joined by a joint; for
  each loop closure, the rail and the ring joined by its spherical bearing and the two closure
  frame links, which coincide; and for links with geometry on rigid bodies (links joined by
  fixed joints: bearing housing 1 and the ring) that one joint or one closure joins, across
  links without geometry (rail 1 with bearing housing 1 and the ring, through the bearing's
  helper links; rails 2 and 3 with bearing housing 1, rigid with the ring they hold).
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from meii_model.kinematics.serial import DEPENDENT, FIXED, PASSIVE
from meii_model.robot.model import RobotModel
from meii_model.writers import urdf
from meii_model.writers._format import WriteOptions, fmt, write_file, xml_bytes

FILENAME = "meii_exo.srdf"
USES_MESHES = False
GROUP = "arm"
NEUTRAL_STATE = "subject_neutral"
ADJACENT = "Adjacent"
DEFAULT = "Default"


def _links(model: RobotModel) -> list[str]:
    frames = [f for c in model.closures for f in (c.frame_1, c.frame_2)]
    return [b.name for b in model.bodies] + frames


def _fixed_edges(model: RobotModel) -> list[tuple[str, str]]:
    edges = [(j.parent, j.child) for j in model.joints if j.kind == FIXED]
    for c in model.closures:
        edges += [(c.body_1, c.frame_1), (c.body_2, c.frame_2)]
    return edges


def rigid_bodies(model: RobotModel) -> dict[str, frozenset[str]]:
    """Each link's rigid body: the links joined to it by fixed joints (ring and housing 1)."""
    body = {link: frozenset([link]) for link in _links(model)}
    for a, b in _fixed_edges(model):
        merged = body[a] | body[b]
        body.update(dict.fromkeys(merged, merged))
    return body


def _touching_bodies(model: RobotModel) -> set[frozenset[frozenset[str]]]:
    """Pairs of rigid bodies with geometry joined by one joint or one loop closure, across
    bodies without geometry (the cart and bearing helper links)."""
    body = rigid_bodies(model)
    has_geometry = {b.name for b in model.bodies if b.collision_mesh is not None}
    solid = {group for group in body.values() if group & has_geometry}
    neighbours: dict[frozenset[str], set[frozenset[str]]] = {}
    moving = [(j.parent, j.child) for j in model.joints if j.kind != FIXED]
    for a, b in moving + [(c.body_1, c.body_2) for c in model.closures]:
        neighbours.setdefault(body[a], set()).add(body[b])
        neighbours.setdefault(body[b], set()).add(body[a])
    pairs = set()
    for start in solid:
        seen, stack = {start}, list(neighbours.get(start, ()))
        while stack:
            group = stack.pop()
            if group in seen:
                continue
            seen.add(group)
            if group in solid:
                pairs.add(frozenset([start, group]))
            else:
                stack.extend(neighbours.get(group, ()))
    return pairs


def adjacent_pairs(model: RobotModel) -> list[tuple[str, str]]:
    """Pairs of links that touch by construction, each once: every joint's parent and child,
    every closure's bodies and frames, and links with geometry on touching rigid bodies."""
    pairs = [(j.parent, j.child) for j in model.joints]
    for c in model.closures:
        pairs += [(c.body_1, c.frame_1), (c.body_2, c.frame_2), (c.body_1, c.body_2)]
        pairs.append((c.frame_1, c.frame_2))
    order = {link: i for i, link in enumerate(_links(model))}
    has_geometry = {b.name for b in model.bodies if b.collision_mesh is not None}
    extra = set()
    for a_body, b_body in (tuple(p) for p in _touching_bodies(model)):
        for a in a_body & has_geometry:
            for b in b_body & has_geometry:
                extra.add(tuple(sorted((a, b), key=order.__getitem__)))
    pairs += sorted(extra, key=lambda p: (order[p[0]], order[p[1]]))
    unique: dict[frozenset[str], tuple[str, str]] = {}
    for pair in pairs:
        unique.setdefault(frozenset(pair), pair)
    return list(unique.values())


def to_element(model: RobotModel, options: WriteOptions | None = None) -> etree._Element:
    """The ``<robot>`` element of the SRDF (``options`` unused: an SRDF holds no meshes)."""
    del options
    root = etree.Element("robot", name=model.robot_name)
    group = etree.SubElement(root, "group", name=GROUP)
    for c in model.coordinates:
        etree.SubElement(group, "joint", name=c.name)

    root.append(etree.Comment(" The subject's settings and the neutral pose (rad, m) "))
    state = etree.SubElement(root, "group_state", name=NEUTRAL_STATE, group=GROUP)
    for c in model.coordinates:
        etree.SubElement(state, "joint", name=c.name, value=fmt(c.default))

    root.append(etree.Comment(" Passive: set for the subject and locked in use "))
    for c in model.coordinates:
        if c.role == PASSIVE:
            etree.SubElement(root, "passive_joint", name=c.name)
    dependent = ", ".join(c.name for c in model.coordinates if c.role == DEPENDENT)
    root.append(
        etree.Comment(
            f" Dependent, not actuated either: {dependent} are set by the wrist's loop"
            f" closure (the 3-RPS mechanism solved for the rails, Section 2.2) "
        )
    )
    root.append(etree.Comment(" Links that touch by construction; closures join rail and ring "))
    for link_1, link_2 in adjacent_pairs(model):
        etree.SubElement(root, "disable_collisions", link1=link_1, link2=link_2, reason=ADJACENT)
    root.append(etree.Comment(" Hulls that overlap by design: convex hulls fill the forearm ring"
                              " and the forearm, through which the rails and the ring move "))
    for link_1, link_2 in model.designed_contacts:
        etree.SubElement(root, "disable_collisions", link1=link_1, link2=link_2, reason=DEFAULT)
    root.addprevious(etree.Comment(urdf.header_text(model, "SRDF")))
    return root


def to_bytes(model: RobotModel, options: WriteOptions | None = None) -> bytes:
    """The file's bytes: the same model always gives the same bytes."""
    return xml_bytes(to_element(model, options))


def write(model: RobotModel, out_dir: Path, options: WriteOptions | None = None) -> list[Path]:
    """Write ``meii_exo.srdf`` into ``out_dir`` (created if needed)."""
    return write_file(out_dir, FILENAME, to_bytes(model, options))

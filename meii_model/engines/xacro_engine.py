"""xacro: expand the template with arguments, and load the expansion with yourdfpy.

``read_template(path)`` parses a xacro file once, with the safe parser (no entities, no
network), into a :class:`Template`: its element tree and the ``xacro:arg`` it declares.
``expand(template_or_path, args)`` runs the ``xacro`` Python package on that tree
(``process_doc`` with ``mappings``, the file not read again) and returns the URDF bytes, as
``xacro.process_file`` would write them; ``load(path, meshes, args=...)`` gives the yourdfpy
engine of the expansion, meshes resolved from the template's folder. Argument values may be
numbers (written with :func:`meii_model.writers.fmt`, exact) or strings; names the template
does not declare are refused (xacro itself ignores them silently).
"""

from __future__ import annotations

import re
import xml.dom.minidom
from dataclasses import dataclass
from pathlib import Path

import xacro
from lxml import etree

from meii_model.engines._common import parse_file
from meii_model.errors import InputError
from meii_model.writers._format import fmt

XACRO_NS = "http://www.ros.org/wiki/xacro"
XMLNS_NS = "http://www.w3.org/2000/xmlns/"


@dataclass(frozen=True, eq=False)
class Template:
    """A xacro file, parsed once: its path, its root element and its declared arguments."""

    path: Path
    root: etree._Element
    args: dict[str, str | None]  # every xacro:arg -> its default (None when it has none)


def read_template(path) -> Template:
    """Parse the xacro file at ``path`` (InputError when absent or not well-formed)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"xacro {path}: no such file")
    return _with_args(path, parse_file(path, f"xacro {path}").getroot())


def _with_args(path: Path, root: etree._Element) -> Template:
    args = {el.get("name"): el.get("default") for el in root.iter(f"{{{XACRO_NS}}}arg")}
    return Template(path, root, args)


def template_bytes(template: Template) -> bytes:
    """The template's document as bytes (the root with the comments beside it): what
    :func:`template_from_bytes` reads back into the same tree."""
    return etree.tostring(template.root.getroottree(), encoding="UTF-8")


def template_from_bytes(data: bytes, path) -> Template:
    """A :class:`Template` of the xacro document ``data`` (``path`` names it), parsed with
    the safe parser: the very tree that was checked, not the file read again."""
    from meii_model.engines._common import SAFE_PARSER

    try:
        root = etree.fromstring(data, SAFE_PARSER)
    except etree.XMLSyntaxError as exc:
        raise InputError(f"xacro {path}: not well-formed XML ({exc})") from None
    return _with_args(Path(path), root)


def _template(source) -> Template:
    return source if isinstance(source, Template) else read_template(source)


def declared_args(source) -> dict[str, str | None]:
    """Every ``xacro:arg`` of a template (a :class:`Template` or a path) and its default."""
    return dict(_template(source).args)


def _mapping(template: Template, args: dict | None) -> dict[str, str]:
    args = dict(args or {})
    unknown = sorted(set(args) - set(template.args))
    if unknown:
        raise InputError(
            f"xacro arg {unknown[0]!r} = {args[unknown[0]]!r}: not an argument of "
            f"{template.path.name}; allowed: {', '.join(template.args)}"
        )
    return {k: v if isinstance(v, str) else fmt(v) for k, v in args.items()}


def _dom(template: Template) -> xml.dom.minidom.Document:
    """The template as the DOM xacro works on, copied node by node from the parsed tree (no
    second parse): elements with their namespace declarations and attributes, text,
    comments and processing instructions; an entity reference (which the safe parser does
    not resolve) is refused."""
    doc = xml.dom.minidom.Document()

    def qualified(name: str, nsmap: dict) -> tuple[str | None, str]:
        qname = etree.QName(name)
        if qname.namespace is None:
            return None, qname.localname
        prefix = next((k for k, v in nsmap.items() if v == qname.namespace and k), None)
        return qname.namespace, f"{prefix}:{qname.localname}" if prefix else qname.localname

    def copy(node, inherited: dict):
        if isinstance(node, etree._Comment):
            return doc.createComment(node.text or "")
        if isinstance(node, etree._ProcessingInstruction):
            return doc.createProcessingInstruction(node.target, node.text or "")
        if isinstance(node, etree._Entity):
            raise InputError(f"xacro {template.path}: entity reference {node.text} is not "
                             "allowed (entities are not expanded)")  # fmt: skip
        out = doc.createElementNS(*qualified(node.tag, node.nsmap))
        for prefix, uri in node.nsmap.items():
            if inherited.get(prefix) != uri:
                out.setAttributeNS(XMLNS_NS, f"xmlns:{prefix}" if prefix else "xmlns", uri)
        for key, value in node.attrib.items():
            out.setAttributeNS(*qualified(key, node.nsmap), value)
        if node.text:
            out.appendChild(doc.createTextNode(node.text))
        for child in node:
            out.appendChild(copy(child, node.nsmap))
            if child.tail:
                out.appendChild(doc.createTextNode(child.tail))
        return out

    root = template.root
    siblings = [*reversed(list(root.itersiblings(preceding=True))), root, *root.itersiblings()]
    for node in siblings:
        doc.appendChild(copy(node, {}))
    return doc


def _banner(doc: xml.dom.minidom.Document, path: Path) -> None:
    """The comment ``xacro.process_file`` puts first in every expansion."""
    name = re.sub(r"-+", "-", str(path))
    lines = [f" {'=' * 83} ",
             f" |    This document was autogenerated by xacro from {name:<30} | ",
             f" |    EDITING THIS FILE BY HAND IS NOT RECOMMENDED  {'':<30} | ",
             f" {'=' * 83} "]  # fmt: skip
    first = doc.firstChild
    for line in lines:
        doc.insertBefore(doc.createComment(line), first)


def expand(source, args: dict | None = None) -> bytes:
    """The URDF a xacro template (a :class:`Template` or a path) expands to with ``args``
    (UTF-8 bytes)."""
    template = _template(source)
    mapping = _mapping(template, args)
    doc = _dom(template)
    try:
        xacro.init_stacks(str(template.path))
        xacro.process_doc(doc, mappings=mapping)
    except xacro.XacroException as exc:
        first_line = str(exc).strip().splitlines()[0].strip()
        raise InputError(f"xacro {template.path.name}: {first_line}") from None
    _banner(doc, template.path)
    return doc.toprettyxml(indent="  ", encoding="UTF-8")


def load(path, meshes: bool = False, *, args: dict | None = None):
    """The yourdfpy engine of the expansion of ``path`` with ``args`` (meshes: see
    ``yourdfpy_engine.from_bytes``)."""
    from meii_model.engines import yourdfpy_engine  # here: the expansion alone needs no trimesh

    template = read_template(path)
    return yourdfpy_engine.from_bytes(
        expand(template, args), template.path.parent, meshes, source=f"xacro {template.path}"
    )


__all__ = ["Template", "declared_args", "expand", "load", "read_template", "template_bytes",
           "template_from_bytes"]

"""xacro: expand the template with arguments, and load the expansion with yourdfpy.

``expand(path, args)`` runs the ``xacro`` Python package (``process_file`` with
``mappings``) and returns the URDF bytes; ``load(path, args)`` gives the yourdfpy engine of
that expansion, meshes resolved from the template's folder. Argument values may be numbers
(written with :func:`meii_model.writers.fmt`, exact) or strings; names the template does not
declare are refused (xacro itself ignores them silently).
"""

from __future__ import annotations

from pathlib import Path
from xml.parsers.expat import ExpatError

import xacro
from lxml import etree

from meii_model.engines import yourdfpy_engine
from meii_model.errors import InputError
from meii_model.writers._format import fmt

XACRO_NS = "http://www.ros.org/wiki/xacro"


def declared_args(path: Path) -> dict[str, str | None]:
    """Every ``xacro:arg`` of a template and its default (None when it has none)."""
    try:
        root = etree.parse(str(path)).getroot()
    except etree.XMLSyntaxError as exc:
        raise InputError(f"xacro {path}: not well-formed XML ({exc})") from None
    return {el.get("name"): el.get("default") for el in root.iter(f"{{{XACRO_NS}}}arg")}


def _mapping(path: Path, args: dict | None) -> dict[str, str]:
    args = dict(args or {})
    allowed = declared_args(path)
    unknown = sorted(set(args) - set(allowed))
    if unknown:
        raise InputError(
            f"xacro arg {unknown[0]!r} = {args[unknown[0]]!r}: not an argument of {path.name};"
            f" allowed: {', '.join(allowed)}"
        )
    return {k: v if isinstance(v, str) else fmt(v) for k, v in args.items()}


def expand(path: Path, args: dict | None = None) -> bytes:
    """The URDF a xacro file expands to with ``args`` (UTF-8 bytes)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"xacro {path}: no such file")
    mapping = _mapping(path, args)
    try:
        doc = xacro.process_file(str(path), mappings=mapping)
    except (xacro.XacroException, ExpatError) as exc:
        first_line = str(exc).strip().splitlines()[0].strip()
        raise InputError(f"xacro {path.name}: {first_line}") from None
    return doc.toprettyxml(indent="  ", encoding="UTF-8")


def load(path: Path, args: dict | None = None, meshes: bool | None = None):
    """The yourdfpy engine of the expansion (meshes: see ``yourdfpy_engine.from_bytes``)."""
    path = Path(path)
    return yourdfpy_engine.from_bytes(
        expand(path, args), path.parent, meshes, source=f"xacro {path}"
    )

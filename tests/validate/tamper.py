"""Helpers that change one thing in a copy of a build, as a user or a tool might."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

from lxml import etree

from meii_model.writers import manifest as manifest_writer

XACRO_NS = {"xacro": "http://www.ros.org/wiki/xacro"}


def copy_build(source: Path, target: Path) -> Path:
    shutil.copytree(source, target)
    (target / "validation.json").unlink(missing_ok=True)
    return target


def edit_xml(path: Path, xpath: str, change: Callable[[etree._Element], None]) -> None:
    """Parse ``path``, apply ``change`` to the single element ``xpath`` selects, write back."""
    tree = etree.parse(str(path))
    found = tree.getroot().xpath(xpath, namespaces=XACRO_NS)
    assert len(found) == 1, f"{xpath} selects {len(found)} elements in {path.name}"
    change(found[0])
    tree.write(str(path), xml_declaration=True, encoding="UTF-8")


def shift(attribute: str, index: int, delta: float):
    """A change that adds ``delta`` to number ``index`` of a space-separated attribute
    (``attribute`` None: the element's text)."""

    def change(element: etree._Element) -> None:
        text = element.text if attribute is None else element.get(attribute)
        values = [float(v) for v in text.split()]
        values[index] += delta
        new = " ".join(repr(v) for v in values)
        if attribute is None:
            element.text = new
        else:
            element.set(attribute, new)

    return change


def negate(attribute: str | None, index: int):
    """A change that flips the sign of number ``index`` of an attribute (None: the text)."""

    def change(element: etree._Element) -> None:
        text = element.text if attribute is None else element.get(attribute)
        values = text.split()
        values[index] = repr(-float(values[index]))
        new = " ".join(values)
        if attribute is None:
            element.text = new
        else:
            element.set(attribute, new)

    return change


def replace_text(attribute: str, old: str, new: str):
    """A change that replaces ``old`` (which must occur once) by ``new`` in an attribute,
    e.g. an xacro expression."""

    def change(element: etree._Element) -> None:
        value = element.get(attribute)
        assert value.count(old) == 1, f"{old!r} in {value!r}"
        element.set(attribute, value.replace(old, new))

    return change


def rename(new_name: str):
    def change(element: etree._Element) -> None:
        element.set("name", new_name)

    return change


def retag(new_tag: str):
    """A change that misspells an element's tag (OpenSim drops unknown elements silently)."""

    def change(element: etree._Element) -> None:
        element.tag = new_tag

    return change


def rehash(build_dir: Path) -> None:
    """Update the manifest's SHA-256 of every file to match the (tampered) files."""
    path = build_dir / manifest_writer.MANIFEST_NAME
    data = json.loads(path.read_text(encoding="utf-8"))
    for entry in data["files"].values():
        entry["sha256"] = manifest_writer.file_sha256(build_dir / entry["path"])
    path.write_bytes(manifest_writer.to_bytes(data))

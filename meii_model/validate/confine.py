"""A build folder from someone else is data: validate reads nothing outside it, runs nothing
from it, and writes its report over nothing of it.

Before any engine sees a file (OpenSim and MuJoCo open whatever a file names, and wait on a
FIFO as on a file), :func:`check_build_files` refuses, in one line (exit 2):

- a folder that holds anything but plain folders and regular files: a symbolic link, a
  FIFO, a device or a socket anywhere below it (:func:`check_tree`, at most
  :data:`MAX_ENTRIES` entries, :data:`MAX_DEPTH` deep);
- a manifest whose file paths leave the folder (absolute, ``..``), a listed file larger
  than the limit of its kind (:data:`meii_model.files.reading.LIMITS`);
- a format file that names another file outside the folder or asks an engine to read
  one: an URDF ``filename`` that is absolute, escapes or is a ``file://`` URI; an MJCF
  ``<include>``, ``<plugin>``, ``<extension>`` or ``<model>``, or a ``file``/``*dir``
  attribute that is absolute or escapes; an ``.osim`` ``file=`` attribute (OpenSim reads it
  in place of the element), a ``*_file`` element other than ``mesh_file``, or a
  ``mesh_file`` that is absolute or escapes;
- a xacro file beyond what this project's writer emits
  (:func:`meii_model.engines.xacro_subset.check_subset`) and xacro arguments that are not
  plain text (:func:`meii_model.engines.xacro_sandbox.check_args`): validate evaluates no
  code of the folder;
- a report path that is one of the build's files, a symbolic link, not a regular file, or
  inside DIR other than DIR's own ``validation.json``.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path, PurePosixPath

from lxml import etree

from meii_model.errors import InputError, shown
from meii_model.files.output import check_output
from meii_model.files.reading import LIMITS, describe, read_inside
from meii_model.writers.manifest import MESH_ROLE_PREFIX
from meii_model.writers.manifest_check import MANIFEST_NAME, inside

VALIDATION_NAME = "validation.json"
#: Entries a build folder may hold (a build holds about 40) and how deep.
MAX_ENTRIES = 10_000
MAX_DEPTH = 16
#: MJCF elements that make MuJoCo read another file or load code.
MJCF_REFUSED = frozenset({"include", "plugin", "extension", "model"})
#: MJCF attributes that name a folder files are read from.
MJCF_FOLDERS = frozenset({"meshdir", "texturedir", "assetdir"})
#: A safe parser: no entities, no network, no huge trees.
_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)


def build_inputs(build_dir: Path, manifest: dict) -> list[Path]:
    """The files validation reads: the manifest and every file it lists."""
    files = manifest.get("files", {})
    return [Path(build_dir) / MANIFEST_NAME,
            *(Path(build_dir) / str(e["path"]) for e in files.values())]  # fmt: skip


def check_tree(build_dir: Path) -> None:
    """Refuse a folder holding anything but plain folders and regular files, or too many
    entries, or entries too deep (module docstring)."""
    pending, seen = [(Path(build_dir), 0)], 0
    while pending:
        folder, depth = pending.pop()
        try:
            entries = list(os.scandir(folder))
        except OSError as exc:
            raise InputError(f"{folder}: cannot read the folder ({exc.strerror})") from None
        seen += len(entries)
        if seen > MAX_ENTRIES:
            raise InputError(f"{build_dir}: more than {MAX_ENTRIES} entries; not a build folder "
                             "(a build holds about 40 files)")  # fmt: skip
        for entry in entries:
            path = Path(entry.path)
            mode = entry.stat(follow_symlinks=False).st_mode
            if stat.S_ISDIR(mode):
                if depth + 1 > MAX_DEPTH:
                    raise InputError(f"{path}: folders nested deeper than {MAX_DEPTH}")
                pending.append((path, depth + 1))
            elif stat.S_ISLNK(mode):
                raise InputError(f"{path}: is a symbolic link; a build folder shared with you "
                                 "is read only from inside it, and holds no links")  # fmt: skip
            elif not stat.S_ISREG(mode):
                raise InputError(f"{path}: is {describe(mode)}; a build folder holds only "
                                 "folders and regular files")  # fmt: skip


def _kind(role: str) -> str:
    return "mesh" if role.startswith(MESH_ROLE_PREFIX) else "model file"


def check_listed_sizes(build_dir: Path, manifest: dict) -> None:
    """Every listed file that is there is within the size limit of its kind."""
    for role, entry in sorted(manifest["files"].items()):
        path = inside(build_dir, entry["path"], f"files.{role}")
        try:
            size = os.lstat(path).st_size
        except FileNotFoundError:
            continue  # missing: a failure of the hashes check
        limit = LIMITS[_kind(role)]
        if size > limit:
            raise InputError(f"{path}: {size} bytes, larger than any {_kind(role)} this tool "
                             f"reads (at most {limit >> 20} MB)")  # fmt: skip


def _relative_inside(value: str | None, where: str, allow_package: bool = False) -> None:
    """A file reference of a format file: a relative path that stays inside the folder."""
    if value is None:
        return
    text = value.strip()
    if allow_package and text.startswith("package://"):
        text = text[len("package://") :].partition("/")[2]
    pure = PurePosixPath(text)
    if ("://" in text or text.startswith("~") or "\\" in text or "\0" in text
            or pure.is_absolute() or ".." in pure.parts):  # fmt: skip
        raise InputError(f"{where} = {shown(value)}: outside the build folder; an engine "
                         "would read it there (allowed: a relative path inside the folder)")


def _parse(build_dir: Path, relative: str, role: str) -> etree._Element | None:
    """The root of a listed format file, or None when it is missing or not well-formed
    (the load checks report that)."""
    try:
        data = read_inside(build_dir, relative, f"{relative} ({role})", "model file")
    except InputError as exc:
        if "no such file" in str(exc):
            return None
        raise
    try:
        return etree.fromstring(data, _PARSER)
    except etree.XMLSyntaxError:
        return None


def _line(element) -> str:
    return f", line {element.sourceline}" if getattr(element, "sourceline", None) else ""


def check_urdf(root: etree._Element, name: str) -> None:
    """Every ``filename`` of an URDF (its meshes) is relative and inside the folder."""
    for element in root.iter():
        if isinstance(element.tag, str) and "filename" in element.attrib:
            _relative_inside(element.get("filename"),
                             f"{name}{_line(element)}: <{element.tag} filename>",
                             allow_package=True)  # fmt: skip


def check_mjcf(root: etree._Element, name: str, meshes_anywhere: bool = False) -> None:
    """No include, plugin or extension; every file and folder attribute relative inside
    (with ``meshes_anywhere``, as a coupled model has them: the person's mesh and texture
    files, which are data, may be anywhere)."""
    for element in root.iter():
        if not isinstance(element.tag, str):
            continue
        if element.tag in MJCF_REFUSED:
            raise InputError(f"{name}{_line(element)}: <{element.tag}> is not allowed in a "
                             "build's MJCF (MuJoCo would read another file or load code); "
                             "meii-model writes none")  # fmt: skip
        for key, value in element.attrib.items():
            if (key.startswith("file") or key in MJCF_FOLDERS) and not meshes_anywhere:
                _relative_inside(value, f"{name}{_line(element)}: <{element.tag} {key}>")


def check_osim(root: etree._Element, name: str, meshes_anywhere: bool = False) -> None:
    """No ``file=`` attribute, no file element but ``mesh_file``, which is relative inside
    (with ``meshes_anywhere``, as a coupled model references the person's meshes where the
    human model found them: a mesh is data, read as a regular file of bounded size)."""
    for element in root.iter():
        if not isinstance(element.tag, str):
            continue
        if "file" in element.attrib:
            raise InputError(f"{name}{_line(element)}: <{element.tag} file=...> is not allowed "
                             "in a build's .osim (OpenSim would read that file in its place); "
                             "meii-model writes none")  # fmt: skip
        tag = element.tag.lower()
        if tag == "mesh_file" and meshes_anywhere:
            continue
        if tag == "mesh_file":
            _relative_inside(element.text, f"{name}{_line(element)}: <mesh_file>")
        elif tag.endswith("file") or tag.endswith("_directory"):
            raise InputError(f"{name}{_line(element)}: <{element.tag}> is not allowed in a "
                             "build's .osim (OpenSim would read that file); meii-model writes "
                             "none")  # fmt: skip


def check_xacro(root: etree._Element, name: str, args: dict | None) -> None:
    from meii_model.engines.xacro_sandbox import check_args
    from meii_model.engines.xacro_subset import check_subset

    check_subset(root, name)
    check_args(args, name)


def check_format_files(build_dir: Path, manifest: dict) -> None:
    """Each format file's references (module docstring), before any engine opens it."""
    checks = {"urdf": check_urdf, "mjcf": check_mjcf, "osim": check_osim}
    for role, entry in sorted(manifest["files"].items()):
        if role not in (*checks, "xacro"):
            continue
        root = _parse(build_dir, entry["path"], role)
        if root is None:
            continue
        if role == "xacro":
            check_xacro(root, entry["path"], manifest.get("xacro_args"))
        else:
            checks[role](root, entry["path"])


def check_build_files(build_dir: Path, manifest: dict, json_path) -> Path:
    """Refuse what validation must not read, run or write (module docstring); return the
    report's path (``json_path``, or ``DIR/validation.json``)."""
    for role, entry in sorted(manifest["files"].items()):
        inside(build_dir, entry["path"], f"files.{role}")
    check_tree(build_dir)
    check_listed_sizes(build_dir, manifest)
    check_format_files(build_dir, manifest)
    own = Path(build_dir) / VALIDATION_NAME
    out = Path(json_path) if json_path is not None else own
    inputs = build_inputs(build_dir, manifest)
    checked = check_output(out, "--json", inputs=inputs)
    if str(out) != "-" and os.path.realpath(out) != os.path.realpath(own):
        check_output(out, "--json", inputs=inputs, folders=[build_dir])
    return checked


__all__ = [
    "MAX_ENTRIES", "MJCF_REFUSED", "VALIDATION_NAME", "build_inputs", "check_build_files",
    "check_format_files", "check_mjcf", "check_osim", "check_tree", "check_urdf",
]  # fmt: skip

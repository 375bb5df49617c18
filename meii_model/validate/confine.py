"""Validation reads nothing outside the build folder, and writes its report over nothing of it.

Before any file is opened, :func:`check_build_files` refuses (one line, exit 2) a manifest
whose file paths leave the folder (absolute, ``..``) or pass through a symbolic link, and a
report path that is one of the build's files, a symbolic link or not a regular file. The
xacro copy is expanded in a confined child process
(:func:`meii_model.engines.xacro_sandbox.expand_untrusted`).
"""

from __future__ import annotations

from pathlib import Path

from meii_model.errors import InputError
from meii_model.files.output import check_output
from meii_model.writers.manifest_check import MANIFEST_NAME, inside

VALIDATION_NAME = "validation.json"


def build_inputs(build_dir: Path, manifest: dict) -> list[Path]:
    """The files validation reads: the manifest and every file it lists."""
    files = manifest.get("files", {})
    return [Path(build_dir) / MANIFEST_NAME,
            *(Path(build_dir) / str(e["path"]) for e in files.values())]  # fmt: skip


def check_build_files(build_dir: Path, manifest: dict, json_path) -> Path:
    """Refuse what validation must not read or write (module docstring); return the report's
    path (``json_path``, or ``DIR/validation.json``)."""
    for role, entry in sorted(manifest["files"].items()):
        inside(build_dir, entry["path"], f"files.{role}")
    xacro = manifest["files"].get("xacro")
    if xacro is not None and (Path(build_dir) / xacro["path"]).is_file():
        from meii_model.engines.xacro_engine import read_template
        from meii_model.engines.xacro_sandbox import check_confined

        try:
            template = read_template(Path(build_dir) / xacro["path"])
        except InputError:
            template = None  # not well-formed: a load failure of the report
        if template is not None:
            check_confined(template.root, template.path, Path(build_dir))
    out = Path(json_path) if json_path is not None else Path(build_dir) / VALIDATION_NAME
    return check_output(out, "--json", inputs=build_inputs(build_dir, manifest))


__all__ = ["build_inputs", "check_build_files"]

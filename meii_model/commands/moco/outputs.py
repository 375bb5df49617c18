"""The output folder of ``meii-model moco``, written as a build's is.

Under the lock ``.OUT.meii-lock``, into a marked work folder beside ``OUT``, renamed into
place only when every file is written (:mod:`meii_model.files.output_folder`): a study that
fails, or a refusal, leaves no ``OUT`` and no stray file. ``--force`` replaces only a
previous study's folder holding nothing but the files its ``moco.json`` lists.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from meii_model.errors import InputError
from meii_model.files import output_folder

REPORT_NAME = "moco.json"
FORCES_NAME = "forces.sto"
SOLUTION_NAME = "solution.sto"
#: The report's ``tool``: a folder whose report says so was written by this command.
TOOL = "meii-model moco"
REPORT_LIMIT = 64 << 20


def _listed_paths(folder: Path) -> set[str] | None:
    return output_folder.report_files(folder, REPORT_NAME, TOOL, REPORT_LIMIT)


def moco_kind() -> output_folder.OutputKind:
    """The output kind of ``moco`` for :mod:`meii_model.files.output_folder`."""
    return output_folder.OutputKind("Moco study", REPORT_NAME, _listed_paths)


def check_inputs_outside(target: Path, inputs: dict[str, Path | None]) -> None:
    """Refuse an input that lies inside the output folder, which is replaced, and an output
    folder inside an input folder (a build is read, never written into)."""
    real_target = Path(os.path.realpath(target))
    for name, given in inputs.items():
        if given is None:
            continue
        if Path(os.path.abspath(given)).is_relative_to(target):
            raise InputError(f"{name} {given}: inside the output folder {target}, which is "
                             "replaced; choose another --output")  # fmt: skip
        folder = Path(os.path.realpath(given))
        if folder.is_dir() and real_target.is_relative_to(folder):
            raise InputError(f"--output {target}: inside the input folder {name} {given}, "
                             "which is read, never written into; choose another --output")


def check_output(out, force: bool, inputs: dict[str, Path | None]) -> Path:
    """Refuse, before any work, an output folder that may not be written: an input inside
    it, an existing folder without ``force``, or one this command did not write."""
    target = Path(os.path.abspath(out))
    check_inputs_outside(target, inputs)
    output_folder.check_target(target, force, moco_kind())
    return target


def write_folder(out, force: bool, inputs: dict[str, Path | None],
                 write: Callable[[Path], dict]) -> tuple[Path, dict]:  # fmt: skip
    """Run ``write(work)`` into a fresh work folder beside ``out`` and move it into place;
    ``write`` returns the report, written last as ``moco.json`` with ``files``."""
    target = Path(os.path.abspath(out))
    check_inputs_outside(target, inputs)
    kind = moco_kind()
    output_folder.check_target(target, force, kind)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--output {target}: cannot write into {target.parent} "
                         f"({exc.strerror})") from None  # fmt: skip
    with output_folder.build_lock(target, "--output", kind):
        output_folder.recover(target, kind)
        output_folder.check_target(target, force, kind)
        work = output_folder.new_work_folder(target, "--output")
        try:
            report = write(work)
            report["tool"] = TOOL
            report["files"] = sorted(
                p.relative_to(work).as_posix() for p in work.rglob("*")
                if p.is_file() and p.name != output_folder.WORK_MARKER
            ) + [REPORT_NAME]  # fmt: skip
            (work / REPORT_NAME).write_text(json.dumps(json_ready(report), indent=2,
                                                       sort_keys=True) + "\n", encoding="utf-8")
            output_folder.move_into_place(work, target, replace=force, option="--output",
                                          kind=kind)  # fmt: skip
        except BaseException:
            shutil.rmtree(work, ignore_errors=True)
            raise
    return target, report


def json_ready(value):
    """Numbers, arrays and containers as JSON values (NaN and infinities as None)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return number if np.isfinite(number) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def figure():
    """matplotlib's pyplot on the Agg backend (no display needed), imported lazily."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path) -> None:
    """A PNG without the time or the matplotlib version in it: the same figure, the same
    bytes."""
    fig.savefig(path, dpi=100, metadata={"Software": None})
    figure().close(fig)


__all__ = ["FORCES_NAME", "REPORT_NAME", "SOLUTION_NAME", "TOOL", "check_inputs_outside",
           "check_output",
           "figure", "json_ready", "moco_kind", "save_figure", "write_folder"]  # fmt: skip

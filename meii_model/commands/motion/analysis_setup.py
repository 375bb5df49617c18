"""Beside a motion: an AnalyzeTool setup (BodyKinematics) and the model it analyses.

OpenSim's AnalyzeTool calls ``Model::assemble`` on every frame, and with the wrist's
PointConstraints that is a constrained optimisation each time (OpenSim's assembler tracks from
its own previous solution toward the frame's coordinates, with the loops as constraints):
10-70 ms a frame here, on frames already closed to 1e-13 m, and it moves them by up to
1.5e-7 (docs/opensim.md, figures). The states file of :mod:`meii_model.commands.motion.states` is
closed and consistent already, so the analysis needs no reassembly: ``Model::assemble`` only
skips its assembler when the model has no constraints, so :func:`analysis_model` is the
build's model without its loop closures (and without meshes, which no analysis reads). For
kinematic analyses of these states (BodyKinematics, PointKinematics, ...) it gives the same
results as the closed model; forces of the closed chain come from ``meii-model dynamics``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.engines.opensim_analysis import analysis_model_element
from meii_model.errors import InputError
from meii_model.files.output import atomic_write
from meii_model.writers._format import fmt, xml_bytes

DOCUMENT_VERSION = "40600"


def _sub(parent, tag: str, text: str | None = None, **attrib):
    element = etree.SubElement(parent, tag, **attrib)
    if text is not None:
        element.text = text
    return element


def analyze_setup_element(name: str, model_file: str, states_file: str, results: str,
                          start: float, end: float) -> etree._Element:  # fmt: skip
    """An AnalyzeTool setup running BodyKinematics (every body, SI units) on a states file."""
    root = etree.Element("OpenSimDocument", Version=DOCUMENT_VERSION)
    root.append(etree.Comment(f" written by {MARKER.decode()} motion (states file setup) "))
    tool = _sub(root, "AnalyzeTool", name=name)
    _sub(tool, "model_file", model_file)
    _sub(tool, "replace_force_set", "false")
    _sub(tool, "force_set_files", "")
    _sub(tool, "results_directory", results)
    _sub(tool, "output_precision", "16")
    _sub(tool, "initial_time", fmt(start))
    _sub(tool, "final_time", fmt(end))
    _sub(tool, "solve_for_equilibrium_for_auxiliary_states", "false")
    analyses = _sub(_sub(tool, "AnalysisSet", name="Analyses"), "objects")
    kinematics = _sub(analyses, "BodyKinematics", name="BodyKinematics")
    _sub(kinematics, "on", "true")
    _sub(kinematics, "step_interval", "1")
    _sub(kinematics, "in_degrees", "false")
    _sub(kinematics, "bodies", "all")
    _sub(kinematics, "express_results_in_body_local_frame", "false")
    _sub(tool, "states_file", states_file)
    _sub(tool, "lowpass_cutoff_frequency_for_coordinates", "-1")
    return root


def analysis_paths(mot_path: Path) -> tuple[Path, Path]:
    """(analysis model, setup XML) beside the motion file."""
    stem = mot_path.with_suffix("")
    return (stem.parent / f"{stem.name}_analysis.osim", stem.parent / f"{stem.name}_analyze.xml")


def _relative(target: Path, start: Path) -> str:
    import os

    return Path(os.path.relpath(target.resolve(), start.resolve())).as_posix()


#: Every file written here carries this (the model's credits, the setup's comment): a file
#: without it is the user's, and is never replaced.
MARKER = b"meii-model"


def check_analysis_paths(mot_path: Path, protected: tuple[Path, ...]) -> tuple[Path, Path]:
    """The analysis files beside ``mot_path``, refused (InputError) where one would replace
    a ``protected`` file (the inputs and the other outputs) or a file meii-model did not
    write."""
    out = analysis_paths(mot_path)
    taken = {p.resolve() for p in protected}
    for path in out:
        if path.resolve() in taken:
            raise InputError(f"{path}: would replace an input or another output")
        if path.is_symlink() or (path.exists() and not path.is_file()):
            raise InputError(f"{path}: exists and is not a regular file; not replaced")
        if path.exists() and MARKER not in path.read_bytes()[:4096]:
            raise InputError(f"{path}: exists and was not written by meii-model; not replaced "
                             "(move it away, or write the motion elsewhere)")  # fmt: skip
    return out


def build_osim(build_dir: Path) -> Path:
    """The ``.osim`` of a build folder (InputError when the build has none)."""
    from meii_model.writers.build_folder import BuildFolder

    return BuildFolder.open(build_dir).file("osim")


def write_analysis_files(build_dir: Path, mot_path: Path, states_path: Path,
                         time: np.ndarray) -> tuple[Path, Path]:  # fmt: skip
    """Write the analysis model and the AnalyzeTool setup beside ``mot_path``."""
    from meii_model.validate.confine import check_osim

    model_path, setup_path = analysis_paths(mot_path)
    osim = build_osim(build_dir)
    model = analysis_model_element(osim)
    check_osim(model, osim.name)  # the analysis model names no file outside the build either
    atomic_write(model_path, xml_bytes(model), "-o", folders=[build_dir])
    folder = setup_path.parent
    setup = analyze_setup_element(
        mot_path.stem, model_path.name, _relative(states_path, folder),
        f"{mot_path.stem}_analyze", float(time[0]), float(time[-1]),
    )  # fmt: skip
    atomic_write(setup_path, xml_bytes(setup), "-o", folders=[build_dir])
    return model_path, setup_path


__all__ = [
    "MARKER", "analysis_paths", "analyze_setup_element", "build_osim",
    "check_analysis_paths", "write_analysis_files",
]  # fmt: skip

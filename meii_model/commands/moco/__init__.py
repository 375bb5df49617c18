"""OpenSim Moco studies of the exo (``meii-model moco RECORDING --model DIR -o OUT``).

``DIR`` is either a build folder holding the Moco-ready model (``build --formats ...,moco``):
the exo alone, :mod:`.exo` (the actuator forces that reproduce the recording); or a
coupled folder written by ``meii-model couple``: the assistance study, :mod:`.assistance`
(the person's effort with the exo passive and assisting). The modules: :mod:`.solve` (one
MocoInverse solve, its log and progress), :mod:`.tables` (the prescribed kinematics, the
constraint errors), :mod:`.outputs` (the output folder, JSON, figures). Decisions and
figures: docs/moco.md.

May import every stage (``errors`` .. ``validate``); only ``commands`` import it.
"""

from __future__ import annotations

from pathlib import Path

from meii_model.errors import InputError

COUPLING_REPORT = "coupling.json"
MANIFEST = "manifest.json"


def study_kind(model_dir) -> str:
    """"assistance" for a folder ``meii-model couple`` wrote, "exo" for a build folder;
    InputError (exit 2) for anything else."""
    from meii_model.commands.coupling.couple import coupling_kind

    folder = Path(model_dir)
    if not folder.is_dir():
        raise InputError(f"--model {folder}: not a folder (give a build folder or a "
                         "coupled folder of meii-model couple)")  # fmt: skip
    if (folder / COUPLING_REPORT).exists():
        if coupling_kind().listed(folder) is None:
            raise InputError(f"--model {folder}: its {COUPLING_REPORT} was not written by "
                             "meii-model couple")  # fmt: skip
        return "assistance"
    if (folder / MANIFEST).exists():
        return "exo"
    raise InputError(f"--model {folder}: neither a build folder ({MANIFEST}) nor a coupled "
                     f"folder ({COUPLING_REPORT})")  # fmt: skip


def moco_build(model_dir):
    """The build folder at ``model_dir``, which must hold a Moco-ready model."""
    from meii_model.writers.build_folder import BuildFolder
    from meii_model.writers.moco import FILENAME

    try:
        folder = BuildFolder.open(model_dir)
    except InputError as exc:
        raise InputError(f"--model {exc}") from None
    if not folder.has("moco"):
        raise InputError(f"--model {model_dir}: the build holds no Moco model ({FILENAME}); "
                         "build it with --formats ...,moco")  # fmt: skip
    return folder


def run_study(recording, model_dir, out, human_motion=None, **options) -> tuple[str, Path, dict]:
    """The study ``model_dir`` calls for (:func:`study_kind`): (kind, output folder, report)."""
    kind = study_kind(model_dir)
    if kind == "exo":
        if human_motion is not None:
            raise InputError("--human-motion goes with a coupled folder (meii-model couple); "
                             f"{model_dir} is a build of the exo alone")  # fmt: skip
        from meii_model.commands.moco import exo

        return (kind, *exo.run(recording, moco_build(model_dir), out, **options))
    from meii_model.commands.moco import assistance

    return (kind, *assistance.run(recording, Path(model_dir), out, human_motion, **options))


__all__ = ["moco_build", "run_study", "study_kind"]

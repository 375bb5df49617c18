"""Optional engines are imported lazily, with a message naming the extra that installs them."""

from __future__ import annotations

import sys

import pytest

from meii_model.errors import MissingExtra, require


@pytest.mark.parametrize(("module", "extra"), [("opensim", "opensim"),
                                               ("pinocchio", "engines"),
                                               ("mujoco", "engines")])  # fmt: skip
def test_a_missing_engine_names_its_extra(monkeypatch, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # import now raises ImportError
    with pytest.raises(MissingExtra, match=rf"pip install 'meii-model\[{extra}\]'"):
        require(module, extra)
    assert MissingExtra.exit_code == 2


@pytest.mark.parametrize(("module", "engine"), [("pinocchio", "pinocchio_engine"),
                                                ("mujoco", "mujoco_engine")])  # fmt: skip
def test_pinocchio_and_mujoco_name_the_engines_extra(monkeypatch, tmp_path, module, engine):
    """Not the test extra (pytest, ruff, ...): the engines extra installs them."""
    import importlib

    loader = importlib.import_module(f"meii_model.engines.{engine}")
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(MissingExtra, match=r"pip install 'meii-model\[engines\]'"):
        loader.load(tmp_path / "m.urdf")


def test_the_opensim_engine_reports_the_extra(monkeypatch, tmp_path):
    from meii_model.engines import opensim_engine

    monkeypatch.setitem(sys.modules, "opensim", None)
    monkeypatch.setattr(opensim_engine, "_OPENSIM", None, raising=False)
    (tmp_path / "m.osim").write_text("<OpenSimDocument/>")
    with pytest.raises(MissingExtra, match="meii-model\\[opensim\\]"):
        opensim_engine.load(tmp_path / "m.osim")


def test_the_library_imports_without_the_engines():
    """In a fresh interpreter where opensim, pinocchio and mujoco cannot be imported, the
    library still builds every file (it writes .osim without OpenSim)."""
    import subprocess

    code = (
        "import sys\n"
        "for m in ('opensim', 'pinocchio', 'mujoco'): sys.modules[m] = None\n"
        "from meii_model.robot.model import build_model\n"
        "from meii_model.writers import osim, urdf\n"
        "m = build_model('left')\n"
        "assert osim.to_element(m) is not None and urdf.to_bytes(m)\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr

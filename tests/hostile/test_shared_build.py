"""A build folder from someone else, given to ``meii-model validate``: it evaluates nothing
of the folder, reads nothing outside it, waits on no FIFO, reads no oversized file.

Every tampered file has its hash updated in the manifest (:func:`update_hash`), as an
attacker would: what refuses it is the check of its content, before any engine sees it.
The payloads that run code would create the canary (``pwned`` in the sandbox); every case
checks it is absent (``refused``), and one test shows that the payload does create it when
the check is bypassed, so its absence means something.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from tests.hostile.conftest import CANARY, edited_manifest, refused, update_hash

XACRO = "meii_exo.urdf.xacro"


def _payload(sandbox) -> str:
    """Python that creates the canary: what an injected expression would run."""
    return f"__import__('os').system('touch {sandbox.canary}')"


def _edit(relative: str, old: str, new):
    """Replace ``old`` by ``new`` (text, or a function of the sandbox) in a build file and
    update its hash."""

    def setup(sandbox) -> list[str]:
        path = sandbox.root / "build" / relative
        text = path.read_text()
        assert old in text, old
        path.write_text(text.replace(old, new(sandbox) if callable(new) else new, 1))
        update_hash(sandbox, relative)
        return ["build"]

    return setup


def _xacro(insert):
    return _edit(XACRO, "</robot>", lambda s: (insert(s) if callable(insert) else insert)
                 + "</robot>")  # fmt: skip


def _eval_exploit(sandbox) -> str:
    """The reported exploit: a property holding Python and ``$(eval)`` running it."""
    code = f"exec(&quot;import os;os.system('touch {sandbox.canary}')&quot;,{{}})"
    return f'<xacro:property name="c" value="{code}"/><link name="l$(eval ${{c}})"/>'


def _replace_with(relative: str, make):
    """Put something else (a FIFO, a socket) where a build file was."""

    def setup(sandbox) -> list[str]:
        path = sandbox.root / "build" / relative
        path.unlink(missing_ok=True)
        make(path)
        return ["build"]

    return setup


def _socket(path: Path) -> None:
    server = socket.socket(socket.AF_UNIX)
    server.bind(str(path))
    server.close()


def _sparse(relative: str, size: int):
    def setup(sandbox) -> list[str]:
        with open(sandbox.root / "build" / relative, "r+b") as fh:
            fh.truncate(size)
        return ["build"]

    return setup


def _deep_folders(sandbox) -> list[str]:
    path = sandbox.root / "build" / "meshes"
    for k in range(20):
        path = path / f"d{k}"
    path.mkdir(parents=True)
    return ["build"]


#: case -> (setup, a fragment of the one-line refusal).
CASES = {
    # -- validate evaluates nothing: the xacro is checked against the writer's subset
    "xacro $(eval) runs a property's Python": (_xacro(_eval_exploit), "$(eval"),
    "xacro ${__import__}": (_xacro(lambda s: f'<link name="${{{_payload(s)}}}"/>'),
                            "__import__"),
    "xacro property of Python, used in ${}": (_xacro(
        lambda s: f'<xacro:property name="p" value="${{{_payload(s)}}}"/>'), "__import__"),
    "xacro ${python.open}": (_xacro('<link name="${python.open(\'/etc/hostname\').read()}"/>'),
                             "python.open"),
    "xacro ${math.pi}": (_xacro('<link name="${math.pi}"/>'), "math.pi"),
    "xacro ${xacro.load_yaml}": (_xacro('<link name="${xacro.load_yaml(\'/etc/x.yaml\')}"/>'),
                                 "xacro.load_yaml"),
    "xacro ${len}": (_xacro('<link name="${len(\'abc\')}"/>'), "len("),
    "xacro ** power": (_xacro('<link name="${9**9**9}"/>'), "Pow"),
    "xacro lambda": (_xacro('<link name="${(lambda: 1)()}"/>'), "lambda"),
    "xacro subscript": (_xacro('<link name="${s[0]}"/>'), "subscript"),
    "xacro $(find)": (_xacro('<link name="$(find meii)"/>'), "$(find"),
    "xacro $(env)": (_xacro('<link name="$(env HOME)"/>'), "$(env"),
    "xacro $(arg) undeclared": (_xacro('<link name="$(arg nothere)"/>'), "undeclared"),
    "xacro $$ escape": (_xacro('<link name="$${s}"/>'), "escape"),
    "xacro include": (_xacro('<xacro:include filename="meii_exo.srdf"/>'), "xacro:include"),
    "xacro include, rebound prefix": (_xacro(
        '<x:include xmlns:x="http://www.ros.org/wiki/xacro" filename="/etc/hostname"/>'),
        "namespace"),
    "xacro prefix rebound to another URI": (_xacro(
        '<xacro:include xmlns:xacro="urn:other" filename="/etc/hostname"/>'), "namespace"),
    "xacro default namespace": (_xacro('<l xmlns="http://www.ros.org/wiki/xacro"/>'),
                                "namespace"),
    "xacro:call": (_xacro('<xacro:call macro="slider_rail_unit"/>'), "xacro:call"),
    "xacro:element": (_xacro('<xacro:element xacro:name="link"/>'), "namespaced attribute"),
    "xacro:insert_block": (_xacro('<xacro:insert_block name="b"/>'), "xacro:insert_block"),
    "xacro call of an unknown macro": (_xacro('<xacro:nosuch/>'), "xacro:nosuch"),
    "xacro macro call with another parameter": (_xacro(
        '<xacro:slider_rail_unit index="4" xyz="0 0 0" rpy="0 0 0" damping="0" friction="0" '
        'extra="1"/>'), "its parameters"),
    "xacro macro with a block parameter": (_xacro(
        '<xacro:macro name="m" params="*body"/>'), "macro parameter"),
    "xacro property with a block": (_xacro(
        '<xacro:property name="b"><link name="x"/></xacro:property>'), "xacro:property"),
    "xacro property named xacro": (_xacro('<xacro:property name="xacro" value="1"/>'),
                                   "property name"),
    "xacro lazy_eval attribute": (_xacro(
        '<xacro:property name="q" value="1" lazy_eval="false"/>'), "lazy_eval"),
    "xacro evaluated comments": (_xacro(
        lambda s: f'<!-- xacro:eval-comments --><!-- ${{{_payload(s)}}} -->'), "eval-comments"),
    "xacro arg value from the manifest": (edited_manifest(
        lambda d, s: d["xacro_args"].update(arm=f"$(eval {_payload(s)})")), "argument 'arm'"),
    # -- reads outside DIR: format files name no file outside it
    "MJCF <include file=/abs>": (_edit("meii_exo.xml", "<worldbody>",
                                       '<include file="/etc/hostname"/><worldbody>'), "<include>"),
    "MJCF <include> relative": (_edit("meii_exo.xml", "<worldbody>",
                                      '<include file="meii_exo.srdf"/><worldbody>'), "<include>"),
    "MJCF <plugin>": (_edit("meii_exo.xml", "<worldbody>",
                            '<extension><plugin plugin="x"/></extension><worldbody>'),
                      "<extension>"),
    "MJCF absolute mesh file": (_edit("meii_exo.xml", 'file="base.stl"',
                                      'file="/etc/hostname"'), "outside the build"),
    "MJCF meshdir escaping": (_edit("meii_exo.xml", 'meshdir="meshes"', 'meshdir="../.."'),
                              "outside the build"),
    ".osim <ForceSet file=/abs>": (_edit("meii_exo.osim", "<ForceSet", '<ForceSet file="/x"'),
                                   "file="),
    ".osim absolute mesh_file": (_edit("meii_exo.osim", "<mesh_file>meshes/base.stl",
                                       "<mesh_file>/etc/hostname"), "outside the build"),
    ".osim escaping mesh_file": (_edit("meii_exo.osim", "<mesh_file>meshes/base.stl",
                                       "<mesh_file>../../x.stl"), "outside the build"),
    ".osim a controls file": (_edit("meii_exo.osim", "<ForceSet",
                                    "<controls_file>/etc/x.sto</controls_file><ForceSet"),
                              "<controls_file>"),
    "URDF absolute mesh": (_edit("meii_exo.urdf", 'filename="meshes/base.stl"',
                                 'filename="/etc/hostname"'), "outside the build"),
    "URDF file:// mesh": (_edit("meii_exo.urdf", 'filename="meshes/base.stl"',
                                'filename="file:///etc/hostname"'), "outside the build"),
    "URDF package:// escaping": (_edit("meii_exo.urdf", 'filename="meshes/base.stl"',
                                       'filename="package://p/../../etc/hostname"'),
                                 "outside the build"),
    # -- no hang, no huge read: only folders and regular files, each within its limit
    "a listed mesh is a FIFO": (_replace_with("meshes/forearm.stl", os.mkfifo), "FIFO"),
    "a mesh the .osim names is a FIFO": (_replace_with("meshes/extra.stl", os.mkfifo), "FIFO"),
    "a FIFO where OpenSim looks for geometry": (
        lambda s: (os.mkdir(s.root / "build/Geometry"),
                   os.mkfifo(s.root / "build/Geometry/base.stl"), ["build"])[-1], "FIFO"),
    "a socket in the build": (_replace_with("meshes/extra.stl", _socket), "socket"),
    "the URDF a 17 MB sparse file": (_sparse("meii_exo.urdf", 17 << 20), "at most 16 MB"),
    "folders 20 deep": (_deep_folders, "nested deeper"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_validate_runs_and_reads_nothing_of_a_hostile_folder(sandbox, case):
    setup, fragment = CASES[case]
    args = setup(sandbox)
    refused(sandbox, "validate", *args, "--no-progress", "--samples", "1",
            fragments=(fragment,))  # fmt: skip


def test_the_eval_payload_would_create_the_canary(sandbox):
    """The canary is a real witness: the reported payload, expanded by xacro itself past
    the subset check (the limited child alone), creates it. validate refuses that file."""
    from meii_model.engines import xacro_engine, xacro_sandbox

    _xacro(_eval_exploit)(sandbox)
    template = xacro_engine.read_template(sandbox.root / "build" / XACRO)
    xacro_sandbox.expand_limited(template, {})
    assert sandbox.canary.exists()
    sandbox.canary.unlink()
    refused(sandbox, "validate", "build", "--no-progress", fragments=("$(eval",))


def test_the_report_goes_nowhere_else_inside_dir(sandbox):
    """validate writes inside DIR only its own validation.json."""
    refused(sandbox, "validate", "build", "--json", "build/meshes/report.json",
            fragments=("inside the input folder",))  # fmt: skip


def test_an_intact_build_passes_every_check_before_the_engines(small_build):
    """What the writer emits (every format, meshes) is inside every limit and subset."""
    from meii_model.validate.confine import check_build_files
    from meii_model.writers.manifest import read_manifest

    manifest = read_manifest(small_build)
    assert check_build_files(small_build, manifest, "-") == Path("-")
    assert CANARY not in os.listdir(small_build)

"""Expanding a xacro file that came with a build folder: confined, with limits.

A xacro file is a program: ``${'x' * 10**10}`` asks for 10 GB, ``<xacro:include
filename="/etc/passwd"/>`` reads a file anywhere, ``load_yaml`` too. Before expanding the
xacro copy of a build, :func:`check_confined` refuses (one line) an include that is not a
plain relative path inside the build folder (no substitution, no ``..``, no symbolic link)
and an expression that reaches for files or Python internals (``load_yaml``,
``abs_filename``, ``__``). :func:`expand_untrusted` then runs the expansion
(:func:`meii_model.engines.xacro_engine.expand`) in a child process whose address space and
CPU time are limited (:data:`MEMORY_LIMIT`, :data:`CPU_SECONDS`); hitting a limit is an
InputError saying which.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from lxml import etree

from meii_model.errors import InputError

#: Address space of the child (bytes): the expansion of the model's xacro needs ~60 MB.
MEMORY_LIMIT = 1 << 30
#: CPU time of the child (s): the expansion takes ~0.2 s.
CPU_SECONDS = 20
#: Wall time (s) before the child is killed (a child that sleeps uses no CPU).
WALL_SECONDS = 60
XACRO_NS = "http://www.ros.org/wiki/xacro"
_EXPRESSION = re.compile(r"\$\{([^}]*)\}")
_FORBIDDEN = ("load_yaml", "abs_filename", "__", "import")


def _strings(root: etree._Element):
    for element in root.iter():
        if isinstance(element.tag, str):
            yield from element.attrib.values()
        if element.text:
            yield element.text
        if element.tail:
            yield element.tail


def check_confined(root: etree._Element, template_path: Path, build_dir: Path) -> None:
    """Refuse what would make the expansion read outside ``build_dir`` (module docstring)."""
    from meii_model.writers.manifest_check import inside

    name = template_path.name
    for text in _strings(root):
        for expression in _EXPRESSION.findall(text):
            found = next((word for word in _FORBIDDEN if word in expression), None)
            if found is not None:
                raise InputError(f"xacro {name}: expression ${{{expression[:60]}}} uses "
                                 f"{found!r}; not allowed in a build's xacro (it could read "
                                 "files outside the build folder)")  # fmt: skip
    for include in root.iter(f"{{{XACRO_NS}}}include"):
        filename = include.get("filename", "")
        if "$" in filename or not filename:
            raise InputError(f"xacro {name}: include filename={filename!r}: only a plain "
                             "relative path inside the build folder is allowed")  # fmt: skip
        base = template_path.parent.resolve()
        target = Path(os.path.normpath(base / filename))
        root_dir = Path(build_dir).resolve()
        if Path(filename).is_absolute() or not target.is_relative_to(root_dir):
            raise InputError(f"xacro {name}: include filename={filename!r}: outside the build "
                             "folder; validate reads nothing outside it")  # fmt: skip
        inside(root_dir, target.relative_to(root_dir).as_posix(), f"xacro include {filename}")


def _limits() -> None:  # pragma: no cover - runs in the child
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    resource.setrlimit(resource.RLIMIT_CPU, (CPU_SECONDS, CPU_SECONDS))


def expand_untrusted(template, args: dict | None, build_dir: Path) -> bytes:
    """The URDF bytes of a build's xacro :class:`~meii_model.engines.xacro_engine.Template`
    expanded with ``args``, checked by :func:`check_confined` and run in a limited child."""
    check_confined(template.root, template.path, build_dir)
    request = json.dumps({"path": str(template.path), "args": args or {}})
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    name = template.path.name
    try:
        done = subprocess.run(
            [sys.executable, "-m", __name__], input=request.encode(), capture_output=True,
            timeout=WALL_SECONDS, preexec_fn=_limits if os.name == "posix" else None, env=env,
            check=False,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        raise InputError(f"xacro {name}: the expansion took longer than {WALL_SECONDS} s; "
                         "stopped") from None  # fmt: skip
    if done.returncode == 0:
        return done.stdout
    message = done.stderr.decode("utf-8", "replace").strip().splitlines()
    if done.returncode == 3 or (message and "MemoryError" in message[-1]):
        raise InputError(f"xacro {name}: the expansion needs more than {MEMORY_LIMIT >> 20} MB "
                         "of memory (the limit for a build's xacro); stopped")  # fmt: skip
    if done.returncode in (-24, -9):  # SIGXCPU, or the hard CPU limit's SIGKILL
        raise InputError(f"xacro {name}: the expansion needs more than {CPU_SECONDS} s of CPU "
                         "time (the limit for a build's xacro); stopped")  # fmt: skip
    detail = message[-1] if message else f"exit code {done.returncode}"
    raise InputError(f"xacro {name}: {detail.removeprefix(f'xacro {name}: ')}")


def _caused_by_memory(exc: BaseException | None) -> bool:  # pragma: no cover - in the child
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, MemoryError) or isinstance(getattr(exc, "exc", None), MemoryError):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def _child() -> int:  # pragma: no cover - runs in the child
    request = json.loads(sys.stdin.buffer.read())
    try:
        from meii_model.engines.xacro_engine import expand

        data = expand(request["path"], request["args"])
    except MemoryError:
        return 3
    except InputError as exc:
        if _caused_by_memory(exc):
            return 3
        sys.stderr.write(" ".join(str(exc).split()) + "\n")
        return 2
    except Exception as exc:  # noqa: BLE001 - the parent reports it in one line
        sys.stderr.write(f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:500] + "\n")
        return 4
    sys.stdout.buffer.write(data)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_child())

"""Expanding a xacro file that came with a build folder: checked first, then run with limits.

A xacro file is a program: ``$(eval ...)`` runs Python, ``<xacro:include filename="/etc/passwd"/>``
reads a file anywhere, ``${'x' * 10**10}`` asks for 10 GB. :func:`expand_untrusted` first
refuses (one line, the line and the construct named) anything outside the xacro this
project writes (:func:`meii_model.engines.xacro_subset.check_subset`: properties, arguments,
arithmetic on them, the file's own macros; no include, no substitution but ``$(arg)``, no
Python name), and the manifest's argument values that are not plain text. Only then is the
expansion (:func:`meii_model.engines.xacro_engine.expand`) run, by :func:`expand_limited`,
in a child process whose address space and CPU time are limited (:data:`MEMORY_LIMIT`,
:data:`CPU_SECONDS`): a second wall, for what the check lets through; hitting a limit is
an InputError saying which.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

from meii_model.errors import InputError, shown

#: Address space of the child (bytes): the expansion of the model's xacro needs ~60 MB.
MEMORY_LIMIT = 1 << 30
#: CPU time of the child (s): the expansion takes ~0.2 s.
CPU_SECONDS = 20
#: Wall time (s) before the child is killed (a child that sleeps uses no CPU).
WALL_SECONDS = 60
XACRO_NS = "http://www.ros.org/wiki/xacro"
#: What a xacro argument's value may be: a number, a name, a relative path or a
#: ``package://`` prefix (the writer's mesh_prefix), at most 200 characters.
ARG_VALUE = re.compile(r"^[A-Za-z0-9_.:/+-]{0,200}$")


def check_args(args: dict | None, name: str) -> None:
    """Refuse argument values (the manifest's ``xacro_args``) that are not plain text."""
    for key, value in (args or {}).items():
        if not isinstance(value, str | int | float) or isinstance(value, bool) or (
                isinstance(value, str) and not ARG_VALUE.match(value)):  # fmt: skip
            raise InputError(f"xacro {name}: argument {shown(key, 40)} = {shown(value)}: a "
                             "number, a name or a relative path is allowed")  # fmt: skip


def _limits() -> None:  # pragma: no cover - runs in the child
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    resource.setrlimit(resource.RLIMIT_CPU, (CPU_SECONDS, CPU_SECONDS))


def expand_untrusted(template, args: dict | None, build_dir: Path) -> bytes:
    """The URDF bytes of a build's xacro :class:`~meii_model.engines.xacro_engine.Template`
    expanded with ``args``: checked (:func:`check_subset`, :func:`check_args`), then run in
    a limited child (:func:`expand_limited`). ``build_dir``: the folder it came from."""
    from meii_model.engines.xacro_subset import check_subset

    del build_dir  # nothing outside the file is read: no include survives the check
    check_subset(template.root, template.path.name)
    check_args(args, template.path.name)
    return expand_limited(template, args)


#: Expansions already made in this process, by the checked tree's bytes, the arguments and
#: the file's path (all the child reads; xacro writes the path into its header comment):
#: the same request gives the same URDF, and validating a folder again need not start a
#: child again (about 0.4 s each).
_EXPANDED: dict[str, bytes] = {}


def expand_limited(template, args: dict | None) -> bytes:
    """The expansion of ``template`` with ``args`` in a child process limited in memory and
    CPU time (module docstring); InputError naming the limit hit. The child is given the
    template's tree as bytes, not its path: it expands what was checked, not the file as it
    may be by then. A successful expansion is kept for the same request (:data:`_EXPANDED`)."""
    from meii_model.engines.xacro_engine import template_bytes

    xml = template_bytes(template).decode("utf-8")
    key = hashlib.sha256(json.dumps([xml, args or {}, str(template.path)],
                                    sort_keys=True).encode()).hexdigest()  # fmt: skip
    if key not in _EXPANDED:
        _EXPANDED[key] = _expand_in_child(template, args, xml)
    return _EXPANDED[key]


def _expand_in_child(template, args: dict | None, xml: str) -> bytes:
    request = json.dumps({"path": str(template.path), "args": args or {}, "xml": xml})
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
        from meii_model.engines.xacro_engine import expand, template_from_bytes

        data = expand(template_from_bytes(request["xml"].encode("utf-8"), request["path"]),
                      request["args"])  # fmt: skip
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

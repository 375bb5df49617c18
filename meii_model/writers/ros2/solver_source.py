"""The joint-state node's solver as Python source that runs without meii_model (docs/ros.md).

A ROS machine has no meii_model, so the description package carries its own copy of what the
node computes: ``scripts/meii_joint_states.py``, written here from the project's own code.
Its definitions are taken from the syntax trees of the modules the node's solve runs
through: the closed-form and Newton kernels of ``kinematics/rps_fast.py``, the solver and its
checks of ``kinematics/rps.py`` (working mode, rail travel, continuation), the serial map
(q9..q17), the rotations, and :mod:`.joint_states` (``JointStateSolver``, ``CommandState``).
The build's parameters (Table 5 and the solver conventions), the RPS geometry (Eq. 1) and
Table 6 are written as literals in place of the code that computes them. Nothing is written
twice by hand: the file is the project's solver, so the node publishes what
``JointStateSolver`` computes (tests/writers/test_ros2_solver.py runs it in a Python without
meii_model and compares).

The file imports only numpy and the standard library, and is written by ``ast.unparse`` from
a syntax tree (the same model gives the same bytes); the sources' comments are not carried,
their docstrings are. It must parse with Python 3.10's grammar (ROS 2 Humble's Python).
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import textwrap
from types import ModuleType

import numpy as np

from meii_model import __version__, errors
from meii_model import params as params_module
from meii_model.kinematics import rotations, rps, rps_fast, serial, serial_map
from meii_model.robot.model import RobotModel
from meii_model.writers.ros2 import joint_states

#: The generated file, beside the node in ``scripts/`` (installed into lib/<package>/).
SOLVER = "meii_joint_states.py"
#: The oldest Python it must parse with: ROS 2 Humble's (Ubuntu 22.04).
OLDEST_PYTHON = (3, 10)

#: What the build's values replace: these definitions compute the parameter set and the
#: geometry, which the file carries as literals.
_PARAMS_GLUE = '''
@dataclass(frozen=True)
class Params:
    """The groups of meii_model.params.Params the solver reads, with this build's values."""

    kin: KinematicParams
    solver: SolverConventions
'''
_KERNEL_GLUE = '''
KERNEL = Kernel(GEOMETRY)


def geometry(params: Params = DEFAULT) -> Geometry:
    """The geometry of Eq. 1 for this build's parameters (the file is made for one set)."""
    return GEOMETRY


def kernel(params: Params = DEFAULT) -> Kernel:
    """The RPS kernels' constants for this build's parameters."""
    return KERNEL
'''


@functools.lru_cache(maxsize=32)
def _copy(module: ModuleType, names: tuple[str, ...] | None = None, omit: tuple[str, ...] = (),
          drop_methods: tuple[str, ...] = ()) -> tuple[ast.stmt, ...]:  # fmt: skip
    """The top-level definitions of ``module`` (all, or those defining ``names``), without
    its imports, docstring and ``__all__``; ``module.attr`` of a copied module becomes
    ``attr``; the methods ``drop_methods`` of its classes are left out. Cached: the trees
    returned are never changed."""
    tree = ast.parse(inspect.getsource(module))
    aliases = _module_aliases(tree)
    kept = []
    for statement in tree.body:
        defined = _defined_names(statement)
        if not defined or "__all__" in defined or defined & set(omit):
            continue
        if names is not None and not defined & set(names):
            continue
        _refuse_project_imports(statement, module)
        if aliases:
            statement = _Flatten(aliases).visit(statement)
        if isinstance(statement, ast.ClassDef) and drop_methods:
            statement.body = [s for s in statement.body
                              if not (isinstance(s, ast.FunctionDef) and s.name in drop_methods)]
        kept.append(statement)
    if names is not None:
        missing = set(names) - set().union(*(_defined_names(s) for s in kept))
        if missing:
            raise RuntimeError(f"{module.__name__} defines none of {sorted(missing)}")
    return tuple(kept)


def _defined_names(statement: ast.stmt) -> set[str]:
    """The names a top-level statement binds (empty for imports and docstrings)."""
    if isinstance(statement, ast.FunctionDef | ast.ClassDef):
        return {statement.name}
    if isinstance(statement, ast.Assign | ast.AnnAssign):
        targets = statement.targets if isinstance(statement, ast.Assign) else [statement.target]
        return {node.id for t in targets for node in ast.walk(t) if isinstance(node, ast.Name)}
    return set()


def _module_aliases(tree: ast.Module) -> set[str]:
    """Names under which a module imports another module of the project (``rps_fast``)."""
    found = set()
    for statement in tree.body:
        if isinstance(statement, ast.ImportFrom) and (statement.module or "").startswith(
                "meii_model"):  # fmt: skip
            found.update(a.asname or a.name for a in statement.names
                         if f"{statement.module}.{a.name}" in _PROJECT_MODULES)  # fmt: skip
    return found


def _refuse_project_imports(statement: ast.stmt, module: ModuleType) -> None:
    for node in ast.walk(statement):
        if isinstance(node, ast.Import | ast.ImportFrom):
            targets = [node.module or ""] if isinstance(node, ast.ImportFrom) else [
                a.name for a in node.names]  # fmt: skip
            if any(t.split(".")[0] == "meii_model" for t in targets):
                raise RuntimeError(f"{module.__name__}: an import of meii_model inside a "
                                   "definition the ROS 2 node's solver copies")  # fmt: skip


class _Flatten(ast.NodeTransformer):
    """``rps_fast.inverse`` -> ``inverse``: every copied module shares one namespace."""

    def __init__(self, aliases: set[str]) -> None:
        self.aliases = aliases

    def visit_Attribute(self, node: ast.Attribute) -> ast.AST:
        if isinstance(node.value, ast.Name) and node.value.id in self.aliases:
            return ast.copy_location(ast.Name(id=node.attr, ctx=node.ctx), node)
        return self.generic_visit(node)


def literal(value) -> ast.expr:
    """The expression that rebuilds ``value``: dataclass instances as calls with keywords,
    arrays as ``np.array([...])``, floats by their exact repr (ints, strings, tuples too)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return ast.Call(func=ast.Name(id=type(value).__name__, ctx=ast.Load()), args=[],
                        keywords=[ast.keyword(arg=f.name, value=literal(getattr(value, f.name)))
                                  for f in dataclasses.fields(value)])  # fmt: skip
    if isinstance(value, np.ndarray):
        array = ast.Attribute(value=ast.Name(id="np", ctx=ast.Load()), attr="array",
                              ctx=ast.Load())  # fmt: skip
        return ast.Call(func=array, args=[literal(value.tolist())], keywords=[])
    if isinstance(value, list | tuple):
        kind = ast.List if isinstance(value, list) else ast.Tuple
        return kind(elts=[literal(v) for v in value], ctx=ast.Load())
    if isinstance(value, bool | str) or value is None:
        return ast.Constant(value=value)
    if isinstance(value, int | np.integer):
        return ast.Constant(value=int(value))
    if isinstance(value, float | np.floating) and np.isfinite(value):
        return ast.Constant(value=float(value))
    raise TypeError(f"no literal for {value!r}")


def _assign(name: str, value) -> ast.Assign:
    statement = ast.Assign(targets=[ast.Name(id=name, ctx=ast.Store())], value=literal(value))
    return ast.fix_missing_locations(statement)  # unparse reads an assignment's line


def _imports(modules: tuple[ModuleType, ...]) -> list[ast.stmt]:
    """The sources' imports of numpy and the standard library, once each, in a fixed order."""
    seen: dict[str, ast.stmt] = {}
    for module in modules:
        for statement in ast.parse(inspect.getsource(module)).body:
            if isinstance(statement, ast.Import | ast.ImportFrom):
                top = (statement.module or "") if isinstance(statement, ast.ImportFrom) else \
                    statement.names[0].name  # fmt: skip
                if top.split(".")[0] in ("meii_model", "__future__"):
                    continue
                for alias in statement.names:
                    one = type(statement)(names=[alias], **(
                        {"module": statement.module, "level": 0}
                        if isinstance(statement, ast.ImportFrom) else {}))  # fmt: skip
                    seen.setdefault(ast.unparse(one), one)
    ordered = sorted(seen.items(), key=lambda kv: (kv[0].startswith("import numpy"), kv[0]))
    return [statement for _, statement in ordered]


_SOURCES = (errors, params_module, rotations, serial, rps, rps_fast, serial_map, joint_states)
_PROJECT_MODULES = {m.__name__ for m in _SOURCES}


def solver_module(model: RobotModel) -> ast.Module:
    """The syntax tree of ``scripts/meii_joint_states.py`` for ``model``'s build (without
    source locations: it is written by ``ast.unparse``)."""
    return _solver_tree(model.params, model.robot_name, model.arm)


@functools.lru_cache(maxsize=8)
def _solver_tree(params: params_module.Params, robot_name: str, arm: str) -> ast.Module:
    doc = "\n\n".join(textwrap.fill(paragraph, 92) for paragraph in (
        f"Joint states of {robot_name} ({arm} arm) for the ROS 2 node: the RPS wrist "
        "solved, all 18 joints out.",
        f"Generated by meii-model {__version__} from its own solver "
        "(meii_model.kinematics.rps, rps_fast, serial_map and "
        "meii_model.writers.ros2.joint_states), with this build's parameters, geometry and "
        "Table 6 written as literals. Needs only numpy and the standard library. Do not "
        "edit: build the package again (meii-model build --formats ros2).",
    )) + "\n"  # fmt: skip
    body: list[ast.stmt] = [
        ast.Expr(value=ast.Constant(value=doc)),
        ast.ImportFrom(module="__future__", names=[ast.alias(name="annotations")], level=0),
        *_imports(_SOURCES),
        *_copy(errors, ("MeiiError", "InputError", "SolverError")),
        *_copy(params_module, ("TWO_PI_3", "KinematicParams", "SolverConventions")),
        *ast.parse(_PARAMS_GLUE).body,
        _assign("DEFAULT", params_module.Params(kin=params.kin, solver=params.solver)),
        *_copy(rotations),
        *_copy(serial, ("REVOLUTE", "UNITS", "unit_of", "Coordinate", "ring_mount_rotation")),
        _assign("COORDINATES", serial.COORDINATES),
        *_copy(rps, ("Geometry",), drop_methods=("from_params",)),
        _assign("GEOMETRY", rps.geometry(params)),
        *_copy(rps_fast),
        *ast.parse(_KERNEL_GLUE).body,
        *_copy(rps, omit=("Geometry", "geometry", "kernel")),
        *_copy(serial_map),
        *_copy(joint_states),
    ]
    _check_unique(body)
    return ast.Module(body=body, type_ignores=[])


def _check_unique(body: list[ast.stmt]) -> None:
    seen: set[str] = set()
    for statement in body:
        names = _defined_names(statement)
        if names & seen:
            raise RuntimeError(f"the ROS 2 node's solver defines {sorted(names & seen)} twice")
        seen |= names


def solver_bytes(model: RobotModel) -> bytes:
    """``scripts/meii_joint_states.py``: the source, UTF-8, final newline."""
    return _solver_text(model.params, model.robot_name, model.arm)


@functools.lru_cache(maxsize=8)
def _solver_text(params: params_module.Params, robot_name: str, arm: str) -> bytes:
    return (ast.unparse(_solver_tree(params, robot_name, arm)) + "\n").encode("utf-8")


def clear_caches() -> None:
    """Forget the parsed sources and the files written from them (a process whose sources
    changed writes them afresh)."""
    for cached in (_copy, _solver_tree, _solver_text):
        cached.cache_clear()


__all__ = ["OLDEST_PYTHON", "SOLVER", "clear_caches", "literal", "solver_bytes", "solver_module"]

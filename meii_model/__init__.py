"""meii-model: the MAHI Exo-II model toolchain.

Data flow, one subpackage per stage (docs/conventions.md, "The package's layout"):
``files`` (under everything) -> ``params`` -> ``kinematics`` -> ``robot`` (the model) ->
``dynamics`` -> ``writers/<format>`` -> ``engines`` -> ``validate``, with ``commands`` on top.

The public solver API (``solve_rps``, ``serial_from_rps``, ...) is loaded on first use, so
that importing the package (and every ``meii-model`` command) stays cheap.
"""

__version__ = "0.1.0"

_LAZY = {
    "RPSSolution": "meii_model.kinematics.rps",
    "Status": "meii_model.kinematics.rps",
    "solve_rps": "meii_model.kinematics.rps",
    "rps_from_serial": "meii_model.kinematics.serial_map",
    "serial_from_rps": "meii_model.kinematics.serial_map",
}

__all__ = ["__version__", *sorted(_LAZY)]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'meii_model' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])

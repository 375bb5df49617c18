"""meii-model: the MAHI Exo-II model toolchain.

Data flow: ``params`` -> ``kinematics`` -> ``model`` -> ``writers/<format>`` -> ``validate``.
"""

__version__ = "0.1.0"

from meii_model.kinematics.rps import RPSSolution, Status, solve_rps  # noqa: E402
from meii_model.kinematics.serial_map import rps_from_serial, serial_from_rps  # noqa: E402

__all__ = [
    "RPSSolution", "Status", "__version__", "rps_from_serial", "serial_from_rps", "solve_rps",
]

"""meii-model: the MAHI Exo-II model toolchain.

Data flow: ``params`` -> ``kinematics`` -> ``model`` -> ``writers/<format>`` -> ``validate``.
"""

__version__ = "0.1.0"

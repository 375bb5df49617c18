"""The ROS 2 description package (``--formats ...,ros2``), a format writer like the others.

- :mod:`.package`: the writer (``FILENAME``, ``USES_MESHES``, ``IN_DEFAULT_BUILD``, ``write``):
  ``<package>/`` (``--package-name``, else ``meii_exo_<arm>_description``) with package.xml,
  CMakeLists.txt, urdf/, meshes/, srdf/, launch/, rviz/, config/ and the joint-state node;
- :mod:`.joint_states`: consistent joint states (the wrist solved) for the node;
- :mod:`.solver_source`: the node's solver, written from the project's own code with the
  build's constants, so that the package runs without meii_model;
- ``package_files/``: the package's node, launch file and RViz configuration.
"""

from meii_model.writers.ros2.package import (
    EXEC_DEPENDS,
    FILENAME,
    GRID_PLANES,
    IN_DEFAULT_BUILD,
    LAUNCH,
    NODE,
    RVIZ,
    SHARE_FOLDERS,
    SOLVER,
    TAKES_MESH_DIR,
    USES_MESHES,
    cmake_lists,
    launch_bytes,
    package_name,
    package_xml,
    rviz_bytes,
    with_constants,
    write,
)

__all__ = [
    "EXEC_DEPENDS", "FILENAME", "GRID_PLANES", "IN_DEFAULT_BUILD", "LAUNCH", "NODE", "RVIZ",
    "SHARE_FOLDERS", "SOLVER", "TAKES_MESH_DIR", "USES_MESHES", "cmake_lists", "launch_bytes",
    "package_name", "package_xml", "rviz_bytes", "with_constants", "write",
]  # fmt: skip

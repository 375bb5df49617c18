"""The ROS 2 description package (``--formats ...,ros2``), a format writer like the others.

- :mod:`.package`: the writer (``FILENAME``, ``USES_MESHES``, ``IN_DEFAULT_BUILD``, ``write``):
  ``meii_exo_<arm>_description/`` with package.xml, CMakeLists.txt, urdf/, meshes/, srdf/,
  launch/, rviz/ and the joint-state node;
- :mod:`.joint_states`: consistent joint states (the wrist solved) for the node;
- ``package_files/``: the package's static files, copied as they are.
"""

from meii_model.writers.ros2.package import (
    EXEC_DEPENDS,
    FILENAME,
    IN_DEFAULT_BUILD,
    LAUNCH,
    NODE,
    RVIZ,
    SHARE_FOLDERS,
    TAKES_MESH_DIR,
    USES_MESHES,
    cmake_lists,
    package_name,
    package_xml,
    write,
)

__all__ = [
    "EXEC_DEPENDS", "FILENAME", "IN_DEFAULT_BUILD", "LAUNCH", "NODE", "RVIZ", "SHARE_FOLDERS",
    "TAKES_MESH_DIR", "USES_MESHES", "cmake_lists", "package_name", "package_xml", "write",
]  # fmt: skip

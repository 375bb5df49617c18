"""Loaders for the real engines that judge the files, one module per backend.

Every module (``yourdfpy_engine``, ``pinocchio_engine``, ``mujoco_engine``, ``xacro_engine``,
``opensim_engine``) has the same signature::

    load(path: Path) -> Engine

where an ``Engine`` has ``name: str`` and ``link_poses(q) -> dict[str, np.ndarray]``: the
world pose (N, 4, 4) of every body named like the model's bodies, for coordinates ``q``
(N, 18) in the order q1..q18 (names in ``meii_model.kinematics.serial.COORDINATE_NAMES``).
Engines are imported lazily so the library runs without the optional extras.
"""

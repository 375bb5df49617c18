"""Loaders for the real engines that judge the files, one module per backend.

Every module (``yourdfpy_engine``, ``pinocchio_engine``, ``mujoco_engine``, ``xacro_engine``,
``opensim_engine``) has the same entry point::

    load(path: Path, meshes: bool = False, **backend_options) -> Engine

``meshes``: True requires the file's meshes (an InputError names the first missing one),
False (the default: validation checks kinematics and dynamics) ignores them. yourdfpy, MuJoCo
and the xacro expansion (read by yourdfpy) honour it; Pinocchio (its kinematic and dynamic
model needs no mesh) and OpenSim (which looks for the meshes itself and logs a missing one)
accept and ignore it. The only backend option is xacro's ``args`` (keyword only): the xacro
arguments of the expansion.

An ``Engine`` has ``name: str`` and ``link_poses(q) -> dict[str, np.ndarray]``: the world
pose (N, 4, 4) of every body named like the model's bodies, for coordinates ``q`` (N, 18)
in the order q1..q18 (names in ``meii_model.kinematics.serial.COORDINATE_NAMES``); the
Pinocchio, MuJoCo and OpenSim engines also have ``dynamics`` (M(q), g(q)). What the
backends share is in ``_common``. A build's xacro copy from someone else is checked against
the subset this project writes (``xacro_subset``) and expanded in a limited child process
(``xacro_sandbox``) before any engine reads it. Engines are imported lazily so the library
runs without the optional extras (``pip install 'meii-model[engines]'`` installs OpenSim,
Pinocchio and MuJoCo).

May import every stage up to ``writers`` (an engine reads what a writer wrote); never
``validate`` or ``commands``.
"""

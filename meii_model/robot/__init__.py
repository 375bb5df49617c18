"""The robot: one format-neutral model of the MAHI Exo-II, and its physical data.

- :mod:`.model`: :class:`~.model.RobotModel` (bodies, joints, coordinates, loop closures,
  friction), built by :func:`~.model.build_model` for either arm (the left one as the
  mirror image of the right, :func:`~.model.mirror_model`);
- :mod:`.subject`: the subject's passive settings and neutral pose, from a TOML file;
- :mod:`.physics`: the robot as a simulated body: hard stops, and Table 2's friction in
  the forms the formats can hold;
- :mod:`.meshes`: link meshes made from the paper's dimensions, and users' meshes checked.

May import: ``meii_model.errors``, ``meii_model.files``, ``meii_model.params`` and
``meii_model.kinematics`` (the model is built from the kinematics).
"""

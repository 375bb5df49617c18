"""Each command's own work, above the library's stages.

The command line (``cli/``) only parses arguments and calls these:

- :mod:`.build`: one arm's files into a folder (``meii-model build``);
- :mod:`.pose_csv`: wrist poses to and from CSV (``meii-model solve --input``);
- :mod:`.render`: a picture of a build at a pose (``meii-model render``);
- :mod:`.meshes`: both arms' generated meshes into a folder (``meii-model meshes``);
- :mod:`.motion`: recordings to OpenSim motion and states files (``meii-model motion``);
- :mod:`.inverse_dynamics`: actuator forces along a recording, or at one pose
  (``meii-model dynamics``);
- :mod:`.coupling`: the exo on a person's arm model (``meii-model couple``);
- :mod:`.moco`: OpenSim Moco studies of a recording (``meii-model moco``);
- :mod:`.release`: the reproducible archive of built models (``make artifacts``);
- :mod:`.number_text`: numbers printed for people.

May import every stage: ``errors``, ``files``, ``params``, ``kinematics``, ``robot``,
``dynamics``, ``writers``, ``engines`` and ``validate``. Nothing below imports from here.
"""

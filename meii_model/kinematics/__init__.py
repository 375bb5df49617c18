"""Kinematics of the MAHI Exo-II: the serial chain and the RPS wrist (Section 2).

The serial chain's frames (Table 7, Eq. 1), the RPS wrist's solution (Section 2.2) and the
map between them (Section 2.3), with their velocity maps. May import ``meii_model.errors``,
``meii_model.files`` and ``meii_model.params`` only: the robot model is built from these.
"""

"""Kinematics of the MAHI Exo-II: the serial chain and the RPS wrist (Section 2)."""

"""The robot: DH models, the SymPy derivation, generated kinematics, IK, gravity, workspace."""

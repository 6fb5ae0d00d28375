"""The arm model: D-H kinematics, IK, dynamics, URDF/Drake plant, error model, CAN interface."""

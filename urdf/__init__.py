"""The arm, gripper and scene assets (package data)."""

"""The straight tool line's poses against scipy's rotation slerp (the implementation it replaced)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from kejia_arm.planning.grasping.straight_moves import tool_line


def test_tool_line_matches_scipys_slerp_and_linear_position(rng: np.random.Generator) -> None:
    """Seeded pairs of poses (turns up to 180 deg included): every pose of the line has scipy Slerp's rotation
    and the linearly interpolated position to 1e-9, is orthonormal, and the last is X_b exactly."""
    s = np.linspace(0, 1, 11)[1:]
    for _ in range(50):
        R = Rotation.random(2, random_state=int(rng.integers(1 << 31)))
        X_a, X_b = np.eye(4), np.eye(4)
        X_a[:3, :3], X_b[:3, :3] = R.as_matrix()
        X_a[:3, 3], X_b[:3, 3] = rng.uniform(-0.5, 0.5, (2, 3))
        ref = Slerp([0.0, 1.0], R)(s).as_matrix()
        poses = tool_line(X_a, X_b, s)
        assert len(poses) == len(s)
        for X, R_ref, f in zip(poses, ref, s, strict=True):
            np.testing.assert_allclose(X[:3, :3], R_ref, atol=1e-9)
            np.testing.assert_allclose(X[:3, 3], (1 - f) * X_a[:3, 3] + f * X_b[:3, 3], atol=1e-12)
            np.testing.assert_allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3), atol=1e-12)
            np.testing.assert_array_equal(X[3], [0, 0, 0, 1])
        np.testing.assert_array_equal(poses[-1], X_b)

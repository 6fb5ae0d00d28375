"""Depth image -> world points (``planning/perception/point_cloud.py``), checked by projecting back."""

from __future__ import annotations

import numpy as np

from kejia_arm.planning.perception.point_cloud import Intrinsics, depth_to_cloud


def test_depth_to_cloud_projects_back_onto_the_pixel_centres(rng: np.random.Generator) -> None:
    """Seeded depth images (with holes: 0, inf, nan) and camera poses: each valid pixel gives one point, which
    the inverse pose and the pinhole model put back at its pixel's centre (to 1e-9 px) and depth (to 1e-12 m),
    with that pixel's colour."""
    K = Intrinsics.centred(64, 48, 55.0)
    for _ in range(5):
        depth = rng.uniform(0.4, 3.0, (48, 64))
        holes = rng.random(depth.shape)
        depth[holes < 0.05], depth[(holes > 0.05) & (holes < 0.08)], depth[holes > 0.97] = 0.0, np.inf, np.nan
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = Q * np.sign(np.linalg.det(Q)), rng.uniform(-1, 1, 3)
        rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
        c = depth_to_cloud(depth, K, X, rgb)
        valid = np.isfinite(depth) & (depth > 0)
        assert len(c) == valid.sum() and np.all(valid[c.pixels[:, 0], c.pixels[:, 1]])
        p_C = (c.points - X[:3, 3]) @ X[:3, :3]
        np.testing.assert_allclose(p_C[:, 2], depth[c.pixels[:, 0], c.pixels[:, 1]], atol=1e-12)
        np.testing.assert_allclose(K.fx * p_C[:, 0] / p_C[:, 2] + K.cx - 0.5, c.pixels[:, 1], atol=1e-9)
        np.testing.assert_allclose(K.fy * p_C[:, 1] / p_C[:, 2] + K.cy - 0.5, c.pixels[:, 0], atol=1e-9)
        np.testing.assert_array_equal(c.colors, rgb[c.pixels[:, 0], c.pixels[:, 1]] / 255.0)

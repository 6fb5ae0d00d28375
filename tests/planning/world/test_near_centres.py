"""The accounted-space test of the build reads, for each shape, only the block of voxel centres round its box along
W's axes (perceived._near_centres). Over seeded grids and shapes (boxes, cylinders, spheres and meshes at random
poses, some sticking out of the grid, some outside it, margins from 0 to 5 cm): the mask must be _near_any's of every
centre, exactly, and must agree with the exact distance (shape_distance) taken of every centre by itself."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kejia_arm.planning.world import perceived as P
from kejia_arm.planning.world.perceived import GridSpec, shape_distance
from kejia_arm.planning.world.scene import Box, Cylinder, Mesh, Sphere, pose
from tests.conftest import sized


def _shape(rng: np.random.Generator):
    kind = int(rng.integers(4))
    if kind == 0:
        return Box(tuple(float(x) for x in rng.uniform(0.005, 0.4, 3)))
    if kind == 1:
        return Cylinder(float(rng.uniform(0.005, 0.15)), float(rng.uniform(0.01, 0.4)))
    if kind == 2:
        return Sphere(float(rng.uniform(0.005, 0.15)))
    v = rng.uniform(-0.1, 0.1, (8, 3)) + rng.uniform(-0.05, 0.05, 3)  # a hull not centred on its frame
    return Mesh(Path("hull.obj"), 1.0, v)


def test_the_block_test_is_every_centres_test() -> None:
    rng = np.random.default_rng(2412)
    hits = edge = 0
    for _ in range(sized(4000, 1000)):
        voxel = float(rng.choice([0.01, 0.02, 0.035]))
        lo = rng.uniform(-0.5, 0.5, 3)
        grid = GridSpec(tuple(lo), tuple(lo + rng.uniform(0.1, 0.6, 3)), voxel)
        centres = grid.centres()
        flat = centres.reshape(-1, 3)
        shapes = []
        for _ in range(int(rng.integers(1, 6))):
            at = lo + rng.uniform(-0.2, 0.8, 3)
            entry = (_shape(rng), pose(at, rng.uniform(-np.pi, np.pi, 3)))
            shapes.append((*entry, float(rng.uniform(0.0, 0.05))) if rng.random() < 0.5 else entry)
        margin = float(rng.uniform(0.0, 0.05))
        got = P._near_centres(grid, centres, shapes, margin)
        np.testing.assert_array_equal(got, P._near_any(flat, shapes, margin))
        want = np.zeros(flat.shape[0], dtype=bool)
        for e in shapes:
            m = e[2] if len(e) > 2 else margin
            d = shape_distance(flat, e[0], e[1])
            want |= d <= m
            edge += int(np.sum(np.abs(d - m) < voxel))  # centres near the boundary: where a missed block would show
        np.testing.assert_array_equal(got, want)
        hits += int(got.sum())
    assert hits > 1000 and edge > 1000

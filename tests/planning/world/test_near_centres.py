"""The build's tests of which points lie within a margin of a few shapes, against the exact distances
(shape_distance, numpy) of every point to every shape, over seeded shapes (boxes, cylinders, spheres and meshes at
random poses, margins from 0 to 5 cm):

* the accounted-space test reads, for each shape, only the block of voxel centres round its box along W's axes
  (perceived._near_centres): the compiled test of the same centres, so the same mask as that test of every centre
  exactly;
* the self-filter's and the replacement's point test is compiled (perceived._near_any, _perceived.near_any): its
  frame change is not numpy's BLAS product, so a point whose distance lies within 1e-12 m of its margin may go either
  way; every other point must get the exact distances' verdict."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kejia_arm.errors import InputError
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
        want = np.zeros(flat.shape[0], dtype=bool)
        gap = np.full(flat.shape[0], np.inf)
        for e in shapes:
            m = e[2] if len(e) > 2 else margin
            d = shape_distance(flat, e[0], e[1])
            want |= d <= m
            gap = np.minimum(gap, np.abs(d - m))
            edge += int(np.sum(np.abs(d - m) < voxel))  # centres near the boundary: where a missed block would show
        np.testing.assert_array_equal(got, P._near_any(flat, shapes, margin))  # the compiled test of every centre
        sure = gap > 1e-12
        np.testing.assert_array_equal(got[sure], want[sure])  # and the exact distances' verdict off the boundary
        hits += int(got.sum())
    assert hits > 1000 and edge > 1000


def test_the_compiled_point_test_is_the_exact_distances() -> None:
    """perceived._near_any (compiled: _perceived.near_any) against shape_distance (numpy) of every point to every
    shape, over seeded point sets and shapes (boxes, cylinders, spheres, off-centre meshes; own margins and the
    default): the same verdict for every point whose distance is not within 1e-12 m of its margin. Many points are
    put within a millimetre of the boundary (on rays out of each shape), where a wrong distance would show."""
    rng = np.random.default_rng(2512)
    near_boundary = close_calls = 0
    for _ in range(sized(3000, 800)):
        shapes = []
        for _ in range(int(rng.integers(1, 14))):
            entry = (_shape(rng), pose(rng.uniform(-0.3, 0.3, 3), rng.uniform(-np.pi, np.pi, 3)))
            shapes.append((*entry, float(rng.uniform(0.0, 0.05))) if rng.random() < 0.5 else entry)
        margin = float(rng.uniform(0.0, 0.05))
        pts = rng.uniform(-0.6, 0.6, (int(rng.integers(1, 400)), 3))
        # points just inside and outside one shape's margin: along a ray from its centre, bisected onto the boundary
        e = shapes[int(rng.integers(len(shapes)))]
        m = e[2] if len(e) > 2 else margin
        dirs = rng.normal(size=(60, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        a, b = np.zeros(60), np.full(60, 2.0)
        c0 = np.asarray(e[1])[:3, 3]
        for _ in range(60):
            mid = (a + b) / 2
            inside = shape_distance(c0 + dirs * mid[:, None], e[0], e[1]) <= m
            a, b = np.where(inside, mid, a), np.where(inside, b, mid)
        edge = c0 + dirs * (a + rng.uniform(-1e-3, 1e-3, 60))[:, None]
        pts = np.concatenate([pts, edge])
        d = np.array([shape_distance(pts, s[0], s[1]) - (s[2] if len(s) > 2 else margin) for s in shapes])
        want = (d <= 0).any(axis=0)
        got = P._near_any(pts, shapes, margin)
        sure = np.abs(d).min(axis=0) > 1e-12
        np.testing.assert_array_equal(got[sure], want[sure])
        near_boundary += int(np.sum(np.abs(d).min(axis=0) < 1e-3))
        close_calls += int((~sure).sum())
    assert near_boundary > 20000 and close_calls < 50


def test_the_compiled_point_test_refuses_bad_arrays() -> None:
    import pytest

    from kejia_arm.planning.world import _perceived

    rows = P._shape_rows([(Box((0.1, 0.1, 0.1)), np.eye(4))], 0.01)
    pts, out = np.zeros((4, 3)), np.zeros(4, dtype=bool)
    _perceived.near_any(pts, rows, out)
    assert out.all()
    with pytest.raises(ValueError):
        _perceived.near_any(np.zeros((4, 2)), rows, out)
    with pytest.raises(ValueError):
        _perceived.near_any(pts, rows[:, :20].copy(), out)
    with pytest.raises(ValueError):
        _perceived.near_any(pts, rows, np.zeros(4))
    bad = rows.copy()
    bad[0, 0] = 7
    with pytest.raises(ValueError):
        _perceived.near_any(pts, bad, out)
    with pytest.raises(InputError):
        P._near_any(pts, [("not a shape", np.eye(4))], 0.0)

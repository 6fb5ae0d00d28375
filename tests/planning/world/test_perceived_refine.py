"""The perceived world's finer boxes (issue #24): occupied blocks cut in columns before their boxes are cut to the
points (a turned or curved face gets a staircase that follows it), and unseen voxels parted in sub-cells and carved
again (:func:`~kejia_arm.planning.world.perceived.refine_unseen`). Seeded scenes of turned boxes and cylinders on a
table, seen with Gaussian depth noise by the independent ray caster of ``test_perceived``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kejia_arm.errors import InputError
from kejia_arm.planning.world.perceived import (
    DepthView,
    GridSpec,
    build_perceived_world,
    refine_unseen,
    shape_distance,
)
from kejia_arm.planning.world.scene import Box, Cylinder, pose
from tests.planning.world.test_perceived import EYE, HIRES, TABLE, look_at, render

GRID = GridSpec((0.2, -0.3, 0.5), (0.8, 0.3, 0.7), 0.01)


def _scene(seed: int):
    """A table and four turned boxes or upright cylinders standing on it (each turned about the vertical)."""
    rng = np.random.default_rng(300 + seed)
    shapes = [TABLE]
    for _ in range(4):
        s = Box(tuple(rng.uniform(0.04, 0.1, 3))) if rng.random() < 0.5 else Cylinder(rng.uniform(0.025, 0.05), 0.12)
        half_h = s.size[2] / 2 if isinstance(s, Box) else s.length / 2
        c = [rng.uniform(0.3, 0.7), rng.uniform(-0.2, 0.2), 0.5 + half_h]
        shapes.append((s, pose(c, [0.0, 0.0, rng.uniform(-math.pi, math.pi)])))
    eyes = [EYE, look_at(np.array([1.3, 0.3, 1.3]), [0.5, 0.0, 0.5])]
    views = []
    for X in eyes:
        z = render(HIRES, X, shapes)
        views.append(DepthView(np.where(z > 0, z + rng.normal(0.0, 0.001, z.shape), 0.0), HIRES, X))
    return shapes, views, rng


def _outside(points: np.ndarray, shapes) -> np.ndarray:
    """How far (m) each point lies outside every shape (negative: inside one)."""
    return np.min([shape_distance(points, s, X) for s, X in shapes], axis=0)


def _surface_samples(obstacles, rng, n: int = 40) -> np.ndarray:
    """Points drawn on the faces of axis-aligned box obstacles."""
    out = []
    for o in obstacles:
        half = np.asarray(o.shape.size) / 2
        u = rng.uniform(-1.0, 1.0, (n, 3))
        ax = rng.integers(0, 3, n)
        u[np.arange(n), ax] = np.sign(u[np.arange(n), ax])
        out.append(o.X_WG[:3, 3] + u * half)
    return np.concatenate(out)


def _true_surface(shapes, rng, n: int = 4000) -> np.ndarray:
    """Points drawn on the surfaces of boxes and upright cylinders, those in the grid above the table's margin."""
    surf = []
    for s, X in shapes:
        p = rng.normal(size=(n, 3))
        if isinstance(s, Box):
            half = np.asarray(s.size) / 2
            p = p / np.abs(p / half).max(axis=1, keepdims=True)
        else:
            r = np.hypot(p[:, 0], p[:, 1])[:, None]
            side = rng.random(n) < 0.8
            rim = p[:, :2] / r * s.radius
            p[:, :2] = np.where(side[:, None], rim, rim * np.sqrt(rng.random(n))[:, None])
            p[:, 2] = np.where(side, rng.uniform(-s.length / 2, s.length / 2, n), np.sign(p[:, 2]) * s.length / 2)
        surf.append(p @ X[:3, :3].T + X[:3, 3])
    out = np.concatenate(surf)
    return out[GRID.index(out)[1] & (out[:, 2] > 0.52)]


def _inside_any(points: np.ndarray, obstacles) -> np.ndarray:
    inside = np.zeros(points.shape[0], dtype=bool)
    for o in obstacles:
        inside |= shape_distance(points, o.shape, o.X_WG) <= 1e-12
    return inside


@pytest.mark.parametrize("seed", range(4))
def test_column_boxes_hold_every_point_and_stand_out_less(seed: int) -> None:
    """With the blocks cut in half-voxel columns (the default) every kept point in the grid still lies in an occupied
    box, with its margin round it (the box grown by the readings' spacing, within the block); and the boxes stand
    out of the true shapes less than one box a block: the 90th percentile of their faces' distance outside every
    true shape is at most 85 % of the blocks', the 99th at most 80 % (measured 78-80 % and 70-76 % over these
    seeds), and the largest no more."""
    shapes, views, rng = _scene(seed)
    w = build_perceived_world(views, GRID, replace=[TABLE])
    blocks = [o for o in w.obstacles(piece_share=0.0) if "unseen" not in o.name]
    cols = [o for o in w.obstacles() if "unseen" not in o.name]
    assert len(cols) > len(blocks) > 0
    pts = w.points[GRID.index(w.points)[1]]
    assert pts.shape[0] > 500 and np.all(_inside_any(pts, cols))
    # the margin round each point: the point moved by up to 0.8 of its spacing along each axis stays covered
    # where it stays in its voxel (the boxes of a block reach no farther than the block)
    ijk, inside = GRID.index(w.points)
    spacing = w.point_spacing[inside]
    moved = pts + rng.uniform(-0.8, 0.8, pts.shape) * spacing[:, None]
    still = np.all(GRID.index(moved)[0] == ijk[inside], axis=1)
    assert still.sum() > 300 and np.all(_inside_any(moved[still], cols))
    out_b = _outside(_surface_samples(blocks, rng), shapes[1:])
    out_c = _outside(_surface_samples(cols, rng), shapes[1:])
    assert np.percentile(out_c, 90) <= 0.85 * np.percentile(out_b, 90)
    assert np.percentile(out_c, 99) <= 0.8 * np.percentile(out_b, 99)
    assert out_c.max() <= out_b.max() + 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_refined_unseen_cells_are_free_and_still_cover_what_was_not_seen(seed: int) -> None:
    """Sub-cells carved out of unseen voxels lie wholly outside every true shape (their centre farther from each
    than their half-diagonal); no true surface point (the objects', sampled; above the replaced table's margin)
    that an occupied or an unseen box held before the refinement is left outside every box after it; and the
    unseen boxes block less."""
    shapes, views, rng = _scene(seed)
    w = build_perceived_world(views, GRID, replace=[TABLE])
    before = w.obstacles()
    whole = [o for o in before if "unseen" in o.name]
    surf = _true_surface(shapes[1:], rng)
    held = _inside_any(surf, before)
    carved = refine_unseen(w, views, 0.004, 2)
    assert carved > 0 and w.unseen_cells is not None
    split, mask = w.unseen_cells
    v = GRID.voxel / split
    # the carved sub-cells: inside an unseen voxel, not kept unseen
    parent = np.repeat(np.repeat(np.repeat(w.unseen, split, 0), split, 1), split, 2)
    freed = np.argwhere(parent & ~mask)
    assert freed.shape[0] == carved
    centres = np.asarray(GRID.lo) + v * (freed + 0.5)
    assert _outside(centres, shapes[1:]).min() > v * math.sqrt(3.0) / 2
    boxes = w.obstacles()
    uns = [o for o in boxes if "unseen" in o.name]
    vol = lambda obs: sum(float(np.prod(o.shape.size)) for o in obs)  # noqa: E731  (disjoint boxes)
    assert vol(uns) < vol(whole)
    assert held.sum() > 3000
    assert not np.any(held & ~_inside_any(surf, boxes))


def test_refine_unseen_checks_its_input() -> None:
    shapes, views, _ = _scene(0)
    w = build_perceived_world(views, GRID, replace=[TABLE])
    assert refine_unseen(w, views, 0.004, 1) == 0 and w.unseen_cells is None
    with pytest.raises(InputError, match="depth_tol"):
        refine_unseen(w, views, -0.001, 2)
    with pytest.raises(InputError, match="piece_share"):
        w.obstacles(piece_share=2.0)

"""The boards of the perceived world (``perceived.fit_planes``: control/world_view.py ``board_boxes``) on the pick's
own rendered views (every head camera position, depth noise, seeded unmodelled obstacles: the views the build
equivalence test uses): on shelf_pick the shelf's boards are found as boxes; every point of the true shelf (sampled
on its boxes' faces, inside the grid) lies no farther outside the obstacles than without the boards, give or
take TOL, and fewer of them lie outside; each board's face lies on a true surface; the world has fewer boxes than
without the boards. On the table scenes the boards are few and mostly on true surfaces."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kejia_arm.control.scenario import apply_overrides
from kejia_arm.control.world_view import _world_of
from kejia_arm.planning.world import planes
from kejia_arm.planning.world.perceived import shape_distance
from kejia_arm.planning.world.scene import Box
from kejia_arm.planning.world.unmodelled import unmodelled_obstacles
from tests.control.test_world_build_equivalence import _pick_views

#: how far (m) a true surface point may lie outside the obstacles that stand for it
TOL = 0.001
#: how far (m) a board's face may lie from the true surfaces (the fit's spread, its forward move, the noise)
FACE_TOL = 0.008


def _surface_points(box: Box, X: np.ndarray, step: float = 0.01) -> np.ndarray:
    """Points every ``step`` on the six faces of a box at pose ``X`` (W)."""
    half = np.asarray(box.size) / 2
    out = []
    for ax in range(3):
        others = [a for a in range(3) if a != ax]
        g = [np.linspace(-half[a], half[a], max(2, int(np.ceil(2 * half[a] / step)) + 1)) for a in others]
        A, B = np.meshgrid(*g, indexing="ij")
        for s in (-1.0, 1.0):
            p = np.zeros((A.size, 3))
            p[:, others[0]], p[:, others[1]], p[:, ax] = A.ravel(), B.ravel(), s * half[ax]
            out.append(p)
    loc = np.concatenate(out)
    return loc @ X[:3, :3].T + X[:3, 3]


def _outside(p: np.ndarray, obstacles) -> np.ndarray:
    """How far (m) each point lies outside the nearest of ``obstacles`` (negative inside)."""
    d = np.full(len(p), np.inf)
    for o in obstacles:
        d = np.minimum(d, shape_distance(p, o.shape, o.X_WG))
    return d


def _truth(scene, name, seed):
    return dataclasses.replace(scene, obstacles=scene.obstacles + unmodelled_obstacles(scene, name, 5, seed))


@pytest.mark.parametrize("seed", [2, 5])
def test_the_shelfs_boards_are_boxes_that_hold_the_shelf(seed: int) -> None:
    sc, scene, name, est, views = _pick_views("shelf_pick", seed)
    world, seen, has_support = _world_of(sc, scene, name, est, views)
    off = apply_overrides(sc, ["perceived.fit_planes=false"])
    _, seen_off, _ = _world_of(off, scene, name, est, views)
    boards = [o for o in seen if o.name.startswith("perceived_board")]
    assert has_support and not any(o.name.startswith("perceived_board") for o in seen_off)
    # from the head cameras (the arm at its start) the top board's top face is found, and a side wall's inner face
    normals = np.array([o.X_WG[:3, 2] for o in boards])
    assert np.any(normals @ [0.0, 0.0, 1.0] > np.cos(np.radians(3)))
    assert np.any(np.abs(normals @ [0.0, 1.0, 0.0]) > np.cos(np.radians(3)))
    assert len(seen) < 0.85 * len(seen_off), (len(seen), len(seen_off))  # 1,025 against 1,357 on seed 2
    # every true shelf point inside the grid lies no farther outside the obstacles than it did without the boards
    # (the voxel world alone leaves some out by up to 3 cm in these views: faces it never saw), give or take TOL
    g = world.grid
    shelf = [o for o in scene.obstacles if o.name.startswith("shelf_") and o.name != "shelf_bottom"]
    for o in shelf:
        p = _surface_points(o.shape, o.X_WG)
        p = p[np.all((p > np.asarray(g.lo)) & (p < np.asarray(g.hi)), axis=1)]
        on, off_d = _outside(p, seen), _outside(p, seen_off)
        assert np.all(on <= np.maximum(off_d, 0.0) + TOL), (o.name, p[on > np.maximum(off_d, 0.0) + TOL][:5])
        assert np.count_nonzero(on > TOL) <= np.count_nonzero(off_d > TOL), o.name
    # each board's face (inside its rim) lies on a true surface
    truth = _truth(scene, name, seed)
    for b in boards:
        d = np.min([np.abs(shape_distance(_face(b), o.shape, o.X_WG)) for o in truth.obstacles], axis=0)
        assert d.max() <= FACE_TOL, (b.name, d.max())


@pytest.mark.parametrize("scene_name,seed", [("table_pick", 2), ("cluttered_table", 3)])
def test_on_a_table_the_boards_are_few_and_mostly_on_true_surfaces(scene_name: str, seed: int) -> None:
    """The table scenes have no boards; what the search finds there (tops of obstacles or objects at one height)
    is at most two boxes, each with at least 60 % of its face within FACE_TOL of a true surface (on cluttered_table
    seed 3 one box spans the book stack's top and the space beside it: the rest of its face is over air, which it
    then blocks)."""
    sc, scene, name, est, views = _pick_views(scene_name, seed)
    _, seen, _ = _world_of(sc, scene, name, est, views)
    truth = _truth(scene, name, seed)
    surfaces = [(o.shape, o.X_WG) for o in truth.obstacles] + [(o.shape, o.X_WO) for o in truth.objects]
    boards = [o for o in seen if o.name.startswith("perceived_board")]
    assert len(boards) <= 2
    for b in boards:
        d = np.min([np.abs(shape_distance(_face(b), sh, X)) for sh, X in surfaces], axis=0)
        assert np.mean(d <= FACE_TOL) >= 0.6, (b.name, np.mean(d <= FACE_TOL))  # 70 % on cluttered_table seed 3


def _face(b) -> np.ndarray:
    """9 x 9 points on a board box's face, THIN_CELL inside its rim (W)."""
    half = np.asarray(b.shape.size) / 2
    a, c = (np.linspace(-h + planes.THIN_CELL, h - planes.THIN_CELL, 9) for h in half[:2])
    A, C = np.meshgrid(a, c, indexing="ij")
    return np.column_stack([A.ravel(), C.ravel(), np.full(A.size, half[2])]) @ b.X_WG[:3, :3].T + b.X_WG[:3, 3]


def test_the_switch_is_a_checked_bool_and_on_by_default() -> None:
    from kejia_arm.control.scenario import load_scenario

    sc = load_scenario()
    assert sc.perceived.fit_planes is True
    assert apply_overrides(sc, ["perceived.fit_planes=false"]).perceived.fit_planes is False
    with pytest.raises(Exception, match="needs a bool"):
        apply_overrides(load_scenario(), ["perceived.fit_planes=maybe"])

"""The perceived collision world: depth views of analytic scenes (an independent ray caster here), the
self-filter, replaced shapes, unseen space, and the conservative distance query."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from kejia_arm.errors import InputError
from kejia_arm.planning.world.perceived import DepthView, GridSpec, build_perceived_world, shape_distance
from kejia_arm.planning.world.scene import Box, Cylinder, Sphere, pose
from tests.conftest import sized


@dataclass(frozen=True)
class Cam:
    width: int = 96
    height: int = 72
    fx: float = 80.0
    fy: float = 80.0
    cx: float = 48.0
    cy: float = 36.0


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """X_WC of a camera at ``eye`` looking at ``target`` (z optical axis, x right, y down)."""
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, y, z])
    X[:3, 3] = eye
    return X


def _ray_box(o, d, half):
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    hit = (tmax >= np.maximum(tmin, 0)) & (tmin > 0)
    return np.where(hit, tmin, np.inf)


def _ray_sphere(o, d, r):
    b = np.sum(o * d, axis=1)
    a = np.sum(d * d, axis=1)
    c = np.sum(o * o, axis=1) - r * r
    disc = b * b - a * c
    t = (-b - np.sqrt(np.maximum(disc, 0))) / a
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def _ray_cylinder(o, d, r, L):
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1]
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - r * r
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = (-b - np.sqrt(np.maximum(disc, 0))) / a
    z = o[:, 2] + ts * d[:, 2]
    side = np.where((disc >= 0) & (ts > 0) & (np.abs(z) <= L / 2), ts, np.inf)
    caps = np.full(o.shape[0], np.inf)
    for zc in (-L / 2, L / 2):
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (zc - o[:, 2]) / d[:, 2]
        p = o + tc[:, None] * d
        ok = (tc > 0) & (p[:, 0] ** 2 + p[:, 1] ** 2 <= r * r)
        caps = np.minimum(caps, np.where(ok, tc, np.inf))
    return np.minimum(side, caps)


def render(cam: Cam, X_WC: np.ndarray, shapes) -> np.ndarray:
    """Depth image (m along the optical axis; 0 = nothing hit) of shapes [(shape, X_WG)]."""
    rows, cols = np.mgrid[0 : cam.height, 0 : cam.width]
    d_C = np.stack([(cols + 0.5 - cam.cx) / cam.fx, (rows + 0.5 - cam.cy) / cam.fy, np.ones_like(rows, float)], -1)
    d_W = d_C.reshape(-1, 3) @ X_WC[:3, :3].T
    best = np.full(d_W.shape[0], np.inf)
    for shape, X in shapes:
        o = (X_WC[:3, 3] - X[:3, 3]) @ X[:3, :3]
        d = d_W @ X[:3, :3]
        o = np.tile(o, (d.shape[0], 1))
        if isinstance(shape, Box):
            t = _ray_box(o, d, np.asarray(shape.size) / 2)
        elif isinstance(shape, Sphere):
            t = _ray_sphere(o, d, shape.radius)
        else:
            t = _ray_cylinder(o, d, shape.radius, shape.length)
        best = np.minimum(best, t)  # t is the depth: d_C has z = 1
    return np.where(np.isfinite(best), best, 0.0).reshape(cam.height, cam.width)


TABLE = (Box((1.0, 1.0, 0.04)), pose([0.5, 0.0, 0.48]))  # top face at z = 0.50
GRID = GridSpec((0.1, -0.4, 0.5), (0.9, 0.4, 1.1), 0.02)
CAM = Cam()
EYE = look_at(np.array([0.5, 0.0, 1.6]), [0.5, 0.0, 0.5], up=(1.0, 0.0, 0.0))


def test_a_block_on_the_table_is_seen_and_its_space_blocks() -> None:
    block = (Box((0.1, 0.1, 0.2)), pose([0.5, 0.1, 0.6]))
    view = DepthView(render(CAM, EYE, [TABLE, block]), CAM, EYE)
    w = build_perceived_world([view], GRID)
    # a sphere over the block's top is blocked; one in the free air far from it is clear
    assert not w.spheres_clear(np.array([[[0.5, 0.1, 0.71]]]), np.array([0.02]))[0]
    assert w.spheres_clear(np.array([[[0.5, -0.25, 0.8]]]), np.array([0.03]))[0]
    # the space behind the block, hidden from the camera, is unseen and blocks by default
    hidden = np.array([0.5, 0.1, 0.55])  # under the block's top, inside/behind it
    assert w.clearance(hidden[None])[0] < 0.0
    w_open = build_perceived_world([view], GRID, unseen_occupied=False)
    assert w_open.unseen.sum() == w.unseen.sum() > 0
    assert w_open.blocked.sum() == w_open.occupied.sum() < w.blocked.sum()


def test_the_query_never_says_clear_where_a_point_is_inside_the_sphere() -> None:
    """Seeded: thousands of spheres against the kept points themselves (brute force): a sphere that
    contains a kept point is never reported clear."""
    rng = np.random.default_rng(7)
    shapes = [TABLE]
    for _ in range(6):
        c = [rng.uniform(0.2, 0.8), rng.uniform(-0.3, 0.3), 0.5 + rng.uniform(0.03, 0.15)]
        k = rng.integers(3)
        s = Box(tuple(rng.uniform(0.03, 0.12, 3))) if k == 0 else Sphere(rng.uniform(0.02, 0.06)) if k == 1 else (
            Cylinder(rng.uniform(0.02, 0.05), rng.uniform(0.05, 0.2)))
        shapes.append((s, pose(c, rng.uniform(-math.pi, math.pi, 3))))
    view = DepthView(render(CAM, EYE, shapes), CAM, EYE)
    w = build_perceived_world([view], GRID, unseen_occupied=False)
    n = sized(4000, 40000)
    C = rng.uniform(GRID.lo, GRID.hi, size=(n, 3))
    r = rng.uniform(0.005, 0.05, size=n)
    clear = w.clearance(C) >= r
    pts = w.points[np.all((w.points >= GRID.lo) & (w.points < GRID.hi), axis=1)]
    from scipy.spatial import cKDTree

    nearest, _ = cKDTree(pts).query(C)
    assert not np.any(clear & (nearest < r)), "a sphere holding a kept point was reported clear"
    # and the bound is not vacuous: most spheres well away from every point are clear
    far = nearest > r + 2 * GRID.voxel * math.sqrt(3)
    assert far.sum() > n // 10 and clear[far].mean() > 0.9


def _arm_like(q: np.ndarray) -> list[tuple[object, np.ndarray]]:
    """A two-link arm of a cylinder and a box over the table, posed by q (rad, 2 values)."""
    X1 = pose([0.3, 0.0, 0.7], [0.0, q[0], 0.0])
    X2 = X1 @ pose([0.0, 0.0, 0.15], [q[1], 0.0, 0.0]) @ pose([0.0, 0.0, 0.1])
    return [(Cylinder(0.04, 0.3), X1), (Box((0.06, 0.06, 0.2)), X2)]


@pytest.mark.parametrize("seed", range(20))
def test_self_filter_removes_the_arm_and_nothing_farther_than_the_margin(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.8, 0.8, 2)
    arm = _arm_like(q)
    block = (Box((0.08, 0.08, 0.1)), pose([0.6, rng.uniform(-0.2, 0.2), 0.55]))
    view = DepthView(render(CAM, EYE, [TABLE, block, *arm]), CAM, EYE)
    margin = 0.015
    w = build_perceived_world([view], GRID, robot=arm, robot_margin=margin)
    every = view.points()
    # distances of every point to the arm, computed again by sampling the arm's surfaces densely
    surf = np.concatenate([_surface_samples(s, X, rng) for s, X in arm])
    from scipy.spatial import cKDTree

    d_arm, _ = cKDTree(surf).query(every)
    kept = cKDTree(w.points).query(every)[0] < 1e-12
    on_arm = d_arm < 1e-3
    assert on_arm.sum() > 50  # the camera sees the arm
    assert not np.any(kept & on_arm), "a point of the arm's surface was left in the world"
    removed = ~kept
    # removal is by the exact distance; the sampled surface is within its spacing of it
    assert not np.any(removed & (d_arm > margin + 4e-3)), "an obstacle point farther than the margin was removed"
    assert w.removed_robot == int(removed.sum())
    # the arm's own body is accounted free: it does not block itself
    for _, X in arm:
        ijk, inside = GRID.index(X[:3, 3][None])
        assert inside[0]
        assert not w.blocked[tuple(ijk[0])]


def _surface_samples(shape, X, rng, n: int = 40000) -> np.ndarray:
    if isinstance(shape, Cylinder):
        a = rng.uniform(0, 2 * math.pi, n)
        z = rng.uniform(-shape.length / 2, shape.length / 2, n)
        side = np.column_stack([shape.radius * np.cos(a), shape.radius * np.sin(a), z])
        rr = shape.radius * np.sqrt(rng.uniform(0, 1, n // 2))
        b = rng.uniform(0, 2 * math.pi, n // 2)
        cap = np.column_stack([rr * np.cos(b), rr * np.sin(b), rng.choice([-1, 1], n // 2) * shape.length / 2])
        p = np.concatenate([side, cap])
    else:
        half = np.asarray(shape.size) / 2
        p = rng.uniform(-half, half, (n, 3))
        ax = rng.integers(3, size=n)
        p[np.arange(n), ax] = rng.choice([-1, 1], n) * half[ax]
    return p @ X[:3, :3].T + X[:3, 3]


def test_a_replaced_shape_takes_its_points_with_it() -> None:
    target = (Box((0.05, 0.05, 0.08)), pose([0.45, -0.1, 0.54]))
    view = DepthView(render(CAM, EYE, [TABLE, target]), CAM, EYE)
    w = build_perceived_world([view], GRID, replace=[target], replace_margin=0.01)
    assert w.removed_replaced > 0
    assert np.all(shape_distance(w.points, *target) > 0.01)
    # the table under it is kept: the support surface stays in the world
    table_pts = np.abs(w.points[:, 2] - 0.5) < 1e-6
    assert table_pts.sum() > 1000


def test_shape_distance_matches_sampling() -> None:
    rng = np.random.default_rng(3)
    for shape in (Box((0.1, 0.2, 0.3)), Cylinder(0.05, 0.2), Sphere(0.07)):
        X = pose(rng.uniform(-1, 1, 3), rng.uniform(-math.pi, math.pi, 3))
        p = X[:3, 3] + rng.normal(scale=0.15, size=(2000, 3))
        d = shape_distance(p, shape, X)
        from scipy.spatial import cKDTree

        surf = _surface_samples(shape, X, rng, 200000) if not isinstance(shape, Sphere) else (
            X[:3, 3] + shape.radius * (v := rng.normal(size=(200000, 3))) / np.linalg.norm(v, axis=1)[:, None])
        near = cKDTree(surf).query(p)[0]
        np.testing.assert_allclose(np.abs(d), near, atol=3e-3)


def _distance_by_reductions(points: np.ndarray, shape, X: np.ndarray) -> np.ndarray:
    """The signed distance written with numpy's norm and max over the last axis (what shape_distance computed
    before it worked column by column, in place)."""
    p = (points - X[:3, 3]) @ X[:3, :3]
    if isinstance(shape, Sphere):
        return np.linalg.norm(p, axis=1) - shape.radius
    if isinstance(shape, Cylinder):
        radial = np.linalg.norm(p[:, :2], axis=1) - shape.radius
        axial = np.abs(p[:, 2]) - shape.length / 2
        return np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0)) + np.minimum(np.maximum(radial, axial), 0.0)
    q = np.abs(p) - np.asarray(shape.size) / 2
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


@pytest.mark.parametrize("seed", range(sized(40, 6)))
def test_shape_distance_is_the_reductions_bit_for_bit(seed: int) -> None:
    """Points inside and outside random shapes at random poses, at scales from a millimetre to a metre: the same
    float64 numbers, not just close ones."""
    rng = np.random.default_rng(700 + seed)
    X = pose(rng.uniform(-1, 1, 3), rng.uniform(-math.pi, math.pi, 3))
    if seed % 4 == 0:
        X[:3, :3] = np.eye(3)  # axis-aligned: the perceived boxes' and most supports' case
    scale = 10.0 ** rng.uniform(-3, 0)
    shapes = (Box(tuple(float(x) for x in rng.uniform(0.1, 1.0, 3) * scale)), Cylinder(0.3 * scale, 0.8 * scale),
              Sphere(0.4 * scale))
    p = X[:3, 3] + rng.normal(scale=scale, size=(20000, 3))
    for shape in shapes:
        got = shape_distance(p, shape, X)
        want = _distance_by_reductions(p, shape, X)
        assert got.dtype == np.float64 and got.shape == (p.shape[0],)
        assert np.array_equal(got, want), (shape, int(np.sum(got != want)))
    # the caller's points are left as they were (the box's distance works in place on its own array)
    q = p.copy()
    shape_distance(q, shapes[0], X)
    assert np.array_equal(q, p)


@pytest.mark.parametrize("seed", range(sized(40, 8)))
def test_near_any_is_every_shape_measured_at_every_point(seed: int) -> None:
    """_near_any (a cut to the shapes' reach, a sort by x or none for points already in order, slabs) against the
    plain rule: a point is near when some shape's distance to it is within that shape's margin. Points in a grid's
    order (voxel centres) and shuffled; shapes small and large enough to reach every point."""
    from kejia_arm.planning.world.perceived import _near_any

    rng = np.random.default_rng(900 + seed)
    if seed % 2:
        g = GridSpec((-0.5, -0.4, 0.0), (0.5, 0.4, 0.6), 0.03)
        p = g.centres().reshape(-1, 3)
    else:
        p = rng.uniform(-0.6, 0.6, size=(15000, 3))
    shapes = []
    for k in range(int(rng.integers(1, 8))):
        # the first shape at one of the points, so that some point is near
        at = p[rng.integers(p.shape[0])] if k == 0 else rng.uniform(-0.5, 0.5, 3)
        X = pose(at, rng.uniform(-math.pi, math.pi, 3))
        big = k == 0 and seed % 3 == 0
        kind = int(rng.integers(3))
        size = rng.uniform(0.02, 0.2) * (8.0 if big else 1.0)
        shape = (Box((size, size * 0.7, size * 0.3)) if kind == 0 else Cylinder(size / 2, size) if kind == 1
                 else Sphere(size / 2))
        shapes.append((shape, X, float(rng.uniform(0.0, 0.03))) if rng.random() < 0.5 else (shape, X))
    margin = float(rng.uniform(0.0, 0.03))
    if seed % 2 == 0:
        # shuffled points also filling each shape's reach sphere (its shell near the bound most densely), so that the
        # points at the ends of each shape's slab of x are there to be found
        from kejia_arm.planning.world.scene import bounding_radius

        extra = []
        for e in shapes:
            reach = bounding_radius(e[0]) + (e[2] if len(e) > 2 else margin)
            u = rng.normal(size=(4000, 3))
            u /= np.linalg.norm(u, axis=1)[:, None]
            extra.append(e[1][:3, 3] + u * reach * rng.uniform(0.8, 1.0, (4000, 1)) ** 0.3)
        p = rng.permutation(np.concatenate([p, *extra]))
    want = np.zeros(p.shape[0], dtype=bool)
    for e in shapes:
        want |= shape_distance(p, e[0], e[1]) <= (e[2] if len(e) > 2 else margin)
    got = _near_any(p, shapes, margin)
    assert want.any() and np.array_equal(got, want), int(np.sum(got != want))


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"robot_margin": -0.1}, "robot_margin"),
        ({"replace_margin": float("nan")}, "replace_margin"),
        ({"depth_tol": 1.0}, "depth_tol"),
    ],
)
def test_bad_settings_are_refused(kw, needle) -> None:
    view = DepthView(render(CAM, EYE, [TABLE]), CAM, EYE)
    with pytest.raises(InputError, match=needle):
        build_perceived_world([view], GRID, **kw)


def test_bad_grids_and_views_are_refused() -> None:
    with pytest.raises(InputError, match="voxel size"):
        GridSpec((0, 0, 0), (1, 1, 1), 0.0)
    with pytest.raises(InputError, match="at most"):
        GridSpec((0, 0, 0), (10, 10, 10), 0.005)
    with pytest.raises(InputError, match="depth image is"):
        DepthView(np.zeros((10, 10)), CAM, EYE)
    with pytest.raises(InputError, match="at least one"):
        build_perceived_world([], GRID)


def test_voxel_boxes_cover_exactly_the_true_voxels() -> None:
    """Seeded random grids (sparse to dense): every True voxel is in exactly one box, no False one in any."""
    from kejia_arm.planning.world.perceived import voxel_boxes

    rng = np.random.default_rng(11)
    for _ in range(sized(300, 3000)):
        shape = tuple(int(v) for v in rng.integers(1, 14, 3))
        mask = rng.random(shape) < rng.uniform(0.02, 0.98)
        lo, hi = voxel_boxes(mask)
        assert np.all(lo < hi)
        cover = np.zeros(shape, dtype=int)
        for a, b in zip(lo, hi, strict=True):
            cover[a[0] : b[0], a[1] : b[1], a[2] : b[2]] += 1
        np.testing.assert_array_equal(cover, mask.astype(int))
    assert voxel_boxes(np.zeros((3, 3, 3), dtype=bool))[0].shape == (0, 3)
    full_lo, full_hi = voxel_boxes(np.ones((4, 5, 6), dtype=bool))
    assert full_lo.tolist() == [[0, 0, 0]] and full_hi.tolist() == [[4, 5, 6]]


def test_the_worlds_obstacles_are_its_blocking_voxels() -> None:
    block = (Box((0.1, 0.1, 0.2)), pose([0.5, 0.1, 0.6]))
    view = DepthView(render(CAM, EYE, [TABLE, block]), CAM, EYE)
    w = build_perceived_world([view], GRID)
    obs = w.obstacles()
    assert obs and all(o.name.startswith("perceived_") for o in obs)
    # every blocking voxel centre is inside an obstacle box (a block's column boxes overlap by their margin), and
    # every free one in none
    centres = GRID.centres().reshape(-1, 3)
    inside = np.zeros(len(centres), dtype=int)
    for o in obs:
        inside += shape_distance(centres, o.shape, o.X_WG) < 0
    np.testing.assert_array_equal(inside > 0, w.blocked.reshape(-1))


def test_each_kept_point_knows_its_view() -> None:
    """Two views of a block: the points labelled with view k are exactly the points a world of view k alone
    keeps (same filters), in the same order."""
    block = (Box((0.1, 0.1, 0.2)), pose([0.5, 0.1, 0.6]))
    eyes = [EYE, look_at(np.array([1.3, 0.3, 1.3]), [0.5, 0.0, 0.5])]
    views = [DepthView(render(CAM, X, [TABLE, block]), CAM, X) for X in eyes]
    both = build_perceived_world(views, GRID, replace=[TABLE])
    assert both.point_view is not None and both.point_view.shape == (both.points.shape[0],)
    for k, v in enumerate(views):
        alone = build_perceived_world([v], GRID, replace=[TABLE])
        np.testing.assert_array_equal(both.points[both.point_view == k], alone.points)
        assert alone.points.shape[0] > 50  # each view sees the block


HIRES = Cam(320, 240, 400.0, 400.0, 160.0, 120.0)  # ~2.5 mm a pixel at 1 m: every pixel read at 1 cm


def _inside_any(points: np.ndarray, obstacles) -> np.ndarray:
    inside = np.zeros(points.shape[0], dtype=bool)
    for o in obstacles:
        inside |= shape_distance(points, o.shape, o.X_WG) <= 1e-12
    return inside


@pytest.mark.parametrize("seed", range(6))
def test_cut_boxes_hold_every_kept_point_and_only_blocking_space(seed: int) -> None:
    """Seeded scenes of rotated shapes, seen with Gaussian depth noise from two cameras: with the boxes cut to
    their points (the default), every kept point in the grid lies inside an occupied box, every unseen voxel
    centre inside an unseen box, and every box lies inside the blocking voxels (points drawn in the boxes
    fall in blocking voxels); the cut occupied boxes block less than the whole cells."""
    rng = np.random.default_rng(100 + seed)
    shapes = [TABLE]
    for _ in range(4):
        c = [rng.uniform(0.25, 0.75), rng.uniform(-0.25, 0.25), 0.5 + rng.uniform(0.03, 0.1)]
        s = Box(tuple(rng.uniform(0.03, 0.1, 3))) if rng.random() < 0.5 else Cylinder(rng.uniform(0.02, 0.05), 0.12)
        shapes.append((s, pose(c, rng.uniform(-math.pi, math.pi, 3))))
    eyes = [EYE, look_at(np.array([1.3, 0.3, 1.3]), [0.5, 0.0, 0.5])]
    views = []
    for X in eyes:
        z = render(HIRES, X, shapes)
        z = np.where(z > 0, z + rng.normal(0.0, 0.002, z.shape), 0.0)
        views.append(DepthView(z, HIRES, X))
    grid = GridSpec((0.2, -0.3, 0.5), (0.8, 0.3, 0.7), 0.01)
    w = build_perceived_world(views, grid, replace=[TABLE])
    cut = w.obstacles()
    occ = [o for o in cut if "unseen" not in o.name]
    uns = [o for o in cut if "unseen" in o.name]
    assert occ and uns
    ijk, in_grid = grid.index(w.points)
    pts = w.points[in_grid]
    assert pts.shape[0] > 200 and np.all(_inside_any(pts, occ)), "a kept point is outside every occupied box"
    i = np.argwhere(w.unseen)
    centres = np.asarray(grid.lo) + grid.voxel * (i + 0.5)
    assert np.all(_inside_any(centres, uns))
    for o in cut:  # uniform samples in each box lie in blocking voxels
        half = np.asarray(o.shape.size) / 2
        s = o.X_WG[:3, 3] + rng.uniform(-1.0, 1.0, (50, 3)) * (half * (1 - 1e-9))
        ijk, inside = grid.index(s)
        assert np.all(inside) and np.all(w.blocked[ijk[:, 0], ijk[:, 1], ijk[:, 2]]), o.name
    # the space the occupied boxes block (their union, sampled uniformly in the occupied voxels) is less than the
    # whole cells
    cells = np.argwhere(w.occupied)
    s = np.asarray(grid.lo) + grid.voxel * (cells[rng.integers(0, len(cells), 20000)] + rng.uniform(0, 1, (20000, 3)))
    assert _inside_any(s, occ).mean() < 0.9


def test_a_cut_box_face_lies_within_its_margin_of_the_true_face() -> None:
    """A noise-free axis-aligned block seen from above: the cut boxes' top lies at most the margin (the pixel
    spacing at the reading plus ``POINT_MARGIN_EXTRA``) above the block's true top face and not below it, where
    whole cells reach up to a voxel above it."""
    from kejia_arm.planning.world.perceived import POINT_MARGIN_EXTRA

    top = 0.6234  # not on a voxel boundary: a whole cell rounds it up by 6.6 mm
    block = (Box((0.1, 0.1, top - 0.5)), pose([0.5, 0.05, (top + 0.5) / 2]))
    view = DepthView(render(HIRES, EYE, [TABLE, block]), HIRES, EYE)
    grid = GridSpec((0.2, -0.3, 0.5), (0.8, 0.3, 0.7), 0.01)
    w = build_perceived_world([view], grid, replace=[TABLE], smooth_gate=0.0)
    assert w.point_spacing is not None
    margin = float(w.point_spacing.max()) + POINT_MARGIN_EXTRA
    assert margin < 0.005  # every pixel read (stride 1), ~2.7 mm a pixel at the block's far side
    tops = [o.X_WG[2, 3] + o.shape.size[2] / 2 for o in w.obstacles() if "unseen" not in o.name]
    assert top - 1e-9 <= max(tops) <= top + margin + 1e-9
    whole_top = grid.lo[2] + grid.voxel * (np.argwhere(w.occupied)[:, 2].max() + 1)
    assert whole_top == pytest.approx(0.63, abs=1e-9)  # the occupied cells' top: 6.6 mm above the face


def test_smooth_depth_matches_a_direct_loop_and_lowers_the_noise() -> None:
    from kejia_arm.planning.world.perceived import smooth_depth

    rng = np.random.default_rng(5)
    z = rng.uniform(0.6, 0.62, (17, 23))
    z[rng.random(z.shape) < 0.1] = 0.0
    z[3:9, 4:12] += 0.05  # a step larger than the gate
    gate = 0.005
    out = smooth_depth(z, gate)
    ref = np.array(z)
    for r in range(z.shape[0]):
        for c in range(z.shape[1]):
            if z[r, c] <= 0:
                continue
            nb = z[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2].ravel()
            nb = nb[(nb > 0) & (np.abs(nb - z[r, c]) <= gate)]
            ref[r, c] = nb.mean()
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)
    assert np.all(np.abs(out - z) <= gate) and np.array_equal(out > 0, z > 0)
    # a plane with sigma 1.5 mm: the smoothed readings' spread falls between 2.5 and 3.3 times
    plane = 0.75 + rng.normal(0.0, 0.0015, (200, 200))
    ratio = plane[1:-1, 1:-1].std() / smooth_depth(plane, gate)[1:-1, 1:-1].std()
    assert 2.5 < ratio < 3.3


def test_grown_perceived_grows_only_the_perceived_boxes() -> None:
    import dataclasses

    from kejia_arm.planning.world.perceived import grown_perceived
    from kejia_arm.planning.world.scene import Obstacle, load_scene

    view = DepthView(render(CAM, EYE, [TABLE, (Box((0.1, 0.1, 0.2)), pose([0.5, 0.1, 0.6]))]), CAM, EYE)
    w = build_perceived_world([view], GRID)
    base = load_scene("table_pick")
    support = Obstacle("perceived_support", Box((0.5, 0.5, 0.1)), pose([0.5, 0.0, 0.45]))
    scene = dataclasses.replace(base, obstacles=(*base.obstacles, support, *w.obstacles()))
    g = grown_perceived(scene, 0.006)
    assert len(g.obstacles) == len(scene.obstacles)
    for a, b in zip(scene.obstacles, g.obstacles, strict=True):
        np.testing.assert_array_equal(a.X_WG, b.X_WG)
        if a.name.startswith("perceived_") and a.name != "perceived_support":
            np.testing.assert_allclose(np.asarray(b.shape.size) - np.asarray(a.shape.size), 0.012, atol=1e-12)
        else:
            assert a.shape == b.shape
    with pytest.raises(InputError, match="margin"):
        grown_perceived(scene, -0.001)

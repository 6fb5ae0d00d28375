"""The perceived world's finer boxes (issue #24): occupied blocks cut in columns before their boxes are cut to the
points (a turned or curved face gets a staircase that follows it), and unseen voxels parted in sub-cells and carved
again (:func:`~kejia_arm.planning.world.perceived.refine_unseen`). Seeded scenes of turned boxes and cylinders on a
table, seen with Gaussian depth noise by the independent ray caster of ``test_perceived``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kejia_arm.errors import InputError
from kejia_arm.planning.world import perceived as P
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


def _merge_runs_reference(lo, hi, group, step):
    """_merge_runs as a plain loop over the boxes (the rule of its docstring, each volume by np.prod)."""
    boxes, heads, tails = [], [], []
    cur, head = [lo[0].copy(), hi[0].copy(), float(np.prod(hi[0] - lo[0]))], 0
    for j in range(1, lo.shape[0]):
        if step[j] == step[j - 1] + 1 and np.array_equal(group[j], group[j - 1]):
            m_lo, m_hi = np.minimum(cur[0], lo[j]), np.maximum(cur[1], hi[j])
            v = float(np.prod(hi[j] - lo[j]))
            if float(np.prod(m_hi - m_lo)) <= P.PIECE_MERGE * (cur[2] + v):
                cur = [m_lo, m_hi, cur[2] + v]
                continue
        boxes.append(cur)
        heads.append(head)
        tails.append(j - 1)
        cur, head = [lo[j].copy(), hi[j].copy(), float(np.prod(hi[j] - lo[j]))], j
    boxes.append(cur)
    heads.append(head)
    tails.append(lo.shape[0] - 1)
    return np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes]), np.array(heads), np.array(tails)


def test_merged_runs_are_the_plain_loops_and_hold_every_box() -> None:
    """Seeded sorted boxes in groups, with gaps in their steps and sizes that do and do not merge: the merged boxes,
    heads and tails are the plain loop's, the runs part the boxes in order, each merged box is the bounding box of its
    run's boxes (so holds each of them whole: no blocked space is lost) and adds at most PIECE_MERGE of their volume."""
    rng = np.random.default_rng(51)
    merged = 0
    for _ in range(200):
        n = int(rng.integers(1, 120))
        group = rng.integers(0, 3, (n, 2))
        step = np.cumsum(rng.choice([1, 1, 1, 2], n))
        order = np.lexsort((step, group[:, 1], group[:, 0]))
        group, step = group[order], step[order]
        # pieces of a column: 1 cm steps along z over a square a group, each cut by a random amount (some runs
        # stay within the merge's volume, some do not)
        jitter = rng.choice([0.0002, 0.001, 0.004])
        base = np.column_stack([group * 0.05, step * 0.01]).astype(float)
        lo = base + rng.uniform(0.0, jitter, (n, 3))
        hi = base + 0.01 - rng.uniform(0.0, jitter, (n, 3))
        got = P._merge_runs(lo, hi, group, step)
        for a, b in zip(got, _merge_runs_reference(lo, hi, group, step), strict=True):
            np.testing.assert_array_equal(a, b)
        m_lo, m_hi, heads, tails = got
        np.testing.assert_array_equal(heads[1:], tails[:-1] + 1)
        assert heads[0] == 0 and tails[-1] == n - 1
        for k, (h, t) in enumerate(zip(heads, tails, strict=True)):
            np.testing.assert_array_equal(m_lo[k], lo[h : t + 1].min(axis=0))
            np.testing.assert_array_equal(m_hi[k], hi[h : t + 1].max(axis=0))
            parts = np.prod(hi[h : t + 1] - lo[h : t + 1], axis=1).sum()
            assert np.prod(m_hi[k] - m_lo[k]) <= P.PIECE_MERGE * parts * (1 + 1e-12)
        merged += int(np.sum(tails > heads))
    assert merged > 200  # runs did merge


@pytest.mark.parametrize("gate", [0.0, P.SMOOTH_GATE])
def test_footprint_carving_reads_only_its_window_of_the_whole_smoothed_image(gate: float) -> None:
    """_carve_footprint reads (and smooths) only the part of the image its disks cover: on seeded cells over the
    grid, with and without smoothing, its answers are those of the same test on the whole image smoothed at once
    (smooth_depth) and filtered whole."""
    shapes, views, rng = _scene(1)
    for view in views:
        centres = rng.uniform(GRID.lo, GRID.hi, (3000, 3))
        half = 0.005 * math.sqrt(3.0)
        fresh = DepthView(view.depth, view.camera, view.X_WC)
        got = P._carve_footprint(fresh, centres, half, 0.004, P._Readings.of(fresh, gate))
        # the whole image's test
        z = P.smooth_depth(view.depth, gate) if gate > 0 else view.depth
        d = np.where(np.isfinite(z) & (z > 0), z, 0.0)
        K = view.camera
        p = (centres - view.X_WC[:3, 3]) @ view.X_WC[:3, :3]
        want = np.zeros(len(centres), dtype=bool)
        for i, (x, y, zc) in enumerate(p):
            if zc <= 2 * half:
                continue
            r = math.ceil(half * max(K.fx, K.fy) / (zc - half)) + 1
            u, v = math.floor(K.fx * x / zc + K.cx), math.floor(K.fy * y / zc + K.cy)
            if r > P.REFINE_MAX_RADIUS or u - r < 0 or u + r >= K.width or v - r < 0 or v + r >= K.height:
                continue
            yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
            disk = (xx * xx + yy * yy) <= r * r
            want[i] = d[v - r : v + r + 1, u - r : u + r + 1][disk].min() - zc > 0.004 + half
        np.testing.assert_array_equal(got, want)
        assert 0 < want.sum() < len(want)


def test_the_compiled_disk_test_is_scipys_footprint_minimum() -> None:
    """_perceived.disk_clear (every pixel of a disk beyond a depth by more than a tolerance) on seeded images of
    every shape from one pixel up, with readings and holes (0), every radius the refinement uses (and more), at
    pixels near and on the border: exactly whether ``scipy.ndimage.minimum_filter`` with the disk footprint, minus
    the depth, exceeds the tolerance - and not clear wherever the disk leaves the image. Bad arrays are refused."""
    from scipy.ndimage import minimum_filter

    from kejia_arm.planning.world import _perceived

    rng = np.random.default_rng(613)
    clear = 0
    for _ in range(400):
        h, w = (int(x) for x in rng.integers(1, 70, 2))
        d = np.round(rng.uniform(0.2, 2.0, (h, w)), 2)  # ties with the depth plus the tolerance
        d[rng.random((h, w)) < float(rng.choice([0.0, 0.02, 0.25]))] = 0.0
        r = int(rng.integers(0, P.REFINE_MAX_RADIUS + 3))
        yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
        least = minimum_filter(d, footprint=(xx * xx + yy * yy) <= r * r, mode="constant", cval=0.0)
        n = 300
        rows, cols = rng.integers(-2, h + 2, n), rng.integers(-2, w + 2, n)
        z = np.round(rng.uniform(0.1, 1.5, n), 2)
        tol = float(rng.choice([0.0, 0.004, 0.01]))
        got = np.zeros(n, dtype=bool)
        _perceived.disk_clear(d, h, w, rows, cols, np.full(n, r, dtype=np.int64), z, tol, got)
        inside = (rows - r >= 0) & (rows + r < h) & (cols - r >= 0) & (cols + r < w)
        want = np.zeros(n, dtype=bool)
        want[inside] = least[rows[inside], cols[inside]] - z[inside] > tol
        np.testing.assert_array_equal(got, want, err_msg=f"{h} x {w}, r {r}")
        clear += int(got.sum())
    assert clear > 1000
    d, one = np.ones((5, 5)), np.ones(1, dtype=np.int64)
    out = np.zeros(1, dtype=bool)
    _perceived.disk_clear(d, 5, 5, 2 * one, 2 * one, 2 * one, np.zeros(1), 0.5, out)
    assert out[0]
    with pytest.raises(ValueError):
        _perceived.disk_clear(d, 4, 5, one, one, one, np.zeros(1), 0.5, out)
    with pytest.raises(ValueError):
        _perceived.disk_clear(d, 5, 5, one, one, one, np.zeros(2), 0.5, out)
    with pytest.raises(ValueError):
        _perceived.disk_clear(d, 5, 5, one.astype(np.int32), one, one, np.zeros(1), 0.5, out)



def test_the_compiled_merge_refuses_what_it_cannot_read() -> None:
    """Wrong item sizes, lengths that disagree, read-only outputs and a wrong number of arguments: one clear error
    each, nothing written."""
    from kejia_arm.planning.world import _perceived

    n = 4
    lo, hi, f = np.zeros((n, 3)), np.ones((n, 3)), np.zeros(n, dtype=bool)
    olo, ohi, hd, tl = np.empty((n, 3)), np.empty((n, 3)), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    assert _perceived.merge_runs(lo, hi, f, 1.15, olo, ohi, hd, tl) == n
    ro = np.empty((n, 3))
    ro.flags.writeable = False
    for args in ((lo.astype(np.float32), hi, f, 1.15, olo, ohi, hd, tl), (lo, hi[:3], f, 1.15, olo, ohi, hd, tl),
                 (lo, hi, f.astype(np.int64), 1.15, olo, ohi, hd, tl), (lo, hi, f, 1.15, ro, ohi, hd, tl),
                 (lo, hi, f, 1.15, olo, ohi, hd, tl[:2])):
        with pytest.raises(ValueError, match="merge_runs"):
            _perceived.merge_runs(*args)
    with pytest.raises(TypeError, match="expected 8 arguments"):
        _perceived.merge_runs(lo, hi, f)  # type: ignore[call-arg]

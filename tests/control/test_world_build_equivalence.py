"""The perceived world's build reads each view only where it must (the smoothing made only at the pixels read, a
finer grid's readings taken only from the window of the image its box projects into): the world, and so every
obstacle the pick plans against, must be what the whole-image build gave. The reference here is that build as it
was (every view smoothed whole, every stride-th pixel of it read and filtered), kept in this file; worlds from the
pick's own rendered views (seeded scenes with unmodelled obstacles) and from random analytic views are compared
with it exactly, masks, points and boxes."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from kejia_arm.control.camera import intrinsics, noisy_depth
from kejia_arm.control.pick_task import pick_scene
from kejia_arm.control.scenario import apply_overrides, load_scenario
from kejia_arm.control.world_view import (
    _world_of,
    arm_shapes,
    camera_poses,
    fine_boxes,
    grid_for,
    support_box,
    view_renderer,
)
from kejia_arm.planning.world import perceived as P
from kejia_arm.planning.world.perceived import DepthView, GridSpec, PerceivedWorld, build_perceived_world
from kejia_arm.planning.world.scene import Box, Cylinder, Obstacle, Sphere, pose
from kejia_arm.planning.world.unmodelled import unmodelled_obstacles
from tests.conftest import sized
from tests.planning.world.test_perceived import TABLE, Cam, look_at, render

# ---------------------------------------------------------------- the reference: the whole-image build


def _ref_stride(view: DepthView, grid: GridSpec) -> int:
    z = view.depth[np.isfinite(view.depth) & (view.depth > 0)]
    if z.size == 0:
        return 1
    corners = np.array(np.meshgrid(*zip(grid.lo, grid.hi, strict=True), indexing="ij")).reshape(3, -1).T
    reach = float(np.linalg.norm(corners - view.X_WC[:3, 3], axis=1).max())
    spacing = min(float(z.max()), reach) / min(view.camera.fx, view.camera.fy)
    share = 0.25 if grid.voxel <= P.FINE_STRIDE_VOXEL else 0.5
    return max(1, int(share * grid.voxel / spacing))


def _ref_carve(view: DepthView, centres: np.ndarray, tol: float, known: Sequence[Sequence[Any]]) -> np.ndarray:
    K = view.camera
    R, t = view.X_WC[:3, :3], view.X_WC[:3, 3]
    p = (centres - t) @ R
    z = p[:, 2]
    free = np.zeros(centres.shape[0], dtype=bool)
    front = np.flatnonzero(z > 1e-6)
    zf = z[front]
    u = np.floor(K.fx * p[front, 0] / zf + K.cx).astype(np.int64)
    v = np.floor(K.fy * p[front, 1] / zf + K.cy).astype(np.int64)
    ok = (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)
    idx, u, v = front[ok], u[ok], v[ok]
    d = view.depth[v, u]
    gap = np.where(np.isfinite(d) & (d > 0), d - z[idx], -np.inf)
    free[idx] = gap > tol
    close = np.flatnonzero((gap > 0) & (gap <= tol))
    if known and close.size:
        pix, inverse = np.unique(v[close] * K.width + u[close], return_inverse=True)
        on_known = P._near_any(view.pixel_points(pix // K.width, pix % K.width), known, 0.0)
        free[idx[close[on_known[inverse]]]] = True
    return free


def _ref_build(views: Sequence[DepthView], grid: GridSpec, *, robot=(), robot_margin=0.02, replace=(),
               replace_margin=0.01, depth_tol=0.01, unseen_occupied=True, smooth_gate=P.SMOOTH_GATE) -> PerceivedWorld:
    if smooth_gate > 0:
        views = [DepthView(P.smooth_depth(v.depth, smooth_gate), v.camera, v.X_WC, v.robot) for v in views]
    centres = grid.centres().reshape(-1, 3)
    h = grid.voxel * math.sqrt(3.0) / 2.0
    seen = np.zeros(centres.shape[0], dtype=bool)
    kept, spacing, n_self, n_rep = [], [], 0, 0
    poses: dict[int, Any] = {}
    for view in views:
        robot_v = view.robot or robot
        poses.setdefault(id(robot_v), robot_v)
        stride = _ref_stride(view, grid)
        pts = view.points(stride)
        step = ((pts - view.X_WC[:3, 3]) @ view.X_WC[:3, 2]) * (stride / min(view.camera.fx, view.camera.fy))
        self_near = P._near_any(pts, robot_v, robot_margin)
        pts, step = pts[~self_near], step[~self_near]
        rep_near = P._near_any(pts, replace, replace_margin)
        kept.append(pts[~rep_near])
        spacing.append(step[~rep_near])
        n_self, n_rep = n_self + int(self_near.sum()), n_rep + int(rep_near.sum())
        known = [*P._grown(robot_v, robot_margin, 0.0), *P._grown(replace, replace_margin, 0.0)]
        seen |= _ref_carve(view, centres, depth_tol + h, known)
    pts = np.concatenate(kept)
    occupied = np.zeros(grid.shape, dtype=bool)
    ijk, inside = grid.index(pts)
    i = ijk[inside]
    occupied[i[:, 0], i[:, 1], i[:, 2]] = True
    accounted = P._near_any(centres, P._grown(replace, replace_margin, h), 0.0)
    for robot_v in poses.values():
        accounted |= P._near_any(centres, P._grown(robot_v, robot_margin, h), 0.0)
    seen_free, accounted = seen.reshape(grid.shape) & ~occupied, accounted.reshape(grid.shape) & ~occupied
    return PerceivedWorld(grid, occupied, seen_free, accounted, unseen_occupied, pts, n_self, n_rep,
                          np.concatenate([np.full(len(k), i, dtype=np.int64) for i, k in enumerate(kept)]),
                          point_spacing=np.concatenate(spacing))


def _ref_boxes(prefix: str, lo: np.ndarray, hi: np.ndarray) -> tuple[Obstacle, ...]:
    out = []
    for k, (a, b) in enumerate(zip(lo, hi, strict=True)):
        X = np.eye(4)
        X[:3, 3] = (a + b) / 2
        size = b - a
        out.append(Obstacle(f"{prefix}_{k}", Box((float(size[0]), float(size[1]), float(size[2]))), X,
                            P.PERCEIVED_COLOR))
    return tuple(out)


def _ref_obstacles(w: PerceivedWorld, prefix: str = "perceived", whole_cells: bool = False) -> tuple[Obstacle, ...]:
    """PerceivedWorld.obstacles as it was: one box obstacle made at a time."""
    if whole_cells:
        return _ref_boxes(prefix, *w._metric(*w.boxes()))
    olo, ohi = P.voxel_boxes(w.occupied)
    piece = P.PIECE_SHARE * w.grid.voxel
    out = _ref_boxes(prefix, *w._cut_to_points(olo, ohi, None, piece)) if olo.shape[0] else ()
    if w.unseen_occupied:
        if w.unseen_cells is None:
            out += _ref_boxes(f"{prefix}_unseen", *w._metric(*P.voxel_boxes(w.unseen)))
        else:  # the sub-cells refine_unseen left unseen, of the voxels still unseen
            split, sub = w.unseen_cells
            sub = sub & np.repeat(np.repeat(np.repeat(w.unseen, split, 0), split, 1), split, 2)
            ulo, uhi = P.voxel_boxes(sub)
            g0, v = np.asarray(w.grid.lo, dtype=float), w.grid.voxel / split
            out += _ref_boxes(f"{prefix}_unseen", g0 + ulo * v, g0 + uhi * v)
    return out


def _ref_world_of(sc, scene, name, est, views):
    """control.world_view._world_of with the reference build (the finer grids' points outside them kept), from
    the views with the readings other views saw through removed as _world_of removes them."""
    from kejia_arm.control.depth_outliers import drop_seen_through

    s = sc.perceived
    views = drop_seen_through(views, s.depth_tol)[0]
    obj = scene.object(name)
    replace: list[Any] = [(obj.shape, obj.X_WO, s.target_margin)]
    replace += [(o.shape, o.X_WO, s.target_margin) for o in scene.objects if o.name != name]
    support = support_box(est, views, 0.01)
    if support is not None:
        replace.append((support[0], support[1], s.replace_margin))
    kw = dict(robot_margin=s.robot_margin, replace=replace, replace_margin=s.replace_margin, depth_tol=s.depth_tol,
              unseen_occupied=s.unseen_occupied)
    world = _ref_build(views, grid_for(sc, scene, support, obj.X_WO, views), **kw)
    fine = []
    for lo, hi in fine_boxes(world.grid, [obj.X_WO[:3, 3], obj.X_WO_place[:3, 3]]):
        world.hand_over(lo, hi)
        f = _ref_build(views, GridSpec(tuple(lo), tuple(hi), s.fine_voxel), **kw)
        if s.unseen_occupied and s.unseen_split > 1:
            P.refine_unseen(f, views, s.fine_depth_tol, s.unseen_split)
        fine.append(f)
    world.fine = fine
    seen = _ref_obstacles(world)
    for k, f in enumerate(fine):
        seen += _ref_obstacles(f, f"perceived_fine{k}")
    if support is not None:
        seen = (Obstacle("perceived_support", support[0], support[1], (0.5, 0.4, 0.3, 1.0)), *seen)
    return world, seen


# ---------------------------------------------------------------- the comparisons


def _same_voxels(a: PerceivedWorld, b: PerceivedWorld) -> None:
    assert a.grid == b.grid
    for f in ("occupied", "seen_free", "accounted", "unseen", "blocked"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def _same_world(new: PerceivedWorld, ref: PerceivedWorld, inside_only: bool) -> None:
    """Identical voxels; the points (their view and spacing too) identical, or, ``inside_only``, identical to the
    reference's inside the grid, in its order."""
    _same_voxels(new, ref)
    keep = ref.grid.index(ref.points)[1] if inside_only else np.ones(len(ref.points), dtype=bool)
    np.testing.assert_array_equal(new.points, ref.points[keep])
    np.testing.assert_array_equal(new.point_view, ref.point_view[keep])
    np.testing.assert_array_equal(new.point_spacing, ref.point_spacing[keep])
    if not inside_only:
        assert (new.removed_robot, new.removed_replaced) == (ref.removed_robot, ref.removed_replaced)


def _same_obstacles(a: tuple[Obstacle, ...], b: tuple[Obstacle, ...]) -> None:
    assert [o.name for o in a] == [o.name for o in b]
    for x, y in zip(a, b, strict=True):
        assert x.shape == y.shape and x.color == y.color, x.name  # Box sizes compared as floats, exactly
        np.testing.assert_array_equal(x.X_WG, y.X_WG, err_msg=x.name)
        assert x.X_WG.shape == (4, 4) and x.X_WG.dtype == np.float64


# ---------------------------------------------------------------- the pick's own views


def _pick_views(scene_name: str, seed: int):
    """The scenario's seeded placement on ``scene_name`` with seeded unmodelled obstacles, rendered with depth noise
    from every head camera position, the arm at its start; the estimate's support plane from the true one."""
    sc = apply_overrides(load_scenario(), [f"scene={scene_name}", "world=perceived", f"seed={seed}",
                                           "task.placement.randomize=true"])
    scene, name = pick_scene(sc)
    truth = dataclasses.replace(scene, obstacles=scene.obstacles + unmodelled_obstacles(scene, name, 5, seed))
    q = np.asarray(scene.q_start, dtype=float)
    finger = sc.gripper.open_width
    robot = tuple(arm_shapes(scene, q, finger))
    renderer = view_renderer(sc, truth)
    renderer.set_arm(q, finger)
    K, cam = intrinsics(sc.camera), sc.camera
    views = []
    for k, X in enumerate(camera_poses(sc, scene)):
        depth = noisy_depth(renderer.clean_depth(X), K, np.random.default_rng([seed, k]), scale=cam.noise_scale,
                            dropout_angle=math.radians(cam.dropout_angle_deg),
                            depth_range=(cam.depth_min, cam.depth_max))
        views.append(DepthView(np.asarray(depth, dtype=float), K, X, robot))
    obj = scene.object(name)
    # the plane the object stands on: its lowest point's height (an estimate's plane is this, seen through noise)
    bottom = float(obj.X_WO[2, 3]) - _half_height(obj.shape)
    return sc, scene, name, SimpleNamespace(plane=np.array([0.0, 0.0, 1.0, -bottom])), views


def _half_height(shape) -> float:
    if isinstance(shape, Box):
        return shape.size[2] / 2
    if isinstance(shape, Cylinder):
        return shape.length / 2
    return float(getattr(shape, "radius", 0.0))


@pytest.mark.parametrize("scene_name,seed", [("table_pick", 2), ("cluttered_table", 3), ("shelf_pick", 2),
                                             ("shelf_pick", 5)])
def test_the_picks_world_is_the_whole_image_builds(scene_name: str, seed: int) -> None:
    """From one view, then from all of them: the coarse and the finer worlds' voxels, the coarse world's points,
    the finer worlds' points inside them, and every obstacle (name, size, pose) exactly the reference's."""
    sc, scene, name, est, views = _pick_views(scene_name, seed)
    # the reference below replaces the support only: the boards (perceived.fit_planes) are
    # tests/control/test_world_view_boards.py's
    sc = apply_overrides(sc, ["perceived.fit_planes=false"])
    for some in (views[:1], views):
        fresh = [DepthView(v.depth, v.camera, v.X_WC, v.robot) for v in some]  # nothing read before
        world, seen, _ = _world_of(sc, scene, name, est, fresh)
        ref, ref_seen = _ref_world_of(sc, scene, name, est, some)
        _same_world(world, ref, inside_only=False)
        assert len(world.fine) == len(ref.fine) >= 1
        for f, g in zip(world.fine, ref.fine, strict=True):
            _same_world(f, g, inside_only=True)
            assert f.occupied.any()
        _same_obstacles(seen, ref_seen)
        assert len(seen) > 20
        # built again from the same views (their readings kept from the first build): the same world
        again, seen2, _ = _world_of(sc, scene, name, est, fresh)
        _same_voxels(again, world)
        _same_obstacles(seen2, seen)


# ---------------------------------------------------------------- random analytic views


def _random_case(rng: np.random.Generator):
    """A table with a few random solids, 1-3 noisy views from random eyes, a random grid (some fine, some partly
    out of the image or behind a camera), a random smoothing gate."""
    shapes = [TABLE]
    for _ in range(int(rng.integers(1, 6))):
        c = [rng.uniform(0.2, 0.8), rng.uniform(-0.3, 0.3), 0.5]
        kind = int(rng.integers(3))
        if kind == 0:
            size = rng.uniform(0.02, 0.15, 3)
            c[2] += size[2] / 2
            shapes.append((Box(tuple(float(x) for x in size)), pose(c, [0, 0, rng.uniform(-np.pi, np.pi)])))
        elif kind == 1:
            r, L = rng.uniform(0.01, 0.06), rng.uniform(0.03, 0.2)
            c[2] += L / 2
            shapes.append((Cylinder(float(r), float(L)), pose(c)))
        else:
            r = rng.uniform(0.01, 0.06)
            c[2] += r
            shapes.append((Sphere(float(r)), pose(c)))
    cam = Cam()
    views = []
    for _ in range(int(rng.integers(1, 4))):
        eye = np.array([rng.uniform(0.0, 1.0), rng.uniform(-0.6, 0.6), rng.uniform(0.9, 1.7)])
        X = look_at(eye, [rng.uniform(0.3, 0.7), rng.uniform(-0.2, 0.2), 0.5])
        z = render(cam, X, shapes)
        noisy = np.where(z > 0, z + rng.normal(0.0, 0.002, z.shape), 0.0)
        noisy[rng.random(z.shape) < 0.03] = 0.0  # dropouts
        views.append(DepthView(noisy, cam, X))
    voxel = float(rng.choice([0.005, 0.01, 0.02, 0.03]))
    lo = np.array([rng.uniform(-0.1, 0.6), rng.uniform(-0.5, 0.2), rng.uniform(0.4, 0.55)])
    ext = rng.uniform(0.08, 0.5, 3) if voxel >= 0.01 else rng.uniform(0.04, 0.2, 3)
    grid = GridSpec(tuple(float(x) for x in lo), tuple(float(x) for x in lo + ext), voxel)
    target = shapes[int(rng.integers(1, len(shapes)))]
    kw = dict(replace=[TABLE, (target[0], target[1], 0.005)], smooth_gate=float(rng.choice([0.0, 0.003, 0.005, 0.02])),
              unseen_occupied=bool(rng.random() < 0.8))
    return views, grid, kw


def test_random_views_and_grids_give_the_whole_image_builds_world() -> None:
    """Seeded random scenes, views and grids: with the points outside the grid kept, the world (voxels, points, counts)
    is the reference's exactly; without them, the same voxels and the reference's points inside the grid; and the
    obstacles of both are the reference's."""
    rng = np.random.default_rng(924)
    cases = sized(120, 30)
    windowed = 0
    for _ in range(cases):
        views, grid, kw = _random_case(rng)
        ref = _ref_build(views, grid, **kw)
        full = build_perceived_world([DepthView(v.depth, v.camera, v.X_WC) for v in views], grid, **kw)
        cut = build_perceived_world([DepthView(v.depth, v.camera, v.X_WC) for v in views], grid, outside_points=False,
                                    **kw)
        _same_world(full, ref, inside_only=False)
        _same_world(cut, ref, inside_only=True)
        for w in (full, cut):
            _same_obstacles(w.obstacles(), _ref_obstacles(ref))
            _same_obstacles(w.obstacles(whole_cells=True), _ref_obstacles(ref, whole_cells=True))
        windowed += int(any(P._window(v, grid) is not None for v in views))
    assert windowed > cases // 2  # most cases read a window of the image


# ---------------------------------------------------------------- the checks against a perceived world


@pytest.mark.parametrize("scene_name,seed", [("shelf_pick", 2), ("cluttered_table", 3), ("table_pick", 2)])
def test_the_kernels_verdicts_in_the_picks_world_are_fcls(scene_name: str, seed: int) -> None:
    """The kernel's grid over a perceived world's hundreds of small boxes (its cell from their size; a moving link's
    query bounded by its spheres' box, each candidate and each geometry's spheres tried only where their bounds meet;
    the links that hang from the mount looked up once): on seeded uniform and near-contact configurations, the model's
    verdicts, one at a time and in batches, are plain FCL's, the kernel's own calls (free, colliding) never contradict
    FCL, and both lane codes agree."""
    from kejia_arm.planning.collision import _sphere_kernel
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from tests.planning.collision.test_collision import _near_contact, _random_q
    from tests.planning.collision.test_sphere_kernel import _lanes

    sc, scene, name, est, views = _pick_views(scene_name, seed)
    _world, seen, _ = _world_of(sc, scene, name, est, views)
    model = CollisionModel(dataclasses.replace(scene, obstacles=seen))
    assert model.kernel_summary["obstacles_in_reach"] > 200  # the grid's (above 24)
    rng = np.random.default_rng(seed)
    Q = _random_q(model, rng, sized(3000, 600))
    ref = np.array([model.in_collision_fcl(q) for q in Q])
    B = _near_contact(model, rng, Q[:200], ref[:200], sized(150, 30))
    Q = np.concatenate([Q, B])
    ref = np.concatenate([ref, [model.in_collision_fcl(q) for q in B]])
    assert 0.2 < ref.mean() < 0.9
    assert np.array_equal(model.in_collision_batch(Q), ref)
    assert np.array_equal(np.array([model.in_collision(q) for q in Q]), ref)
    kv = model.kernel_verdicts(Q)
    assert not ref[kv == 0].any() and ref[kv == 1].all()
    if _sphere_kernel.avx2():
        with _lanes(False):
            scalar = model.kernel_verdicts(Q)
        with _lanes(True):
            assert np.array_equal(model.kernel_verdicts(Q), scalar)

"""Next-best views and the finer grids of the perceived world, on analytic scenes rendered by the independent
ray caster of ``tests/planning/world/test_perceived.py``."""

from __future__ import annotations

import numpy as np

from kejia_arm.control.view_planning import NBV_RANGE, candidate_eyes, next_views, pick_region, visible_from
from kejia_arm.planning.world.perceived import DepthView, GridSpec, build_perceived_world, shape_distance
from kejia_arm.planning.world.scene import Box, pose
from tests.planning.world.test_perceived import Cam, look_at, render

TABLE = (Box((1.0, 1.0, 0.04)), pose([0.5, 0.0, 0.48]))  # top face at z = 0.50
WALL = (Box((0.04, 0.5, 0.3)), pose([0.42, 0.0, 0.65]))  # a tall wall in front of the object
FLOOR = (Box((20.0, 20.0, 0.1)), pose([0.0, 0.0, -0.05]))  # past the table's edge a ray reads the floor
OBJECT = np.array([0.55, 0.0, 0.54])
CAM = Cam(width=160, height=120, fx=130.0, fy=130.0, cx=80.0, cy=60.0)
NO_ARM = (np.zeros((0, 3)), np.zeros(0))


def _world(views, voxel: float = 0.02):
    return build_perceived_world(views, GridSpec((0.1, -0.4, 0.46), (0.9, 0.4, 0.9), voxel))


def _view(eye, target=OBJECT) -> DepthView:
    X = look_at(np.asarray(eye, dtype=float), target)
    return DepthView(render(CAM, X, [FLOOR, TABLE, WALL]), CAM, X)


def test_the_chosen_view_sees_what_the_first_one_could_not() -> None:
    """A camera low in front of a wall leaves the space behind it unseen; the next view is chosen from the world
    alone (no scene geometry), and rendering it (the independent ray caster) makes that space seen."""
    first = _view([-0.1, 0.0, 0.7])
    w = _world([first])
    region = pick_region(w, [0.1, 0.0, 0.0], OBJECT, OBJECT + [0.1, 0.0, 0.0])
    before = int((w.unseen & region).sum())
    assert before > 50
    chosen, info = next_views(w, region, [OBJECT], CAM, (0.2, 3.0), NO_ARM, floor_z=0.55, n=1)
    assert len(chosen) == 1 and info["gains"][0] > 0
    eye, look = chosen[0]
    assert abs(np.linalg.norm(eye - look) - NBV_RANGE) < 1e-9
    w2 = _world([first, _view(eye, look)])
    after = int((w2.unseen & region).sum())
    # at least half of what the choice predicted is seen (the prediction takes a little unseen space as passable)
    assert before - after >= 0.5 * info["gains"][0], (before, after, info["gains"])
    # the first camera's own position, offered alone, sees nothing of it (the wall is in the way)
    pts = w.grid.centres()[w.unseen & region]
    assert visible_from(w, np.array([-0.1, 0.0, 0.7]), OBJECT, pts, CAM, (0.2, 3.0), NO_ARM).sum() < 0.1 * before


def test_a_ray_through_an_occupied_voxel_the_arm_or_deep_unseen_space_does_not_count() -> None:
    w = _world([_view([-0.4, 0.0, 1.0])])
    deep = np.array([0.6, 0.0, 0.6])  # in the wall's shadow, ~15 cm under its upper edge (z ~0.756 at x = 0.6)
    shallow = np.array([0.6, 0.0, 0.73])  # in the shadow too, ~3 cm under that edge
    assert w.unseen_at(deep[None])[0] and w.unseen_at(shallow[None])[0]
    eye = np.array([-0.2, 0.0, 0.62])  # level with the wall's middle: the ray crosses the wall's occupied voxels
    assert not visible_from(w, eye, deep, deep[None], CAM, (0.2, 3.0), NO_ARM)[0]
    above = np.array([0.75, 0.0, 1.35])
    assert visible_from(w, above, shallow, shallow[None], CAM, (0.2, 3.0), NO_ARM)[0]
    assert not visible_from(w, above, deep, deep[None], CAM, (0.2, 3.0), NO_ARM)[0]  # more than NBV_UNSEEN_DEPTH
    ball = (np.array([(above + shallow) / 2]), np.array([0.05]))
    assert not visible_from(w, above, shallow, shallow[None], CAM, (0.2, 3.0), ball)[0]


def test_candidate_eyes_stand_round_the_looks_above_the_floor() -> None:
    eyes = candidate_eyes([OBJECT], floor_z=0.6)
    assert eyes
    for eye, look in eyes:
        assert abs(np.linalg.norm(eye - look) - NBV_RANGE) < 1e-9 and eye[2] > 0.6


def test_a_finer_grid_takes_over_its_box_and_rounds_less() -> None:
    """Handed over to a 1 cm grid, the block's box keeps every point blocked and the blocking space reaches at
    most a 1 cm voxel's diagonal beyond the block's true surface (2 cm ones reach up to twice as far)."""
    block = (Box((0.06, 0.06, 0.1)), pose([0.55, 0.013, 0.55]))
    X = look_at(np.array([0.5, -0.6, 1.2]), OBJECT)
    view = DepthView(render(CAM, X, [FLOOR, TABLE, block]), CAM, X)
    coarse = build_perceived_world([view], GridSpec((0.1, -0.4, 0.46), (0.9, 0.4, 0.9), 0.02), unseen_occupied=False)
    box = coarse.grid.aligned([0.45, -0.1, 0.46], [0.65, 0.1, 0.7])
    assert box is not None
    lo, hi = box
    # whole voxels of the coarse grid
    np.testing.assert_allclose(((lo - coarse.grid.lo) / 0.02) % 1.0, 0.0, atol=1e-9)
    reach_coarse = _reach(coarse, block)
    handed = coarse.hand_over(lo, hi)
    assert handed > 0 and not coarse.occupied[np.all(
        (coarse.grid.centres() >= lo) & (coarse.grid.centres() <= hi), axis=-1)].any()
    fine = build_perceived_world([view], GridSpec(tuple(lo), tuple(hi), 0.01), unseen_occupied=False)
    coarse.fine = [fine]
    reach_fine = _reach(fine, block)
    assert reach_fine <= 0.01 * np.sqrt(3) + 1e-9 < reach_coarse
    # every kept point near the block is blocked in the finer world
    near = fine.points[shape_distance(fine.points, *block) < 0.002]
    assert near.size and coarse.occupied_at(near).all()


def _reach(world, block) -> float:
    """How far (m) the blocking voxels' cubes reach beyond the block's surface (the farthest cube corner)."""
    c = world.blocked_centres()
    c = c[c[:, 2] > 0.53]  # above the table top's voxels
    h = world.grid.voxel / 2
    corners = np.concatenate([c + h * np.array([sx, sy, sz]) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    d = shape_distance(corners, *block)
    near = d < 0.05  # the block's cubes, not the table's
    return float(d[near].max())


def test_rays_through_spheres_against_points_sampled_along_each_ray() -> None:
    """Seeded random eyes, points and spheres: the count equals the rays on which some sample, every 0.5 mm
    between the eye and the point, lies inside a sphere (rays that only graze a sphere by less than the sampling's
    reach are left out of the comparison)."""
    from kejia_arm.control.view_planning import rays_through_spheres

    rng = np.random.default_rng(24)
    for _ in range(5):
        eyes = rng.uniform(-1.0, 1.0, size=(3, 3)) + [0.0, 0.0, 1.5]
        points = rng.uniform(-0.5, 0.5, size=(200, 3))
        centres = rng.uniform(-0.4, 0.4, size=(4, 3)) + [0.0, 0.0, 0.6]
        radii = rng.uniform(0.03, 0.15, size=4)
        want, ambiguous = 0, 0
        for o in eyes:
            for p in points:
                s = o + np.linspace(0.0, 1.0, int(np.linalg.norm(p - o) / 5e-4) + 2)[:, None] * (p - o)
                d = np.linalg.norm(s[:, None, :] - centres[None], axis=2) - radii[None]
                inside = bool((d < 0).any())
                ambiguous += bool(abs(d.min()) < 1e-6 + 5e-4) and not inside
                want += inside
        got = rays_through_spheres((centres, radii), points, eyes)
        assert want <= got <= want + ambiguous, (got, want, ambiguous)
        assert got > 0


def test_the_grid_grows_over_what_stands_on_the_support_and_not_over_the_arm() -> None:
    """A board (the support) with a post standing 0.35 m on it, rendered by the independent ray caster: the
    highest reading over the board's footprint stands the post's height over the board's top (within a pixel's
    reach); an arm box that reaches higher, given as the view's robot, is left out; the grid then grows past
    ``perceived.height`` to 6 cm over the post."""
    from kejia_arm.control.scenario import load_scenario
    from kejia_arm.control.world_view import STANDING_MARGIN, grid_for, standing_height
    from kejia_arm.planning.world.scene import load_scene

    board = (Box((0.4, 0.4, 0.04)), pose([0.5, 0.0, 0.48]))  # top at z = 0.50
    post = (Box((0.04, 0.04, 0.35)), pose([0.5, 0.1, 0.675]))  # top at z = 0.85
    arm = (Box((0.06, 0.06, 0.5)), pose([0.4, -0.1, 0.9]))  # up to z = 1.15, over the footprint too
    X = look_at(np.array([-0.3, 0.0, 1.4]), np.array([0.5, 0.0, 0.6]))
    cam = Cam(width=320, height=240, fx=260.0, fy=260.0, cx=160.0, cy=120.0)
    depth = render(cam, X, [FLOOR, board, post, arm])
    with_arm = DepthView(depth, cam, X, (arm,))
    support = (board[0], board[1])
    h = standing_height([with_arm], support, 0.03)
    assert abs(h - 0.35) < 0.01, h
    assert standing_height([DepthView(depth, cam, X)], support, 0.03) > 0.6  # the arm's readings, when not left out
    sc = load_scenario()
    grid = grid_for(sc, load_scene("table_pick"), support, np.eye(4), [with_arm])
    assert abs(grid.hi[2] - (0.50 + h + STANDING_MARGIN)) < 1e-9 and h + STANDING_MARGIN > sc.perceived.height


def test_candidate_eyes_at_given_elevations_and_ranges() -> None:
    """Eyes below the point looked at (negative elevations) and at each range: the distance and the elevation
    of each eye as asked, every azimuth step once per (range, elevation)."""
    look = np.array([0.2, 0.0, 0.7])
    els, ranges = (-30.0, 0.0, 20.0), (0.6, 0.9)
    eyes = candidate_eyes([look], floor_z=-1.0, elevations_deg=els, ranges=ranges)
    per = int(round(360.0 / 30.0))
    assert len(eyes) == per * len(els) * len(ranges)
    d = [e - lk for e, lk in eyes]
    got = {(round(float(np.linalg.norm(v)), 9), round(float(np.degrees(np.arcsin(v[2] / np.linalg.norm(v)))), 6))
           for v in d}
    assert got == {(r, el) for r in ranges for el in els}
    # a floor above the lowest eyes drops them
    assert len(candidate_eyes([look], floor_z=look[2] - 0.1, elevations_deg=els, ranges=ranges)) == per * 2 * 2


# a shelf compartment open toward -x (bottom board's top at z = 0.50, top board's underside at 0.80)
SHELF = [
    (Box((0.30, 0.60, 0.02)), pose([0.45, 0.0, 0.49])),  # bottom
    (Box((0.30, 0.60, 0.02)), pose([0.45, 0.0, 0.81])),  # top
    (Box((0.02, 0.60, 0.34)), pose([0.61, 0.0, 0.65])),  # back
]


def test_views_at_given_targets_see_under_a_shelfs_board() -> None:
    """A camera high above the shelf leaves the space under its top board unseen. Given those voxels as the
    targets and eyes round their middle, below and level with it as well as above, the chosen view (rendered by
    the independent ray caster) sees most of them; the default family round the object (12-60 deg above it)
    sees fewer of them than the chosen one."""
    first_eye = np.array([-0.2, 0.0, 1.5])
    first = DepthView(render(CAM, look_at(first_eye, OBJECT), [FLOOR, *SHELF]), CAM, look_at(first_eye, OBJECT))
    grid = GridSpec((0.30, -0.2, 0.46), (0.62, 0.2, 0.86), 0.02)
    w = build_perceived_world([first], grid)
    c = w.grid.centres()
    under = w.unseen & (c[..., 2] > 0.70) & (c[..., 2] < 0.78) & (c[..., 0] < 0.56)
    targets = c[under]
    assert len(targets) > 50
    eyes = candidate_eyes([targets.mean(axis=0)], 0.0, (-35.0, -20.0, -5.0, 10.0, 25.0), (0.7, 0.9))
    none = np.zeros(w.grid.shape, dtype=bool)
    chosen, info = next_views(w, none, [], CAM, (0.2, 3.0), NO_ARM, 0.0, n=1, targets=targets, eyes=eyes)
    assert len(chosen) == 1
    eye, look = chosen[0]
    assert eye[2] < 0.80  # under the top board's level
    X = look_at(eye, look)
    w2 = build_perceived_world([first, DepthView(render(CAM, X, [FLOOR, *SHELF]), CAM, X)], grid)
    still = int(w2.unseen_at(targets).sum())
    assert still <= 0.3 * len(targets), (still, len(targets))
    _, default = next_views(w, none, [OBJECT], CAM, (0.2, 3.0), NO_ARM, 0.0, n=1, targets=targets)
    assert max(default["gains"], default=0) < info["gains"][0]


def _visible_reference(w, eye, look, points, camera, depth_range, spheres):
    """visible_from's answer computed plainly: every half-voxel sample of each ray from the eye, read through the
    world's own ``occupied_at`` and ``unseen_at``, one ray at a time."""
    from kejia_arm.control.view_planning import NBV_UNSEEN_DEPTH

    X = look_at(eye, look)
    step = min([w.grid.voxel, *[f.grid.voxel for f in w.fine]]) / 2
    out = np.zeros(len(points), dtype=bool)
    for n, p in enumerate(points):
        p_C = (p - eye) @ X[:3, :3]
        z = p_C[2]
        if not (depth_range[0] <= z <= depth_range[1]):
            continue
        if abs(p_C[0] / z) * camera.fx > camera.width / 2 or abs(p_C[1] / z) * camera.fy > camera.height / 2:
            continue
        d = p - eye
        length = float(np.linalg.norm(d))
        u = d / length
        if any(np.dot(c - eye, u) > 0 and np.dot(c - eye, u) < length
               and np.dot(c - eye, c - eye) - np.dot(c - eye, u) ** 2 < r * r for c, r in zip(*spheres, strict=True)):
            continue
        ts = np.arange(step, length - 2 * step, step)
        ts = ts[ts < length - 2 * step]
        s = eye + ts[:, None] * u
        if w.occupied_at(s).any() or w.unseen_at(s).sum() * step > NBV_UNSEEN_DEPTH + 1e-12:
            continue
        out[n] = True
    return out


def test_visible_from_against_a_plain_ray_march_with_a_finer_grid() -> None:
    """A shelf seen from above and from the side, a 1 cm grid handed part of the 2 cm one: for seeded eyes round
    the box (inside and outside the grid's reach, with two arm spheres in the way) and seeded points, visible_from
    (its samples only where the grid is, each grid read once per chunk) agrees with the plain reference on every
    point."""
    views = []
    for e in ([-0.2, 0.0, 1.5], [0.3, 0.6, 1.2], [-0.4, -0.3, 0.6]):
        X = look_at(np.array(e), OBJECT)
        views.append(DepthView(render(CAM, X, [FLOOR, *SHELF, WALL]), CAM, X))
    grid = GridSpec((0.30, -0.2, 0.46), (0.62, 0.2, 0.86), 0.02)
    w = build_perceived_world(views, grid)
    lo, hi = grid.aligned([0.4, -0.1, 0.46], [0.55, 0.1, 0.7])
    w.hand_over(lo, hi)
    w.fine = [build_perceived_world(views, GridSpec(tuple(lo), tuple(hi), 0.01))]
    rng = np.random.default_rng(24)
    pts = w.unseen_centres()
    pts = np.concatenate([pts[rng.choice(len(pts), 150, replace=False)], w.grid.centres().reshape(-1, 3)[
        rng.choice(int(np.prod(w.grid.shape)), 150, replace=False)]])
    spheres = (np.array([[0.0, 0.0, 0.9], [0.2, 0.1, 0.7]]), np.array([0.08, 0.05]))
    eyes = candidate_eyes([OBJECT], 0.0, (-35.0, 12.0, 60.0), (0.3, 0.75))
    agree = seen = 0
    for k in rng.choice(len(eyes), 10, replace=False):
        eye, look = eyes[k]
        got = visible_from(w, eye, look, pts, CAM, (0.2, 3.0), spheres)
        want = _visible_reference(w, eye, look, pts, CAM, (0.2, 3.0), spheres)
        agree += int((got == want).sum())
        seen += int(want.sum())
    assert agree == 10 * len(pts) and seen > 100, (agree, seen)


def test_the_support_box_leaves_out_the_arm_held_level_with_it() -> None:
    """A table (top at z = 0.50, front edge at x = 0.0) and a box (the fingers, seen as one) standing on nothing
    10 cm in front of it, its top level with the table's: counted as support, the box's readings stretch the
    support box out to it; as the arm's shape of the view, they are left out and the support box's front stays at
    the table's edge (within the margin and a pixel's spacing)."""
    from types import SimpleNamespace

    from kejia_arm.control.world_view import support_box

    finger = (Box((0.06, 0.4, 0.06)), pose([-0.10, 0.0, 0.47]))
    eye = np.array([-0.6, 0.0, 1.2])
    X = look_at(eye, [0.3, 0.0, 0.5])
    depth = render(CAM, X, [FLOOR, TABLE, finger])
    est = SimpleNamespace(plane=np.array([0.0, 0.0, 1.0, -0.50]))

    def front(views) -> float:
        box, X_B = support_box(est, views, 0.01)
        return float(X_B[0, 3] - box.size[0] / 2)

    assert front([DepthView(depth, CAM, X)]) < -0.06  # the finger box's top read as support
    got = front([DepthView(depth, CAM, X, (finger,))])
    assert -0.02 < got <= 0.0, got


def test_min_gain_sets_the_least_gain_of_a_region_too() -> None:
    """One unseen voxel behind the wall (what refused every lift of table_pick seed 18 was one cell) as the region
    to look at: with the survey's least gain (``NBV_MIN_GAIN``) no view is taken for it, with ``min_gain=1`` one
    is, and rendered (the independent ray caster) it sees that voxel; given as a target, it gets that view with
    the default gain as well (a target list's least gain is ``min_gain`` or its length, the fewer)."""
    from kejia_arm.control.view_planning import NBV_MIN_GAIN

    first = _view([0.0, 0.0, 0.75])
    w = _world([first])
    c = w.grid.centres()
    hidden = np.argwhere(w.unseen & (c[..., 2] > 0.52) & (c[..., 2] < 0.6) & (c[..., 0] > 0.5))
    assert len(hidden) > 0
    target = c[tuple(hidden[len(hidden) // 2])][None, :]
    region = np.zeros(w.grid.shape, dtype=bool)
    region[tuple(hidden[len(hidden) // 2])] = True
    assert NBV_MIN_GAIN > 1
    chosen, info = next_views(w, region, [OBJECT], CAM, (0.2, 3.0), NO_ARM, 0.46, n=1)
    assert info["unseen_in_region"] == 1 and chosen == [] and info["gains"] == []
    chosen, info = next_views(w, region, [OBJECT], CAM, (0.2, 3.0), NO_ARM, 0.46, n=1, min_gain=1)
    assert len(chosen) == 1 and info["gains"] == [1]
    eye, look = chosen[0]
    w2 = _world([first, _view(eye, look)])
    assert not w2.unseen_at(target)[0]
    as_target, info = next_views(w, region, [OBJECT], CAM, (0.2, 3.0), NO_ARM, 0.46, n=1, targets=target)
    assert len(as_target) == 1 and info["gains"] == [1]


def test_a_few_given_targets_get_a_view_however_few() -> None:
    """The wall's shadow of a camera low in front of it: seeded picks of 1-5 of its unseen voxels that some
    candidate view would see, given as the
    targets (a refusal met that few), each get a view that sees every one of them (the independent ray caster's
    rendering then sees them: none left unseen where the choice said it would see it), though fewer than
    NBV_MIN_GAIN; the same voxels as the region to look at get none (a region's view must gain NBV_MIN_GAIN)."""
    from kejia_arm.control.view_planning import NBV_MIN_GAIN

    first = _view([-0.1, 0.0, 0.7])
    w = _world([first])
    c = w.grid.centres()
    shadow = w.unseen & (c[..., 0] > 0.46) & (c[..., 0] < 0.7) & (np.abs(c[..., 1]) < 0.15) & (c[..., 2] > 0.55)
    cells = np.argwhere(shadow)
    # those some candidate view would see (whether a view is taken for them is what is tested)
    seeable = np.zeros(len(cells), dtype=bool)
    for eye, look in candidate_eyes([OBJECT], 0.55):
        seeable |= visible_from(w, eye, look, c[tuple(cells.T)], CAM, (0.2, 3.0), NO_ARM)
    cells = cells[seeable]
    assert len(cells) > 20
    rng = np.random.default_rng(2024)
    for k in (1, 2, 5):
        assert k < NBV_MIN_GAIN
        pick = cells[rng.choice(len(cells), size=k, replace=False)]
        targets = c[tuple(pick.T)]
        chosen, info = next_views(w, np.zeros(w.grid.shape, dtype=bool), [OBJECT], CAM, (0.2, 3.0), NO_ARM,
                                  floor_z=0.55, n=1, targets=targets)
        assert len(chosen) == 1 and 1 <= info["gains"][0] <= k
        eye, look = chosen[0]
        seen = visible_from(w, eye, look, targets, CAM, (0.2, 3.0), NO_ARM)
        w2 = _world([first, _view(eye, look)])
        assert not w2.unseen_at(targets[seen]).any()
        region = np.zeros(w.grid.shape, dtype=bool)
        region[tuple(pick.T)] = True
        none_chosen, as_region = next_views(w, region, [OBJECT], CAM, (0.2, 3.0), NO_ARM, floor_z=0.55, n=1)
        assert as_region["unseen_in_region"] == k and none_chosen == []

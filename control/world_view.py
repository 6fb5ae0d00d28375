"""The scene the pick's planner is given: the scene file's (``world: modelled``), the collision world
the camera saw (``perceived``), or both. (The simulated scene with obstacles the planner is not told about,
``unmodelled_obstacles``, is :func:`~kejia_arm.control.pick_task.with_unmodelled`'s: its screen plays the pick.)

:func:`perceived_plan_scene` builds the perceived world
(:func:`~kejia_arm.planning.world.perceived.build_perceived_world`) from the sighting's depth image,
with the arm's own collision geometry at the joint angles it was seen at filtered out, and the target
(at its estimated pose), the scene's other objects (at their poses) and the support surface (the estimated
plane, as a box under the plane's points) replaced by shapes the planner knows. Where the pick then finds no
plan, :func:`look_where_refused` looks at the unseen cells its refused grasps met and the world is rebuilt.
The blocking voxels become box obstacles (:meth:`~kejia_arm.planning.world.perceived.PerceivedWorld.obstacles`),
so every check of the planner - OMPL's, the straight moves', the dense re-checks - sees them as it sees a scene's.

Size: the module is past the layout's 800 lines (about 1,050 with the boards of 12-25) since the corridor views and
the refusal look were added beside the survey; splitting the view choice (survey, next-best, corridor, refusal) into
a module of its own is the next step, not done here.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.control.camera import intrinsics
from kejia_arm.control.scenario import Scenario
from kejia_arm.errors import ScenarioError
from kejia_arm.planning.collision.arm_geometry import load_arm_geometry
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.grasping.grasps import LIFT_HEIGHT
from kejia_arm.planning.world.obstacle_blocks import Obstacles, map_obstacles
from kejia_arm.planning.world.perceived import (
    DepthView,
    GridSpec,
    PerceivedWorld,
    _near_any,
    build_perceived_world,
    refine_unseen,
    shape_distance,
)
from kejia_arm.planning.world.planes import BOARD_THICKNESS, THIN_CELL, Board, accounted_shape, find_boards, thin_points
from kejia_arm.planning.world.scene import Box, Obstacle, Scene, Shape, bounding_radius
from kejia_arm.planning.world.unmodelled import NAME_PREFIX as UNMODELLED_PREFIX

#: every how many pixels (rows and columns) the support's extent is read from a view
SUPPORT_STRIDE = 4
#: Thickness (m) of the box that stands for the perceived support surface, under its plane.
SUPPORT_THICKNESS = 0.04


def arm_shapes(scene: Scene, q: NDArray[np.float64], finger_position: float) -> list[tuple[Shape, NDArray[np.float64]]]:
    """The arm's collision shapes and their poses in W at ``q``, each finger at ``finger_position`` (m)."""
    cm = CollisionModel(dataclasses.replace(scene, obstacles=(), objects=()))
    cm.set_finger_position(finger_position)
    return shapes_at(cm, q)


def shapes_at(cm: CollisionModel, q: NDArray[np.float64]) -> list[tuple[Shape, NDArray[np.float64]]]:
    """The arm's collision shapes and their poses in W at ``q`` in the collision model ``cm``."""
    poses = cm.geometry_poses(q)
    out: list[tuple[Shape, NDArray[np.float64]]] = []
    by_link: dict[str, list[Any]] = {}
    for g in load_arm_geometry().geometries:
        by_link.setdefault(g.link, []).append(g.shape)
    for link, shapes in by_link.items():
        Xs = poses.get(link, [])
        if len(Xs) != len(shapes):
            raise ScenarioError(f"the collision model holds {len(Xs)} geometries of {link}, the URDF {len(shapes)}")
        out.extend(zip(shapes, Xs, strict=True))
    return out


def support_box(
    estimate: Any, views: list[DepthView], margin: float, near: float = 0.01, robot_margin: float = 0.02,
) -> tuple[Box, NDArray[np.float64]] | None:
    """A box standing for the support surface: its top on the estimated plane, its extent the bounds (in
    the plane, plus ``margin``) of every view's points within ``near`` of the plane (the 0.5th to 99.5th
    percentile: a stray reading does not stretch it), :data:`SUPPORT_THICKNESS` thick; None without a plane.
    A view's points within ``robot_margin`` of the arm's collision shapes of that view (``DepthView.robot``) are
    left out: the fingers held level with the plane in front of a shelf are not its board."""
    plane = getattr(estimate, "plane", None)
    if plane is None:
        return None
    scale = float(np.linalg.norm(plane[:3]))
    n = np.asarray(plane[:3], dtype=float) / scale
    d = float(plane[3]) / scale
    kept = []
    for view in views:
        q = view.points(SUPPORT_STRIDE)
        q = q[np.abs(q @ n + d) <= near]
        kept.append(q[~_near_any(q, view.robot, robot_margin)])  # farther than the margin from every arm shape
    p = np.concatenate(kept)
    if len(p) < 3:
        return None
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, ref)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = p.mean(axis=0)
    c = c - (n @ c + d) * n  # onto the plane
    a, b = (p - c) @ u, (p - c) @ v
    lo = np.array([np.percentile(a, 0.5), np.percentile(b, 0.5)]) - margin
    hi = np.array([np.percentile(a, 99.5), np.percentile(b, 99.5)]) + margin
    X = np.eye(4)
    X[:3, :3] = np.column_stack([u, v, n])
    X[:3, 3] = c + ((lo[0] + hi[0]) / 2) * u + ((lo[1] + hi[1]) / 2) * v - (SUPPORT_THICKNESS / 2) * n
    return Box((float(hi[0] - lo[0]), float(hi[1] - lo[1]), SUPPORT_THICKNESS)), X


#: most height (m) above the support the grid grows to, to hold what stands on the support (:func:`standing_height`)
GRID_MAX_HEIGHT = 0.6
#: every how many pixels the views are read for :func:`standing_height`; how far (m) above the highest such point
#: the grid reaches
STANDING_STRIDE, STANDING_MARGIN = 8, 0.06


def standing_height(views: list[DepthView], support: tuple[Box, NDArray[np.float64]], margin: float) -> float:
    """How high (m) above the support box's top the highest reading over its footprint (5 cm wider each side)
    stands, leaving out the readings within ``margin`` of the arm's collision shapes of their view: a shelf's walls
    and top board, which a grid of ``perceived.height`` would leave out (and the planner would not see). 0 if none."""
    box, X = support
    half = np.asarray(box.size, dtype=float) / 2
    best = 0.0
    for v in views:
        p = v.points(STANDING_STRIDE)
        local = (p - X[:3, 3]) @ X[:3, :3]
        over = np.all(np.abs(local[:, :2]) <= half[:2] + 0.05, axis=1) & (local[:, 2] > half[2])
        p, h = p[over], local[over, 2] - half[2]
        h = h[~_near_any(p, v.robot, margin)]
        if len(h):
            best = max(best, float(h.max()))
    return best


def grid_for(
    scenario: Scenario, scene: Scene, support: tuple[Box, NDArray[np.float64]] | None, X_WO: Any,
    views: list[DepthView] | None = None,
) -> GridSpec:
    """The perceived world's grid, the workspace of the pick: over the support surface's extent (its box's
    bounds in W, 5 cm wider each side) from 5 cm under its top to ``perceived.height`` above it, or higher where
    ``views`` show something standing on the support higher than that (:func:`standing_height`, up to
    :data:`GRID_MAX_HEIGHT`); without a support, ``perceived.reach`` around the object. Space outside the grid is
    not the perceived world's."""
    s = scenario.perceived
    if support is not None:
        box, X = support
        half = np.abs(X[:3, :3]) @ (np.asarray(box.size) / 2)
        lo, hi = X[:3, 3] - half, X[:3, 3] + half
        top = float(hi[2])
        lo_xy, hi_xy = lo[:2] - 0.05, hi[:2] + 0.05
        if views:
            stand = standing_height(views, support, s.robot_margin + 0.01)
            height = max(s.height, min(stand + STANDING_MARGIN, GRID_MAX_HEIGHT))
            return GridSpec((float(lo_xy[0]), float(lo_xy[1]), top - 0.05),
                            (float(hi_xy[0]), float(hi_xy[1]), top + height), s.voxel)
    else:
        c = np.asarray(X_WO, dtype=float)[:3, 3]
        top = float(c[2]) - 0.05
        lo_xy, hi_xy = c[:2] - s.reach, c[:2] + s.reach
    return GridSpec(
        (float(lo_xy[0]), float(lo_xy[1]), top - 0.05),
        (float(hi_xy[0]), float(hi_xy[1]), top + s.height),
        s.voxel,
    )


#: seeded random configurations the survey pose is chosen among (besides joint 1 turned from the start)
SURVEY_SAMPLES = 48
#: turns (deg) of joint 1 from the start pose tried as survey poses
SURVEY_TURNS_DEG = (-90.0, -60.0, -30.0, 30.0, 60.0, 90.0)


def camera_poses(scenario: Scenario, scene: Scene) -> list[NDArray[np.float64]]:
    """``X_WC`` of the head camera at ``camera.position`` and at each of ``camera.look_again_from`` (all
    looking at ``camera.target``, given in the mount frame B)."""
    from kejia_arm.control.camera import look_at

    X_WB = np.asarray(scene.X_WB, dtype=float)
    cam = scenario.camera
    return [X_WB @ look_at(p, cam.target) for p in [cam.position, *cam.look_again_from]]


def view_renderer(scenario: Scenario, truth_scene: Scene) -> Any:
    """One :class:`~kejia_arm.control.camera.ViewRenderer` of the simulated scene ``truth_scene``."""
    from kejia_arm.control.camera import ViewRenderer
    from kejia_arm.control.station import build_plant

    return ViewRenderer(lambda b: build_plant(b, scenario, truth_scene)[:2], scenario.camera, scenario.seed)


def rendered_views(
    renderer: Any, scenario: Scenario, poses: list[NDArray[np.float64]], q: NDArray[np.float64],
    finger: float, robot: tuple[Any, ...], t0: float,
) -> list[DepthView]:
    """The depth views from ``poses`` with the arm at ``q`` (the k-th rendered at time ``t0 + k / 30`` s, the
    noise's seed), each carrying the arm's collision shapes ``robot`` at ``q``."""
    K = intrinsics(scenario.camera)
    renderer.set_arm(q, finger)
    return [
        DepthView(np.asarray(renderer.depth(X, t0 + k / 30.0), dtype=float), K, X, robot) for k, X in enumerate(poses)
    ]


def hidden_by_arm(
    cm: CollisionModel, q: NDArray[np.float64], points: NDArray[np.float64], eyes: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Which of ``points`` (n, 3) the arm at ``q`` hides from every one of the cameras at ``eyes`` (k, 3): the
    segment from the camera to the point passes through the bounding sphere of one of the arm's collision
    geometries (an over-estimate of the arm's shadow)."""
    from kejia_arm.planning.world.scene import bounding_radius

    placed = shapes_at(cm, q)
    C = [np.asarray(X)[:3, 3] for _, X in placed]
    R = [bounding_radius(shape) for shape, _ in placed]
    centres, radii = np.asarray(C), np.asarray(R)
    hidden = np.ones(points.shape[0], dtype=bool)
    for o in eyes:
        d = points - o
        length = np.linalg.norm(d, axis=1)
        u = d / length[:, None]
        oc = centres - o  # (s, 3)
        t = u @ oc.T  # (n, s)
        perp2 = np.einsum("ij,ij->i", oc, oc)[None, :] - t * t
        hidden &= np.any((t > 0) & (t < length[:, None]) & (perp2 < radii[None, :] ** 2), axis=1)
    return hidden


#: (joint 2, joint 3) changes (deg) from the start tried as survey poses, each with joint 1 as it is and turned by
#: each of :data:`SURVEY_TURNS_DEG`: the arm raised or drawn back out of the cameras' way
SURVEY_REACH_DEG = ((15.0, 0.0), (30.0, 0.0), (15.0, 30.0), (30.0, 30.0), (30.0, -30.0), (-15.0, 0.0), (-30.0, 0.0),
                    (0.0, -30.0), (0.0, 30.0), (-30.0, 30.0), (-15.0, 15.0), (-15.0, -15.0))


def survey_candidates(scenario: Scenario, cm: CollisionModel, q0: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """The survey poses tried from the start ``q0``: joint 1 turned (:data:`SURVEY_TURNS_DEG`), the arm raised or
    drawn back (:data:`SURVEY_REACH_DEG`, with each turn), and :data:`SURVEY_SAMPLES` seeded in-limit configurations."""
    lim = cm.params.limits
    rng = np.random.default_rng([scenario.seed & 0xFFFFFFFF, 7])
    turns = [q0 + np.radians([d, 0, 0, 0, 0, 0]) for d in SURVEY_TURNS_DEG]
    turns += [q0 + np.radians([d, a, b, 0, 0, 0]) for a, b in SURVEY_REACH_DEG for d in (0.0, *SURVEY_TURNS_DEG)]
    return [*turns, *rng.uniform(lim.lower, lim.upper, size=(SURVEY_SAMPLES, 6))]


def survey_pose(
    scenario: Scenario, scene: Scene, world: PerceivedWorld, q0: NDArray[np.float64], finger: float,
    eyes: NDArray[np.float64], unseen: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64] | None, dict[str, Any]]:
    """The configuration to look again from: among joint 1 turned from ``q0`` (:data:`SURVEY_TURNS_DEG`), the arm
    raised or drawn back (:data:`SURVEY_REACH_DEG`, with each turn) and :data:`SURVEY_SAMPLES` seeded in-limit
    configurations, those reached from ``q0`` by a joint line free in ``scene`` (the first look's world, unseen
    space blocking), the one that hides the fewest of the ``unseen`` points (default: every unseen voxel of the
    world) from every camera (:func:`hidden_by_arm`); None where none hides fewer than ``q0``. A pose with one of
    the arm's geometries' centres under the top of ``scene``'s support box is not taken (as in :func:`survey_step`)."""
    from kejia_arm.planning.grasping.straight_moves import path_free

    cm = CollisionModel(scene)
    cm.set_finger_position(finger)
    unseen = world.unseen_centres() if unseen is None else unseen
    base = int(hidden_by_arm(cm, q0, unseen, eyes).sum())
    best, best_n, tried = None, base, 0
    top = support_top(scene)
    for q in survey_candidates(scenario, cm, q0):
        # as a step of the walk: no pose with a geometry's centre under the support's top
        if not cm.is_valid(q) or arm_spheres(cm, q)[0][:, 2].min() < top:
            continue
        n = int(hidden_by_arm(cm, q, unseen, eyes).sum())
        if n >= best_n:
            continue
        tried += 1
        if path_free(cm, np.array([q0, q])):
            best, best_n = np.asarray(q, dtype=float), n
    info = {"hidden_unseen_at_start": base, "hidden_unseen_at_survey": best_n, "unseen_before": int(unseen.shape[0]),
            "q_survey": None if best is None else best.tolist(), "lines_checked": tried}
    return best, info


#: most steps of the survey walk (:func:`survey_walk`)
SURVEY_STEPS = 6
#: the joint steps of the survey walk from where the arm stands: each of these joints (0-based) by +- each of
#: SURVEY_STEP_DEG
SURVEY_STEP_JOINTS, SURVEY_STEP_DEG = (0, 1, 2, 4), (10.0, 20.0, 30.0)
#: at most this many unseen points (every k-th) judge a step of the survey walk
SURVEY_POINTS = 500
#: at most this many joint lines checked a step of the survey walk
SURVEY_LINES = 60
#: how much (m) the support box is grown each side in its plane for the survey walk's checks
SURVEY_SUPPORT_GROWTH = 0.05


def grown_support(obstacles: Obstacles) -> Obstacles:
    """``obstacles`` with the support box (``perceived_support``) grown by :data:`SURVEY_SUPPORT_GROWTH` each side in
    its plane, for the checks of a survey move: a later look may see more of the support and widen its box."""
    g = 2 * SURVEY_SUPPORT_GROWTH

    def grow(o: Obstacle) -> Obstacle:
        if o.name == "perceived_support" and isinstance(o.shape, Box):
            return dataclasses.replace(o, shape=Box((o.shape.size[0] + g, o.shape.size[1] + g, o.shape.size[2])))
        return o

    return map_obstacles(obstacles, grow)


def support_top(scene: Scene) -> float:
    """The height (m, W) of the top of the scene's support box (``perceived_support``); -inf without one."""
    obs = scene.obstacles.singles() if isinstance(scene.obstacles, Obstacles) else scene.obstacles  # not the boxes'
    sup = [o for o in obs if o.name == "perceived_support" and isinstance(o.shape, Box)]
    return max((float(o.X_WG[2, 3]) + o.shape.size[2] / 2 for o in sup), default=-np.inf)  # type: ignore[union-attr]


def arm_spheres(cm: CollisionModel, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The bounding spheres (centres (s, 3), radii (s,)) of the arm's collision geometries at ``q`` in ``cm``."""
    from kejia_arm.planning.world.scene import bounding_radius

    placed = shapes_at(cm, q)
    return np.array([np.asarray(X)[:3, 3] for _, X in placed]), np.array([bounding_radius(sh) for sh, _ in placed])


def survey_step(
    scenario: Scenario, scene: Scene, q: NDArray[np.float64], q0: NDArray[np.float64], finger: float,
    points: NDArray[np.float64], eyes: NDArray[np.float64],
) -> tuple[NDArray[np.float64] | None, dict[str, Any]]:
    """One step of the survey walk from ``q``: among the survey poses of the start ``q0``
    (:func:`survey_candidates`) and the joint steps from ``q`` (:data:`SURVEY_STEP_JOINTS` by each of
    +-:data:`SURVEY_STEP_DEG`), those collision-free whose bounding spheres stand in fewer of the rays from
    ``eyes`` to ``points`` than at ``q`` (:func:`~kejia_arm.control.view_planning.rays_through_spheres`), the one in
    fewest that a joint line from ``q`` reaches free in ``scene`` (the world seen so far, unseen space blocking:
    the arm moves only through space seen free or where it stands itself). None where none does."""
    from kejia_arm.control.view_planning import RayBundle
    from kejia_arm.planning.grasping.straight_moves import path_free

    cm = CollisionModel(scene)
    cm.set_finger_position(finger)
    rays = RayBundle(points, eyes)
    base = rays.blocked(arm_spheres(cm, q))
    steps = [q + np.radians(sign * a) * np.eye(6)[j] for j in SURVEY_STEP_JOINTS for a in SURVEY_STEP_DEG
             for sign in (1, -1)]
    scored: list[tuple[int, int, NDArray[np.float64]]] = []
    top = support_top(scene)
    for c in [*survey_candidates(scenario, cm, q0), *steps]:
        # no pose with a geometry's centre under the support's top: a shelf's board or a table may reach further
        # than the support box seen so far
        if cm.is_valid(c) and arm_spheres(cm, c)[0][:, 2].min() >= top:
            n = rays.blocked(arm_spheres(cm, c))
            if n < base:
                scored.append((n, len(scored), np.asarray(c, dtype=float)))
    scored.sort(key=lambda x: (x[0], x[1]))
    info: dict[str, Any] = {"rays_blocked": base, "better": len(scored), "lines_checked": 0}
    for n, _, c in scored[:SURVEY_LINES]:
        info["lines_checked"] += 1
        if path_free(cm, np.array([q, c])):
            info["rays_blocked_after"] = n
            return c, info
    return None, info


#: rounds of next-best views (each up to ``view_planning.NBV_VIEWS`` further views, the world rebuilt after it)
NBV_ROUNDS = 2
#: rounds of views at the approach corridor (:func:`corridor_unseen`) after the next-best views' rounds
CORRIDOR_ROUNDS = 2
#: how many of the grasp candidates (cheapest first) make the approach corridor; the joint-space samples taken
#: along each one's approach, pre-grasp to grasp, both included
CORRIDOR_CANDIDATES, CORRIDOR_SAMPLES = 40, 4
#: an unseen voxel is in the corridor when one of the arm's shapes comes within its half-diagonal plus this (m)
CORRIDOR_MARGIN = 0.01
#: the camera positions tried at the corridor: round the middle of its unseen voxels at these elevations (deg;
#: negative = below it, looking up: under a shelf's board) and distances (m)
CORRIDOR_ELEVATIONS_DEG, CORRIDOR_RANGES = (-35.0, -20.0, -5.0, 10.0, 25.0), (0.7, 0.9)
#: a corridor round is taken only where at least this many of the corridor's voxels are unseen
CORRIDOR_MIN = 1


def corridor_unseen(
    scene: Scene, name: str, world: PerceivedWorld, q_ref: NDArray[np.float64], finger: float, params: Any = None,
) -> NDArray[np.float64]:
    """The approach corridor's unseen voxels: the centres (n, 3; coarse and finer grids) of the unseen voxels of
    ``world`` that one of the arm's collision shapes (fingers at ``finger``) comes within the voxel's
    half-diagonal plus :data:`CORRIDOR_MARGIN` of, at the pre-grasp, at the grasp or at the joint-space samples
    between them (:data:`CORRIDOR_SAMPLES`) of the first :data:`CORRIDOR_CANDIDATES` grasp candidates of
    ``name`` (ranked from ``q_ref``). These are the voxels that, unseen and so blocking, refuse those grasps."""
    from kejia_arm.planning.grasping.grasps import grasp_candidates
    from kejia_arm.planning.grasping.pick_plan import PRE_GRASPS

    grids = [world, *world.fine]
    unseen = [(g.grid.centres()[g.unseen], g.half_diagonal + CORRIDOR_MARGIN) for g in grids]
    unseen = [(c, r) for c, r in unseen if len(c)]
    if not unseen:
        return np.zeros((0, 3))
    cands, _ = grasp_candidates(scene, name, params=params, q_ref=q_ref, pre_grasps=PRE_GRASPS)
    cm = CollisionModel(dataclasses.replace(scene, obstacles=(), objects=()), params)
    cm.set_finger_position(finger)
    hit = [np.zeros(len(c), dtype=bool) for c, _ in unseen]
    for c in cands[:CORRIDOR_CANDIDATES]:
        for s in np.linspace(0.0, 1.0, CORRIDOR_SAMPLES):
            q = (1.0 - s) * np.asarray(c.q_pre) + s * np.asarray(c.q_grasp)
            for shape, X in shapes_at(cm, q):
                reach = bounding_radius(shape)
                for k, (P, r) in enumerate(unseen):
                    near = np.flatnonzero(~hit[k] & (np.linalg.norm(P - X[:3, 3], axis=1) <= reach + r))
                    if near.size:
                        hit[k][near[shape_distance(P[near], shape, X) <= r]] = True
    return np.concatenate([P[h] for (P, _), h in zip(unseen, hit, strict=True)])


def _look_where_unseen(
    scenario: Scenario, scene: Scene, name: str, est: Any, views: list[DepthView],
    current: tuple[PerceivedWorld, Obstacles, bool], renderer: Any,
    robot: tuple[tuple[Shape, NDArray[np.float64]], ...], q: NDArray[np.float64], finger: float,
) -> tuple[PerceivedWorld, Obstacles, bool, tuple[list[dict[str, Any]], float]]:
    """Further views where the pick's region is still unseen (:func:`~kejia_arm.control.view_planning.next_views`,
    the arm at ``q``, its shapes ``robot``), :data:`NBV_ROUNDS` rounds, the world rebuilt from every view after
    each; ``views`` is extended. Returns the world, its obstacles, whether it has a support box, and (each
    round's choice, the render time)."""
    from kejia_arm.control.view_planning import candidate_eyes, next_views, pick_region

    obj = scene.object(name)
    K = intrinsics(scenario.camera)
    spheres = (np.array([np.asarray(X)[:3, 3] for _, X in robot]), np.array([bounding_radius(s) for s, _ in robot]))
    looks = [np.asarray(obj.X_WO)[:3, 3], np.asarray(obj.X_WO_place)[:3, 3]]
    rounds: list[dict[str, Any]] = []
    t_render = 0.0
    world_seen = current
    for _ in range(NBV_ROUNDS):
        w = world_seen[0]
        region = pick_region(w, np.asarray(scene.X_WB)[:3, 3], looks[0], looks[1])
        floor_z = float(w.grid.lo[2]) + 0.1
        # the cameras also look at the middle of what is still unseen (a shelf's space under its top board lies
        # out of the field of view of a camera looking at the object from the front)
        left = w.grid.centres()[w.unseen & region]
        aims = [*looks, left.mean(axis=0)] if len(left) else looks
        chosen, info = next_views(w, region, aims, K, (scenario.camera.depth_min, scenario.camera.depth_max),
                                  spheres, floor_z)
        rounds.append(info)
        if not chosen:
            break
        t_render += _render_chosen(renderer, q, finger, chosen, K, robot, views, 2.0)
        world_seen = _world_of(scenario, scene, name, est, views)
    # then the approach corridor: the unseen voxels the grasp candidates' approaches reach into, looked at from
    # round their middle, from below and level as well (a shelf's space under its top board)
    params = scenario.pick_plan_settings().params
    for _ in range(CORRIDOR_ROUNDS):
        w = world_seen[0]
        pts = corridor_unseen(scene, name, w, q, finger, params)
        info = {"corridor_unseen": int(pts.shape[0])}
        if pts.shape[0] < CORRIDOR_MIN:
            rounds.append(info)
            break
        eyes = candidate_eyes([pts.mean(axis=0)], float(w.grid.lo[2]), CORRIDOR_ELEVATIONS_DEG, CORRIDOR_RANGES)
        chosen, more = next_views(w, np.zeros(w.grid.shape, dtype=bool), [], K,
                                  (scenario.camera.depth_min, scenario.camera.depth_max), spheres, floor_z,
                                  targets=pts, eyes=eyes)
        rounds.append({**info, **more})
        if not chosen:
            break
        t_render += _render_chosen(renderer, q, finger, chosen, K, robot, views, 3.0)
        world_seen = _world_of(scenario, scene, name, est, views)
    return world_seen[0], world_seen[1], world_seen[2], (rounds, t_render)


def _render_chosen(
    renderer: Any, q: NDArray[np.float64], finger: float, chosen: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    K: Any, robot: tuple[Any, ...], views: list[DepthView], t0_s: float,
) -> float:
    """The views ``chosen`` (eye, look-at point) rendered with the arm at ``q`` and appended to ``views`` (each at
    simulated time ``t0_s`` + one thirtieth of a second per view before it + its rank); returns the wall time."""
    from kejia_arm.control.camera import look_at

    t0 = time.perf_counter()
    renderer.set_arm(q, finger)
    for k, (eye, look) in enumerate(chosen):
        X = look_at(eye, look)
        depth = np.asarray(renderer.depth(X, t0_s + len(views) / 30.0 + k), dtype=float)
        views.append(DepthView(depth, K, X, robot))
    return time.perf_counter() - t0


def survey_walk(
    scenario: Scenario, scene: Scene, name: str, est: Any, views: list[DepthView],
    current: tuple[PerceivedWorld, Obstacles, bool], renderer: Any, poses: list[NDArray[np.float64]],
    q: NDArray[np.float64], finger: float,
) -> tuple[tuple[PerceivedWorld, Obstacles, bool], list[NDArray[np.float64]], dict[str, Any]]:
    """Where no survey pose is reached by one joint line free in the first world: up to :data:`SURVEY_STEPS` steps
    (:func:`survey_step`), each a joint line free in the world seen so far, the arm then looking again from every
    head camera position (``poses``) and the world rebuilt from every view (``views`` is extended; each view is
    filtered with the arm where it stood, and the space the arm stood in counts as accounted). A step is judged by
    the rays, from the head cameras and the next-best views' candidate positions, to the unseen voxels of the
    pick's region that the arm stands in. Returns the world (world, obstacles, support box), the poses walked
    through (``q`` first) and a summary."""
    from kejia_arm.control.view_planning import candidate_eyes, pick_region

    modelled = tuple(o for o in scene.obstacles if not o.name.startswith(UNMODELLED_PREFIX))
    obj = scene.object(name)
    looks = [np.asarray(obj.X_WO)[:3, 3], np.asarray(obj.X_WO_place)[:3, 3]]
    cm = CollisionModel(dataclasses.replace(scene, obstacles=(), objects=()))
    cm.set_finger_position(finger)
    walked, steps, t_render, t_build = [np.asarray(q, dtype=float)], [], 0.0, 0.0
    for k in range(SURVEY_STEPS):
        w, seen = current[0], current[1]
        region = pick_region(w, np.asarray(scene.X_WB)[:3, 3], looks[0], looks[1])
        cells = np.argwhere(w.unseen & region)
        pts = np.concatenate([np.asarray(w.grid.lo) + w.grid.voxel * (cells + 0.5),
                              *[f.unseen_centres() for f in w.fine]])
        if pts.shape[0] == 0:
            break
        pts = pts[:: max(1, -(-pts.shape[0] // SURVEY_POINTS))]
        eyes = np.array([X[:3, 3] for X in poses] + [e for e, _ in candidate_eyes(looks, float(w.grid.lo[2]) + 0.1)])
        # the support box grown in its plane: the next look may see more of the support and widen its box
        seen = grown_support(seen)
        in_world = dataclasses.replace(scene, obstacles=seen if scenario.world == "perceived" else modelled + seen)
        q_next, info = survey_step(scenario, in_world, walked[-1], walked[0], finger, pts, eyes)
        steps.append(info)
        if q_next is None:
            break
        t0 = time.perf_counter()
        r_next = tuple(shapes_at(cm, q_next))
        views += rendered_views(renderer, scenario, poses, q_next, finger, r_next, 1.0 + 0.15 * (k + 1))
        t1 = time.perf_counter()
        current = _world_of(scenario, scene, name, est, views)
        t_render, t_build = t_render + t1 - t0, t_build + time.perf_counter() - t1
        walked.append(q_next)
    info_all = {"steps": steps, "q_walked": [np.round(x, 6).tolist() for x in walked[1:]],
                "render_time": t_render, "build_time": t_build}
    return current, walked, info_all


@dataclass
class PerceivedPlanScene:
    """What :func:`perceived_plan_scene` made: the scene to plan in, the world, its summary, and the survey
    (the joint line from the start to the pose the arm looked again from; None without one)."""

    scene: Scene
    world: PerceivedWorld
    summary: dict[str, Any]
    survey_path: NDArray[np.float64] | None = None
    views: list[DepthView] = dataclasses.field(default_factory=list)
    #: for a look after the place: the renderer of the simulated scene, the head camera's poses, the sighting's
    #: estimate (its support plane), the scene the perceived obstacles were added to
    renderer: Any = None
    poses: list[NDArray[np.float64]] = dataclasses.field(default_factory=list)
    estimate: Any = None
    base_scene: Scene | None = None


#: half-extent (m, horizontal) of the finer grids round the object and its place target; their height (m) above
#: the coarse grid's floor
FINE_HALF, FINE_HEIGHT = 0.11, 0.22


def fine_boxes(
    grid: GridSpec, centres: list[NDArray[np.float64]]
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The boxes (lo, hi in W, m; whole voxels of ``grid``) of the finer grids: :data:`FINE_HALF` round each of
    ``centres`` horizontally, from the grid's floor up :data:`FINE_HEIGHT`; boxes that overlap are merged into
    their bounding box."""
    boxes = []
    for c in centres:
        lo = np.array([c[0] - FINE_HALF, c[1] - FINE_HALF, grid.lo[2]])
        hi = np.array([c[0] + FINE_HALF, c[1] + FINE_HALF, grid.lo[2] + FINE_HEIGHT])
        boxes.append((lo, hi))
    merged = True
    while merged:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                (a0, a1), (b0, b1) = boxes[i], boxes[j]
                if np.all(a0 <= b1) and np.all(b0 <= a1):
                    boxes[i] = (np.minimum(a0, b0), np.maximum(a1, b1))
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    out = []
    for lo, hi in boxes:
        a = grid.aligned(lo, hi)
        if a is not None:
            out.append(a)
    return out


#: every how many pixels the views are read for the boards (:func:`board_boxes`)
BOARD_STRIDE = 8
#: how near (m) the support plane, or the target's and the other objects' shapes, a point is left out of the boards'
BOARD_CLEAR = 0.02
#: colour of the board boxes in pictures
BOARD_COLOR = (0.5, 0.4, 0.3, 0.8)


def board_boxes(
    views: list[DepthView], grid: GridSpec, estimate: Any, replace: list[tuple[Shape, NDArray[np.float64], float]],
    robot_margin: float, replace_margin: float,
) -> list[Board]:
    """The large flat surfaces the views show inside ``grid`` (5 cm wider each side), besides the support:
    :func:`~kejia_arm.planning.world.planes.find_boards` on every view's points (every :data:`BOARD_STRIDE`-th
    pixel, one a :data:`~kejia_arm.planning.world.planes.THIN_CELL` cube) less those within :data:`BOARD_CLEAR` of
    the estimate's support plane or of a ``replace`` shape (the target, the other objects, the support box) and
    those within ``robot_margin`` of the arm's shapes of their view. Each box reaches
    :data:`~kejia_arm.planning.world.planes.BOARD_THICKNESS` behind its face, or ``replace_margin`` if more (the
    readings that near a board are removed with it)."""
    lo, hi = np.asarray(grid.lo) - 0.05, np.asarray(grid.hi) + 0.05
    pts, view_of = [], []
    for k, v in enumerate(views):
        p = v.points(BOARD_STRIDE)
        p = p[np.all((p >= lo) & (p <= hi), axis=1)]
        pts.append(p)
        view_of.append(np.full(len(p), k))
    if not pts:
        return []
    p, vk = np.concatenate(pts), np.concatenate(view_of)
    keep = thin_points(p, THIN_CELL)
    p, vk = p[keep], vk[keep]
    plane = getattr(estimate, "plane", None)
    if plane is not None and len(p):
        n = np.asarray(plane[:3], dtype=float)
        far = np.abs(p @ n + float(plane[3])) / float(np.linalg.norm(n)) > BOARD_CLEAR
        p, vk = p[far], vk[far]
    if len(p):
        far = ~_near_any(p, [(shape, X) for shape, X, _m in replace], BOARD_CLEAR)
        p, vk = p[far], vk[far]
    for k, v in enumerate(views):
        mine = np.flatnonzero(vk == k)
        if len(mine):
            vk[mine[_near_any(p[mine], v.robot, robot_margin)]] = -1
    p, vk = p[vk >= 0], vk[vk >= 0]
    eyes = np.array([v.X_WC[:3, 3] for v in views])
    # at least the margin within which a board's readings are removed: what lies that near behind its face is in it
    return find_boards(p, eyes[vk], thickness=max(BOARD_THICKNESS, replace_margin))


def _occlude(world: PerceivedWorld, boards: list[Board]) -> None:
    """Mark ``world``'s voxels whose centres lie in a board's box occupied, after its box obstacles were made: what
    reads the voxels (the next views' rays, which a board's voxels stopped before its readings were removed; the
    clearance queries) sees the board there again."""
    if not boards:
        return
    inside = _near_any(world.grid.centres().reshape(-1, 3), [(b.box, b.X) for b in boards], 0.0)
    world.occupied |= inside.reshape(world.grid.shape)
    world.seen_free &= ~world.occupied
    for key in ("_field", "_lookup_cache"):
        world.__dict__.pop(key, None)


def _world_of(
    scenario: Scenario, scene: Scene, name: str, est: Any, views: list[DepthView],
    was_at: tuple[NDArray[np.float64], ...] = (), drop_outliers: bool = True,
) -> tuple[PerceivedWorld, Obstacles, bool]:
    """The perceived world of ``views`` (with ``drop_outliers``, every view's isolated readings that another view
    saw through removed: :func:`~kejia_arm.control.depth_outliers.drop_seen_through`; only for views of one
    unchanged scene) with the target (its estimated pose in ``scene``, and each of the poses
    ``was_at`` it stood at in earlier views), the scene's other objects and the support replaced, the finer grids'
    unseen voxels carved again in sub-cells (:func:`~kejia_arm.planning.world.perceived.refine_unseen`); its
    obstacles (the support box first, then the boards of :func:`board_boxes` with ``perceived.fit_planes``, each
    replaced as the support is)."""
    s = scenario.perceived
    if drop_outliers:
        from kejia_arm.control.depth_outliers import drop_seen_through

        views = drop_seen_through(views, s.depth_tol)[0]
    obj = scene.object(name)
    # the target's own margin: its reading's noise, no more - an obstacle beside it keeps its points
    replace: list[tuple[Shape, NDArray[np.float64], float]] = [
        (obj.shape, X, s.target_margin) for X in (obj.X_WO, *was_at)
    ]
    # the scene's other objects: the planner is given each at its pose, so their readings add only a box that
    # stands out of the known shape by the readings' spread (the same margin as the target's)
    replace += [(o.shape, o.X_WO, s.target_margin) for o in scene.objects if o.name != name]
    support = support_box(est, views, 0.01, robot_margin=s.robot_margin)
    if support is not None:
        replace.append((support[0], support[1], s.replace_margin))
    grid = grid_for(scenario, scene, support, obj.X_WO, views)
    boards = board_boxes(views, grid, est, replace, s.robot_margin, s.replace_margin) if s.fit_planes else []
    h = grid.voxel * np.sqrt(3.0) / 2.0  # the coarse voxel's half-diagonal (the fine grids' is smaller)
    replace += [(*accounted_shape(b, s.replace_margin, h), s.replace_margin) for b in boards]
    kw: dict[str, Any] = dict(robot_margin=s.robot_margin, replace=replace, replace_margin=s.replace_margin,
                              depth_tol=s.depth_tol, unseen_occupied=s.unseen_occupied)
    world = build_perceived_world(views, grid, **kw)
    fine: list[PerceivedWorld] = []
    if s.fine_voxel > 0:
        for lo, hi in fine_boxes(world.grid, [obj.X_WO[:3, 3], obj.X_WO_place[:3, 3], *[X[:3, 3] for X in was_at]]):
            world.hand_over(lo, hi)
            # only the points inside a finer grid make its voxels (the coarse world keeps the rest)
            f = build_perceived_world(views, GridSpec(tuple(lo), tuple(hi), s.fine_voxel), outside_points=False, **kw)
            if s.unseen_occupied and s.unseen_split > 1:
                refine_unseen(f, views, s.fine_depth_tol, s.unseen_split)
            fine.append(f)
    world.fine = fine
    # the grids' boxes stay arrays (box blocks) until something asks for them one by one
    seen = Obstacles(world.obstacles(), *[f.obstacles(f"perceived_fine{k}") for k, f in enumerate(fine)])
    for g in (world, *fine):
        _occlude(g, boards)
    seen = Obstacles(*[Obstacle(f"perceived_board{k}", b.box, b.X, BOARD_COLOR) for k, b in enumerate(boards)], seen)
    if support is not None:
        seen = Obstacles(Obstacle("perceived_support", support[0], support[1], (0.5, 0.4, 0.3, 1.0)), seen)
    return world, seen, support is not None


def perceived_plan_scene(
    scenario: Scenario,
    scene: Scene,
    name: str,
    sighting: Any,
    q: NDArray[np.float64],
    finger_position: float,
    truth_scene: Scene,
) -> PerceivedPlanScene:
    """The scene to plan the pick of ``name`` in (see the module docstring): ``scene`` (the modelled one,
    the target at its estimated pose) with its static obstacles replaced (``world: perceived``) or joined
    (``both``) by the perceived world's boxes and the support box; ``truth_scene`` is what the simulated camera
    renders for the further views.

    The views: the sighting's, and one from each ``camera.look_again_from`` (one renderer, the arm at ``q``).
    With ``perceived.unseen_occupied`` and a head camera the arm then looks again from a survey pose
    (:func:`survey_pose`: reached by a joint line free in the first world, hiding the fewest unseen voxels),
    from every camera position, and the world is built from all the views (each filtered with the arm where
    it stood); the pick is then planned from the survey pose."""
    t0 = time.perf_counter()
    K = intrinsics(scenario.camera)
    modelled = tuple(o for o in scene.obstacles if not o.name.startswith(UNMODELLED_PREFIX))

    def planning_scene(seen: Obstacles) -> Scene:
        return dataclasses.replace(scene, obstacles=seen if scenario.world == "perceived" else modelled + seen)

    cm = CollisionModel(dataclasses.replace(scene, obstacles=(), objects=()))
    cm.set_finger_position(finger_position)
    r0 = tuple(shapes_at(cm, q))
    views = [DepthView(np.asarray(sighting.images["depth"], dtype=float), K, np.asarray(sighting.images["X_WC"]), r0)]
    renderer, poses = None, []
    if scenario.camera.mount == "head":
        renderer = view_renderer(scenario, truth_scene)
        poses = camera_poses(scenario, scene)
        # every camera position but the sighting's (``view``: the one its estimate came from)
        others = [X for k, X in enumerate(poses) if k != getattr(sighting, "view", 0)]
        views += rendered_views(renderer, scenario, others, q, finger_position, r0, 1.0 / 30.0)
    t_render = time.perf_counter() - t0
    t1 = time.perf_counter()
    world, seen, has_support = _world_of(scenario, scene, name, sighting.estimate, views)
    t_build = time.perf_counter() - t1
    survey: dict[str, Any] = {}
    path = None
    if renderer is not None and scenario.perceived.unseen_occupied and world.unseen.any():
        from kejia_arm.control.view_planning import pick_region

        eyes = np.array([X[:3, 3] for X in poses])
        obj = scene.object(name)
        region = pick_region(world, np.asarray(scene.X_WB)[:3, 3], obj.X_WO[:3, 3], obj.X_WO_place[:3, 3])
        cells = np.argwhere(world.unseen & region)
        unseen = np.concatenate([np.asarray(world.grid.lo) + world.grid.voxel * (cells + 0.5),
                                 *[f.unseen_centres() for f in world.fine]])
        # checked with the support box grown (:func:`grown_support`), as the walk's steps are
        q_s, survey = survey_pose(scenario, planning_scene(grown_support(seen)), world, q, finger_position, eyes,
                                  unseen)
        if q_s is None and scenario.perceived.survey_walk:
            (world, seen, has_support), walked, survey["walk"] = survey_walk(
                scenario, scene, name, sighting.estimate, views, (world, seen, has_support), renderer, poses, q,
                finger_position)
            t_render += survey["walk"]["render_time"]
            t_build += survey["walk"]["build_time"]
            if len(walked) > 1:
                path = np.array(walked)
        elif q_s is not None:
            t2 = time.perf_counter()
            r_s = tuple(shapes_at(cm, q_s))
            views += rendered_views(renderer, scenario, poses, q_s, finger_position, r_s, 1.0)
            t3 = time.perf_counter()
            world, seen, has_support = _world_of(scenario, scene, name, sighting.estimate, views)
            t_render += t3 - t2
            t_build += time.perf_counter() - t3
            path = np.array([q, q_s])
    q_now = path[-1] if path is not None else q
    r_now = views[-1].robot if path is not None else r0
    nbv: list[dict[str, Any]] = []
    if renderer is not None and scenario.perceived.unseen_occupied:
        t2 = time.perf_counter()
        world, seen, has_support, more = _look_where_unseen(
            scenario, scene, name, sighting.estimate, views, (world, seen, has_support), renderer, r_now, q_now,
            finger_position)
        nbv, t_more = more
        t_render += t_more
        t_build += time.perf_counter() - t2 - t_more
    summary = {
        **world.summary(),
        "next_views": nbv,
        "world": scenario.world,
        "boxes": len(seen) - int(has_support),
        "support_box": has_support,
        "views": len(views),
        "survey": survey,
        "renders": 0 if renderer is None else renderer.renders,
        "render_time": t_render,
        "build_time": t_build,
        "world_time": time.perf_counter() - t0,
    }
    return PerceivedPlanScene(planning_scene(seen), world, summary, path, views, renderer, poses, sighting.estimate,
                              scene)


#: most refused grasp candidates whose colliding pairs are looked up for :func:`refused_unseen`
REFUSED_CANDIDATES = 60


def _lift_hits(cm: CollisionModel, scene: Scene, c: Any, name: str, lift_height: float) -> set[str]:
    """What the lift of grasp candidate ``c`` runs into, as the pick checks it: the straight lift of
    ``lift_height`` (m) from the grasp with ``name`` held (fingers closed), its last step checked densely (the
    first steps leave the support the object stands on); the names of the colliding obstacles, or none where
    the lift has no IK line (an unseen cell is not what refuses it then). The model is left without the object."""
    from kejia_arm.planning.grasping.straight_moves import dense_path, raised_line

    line = raised_line(cm.params, scene.X_BW, np.asarray(c.X_WT), lift_height, c.q_grasp, start_fixed=True)
    hit: set[str] = set()
    if line is None:
        return hit
    cm.allow_touch(None)
    cm.set_finger_position(c.finger_closed)
    cm.attach(name, np.asarray(c.X_TO))
    for qq in dense_path(line[-2:]):
        if cm.in_collision(qq):
            hit |= {other for _, other in cm.check(qq).pairs}
    cm.detach()
    cm.set_finger_position(c.finger_open)
    return hit


def _set_down_hits(cm: CollisionModel, scene: Scene, c: Any, name: str, lift_height: float) -> set[str]:
    """What the set-downs of grasp candidate ``c`` run into, as the pick checks them
    (:func:`~kejia_arm.planning.grasping.placement.set_downs`): for each place pose with a straight line down
    from ``lift_height`` (m) over it (IK from the lift's end), the obstacles its path meets with ``name`` held,
    and those the arm (not the object) touches at its end. Empty where some set-down is free or none has an IK
    line; else the union over the set-downs. The model is left without the object."""
    from kejia_arm.planning.grasping.placement import PLACE_CLEARANCE, place_poses
    from kejia_arm.planning.grasping.straight_moves import dense_path, raised_line

    lift = raised_line(cm.params, scene.X_BW, np.asarray(c.X_WT), lift_height, c.q_grasp, start_fixed=True)
    if lift is None:
        return set()
    X_TO = np.asarray(c.X_TO)
    cm.allow_touch(None)
    cm.set_finger_position(c.finger_closed)
    cm.attach(name, X_TO)
    hit: set[str] = set()
    try:
        for X_WO_p in place_poses(scene.object(name)):
            X_WT_place = X_WO_p @ np.linalg.inv(X_TO)
            X_WT_place[2, 3] += PLACE_CLEARANCE
            down = raised_line(cm.params, scene.X_BW, X_WT_place, lift_height, lift[-1], start_fixed=False)
            if down is None:
                continue
            these: set[str] = set()
            for qq in dense_path(down)[:-1]:
                if cm.in_collision(qq):
                    these |= {other for _, other in cm.check(qq).pairs}
            these |= {other for link, other in cm.check(down[-1]).pairs if name not in (link, other)}
            if not these:
                return set()  # a free set-down: not what refuses this grasp
            hit |= these
    finally:
        cm.detach()
        cm.set_finger_position(c.finger_open)
    return hit


def refused_unseen(
    scene: Scene, name: str, world: PerceivedWorld, q: NDArray[np.float64], params: Any = None,
    lift_height: float = LIFT_HEIGHT,
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """The unseen voxel centres (n, 3; of the coarse and the finer grids) that the pick's refused grasps run into:
    the grasp candidates of ``name`` from ``q`` in ``scene`` (the perceived plan scene) whose pre-grasp, grasp or
    straight approach collides, or else whose lift of ``lift_height`` (m) with the object held does
    (:func:`_lift_hits`), or else whose every set-down does (:func:`_set_down_hits`), each configuration's
    colliding pairs (FCL), and the unseen boxes among them. The
    candidates blocked by unseen boxes alone decide (they would be free were those cells seen free), those refused
    before their set-downs first; where there are none, every candidate's unseen boxes (those refused before their
    set-downs first). Returns the points and a summary."""
    from kejia_arm.planning.grasping.grasps import PRE_GRASPS, grasp_candidates
    from kejia_arm.planning.grasping.straight_moves import dense_path, straight_line

    cands, _ = grasp_candidates(scene, name, params=params, q_ref=q, pre_grasps=PRE_GRASPS)
    cm = CollisionModel(scene, params) if params is not None else CollisionModel(scene)
    boxes = {o.name: o for o in scene.obstacles}
    # by where the candidate is refused: up to its lift (0) or at its set-downs (1)
    only_unseen: tuple[set[str], set[str]] = (set(), set())
    any_unseen: tuple[set[str], set[str]] = (set(), set())
    n_refused = n_only = 0
    for c in cands[:REFUSED_CANDIDATES]:
        cm.set_finger_position(c.finger_open)
        rows: list[tuple[NDArray[np.float64], str | None]] = [(c.q_pre, None), (c.q_grasp, name)]
        line = straight_line(cm.params, scene.X_BW, np.asarray(c.X_WT_pre), np.asarray(c.X_WT), c.q_pre)
        if line is not None:
            rows += [(p, name) for p in dense_path(line)[1:-1]]
        hit: set[str] = set()
        for qq, touch in rows:
            cm.allow_touch(touch)
            if cm.in_collision(qq):
                hit |= {other for _, other in cm.check(qq).pairs}
            cm.allow_touch(None)
            if hit and touch is None:
                break  # a pre-grasp that collides: the candidate is refused there
        if not hit:
            hit = _lift_hits(cm, scene, c, name, lift_height)
        stage = 0
        if not hit:  # free up to the lift: its set-downs (table_pick seed 8: unseen cells over the target)
            hit, stage = _set_down_hits(cm, scene, c, name, lift_height), 1
        if not hit:
            continue
        n_refused += 1
        unseen = {h for h in hit if "_unseen" in h and h in boxes}
        any_unseen[stage].update(unseen)
        if unseen and unseen == hit:
            only_unseen[stage].update(unseen)
            n_only += 1
    # the cells refusing grasps before their set-downs come first: a look at the set-downs' cells alone left
    # table_pick seed 22 without the view of the lifts' cells that let a grasp plan
    use = only_unseen[0] or only_unseen[1] or any_unseen[0] or any_unseen[1]
    pts = np.concatenate([world.unseen_centres()])
    inside = np.zeros(pts.shape[0], dtype=bool)
    for b in use:
        o = boxes[b]
        half = np.asarray(o.shape.size, dtype=float) / 2 + 1e-9  # type: ignore[union-attr]
        inside |= np.all(np.abs(pts - np.asarray(o.X_WG)[:3, 3]) <= half, axis=1)
    info = {"candidates": len(cands), "refused": n_refused, "blocked_by_unseen_only": n_only,
            "unseen_boxes": len(use), "unseen_voxels": int(inside.sum())}
    return pts[inside], info


#: rounds of :func:`look_where_refused` a pick takes at most (each: look, rebuild, plan again)
REFUSAL_LOOKS = 2
#: the unseen cells a view of :func:`look_where_refused` must see at the least: one - the cells it aims at are
#: those that refuse the grasps (a single cell over the object refused every lift of table_pick seed 18), where a
#: survey's views must see enough of a region to be worth their time
REFUSAL_MIN_GAIN = 1


def look_where_refused(
    scenario: Scenario, seen: PerceivedPlanScene, name: str, q: NDArray[np.float64], finger: float,
    params: Any = None,
) -> dict[str, Any] | None:
    """Where the pick found no plan: further views (:func:`~kejia_arm.control.view_planning.next_views`, the arm at
    ``q``) chosen to see the unseen voxels the refused grasps run into (:func:`refused_unseen`), the world rebuilt
    from every view and ``seen`` updated (its scene, world, views, summary). Returns what was done, or None where
    there is nothing to look at (no head camera, no unseen voxel in the refused grasps' way, no view that sees one);
    the unseen space that stays unseen still blocks."""
    from kejia_arm.control.view_planning import next_views
    from kejia_arm.planning.world.scene import bounding_radius

    if seen.renderer is None or seen.base_scene is None or not scenario.perceived.unseen_occupied:
        return None
    t0 = time.perf_counter()
    pts, info = refused_unseen(seen.scene, name, seen.world, q, params, scenario.pick_plan_settings().lift_height)
    if pts.shape[0] == 0:
        return None
    K = intrinsics(scenario.camera)
    cm = CollisionModel(dataclasses.replace(seen.base_scene, obstacles=(), objects=()))
    cm.set_finger_position(finger)
    robot = tuple(shapes_at(cm, q))
    spheres = (np.array([np.asarray(X)[:3, 3] for _, X in robot]), np.array([bounding_radius(s) for s, _ in robot]))
    obj = seen.base_scene.object(name)
    aims = [pts.mean(axis=0), np.asarray(obj.X_WO)[:3, 3]]
    chosen, nbv = next_views(seen.world, np.zeros(seen.world.grid.shape, dtype=bool), aims, K,
                             (scenario.camera.depth_min, scenario.camera.depth_max), spheres,
                             float(seen.world.grid.lo[2]) + 0.1, targets=pts, min_gain=REFUSAL_MIN_GAIN)
    info["next_views"] = nbv
    if not chosen:
        return info
    _render_chosen(seen.renderer, q, finger, chosen, K, robot, seen.views, 3.0)
    world, boxes, has_support = _world_of(scenario, seen.base_scene, name, seen.estimate, seen.views)
    modelled = tuple(o for o in seen.base_scene.obstacles if not o.name.startswith(UNMODELLED_PREFIX))
    seen.scene = dataclasses.replace(seen.scene, obstacles=boxes if scenario.world == "perceived" else modelled + boxes)
    seen.world = world
    info["views_added"] = len(chosen)
    info["time"] = time.perf_counter() - t0
    seen.summary = {**seen.summary, **world.summary(), "boxes": len(boxes) - int(has_support),
                    "views": len(seen.views)}
    seen.summary.setdefault("refusal_looks", []).append(info)
    return info


def station_positions(session: Any) -> NDArray[np.float64]:
    """The simulated station's plant positions (arm, fingers, free objects) at the session's time."""
    plant = session.arm.station.GetSubsystemByName("plant")
    return np.asarray(plant.GetPositions(plant.GetMyContextFromRoot(session.ctx)), dtype=float)


def look_after_place(
    scenario: Scenario, seen: PerceivedPlanScene, name: str, session: Any, q: NDArray[np.float64], finger: float,
) -> tuple[Scene | None, NDArray[np.float64] | None, dict[str, Any]]:
    """Look again with the object set down and the fingers open, the arm at ``q`` (measured): the station's
    camera estimates where the object now stands (:func:`~kejia_arm.control.perceive.perceive`) and every head
    camera position renders the simulation's state; the world is rebuilt from every view so far (the object
    replaced at its new estimate and where it stood before). Returns the scene to plan the retreat and return in
    (None without an estimate), the placed object's estimated pose, and a summary."""
    from kejia_arm.control.perceive import perceive

    t0 = time.perf_counter()
    base = seen.base_scene
    obj = base.object(name) if base is not None else None
    if seen.renderer is None or base is None or obj is None:
        return None, None, {"looked": False, "why": "no head camera"}
    from kejia_arm.planning.perception.object_pose import estimate_object_pose
    from kejia_arm.planning.perception.point_cloud import depth_to_cloud

    est, _cloud, first = perceive(session.arm.diagram, session.ctx, scenario, obj)
    cm = CollisionModel(dataclasses.replace(base, obstacles=(), objects=()))
    cm.set_finger_position(finger)
    robot = tuple(shapes_at(cm, q))
    K = intrinsics(scenario.camera)
    t_sim = float(session.now)
    views = [*seen.views, DepthView(np.asarray(first["depth"], dtype=float), K, np.asarray(first["X_WC"]), robot)]
    seen.renderer.set_positions(station_positions(session))
    # every head camera position, and every further view the first look took, from the simulation's state now
    eyes: list[NDArray[np.float64]] = []
    for v in seen.views:
        if not any(np.allclose(v.X_WC, e) for e in [np.asarray(first["X_WC"]), *eyes]):
            eyes.append(v.X_WC)
    tried = [est]
    for k, X in enumerate(eyes):
        depth = np.asarray(seen.renderer.depth(X, t_sim + (k + 1) / 30.0), dtype=float)
        views.append(DepthView(depth, K, X, robot))
        if est.X_WO is None:
            rgb = seen.renderer.color(X)
            est = estimate_object_pose(depth_to_cloud(depth, K, X, rgb), obj.shape, obj.color, X[:3, 3],
                                       seed=scenario.seed)
            tried.append(est)
    t1 = time.perf_counter()
    if est.X_WO is None:
        return None, None, {"looked": True, "views_tried": len(tried), "why": f"placed object not seen: {est.message}"}
    X_placed = np.asarray(est.X_WO, dtype=float)
    scene = base.with_object_pose(name, X_placed)
    world, boxes, _ = _world_of(scenario, scene, name, seen.estimate, views, was_at=(np.asarray(obj.X_WO),),
                            drop_outliers=False)  # the object moved between the views
    modelled = tuple(o for o in scene.obstacles if not o.name.startswith(UNMODELLED_PREFIX))
    plan_scene = dataclasses.replace(scene, obstacles=boxes if scenario.world == "perceived" else modelled + boxes)
    seen.views = views
    info = {"looked": True, "views": len(views), "estimated_from_view": len(tried) - 1,
            "X_WO_placed_estimated": np.round(X_placed, 6).tolist(),
            "unseen": int(world.unseen.sum()), "boxes": len(boxes), "render_time": t1 - t0,
            "build_time": time.perf_counter() - t1}
    return plan_scene, X_placed, info

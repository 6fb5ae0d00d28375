"""Where a pick puts things: a seeded start placement in reach, the place poses and the set-down at the target.

* :func:`draw_placement` draws the object's start pose in one of the scene's placement regions
  (:func:`~kejia_arm.planning.world.scene.sample_placement`), redrawn while its footprint circle
  (:func:`footprint_radius`, plus a clearance) overlaps another object's or the place target's, or
  while no grasp of :func:`~kejia_arm.planning.grasping.grasps.grasp_candidates` has both its grasp
  and its pre-grasp configuration in limits and free of collision (:func:`some_grasp_free`): such a
  draw could only end as ``no_grasp``, a property of the draw and not of the pick.
* :func:`place_poses` are the object's poses at its target: the target's own, then turned about z_W
  (success is judged on the centre's position, so a turned object on the target is placed).
* :func:`set_down` finds the straight move that lowers the carried object onto one of them, its
  tool pose :data:`PLACE_CLEARANCE` above the support so that the object is set down, not pushed in.
* :func:`inflated` grows a placed object by a margin, for the checks of the moves that leave it;
  :func:`others_grown` grows every object but the one picked, for the task's plans.

Frames: W world, B the arm's mount, T tool, O object. Lengths m, angles rad unless named ``_deg``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.grasping.grasps import GraspCandidate, grasp_candidates
from kejia_arm.planning.grasping.straight_moves import path_free, raised_line
from kejia_arm.planning.world.scene import (
    Box,
    Cylinder,
    GraspableObject,
    Scene,
    Shape,
    bounding_radius,
    grown_shape,
    invert,
    sample_placement,
)
from kejia_arm.system.kinematics.dh import DHParameters

#: m the tool's place pose stands above the target, so that the object is set down and not pushed into its support
PLACE_CLEARANCE = 0.003
#: heights (m) above the target from which the object is set down; 1.0 stands for the lift height
SET_DOWN_HEIGHTS = (1.0, 0.04, 0.025)
#: yaws (deg, about z_W) of the set-down tried after the target's own: every 15 deg of the circle. A
#: narrower range leaves shelf and clutter placements that the arm reaches only from the other side
#: without any collision-free set-down.
PLACE_YAWS_DEG = (15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90, -90, 105, -105, 120, -120, 135, -135, 150,
                  -150, 165, -165, 180)
#: m a placed object is grown by for the checks of the return to the start: about the pose estimate's
#: error, so that the return keeps clear of an object that stands off its planned pose by as much
PLACED_MARGIN = 0.006
#: random start placements drawn before :func:`draw_placement` gives up
PLACEMENT_DRAWS = 200


def footprint_radius(shape: Shape) -> float:
    """Radius (m) of the circle about the object's centre that holds its footprint when it stands upright.

    Not the bounding sphere: that includes the height and would keep an object in a shallow region
    (a shelf's board) from every free spot."""
    if isinstance(shape, Box):
        return 0.5 * math.hypot(shape.size[0], shape.size[1])
    if isinstance(shape, Cylinder):
        return float(shape.radius)
    return bounding_radius(shape)


def some_grasp_free(scene: Scene, params: DHParameters, cands: Sequence[GraspCandidate]) -> bool:
    """Whether some candidate's grasp and pre-grasp configurations are free of collision
    (fingers open; at the grasp the fingers may touch the object)."""
    models: dict[float, CollisionModel] = {}
    for c in cands:
        cm = models.get(c.finger_open)
        if cm is None:
            cm = models[c.finger_open] = CollisionModel(scene, params, finger_position=c.finger_open)
        cm.allow_touch(None)
        if cm.in_collision(c.q_pre):
            continue
        cm.allow_touch(c.object_name)
        if not cm.in_collision(c.q_grasp):
            return True
    return False


def draw_placement(
    scene: Scene,
    name: str,
    rng: np.random.Generator,
    params: DHParameters,
    *,
    region: str | None = None,
    clearance: float = 0.0,
    draws: int = PLACEMENT_DRAWS,
) -> Scene | None:
    """``scene`` with object ``name`` moved to a random start pose in reach and clear of the other objects
    and of its own place target (see the module docstring); None if none of ``draws`` draws is."""
    obj = scene.object(name)
    r_obj = footprint_radius(obj.shape)
    others = [(o.X_WO[:2, 3], footprint_radius(o.shape)) for o in scene.objects if o.name != name]
    others.append((obj.X_WO_place[:2, 3], r_obj))
    for _ in range(draws):
        X = sample_placement(scene, name, rng, region)
        if not all(np.linalg.norm(X[:2, 3] - p) > r + r_obj + clearance for p, r in others):
            continue
        moved = scene.with_object_pose(name, X)
        cands = grasp_candidates(moved, name, params=params, q_ref=moved.q_start)[0]
        if cands and some_grasp_free(moved, params, cands):
            return moved
    return None


def place_poses(obj: GraspableObject, yaws_deg: Sequence[float] = PLACE_YAWS_DEG) -> list[NDArray[np.float64]]:
    """Poses that put the object's centre at its target: the target, then turned about z_W.

    A box whose cross-section is square looks the same turned by 90 deg, so after the target's yaw
    come (for such a box) +-90 and 180 deg, then ``yaws_deg``.
    """
    X = np.asarray(obj.X_WO_place, dtype=float)
    yaws = [0.0]
    if isinstance(obj.shape, Box) and abs(obj.shape.size[0] - obj.shape.size[1]) < 1e-9:
        yaws += [math.pi / 2, -math.pi / 2, math.pi]
    yaws += [math.radians(a) for a in yaws_deg]
    out = []
    for y in dict.fromkeys(round(y, 12) for y in yaws):
        R = np.eye(4)
        R[:2, :2] = [[math.cos(y), -math.sin(y)], [math.sin(y), math.cos(y)]]
        P = R @ X
        P[:3, 3] = X[:3, 3]
        out.append(P)
    return out


def arm_free_at_place(cm: CollisionModel, name: str, q: NDArray[np.float64]) -> bool:
    """At the place pose only the carried object ``name`` may touch something (the support it is set on).

    The set-down's last configuration is not checked as a whole, but the arm must be free there: an arm
    that ends the set-down in a wall (a shelf's side) has no retreat from it."""
    return all(name in pair for pair in cm.check(q).pairs)


def set_downs(
    params: DHParameters,
    X_BW: NDArray[np.float64],
    cm: CollisionModel,
    obj: GraspableObject,
    X_TO: NDArray[np.float64],
    q_lift_end: NDArray[np.float64],
    up: float,
    yaws_deg: Sequence[float] = PLACE_YAWS_DEG,
) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]:
    """The set-downs of ``obj`` held at ``X_TO`` (``cm`` has it attached while each is checked), one per place
    pose that has one: (joint path from above the place pose down to it, the object's place pose, the tool's place
    pose).

    The poses of :func:`place_poses` in turn, each from the heights :data:`SET_DOWN_HEIGHTS` (``up``, the
    lift height, for 1.0); the path must be free and at its last configuration only the carried object
    may touch something (:func:`arm_free_at_place`). A caller that changes ``cm`` between two set-downs
    attaches the object again before asking for the next."""
    name = obj.name
    for X_WO_p in place_poses(obj, yaws_deg):
        X_WT_place = X_WO_p @ invert(X_TO)
        X_WT_place[2, 3] += PLACE_CLEARANCE
        for h in SET_DOWN_HEIGHTS:
            down = raised_line(
                params,
                X_BW,
                X_WT_place,
                up if h == 1.0 else min(h, up),
                q_lift_end,
                start_fixed=False,
                valid=lambda p: path_free(cm, p[:-1]) and arm_free_at_place(cm, name, p[-1]),
            )
            if down is not None:
                yield down, X_WO_p, X_WT_place
                break


def set_down(
    params: DHParameters,
    X_BW: NDArray[np.float64],
    cm: CollisionModel,
    obj: GraspableObject,
    X_TO: NDArray[np.float64],
    q_lift_end: NDArray[np.float64],
    up: float,
    yaws_deg: Sequence[float] = PLACE_YAWS_DEG,
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """The first of :func:`set_downs`, or (None, None, None)."""
    return next(set_downs(params, X_BW, cm, obj, X_TO, q_lift_end, up, yaws_deg), (None, None, None))


def inflated(scene: Scene, name: str, margin: float) -> Scene:
    """The scene with object ``name`` grown by ``margin`` (m) on every side (a box's size, a cylinder's radius
    and length), where it stands."""
    obj = scene.object(name)
    grown = grown_shape(obj.shape, margin)
    return replace(scene, objects=tuple(replace(o, shape=grown) if o is obj else o for o in scene.objects))


def others_grown(scene: Scene, name: str, margin: float, X_place: NDArray[np.float64]) -> Scene:
    """``scene`` with object ``name`` to be placed at ``X_place`` and every other object grown by ``margin`` (m, as
    :func:`inflated` grows one): the other objects with a margin for every collision check of a pick's plan."""
    grown = {o.name: inflated(scene, o.name, margin).object(o.name) for o in scene.objects if o.name != name}
    objs = tuple(grown.get(o.name, replace(o, X_WO_place=np.asarray(X_place))) for o in scene.objects)
    return replace(scene, objects=objs)

"""The grasp planner's fast paths against the loops they replaced, kept here as references.

The candidates (closed travels of all grasps in one array pass, per-branch costs made once, grasp poses
made once per object pose), the opening, the supports and overlaps (the scene's broad phase in front of
FCL) and the deepest allowed touch over a path must give what the one-at-a-time versions give, on seeded
random placements of every built-in scene's objects; and a plan must not change when obstacles are added
beyond the arm's reach.
"""

from __future__ import annotations

import dataclasses

import fcl
import numpy as np
import pytest

from kejia_arm.planning.collision.arm_geometry import FINGER_STROKE
from kejia_arm.planning.collision.collision_model import TOUCH_TOLERANCE, CollisionModel
from kejia_arm.planning.collision.fcl_geometry import fcl_geometry
from kejia_arm.planning.grasping.grasp_planning import cartesian_path
from kejia_arm.planning.grasping.grasps import (
    OPEN_CLEARANCE,
    PRE_GRASP_COST,
    closed_travel,
    closed_travels,
    grasp_candidates,
    grasp_poses,
    open_travel,
    pre_grasp_poses,
)
from kejia_arm.planning.grasping.object_contacts import OVERLAP_TOL, object_overlaps
from kejia_arm.planning.grasping.object_contacts import object_supports as _supports
from kejia_arm.planning.world.scene import (
    BUILTIN_SCENES,
    Box,
    Cylinder,
    Obstacle,
    Scene,
    invert,
    load_scene,
    pose,
    sample_placement,
)
from kejia_arm.system.kinematics.dh import nominal
from kejia_arm.system.kinematics.numeric_ik import ik_batch_any
from kejia_arm.system.model.frames import FINGER_LINKS

#: placements per scene (objects in turn)
PLACEMENTS = 8


def _placements(seed: int = 11) -> list[tuple[Scene, str]]:
    out = []
    for name in BUILTIN_SCENES:
        scene = load_scene(name)
        rng = np.random.default_rng(seed)
        for i in range(PLACEMENTS):
            obj = scene.objects[i % len(scene.objects)].name
            s = scene.with_object_pose(obj, sample_placement(scene, obj, rng)) if scene.regions else scene
            out.append((s, obj))
    return out


def _reference_candidates(scene: Scene, name: str, pre_grasps: tuple[str, ...]) -> list[tuple[object, ...]]:
    """The candidate loop as it was: one closed travel, opening, margin and cost per candidate."""
    params = nominal()
    obj = scene.object(name)
    q_ref = np.asarray(scene.q_start, dtype=float)
    poses = grasp_poses(obj)
    X_BW = invert(scene.X_WB)
    X_WT = np.stack([p[2] for p in poses])
    br = ik_batch_any(params, X_BW @ X_WT, q_ref)
    closed = [closed_travel(obj, X) for X in X_WT]
    fitting = [c for c in closed if c <= FINGER_STROKE]
    f_open = min(FINGER_STROKE, (max(fitting) if fitting else obj.width / 2.0) + OPEN_CLEARANCE)
    lim = params.limits
    rng_j = lim.upper - lim.lower
    rows, sols = np.nonzero(np.arange(br.solutions.shape[1])[None, :] < br.count[:, None])
    Qg = br.solutions[rows, sols]
    out = []
    for pre_name in pre_grasps:
        X_pre = pre_grasp_poses(X_WT[rows], pre_name, 0.04)
        pre = ik_batch_any(params, X_BW @ X_pre, Qg)
        for k, (i, b) in enumerate(zip(rows, sols, strict=True)):
            if pre.count[k] == 0 or closed[i] > FINGER_STROKE:
                continue
            qg = Qg[k]
            kind, tilt, _ = poses[i]
            margin = float(np.min(np.minimum(qg - lim.lower, lim.upper - qg) / rng_j))
            cost = float(np.linalg.norm(qg - q_ref)) + 2.0 * max(0.0, 0.1 - margin) / 0.1 + 0.3 * tilt
            cost += PRE_GRASP_COST[pre_name]
            out.append((cost, kind, int(b), pre_name, qg, pre.solutions[k, 0], X_WT[i], X_pre[k],
                        invert(X_WT[i]) @ obj.X_WO, f_open, closed[i]))
    out.sort(key=lambda c: c[0])
    return out


def test_candidates_equal_the_one_at_a_time_loop() -> None:
    n = 0
    for i, (scene, name) in enumerate(_placements()):
        pre_grasps = ("back", "above", "back_short") if i % 2 else ("back",)
        ref = _reference_candidates(scene, name, pre_grasps)
        got, _ = grasp_candidates(scene, name, pre_grasps=pre_grasps)
        assert len(got) == len(ref), (scene.name, name)
        for c, r in zip(got, ref, strict=True):
            assert (c.kind, c.branch, c.pre_grasp) == r[1:4]
            assert c.cost == r[0]  # the same operations: the same bits, hence the same order
            for a, b in zip((c.q_grasp, c.q_pre, c.X_WT, c.X_WT_pre, c.X_TO), r[4:9], strict=True):
                np.testing.assert_array_equal(a, b)
            assert (c.finger_open, c.finger_closed) == pytest.approx(r[9:11], abs=1e-15)
        n += len(got)
    assert n > 1000  # the comparison saw many candidates


def test_closed_travels_and_opening_equal_the_scalar_versions() -> None:
    for scene, name in _placements():
        obj = scene.object(name)
        poses = grasp_poses(obj)
        X = np.stack([p[2] for p in poses])
        np.testing.assert_allclose(closed_travels(obj, X), [closed_travel(obj, x) for x in X], rtol=0, atol=1e-15)
        fitting = [closed_travel(obj, x) for x in X if closed_travel(obj, x) <= FINGER_STROKE]
        want = min(FINGER_STROKE, (max(fitting) if fitting else obj.width / 2) + OPEN_CLEARANCE)
        assert open_travel(obj) == pytest.approx(want, abs=1e-15)
        assert open_travel(obj, poses) == open_travel(obj)
        # every call gets its own arrays: writing into one changes no later answer
        poses[0][2][:] = 0.0
        np.testing.assert_array_equal(grasp_poses(obj)[0][2], X[0])


def _fcl_supports_and_overlaps(scene: Scene, name: str) -> tuple[list[str], list[tuple[str, float]]]:
    """Every obstacle through FCL, as the planner did before its broad phase."""
    obj = scene.object(name)
    o = fcl.CollisionObject(fcl_geometry(obj.shape), fcl.Transform(obj.X_WO[:3, :3], obj.X_WO[:3, 3]))
    sup, over = [], []
    for ob in scene.obstacles:
        e = fcl.CollisionObject(fcl_geometry(ob.shape), fcl.Transform(ob.X_WG[:3, :3], ob.X_WG[:3, 3]))
        d = fcl.distance(o, e, fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())
        if d <= OVERLAP_TOL:
            sup.append(ob.name)
        if fcl.collide(o, e, fcl.CollisionRequest(), fcl.CollisionResult()) > 0 and d < -OVERLAP_TOL:
            over.append((ob.name, float(d)))
    return sup, over


def _clutter(scene: Scene, name: str, rng: np.random.Generator, k: int) -> Scene:
    """``k`` random boxes and cylinders around the object (some touching it, some inside it, most near it)."""
    p = scene.object(name).X_WO[:3, 3]
    extra = []
    for i in range(k):
        c = p + rng.normal(0.0, 0.08, 3)
        shape = Box(tuple(rng.uniform(0.01, 0.08, 3))) if i % 2 else Cylinder(*rng.uniform(0.005, 0.05, 2))
        extra.append(Obstacle(f"clutter_{i}", shape, pose(c, rng.uniform(-np.pi, np.pi, 3))))
    return dataclasses.replace(scene, obstacles=tuple(scene.obstacles) + tuple(extra))


def test_supports_and_overlaps_equal_fcl_over_every_obstacle() -> None:
    rng = np.random.default_rng(5)
    seen_support = seen_overlap = 0
    for scene, name in _placements():
        s = _clutter(scene, name, rng, 30)
        sup, over = _fcl_supports_and_overlaps(s, name)
        assert _supports(s, name) == sup
        assert object_overlaps(s, name) == over
        seen_support += len(sup)
        seen_overlap += len(over)
    assert seen_support > 20 and seen_overlap > 10  # the cases that matter were among them


def test_deepest_touch_equals_touch_penetrations_row_by_row() -> None:
    """Approach and lift paths of the cheapest candidates, with the fingers allowed on the object (and the
    object held, allowed on its support): the first row whose deepest touch exceeds a tolerance, and that
    touch, as touch_penetrations says row by row (tolerances from 0, where any contact counts, up)."""
    params = nominal()
    seen_deep = 0
    for scene, name in _placements()[::2]:
        model = CollisionModel(scene, params)
        cands, _ = grasp_candidates(scene, name)
        sup = _supports(scene, name)
        for c in cands[:6]:
            path = cartesian_path(params, scene.X_BW @ c.X_WT_pre, scene.X_BW @ c.X_WT, c.q_pre)
            if path is None:
                continue
            states = [
                (c.finger_open, None, {(f, name) for f in FINGER_LINKS}),
                (c.finger_closed, (name, c.X_TO), {(name, x) for x in sup}),
            ]
            for finger, held, touches in states:
                model.configure(finger, attached=held, touches=touches)
                for tol in (0.0, 1e-4, TOUCH_TOLERANCE):
                    want = None
                    for i, q in enumerate(path):
                        pens = model.touch_penetrations(q)
                        if pens and pens[0][2] > tol:
                            want = (i, pens[0])
                            break
                    got = model.deepest_touch(path, tol)
                    assert got == want, (scene.name, name, tol)
                    seen_deep += want is not None
                model.configure(c.finger_open)
    assert seen_deep > 5


def _far_obstacles(scene: Scene, k: int, radius: float) -> Scene:
    """``k`` boxes, cylinders and spheres on a ring ``radius`` m around the mount, beyond the arm's reach."""
    from kejia_arm.planning.world.scene import Sphere

    X_WB = scene.X_WB
    far = []
    for i, t in enumerate(np.linspace(0.0, 2 * np.pi, k, endpoint=False)):
        p = (X_WB @ np.array([radius * np.cos(t), radius * np.sin(t), 0.1 * (i % 5 - 2), 1.0]))[:3]
        shape = (Box((0.05, 0.1, 0.2)), Cylinder(0.05, 0.3), Sphere(0.08))[i % 3]
        far.append(Obstacle(f"far_{i}", shape, pose(p, (0.3 * i, 0.0, 0.1 * i))))
    return dataclasses.replace(scene, obstacles=tuple(scene.obstacles) + tuple(far))


_PLAN_ALL = """
import json, sys
from tests.planning.grasping.test_grasp_speed_paths import _far_obstacles, _placements
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.grasping.grasp_planning import plan_grasp
from kejia_arm.planning.world.scene import load_scene
k = int(sys.argv[1])
radius = CollisionModel(load_scene("table_pick")).far_radius + 0.35
out = []
for i, (scene, name) in enumerate(_placements()[::3]):
    s = _far_obstacles(scene, k, radius) if k else scene
    model = CollisionModel(s)
    r = plan_grasp(s, name, seed=40 + i, model=model)
    out.append({"left_out": len(model._far), "status": r.status.value, "message": r.message,
                "grasp": r.grasp.as_dict() if r.grasp else None, "path": r.path.tolist()})
print(json.dumps(out))
"""


def test_obstacles_beyond_reach_change_no_plan() -> None:
    """The same plans (status, message, grasp, every waypoint, bit for bit) with 300 obstacles added just beyond
    the broad phase's radius, every one of which the model left out. Each run in a fresh process, so that nothing
    one run planned (or cached) can reach the other."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    runs = [
        json.loads(subprocess.run([sys.executable, "-c", _PLAN_ALL, str(k)], cwd=root, capture_output=True,
                                  text=True, check=True, timeout=300).stdout)
        for k in (0, 300)
    ]
    plain, busy = runs
    assert [r["left_out"] for r in busy] == [300] * len(busy)
    for a, b in zip(plain, busy, strict=True):
        a.pop("left_out")
        b.pop("left_out")
        assert a == b
    assert sum(r["status"] == "success" for r in plain) >= 3

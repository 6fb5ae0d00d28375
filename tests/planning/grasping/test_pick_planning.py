"""The pick's planning where it failed before: placements of the 50-seed benchmark whose estimated pose had
no grasp with a reachable pre-grasp, no pre-grasp clear of a neighbour, or no set-down at the target.

Each case is the geometry of one failure (the object at the pose the camera estimated there, in mm and
tenths of a degree), checked on the deterministic parts of the planner (IK, FCL): no OMPL plan decides
these verdicts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.grasping.grasps import PRE_GRASPS, grasp_candidates, pre_grasp_poses
from kejia_arm.planning.grasping.placement import set_down, some_grasp_free
from kejia_arm.planning.grasping.straight_moves import raised_line, straight_line
from kejia_arm.planning.world.scene import Scene, invert, load_scene
from kejia_arm.system.kinematics.dh import nominal

#: place yaws (deg) within +-75 deg of the target's: too few for the shelf cases below
YAWS_BEFORE = (15, -15, 30, -30, 45, -45, 60, -60, 75, -75)
LIFT = 0.06  # m, task.lift_height of the default scenario


def _at(scene_name: str, xyz: tuple[float, float, float], yaw_deg: float) -> tuple[Scene, str]:
    scene = load_scene(scene_name)
    name = scene.default_object
    assert name
    X = np.eye(4)
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    X[:2, :2] = [[c, -s], [s, c]]
    X[:3, 3] = xyz
    return scene.with_object_pose(name, X), name


def test_pre_grasps_keep_orientation_and_never_push_the_palm(rng: np.random.Generator) -> None:
    """Every pre-grasp of random grasp poses (any clamp axis, any approach): same orientation, offset
    square to the closing axis y_T, no part along +z_T, at the stated distance."""
    from scipy.spatial.transform import Rotation

    X = np.tile(np.eye(4), (200, 1, 1))
    X[:, :3, :3] = Rotation.random(200, random_state=7).as_matrix()
    X[:, :3, 3] = rng.uniform(-0.5, 0.5, size=(200, 3))
    X[:100, 2, 1] = 0.0  # half of them with a horizontal closing axis, as the grasp family has
    for i in range(100):
        y = X[i, :3, 1] / np.linalg.norm(X[i, :3, 1])
        z = X[i, :3, 2] - (X[i, :3, 2] @ y) * y
        z /= np.linalg.norm(z)
        X[i, :3, :3] = np.column_stack([np.cross(y, z), y, z])
    for name in PRE_GRASPS:
        P = pre_grasp_poses(X, name, 0.04)
        d = P[:, :3, 3] - X[:, :3, 3]
        np.testing.assert_allclose(P[:, :3, :3], X[:, :3, :3])
        np.testing.assert_allclose(np.einsum("ij,ij->i", d, X[:, :3, 1]), 0.0, atol=1e-12)
        assert np.all(np.einsum("ij,ij->i", d, X[:, :3, 2]) <= 1e-12), name
        want = 0.02 if name == "back_short" else 0.04
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), want, atol=1e-12)
        if name == "above":  # straight up where the closing axis is horizontal and the approach not upward
            down = np.arange(200) < 100
            down &= X[:, 2, 2] <= 0.0
            assert down.sum() > 30
            np.testing.assert_allclose(d[down], np.tile([0.0, 0.0, 0.04], (int(down.sum()), 1)), atol=1e-12)


def test_near_the_arm_only_a_raised_pre_grasp_is_in_reach() -> None:
    """table_pick seed 34 as estimated (2.4 mm off the true pose): every pre-grasp backed off toward the
    arm was out of reach ('no grasp ... has an in-limit IK solution', 18 poses with IK, 0 candidates)."""
    scene, name = _at("table_pick", (0.1501, 0.0869, 0.36), -21.65)
    params = nominal()
    before, counts = grasp_candidates(scene, name, params=params)
    assert before == [] and counts["poses_with_ik"] > 0
    now, _ = grasp_candidates(scene, name, params=params, pre_grasps=PRE_GRASPS)
    assert now and all(c.pre_grasp != "back" for c in now)
    assert some_grasp_free(scene, params, now)


def test_beside_a_neighbour_another_pre_grasp_is_clear() -> None:
    """cluttered_table seed 41 as estimated: every pre-grasp backed off along the approach met blue_can."""
    scene, name = _at("cluttered_table", (0.2166, 0.0351, 0.36), -20.91)
    params = nominal()
    before, _ = grasp_candidates(scene, name, params=params)
    assert before and not some_grasp_free(scene, params, before)
    now, _ = grasp_candidates(scene, name, params=params, pre_grasps=PRE_GRASPS)
    assert some_grasp_free(scene, params, now)


def _set_downs(
    scene: Scene, name: str, yaws: tuple[float, ...] | None, pre_grasps: tuple[str, ...] = ("back",)
) -> list[float]:
    """For each candidate (with ``pre_grasps``) whose approach and lift plan_pick would accept, the yaw
    (deg) of the set-down found (nan if none)."""
    params = nominal()
    X_BW = invert(np.asarray(scene.X_WB))
    cands, _ = grasp_candidates(scene, name, params=params, pre_grasps=pre_grasps)
    cm = CollisionModel(scene, params)
    obj = scene.object(name)
    out = []
    for c in cands:
        cm.detach()
        cm.allow_touch(None)
        cm.set_finger_position(c.finger_open)
        if cm.in_collision(c.q_pre):
            continue
        approach = straight_line(params, X_BW, c.X_WT_pre, c.X_WT, c.q_pre)
        if approach is None:
            continue
        lift = raised_line(params, X_BW, c.X_WT, LIFT, approach[-1], start_fixed=True)
        if lift is None:
            continue
        cm.set_finger_position(c.finger_closed)
        cm.attach(name, c.X_TO)
        if cm.in_collision(lift[-1]):
            continue
        kw = {} if yaws is None else {"yaws_deg": yaws}
        down, X_WO_p, _ = set_down(params, X_BW, cm, obj, c.X_TO, lift[-1], LIFT, **kw)
        if down is None or X_WO_p is None:
            out.append(math.nan)
        else:
            np.testing.assert_allclose(X_WO_p[:3, 3], obj.X_WO_place[:3, 3])  # turned, never moved
            out.append(math.degrees(math.atan2(X_WO_p[1, 0], X_WO_p[0, 0])))
    return out


@pytest.mark.parametrize(
    ("scene_name", "xyz", "yaw"),
    [
        ("shelf_pick", (0.1814, 0.0245, 0.36), -28.57),  # seed 7
        ("shelf_pick", (0.2252, 0.0361, 0.36), -26.18),  # seed 37
    ],
)
def test_a_turned_set_down_where_none_within_75_deg_was_free(scene_name: str, xyz, yaw: float) -> None:
    """In the shelf the green box could be set down on its target only turned by more than 75 deg:
    with the yaws tried before, no grasp candidate had a set-down ('no collision-free set-down line')."""
    scene, name = _at(scene_name, xyz, yaw)
    before = _set_downs(scene, name, YAWS_BEFORE)
    assert before and all(math.isnan(y) for y in before)
    now = _set_downs(scene, name, None)
    found = [y for y in now if not math.isnan(y)]
    assert found and all(abs(y) > 75 for y in found)


def test_an_unknown_pre_grasp_is_refused() -> None:
    from kejia_arm.errors import InputError
    from kejia_arm.planning.grasping.grasp_planning import PlanStatus, plan_grasp

    scene = load_scene("table_pick")
    with pytest.raises(InputError, match="pre_grasps must name some of"):
        grasp_candidates(scene, "red_box", pre_grasps=("sideways",))
    r = plan_grasp(scene, "red_box", pre_grasps=("sideways",))
    assert r.status == PlanStatus.INVALID_INPUT and "pre_grasps" in r.message


def test_the_way_to_the_pre_grasp_keeps_clear_of_the_target_by_the_estimate_s_error() -> None:
    """The pose the pick plans with is an estimate (off by millimetres), so the transit to the pre-grasp is
    checked against the target grown by PLACED_MARGIN: on 45 seeded placements (15 on each of table_pick,
    cluttered_table, shelf_pick) every planned ``to_pregrasp`` path is free of the target grown by 0.95 of
    the margin (the dense check, FCL), unless its source says it fell back to the exact shape (the start or
    pre-grasp within the margin, or no path found). plan_grasp's own path, which the pick took as it was before,
    passes closer than that on many of the same placements (the test would fail on it)."""
    from kejia_arm.planning.grasping.grasp_planning import plan_grasp
    from kejia_arm.planning.grasping.pick_plan import PickPlanSettings, plan_pick
    from kejia_arm.planning.grasping.placement import PLACED_MARGIN, draw_placement, inflated
    from kejia_arm.planning.grasping.straight_moves import path_free

    s = PickPlanSettings()
    checked = fell_back = grazed_before = 0
    for scene_name in ("table_pick", "cluttered_table", "shelf_pick"):
        base = load_scene(scene_name)
        name = str(base.default_object)
        for seed in range(15):
            scene = draw_placement(base, name, np.random.default_rng([seed, 13]), s.params)
            assert scene is not None
            q0 = np.asarray(scene.q_start, dtype=float)
            plan = plan_pick(scene, name, q0, s)
            if not plan.ok:
                continue
            seg = next(x for x in plan.segments if x.name == "to_pregrasp")
            assert plan.candidate is not None
            grown = CollisionModel(inflated(scene, name, 0.95 * PLACED_MARGIN), s.params,
                                   finger_position=plan.candidate.finger_open)
            if "exact shape" in seg.source:
                fell_back += 1
            else:
                checked += 1
                assert path_free(grown, seg.path), (scene_name, seed, seg.source)
            pg = plan_grasp(scene, name, q0, planner=s.planner, timeout=s.planning_timeout, seed=s.seed,
                            lift_height=s.lift_height, params=s.params)
            if pg.ok and pg.grasp is not None:
                free = np.asarray(next(x for x in pg.segments if x.name == "free").path)
                old = CollisionModel(inflated(scene, name, 0.95 * PLACED_MARGIN), s.params,
                                     finger_position=pg.grasp.finger_open)
                grazed_before += not path_free(old, free)
    assert checked >= 35 and fell_back <= 6
    assert grazed_before >= 5


@pytest.mark.parametrize("method", ["434", "toppra"])
def test_a_timed_segment_keeps_to_the_polyline_that_was_checked(method: str) -> None:
    """Seeded joint paths of 3-6 configurations (an OMPL path's corners), timed as a pick times its segments: the
    timed curve never strays more than PATH_TOLERANCE (0.5 deg, the dense check's step) from the path's polyline
    - measured here independently on a 0.5 ms grid by the distance to every leg - it starts and ends at rest at
    the path's ends, and the joints' limits (position, velocity, acceleration) hold on that grid. Through the via
    points the 434 curve strays more than that on most of these paths (so the test would fail without the hold).
    Not ruckig: its rest-to-rest legs are not phase-synchronised and leave the straight line by 0.35-0.59 deg."""
    from kejia_arm.planning.grasping.pick_plan import (
        PATH_TOLERANCE,
        PickPlan,
        PickPlanSettings,
        PickSegment,
        time_segments,
    )
    from kejia_arm.planning.trajectory.timing import time_path_in_limits
    from kejia_arm.system.model.arm_limits import ArmLimits

    s = PickPlanSettings(timing=method)
    lim = ArmLimits.default().scaled(velocity=s.velocity_scale, acceleration=s.acceleration_scale,
                                     jerk=s.acceleration_scale)
    lo, hi = s.params.limits.lower, s.params.limits.upper
    rng = np.random.default_rng(41)
    strayed = 0
    for _ in range(12):
        k = int(rng.integers(3, 7))
        q = np.clip(rng.uniform(lo, hi), lo + 0.3, hi - 0.3)
        path = [q]
        for _ in range(k - 1):
            path.append(np.clip(path[-1] + rng.uniform(-0.6, 0.6, 6), lo + 0.05, hi - 0.05))
        P = np.array(path)
        plan = PickPlan(True, "", "box", segments=[PickSegment("to_pregrasp", P, "test")])
        ok, msg = time_segments(plan, s)
        assert ok, msg
        tr = plan.segments[0].timed()
        t = np.arange(tr.start_time, tr.start_time + tr.duration, 0.0005)
        Q = np.asarray(tr.value(t))
        dist = np.full(len(Q), np.inf)
        for a, b in zip(P[:-1], P[1:], strict=True):
            u = np.clip((Q - a) @ (b - a) / float((b - a) @ (b - a)), 0.0, 1.0)
            dist = np.minimum(dist, np.linalg.norm(Q - (a + u[:, None] * (b - a)), axis=1))
        assert dist.max() <= PATH_TOLERANCE + 1e-6
        np.testing.assert_allclose(Q[0], P[0], atol=1e-6)
        np.testing.assert_allclose(np.asarray(tr.value(tr.start_time + tr.duration)), P[-1], atol=1e-6)
        v, acc = np.asarray(tr.derivative(t, 1)), np.asarray(tr.derivative(t, 2))
        assert np.all(np.abs(v) <= np.asarray(lim.velocity) * 1.01 + 1e-9)
        assert np.all(np.abs(acc) <= np.asarray(lim.acceleration) * 1.01 + 1e-9)
        through = time_path_in_limits(P, method, lim)
        if through.ok and through.trajectory is not None:
            tt = through.trajectory
            Qt = np.asarray(tt.value(np.arange(tt.start_time, tt.start_time + tt.duration, 0.0005)))
            d2 = np.full(len(Qt), np.inf)
            for a, b in zip(P[:-1], P[1:], strict=True):
                u = np.clip((Qt - a) @ (b - a) / float((b - a) @ (b - a)), 0.0, 1.0)
                d2 = np.minimum(d2, np.linalg.norm(Qt - (a + u[:, None] * (b - a)), axis=1))
            strayed += d2.max() > PATH_TOLERANCE
    if method == "434":
        assert strayed >= 6

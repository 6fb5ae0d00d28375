"""Grasp planning end to end: success on random feasible placements, every path re-checked by
Drake's SceneGraph at 1 mm / 0.5 deg, infeasible problems get the right status in time, all planners."""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest

from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.collision.scenegraph_checker import DrakeCollisionChecker
from kejia_arm.planning.grasping.grasp_planning import (
    CARTESIAN_STEP,
    SUPPORT_RELEASE,
    GraspPlanResult,
    PlanStatus,
    feasible_grasps,
    plan_grasp,
    plan_joint_path,
)
from kejia_arm.planning.motion.ompl_planner import DENSE_JOINT_STEP, PLANNERS, JointSpacePlanner
from kejia_arm.planning.world.scene import BUILTIN_SCENES, load_scene, pose, sample_placement
from kejia_arm.system.kinematics.dh import HOME_Q
from tests.conftest import sized

TIMEOUT = 1.0
#: A plan returns within its timeout plus this (s): the final dense check and result assembly.
OVERRUN = 0.25


def drake_recheck(scene, res: GraspPlanResult, model: CollisionModel) -> int:
    """Colliding dense samples of every segment according to SceneGraph (0 = collision-free)."""
    dens = JointSpacePlanner(model)
    bad = 0
    for seg in res.segments:
        if seg.attached:
            g = res.grasp
            model.set_finger_position(seg.finger_position)
            model.attach(seg.attached, g.X_TO)
            D = dens.densify(seg.path)
            model.detach()
            # the first SUPPORT_RELEASE of the lift may touch the surface the object stood on
            k = int(math.ceil(SUPPORT_RELEASE / CARTESIAN_STEP))
            start = dens.densify(seg.path[: k + 1]).shape[0] - 1
            D = D[start:]
            checker = DrakeCollisionChecker(scene, attached=(seg.attached, g.X_TO))
        else:
            model.set_finger_position(seg.finger_position)
            D = dens.densify(seg.path)
            checker = DrakeCollisionChecker(scene, touch=seg.touching)
        steps = np.abs(np.diff(D, axis=0)).max(axis=1)
        assert steps.max() <= DENSE_JOINT_STEP + 1e-12
        bad += sum(checker.in_collision(q, seg.finger_position) for q in D)
    return bad


@pytest.mark.parametrize("scene_name", BUILTIN_SCENES)
def test_success_on_random_feasible_placements(scene_name: str) -> None:
    scene = load_scene(scene_name)
    rng = np.random.default_rng(sum(map(ord, scene_name)))
    n_target = sized(100, 10)
    results = []
    tried = 0
    while len(results) < n_target and tried < 20 * n_target:
        tried += 1
        obj = scene.objects[tried % len(scene.objects)].name
        s = scene.with_object_pose(obj, sample_placement(scene, obj, rng))
        model = CollisionModel(s)
        if not feasible_grasps(s, obj, model=model, limit=1)[0]:
            continue
        t0 = time.perf_counter()
        res = plan_grasp(s, obj, timeout=TIMEOUT, seed=len(results), model=model)
        elapsed = time.perf_counter() - t0
        assert elapsed < TIMEOUT + OVERRUN, (res.status, elapsed)
        results.append((s, res, model))
    assert len(results) == n_target, f"only {len(results)} feasible placements in {tried} draws"
    ok = [r for _, r, _ in results if r.ok]
    assert len(ok) >= math.ceil(0.99 * n_target), [r.message for _, r, _ in results if not r.ok]
    for s, r, model in results:
        if not r.ok:
            continue
        assert [seg.name for seg in r.segments] == ["free", "approach", "lift"]
        assert np.allclose(r.path[0], s.q_start)
        assert r.stats["collision_checks"] > 0 and r.stats["path_length"] > 0
        assert drake_recheck(s, r, model) == 0


def test_infeasible_problems_get_their_status_in_time() -> None:
    scene = load_scene("cluttered_table")
    tall = scene.obstacle("tall_box")

    def run(s, obj, q=None) -> GraspPlanResult:
        t0 = time.perf_counter()
        r = plan_grasp(s, obj, q, timeout=TIMEOUT)
        assert time.perf_counter() - t0 < TIMEOUT + OVERRUN
        return r

    inside = scene.with_object_pose("red_box", tall.X_WG)  # the box inside the tall box
    r = run(inside, "red_box")
    assert r.status is PlanStatus.GOAL_IN_COLLISION and "tall_box" in r.message
    far = scene.with_object_pose("red_box", pose((0.60, 0.0, 0.36)))  # on the table, out of reach
    assert run(far, "red_box").status is PlanStatus.NO_IK
    assert run(scene, "red_box", HOME_Q).status is PlanStatus.START_IN_COLLISION
    for bad in ([0.0] * 5, [np.nan] * 6, [0, 0, 0, 0, 0, 0]):  # wrong size, NaN, out of limits
        assert run(scene, "red_box", bad).status is PlanStatus.INVALID_INPUT
    assert run(scene, "no_such_object").status is PlanStatus.INVALID_INPUT
    assert plan_grasp(scene, "red_box", planner="AStar").status is PlanStatus.INVALID_INPUT
    assert plan_grasp(scene, "red_box", timeout=-1).status is PlanStatus.INVALID_INPUT
    # grasps exist but every approach is fenced in: a box in a tight cage of obstacles
    from dataclasses import replace

    from kejia_arm.planning.world.scene import Box, Obstacle

    box = scene.object("red_box")
    c = box.X_WO[:3, 3]
    walls = [
        Obstacle(
            f"wall{k}",
            Box((0.01, 0.11, 0.12)) if k < 2 else Box((0.11, 0.01, 0.12)),
            pose(c + np.array(o) + [0, 0, 0.02]),
        )
        for k, o in enumerate(([0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0], [0, -0.05, 0]))
    ]
    caged = replace(scene, obstacles=scene.obstacles + tuple(walls))
    r = run(caged, "red_box")
    assert r.status in (PlanStatus.GOAL_IN_COLLISION, PlanStatus.UNREACHABLE), r.message


def _hard_pairs(model: CollisionModel, planner: JointSpacePlanner, rng: np.random.Generator, n: int):
    lim = model.params.limits
    Q = lim.lower + (lim.upper - lim.lower) * rng.random((4000, 6))
    V = Q[~model.in_collision_batch(Q)]
    out = []
    for k in range(0, len(V) - 1, 2):
        if not planner.coarse_check(V[k], V[k + 1]):
            out.append((V[k], V[k + 1]))
            if len(out) == n:
                break
    return out


@pytest.mark.parametrize("name", PLANNERS)
def test_each_planner_finds_checked_paths(name: str) -> None:
    scene = load_scene("cluttered_table")
    model = CollisionModel(scene)
    drake = DrakeCollisionChecker(scene)
    jp = JointSpacePlanner(model, planner=name, seed=7)
    pairs = _hard_pairs(model, jp, np.random.default_rng(11), sized(10, 2))
    assert pairs
    solved = 0
    for a, b in pairs:
        r = jp.plan(a, b, 2.0)
        if not r.ok:
            continue
        solved += 1
        assert np.allclose(r.path[0], a) and np.allclose(r.path[-1], b)
        D = jp.densify(r.path)
        assert not any(drake.in_collision(q) for q in D)
    # RRTConnect solves all; the single-tree and optimizing planners at least one of these
    # random (often narrow) problems within 2 s on a loaded 2-core machine
    assert solved >= (len(pairs) if name == "RRTConnect" else 1)


def test_timing_of_a_grasp_plan() -> None:
    """Each segment timed by time_path; the timed trajectory (not just its waypoints) is collision-free."""
    scene = load_scene("cluttered_table")
    res = plan_grasp(scene, "blue_can", timeout=TIMEOUT, time_method="434")
    assert res.ok, res.message
    assert res.trajectory is not None and len(res.trajectory) == 3
    for seg, tr in zip(res.segments, res.trajectory, strict=False):
        assert tr.ok, tr.message
        T = tr.trajectory
        assert np.allclose(T.sample(0.0)[0], seg.path[0], atol=1e-9) and np.allclose(
            T.sample(T.duration)[0], seg.path[-1], atol=1e-9
        )
    assert res.stats["trajectory_collision_free"] is True
    assert res.stats["trajectory_duration"] == pytest.approx(sum(t.trajectory.duration for t in res.trajectory))


def test_transport_with_attached_object() -> None:
    """plan_joint_path with the object attached: from a grasp's lift to above the object's place target."""
    from kejia_arm.system.kinematics.inverse_kinematics import ik

    scene = load_scene("table_pick")
    obj = scene.object("red_box")
    params = CollisionModel(scene).params
    found = None
    for cand, _approach, lift in feasible_grasps(scene, "red_box")[0]:
        X_WT_place = obj.X_WO_place @ np.linalg.inv(cand.X_TO)
        X_WT_place[2, 3] += 0.03
        sol = ik(params, scene.X_BW @ X_WT_place, lift[-1])
        if sol.ok:
            found = (cand, lift[-1], sol.best)
            break
    assert found is not None, "no grasp of red_box can also place it"
    cand, q_from, q_to = found
    tr = plan_joint_path(
        scene, q_from, q_to, attached=("red_box", cand.X_TO), finger_position=cand.finger_closed, timeout=TIMEOUT
    )
    assert tr.status is PlanStatus.SUCCESS, tr.message
    assert tr.segments[0].attached == "red_box"
    model = CollisionModel(scene)
    model.set_finger_position(cand.finger_closed)
    model.attach("red_box", cand.X_TO)
    D = JointSpacePlanner(model).densify(tr.segments[0].path)
    drake = DrakeCollisionChecker(scene, attached=("red_box", cand.X_TO))
    assert not any(drake.in_collision(q, cand.finger_closed) for q in D)
    assert plan_joint_path(scene, q_from, HOME_Q, timeout=TIMEOUT).status is PlanStatus.GOAL_IN_COLLISION
    assert plan_joint_path(scene, q_from, [np.nan] * 6).status is PlanStatus.INVALID_INPUT


def test_grasp_plan_on_a_calibrated_arm_uses_its_own_kinematics(tmp_path) -> None:
    """A parameter file of the §4.4.1 as-built arm (no closed form): grasp IK goes numeric and the
    approach ends where the *as-built* arm puts the tool on the grasp pose."""
    from kejia_arm.planning.world.scene import invert
    from kejia_arm.system.calibration.compensation import as_built_4_4_1
    from kejia_arm.system.kinematics.dh import fk, model_by_name, nominal
    from kejia_arm.system.model.parameter_file import save_parameter_file

    path = save_parameter_file(as_built_4_4_1(), tmp_path / "as_built.json")
    params = model_by_name(str(path))
    assert not params.is_nominal_structure
    scene = load_scene("table_pick")
    r = plan_grasp(scene, scene.default_object, None, planner="RRTConnect", timeout=30.0, seed=2, params=params)
    assert r.status is PlanStatus.SUCCESS, r.message
    q_grasp = r.segments[1].path[-1]  # end of the straight approach
    X_BT_target = invert(np.asarray(scene.X_WB)) @ r.grasp.X_WT
    assert np.abs(fk(params, q_grasp) - X_BT_target).max() < 1e-6
    # the nominal model would put the tool elsewhere: the calibration matters
    assert np.abs(fk(nominal(), q_grasp)[:3, 3] - X_BT_target[:3, 3]).max() > 5e-4


def _geometry_points(model: CollisionModel, q: np.ndarray) -> np.ndarray:
    """Corner points of every box and rim points of every cylinder of the arm at q, in W (m, 3)."""
    from kejia_arm.planning.world.scene import Box, Cylinder

    poses = model.geometry_poses(q)
    seen: dict[str, int] = {}
    pts = []
    for lg in model.geometry.geometries:
        k = seen.get(lg.link, 0)
        seen[lg.link] = k + 1
        X = poses[lg.link][k]
        if isinstance(lg.shape, Box):
            h = np.asarray(lg.shape.size) / 2
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        elif isinstance(lg.shape, Cylinder):
            a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
            ring = np.column_stack([lg.shape.radius * np.cos(a), lg.shape.radius * np.sin(a)])
            ends = (-lg.shape.length / 2, lg.shape.length / 2)
            local = np.vstack([np.column_stack([ring, np.full(12, z)]) for z in ends])
        else:
            local = np.zeros((1, 3))
        pts.append(local @ X[:3, :3].T + X[:3, 3])
    return np.vstack(pts)


def test_dense_samples_meet_both_resolutions(rng: np.random.Generator) -> None:
    """densify: joint steps <= 0.5 deg and no point of the arm (measured on the geometry's corners and
    rims, independently of the bound) moving more than 1 mm between samples; the samples run along
    the path through its waypoints; the frames it computes once are the FK of the samples; the dense
    check stops at the first sample the plain FCL check finds colliding."""
    from kejia_arm.planning.motion.ompl_planner import DENSE_CARTESIAN_STEP

    scene = load_scene("table_pick")
    model = CollisionModel(scene)
    jp = JointSpacePlanner(model)
    lim = model.params.limits
    for _ in range(3):
        P = lim.lower + (lim.upper - lim.lower) * rng.random((3, 6))
        P[1:] = P[:1] + (P[1:] - P[:1]) * 0.3  # segments of a usual length
        D, F = jp._dense_samples(P)
        assert np.array_equal(F, model.frames(D))
        assert np.abs(np.diff(D, axis=0)).max() <= DENSE_JOINT_STEP + 1e-12
        assert all(np.abs(D - p).max(axis=1).min() < 1e-12 for p in P)
        pts = np.array([_geometry_points(model, q) for q in D])
        assert np.linalg.norm(np.diff(pts, axis=0), axis=2).max() <= DENSE_CARTESIAN_STEP + 1e-12
        ok, idx = jp.dense_check(P)
        hits = [k for k, q in enumerate(D) if model.in_collision_fcl(q)]
        assert ok == (not hits) and idx == (hits[0] if hits else -1)


def test_a_reached_goal_whose_lift_collides_is_dropped() -> None:
    """The grasps after the cheapest have their approach and lift checked only once the planner
    reaches them: here it reaches (by the straight move from a start at its pre-grasp) a grasp whose
    lift really collides - straight down into the table - drops it and plans on to the checked one."""
    from kejia_arm.planning.grasping.grasp_planning import (
        _plan_to_checked_goal,
        _prepare_paths,
        _Prepared,
        _supports,
        cartesian_path,
    )

    scene = load_scene("table_pick")
    model = CollisionModel(scene)
    feas = feasible_grasps(scene, "red_box", model=model)[0]
    assert len(feas) >= 2
    (ca, apa, la), (cb, apb, _) = feas[0], feas[1]
    X = cb.X_WT.copy()
    X[2, 3] -= 0.05
    down = cartesian_path(model.params, scene.X_BW @ cb.X_WT, scene.X_BW @ X, apb[-1])
    assert down is not None
    supports = _supports(scene, "red_box")
    jp = JointSpacePlanner(model, seed=3)
    bad = _Prepared(cb, apb, down)
    model.set_finger_position(ca.finger_open)
    # it does collide: the held box is pushed into the table it stands on, deeper than an allowed touch
    why = _prepare_paths(model, jp, bad, supports)
    assert re.fullmatch(r"lift: red_box \d+\.\d mm inside table_top \(allowed touch, tolerance 1\.0 mm\)", why), why
    reasons: dict[str, int] = {}
    checked = [True, False]
    jr, gi, totals = _plan_to_checked_goal(
        jp,
        model,
        cb.q_pre,
        [_Prepared(ca, apa, la), bad],
        checked,
        supports,
        ca.finger_open,
        time.perf_counter() + 2.0,
        None,
        reasons,
    )
    assert jr is not None and jr.ok, jr
    assert gi == 0 and reasons == {why: 1} and checked == [True, False]
    assert np.allclose(jr.path[0], cb.q_pre) and np.allclose(jr.path[-1], ca.q_pre)
    assert totals["candidates_ok"] == 1 and model.attached is None and model.finger_position == ca.finger_open
    assert JointSpacePlanner(model).dense_check(jr.path)[0]


def test_timeout_on_a_calibrated_arm_says_what_was_checked(tmp_path) -> None:
    """The numeric IK of a non-nominal arm counts against the timeout: a short one ends as TIMEOUT,
    and the message does not end in an empty list of reasons."""
    from kejia_arm.system.calibration.compensation import as_built_4_4_1
    from kejia_arm.system.kinematics.dh import model_by_name
    from kejia_arm.system.model.parameter_file import save_parameter_file

    params = model_by_name(str(save_parameter_file(as_built_4_4_1(), tmp_path / "as_built.json")))
    scene = load_scene("table_pick")
    r = plan_grasp(scene, scene.default_object, None, timeout=0.05, seed=2, params=params)
    assert r.status is PlanStatus.TIMEOUT, r.message
    assert "()" not in r.message, r.message


_PLAN_PAIRS = """
import json, sys
import numpy as np
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner
from kejia_arm.planning.world.scene import load_scene
pairs = json.loads(sys.argv[1])
model = CollisionModel(load_scene("cluttered_table"))
out = []
for name, a, b in pairs:
    r = JointSpacePlanner(model, planner=name, seed=5).plan(np.array(a), np.array(b), 30.0, skip_direct=(0,))
    out.append([r.status.value, r.path.tolist() if r.path is not None else None])
print(json.dumps(out))
"""


@pytest.mark.parametrize("name", ["RRTConnect", "PRM"])
def test_a_seeded_plan_does_not_depend_on_what_the_process_planned_before(name: str) -> None:
    """Each seeded plan re-seeds OMPL for itself: a problem planned first in a fresh interpreter, planned again
    after other problems in another, and planned twice in a row gives the same path bit for bit each time; two
    different problems still search differently (their paths differ)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    model = CollisionModel(load_scene("cluttered_table"))
    jp = JointSpacePlanner(model, planner=name, seed=5)
    pairs = [(a.tolist(), b.tolist()) for a, b in _hard_pairs(model, jp, np.random.default_rng(23), 3)]
    assert len(pairs) == 3
    root = Path(__file__).resolve().parents[3]

    def run(order: list[int]) -> list:
        arg = json.dumps([[name, *pairs[k]] for k in order])
        done = subprocess.run([sys.executable, "-c", _PLAN_PAIRS, arg], cwd=root, capture_output=True, text=True,
                              check=True, timeout=600)
        return json.loads(done.stdout)

    alone = run([0])[0]
    after = run([1, 2, 0, 0])
    assert alone[0] == "success", alone[0]
    assert after[2] == alone and after[3] == alone
    assert after[0][0] == "success" and after[0][1] != alone[1]

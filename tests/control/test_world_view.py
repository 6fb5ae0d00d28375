"""The perceived world from the station's own camera: the self-filter against the renderer's labels, the
simulated scene's unmodelled obstacles, and the planner's scene in each world mode."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from kejia_arm.control import ports
from kejia_arm.control.camera import intrinsics
from kejia_arm.control.pick_task import with_unmodelled
from kejia_arm.control.scenario import apply_overrides, load_scenario
from kejia_arm.control.station import make_station, station_plant
from kejia_arm.control.world_view import arm_shapes, perceived_plan_scene
from kejia_arm.errors import ScenarioError
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.collision.fcl_geometry import fcl_geometry, fcl_transform
from kejia_arm.planning.world.perceived import DepthView, GridSpec, _stride, build_perceived_world
from kejia_arm.planning.world.scene import load_scene
from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS


def _scenario(*sets: str):
    sc = load_scenario()
    return apply_overrides(sc, list(sets))


def _render(sc, scene, q, finger):
    st = make_station(sc, scene=scene)
    ctx = st.CreateDefaultContext()
    plant = station_plant(st)
    pc = plant.GetMyMutableContextFromRoot(ctx)
    inst = plant.GetModelInstanceByName("kejia_arm")
    for j, v in zip(ARM_JOINTS, q, strict=True):
        plant.GetJointByName(j, inst).set_angle(pc, float(v))
    for j in FINGER_JOINTS:
        plant.GetJointByName(j, inst).set_translation(pc, finger)
    depth = np.array(st.GetOutputPort(ports.CAMERA_DEPTH_IMAGE).Eval(ctx).data)[:, :, 0]
    label = np.array(st.GetOutputPort(ports.CAMERA_LABEL_IMAGE).Eval(ctx).data)[:, :, 0]
    X_WC = st.GetOutputPort(ports.CAMERA_POSE).Eval(ctx).GetAsMatrix4()
    arm_labels = {int(b) for b in plant.GetBodyIndices(inst)}
    return depth, label, X_WC, arm_labels


def _fcl_distance(p: np.ndarray, shapes) -> float:
    """Distance of point p to the arm's shapes by FCL (a tiny sphere), independent of shape_distance."""
    ball = fcl.CollisionObject(fcl.Sphere(1e-6), fcl.Transform(p))
    best = np.inf
    for shape, X in shapes:
        obj = fcl.CollisionObject(fcl_geometry(shape), fcl_transform(X))
        best = min(best, fcl.distance(ball, obj, fcl.DistanceRequest(), fcl.DistanceResult()))
    return float(best)


def test_self_filter_at_seeded_arm_poses_against_the_renderers_labels() -> None:
    """At 20 seeded collision-free poses in the camera's view: every pixel the renderer labels as the
    arm is removed from the world, and no removed point lies farther than the margin from the arm's
    collision geometry (by FCL), beyond the visual-vs-collision shape difference the margin covers."""
    sc = _scenario("camera.depth_noise=false")  # exact depth: labels and depth agree pixel for pixel
    scene = load_scene("table_pick")
    cm = CollisionModel(scene)
    rng = np.random.default_rng(24)
    lim = sc.arm_params().limits
    margin = sc.perceived.robot_margin
    K = intrinsics(sc.camera)
    done = 0
    while done < 20:
        q = rng.uniform(lim.lower + 0.05, lim.upper - 0.05)
        if cm.in_collision(q):
            continue
        finger = float(rng.uniform(0.0, 0.04))
        depth, label, X_WC, arm_labels = _render(sc, scene, q, finger)
        on_arm = np.isin(label, list(arm_labels)) & (depth > 0) & np.isfinite(depth)
        if on_arm.sum() < 50:
            continue  # the arm out of the camera's view: nothing to filter
        done += 1
        shapes = arm_shapes(scene, q, finger)
        view = DepthView(depth, K, X_WC)
        grid = GridSpec((-0.3, -0.7, 0.2), (0.9, 0.7, 1.3), 0.04)
        w = build_perceived_world([view], grid, robot=shapes, robot_margin=margin)
        stride = _stride(view, grid)  # the world reads every stride-th pixel
        pts = view.points(stride)
        kept = np.zeros(len(pts), dtype=bool)
        from scipy.spatial import cKDTree

        kept[cKDTree(pts).query(w.points)[1]] = True
        sub = depth[::stride, ::stride]
        rows, cols = np.nonzero(np.isfinite(sub) & (sub > 0))
        arm_px = on_arm[::stride, ::stride][rows, cols]
        assert arm_px.sum() > 0
        assert not np.any(kept & arm_px), f"pose {done}: {int((kept & arm_px).sum())} arm pixels left in the world"
        removed = np.flatnonzero(~kept)
        sample = removed[rng.choice(len(removed), size=min(60, len(removed)), replace=False)]
        far = [i for i in sample if _fcl_distance(pts[i], shapes) > margin + 1e-4]
        assert not far, f"pose {done}: points removed farther than {margin} m from the arm"


def test_unmodelled_obstacles_join_the_simulated_scene_only() -> None:
    sc = _scenario("unmodelled_obstacles=5", "seed=3")
    scene = load_scene("table_pick")
    sim_scene, extra = with_unmodelled(sc, scene, "red_box")
    assert len(extra) == 5 and all(o.name.startswith("unmodelled_") for o in extra)
    assert sim_scene.obstacles[: len(scene.obstacles)] == scene.obstacles
    assert len(sim_scene.obstacles) == len(scene.obstacles) + 5
    same, none = with_unmodelled(_scenario(), scene, "red_box")
    assert same is scene and none == ()


@pytest.mark.parametrize("mode", ["perceived", "both"])
def test_the_planners_scene_in_each_world(mode: str) -> None:
    """The camera sees an unmodelled obstacle; the planner's scene then blocks where it stands (and,
    with ``both``, keeps the modelled obstacles; with ``perceived``, has none of them)."""
    from kejia_arm.control.perceive import look

    sc = _scenario(f"world={mode}", "unmodelled_obstacles=3", "seed=5", "perceived.unseen_occupied=false")
    scene = load_scene("table_pick")
    sim_scene, extra = with_unmodelled(sc, scene, "red_box")
    q = np.asarray(scene.q_start)
    sight = look(sc, sim_scene, "red_box", q)
    assert sight.estimate.ok
    known = scene.with_object_pose("red_box", sight.estimate.X_WO)
    seen = perceived_plan_scene(sc, known, "red_box", sight, q, sc.gripper.open_width, sim_scene)
    plan_scene, world, summary = seen.scene, seen.world, seen.summary
    names = {o.name for o in plan_scene.obstacles}
    assert not any(n.startswith("unmodelled_") for n in names)
    assert ("table_top" in names) == (mode == "both")
    assert summary["views"] == 1 + len(sc.camera.look_again_from) and summary["boxes"] > 0
    # the middle of each obstacle's top, which the cameras see, lies in a blocking voxel
    from kejia_arm.planning.world.unmodelled import _half_height_in_w

    tops = [o.X_WG[:3, 3] + [0.0, 0.0, _half_height_in_w(o.shape, o.X_WG) - 0.004] for o in extra]
    blocked = [bool(world.clearance(np.asarray(t)[None])[0] < 0.0) for t in tops]
    assert all(blocked), f"the perceived world leaves an obstacle's top free: {blocked}"
    # and the planner's collision model sees them: a small sphere obstacle-free check at each centre
    cm = CollisionModel(plan_scene)
    assert any(n.startswith("perceived_") for n in cm.environment_names)


def test_a_perceived_world_needs_the_camera() -> None:
    with pytest.raises(ScenarioError, match="needs the camera"):
        _scenario("world=perceived", "camera.enabled=false")


def test_the_view_renderer_gives_the_station_cameras_image() -> None:
    """One renderer re-posed for a view gives, pixel for pixel, what the station's camera and noise give for
    the same arm angles, camera pose and time (t = 0)."""
    from kejia_arm.control.world_view import camera_poses, view_renderer

    sc = _scenario()
    scene = load_scene("table_pick")
    q = np.asarray(scene.q_start) + np.radians([20.0, -10.0, 15.0, 0.0, 5.0, 0.0])
    depth, _, X_WC, _ = _render(sc, scene, q, sc.gripper.open_width)
    r = view_renderer(sc, scene)
    r.set_arm(q, sc.gripper.open_width)
    assert np.allclose(camera_poses(sc, scene)[0], X_WC, atol=1e-12)
    np.testing.assert_array_equal(r.depth(X_WC, 0.0), depth)


def _prepared(seed: int):
    from kejia_arm.control.pick_task import prepare_pick

    sc = _scenario("world=perceived", "unmodelled_obstacles=5", f"seed={seed}", "task.placement.randomize=true")
    return sc, prepare_pick(sc)


def test_the_default_plans_where_the_folded_arm_hid_the_table() -> None:
    """table_pick seed 2, 5 unmodelled obstacles, unseen space blocking (the default): with the first look
    alone (and no floor in the camera's view) the pick found no plan, 19 pre-grasps meeting blocking voxels
    near the arm's base (measured before the survey was built); the arm now looks again from a
    survey pose it reaches through space the first look saw free, and the pick is planned from there,
    checked against what the camera saw (no modelled obstacle in the planner's scene)."""
    from kejia_arm.planning.grasping.straight_moves import path_free
    from kejia_arm.planning.world.perceived import shape_distance

    sc, prep = _prepared(2)
    assert sc.perceived.unseen_occupied
    assert prep.status is None, prep.message
    seen = prep.perceived
    survey = prep.world["survey"]
    assert seen.survey_path is not None and survey["hidden_unseen_at_survey"] < survey["hidden_unseen_at_start"]
    assert prep.plan.segments[0].name == "survey"
    np.testing.assert_allclose(prep.plan.segments[1].path[0], seen.survey_path[-1], atol=1e-9)
    assert not any(o.name.startswith(("unmodelled_", "table")) for o in prep.plan_scene.obstacles)
    # the world holds the views of both poses, and no kept point lies on the arm at either pose
    assert len({id(v.robot) for v in seen.views}) == 2
    for v in seen.views:
        for shape, X in v.robot:
            assert shape_distance(seen.world.points, shape, X).min() > 0.5 * sc.perceived.robot_margin
    # the survey move itself is free in the final world too (the arm only went where a camera saw free space)
    cm = CollisionModel(prep.plan_scene)
    cm.set_finger_position(sc.gripper.open_width)
    assert path_free(cm, seen.survey_path)


def test_the_held_object_is_attached_and_its_points_are_gone() -> None:
    """After the grasp the planner carries the target: none of the world's kept points lies within the
    target's margin of its estimated shape, and the collision model with the object attached reports a
    perceived box that the held object (not the arm) reaches into."""
    from kejia_arm.planning.world.perceived import shape_distance
    from kejia_arm.planning.world.scene import Box, Obstacle, pose

    sc, prep = _prepared(2)
    assert prep.status is None, prep.message
    obj = prep.plan_scene.object(prep.object_name)
    d = shape_distance(prep.perceived.world.points, obj.shape, obj.X_WO)
    assert d.min() > sc.perceived.target_margin
    lift = next(s for s in prep.plan.segments if s.name == "lift")
    cand = prep.plan.candidate
    assert cand is not None
    X_TO = np.linalg.inv(cand.X_WT) @ obj.X_WO
    q = lift.path[-1]
    # a 1 cm box of perceived space where the held object's centre is at the end of the lift
    import dataclasses

    from kejia_arm.system.kinematics.dh import fk

    X_WO = np.asarray(prep.plan_scene.X_WB) @ fk(sc.arm_params(), q) @ X_TO
    probe = Obstacle("perceived_probe", Box((0.01, 0.01, 0.01)), pose(X_WO[:3, 3]))
    scene2 = dataclasses.replace(prep.plan_scene, obstacles=(*prep.plan_scene.obstacles, probe))
    held = CollisionModel(scene2)
    held.attach(prep.object_name, X_TO)
    assert any(b == "perceived_probe" for _, b in held.check(q).pairs)
    bare = CollisionModel(scene2)  # without the object attached nothing of the robot meets the probe
    assert not any(b == "perceived_probe" for _, b in bare.check(q).pairs)


def _after_place_run() -> dict:
    """In a child interpreter: table_pick seed 10 with 4 unmodelled obstacles, ``world: perceived``, run as a user
    runs it (OMPL takes its seed once a process: in the test process the plans would follow the draws of the tests
    before it)."""
    from kejia_arm.control.pick_task import run_pick

    sc = _scenario("world=perceived", "unmodelled_obstacles=4", "seed=10", "task.placement.randomize=true")
    assert sc.perceived.look_after_place
    r = run_pick(sc)
    segs = [{"name": s["name"], "source": s.get("source", ""), "first": np.asarray(s["path"])[0].tolist(),
             "last": np.asarray(s["path"])[-1].tolist()} for s in r.segments]
    return {"success": r.success, "message": r.message, "after": r.world.get("after_place", {}),
            "views": r.world.get("views"), "p_WO_final": np.asarray(r.p_WO_final).tolist(), "segments": segs,
            "robot_contacts": r.unmodelled["contacts"]["robot_contacts"]}


def test_after_the_place_the_camera_looks_again_and_the_retreat_is_planned_there() -> None:
    """table_pick seed 10, 4 unmodelled obstacles, ``world: perceived``: with the box set down and the fingers
    open the camera looks again (the station's camera, then each further position rendering the simulation's
    state), sees the box where it now stands, and the retreat and the return are planned in that world and
    played from where the set-down ended. Run in a fresh interpreter (:func:`_after_place_run`)."""
    import json
    import os
    import subprocess
    import sys

    code = ("import json; from tests.control.test_world_view import _after_place_run; "
            "print('RESULT ' + json.dumps(_after_place_run(), default=str))")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=root)
    assert p.returncode == 0, p.stderr[-2000:]
    r = json.loads(next(ln for ln in p.stdout.splitlines() if ln.startswith("RESULT "))[7:])
    assert r["success"], r["message"]
    after = r["after"]
    assert after["looked"] and after["replanned"] == ["retreat", "return"], after
    assert after["views"] > r["views"]  # the views of the first look, and those after the place
    # seen where the simulation put it (within the estimate's 6 mm p95 class; the retreat leaves it standing)
    X = np.asarray(after["X_WO_placed_estimated"])
    assert np.linalg.norm(X[:3, 3] - np.asarray(r["p_WO_final"])) < 0.006
    names = [s["name"] for s in r["segments"]]
    assert names[-3:] == ["set_down", "retreat", "return"]
    down, ret = r["segments"][-3], r["segments"][-2]
    assert "after the place" in ret["source"]
    np.testing.assert_allclose(ret["first"], down["last"], atol=1e-9)
    assert r["robot_contacts"] == 0

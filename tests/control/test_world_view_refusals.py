"""The perceived pick where it used to refuse (issue #24): the scene's other objects replaced in the perceived world
(a seeded placement every grasp of which their readings refused now plans and runs without touching an unmodelled
obstacle), and the unseen cells the refused grasps meet (:func:`~kejia_arm.control.world_view.refused_unseen`),
which a look is aimed at, while a refusal by cells that something occupies gives nothing to look at."""

from __future__ import annotations

import dataclasses

import numpy as np

from kejia_arm.control.scenario import apply_overrides, load_scenario
from kejia_arm.planning.world.perceived import GridSpec, PerceivedWorld, shape_distance
from kejia_arm.planning.world.scene import Box, Obstacle


def test_the_other_objects_readings_no_longer_refuse_the_pick() -> None:
    """table_pick seed 5 with the bench's obstacles (``bench pick --obstacles 3-8 --set world=perceived``): in the
    committed benchmark every grasp candidate was refused (30 pre-grasps in collision) by boxes of 1-5 readings
    1.8-4 mm off the blue can, an object the planner is given; the can's readings are now replaced like the target's.
    No kept point lies within ``perceived.target_margin`` of the can, the pick plans and places, and the plant
    reports no contact of the robot with any unmodelled obstacle."""
    from kejia_arm.bench.pick import _run_with_obstacles
    from kejia_arm.control.pick_task import PickStatus, run_pick

    sc = apply_overrides(load_scenario(), ["world=perceived", "seed=5", "task.placement.randomize=true"])
    out: list = []
    r = _run_with_obstacles(sc, 5, (3, 8), lambda s: run_pick(s, prepared_out=out))
    assert r.status is PickStatus.SUCCESS, r.message
    assert r.unmodelled["obstacles"] and r.unmodelled["contacts"]["robot_contacts"] == 0
    prep = out[-1]
    can = prep.scene.object("blue_can")
    w = prep.perceived.world
    pts = np.concatenate([w.points, *[f.points for f in w.fine]])
    assert shape_distance(pts, can.shape, can.X_WO).min() > sc.perceived.target_margin


def _blocked_pick(kind: str):
    """table_pick's scene with one perceived box round the object (15 cm each side, 20 cm over its top) named as
    ``kind`` ("unseen" or "occupied") and a world whose unseen voxels are those with centres in that box."""
    from kejia_arm.control.pick_task import pick_scene

    sc = load_scenario()
    scene, name = pick_scene(sc)
    obj = scene.object(name)
    c = np.asarray(obj.X_WO)[:3, 3]
    size = np.array([0.3, 0.3, 0.24])
    X = np.eye(4)
    X[:3, 3] = c + [0.0, 0.0, 0.08]
    box = Obstacle("perceived_unseen_0" if kind == "unseen" else "perceived_0", Box(tuple(size)), X)
    scene = dataclasses.replace(scene, obstacles=(*scene.obstacles, box))
    grid = GridSpec(tuple(c - [0.3, 0.3, 0.1]), tuple(c + [0.3, 0.3, 0.4]), 0.02)
    centres = grid.centres()
    inside = np.all(np.abs(centres - X[:3, 3]) <= size / 2, axis=-1)
    none = np.zeros(grid.shape, dtype=bool)
    world = PerceivedWorld(grid, none.copy(), ~inside, none.copy(), True, np.zeros((0, 3)), 0, 0)
    return sc, scene, name, world, centres[inside]


def test_the_refused_grasps_unseen_cells_are_found_and_occupied_ones_give_nothing_to_look_at() -> None:
    """Every grasp candidate's pre-grasp lies in the box round the object. Named unseen, the box refuses every
    candidate and nothing else does: the points to look at are exactly the world's unseen voxel centres in it
    (computed here from the grid). Named occupied (something the camera saw stands there), the same candidates are
    refused and there is no unseen cell to look at: the refusal stands."""
    from kejia_arm.control.world_view import refused_unseen

    sc, scene, name, world, expected = _blocked_pick("unseen")
    q = np.asarray(scene.q_start, dtype=float)
    params = sc.pick_plan_settings().params
    pts, info = refused_unseen(scene, name, world, q, params)
    assert info["refused"] == min(info["candidates"], 60) > 0
    assert info["blocked_by_unseen_only"] == info["refused"] and info["unseen_boxes"] == 1
    key = lambda p: {tuple(np.round(x, 6)) for x in p}  # noqa: E731
    assert len(expected) > 100 and key(pts) == key(expected)
    sc, scene, name, world, _ = _blocked_pick("occupied")
    pts, info2 = refused_unseen(scene, name, world, q, params)
    assert info2["refused"] == info["refused"] and info2["unseen_boxes"] == 0 and pts.shape == (0, 3)


def _unseen_box(scene, about, centre):  # noqa: ANN001, ANN202
    """``scene`` with a 2 cm unseen box (``perceived_unseen_0``) at ``centre``, and a 1 cm world about ``about``
    whose only blocking voxels are those in the box: (scene, world, the box's pose, its size, the voxel centres,
    which are in the box)."""
    size = np.array([0.02, 0.02, 0.02])
    X = np.eye(4)
    X[:3, 3] = centre
    unseen = Obstacle("perceived_unseen_0", Box(tuple(size)), X)
    scene = dataclasses.replace(scene, obstacles=(*scene.obstacles, unseen))
    about = np.asarray(about, dtype=float)
    grid = GridSpec(tuple(about - [0.2, 0.2, 0.1]), tuple(about + [0.2, 0.2, 0.3]), 0.01)
    centres = grid.centres()
    inside = np.all(np.abs(centres - X[:3, 3]) <= size / 2 + 1e-9, axis=-1)
    none = np.zeros(grid.shape, dtype=bool)
    world = PerceivedWorld(grid, none.copy(), ~inside, none.copy(), True, np.zeros((0, 3)), 0, 0)
    return scene, world, X, size, centres, inside


def test_an_unseen_cell_over_the_object_refuses_the_lifts_and_is_looked_at() -> None:
    """table_pick seed 18 (``bench pick --obstacles 3-8 --set world=perceived``) refused every grasp at the lift: one
    unseen 1 cm cell 2.5 cm over the box's top, which the held box rises through; the refused grasps' unseen cells
    counted only pre-grasps, grasps and approaches, so there was nothing to look at. Here an unseen box 2-4 cm over
    the object's top and narrower than it: every candidate whose pre-grasp, grasp and approach are clear is refused
    at its lift by that box alone, the held object at the lift's end overlaps the box (forward kinematics, box
    bounds compared here), and the cells to look at are the world's unseen voxels in it."""
    from kejia_arm.control.pick_task import pick_scene
    from kejia_arm.control.world_view import _lift_hits, refused_unseen
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.grasping.grasps import LIFT_HEIGHT, PRE_GRASPS, grasp_candidates
    from kejia_arm.planning.grasping.straight_moves import raised_line
    from kejia_arm.system.kinematics.dh import fk

    sc = load_scenario()
    scene, name = pick_scene(sc)
    obj = scene.object(name)
    c = np.asarray(obj.X_WO)[:3, 3]
    top = c[2] + obj.shape.size[2] / 2
    scene, world, X, size, centres, inside = _unseen_box(scene, c, [c[0], c[1], top + 0.03])
    q = np.asarray(scene.q_start, dtype=float)
    params = sc.pick_plan_settings().params
    cands, _ = grasp_candidates(scene, name, params=params, q_ref=q, pre_grasps=PRE_GRASPS)
    cm = CollisionModel(scene, params)
    clear_to_lift = 0
    for cand in cands[:60]:
        cm.set_finger_position(cand.finger_open)
        if cm.in_collision(cand.q_pre):
            continue
        cm.allow_touch(name)
        grasp_hit = cm.in_collision(cand.q_grasp)
        cm.allow_touch(None)
        if grasp_hit:
            continue
        line = raised_line(params, scene.X_BW, np.asarray(cand.X_WT), LIFT_HEIGHT, cand.q_grasp, start_fixed=True)
        if line is None:
            continue
        clear_to_lift += 1
        assert _lift_hits(cm, scene, cand, name, LIFT_HEIGHT) == {"perceived_unseen_0"}, cand.as_dict()
        X_WO_end = np.asarray(scene.X_WB) @ fk(params, line[-1]) @ np.asarray(cand.X_TO)
        assert X_WO_end[2, 3] + obj.shape.size[2] / 2 > X[2, 3] - size[2] / 2  # the held box reaches into it
    assert clear_to_lift > 5
    pts, info = refused_unseen(scene, name, world, q, params, LIFT_HEIGHT)
    assert info["unseen_boxes"] == 1 and info["blocked_by_unseen_only"] >= clear_to_lift
    key = lambda p: {tuple(np.round(x, 6)) for x in p}  # noqa: E731
    assert len(pts) == 8 and key(pts) == key(centres[inside])


def test_where_every_usual_grasp_is_refused_a_grasp_between_their_tilts_picks() -> None:
    """table_pick seed 22 with the bench's obstacles (``bench pick --obstacles 3-8 --set world=perceived``): in the
    world seen (after the refusal looks) no grasp of the usual tilts (:data:`TILTS_DEG`) plans - pre-grasps in
    collision, lifts and set-downs without a line - and the pick used to end ``no_grasp``. A grasp of the tilts
    between them plans in that same world, the pick runs and places the box, and the plant reports no contact of
    the robot with any unmodelled obstacle."""
    import math

    from kejia_arm.bench.pick import _run_with_obstacles
    from kejia_arm.control.pick_task import PickStatus, plan_and_time, run_pick
    from kejia_arm.planning.grasping.grasps import BETWEEN_TILTS_DEG, TILTS_DEG

    sc = apply_overrides(load_scenario(), ["world=perceived", "seed=22", "task.placement.randomize=true"])
    out: list = []
    r = _run_with_obstacles(sc, 22, (3, 8), lambda s: run_pick(s, prepared_out=out))
    assert r.status is PickStatus.SUCCESS, r.message
    assert r.unmodelled["obstacles"] and r.unmodelled["contacts"]["robot_contacts"] == 0
    prep = out[-1]
    assert prep.plan.candidate is not None
    tilt = math.degrees(prep.plan.candidate.tilt)
    assert min(abs(tilt - t) for t in BETWEEN_TILTS_DEG) < 1e-6 and min(abs(tilt - t) for t in TILTS_DEG) > 7
    survey = prep.perceived.survey_path
    q_plan = prep.q_start if survey is None else survey[-1]
    _plan, status, message, _t = plan_and_time(prep.plan_scene, prep.object_name, q_plan, sc)
    assert status is PickStatus.NO_GRASP, message


def test_an_unseen_cell_over_the_target_refuses_the_set_downs_and_is_looked_at() -> None:
    """table_pick seed 8: the candidates free up to the lift were refused at the set-down, by unseen cells over the
    place target (every set-down line with IK met them), which the refusal look did not count. Here an unseen box
    1-3 cm over the target's top, narrower than the object: each candidate free up to its lift is refused by that
    box alone at every set-down with an IK line (:func:`_set_down_hits`; for the others no place pose has one, as
    raised_line says here), the same candidates have a free set-down without the box, and the cells to look at
    are the world's unseen voxels in the box."""
    from kejia_arm.control.pick_task import pick_scene
    from kejia_arm.control.world_view import _lift_hits, _set_down_hits, refused_unseen
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.grasping.grasps import LIFT_HEIGHT, PRE_GRASPS, grasp_candidates
    from kejia_arm.planning.grasping.placement import PLACE_CLEARANCE, place_poses
    from kejia_arm.planning.grasping.straight_moves import raised_line

    sc = load_scenario()
    bare, name = pick_scene(sc)
    obj = bare.object(name)
    t = np.asarray(obj.X_WO_place)[:3, 3]
    scene, world, X, size, centres, inside = _unseen_box(bare, t, [t[0], t[1], t[2] + obj.shape.size[2] / 2 + 0.02])
    q = np.asarray(scene.q_start, dtype=float)
    params = sc.pick_plan_settings().params
    cands, _ = grasp_candidates(scene, name, params=params, q_ref=q, pre_grasps=PRE_GRASPS)
    cm, cm_bare = CollisionModel(scene, params), CollisionModel(bare, params)
    refused = 0
    for cand in cands[:60]:
        cm.set_finger_position(cand.finger_open)
        cm.allow_touch(name)
        if cm.in_collision(cand.q_pre) or cm.in_collision(cand.q_grasp):
            cm.allow_touch(None)
            continue
        cm.allow_touch(None)
        lift = raised_line(params, scene.X_BW, np.asarray(cand.X_WT), LIFT_HEIGHT, cand.q_grasp, start_fixed=True)
        if lift is None or _lift_hits(cm, scene, cand, name, LIFT_HEIGHT):
            continue
        hit = _set_down_hits(cm, scene, cand, name, LIFT_HEIGHT)
        if not hit:
            X_TO = np.asarray(cand.X_TO)
            for X_WO_p in place_poses(obj):
                X_WT = X_WO_p @ np.linalg.inv(X_TO)
                X_WT[2, 3] += PLACE_CLEARANCE
                assert raised_line(params, scene.X_BW, X_WT, LIFT_HEIGHT, lift[-1], start_fixed=False) is None
            continue
        assert hit == {"perceived_unseen_0"}, cand.as_dict()
        assert _set_down_hits(cm_bare, bare, cand, name, LIFT_HEIGHT) == set()
        refused += 1
    assert refused >= 5
    pts, info = refused_unseen(scene, name, world, q, params, LIFT_HEIGHT)
    assert info["unseen_boxes"] == 1 and info["blocked_by_unseen_only"] >= refused
    key = lambda p: {tuple(np.round(x, 6)) for x in p}  # noqa: E731
    assert len(pts) == 8 and key(pts) == key(centres[inside])

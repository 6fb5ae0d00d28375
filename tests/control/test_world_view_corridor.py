"""Views at the approach corridor of the perceived pick (``control/world_view.py``: ``corridor_unseen`` and the
corridor rounds of ``_look_where_unseen``): which unseen voxels refuse the grasp candidates, checked against FCL
on the planner's own collision model; and a seeded shelf pick that the views before the corridor's left without
a plan, planned and run with the corridor's views, touching no unmodelled obstacle."""

from __future__ import annotations

import dataclasses

import numpy as np

from kejia_arm.control.scenario import apply_overrides, load_scenario
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.world.perceived import GridSpec, PerceivedWorld


def _all_unseen(grid: GridSpec) -> PerceivedWorld:
    z = np.zeros(grid.shape, dtype=bool)
    return PerceivedWorld(grid, z.copy(), z.copy(), z.copy(), True, np.zeros((0, 3)), 0, 0)


def test_the_corridor_holds_every_unseen_voxel_the_candidates_approaches_meet() -> None:
    """shelf_pick's box at its scene pose, a world over the shelf in which every voxel is unseen: the corridor's
    voxels are unseen ones, and with them (and only them) marked seen free, no grasp candidate's pre-grasp,
    grasp or approach sample that is free of the arm itself meets the world's blocking boxes (FCL, the planner's
    collision model: not the distance function the corridor is computed with); with none marked, most do."""
    from kejia_arm.control.station import load_scene_for
    from kejia_arm.control.world_view import CORRIDOR_CANDIDATES, CORRIDOR_SAMPLES, corridor_unseen
    from kejia_arm.planning.grasping.grasps import grasp_candidates
    from kejia_arm.planning.grasping.pick_plan import PRE_GRASPS

    sc = apply_overrides(load_scenario(), ["scene=shelf_pick"])
    scene = load_scene_for(sc)
    name = scene.default_object
    q0 = np.asarray(scene.q_start, dtype=float)
    params, finger = sc.pick_plan_settings().params, sc.gripper.open_width
    w = _all_unseen(GridSpec((0.05, -0.3, 0.27), (0.45, 0.3, 0.83), 0.02))
    pts = corridor_unseen(scene, name, w, q0, finger, params)
    assert 20 < len(pts) < 0.5 * w.unseen.sum()
    assert w.unseen_at(pts).all()
    cleared = dataclasses.replace(w, seen_free=np.zeros_like(w.seen_free))
    ijk, inside = w.grid.index(pts)
    assert inside.all()
    cleared.seen_free[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True

    def model(world: PerceivedWorld) -> CollisionModel:
        cm = CollisionModel(dataclasses.replace(scene, obstacles=world.obstacles(), objects=()), params)
        cm.set_finger_position(finger)
        return cm

    bare = CollisionModel(dataclasses.replace(scene, obstacles=(), objects=()), params)
    bare.set_finger_position(finger)
    before, after = model(w), model(cleared)
    cands, _ = grasp_candidates(scene, name, params=params, q_ref=q0, pre_grasps=PRE_GRASPS)
    checked = hit_before = 0
    for c in cands[:CORRIDOR_CANDIDATES]:
        for s in np.linspace(0.0, 1.0, CORRIDOR_SAMPLES):
            q = (1.0 - s) * c.q_pre + s * c.q_grasp
            if bare.in_collision(q):
                continue
            checked += 1
            hit_before += int(before.in_collision(q))
            assert not after.in_collision(q), (c.kind, s)
    assert checked > 40 and hit_before > 0.8 * checked


def test_a_shelf_pick_the_corridor_views_plan_touches_no_unmodelled_obstacle() -> None:
    """shelf_pick seed 3 as ``bench pick --obstacles 3-8`` places it (its draw of obstacles, with the bench's
    fall-back to one fewer). The next-best views and the survey walk left unseen voxels under the top board and
    beside the box that every candidate's approach met; the corridor's views are taken and see them (before the fine
    grids' unseen voxels were carved again in sub-cells, the world of the earlier views had no plan; with that carving
    it has one, so this seed no longer shows that the corridor's views are needed). The pick plans, runs, places the
    box, and the robot touches no unmodelled obstacle (the plant's contacts). Unseen space still blocks: the
    planner's scene holds unseen boxes."""
    from kejia_arm.bench.pick import _run_with_obstacles
    from kejia_arm.control.pick_task import prepare_pick, run_pick

    sc = apply_overrides(load_scenario(), ["world=perceived", "scene=shelf_pick", "seed=3",
                                           "task.placement.randomize=true"])
    prep = _run_with_obstacles(sc, 3, (3, 8), prepare_pick)  # the bench's draw of obstacles for seed 3
    n = sc.unmodelled_obstacles
    assert prep.status is None, prep.message
    rounds = [r for r in prep.world["next_views"] if "corridor_unseen" in r]
    taken = sum(len(r.get("eyes", [])) for r in rounds)
    assert rounds and rounds[0]["corridor_unseen"] > 0 and taken > 0
    assert any("_unseen" in o.name for o in prep.plan_scene.obstacles)
    r = run_pick(sc, prepared=prep)
    assert r.success, r.message
    assert len(r.unmodelled["obstacles"]) == n
    assert r.unmodelled["contacts"]["robot_contacts"] == 0

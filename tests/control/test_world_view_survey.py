"""The survey walk of the perceived pick on shelf_pick: the folded arm's elbow stands at the shelf's front edge,
no survey pose is one free joint line away in the first look's world, and the arm walks out in short steps,
each through space the views before it saw free or the arm itself stood in."""

from __future__ import annotations

import numpy as np

from kejia_arm.control.scenario import apply_overrides, load_scenario


def test_on_the_shelf_the_arm_walks_out_only_through_space_seen_free_or_its_own() -> None:
    """shelf_pick seed 2 as ``bench pick --obstacles 3-8`` places it (its draw of obstacles, with the bench's
    fall-back to one fewer where the generator finds no set: 5). (Seed 1, this test's first choice, no longer
    plans a grasp after its walk since the perceived boxes are cut to their points.) Each leg of the walk is
    checked here without FCL: the world of the views taken before the leg is rebuilt, and at samples every
    0.25 deg along the leg each of the arm's shapes keeps at least half a voxel from every blocking voxel's
    centre (a shape that meets no voxel's cube lies at least that far from its centre). The pick is then
    planned from the walk's end."""
    from kejia_arm.bench.pick import _run_with_obstacles
    from kejia_arm.control.pick_task import prepare_pick
    from kejia_arm.control.world_view import _world_of, shapes_at
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.world.perceived import shape_distance

    sc = apply_overrides(load_scenario(), ["world=perceived", "scene=shelf_pick", "seed=2",
                                           "task.placement.randomize=true"])
    prep = _run_with_obstacles(sc, 2, (3, 8), prepare_pick)  # the bench's draw of obstacles for seed 2
    assert prep.status is None, prep.message
    seen, survey = prep.perceived, prep.world["survey"]
    assert survey["q_survey"] is None  # no survey pose a single free line away in the first world
    walked = seen.survey_path
    assert walked is not None and len(walked) >= 3 and len(survey["walk"]["q_walked"]) == len(walked) - 1
    legs = prep.plan.segments[: len(walked) - 1]  # one segment a leg, timed to stop where the arm looks again
    assert [s.name for s in legs] == ["survey", *[f"survey_{k}" for k in range(2, len(walked))]]
    for k, s in enumerate(legs):
        np.testing.assert_allclose(s.path, walked[k : k + 2], atol=1e-12)
    np.testing.assert_allclose(prep.plan.segments[len(walked) - 1].path[0], walked[-1], atol=1e-9)
    first = 1 + len(sc.camera.look_again_from)  # the sighting's view and the other head camera positions
    per_step = len(seen.poses)
    cm = CollisionModel(prep.plan_scene)
    cm.set_finger_position(sc.gripper.open_width)
    for k in range(len(walked) - 1):
        before = seen.views[: first + per_step * k]  # the views taken before the leg
        world, _, _ = _world_of(sc, seen.base_scene, prep.object_name, seen.estimate, before)
        grids = [world, *world.fine]
        centres = [w.blocked_centres() for w in grids]
        assert sum(len(c) for c in centres) > 100  # the unseen space blocks
        step = np.radians(0.25)
        m = int(np.ceil(np.abs(walked[k + 1] - walked[k]).max() / step)) + 1
        for s in np.linspace(0.0, 1.0, m):
            q = (1 - s) * walked[k] + s * walked[k + 1]
            for shape, X in shapes_at(cm, q):
                for w, c in zip(grids, centres, strict=True):
                    if len(c):
                        assert shape_distance(c, shape, X).min() >= w.grid.voxel / 2 - 1e-9, (k, s, w.grid.voxel)

"""``benchmarks/candidate_clearance.py``: the room the true scene leaves each grasp candidate, checked against
FCL's collision query on the planner's collision model (not the distance the script measures) in shelf_pick with
a box put beside the target."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

from kejia_arm.control.scenario import apply_overrides, load_scenario
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.world.scene import Box, Obstacle

_SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "candidate_clearance.py"


def _script() -> Any:
    spec = importlib.util.spec_from_file_location("candidate_clearance", _SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_candidate_has_room_exactly_where_the_collision_query_finds_it_free() -> None:
    """A 3 x 3 x 12 cm box beside shelf_pick's target (across the fingers' closing axis, x seeded): 5.8 cm off
    the target's centre the open fingers of every candidate reach 4 mm into it at the grasp, 7.5 cm off none
    comes within 1 cm (not at 6.2 cm: there the fingers' outer faces touch the box's exactly, where FCL's signed
    distance between boxes is no guide). A candidate's
    clearance is positive exactly where FCL's collision query (the scene without the target) finds its pre-grasp
    and its grasp free; the same candidates keep as much room
    or more with the box 10 cm farther off, and more where the box was the nearest thing."""
    from kejia_arm.control.station import load_scene_for

    cc = _script()
    sc = apply_overrides(load_scenario(), ["scene=shelf_pick"])
    base = load_scene_for(sc)
    name = base.default_object
    p = base.object(name).X_WO[:3, 3]
    rng = np.random.default_rng(24)
    params = sc.pick_plan_settings().params

    def scene_with_box(dy: float) -> Any:
        X = np.eye(4)
        X[:3, 3] = [p[0] + rng.uniform(-0.005, 0.005), p[1] + dy, 0.32 + 0.06]
        box = Obstacle("beside", Box((0.03, 0.03, 0.12)), X, (0.5, 0.5, 0.5, 1.0))
        return dataclasses.replace(base, obstacles=(*base.obstacles, box))

    verdicts = []
    by_dy = {}
    for dy in (0.058, 0.075, 0.175):
        scene = scene_with_box(dy)
        rows = cc.clearances(sc, scene, name)
        assert len(rows) > 10
        by_dy[dy] = rows
        cm = CollisionModel(dataclasses.replace(scene, objects=tuple(o for o in scene.objects if o.name != name)),
                            params)
        for r in rows:
            assert r["clearance"] == min(r["pre"], r["grasp"])
            if 0.0 <= r["clearance"] < 1e-4:
                continue  # touching: either verdict is right
            cm.set_finger_position(r["finger_open"])
            hit = cm.check(np.array(r["q_pre"])).in_collision or cm.check(np.array(r["q_grasp"])).in_collision
            assert hit == (r["clearance"] < 0), (dy, r)
            verdicts.append(hit)
        s = cc.summary(7, rows)
        assert s["best"]["clearance"] == max(r["clearance"] for r in rows)
        assert s["at_least_mm"]["5"] == sum(r["clearance"] >= 0.005 for r in rows)
    assert all(r["clearance"] < 0 for r in by_dy[0.058])
    assert all(r["clearance"] > 0 for r in by_dy[0.075])
    assert any(verdicts) and not all(verdicts)
    near, far = by_dy[0.075], by_dy[0.175]
    assert [(r["pre_grasp"], r["q_grasp"]) for r in far] == [(r["pre_grasp"], r["q_grasp"]) for r in near]
    assert all(b["clearance"] >= a["clearance"] - 1e-9 for a, b in zip(near, far, strict=True))
    # where the box was the nearest, the room grew (the next nearest is farther than the box was, or it is the box)
    def nearest(r: dict[str, Any]) -> str:
        return str(r["pre_nearest" if r["pre"] <= r["grasp"] else "grasp_nearest"][1])

    by_box = [(a, b) for a, b in zip(near, far, strict=True) if nearest(a) == "beside"]
    assert by_box
    assert all(b["clearance"] > a["clearance"] for a, b in by_box)

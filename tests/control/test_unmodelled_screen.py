"""The unmodelled obstacles' screen (``control/pick_task.py``: ``with_unmodelled``): a set of drawn obstacles is kept
only if the pick planned with the set modelled and grown by ``unmodelled_room`` plays, in the simulated plant among
the true obstacles, to a placed object with no robot contact with a drawn obstacle.

Each case runs in a fresh interpreter, so that nothing another case planned can reach it (every seeded plan
re-seeds OMPL for itself, so the same calls plan the same paths in any interpreter): one interpreter plays the
first drawn set as the old plan-only screen would have kept it, another runs the screen from the start.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _scenario(scene: str, seed: int, n: int, room: float = 0.0) -> Any:
    from kejia_arm.control.scenario import apply_overrides, default_scenario

    sc = apply_overrides(default_scenario(), [f"scene={scene}", f"unmodelled_room={room}"])
    sc.seed = seed
    sc.task.placement.randomize = True
    sc.unmodelled_obstacles = n
    return sc


def _drawn(scene: str, seed: int, n: int, k: int) -> tuple[Any, Any, str, Any]:
    """(scenario, scene without the obstacles, object, the k-th set the generator draws for the seed: no screen)."""
    from kejia_arm.control.pick_task import SCREEN_MAX_SETS, pick_scene
    from kejia_arm.planning.world.unmodelled import unmodelled_obstacles

    sc = _scenario(scene, seed, n)
    modelled, name = pick_scene(sc)
    seen: list[int] = []

    def kth(_extra: Any) -> bool:
        seen.append(1)
        return len(seen) >= k

    return sc, modelled, name, unmodelled_obstacles(modelled, name, n, seed, accept=kth, max_sets=SCREEN_MAX_SETS)


def _positions(extra: Any) -> list[list[float]]:
    return [np.asarray(o.X_WG)[:3, 3].tolist() for o in extra]


def play_first_set(scene: str, seed: int, n: int) -> None:
    """Fresh interpreter: the first drawn set, planned with it modelled (the old screen's test) and played in the
    simulated plant; prints what the plan and the plant said."""
    import copy
    import dataclasses
    import math

    from kejia_arm.control.pick_task import PreparedPick, run_pick
    from kejia_arm.planning.grasping.pick_plan import plan_pick, time_segments

    sc, modelled, name, extra = _drawn(scene, seed, n, 1)
    full = dataclasses.replace(modelled, obstacles=modelled.obstacles + extra)
    q0 = np.asarray(full.q_start, dtype=float)
    settings = sc.pick_plan_settings()
    plan = plan_pick(full, name, q0, settings)
    out: dict[str, Any] = {"planned": plan.ok, "obstacles": _positions(extra)}
    if plan.ok and time_segments(plan, settings)[0]:
        check = copy.deepcopy(sc)
        check.camera.enabled, check.world, check.unmodelled_obstacles = False, "modelled", 0
        r = run_pick(check, prepared=PreparedPick(full, name, q0, plan, unmodelled=extra))
        c = r.unmodelled["contacts"]
        out.update(status=r.status.value, contacts=int(c["robot_contacts"]),
                   place_error=None if math.isnan(r.place_error) else r.place_error)
    print(json.dumps(out))


def screen(scene: str, seed: int, n: int, room: float = 0.0) -> None:
    """Fresh interpreter: the screen from the start; prints the kept set, the screen's log, and the generator's
    own first and second sets."""
    from kejia_arm.control.pick_task import pick_scene, with_unmodelled

    sc = _scenario(scene, seed, n, room)
    modelled, name = pick_scene(sc)
    info: dict[str, Any] = {}
    sim, extra = with_unmodelled(sc, modelled, name, info)
    assert sim.obstacles[len(modelled.obstacles):] == extra
    first, second = _drawn(scene, seed, n, 1)[3], _drawn(scene, seed, n, 2)[3]
    print(json.dumps({"kept": _positions(extra), "first": _positions(first), "second": _positions(second), **info}))


def _fresh(call: str) -> dict[str, Any]:
    code = f"from tests.control.test_unmodelled_screen import *; {call}"
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(("scene", "seed", "n"), [("cluttered_table", 35, 6)])
def test_a_set_that_plans_but_whose_pick_fails_or_touches_is_drawn_again(scene: str, seed: int, n: int) -> None:
    """cluttered_table seed 35 (6 obstacles; no room asked). Its first set plans with it modelled, so the plan-only
    screen kept it; played, the pick touched a drawn obstacle (the plant's contacts) or failed. The screen refuses
    that set for what the plant showed and keeps the generator's second set, whose played pick placed the box
    untouched. (table_pick seed 6, the other case until 12-25, now plays its first set cleanly, since the way to the
    pre-grasp keeps the estimate's margin and the timed curves keep to the checked paths; of table_pick seeds 1-29
    and cluttered_table seeds 1-30 with 6 obstacles none has a first set that plans and then fails or touches.)"""
    old = _fresh(f"play_first_set({scene!r}, {seed}, {n})")
    assert old["planned"], "the old screen would have drawn again: not the case this test is about"
    assert old["status"] != "success" or old["contacts"] > 0, old
    new = _fresh(f"screen({scene!r}, {seed}, {n})")
    assert new["first"] == old["obstacles"]  # the same draw in both interpreters
    assert new["sets"] == 2 and new["played"] == 2, new
    [refused] = new["refused"]
    assert refused["set"] == 1 and refused["why"].startswith("played: "), refused
    if old["status"] != "success":
        assert old["status"] in refused["why"]
    else:
        assert "touched a drawn obstacle" in refused["why"]
    assert new["kept"] == new["second"] != new["first"]
    assert new["played_time"] > 0


def test_a_set_whose_pick_plays_cleanly_is_kept_as_drawn() -> None:
    """table_pick seed 24 (6 obstacles, no room asked): the first set's pick plans and, played, places the box
    untouched; the screen keeps that set, the same obstacles the generator draws first and the plan-only screen
    kept, after one played check; a second fresh interpreter keeps the same set (deterministic in the seed)."""
    a = _fresh("screen('table_pick', 24, 6)")
    assert a["sets"] == 1 and a["refused"] == [] and a["played"] == 1, a
    assert a["kept"] == a["first"] and len(a["kept"]) == 6
    old = _fresh("play_first_set('table_pick', 24, 6)")
    assert old["planned"] and old["status"] == "success" and old["contacts"] == 0, old
    assert old["place_error"] is not None and old["place_error"] <= 0.01
    b = _fresh("screen('table_pick', 24, 6)")
    assert b["kept"] == a["kept"]


def room_kept(scene: str, seed: int, n: int, room: float) -> None:
    """Fresh interpreter: the screen asking ``room``; then the kept set's pick planned again with the set grown (the
    screen's plan: the same calls plan the same path) and the least distance (FCL) from the arm and its fingers (open,
    or closed on the object from the grasp to the release) to the true drawn obstacles over every segment, sampled
    as the dense check samples it (the held object is left out)."""
    from dataclasses import replace

    from kejia_arm.control.pick_task import pick_scene, with_unmodelled
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.grasping.pick_plan import plan_pick
    from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner
    from kejia_arm.planning.world.unmodelled import grown

    sc = _scenario(scene, seed, n, room)
    modelled, name = pick_scene(sc)
    info: dict[str, Any] = {}
    _, extra = with_unmodelled(sc, modelled, name, info)
    roomy = replace(modelled, obstacles=modelled.obstacles + tuple(grown(o, room) for o in extra))
    q0 = np.asarray(modelled.q_start, dtype=float)
    plan = plan_pick(roomy, name, q0, sc.pick_plan_settings())
    only = replace(modelled, obstacles=tuple(extra), objects=())
    cm = CollisionModel(only)
    jp = JointSpacePlanner(cm)
    assert plan.candidate is not None
    fingers, least = plan.finger_open, np.inf
    for seg in plan.segments:  # the fingers as the plan moves them: closed on the object from "close" to "open"
        if seg.gripper_before:
            fingers = plan.candidate.finger_closed if seg.gripper_before == "close" else plan.finger_open
        cm.set_finger_position(fingers)
        for q in jp.densify(seg.path):
            least = min(least, min((p.distance for p in cm.distances(q, include_self=False)), default=np.inf))
    print(json.dumps({"planned": plan.ok, "least": float(least), "first": _positions(_drawn(scene, seed, n, 1)[3]),
                      "kept": _positions(extra), **info}))


def test_a_set_that_leaves_too_little_room_is_drawn_again_and_the_kept_one_leaves_it() -> None:
    """table_pick seed 24 (6 obstacles): its first set plays cleanly when no room is asked (above), but with 10 mm
    asked no grasp's pre-grasp keeps it, so the screen refuses the set for the room and keeps a later one. The kept
    set's plan keeps the room from the true obstacles: the least FCL distance from the arm and its fingers to any
    drawn obstacle over the densely sampled segments is at least 10 mm less the 1 mm a point of the arm may move
    between two samples."""
    r = _fresh("room_kept('table_pick', 24, 6, 0.01)")
    assert r["room"] == 0.01 and r["sets"] >= 2, r
    assert r["refused"][0]["set"] == 1 and r["refused"][0]["why"].startswith("not planned with 10 mm of room"), r
    assert r["kept"] != r["first"]
    assert r["planned"] and r["least"] >= 0.01 - 0.001, r["least"]


def test_no_screen_without_unmodelled_obstacles() -> None:
    from kejia_arm.control.pick_task import pick_scene, with_unmodelled

    sc = _scenario("table_pick", 6, 0)
    modelled, name = pick_scene(sc)
    info: dict[str, Any] = {}
    same, none = with_unmodelled(sc, modelled, name, info)
    assert same is modelled and none == () and info == {}

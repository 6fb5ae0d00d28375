"""The unmodelled obstacles' screen (``control/pick_task.py``: ``with_unmodelled``): a set of drawn obstacles is kept
only if the pick with the set modelled plans and, played in the simulated plant, places the object with no robot
contact with a drawn obstacle.

Each case runs in a fresh interpreter: the plans (and so what the played pick does) come from OMPL's process-wide
generator, which takes the scenario's seed only before its first number. Two fresh interpreters that make the same
calls in the same order plan the same paths, so one interpreter plays the first drawn set as the old plan-only
screen would have kept it, and another runs the screen from the start.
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


def _scenario(scene: str, seed: int, n: int) -> Any:
    from kejia_arm.control.scenario import apply_overrides, default_scenario

    sc = apply_overrides(default_scenario(), [f"scene={scene}"])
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


def screen(scene: str, seed: int, n: int) -> None:
    """Fresh interpreter: the screen from the start; prints the kept set, the screen's log, and the generator's
    own first and second sets."""
    from kejia_arm.control.pick_task import pick_scene, with_unmodelled

    sc = _scenario(scene, seed, n)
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


@pytest.mark.parametrize(("scene", "seed", "n"), [("table_pick", 24, 6), ("cluttered_table", 35, 6)])
def test_a_set_that_plans_but_whose_pick_fails_or_touches_is_drawn_again(scene: str, seed: int, n: int) -> None:
    """table_pick seed 24 and cluttered_table seed 35 (6 obstacles each, the count bench pick draws for them:
    table 24's own, cluttered 35's 7 with one fewer, no set of 7 being drawn at all). Their first set plans with it
    modelled, so the plan-only screen kept it; played, table 24's pick did not lift the box and cluttered 35's
    touched a drawn obstacle (the plant's contacts). The screen refuses that set for what the plant showed and
    keeps the generator's second set, whose played pick placed the box untouched."""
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
    """table_pick seed 6 (6 obstacles): the first set's pick plans and, played, places the box untouched; the screen
    keeps that set, the same obstacles the generator draws first and the plan-only screen kept, after one played
    check; a second fresh interpreter keeps the same set (deterministic in the seed)."""
    a = _fresh("screen('table_pick', 6, 6)")
    assert a["sets"] == 1 and a["refused"] == [] and a["played"] == 1, a
    assert a["kept"] == a["first"] and len(a["kept"]) == 6
    old = _fresh("play_first_set('table_pick', 6, 6)")
    assert old["planned"] and old["status"] == "success" and old["contacts"] == 0, old
    assert old["place_error"] is not None and old["place_error"] <= 0.01
    b = _fresh("screen('table_pick', 6, 6)")
    assert b["kept"] == a["kept"]


def test_no_screen_without_unmodelled_obstacles() -> None:
    from kejia_arm.control.pick_task import pick_scene, with_unmodelled

    sc = _scenario("table_pick", 6, 0)
    modelled, name = pick_scene(sc)
    info: dict[str, Any] = {}
    same, none = with_unmodelled(sc, modelled, name, info)
    assert same is modelled and none == () and info == {}

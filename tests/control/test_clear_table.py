"""The clear-the-table task on the simulated station: its recovery paths, each injected deterministically.

One task runs on table_pick with a third object out of reach, and two faults injected by moving objects in the
plant between stages: red_box is taken out of the open fingers after its first approach (the fingers then close
on nothing: a missed grasp), and blue_can is nudged 2 cm right after the first look. Each test checks one path.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from kejia_arm.control import clear_table as ct
from kejia_arm.control.scenario import default_scenario
from kejia_arm.planning.grasping.task_scenes import graspable_among
from kejia_arm.planning.world.scene import Box, GraspableObject, load_scene, pose

#: where red_box may be put when its grasp is made to miss: spots of table_pick's front region that the head
#: camera sees past the arm at its start pose (the one farthest from the arm among those graspable is taken)
MISS_SPOTS = tuple((x, y) for x in (0.16, 0.19, 0.22) for y in (-0.03, 0.0, 0.09, 0.11))
NUDGE = np.array([-0.02, 0.0, 0.0])


def _segment_distance(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> float:
    t = float(np.clip(np.dot(p - a, b - a) / max(float(np.dot(b - a, b - a)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * (b - a))))


def _arm_distance(X_WT: np.ndarray, p: np.ndarray) -> float:
    """Distance in xy of ``p`` from the arm: the hand (from 15 cm behind the tool point to 3 cm ahead of it, along
    the approach) and the line from the mount's axis to the tool point."""
    z = X_WT[:2, 2] / max(float(np.linalg.norm(X_WT[:2, 2])), 1e-9)
    hand = _segment_distance(X_WT[:2, 3] - 0.15 * z, X_WT[:2, 3] + 0.03 * z, p)
    return min(hand, _segment_distance(np.zeros(2), X_WT[:2, 3], p))


def _take_out_of_the_fingers(run: ct.TaskRun, rec: ct.ObjectRecord | None) -> None:
    if rec is None or rec.name != "red_box" or rec.attempts != 0:
        return
    assert run.plan is not None and run.plan.candidate is not None
    X_WT = np.asarray(run.plan.candidate.X_WT)
    X = run.plant_pose("red_box")
    others = tuple(replace(o, X_WO=run.plant_pose(o.name)) for o in run.scene.objects if o.name != "red_box")
    red = run.scene.object("red_box")

    def moved(s: tuple[float, float]) -> Any:
        return replace(red, X_WO=pose((s[0], s[1], X[2, 3]), (0.0, 0.0, 0.3)))

    spots = [s for s in MISS_SPOTS if graspable_among(run.scene, moved(s), others, run.scenario.arm_params())]
    spot = max(spots, key=lambda s: _arm_distance(X_WT, np.array(s)))
    run.move_object("red_box", moved(spot).X_WO)


def _nudge(run: ct.TaskRun, rec: ct.ObjectRecord | None) -> None:
    X = run.plant_pose("blue_can").copy()
    X[:3, 3] += NUDGE
    run.move_object("blue_can", X)


@pytest.fixture(scope="module")
def task() -> dict[str, Any]:
    sc = default_scenario()
    sc.scene = "table_pick"
    scene = load_scene("table_pick")
    far = GraspableObject(
        "green_box",
        Box((0.04, 0.05, 0.08)),
        pose((0.42, 0.0, 0.36)),
        0.1,
        pose((0.42, -0.08, 0.36)),
        (0.15, 0.70, 0.20, 1.0),
    )
    scene = replace(scene, objects=(*scene.objects, far))
    start = {o.name: o.X_WO.copy() for o in scene.objects}
    result = ct.run_task(sc, scene=scene, hooks={"approach": _take_out_of_the_fingers, "look": _nudge})
    return {"result": result, "by_name": {r.name: r for r in result.objects}, "start": start}


def test_missed_grasp_is_retried_after_looking_again_and_succeeds(task: dict[str, Any]) -> None:
    red = task["by_name"]["red_box"]
    assert red.attempts == 2, red.notes
    assert any("missed grasp" in n and "closed on nothing" in n for n in red.notes), red.notes
    assert any("re-estimated" in n for n in red.notes), red.notes  # seen where it was put
    assert red.status == ct.ObjectStatus.PLACED, (red.reason, red.notes)
    assert red.placement_error <= 0.01


def test_nudged_object_is_re_estimated_and_placed(task: dict[str, Any]) -> None:
    blue = task["by_name"]["blue_can"]
    assert any("moved 20 mm" in n and "re-estimated" in n for n in blue.notes), blue.notes
    assert blue.status == ct.ObjectStatus.PLACED, (blue.reason, blue.notes)
    assert blue.placement_error <= 0.01


def test_unreachable_object_is_skipped_with_its_reason_and_the_rest_placed(task: dict[str, Any]) -> None:
    r = task["result"]
    green = task["by_name"]["green_box"]
    assert green.status == ct.ObjectStatus.SKIPPED
    assert green.reason.startswith("unreachable: no grasp has an in-limit IK solution"), green.reason
    assert r.count(ct.ObjectStatus.PLACED) == 2 and not r.fault
    assert r.left_off == [] and r.unreported == []
    d = r.as_dict()
    assert [o["name"] for o in d["objects"]] == ["red_box", "blue_can", "green_box"]
    assert {"name", "status", "reason", "placement_error", "time"} <= set(d["objects"][0])


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--set", "task.clear.place=box"], "field 'task.clear.place': must be bin, target or empty"),
        (["--set", "task.clear.objects=7"], "field 'task.clear.objects': must be in [0, 6]"),
        (["--set", "task.clear.lift_height=0.5"], "field 'task.clear.lift_height': must be in [0.05, 0.2] m"),
        (["--set", "task.clear.grasp_opening_tolerance=-1"], "task.clear.grasp_opening_tolerance"),
        (["--set", "scene=cluttered_table", "--set", "task.clear.place=bin"], "has no bin"),
        (["--set", "scene=no_such_scene"], "no such scene file"),
    ],
)
def test_bad_task_input_is_one_line_and_exit_1(argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    from kejia_arm.cli import main

    assert main(["task", *argv, "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


def test_task_stages_in_a_scenario_are_checked() -> None:
    from kejia_arm.control.scenario import load_scenario
    from kejia_arm.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"task.clear.stages\[1\].*unknown stage 'wave'"):
        load_scenario(text="task:\n  clear:\n    stages: [plan, wave]\n")
    with pytest.raises(ScenarioError, match="must name each stage once, in the order"):
        load_scenario(text="task:\n  clear:\n    stages: [plan, look_again]\n")
    with pytest.raises(ScenarioError, match="needs the plan stage"):
        load_scenario(text="task:\n  clear:\n    stages: [look_again]\n")
    sc = load_scenario(text="task:\n  clear:\n    stages: [look_again, plan, approach, grasp, lift, transport]\n")
    assert sc.task.clear.stages[-1] == "transport"


def _knock_off_after_the_last(run: ct.TaskRun, rec: ct.ObjectRecord | None) -> None:
    """Once every object is done (``order`` found none): red_box onto the floor beside the table, and blue_can back
    to where it stood at the start (on the table, in view, 1 cm or more from its target)."""
    if rec is not None or not all(r.status == ct.ObjectStatus.PLACED for r in run.records.values()):
        return
    X = run.plant_pose("red_box").copy()
    X[:3, 3] = (0.30, 0.75, 0.04)  # the table spans y -0.40..0.40 with its top at z 0.32: this is the floor
    run.move_object("red_box", X)
    run.move_object("blue_can", run.scene.object("blue_can").X_WO)


@pytest.fixture(scope="module")
def knocked() -> dict[str, Any]:
    sc = default_scenario()
    sc.scene = "table_pick"
    scene = load_scene("table_pick")
    result = ct.run_task(sc, scene=scene, hooks={"order": _knock_off_after_the_last})
    return {"result": result, "by_name": {r.name: r for r in result.objects}, "scene": scene}


def test_an_object_knocked_off_after_its_place_is_reported_by_the_final_look(knocked: dict[str, Any]) -> None:
    r, red = knocked["result"], knocked["by_name"]["red_box"]
    # seen on the floor, 0.9 m from its target (or, hidden there, not seen where the camera had seen it placed)
    assert red.seen_at_end.startswith(("seen at the end", "not seen at the end where it was placed")), red.notes
    assert red.task_says.endswith("then fail: " + red.seen_at_end) and red.reason == red.seen_at_end
    assert red.status == ct.ObjectStatus.FAILED
    assert "red_box" in r.left_off and r.unreported == [], (r.left_off, r.unreported)


def test_an_object_moved_after_its_place_is_reported_where_it_was_seen(knocked: dict[str, Any]) -> None:
    blue, start = knocked["by_name"]["blue_can"], knocked["scene"].object("blue_can")
    moved = float(np.linalg.norm(start.X_WO[:3, 3] - start.X_WO_place[:3, 3]))
    assert blue.seen_at_end.startswith("seen at the end"), blue.notes
    seen_mm = float(blue.seen_at_end.split()[4])
    assert abs(seen_mm - moved * 1000) <= 8.0, (seen_mm, moved)  # the estimate's error, about MOVED
    assert blue.status == ct.ObjectStatus.FAILED and "blue_can" not in knocked["result"].left_off

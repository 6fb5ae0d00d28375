"""The task's order: what blocks what at place targets, and whether some order moves every object."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from kejia_arm.planning.grasping.grasps import PRE_GRASPS, grasp_candidates
from kejia_arm.planning.grasping.task_order import blocked_by_placing, order_score, target_free
from kejia_arm.planning.grasping.task_scenes import free_grasps, order_exists
from kejia_arm.planning.world.scene import Scene, load_scene, pose
from kejia_arm.system.kinematics.dh import nominal

#: m between the box's and the can's centres when one is set beside the other: their footprint circles 1 cm apart,
#: where the box has no free grasp (checked in each test)
BESIDE = 0.028 + 0.025 + 0.01
P_BOX, P_CAN = (0.20, 0.02), (0.20, 0.16)
#: the box's target beside the can's start (to the can's front right, 45 deg)
BOX_BY_CAN = (P_CAN[0] + BESIDE * math.sqrt(0.5), P_CAN[1] - BESIDE * math.sqrt(0.5))


def _scene(box_target: tuple[float, float], can_target: tuple[float, float]) -> Scene:
    """table_pick's box and can at P_BOX, P_CAN, with the given targets (xy; the heights of their starts)."""
    base = load_scene("table_pick")
    box, can = base.object("red_box"), base.object("blue_can")
    zb, zc = float(box.X_WO[2, 3]), float(can.X_WO[2, 3])
    return replace(
        base,
        objects=(
            replace(box, X_WO=pose((*P_BOX, zb)), X_WO_place=pose((*box_target, zb))),
            replace(can, X_WO=pose((*P_CAN, zc)), X_WO_place=pose((*can_target, zc))),
        ),
    )


def _free(scene: Scene, name: str, X: np.ndarray | None = None) -> int:
    """Free grasps of ``name`` in ``scene`` (moved to ``X`` if given), with every pre-grasp, counted to 100."""
    if X is not None:
        scene = replace(scene, objects=tuple(replace(o, X_WO=X) if o.name == name else o for o in scene.objects))
    cands = grasp_candidates(scene, name, params=nominal(), q_ref=scene.q_start, pre_grasps=PRE_GRASPS)[0]
    return free_grasps(scene, nominal(), cands, 100)


def test_a_target_beside_a_neighbour_waits_for_it_and_the_neighbour_goes_first() -> None:
    # the box's target beside the can's start; the can's target far from both
    s = _scene(BOX_BY_CAN, (0.14, -0.10))
    box, can = s.object("red_box"), s.object("blue_can")
    q = np.asarray(s.q_start)
    assert _free(s, "red_box") > 0 and _free(s, "blue_can") > 0  # both graspable where they stand
    assert _free(s, "red_box", box.X_WO_place) == 0  # the box at its target, beside the can: no free grasp
    assert not target_free(s, "red_box", box.X_WO_place, nominal(), q)
    assert target_free(s, "blue_can", can.X_WO_place, nominal(), q)
    without_box = replace(s, objects=(box,))
    assert _free(without_box, "red_box", box.X_WO_place) > 0  # the target alone is fine: only the can blocks it
    score_box, why_box = order_score(s, "red_box", nominal(), q, waiting=["red_box", "blue_can"])
    score_can, why_can = order_score(s, "blue_can", nominal(), q, waiting=["red_box", "blue_can"])
    assert score_can > score_box, (why_can, why_box)
    assert "its target has no free grasp now" in why_box and "target" not in why_can
    assert order_exists(s, nominal())


def test_placing_an_object_beside_another_blocks_it() -> None:
    # the can's target 1 cm beside the box's start: placing the can first leaves the box no free grasp
    s = _scene((0.14, -0.10), (P_BOX[0], P_BOX[1] + BESIDE))
    q = np.asarray(s.q_start)
    can = s.object("blue_can")
    moved = replace(s, objects=tuple(replace(o, X_WO=can.X_WO_place) if o is can else o for o in s.objects))
    assert _free(s, "red_box") > 0 and _free(moved, "red_box") == 0
    assert blocked_by_placing(s, "blue_can", can.X_WO_place, ["red_box", "blue_can"], nominal(), q) == ["red_box"]
    assert blocked_by_placing(s, "red_box", s.object("red_box").X_WO_place, ["blue_can"], nominal(), q) == []
    _, why = order_score(s, "blue_can", nominal(), q, waiting=["red_box", "blue_can"])
    assert "placing it would block red_box" in why
    assert order_exists(s, nominal())  # the box first, then the can


def test_two_targets_each_beside_the_others_start_have_no_order() -> None:
    s = _scene(BOX_BY_CAN, (P_BOX[0], P_BOX[1] + BESIDE))
    assert _free(s, "red_box", s.object("red_box").X_WO_place) == 0  # the box cannot go first
    can_first = replace(
        s, objects=tuple(replace(o, X_WO=o.X_WO_place) if o.name == "blue_can" else o for o in s.objects)
    )
    assert _free(can_first, "red_box") == 0  # nor after the can
    assert not order_exists(s, nominal())

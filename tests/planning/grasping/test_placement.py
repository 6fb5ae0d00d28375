"""Where a pick puts things: the placed object grown for the return, the place poses at the target."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kejia_arm.planning.grasping.placement import PLACE_YAWS_DEG, footprint_radius, inflated, others_grown, place_poses
from kejia_arm.planning.world.scene import load_scene


def test_inflated_object_for_the_return() -> None:
    scene = load_scene("cluttered_table")
    g = inflated(scene, "red_box", 0.006)
    assert g.object("red_box").shape.size == pytest.approx((0.052, 0.052, 0.092))
    np.testing.assert_array_equal(g.object("red_box").X_WO, scene.object("red_box").X_WO)
    assert g.object("blue_can") == scene.object("blue_can")
    c = inflated(scene, "blue_can", 0.006).object("blue_can").shape
    assert (c.radius, c.length) == pytest.approx((0.031, 0.112))


def test_others_grown_for_the_task_plan() -> None:
    """Every object but the one picked grown on every side, each where it stood; the picked one kept, its target
    replaced; the margin 0 leaves the scene as it was."""
    scene = load_scene("table_pick")
    X_place = scene.object("red_box").X_WO_place.copy()
    X_place[:2, 3] += (0.01, -0.02)
    g = others_grown(scene, "red_box", 0.006, X_place)
    red, can, can0 = g.object("red_box"), g.object("blue_can"), scene.object("blue_can")
    assert red.shape == scene.object("red_box").shape
    np.testing.assert_array_equal(red.X_WO_place, X_place)
    assert (can.shape.radius - can0.shape.radius, can.shape.length - can0.shape.length) == pytest.approx((0.006, 0.012))
    np.testing.assert_array_equal(can.X_WO, can0.X_WO)
    assert [o.name for o in g.objects] == [o.name for o in scene.objects]
    assert others_grown(scene, "red_box", 0.0, X_place).object("blue_can").shape == can0.shape


def test_place_poses_turn_about_the_vertical_and_keep_the_centre() -> None:
    """The target's own yaw first, then (a square box) +-90 and 180 deg, then PLACE_YAWS_DEG, each once."""
    obj = load_scene("table_pick").object("red_box")
    poses = place_poses(obj)
    yaw0 = math.atan2(obj.X_WO_place[1, 0], obj.X_WO_place[0, 0])
    yaws = [math.degrees(math.atan2(P[1, 0], P[0, 0]) - yaw0) for P in poses]
    yaws = [round((y + 180.0) % 360.0 - 180.0, 6) for y in yaws]
    assert yaws[0] == 0.0 and yaws[1:4] == [90.0, -90.0, -180.0]
    assert len(set(yaws)) == len(yaws) == 1 + len(set(PLACE_YAWS_DEG) | {90, -90, 180})
    for P in poses:
        np.testing.assert_allclose(P[:3, 3], obj.X_WO_place[:3, 3])
        np.testing.assert_allclose(P[:3, 2], obj.X_WO_place[:3, 2], atol=1e-12)


def test_footprint_radius_is_the_upright_footprint() -> None:
    scene = load_scene("cluttered_table")
    box, can = scene.object("red_box").shape, scene.object("blue_can").shape
    assert footprint_radius(box) == pytest.approx(0.5 * math.hypot(box.size[0], box.size[1]))
    assert footprint_radius(can) == pytest.approx(can.radius)

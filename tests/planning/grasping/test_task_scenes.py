"""The task's scenes: the bin read from its obstacles, in-bin judgement, bin targets, the seeded generator."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from kejia_arm.errors import InputError
from kejia_arm.planning.grasping.placement import footprint_radius
from kejia_arm.planning.grasping.task_scenes import (
    BIN_OBJECT_GAP,
    COUNT_RANGE,
    MIN_FREE_GRASPS,
    bin_targets,
    find_bin,
    generate_scene,
    graspable_alone,
    graspable_among,
    in_bin,
    order_exists,
)
from kejia_arm.planning.perception.object_pose import COLOR_TOLERANCE, chromaticity
from kejia_arm.planning.world.scene import Box, load_scene, pose
from kejia_arm.system.kinematics.dh import nominal


def test_the_bin_scene_has_a_bin_and_the_tables_do_not() -> None:
    b = find_bin(load_scene("table_bin"))
    assert b is not None
    assert b.half == pytest.approx((0.11, 0.14)) and b.floor_z == pytest.approx(0.326)
    assert b.wall_height == pytest.approx(0.035)
    assert find_bin(load_scene("cluttered_table")) is None


def test_in_bin_needs_the_footprint_inside_the_walls_upright_on_the_floor() -> None:
    scene = load_scene("table_bin")
    b = find_bin(scene)
    assert b is not None
    box = scene.object("red_box")
    z = b.floor_z + 0.04
    assert in_bin(b, box, pose((0.17, -0.16, z)))[0]
    ok, why = in_bin(b, box, pose((0.17 + 0.11 - 0.01, -0.16, z)))  # 1 cm from the far wall, 2 cm wide
    assert not ok and "beyond the bin's inner walls" in why
    ok, why = in_bin(b, box, pose((0.17, -0.16, z + 0.02)))
    assert not ok and "off the bin's floor" in why
    ok, why = in_bin(b, box, pose((0.17, -0.16, b.floor_z + 0.02), (math.pi / 2, 0, 0)))
    assert not ok and "not upright" in why


def test_bin_targets_keep_off_the_walls_and_what_is_in_the_bin() -> None:
    scene = load_scene("table_bin")
    b = find_bin(scene)
    assert b is not None
    can = scene.object("blue_can")
    first = bin_targets(b, can, [], limit=50)
    assert first and all(in_bin(b, can, X)[0] for X in first)
    taken = [(first[0][:2, 3], 0.03)]
    second = bin_targets(b, can, taken, limit=50)
    assert second
    r = footprint_radius(can.shape)
    for X in second:
        assert np.linalg.norm(X[:2, 3] - taken[0][0]) >= 0.03 + r + BIN_OBJECT_GAP - 1e-9


@pytest.mark.parametrize(
    ("scene_name", "n", "seed", "lying"),
    [("table_bin", 6, 3, True), ("table_bin", 4, 2, False), ("cluttered_table", 3, 1, True)],
)
def test_generated_objects_are_apart_distinct_and_each_graspable_among_the_others(
    scene_name: str, n: int, seed: int, lying: bool
) -> None:
    base = load_scene(scene_name)
    g = generate_scene(base, n, seed, nominal(), lying=lying)
    assert len(g.objects) == n and g.obstacles == base.obstacles
    lying_boxes = [
        o
        for o in g.objects
        if o.name.endswith("_lying") and isinstance(o.shape, Box) and o.shape.size[2] < o.shape.size[0]
    ]
    assert len(lying_boxes) == (1 if lying else 0)
    kinds = {o.shape.kind for o in g.objects}
    assert kinds <= {"box", "cylinder"}  # drawn at random from both (not every scene has both)
    assert not lying or g.objects[0] in lying_boxes
    for i, a in enumerate(g.objects):
        others = tuple(o for o in g.objects if o is not a)
        assert graspable_among(g, a, others, nominal(), MIN_FREE_GRASPS)
        for b in g.objects[i + 1 :]:
            gap = np.linalg.norm(a.X_WO[:2, 3] - b.X_WO[:2, 3]) - footprint_radius(a.shape) - footprint_radius(b.shape)
            assert gap > 0
            assert np.linalg.norm(chromaticity(a.color) - chromaticity(b.color)) > 2 * COLOR_TOLERANCE
    if find_bin(base) is None:  # each object has its own target, free of every start, and some order moves all
        assert order_exists(g, nominal())
        for a in g.objects:
            assert graspable_alone(g, replace(a, X_WO=a.X_WO_place), nominal())
            for b in g.objects:
                gap = np.linalg.norm(a.X_WO_place[:2, 3] - b.X_WO[:2, 3]) - 2 * max(
                    footprint_radius(a.shape), footprint_radius(b.shape)
                )
                assert gap > -0.03 or a is b
    again = generate_scene(base, n, seed, nominal(), lying=lying)
    assert [o.X_WO.tolist() for o in again.objects] == [o.X_WO.tolist() for o in g.objects]


def test_object_count_out_of_range_is_refused() -> None:
    with pytest.raises(InputError, match="1..6 objects"):
        generate_scene(load_scene("table_bin"), COUNT_RANGE[1] + 1, 0, nominal())

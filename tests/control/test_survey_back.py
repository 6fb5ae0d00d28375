"""The way back along the survey path (:func:`~kejia_arm.control.pick_task.back_to_free`): where the world seen from
the survey pose puts an obstacle into the arm standing there, the pick starts from the last pose of the path that is
free, reached by the legs of the path reversed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kejia_arm.control.pick_task import back_to_free
from kejia_arm.control.world_view import arm_shapes
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.world.scene import Box, Obstacle, load_scene

FINGER = 0.03


def _path(rng: np.random.Generator, scene, legs: int) -> np.ndarray:
    """A seeded survey path: ``legs`` + 1 in-limit poses free in ``scene``, the first the scene's start."""
    cm = CollisionModel(scene)
    cm.set_finger_position(FINGER)
    lo, hi = cm.params.limits.lower, cm.params.limits.upper
    P = [np.asarray(scene.q_start, dtype=float)]
    while len(P) < legs + 1:
        q = np.clip(P[-1] + rng.uniform(-0.4, 0.4, 6), lo, hi)
        if cm.is_valid(q):
            P.append(q)
    return np.array(P)


def _block(scene, q: np.ndarray, k: int):
    """``scene`` with a 1 cm cube at the centre of the arm's ``k``-th collision shape at ``q``."""
    X = arm_shapes(scene, q, FINGER)[k][1]
    return dataclasses.replace(scene, obstacles=(*scene.obstacles, Obstacle("seen_close", Box((0.01, 0.01, 0.01)),
                                                                            np.asarray(X))))


@pytest.mark.parametrize("seed", range(200))
def test_the_pick_starts_from_the_last_free_pose_of_the_survey_path(seed: int) -> None:
    """Seeded paths of 1-4 legs on table_pick, cubes put into the arm at some of the path's last poses: the legs
    back are the path's own legs reversed (exactly), from its end to the last pose free in the scene, and each
    pose in between is in collision; nothing where the end is free or every pose is blocked."""
    rng = np.random.default_rng(seed)
    base = load_scene("table_pick")
    legs = int(rng.integers(1, 5))
    P = _path(rng, base, legs)
    n_shapes = len(arm_shapes(base, P[0], FINGER))
    # the last `blocked` poses get a cube (one time in ten every pose)
    blocked = legs + 1 if rng.random() < 0.1 else int(rng.integers(0, legs + 1))
    scene = base
    for q in P[len(P) - blocked:]:
        scene = _block(scene, q, int(rng.integers(3, n_shapes)))
    cm = CollisionModel(scene)
    cm.set_finger_position(FINGER)
    hit = [bool(cm.in_collision(q)) for q in P]
    back = back_to_free(scene, P, FINGER)
    if not hit[-1] or all(hit):
        assert back == []
        return
    last_free = max(k for k in range(len(P)) if not hit[k])
    assert len(back) == len(P) - 1 - last_free
    for j, seg in enumerate(back):
        k = len(P) - 2 - j  # the forward leg P[k] -> P[k + 1], reversed
        np.testing.assert_array_equal(seg.path, P[[k + 1, k]])
        assert seg.name == f"survey_back_{j + 1}"
    assert all(hit[k] for k in range(last_free + 1, len(P)))
    np.testing.assert_array_equal(back[-1].path[-1], P[last_free])

"""The broad phase of a scene: a bounding sphere per obstacle, made in one pass of the scene, and the
obstacles that come near a ball.

A planning call asks "which obstacles could touch this?" several times (the collision model for the
arm's reach, the grasp planner for the object's neighbourhood): :func:`obstacle_spheres` makes the
spheres once per obstacle tuple (kept while the tuple is among the last few asked about; a scene moved
by ``Scene.with_object_pose`` shares its obstacles), so that obstacles far away cost one array
comparison per call instead of a Python loop with geometry per obstacle. Each sphere is the obstacle's
``bound``, made when the obstacle is: centred on its frame origin with
:func:`~kejia_arm.planning.world.scene.bounding_radius` (widened here by :data:`SLACK`): an obstacle
whose sphere is farther than ``r`` from a point has no point within ``r`` of it.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.planning.world.obstacle_blocks import Obstacles
from kejia_arm.planning.world.scene import Obstacle, Scene

#: Added to every bounding radius (m), so that rounding in the vectorised norms cannot make a sphere
#: smaller than its shape.
SLACK = 1e-9

_SPHERES: dict[int, tuple[tuple[Obstacle, ...] | Obstacles, NDArray[np.float64], NDArray[np.float64]]] = {}
_KEEP = 16


def obstacle_spheres(scene: Scene) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centres (E, 3) in W and radii (E,) m of spheres containing the scene's obstacles, in their order."""
    obs = scene.obstacles
    hit = _SPHERES.get(id(obs))
    if hit is not None and hit[0] is obs:
        return hit[1], hit[2]
    E = len(obs)
    if E == 0:
        return np.zeros((0, 3)), np.zeros(0)
    if isinstance(obs, Obstacles):  # singles' bounds and box blocks' from their arrays, no obstacle made
        rows = obs.bounds()
    else:  # each obstacle's bound is made with it (Obstacle.bound): one pass that reads four numbers an obstacle
        rows = np.fromiter(itertools.chain.from_iterable([o.bound for o in obs]), np.float64, count=4 * E).reshape(E, 4)
    centres = rows[:, :3].copy()
    radii = rows[:, 3].copy()
    radii += SLACK
    if len(_SPHERES) >= _KEEP:
        _SPHERES.pop(next(iter(_SPHERES)))
    _SPHERES[id(obs)] = (obs, centres, radii)  # the tuple kept: its id stays its own while cached
    return centres, radii


def obstacles_near(scene: Scene, p_W: ArrayLike, radius: float) -> list[int]:
    """Indices (in ``scene.obstacles``' order) of the obstacles whose bounding sphere comes within ``radius`` m
    of the point ``p_W``; every obstacle with a point that near is among them."""
    centres, radii = obstacle_spheres(scene)
    if centres.shape[0] == 0:
        return []
    d = np.linalg.norm(centres - np.asarray(p_W, dtype=float).reshape(1, 3), axis=1)
    return np.flatnonzero(d - radii <= radius).tolist()

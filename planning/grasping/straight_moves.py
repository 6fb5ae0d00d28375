"""Straight tool moves of a pick and their collision checks.

A straight move is a few closed-form IK waypoints on the straight line between two tool poses
(:func:`straight_line`, the orientation slerped, each waypoint on the IK branch nearest the one
before). :func:`raised_line` moves the tool straight up or down between a low pose and one
``up`` higher, trying the tilt changes of :data:`LIFT_TILTS` until one path passes a given check.
:func:`path_free` checks a joint path densely (at most :data:`CHECK_STEP` per joint between two
checks) against an FCL :class:`~kejia_arm.planning.collision.collision_model.CollisionModel`.

Frames: W world, B the arm's mount, T tool; ``X_BW`` maps world poses into the mount's frame, where
the IK works. Angles rad, lengths m.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.system.kinematics.dh import DHParameters
from kejia_arm.system.kinematics.numeric_ik import ik_any

#: largest joint step (rad, any joint) between two collision checks along a path
CHECK_STEP = math.radians(0.5)
#: IK waypoints of a straight move, its two ends included
STRAIGHT_WAYPOINTS = 4
#: largest joint jump (rad) between two waypoints of a straight move that is still one IK branch
MAX_WAYPOINT_JUMP = math.radians(30)
#: tilt changes (rad, about the tool's clamp axis y_T) tried for a raised pose: lifting straight up at
#: a fixed orientation soon meets joint 2's limit on this arm
LIFT_TILTS = tuple(math.radians(a) for a in (0, -10, 10, -20, 20, -30, 30, -40, 40))


def dense_path(path: NDArray[np.float64]) -> NDArray[np.float64]:
    """``path`` (k, 6) with points inserted so that no joint moves more than :data:`CHECK_STEP` between two."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(math.ceil(np.abs(b - a).max() / CHECK_STEP)))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(out)


def path_free(cm: CollisionModel, path: NDArray[np.float64]) -> bool:
    """Whether every point of the densified ``path`` is free of collision in ``cm``."""
    return not bool(np.any(cm.in_collision_batch(dense_path(path), stop_at_first=True)))


def ik_near(params: DHParameters, X_BT: NDArray[np.float64], q_near: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The in-limit IK solution of the tool pose ``X_BT`` nearest ``q_near``, or None."""
    r = ik_any(params, X_BT, q_near)
    return r.solutions[0] if r.solutions.shape[0] else None


def tool_line(X_a: NDArray[np.float64], X_b: NDArray[np.float64], s: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """Poses (4x4) at the fractions ``s`` of the straight line X_a -> X_b: the position interpolated
    linearly, the orientation by slerp along the shorter arc (Eigen's, through pydrake:
    scipy.spatial.transform would import all of scipy.spatial into the pick); ``X_b`` itself at s = 1."""
    from pydrake.math import RotationMatrix

    quat_a, quat_b = RotationMatrix(X_a[:3, :3]).ToQuaternion(), RotationMatrix(X_b[:3, :3]).ToQuaternion()
    out = []
    for f in np.asarray(s, dtype=float):
        if f == 1.0:
            out.append(np.array(X_b, dtype=float))
            continue
        X = np.eye(4)
        X[:3, :3] = RotationMatrix(quat_a.slerp(float(f), quat_b)).matrix()
        X[:3, 3] = (1 - f) * X_a[:3, 3] + f * X_b[:3, 3]
        out.append(X)
    return out


def straight_line(
    params: DHParameters,
    X_BW: NDArray[np.float64],
    X_a: NDArray[np.float64],
    X_b: NDArray[np.float64],
    q_a: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    """IK waypoints on the straight tool line X_a → X_b (world poses, orientation slerped), starting at
    ``q_a`` and branch-continuous from it; None where a waypoint has no IK or jumps to another branch."""
    qs = [q_a]
    for X in tool_line(X_a, X_b, np.linspace(0, 1, STRAIGHT_WAYPOINTS)[1:]):
        q = ik_near(params, X_BW @ X, qs[-1])
        if q is None or np.abs(q - qs[-1]).max() > MAX_WAYPOINT_JUMP:
            return None
        qs.append(q)
    return np.array(qs)


def tilted(X: NDArray[np.float64], up: float, d: float) -> NDArray[np.float64]:
    """X raised by ``up`` (m, world z) and turned by ``d`` (rad) about its own y axis."""
    c, s_ = math.cos(d), math.sin(d)
    R = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
    out = X.copy()
    out[:3, :3] = X[:3, :3] @ R
    out[2, 3] += up
    return out


def raised_line(
    params: DHParameters,
    X_BW: NDArray[np.float64],
    X_low: NDArray[np.float64],
    up: float,
    q_ref: NDArray[np.float64],
    *,
    start_fixed: bool,
    valid: Callable[[NDArray[np.float64]], bool] | None = None,
) -> NDArray[np.float64] | None:
    """Joint path between the low pose and a pose ``up`` higher (the tilt changes of :data:`LIFT_TILTS` tried).

    ``start_fixed``: the path starts at the low pose (a lift, branch from ``q_ref``); else it
    ends there (a set-down) and starts at the raised pose nearest ``q_ref``. ``valid``: a
    check of the whole path (e.g. collision-free); the first tilt whose path passes is taken.
    """
    for d in LIFT_TILTS:
        X_high = tilted(X_low, up, d)
        if start_fixed:
            path = straight_line(params, X_BW, X_low, X_high, q_ref)
        else:
            q_high = ik_near(params, X_BW @ X_high, q_ref)
            path = None if q_high is None else straight_line(params, X_BW, X_high, X_low, q_high)
        if path is not None and (valid is None or valid(path)):
            return path
    return None


def thin_path(path: NDArray[np.float64], n: int = STRAIGHT_WAYPOINTS) -> NDArray[np.float64]:
    """``n`` evenly spaced waypoints of a dense straight-move path (its ends kept), for timing."""
    path = np.asarray(path, dtype=float)
    if len(path) <= n:
        return path
    return path[np.round(np.linspace(0, len(path) - 1, n)).astype(int)]

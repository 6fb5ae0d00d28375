"""The order of the clear-the-table task: which object to pick next, from the scene as the camera saw it.

:func:`order_score` rates one object (higher first), from three things:

* **reachability and room**: the grasp candidates, with every pre-grasp the plan tries, whose grasp and pre-grasp
  configurations are in limits and free of collision among everything seen
  (:func:`~kejia_arm.planning.grasping.task_scenes.free_grasps`, at most :data:`FREE_COUNTED` counted), and the
  gap between the object's footprint circle and the nearest other object's (room for the fingers);
* **into a bin**, the larger objects first, while the bin has room;
* **what blocks what**, at place targets on the tables (no bin): an object whose target, with the others where they
  stand now, leaves it no free grasp (:func:`target_free`: its set-down and release would meet a neighbour) waits
  for them; an object that, set down at its target, would leave another object still to be picked no free grasp
  (:func:`blocked_by_placing`) goes after that one.

Frames: W world, O object. Lengths m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.planning.grasping.grasps import PRE_GRASPS, GraspCandidate, grasp_candidates
from kejia_arm.planning.grasping.placement import footprint_radius
from kejia_arm.planning.grasping.task_scenes import free_grasps
from kejia_arm.planning.world.scene import Scene

#: free grasps counted at most per object
FREE_COUNTED = 20
#: m of clearance to the nearest object beyond which more does not score
CLEARANCE_CAP = 0.05
#: score taken off an object none of whose grasps is free with any of its pre-grasps (tried after the others)
BLOCKED_PENALTY = 10.0
#: score taken off an object whose target leaves it no free grasp now, and per object its placing would block
WAIT_PENALTY = 3.0


def _moved(scene: Scene, name: str, X_WO: NDArray[np.float64]) -> Scene:
    return replace(scene, objects=tuple(replace(o, X_WO=X_WO) if o.name == name else o for o in scene.objects))


def _candidates(scene: Scene, name: str, params: Any, q_ref: NDArray[np.float64]) -> list[GraspCandidate]:
    """The candidates with every pre-grasp the plan tries (:data:`PRE_GRASPS`)."""
    return grasp_candidates(scene, name, params=params, q_ref=q_ref, pre_grasps=PRE_GRASPS)[0]


def target_free(
    model: Scene, name: str, X_target: NDArray[np.float64], params: Any, q_ref: NDArray[np.float64]
) -> bool:
    """Whether object ``name`` set at ``X_target``, with the other objects of ``model`` where they are, has a grasp
    whose grasp and pre-grasp configurations are free: the release and the retreat from the target need that
    room (the set-down holds the object by the grasp it was picked with)."""
    at = _moved(model, name, np.asarray(X_target, dtype=float))
    cands = _candidates(at, name, params, q_ref)
    return bool(cands) and free_grasps(at, params, cands, 1) >= 1


def blocked_by_placing(
    model: Scene,
    name: str,
    X_target: NDArray[np.float64],
    others: Sequence[str],
    params: Any,
    q_ref: NDArray[np.float64],
    cands: dict[str, list[GraspCandidate]] | None = None,
) -> list[str]:
    """The objects of ``others`` that have a free grasp in ``model`` and none once ``name`` stands at
    ``X_target``: placing ``name`` first would block them. ``cands`` caches each object's candidates (they depend on
    its own pose only)."""
    cache = {} if cands is None else cands
    after = _moved(model, name, np.asarray(X_target, dtype=float))
    out = []
    for o in others:
        if o == name:
            continue
        if o not in cache:
            cache[o] = _candidates(model, o, params, q_ref)
        c = cache[o]
        if c and free_grasps(model, params, c, 1) >= 1 and free_grasps(after, params, c, 1) == 0:
            out.append(o)
    return out


def order_score(
    model: Scene,
    name: str,
    params: Any,
    q_ref: NDArray[np.float64],
    into_bin: bool = False,
    waiting: Sequence[str] = (),
    cands: dict[str, list[GraspCandidate]] | None = None,
) -> tuple[float, str]:
    """How good a next pick ``name`` is in ``model`` (higher first), or -inf with why it cannot be picked now.

    ``free / 20 + min(clearance, 5 cm) / 5 cm`` (+ ``footprint radius / 5 cm`` into a bin), less
    :data:`BLOCKED_PENALTY` where no grasp is free with its backed-off pre-grasp, and (at a target, not into a bin)
    less :data:`WAIT_PENALTY` where the target leaves it no free grasp now and per object of ``waiting`` (the
    others still to be picked) that placing it would block. See the module docstring."""
    obj = model.object(name)
    all_cands, counts = grasp_candidates(model, name, params=params, q_ref=q_ref, pre_grasps=PRE_GRASPS)
    if not all_cands:
        return -math.inf, f"unreachable: no grasp has an in-limit IK solution ({counts})"
    free = free_grasps(model, params, all_cands, FREE_COUNTED)
    r = footprint_radius(obj.shape)
    gaps = [
        float(np.linalg.norm(o.X_WO[:2, 3] - obj.X_WO[:2, 3])) - r - footprint_radius(o.shape)
        for o in model.objects
        if o.name != name
    ]
    clearance = min(gaps) if gaps else CLEARANCE_CAP
    score = free / FREE_COUNTED + min(max(clearance, 0.0), CLEARANCE_CAP) / CLEARANCE_CAP
    score += r / CLEARANCE_CAP if into_bin else 0.0
    why = f"{free} free grasps, clearance {clearance * 1000:.0f} mm"
    if not into_bin:
        X_t = np.asarray(obj.X_WO_place, dtype=float)
        if not target_free(model, name, X_t, params, q_ref):
            score -= WAIT_PENALTY
            why += "; its target has no free grasp now"
        blocks = blocked_by_placing(model, name, X_t, waiting, params, q_ref, cands)
        if blocks:
            score -= WAIT_PENALTY * len(blocks)
            why += f"; placing it would block {', '.join(blocks)}"
    if free == 0:
        n = len(all_cands)
        return score - BLOCKED_PENALTY, f"blocked: none of {n} grasp candidates is free"
    return score, why

"""Plan a collision-free grasp: free-space path to a pre-grasp, straight approach, close, lift.

:func:`plan_grasp` (frames: W world, B mount, T tool; angles rad, lengths m, times s):

1. validate the request (``invalid_input``); the start must be within limits and
   collision-free (``start_in_collision``); the object must not overlap an obstacle by more
   than ``OVERLAP_TOL`` (else ``goal_in_collision``);
2. grasp candidates with all in-limit IK branches (:mod:`~kejia_arm.planning.grasping.grasps`);
   none -> ``no_ik``;
3. for each candidate, cheapest first: grasp and pre-grasp configurations collision-free
   (fingers open; at the grasp the fingers may touch the object), else it is dropped -
   all dropped -> ``goal_in_collision``; then the **Cartesian approach** pre-grasp -> grasp
   and the **lift** (straight up ``LIFT_HEIGHT`` with the object attached and the fingers
   closed on it) through IK at ``CARTESIAN_STEP`` (1 mm) steps, each step the IK branch
   nearest the previous one (a joint jump above ``MAX_BRANCH_JUMP`` breaks continuity) and
   every step collision-checked densely (1 mm / 0.5 deg); candidates whose approach or lift
   fail are dropped - all dropped -> ``unreachable``. The collision checks of the approach
   and lift are made for the cheapest candidate at once and for the others only once the
   free-space planner has chosen them (step 4): most plans end at the cheapest grasp;
4. if the straight joint-space move to the cheapest surviving pre-grasp passes the motion
   and dense checks, that is the free-space path; otherwise OMPL plans from the start to any
   of the first ``MAX_GOALS`` candidates that passed the IK part of step 3 (the planner
   chooses); if it reaches one whose approach or lift then collides, that one is dropped and
   the planner runs again to the others in the time left; no path in the time left ->
   ``timeout``. With a ``seed`` the clock decides nothing: every candidate up to ``MAX_GOALS`` is
   checked and the planner ends by its iteration budget
   (:data:`~kejia_arm.planning.motion.ompl_planner.PLANNER_ITERATIONS`); ``timeout`` is then only a
   safety net, and ``stats["time_limit_hit"]`` says whether it fired;
5. the three segments (``free``, ``approach``, ``lift``) are concatenated and, if
   ``time_method`` is given, each is timed rest-to-rest by
   :func:`kejia_arm.planning.trajectory.timing.time_path` and the *timed* trajectory is sampled every
   2 ms and collision-checked (``stats["trajectory_collision_free"]``; a segment whose
   polynomial leaves the free space is re-timed through more of its dense samples).
   ``stats["total_time"]`` excludes the timing, reported as ``stats["timing_time"]``.

While lifting, the attached object may touch the surface it stood on for the first
``SUPPORT_RELEASE`` (3 mm) of the lift. Every allowed touch (fingers on the object during the
approach, the held object in the gripper, the object on its support) is held to
:data:`~kejia_arm.planning.collision.collision_model.TOUCH_TOLERANCE` of overlap (1 mm, FCL's penetration depth):
a deeper one drops the candidate (``"approach: left_finger 5.0 mm inside green_box ..."``).

:func:`plan_joint_path` plans a free-space move between two configurations, optionally
with an object attached (the transport move of a pick and place).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import ArmError, InputError
from kejia_arm.planning.collision.arm_geometry import FINGER_STROKE
from kejia_arm.planning.collision.collision_model import TOUCH_TOLERANCE, CollisionModel
from kejia_arm.planning.grasping.grasps import (
    APPROACH_DISTANCE,
    LIFT_HEIGHT,
    GraspCandidate,
    grasp_candidates,
    open_travel,
)
from kejia_arm.planning.grasping.object_contacts import OVERLAP_TOL as OVERLAP_TOL
from kejia_arm.planning.grasping.object_contacts import object_overlaps
from kejia_arm.planning.grasping.object_contacts import object_supports as _supports
from kejia_arm.planning.motion.ompl_planner import (
    JointPlanResult,
    JointPlanStatus,
    JointSpacePlanner,
    path_length,
    planner_name,
)
from kejia_arm.planning.world.scene import GraspableObject, Scene, invert
from kejia_arm.system.kinematics.dh import N_JOINTS, DHParameters, nominal
from kejia_arm.system.kinematics.numeric_ik import ik_batch_any
from kejia_arm.system.model.frames import FINGER_LINKS

CARTESIAN_STEP = 0.001
MAX_BRANCH_JUMP = math.radians(3.0)
MAX_GOALS = 3
#: Share of the timeout after which no further candidates are checked once one is ready.
CANDIDATE_BUDGET = 0.3
SUPPORT_RELEASE = 0.003


class PlanStatus(str, Enum):
    SUCCESS = "success"
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    NO_IK = "no_ik"
    UNREACHABLE = "unreachable"
    TIMEOUT = "timeout"
    INVALID_INPUT = "invalid_input"


@dataclass
class Segment:
    """One part of a plan: joint path (k, 6), finger travel (m) and what is attached."""

    name: str
    path: NDArray[np.float64]
    finger_position: float
    attached: str | None = None
    touching: str | None = None  # object the fingers may touch during it

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "path": self.path.tolist(), "finger_position": self.finger_position,
                "attached": self.attached, "touching": self.touching}


@dataclass
class GraspPlanResult:
    """Result of :func:`plan_grasp`. ``path`` is the concatenation of the segments."""

    status: PlanStatus
    message: str
    segments: list[Segment] = field(default_factory=list)
    grasp: GraspCandidate | None = None
    trajectory: Any = None  # list of TimingResult (one per segment, kejia_arm.planning.trajectory.timing), if timed
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.SUCCESS

    @property
    def path(self) -> NDArray[np.float64]:
        if not self.segments:
            return np.zeros((0, N_JOINTS))
        parts = [self.segments[0].path] + [s.path[1:] for s in self.segments[1:]]
        return np.concatenate(parts)

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"status": self.status.value, "message": self.message, "stats": self.stats,
                             "segments": [s.as_dict() for s in self.segments],
                             "grasp": self.grasp.as_dict() if self.grasp else None}
        if self.trajectory is not None:
            d["trajectory"] = {
                "status": "success" if all(t.ok for t in self.trajectory) else "failed",
                "duration": self.stats.get("trajectory_duration"),
                "collision_free": self.stats.get("trajectory_collision_free"),
                "segments": [
                    {
                        "status": getattr(t.status, "value", str(t.status)),
                        "message": t.message,
                        "duration": getattr(getattr(t, "trajectory", None), "duration", None),
                    }
                    for t in self.trajectory
                ],
            }
        return d


_NOMINAL_ARM: list[DHParameters] = []


def _nominal_arm() -> DHParameters:
    """The nominal arm's parameters, made once per process (making them costs about 0.3 ms, a twentieth of a
    grasp plan): the same values as :func:`nominal`, with its arrays read-only so that no caller can change
    the shared copy."""
    if not _NOMINAL_ARM:
        arm = nominal()
        for name in ("alpha", "a", "d", "theta_offset", "beta", "base", "tool"):
            getattr(arm, name).setflags(write=False)
        _NOMINAL_ARM.append(arm)
    return _NOMINAL_ARM[0]


def cartesian_path(
    params: DHParameters,
    X_BT_from: NDArray[np.float64],
    X_BT_to: NDArray[np.float64],
    q_from: NDArray[np.float64],
    step: float = CARTESIAN_STEP,
) -> NDArray[np.float64] | None:
    """Joint path along the straight tool line (constant orientation) from ``q_from``'s pose to ``X_BT_to``.

    Poses every ``step`` m; each IK solution is the branch nearest the previous configuration.
    Returns None if a pose has no in-limit solution or the branch jumps by more than MAX_BRANCH_JUMP.
    """
    d = float(np.linalg.norm(X_BT_to[:3, 3] - X_BT_from[:3, 3]))
    n = max(1, int(math.ceil(d / step)))
    t = np.arange(1, n + 1) / n
    X = np.repeat(X_BT_to[None], n, axis=0)
    X[:, :3, 3] = X_BT_from[:3, 3] + (X_BT_to[:3, 3] - X_BT_from[:3, 3]) * t[:, None]
    br = ik_batch_any(params, X, q_from)
    cnt = br.count[:n]
    if not cnt.all():
        return None
    if (cnt == 1).all():  # one in-limit branch at every pose (the usual case): no choice to make
        P = np.vstack([np.asarray(q_from, dtype=float).reshape(1, N_JOINTS), br.solutions[:n, 0]])
        return None if np.abs(np.diff(P, axis=0)).max() > MAX_BRANCH_JUMP else P
    out = [q_from]
    prev = q_from
    for i in range(n):
        c = int(br.count[i])
        if c == 0:
            return None
        S = br.solutions[i, :c]
        k = int(np.argmin(np.abs(S - prev).max(axis=1)))
        if np.abs(S[k] - prev).max() > MAX_BRANCH_JUMP:
            return None
        prev = S[k]
        out.append(prev)
    return np.array(out)


@dataclass
class _Prepared:
    cand: GraspCandidate
    approach: NDArray[np.float64]
    lift: NDArray[np.float64]


def _check_segment(model: CollisionModel, planner: JointSpacePlanner, path: NDArray[np.float64]) -> bool:
    ok, _ = planner.dense_check(path)
    return ok


def _lift_path(
    params: DHParameters, scene: Scene, cand: GraspCandidate, q_grasp: NDArray[np.float64], lift_height: float
) -> NDArray[np.float64] | None:
    """Straight up by ``lift_height``; failing that, half of it; failing that, back along the approach
    and up at 45 deg (a retreat). None if none has a continuous IK path."""
    X_BW = scene.X_BW
    up = np.array([0.0, 0.0, 1.0])
    back = -cand.X_WT[:3, 2].copy()
    back[2] = 0.0
    nb = np.linalg.norm(back)
    dirs = [up * lift_height, up * lift_height / 2]
    if nb > 1e-6:
        dirs.append((up + back / nb) / math.sqrt(2.0) * lift_height)
    for d in dirs:
        X = cand.X_WT.copy()
        X[:3, 3] += d
        path = cartesian_path(params, X_BW @ cand.X_WT, X_BW @ X, q_grasp)
        if path is not None:
            return path
    return None


def _prepare_cheap(
    model: CollisionModel, scene: Scene, cand: GraspCandidate, lift_height: float, *, checked: bool = False
) -> tuple[_Prepared | None, str]:
    """Grasp and pre-grasp collision-free (unless ``checked`` already), approach and lift continuous
    in IK (no path collision checks yet)."""
    params = model.params
    X_BW = scene.X_BW
    if not checked:
        model.set_finger_position(cand.finger_open)
        model.allow_touch(None)
        if model.in_collision(cand.q_pre):
            return None, "pre-grasp in collision"
        model.allow_touch(cand.object_name)
        hit = model.in_collision(cand.q_grasp)
        model.allow_touch(None)
        if hit:
            return None, "grasp in collision"
    approach = cartesian_path(params, X_BW @ cand.X_WT_pre, X_BW @ cand.X_WT, cand.q_pre)
    if approach is None:
        return None, "approach not continuous in IK"
    lift = _lift_path(params, scene, cand, approach[-1], lift_height)
    if lift is None:
        return None, "lift not continuous in IK"
    return _Prepared(cand, approach, lift), ""


def touch_excess(model: CollisionModel, Q: NDArray[np.float64]) -> str:
    """'' if every allowed touch of the model's state stays within TOUCH_TOLERANCE at the rows of Q,
    else what overlaps what and by how much (the deepest, at the first row where one is too deep)."""
    hit = model.deepest_touch(Q, TOUCH_TOLERANCE)
    if hit is None:
        return ""
    a, b, d = hit[1]
    return f"{a} {d * 1000:.1f} mm inside {b} (allowed touch, tolerance {TOUCH_TOLERANCE * 1000:.1f} mm)"


def _prepare_paths(model: CollisionModel, planner: JointSpacePlanner, p: _Prepared, supports: list[str]) -> str:
    """Dense collision checks of the approach (fingers may touch the object) and the lift
    (object attached, fingers closed; it may touch its support for the first SUPPORT_RELEASE). '' if fine."""
    cand = p.cand
    name = cand.object_name
    fingers = {(lk, name) for lk in FINGER_LINKS}
    model.configure(cand.finger_open, touches=fingers)
    ok = _check_segment(model, planner, p.approach)
    deep = touch_excess(model, p.approach) if ok else ""
    if not ok or deep:
        model.configure(cand.finger_open)
        return "approach in collision" if not ok else "approach: " + deep
    try:
        k_rel = int(math.ceil(SUPPORT_RELEASE / CARTESIAN_STEP))
        held = (name, cand.X_TO)
        model.configure(cand.finger_closed, attached=held, touches={(name, s) for s in supports})
        ok = _check_segment(model, planner, p.lift[: k_rel + 1])
        deep = touch_excess(model, p.lift[: k_rel + 1]) if ok else ""
        model.configure(cand.finger_closed, attached=held)
        ok = ok and not deep and _check_segment(model, planner, p.lift[k_rel:])
        # the gripper and the held object do not move relative to each other: one row decides
        deep = deep or (touch_excess(model, p.lift[k_rel:k_rel + 1]) if ok else "")
    finally:
        model.configure(cand.finger_open)
    if deep:
        return "lift: " + deep
    return "" if ok else "lift in collision"


def feasible_grasps(
    scene: Scene,
    object_name: str,
    *,
    q_ref: ArrayLike | None = None,
    params: DHParameters | None = None,
    model: CollisionModel | None = None,
    limit: int | None = None,
    lift_height: float = LIFT_HEIGHT,
) -> tuple[list[tuple[GraspCandidate, NDArray[np.float64], NDArray[np.float64]]], dict[str, int]]:
    """Candidates whose grasp, pre-grasp, approach and lift pass every check (no free-space planning):
    [(candidate, approach path, lift path)], and the rejection counts. A problem is *feasible* if this
    is non-empty."""
    params = params or _nominal_arm()
    model = model or CollisionModel(scene, params)
    cands, _ = grasp_candidates(scene, object_name, params=params, q_ref=q_ref)
    jp = JointSpacePlanner(model)
    supports = _supports(scene, object_name)
    out = []
    reasons: dict[str, int] = {}
    for c in cands:
        p, why = _prepare_cheap(model, scene, c, lift_height)
        if p is not None:
            why = _prepare_paths(model, jp, p, supports)
        if why:
            reasons[why] = reasons.get(why, 0) + 1
            continue
        out.append((p.cand, p.approach, p.lift))  # type: ignore[union-attr]
        if limit is not None and len(out) >= limit:
            break
    return out, reasons


def _plan_to_checked_goal(
    jp: JointSpacePlanner,
    model: CollisionModel,
    qs: NDArray[np.float64],
    prepared: list[_Prepared],
    checked: list[bool],
    supports: list[str],
    f_open: float,
    deadline: float,
    direct: Any,
    reasons: dict[str, int],
) -> tuple[Any, int, dict[str, Any]]:
    """Free-space path from ``qs`` to one of the prepared pre-grasps (``direct``: the straight move to
    the first, if it passed). A reached goal whose approach and lift are not ``checked`` yet is checked
    now; if they collide it is dropped (counted in ``reasons``) and the planner runs again to the
    others until ``deadline``. Returns (the planner's result, or None if no time was left; the index
    of the reached goal in ``prepared``; summed statistics). ``checked[0]`` must be True."""
    goals = list(range(len(prepared)))
    skip: tuple[int, ...] = (0,)
    totals: dict[str, Any] = {
        "planning_time": 0.0,
        "simplify_time": 0.0,
        "dense_check_time": 0.0,
        "planner_attempts": 0,
        "planner_iterations": 0,
        "raw_states": 0,
    }
    jr: Any = None
    gi = -1
    while True:
        left = deadline - time.perf_counter()
        if direct is not None:
            jr = direct
        elif left <= 0:
            jr = None
            if jp.deterministic:
                totals["time_limit_hit"] = True
            break
        else:
            jr = jp.plan(qs, np.stack([prepared[i].cand.q_pre for i in goals]), left, skip_direct=skip)
        totals["planning_time"] += jr.planning_time
        totals["simplify_time"] += jr.simplify_time
        totals["dense_check_time"] += jr.dense_check_time
        totals["planner_attempts"] += jr.attempts
        totals["planner_iterations"] += jr.iterations
        totals["raw_states"] = jr.raw_states
        if jr.time_limit_hit:
            totals["time_limit_hit"] = True
        if not jr.ok:
            break
        gi = goals[jr.goal_index]
        if checked[gi]:
            break
        why = _prepare_paths(model, jp, prepared[gi], supports)
        model.set_finger_position(f_open)
        model.allow_touch(None)
        if not why:
            checked[gi] = True
            break
        reasons[why] = reasons.get(why, 0) + 1
        goals.remove(gi)  # never the first, which is checked: some goal is left
        skip = tuple(range(len(goals)))  # their straight moves were tried
        direct = None
    totals["candidates_ok"] = len(goals)
    return jr, gi, totals


def _grasp_input(
    scene: Scene, object_name: str, q_start: ArrayLike | None, planner: str, timeout: float,
    params: DHParameters | None, lift_height: float, approach_distance: float, stats: dict[str, Any],
) -> tuple[GraspableObject, NDArray[np.float64], DHParameters, str]:
    """:func:`plan_grasp`'s input checked: the object, the start (6,), the arm's parameters (nominal
    unless given) and the planner's name (also put in ``stats``); an ArmError names what is wrong."""
    pname = planner_name(planner)
    stats["planner"] = pname
    if not isinstance(timeout, (int, float)) or not (timeout > 0) or not math.isfinite(timeout):
        raise InputError(f"timeout must be a positive number of seconds, got {timeout!r}")
    obj = scene.object(object_name)
    qs = np.asarray(scene.q_start if q_start is None else q_start, dtype=float).reshape(-1)
    if qs.size != N_JOINTS or not np.all(np.isfinite(qs)):
        raise InputError(f"q_start must be 6 finite joint angles, got {np.asarray(q_start).tolist()}")
    params = params or _nominal_arm()
    viol = params.limits.violations(qs)
    if viol:
        raise InputError("q_start is out of the joint limits: " + "; ".join(viol))
    if not (0 < lift_height <= 0.3) or not (0 < approach_distance <= 0.3):
        raise InputError("lift_height and approach_distance must lie in (0, 0.3] m")
    return obj, qs, params, pname


def _usable_grasps(
    model: CollisionModel, jp: JointSpacePlanner, scene: Scene, object_name: str, cands: list[GraspCandidate],
    qs: NDArray[np.float64], f_open: float, lift_height: float, supports: list[str], t0: float, timeout: float,
    stats: dict[str, Any],
) -> tuple[list[_Prepared], list[bool], dict[str, int], JointPlanResult | None]:
    """Up to :data:`MAX_GOALS` candidates, cheapest first, with free grasp and pre-grasp (one batch each) and
    approach and lift continuous in IK (the first one's also checked densely, then tried by the straight
    joint-space move, which ends the search if it passes): (grasps, densely checked flags, rejections by
    reason, that move or None). Stops at ``timeout`` and, unseeded, at :data:`CANDIDATE_BUDGET` of it once
    one grasp is ready. Leaves the fingers open to ``f_open`` and no touch allowed."""
    prepared: list[_Prepared] = []
    reasons: dict[str, int] = {}
    model.set_finger_position(f_open)
    model.allow_touch(None)
    pre_hit = model.in_collision_batch(np.stack([c.q_pre for c in cands]))
    model.allow_touch(object_name)
    grasp_hit = model.in_collision_batch(np.stack([c.q_grasp for c in cands]))
    model.allow_touch(None)
    budget = CANDIDATE_BUDGET * timeout
    direct = None
    checked: list[bool] = []  # approach and lift densely checked
    for k, c in enumerate(cands):
        if pre_hit[k] or grasp_hit[k]:
            why = "pre-grasp in collision" if pre_hit[k] else "grasp in collision"
            reasons[why] = reasons.get(why, 0) + 1
            continue
        if time.perf_counter() - t0 > timeout:
            stats["time_limit_hit"] = jp.deterministic
            break
        if prepared and not jp.deterministic and time.perf_counter() - t0 > budget:
            break
        p, why = _prepare_cheap(model, scene, c, lift_height, checked=True)
        if p is not None and not prepared:
            # the cheapest usable grasp is checked in full before anything is planned
            why = _prepare_paths(model, jp, p, supports)
        if why:
            reasons[why] = reasons.get(why, 0) + 1
            continue
        prepared.append(p)  # type: ignore[arg-type]
        checked.append(len(prepared) == 1)
        if len(prepared) == 1:
            # the cheapest usable grasp first: if the straight joint-space move reaches it, done
            model.set_finger_position(f_open)
            direct = jp.try_direct(qs, p.cand.q_pre)  # type: ignore[union-attr]
            if direct is not None:
                break
        if len(prepared) >= MAX_GOALS:
            break
    stats["candidates_rejected"] = reasons
    model.set_finger_position(f_open)
    model.allow_touch(None)
    return prepared, checked, reasons, direct


def _no_usable_grasp(reasons: dict[str, int], t0: float, timeout: float) -> tuple[PlanStatus, str]:
    """Status and message when no candidate survived :func:`_usable_grasps`: the timeout, every grasp or
    pre-grasp colliding, or no collision-free approach and lift (with the rejections counted)."""
    in_coll = reasons.get("pre-grasp in collision", 0) + reasons.get("grasp in collision", 0)
    summary = ", ".join(f"{v} {k}" for k, v in sorted(reasons.items()))
    if time.perf_counter() - t0 > timeout:
        checked_note = f" ({summary})" if summary else " (none checked in full)"
        return PlanStatus.TIMEOUT, f"timeout while checking grasp candidates{checked_note}"
    if in_coll == sum(reasons.values()):
        return PlanStatus.GOAL_IN_COLLISION, f"every grasp or pre-grasp configuration collides ({summary})"
    return PlanStatus.UNREACHABLE, f"no grasp has a collision-free straight approach and lift ({summary})"


def _finish_plan(
    res: GraspPlanResult, free_path: NDArray[np.float64], jp: JointSpacePlanner, time_method: str | None,
    payload: float, model: CollisionModel, supports: list[str],
) -> None:
    """A successful plan's path figures in ``res.stats`` and, with ``time_method``, its timed segments
    (re-checked for collisions; ``payload``: the object's mass while they are timed)."""
    P = res.path
    res.stats["path_length"] = path_length(P)
    res.stats["free_path_length"] = path_length(free_path)
    res.stats["waypoints"] = int(len(P))
    if jp.deterministic:
        res.stats.setdefault("time_limit_hit", False)
    if time_method is not None:
        res.stats["_payload"] = payload
        tt = time.perf_counter()
        res.trajectory, free_ok = _time_segments(res, time_method, model, jp, supports)
        res.stats["timing_time"] = time.perf_counter() - tt
        if all(t.ok for t in res.trajectory):
            res.stats["trajectory_duration"] = float(sum(t.trajectory.duration for t in res.trajectory))
        res.stats["trajectory_collision_free"] = free_ok
    res.stats.pop("_payload", None)


def plan_grasp(
    scene: Scene,
    object_name: str,
    q_start: ArrayLike | None = None,
    *,
    planner: str = "RRTConnect",
    timeout: float = 1.0,
    seed: int | None = None,
    params: DHParameters | None = None,
    time_method: str | None = None,
    lift_height: float = LIFT_HEIGHT,
    approach_distance: float = APPROACH_DISTANCE,
    model: CollisionModel | None = None,
    pre_grasps: tuple[str, ...] = ("back",),
) -> GraspPlanResult:
    """Plan start -> pre-grasp (OMPL) -> grasp (straight approach) -> lift. Never raises for bad input.

    ``pre_grasps``: the pre-grasps of each grasp (:data:`kejia_arm.planning.grasping.grasps.PRE_GRASPS`)."""
    t0 = time.perf_counter()
    stats: dict[str, Any] = {"planner": planner, "timeout": timeout}

    def done(status: PlanStatus, msg: str, **kw: Any) -> GraspPlanResult:
        stats["total_time"] = time.perf_counter() - t0
        if model_ref:
            stats["collision_checks"] = model_ref[0].checks - stats.get("_checks0", 0)
        stats.pop("_checks0", None)
        return GraspPlanResult(status, msg, stats=stats, **kw)

    model_ref: list[CollisionModel] = []
    # ---- 1. input
    try:
        obj, qs, params, pname = _grasp_input(
            scene, object_name, q_start, planner, timeout, params, lift_height, approach_distance, stats
        )
    except ArmError as e:
        return done(PlanStatus.INVALID_INPUT, str(e))
    f_open = open_travel(obj)  # every candidate approaches with this opening
    if model is None:
        model = CollisionModel(scene, params, finger_position=f_open)
    model_ref.append(model)
    stats["_checks0"] = model.checks
    model.allow_touch(None)
    if model.attached:
        model.detach()
    model.set_finger_position(f_open)
    jp = JointSpacePlanner(model, planner=pname, seed=seed)
    # ---- start
    det = model.check(qs)
    if det.in_collision:
        return done(PlanStatus.START_IN_COLLISION, f"start configuration {det}")
    # ---- object inside an obstacle
    ov = object_overlaps(scene, object_name)
    if ov:
        return done(
            PlanStatus.GOAL_IN_COLLISION,
            f"object {object_name!r} overlaps " + ", ".join(f"{n} by {-d * 1000:.1f} mm" for n, d in ov),
        )
    # ---- 2. candidates
    try:
        cands, counts = grasp_candidates(
            scene, object_name, params=params, q_ref=qs, approach_distance=approach_distance, pre_grasps=pre_grasps
        )
    except InputError as e:
        return done(PlanStatus.INVALID_INPUT, str(e))
    stats.update({f"grasp_{k}": v for k, v in counts.items()})
    if not cands:
        return done(
            PlanStatus.NO_IK,
            f"none of {counts['poses']} grasp poses of {object_name!r} has an IK solution within the joint limits",
        )
    # ---- 3. check candidates
    supports = _supports(scene, object_name)
    prepared, checked, reasons, direct = _usable_grasps(
        model, jp, scene, object_name, cands, qs, f_open, lift_height, supports, t0, timeout, stats
    )
    if not prepared:
        stats["candidates_ok"] = 0
        return done(*_no_usable_grasp(reasons, t0, timeout))
    # ---- 4. free-space path
    jr, gi, totals = _plan_to_checked_goal(
        jp, model, qs, prepared, checked, supports, f_open, t0 + timeout, direct, reasons
    )
    stats.update(totals)
    stats["candidates_checked"] = int(sum(checked))
    if jr is None:
        return done(PlanStatus.TIMEOUT, "timeout before free-space planning")
    if jr.status is JointPlanStatus.TIMEOUT:
        return done(PlanStatus.TIMEOUT, jr.message)
    if not jr.ok:  # start/goal checked above; only reachable through a model inconsistency
        return done(PlanStatus.UNREACHABLE, jr.message)
    chosen = prepared[gi]
    c = chosen.cand
    segs = [
        Segment("free", jr.path, c.finger_open),
        Segment("approach", chosen.approach, c.finger_open, touching=object_name),
        Segment("lift", chosen.lift, c.finger_closed, attached=object_name),
    ]
    res = done(
        PlanStatus.SUCCESS,
        f"{pname}: grasp '{c.kind}' (tilt {math.degrees(c.tilt):.0f} deg), {len(jr.path)} free-space waypoints",
        segments=segs,
        grasp=c,
    )
    _finish_plan(res, jr.path, jp, time_method, obj.mass, model, supports)
    return res


#: Timed trajectories are sampled every this many seconds for the collision re-check.
TRAJECTORY_CHECK_DT = 0.002


def _time_segments(
    res: GraspPlanResult, method: str, model: CollisionModel, jp: JointSpacePlanner, supports: list[str]
) -> tuple[list[Any], bool]:
    """Time each segment rest-to-rest with ``time_path`` and re-check the *timed* trajectory.

    A polynomial through the waypoints leaves the straight joint-space lines between them, so
    each timed segment is sampled every TRAJECTORY_CHECK_DT s and collision-checked in the
    segment's own state (fingers, touch, attached object). If a sample collides, the segment is
    timed again through more of its dense samples (every 8th, then every 2nd).
    Returns the timing results and whether every timed segment is collision-free.
    """
    from kejia_arm.planning.trajectory.timing import time_path

    g = res.grasp
    out = []
    all_ok = True
    for seg in res.segments:
        dense = jp.densify(seg.path) if len(seg.path) > 1 else seg.path
        tries = [seg.path, dense[::8], dense[::2]]
        best = None
        for vias in tries:
            vias = np.concatenate([vias, seg.path[-1:]]) if np.abs(vias[-1] - seg.path[-1]).max() > 0 else vias
            tr = time_path(vias, method, payload_kg=(res.stats.get("_payload", 0.0) if seg.attached else 0.0))
            best = tr
            if not tr.ok:
                break
            T = tr.trajectory
            ts = np.arange(0.0, T.duration + TRAJECTORY_CHECK_DT, TRAJECTORY_CHECK_DT)
            Q = T.value(np.minimum(ts, T.duration))
            if _segment_collides(model, seg, g, Q, supports):
                continue
            break
        else:
            all_ok = False
        out.append(best)
        if best is not None and not best.ok:
            all_ok = False
    return out, all_ok


def _segment_collides(
    model: CollisionModel, seg: Segment, g: GraspCandidate | None, Q: NDArray[np.float64], supports: list[str]
) -> bool:
    model.set_finger_position(seg.finger_position)
    model.allow_touch(seg.touching)
    try:
        if seg.attached and g is not None:
            model.attach(seg.attached, g.X_TO)
            # the first SUPPORT_RELEASE of the lift may touch the support
            z0 = seg.path[0]
            from kejia_arm.system.kinematics.dh import fk

            dz = fk(model.params, Q)[:, 2, 3] - fk(model.params, z0)[2, 3]
            model.set_allowed_touches({(seg.attached, s) for s in supports})
            near = dz < SUPPORT_RELEASE
            hit = (
                bool(model.in_collision_batch(Q[near]).any() or touch_excess(model, Q[near])) if near.any() else False
            )
            model.allow_touch(None)
            if not hit and touch_excess(model, Q[:1]):  # the held object in the gripper
                return True
            return hit or (bool(model.in_collision_batch(Q[~near]).any()) if (~near).any() else False)
        return bool(model.in_collision_batch(Q).any()) or bool(seg.touching and touch_excess(model, Q))
    finally:
        model.allow_touch(None)
        model.detach()


def plan_joint_path(
    scene: Scene,
    q_start: ArrayLike,
    q_goal: ArrayLike,
    *,
    attached: tuple[str, ArrayLike] | None = None,
    finger_position: float = FINGER_STROKE,
    planner: str = "RRTConnect",
    timeout: float = 1.0,
    seed: int | None = None,
    params: DHParameters | None = None,
    model: CollisionModel | None = None,
) -> GraspPlanResult:
    """Free-space plan between two configurations; ``attached`` = (object name, X_TO) moves with the gripper."""
    t0 = time.perf_counter()
    try:
        pname = planner_name(planner)
        qs = np.asarray(q_start, dtype=float).reshape(-1)
        qg = np.asarray(q_goal, dtype=float).reshape(-1)
        for nm, q in (("q_start", qs), ("q_goal", qg)):
            if q.size != N_JOINTS or not np.all(np.isfinite(q)):
                raise InputError(f"{nm} must be 6 finite joint angles")
        if not isinstance(timeout, (int, float)) or not (timeout > 0) or not math.isfinite(timeout):
            raise InputError(f"timeout must be a positive number of seconds, got {timeout!r}")
        params = params or _nominal_arm()
        for nm, q in (("q_start", qs), ("q_goal", qg)):
            v = params.limits.violations(q)
            if v:
                raise InputError(f"{nm} is out of the joint limits: " + "; ".join(v))
        model = model or CollisionModel(scene, params)
        model.allow_touch(None)
        if model.attached:
            model.detach()
        model.set_finger_position(finger_position)
        if attached is not None:
            model.attach(attached[0], attached[1])
    except ArmError as e:
        return GraspPlanResult(PlanStatus.INVALID_INPUT, str(e), stats={"total_time": time.perf_counter() - t0})
    c0 = model.checks
    try:
        jp = JointSpacePlanner(model, planner=pname, seed=seed)
        d = model.check(qs)
        if d.in_collision:
            return GraspPlanResult(
                PlanStatus.START_IN_COLLISION,
                f"start configuration {d}",
                stats={"total_time": time.perf_counter() - t0},
            )
        d = model.check(qg)
        if d.in_collision:
            return GraspPlanResult(
                PlanStatus.GOAL_IN_COLLISION, f"goal configuration {d}", stats={"total_time": time.perf_counter() - t0}
            )
        jr = jp.plan(qs, qg[None], timeout - (time.perf_counter() - t0))
    finally:
        if attached is not None:
            model.detach()
    stats = {
        "planner": pname,
        "planning_time": jr.planning_time,
        "simplify_time": jr.simplify_time,
        "dense_check_time": jr.dense_check_time,
        "collision_checks": model.checks - c0,
        "total_time": time.perf_counter() - t0,
        "path_length": path_length(jr.path),
    }
    if jp.deterministic:
        stats["time_limit_hit"] = jr.time_limit_hit
    if not jr.ok:
        return GraspPlanResult(PlanStatus.TIMEOUT, jr.message, stats=stats)
    seg = Segment(
        "transport" if attached else "free", jr.path, finger_position, attached=attached[0] if attached else None
    )
    return GraspPlanResult(PlanStatus.SUCCESS, jr.message, [seg], stats=stats)


def scene_frame_pose(scene: Scene, X_BT: NDArray[np.float64]) -> NDArray[np.float64]:
    return scene.X_WB @ X_BT


__all__ = ["PlanStatus", "Segment", "GraspPlanResult", "plan_grasp", "plan_joint_path", "cartesian_path", "invert"]

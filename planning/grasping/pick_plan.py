"""The geometric plan of a pick and place, and its timing: approach → grasp → lift → transport → place → retreat.

:func:`plan_pick` plans, on a scene and for one object, the joint paths of the whole pick:

1. **Grasp**: first the grasp :func:`~kejia_arm.planning.grasping.grasp_planning.plan_grasp` chooses
   (its free-space path to the pre-grasp, approach and lift; the lift extended to
   ``settings.lift_height`` where it rose less), then, if the rest of the pick fails for it, every
   candidate of :func:`~kejia_arm.planning.grasping.grasps.grasp_candidates` (closed-form IK of every
   grasp pose, each with the pre-grasps of ``PRE_GRASPS``, ranked by cost) in turn, until one gives a
   complete, collision-free plan.
2. **Poses** of the plan, from the candidate's tool pose ``X_WT`` and the object's pose in the tool
   ``X_TO``: pre-grasp, grasp, lift (``settings.lift_height`` straight up), above-place and place
   (:mod:`~kejia_arm.planning.grasping.placement`: ``X_WT = X_WO_place · X_TO⁻¹``, turned about z_W
   where the target's own yaw has no set-down), retreat (the first of :data:`RETREATS` that is free).
3. **Straight moves** (approach, lift, set-down, retreat) are IK waypoints on the straight tool line
   (:mod:`~kejia_arm.planning.grasping.straight_moves`); **transits** (start → pre-grasp, lift →
   above-place, retreat → start) are the joint line where it is free, else an OMPL path
   (:class:`~kejia_arm.planning.motion.ompl_planner.JointSpacePlanner`). Every path is checked densely
   (≤ 0.5° per joint between checks) with the FCL model of
   :class:`~kejia_arm.planning.collision.collision_model.CollisionModel`: the fingers may touch the object
   during approach and grasp, the object is attached to the tool while carried, the opened fingers must
   leave the placed object without touching it, and the return checks against the placed object grown
   by :data:`~kejia_arm.planning.grasping.placement.PLACED_MARGIN`.

:func:`time_segments` then times every segment with
:func:`~kejia_arm.planning.trajectory.timing.time_path_in_limits` (``settings.timing``: 434, toppra or
ruckig) under the drives' limits scaled by ``settings.velocity_scale`` / ``settings.acceleration_scale``,
with the object's mass as payload while it is carried.

The settings are plain values (:class:`PickPlanSettings`); a scenario converts its own into them.
Frames: W world, B the arm's mount, T tool, O object. Lengths m, angles rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import PlanningError
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.grasping.grasp_planning import plan_grasp
from kejia_arm.planning.grasping.grasps import PRE_GRASPS, TILTS_DEG, GraspCandidate, grasp_candidates
from kejia_arm.planning.grasping.placement import PLACED_MARGIN, inflated, set_downs
from kejia_arm.planning.grasping.straight_moves import (
    dense_path,
    path_free,
    raised_line,
    straight_line,
    thin_path,
)
from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner
from kejia_arm.planning.trajectory.timed_trajectory import TimedTrajectory, TimingResult
from kejia_arm.planning.world.scene import GraspableObject, Scene, invert
from kejia_arm.system.kinematics.dh import DHParameters, fk, nominal

if TYPE_CHECKING:
    from kejia_arm.system.model.arm_limits import ArmLimits

#: m the retreat rises at the least
RETREAT_UP = 0.01
#: retreats tried after the release: (fraction of the approach distance backed off along -z_T, height gained in m)
RETREATS = ((1.0, RETREAT_UP), (1.0, 0.03), (0.5, 0.01), (0.5, 0.04), (0.3, 0.02), (0.0, 0.03), (0.0, 0.05))
#: heights (m) of the last resort retreat: straight up, with a change of tilt
STRAIGHT_UP_RETREATS = (0.03, 0.05)
#: grasp candidates :func:`plan_pick` tries at most (after plan_grasp's grasp)
MAX_CANDIDATES = 40
#: set-downs (turns of the object about z_W at its target) tried per grasp for one with a retreat
SET_DOWNS_TRIED = 6


@dataclass(frozen=True)
class PickPlanSettings:
    """What :func:`plan_pick` and :func:`time_segments` take from a task: the arm, the lift, the planner, the timing.

    ``params``: the arm's D-H parameters (nominal or calibrated). ``lift_height`` (m): how far the object is
    lifted before transport. ``planner``, ``planning_timeout`` (s): the OMPL planner of the transits and of
    plan_grasp's free-space path. ``seed``: OMPL's seed, given to every planner (the first seeds the
    process; all of them stop by their iteration budget, so the plan repeats in a fresh process).
    ``timing``: ``434``, ``toppra`` or ``ruckig``; ``velocity_scale`` / ``acceleration_scale`` scale the
    drives' limits (the acceleration's scale also scales the jerk).
    """

    params: DHParameters = field(default_factory=nominal)
    lift_height: float = 0.06
    planner: str = "RRTConnect"
    planning_timeout: float = 2.0
    seed: int = 0
    timing: str = "434"
    velocity_scale: float = 0.6
    acceleration_scale: float = 0.5


@dataclass
class PickSegment:
    """One motion of the plan: a joint path (k, 6) rad, its timed trajectory, the gripper before it."""

    name: str
    path: NDArray[np.float64]
    source: str  # "straight line (IK)" | "joint line (FCL-checked)" | "OMPL ..." | "plan_grasp ..."
    payload_kg: float = 0.0
    gripper_before: str = ""  # "" | "open" | "close"
    trajectory: TimedTrajectory | None = None  # set by time_segments
    timing_message: str = ""

    def timed(self) -> TimedTrajectory:
        """The segment's trajectory; a segment that was not timed raises :class:`~kejia_arm.errors.PlanningError`."""
        if self.trajectory is None:
            raise PlanningError(f"segment {self.name} has no trajectory (time_segments did not time it)")
        return self.trajectory


@dataclass
class PickPlan:
    """The result of :func:`plan_pick`: ``ok``, a one-line ``message`` (which grasp, or why none), the segments."""

    ok: bool
    message: str
    object_name: str
    candidate: GraspCandidate | None = None
    segments: list[PickSegment] = field(default_factory=list)
    candidates_tried: int = 0
    finger_open: float = 0.035


def ompl_transit(
    cm: CollisionModel, q_a: NDArray[np.float64], q_b: NDArray[np.float64], settings: PickPlanSettings
) -> tuple[NDArray[np.float64] | None, str]:
    """OMPL's path from q_a to q_b in ``cm``, re-checked densely; (None, why) if it fails."""
    s = settings
    res = JointSpacePlanner(cm, planner=s.planner, seed=s.seed).plan(q_a, q_b, s.planning_timeout)
    if not res.ok or len(res.path) < 2:
        return None, f"OMPL {s.planner}: {res.status.value}: {res.message}"
    path = np.asarray(res.path, dtype=float)
    if not path_free(cm, path):
        return None, f"OMPL {s.planner} path fails the dense FCL re-check"
    return path, f"OMPL {s.planner} ({len(path)} waypoints, {res.planning_time:.2f} s)"


def transit(
    cm: CollisionModel, q_a: NDArray[np.float64], q_b: NDArray[np.float64], settings: PickPlanSettings
) -> tuple[NDArray[np.float64] | None, str]:
    """A collision-free joint path q_a → q_b and where it came from: the joint line if it is free, else
    :func:`ompl_transit`'s path; (None, why) if neither."""
    line = np.array([q_a, q_b])
    if path_free(cm, line):
        return line, "joint line (FCL-checked)"
    return ompl_transit(cm, q_a, q_b, settings)


def carried_free(
    cm: CollisionModel, name: str, X_TO: NDArray[np.float64], finger: float, path: NDArray[np.float64]
) -> bool:
    """``path`` collision-free with object ``name`` attached at ``X_TO`` to the fingers closed to ``finger``
    (the model is left so)."""
    cm.allow_touch(None)
    cm.set_finger_position(finger)
    cm.attach(name, X_TO)
    return path_free(cm, path)


@dataclass
class _Pick:
    """What every grasp tried for one pick shares; ``cm`` is one collision model, reset for each grasp."""

    scene: Scene
    name: str
    obj: GraspableObject
    q_start: NDArray[np.float64]
    settings: PickPlanSettings
    X_BW: NDArray[np.float64]
    cm: CollisionModel
    cm_grown: CollisionModel | None = None

    @property
    def params(self) -> DHParameters:
        return self.settings.params

    def grown_target(self, finger: float) -> CollisionModel:
        """A collision model of ``scene`` with the target grown by PLACED_MARGIN, the fingers at ``finger`` (made once
        a pick, for every grasp's way to its pre-grasp)."""
        if self.cm_grown is None:
            self.cm_grown = CollisionModel(inflated(self.scene, self.name, PLACED_MARGIN), self.params,
                                           finger_position=finger)
        self.cm_grown.set_finger_position(finger)
        return self.cm_grown


@dataclass
class _Trial:
    """One grasp to plan the pick with: ``given`` holds plan_grasp's paths by segment name (empty for a bare
    candidate), ``note`` plan_grasp's message."""

    grasp: GraspCandidate
    given: dict[str, NDArray[np.float64]]
    note: str = ""


#: a grasp matches an avoided one when its object-in-tool pose is within this distance (m) and angle (rad) of it
SAME_GRASP = (0.005, math.radians(10.0))


def same_grasp(X_TO_a: NDArray[np.float64], X_TO_b: NDArray[np.float64]) -> bool:
    """Whether two grasps hold the object alike: object-in-tool poses within :data:`SAME_GRASP`."""
    a, b = np.asarray(X_TO_a, dtype=float), np.asarray(X_TO_b, dtype=float)
    R = a[:3, :3].T @ b[:3, :3]
    angle = math.acos(max(-1.0, min(1.0, (float(np.trace(R)) - 1.0) / 2.0)))
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])) <= SAME_GRASP[0] and angle <= SAME_GRASP[1]


def _avoided(c: GraspCandidate, avoid: Sequence[NDArray[np.float64]]) -> bool:
    return any(same_grasp(c.X_TO, A) for A in avoid)


def _grasp_trials(
    pick: _Pick,
    cands: Sequence[GraspCandidate],
    avoid: Sequence[NDArray[np.float64]] = (),
    with_plan_grasp: bool = True,
) -> tuple[list[_Trial], str]:
    """plan_grasp's grasp (where it planned a free-space path, approach and lift; with ``with_plan_grasp``), then
    ``cands``; and a note of plan_grasp's failure to put before the message ("" where it planned)."""
    if not with_plan_grasp:
        return [_Trial(c, {}) for c in cands], ""
    s = pick.settings
    pg = plan_grasp(
        pick.scene,
        pick.name,
        pick.q_start,
        planner=s.planner,
        timeout=s.planning_timeout,
        seed=s.seed,
        lift_height=s.lift_height,
        params=s.params,
        pre_grasps=PRE_GRASPS,
    )
    trials: list[_Trial] = []
    pg_note = ""
    if pg.ok and pg.grasp is not None and not _avoided(pg.grasp, avoid):
        given = {sg.name: np.asarray(sg.path, dtype=float) for sg in pg.segments}
        if {"free", "approach", "lift"} <= set(given):
            trials.append(_Trial(pg.grasp, given, f"plan_grasp: {pg.message}"))
    else:
        pg_note = f"plan_grasp: {pg.status.value}: {pg.message}; "
    trials += [_Trial(c, {}) for c in cands]
    return trials, pg_note


def _approach_and_lift(
    pick: _Pick, trial: _Trial
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None] | str:
    """(approach, lift, the lift's extension or None) of the trial's grasp, or why there is none.

    plan_grasp's approach and lift are thinned to straight-move waypoints, its lift extended straight up
    where it rose less than the lift height; a bare candidate gets a straight approach from its pre-grasp
    (the fingers may touch the object) and a straight lift whose last step is free with the object carried."""
    c, cm, name, up = trial.grasp, pick.cm, pick.name, pick.settings.lift_height
    X_TO = np.asarray(c.X_TO)
    if trial.given:
        approach, lift_path = thin_path(trial.given["approach"]), thin_path(trial.given["lift"])
        X_WT_l0, X_WT_l1 = (np.asarray(pick.scene.X_WB) @ fk(pick.params, q) for q in (lift_path[0], lift_path[-1]))
        rise = float(X_WT_l1[2, 3] - X_WT_l0[2, 3])
        if rise >= up - 1e-4:
            return approach, lift_path, None
        ext_path = raised_line(
            pick.params,
            pick.X_BW,
            X_WT_l1,
            up - rise,
            lift_path[-1],
            start_fixed=True,
            valid=lambda p: carried_free(cm, name, X_TO, c.finger_closed, p),
        )
        if ext_path is None:
            return f"plan_grasp lifted {rise * 100:.1f} cm and the lift cannot be extended"
        return approach, np.concatenate([lift_path, ext_path[1:]]), ext_path
    if cm.in_collision(c.q_pre):
        return "pre-grasp in collision"
    straight = straight_line(pick.params, pick.X_BW, np.asarray(c.X_WT_pre), np.asarray(c.X_WT), c.q_pre)
    if straight is None:
        return "approach line has no continuous IK"
    cm.allow_touch(name)
    if not path_free(cm, straight):
        return "approach line in collision"
    lift = raised_line(
        pick.params,
        pick.X_BW,
        np.asarray(c.X_WT),
        up,
        straight[-1],
        start_fixed=True,
        valid=lambda p: carried_free(cm, name, X_TO, c.finger_closed, p[-2:]),
    )
    if lift is None:
        return "lift line has no continuous IK"
    return straight, lift, None


def _retreat(
    pick: _Pick, X_WT_place: NDArray[np.float64], q_place: NDArray[np.float64], d_back: float
) -> tuple[NDArray[np.float64] | None, str]:
    """The retreat from the place pose after the release, or (None, why): the first free straight move of
    :data:`RETREATS` (``d_back``: the approach distance), else straight up with a change of tilt."""
    cm = pick.cm
    why = "no continuous IK"
    for b_, h_ in RETREATS:
        back = np.eye(4)
        back[2, 3] = -b_ * d_back
        X_WT_ret = X_WT_place @ back
        X_WT_ret[2, 3] += h_
        retreat = straight_line(pick.params, pick.X_BW, X_WT_place, X_WT_ret, q_place)
        if retreat is not None:
            D = dense_path(retreat)
            hit = cm.in_collision_batch(D, stop_at_first=True)
            if not hit.any():
                return retreat, ""
            why = f"blocked: {cm.check(D[int(np.argmax(hit))])}"
    for h_ in STRAIGHT_UP_RETREATS:
        retreat = raised_line(
            pick.params, pick.X_BW, X_WT_place, h_, q_place, start_fixed=True, valid=lambda p: path_free(cm, p)
        )
        if retreat is not None:
            return retreat, ""
    return None, why


def _return_home(
    pick: _Pick, finger_open: float, X_WO_placed: NDArray[np.float64], q_from: NDArray[np.float64]
) -> tuple[NDArray[np.float64] | None, str]:
    """The transit from the retreat's end back to the start, checked against the placed object grown by
    PLACED_MARGIN (its exact shape where the retreat ends nearer than that)."""
    placed = pick.scene.with_object_pose(pick.name, X_WO_placed)
    cm_end = CollisionModel(inflated(placed, pick.name, PLACED_MARGIN), pick.params, finger_position=finger_open)
    if cm_end.in_collision(q_from):
        cm_end = CollisionModel(placed, pick.params, finger_position=finger_open)
    return transit(cm_end, q_from, pick.q_start, pick.settings)


def _to_pregrasp(
    pick: _Pick, c: GraspCandidate, given: NDArray[np.float64] | None
) -> tuple[NDArray[np.float64] | None, str]:
    """The transit from the start to the pre-grasp, kept clear of the target by PLACED_MARGIN where it can be:
    the way to the pre-grasp passes beside an object whose pose is an estimate (off by about as much), and the
    open fingers must not tip it on the way. ``given`` (plan_grasp's path, planned against the exact shape) is
    kept if it is free of the grown target, else the transit is planned against the grown target; the exact
    shape is used (``given`` first) where the start or the pre-grasp lies within the margin or no such path is
    found: ``pick.cm``, which the caller leaves with nothing attached, no touch allowed and the fingers open."""
    s = pick.settings
    mm = f"{PLACED_MARGIN * 1000:.0f} mm"
    cm_grown = pick.grown_target(c.finger_open)
    if not cm_grown.in_collision(pick.q_start) and not cm_grown.in_collision(c.q_pre):
        if given is not None and path_free(cm_grown, given):
            return given, f"plan_grasp free-space path (OMPL), clear of the target grown by {mm}"
        path, src = transit(cm_grown, pick.q_start, c.q_pre, s)
        if path is not None:
            return path, f"{src}, target grown by {mm}"
        exact = f"the target's exact shape (no path clear of it grown by {mm})"
    else:
        exact = f"the target's exact shape (the start or the pre-grasp within {mm} of it)"
    if given is not None:
        return given, f"plan_grasp free-space path (OMPL), {exact}"
    path, src = transit(pick.cm, pick.q_start, c.q_pre, s)
    return path, f"{src}, {exact}" if path is not None else src


def _set_down_and_retreat(
    pick: _Pick, c: GraspCandidate, q_lift_end: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | str:
    """(set-down, the object's place pose, the tool's place pose, retreat) of the first set-down, of at most
    :data:`SET_DOWNS_TRIED`, that has a retreat, or why none: beside a wall one turn of the object about z_W leaves
    the opened fingers against it and another does not. ``pick.cm`` carries the object before and after."""
    cm, name, X_TO = pick.cm, pick.name, np.asarray(c.X_TO)
    d_back = float(np.linalg.norm(np.asarray(c.X_WT)[:3, 3] - np.asarray(c.X_WT_pre)[:3, 3]))
    why = "no collision-free set-down line with IK from above the target"
    downs = set_downs(pick.params, pick.X_BW, cm, pick.obj, X_TO, q_lift_end, pick.settings.lift_height)
    for k, (down, X_WO_p, X_WT_place) in enumerate(downs):
        cm.detach(X_WO_p)
        cm.set_finger_position(c.finger_open)
        cm.allow_touch(None)  # the opened fingers must leave the placed object without touching it
        retreat, why_ret = _retreat(pick, X_WT_place, down[-1], d_back)
        cm.set_finger_position(c.finger_closed)
        cm.attach(name, X_TO)
        if retreat is not None:
            return down, X_WO_p, X_WT_place, retreat
        why = f"retreat line {why_ret}"
        if k + 1 >= SET_DOWNS_TRIED:
            break
    return why


def _plan_trial(pick: _Pick, trial: _Trial) -> tuple[list[PickSegment] | None, str]:
    """The segments of the pick with the trial's grasp and a note for the message, or (None, why not)."""
    c, cm, name = trial.grasp, pick.cm, pick.name
    X_TO = np.asarray(c.X_TO)
    cm.detach()
    cm.allow_touch(None)
    cm.set_finger_position(c.finger_open)
    moves = _approach_and_lift(pick, trial)
    if isinstance(moves, str):
        return None, moves
    approach, lift_path, ext_path = moves
    cm.allow_touch(None)
    cm.set_finger_position(c.finger_closed)
    cm.attach(name, X_TO)
    q_lift_end = lift_path[-1]
    if cm.in_collision(q_lift_end) or (ext_path is not None and not path_free(cm, ext_path)):
        return None, "lifted pose in collision"
    placed = _set_down_and_retreat(pick, c, q_lift_end)
    if isinstance(placed, str):
        return None, placed
    down, X_WO_p, _X_WT_place, retreat = placed
    transport, src_transport = transit(cm, q_lift_end, down[0], pick.settings)  # cm carries the object
    if transport is None:
        return None, f"transport: {src_transport}"
    cm.allow_touch(None)
    cm.detach()
    cm.set_finger_position(c.finger_open)
    to_pre, src_pre = _to_pregrasp(pick, c, trial.given.get("free"))
    if to_pre is None:
        return None, f"start -> pre-grasp: {src_pre}"
    home, src_home = _return_home(pick, c.finger_open, X_WO_p, retreat[-1])
    m = float(pick.obj.mass)
    if trial.given:
        src_approach, src_lift = "plan_grasp approach (IK)", "plan_grasp lift (IK)"
    else:
        src_approach = src_lift = "straight line (IK)"
    segs = [
        PickSegment("to_pregrasp", to_pre, src_pre, 0.0, "open"),
        PickSegment("approach", approach, src_approach, 0.0),
        PickSegment("lift", lift_path, src_lift, m, "close"),
        PickSegment("transport", transport, src_transport, m),
        PickSegment("set_down", down, "straight line (IK)", m),
        PickSegment("retreat", retreat, "straight line (IK)", 0.0, "open"),
    ]
    if home is not None:  # the return to the start is not part of the success criterion
        segs.append(PickSegment("return", home, src_home, 0.0))
    return segs, "" if home is not None else f"; no return to the start ({src_home})"


def plan_pick(
    scene: Scene,
    name: str,
    q_start: NDArray[np.float64],
    settings: PickPlanSettings,
    *,
    max_candidates: int = MAX_CANDIDATES,
    avoid_grasps: Sequence[NDArray[np.float64]] = (),
    tilts_deg: tuple[float, ...] = TILTS_DEG,
) -> PickPlan:
    """The geometric plan (paths, no timing) of the pick of object ``name`` in ``scene`` from ``q_start``
    (rad); see the module docstring. A failed plan counts why each grasp failed. ``avoid_grasps``: object-in-tool
    poses ``X_TO`` of grasps not to use (a retry after a missed grasp takes the next candidate). ``tilts_deg``:
    the grasps' tilts below horizontal (:func:`~kejia_arm.planning.grasping.grasps.grasp_candidates`); with other
    tilts than the default family's, plan_grasp (which plans the default family) is not asked first."""
    params = settings.params
    obj = scene.object(name)
    X_BW = invert(np.asarray(scene.X_WB))
    cands, counts = grasp_candidates(scene, name, params=params, q_ref=q_start, pre_grasps=PRE_GRASPS,
                                     tilts_deg=tilts_deg)
    cands = [c for c in cands if not _avoided(c, avoid_grasps)]
    if not cands:
        return PickPlan(False, f"no grasp of {name} has an in-limit IK solution ({counts})", name)
    pick = _Pick(scene, name, obj, q_start, settings, X_BW, CollisionModel(scene, params))
    trials, pg_note = _grasp_trials(pick, cands[:max_candidates], avoid_grasps, tuple(tilts_deg) == TILTS_DEG)
    reasons: dict[str, int] = {}
    for k, trial in enumerate(trials):
        segs, note = _plan_trial(pick, trial)
        c = trial.grasp
        if segs is None:
            why = f"(plan_grasp's grasp) {note}" if trial.given else note
            reasons[why] = reasons.get(why, 0) + 1
            continue
        if trial.given:
            which = trial.note
        else:
            which = f"{pg_note}grasp candidate {k + (0 if trials[0].given else 1)} of {len(cands)}"
        return PickPlan(
            True, f"{which} ({c.kind}, tilt {math.degrees(c.tilt):.0f} deg){note}", name, c, segs, k + 1, c.finger_open
        )
    n = min(len(cands), max_candidates)
    return PickPlan(
        False,
        f"{pg_note}none of {n} grasp candidates gave a plan: "
        + "; ".join(f"{k} x {w}" for w, k in sorted(reasons.items(), key=lambda x: -x[1])),
        name,
        candidates_tried=n,
    )


def plan_after_place(
    scene: Scene, name: str, X_WO_placed: NDArray[np.float64], q_place: NDArray[np.float64],
    q_home: NDArray[np.float64], finger_open: float, d_back: float, settings: PickPlanSettings,
) -> tuple[list[PickSegment] | None, str]:
    """The retreat (gripper opened first) and the return to ``q_home`` from the set-down's end ``q_place``, planned
    again in ``scene`` with the placed object at ``X_WO_placed`` (where a look after the place saw it), as
    :func:`plan_pick` plans them (``d_back``: the grasp's approach distance, m). (segments, "") or (None, why)."""
    params = settings.params
    placed = scene.with_object_pose(name, X_WO_placed)
    cm = CollisionModel(placed, params, finger_position=finger_open)
    pick = _Pick(placed, name, placed.object(name), np.asarray(q_home, dtype=float), settings,
                 invert(np.asarray(scene.X_WB)), cm)
    X_WT_place = np.asarray(scene.X_WB) @ fk(params, np.asarray(q_place, dtype=float))
    retreat, why = _retreat(pick, X_WT_place, np.asarray(q_place, dtype=float), d_back)
    if retreat is None:
        return None, f"retreat line {why}"
    home, src_home = _return_home(pick, finger_open, X_WO_placed, retreat[-1])
    segs = [PickSegment("retreat", retreat, "straight line (IK), planned after the place", 0.0, "open")]
    if home is not None:
        segs.append(PickSegment("return", home, src_home, 0.0))
    return segs, "" if home is not None else f"no return to the start ({src_home})"


def time_segments(plan: PickPlan, settings: PickPlanSettings) -> tuple[bool, str]:
    """Time every segment of ``plan`` in place with ``time_path_in_limits`` (``time_path``, re-timed through more
    points of the same path where the curve left a joint limit between via points); returns (ok, message of
    the first failure)."""
    from kejia_arm.planning.trajectory.timing import time_path_in_limits
    from kejia_arm.system.model.arm_limits import ArmLimits

    s = settings
    lim = ArmLimits.default().scaled(
        velocity=s.velocity_scale, acceleration=s.acceleration_scale, jerk=s.acceleration_scale
    )
    for seg in plan.segments:
        res = time_path_in_limits(seg.path, s.timing, lim, payload_kg=seg.payload_kg)
        if res.ok and len(seg.path) > 2:
            res = _held_to_path(res, np.asarray(seg.path, dtype=float), s.timing, lim, seg.payload_kg)
        seg.timing_message = res.message
        if not res.ok:
            return False, f"segment {seg.name}: {res.status.value}: {res.message}"
        seg.trajectory = res.trajectory
    return True, ""


#: most distance (rad, joint space) the timed curve of a segment may stray from the polyline of its path, which the
#: collision checks checked: the dense check's step (:func:`~kejia_arm.planning.grasping.straight_moves.dense_path`)
PATH_TOLERANCE = math.radians(0.5)
#: samples of a timed curve per second for :func:`path_stray`
STRAY_SAMPLES_PER_S = 1000


def path_stray(traj: TimedTrajectory, path: NDArray[np.float64]) -> float:
    """The largest distance (rad, Euclidean in joint space) from the polyline through ``path``'s configurations of
    ``traj``'s positions, sampled :data:`STRAY_SAMPLES_PER_S` a second (at least 200 samples; between two samples
    the distance grows by at most half a step's motion, ~0.03 deg at the pick's scaled speeds)."""
    n = max(200, int(math.ceil(traj.duration * STRAY_SAMPLES_PER_S)))
    Q = np.asarray(traj.value(np.linspace(traj.start_time, traj.start_time + traj.duration, n)), dtype=float)
    A, AB = path[:-1], np.diff(path, axis=0)
    best = np.full(len(Q), np.inf)
    for a, ab in zip(A, AB, strict=True):
        t = np.clip((Q - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(Q - (a + t[:, None] * ab), axis=1))
    return float(best.max())


def _held_to_path(
    res: TimingResult, path: NDArray[np.float64], method: str, lim: ArmLimits, payload: float
) -> TimingResult:
    """``res`` (the timing of ``path`` through its via points) where its curve keeps within :data:`PATH_TOLERANCE` of
    the path's polyline; else the path timed leg by leg, at rest at each via point (a rest-to-rest leg runs along its
    straight joint line), the legs' pieces joined in one trajectory. Through via points a 4-3-4 curve swings wide of
    an OMPL path's corners: 3.8-4.0 deg on cluttered_table seed 41's transits, where the fingers then pushed the box
    14 mm before the grasp."""
    from kejia_arm.planning.trajectory.timing import time_path_in_limits

    assert res.trajectory is not None
    stray = path_stray(res.trajectory, path)
    if stray <= PATH_TOLERANCE:
        return res
    legs = []
    for a, b in zip(path[:-1], path[1:], strict=True):
        r = time_path_in_limits(np.array([a, b]), method, lim, payload_kg=payload)
        if not r.ok or r.trajectory is None:
            return replace(res, message=f"{res.message}; strays {math.degrees(stray):.1f} deg from the checked path"
                           f" (a leg alone could not be timed: {r.message})")
        legs.append(r.trajectory)
    traj = _joined(legs)
    leg_stray = path_stray(traj, path)
    if leg_stray >= stray:
        return replace(res, message=f"{res.message}; strays {math.degrees(stray):.1f} deg from the checked path")
    return replace(res, trajectory=traj, message=(
        f"{res.message}; timed leg by leg, at rest at each of {len(path) - 2} via points (through them the curve"
        f" strayed {math.degrees(stray):.1f} deg from the checked path; leg by leg {math.degrees(leg_stray):.2f} deg)"
    ), info={**res.info, "legs": len(legs), "stray_through_vias": stray, "stray": leg_stray})


def _joined(legs: list[TimedTrajectory]) -> TimedTrajectory:
    """One trajectory of ``legs`` played one after the other (each shifted to start where the one before ends)."""
    breaks, coeffs, knots, t = [np.array([0.0])], [], [], 0.0
    deg = max(tr.coeffs.shape[1] for tr in legs)
    for tr in legs:
        at = tr.shifted(t)
        breaks.append(at.breaks[1:])
        c = tr.coeffs
        if c.shape[1] < deg:  # the same polynomials, zero coefficients of the higher powers (ascending powers)
            c = np.concatenate([c, np.zeros((c.shape[0], deg - c.shape[1], c.shape[2]))], axis=1)
        coeffs.append(c)
        knots.append(at.knot_times)
        t += tr.duration
    return TimedTrajectory(np.concatenate(breaks), np.concatenate(coeffs), legs[0].method,
                           f"{len(legs)} rest-to-rest legs joined", np.concatenate(knots))

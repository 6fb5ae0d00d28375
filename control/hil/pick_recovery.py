"""The pick over CAN recovering from a fault without a restart (``run_pick(..., recovery=policy)`` on the
:class:`~kejia_arm.control.hil.hil_runner.CanPickStation`).

The fault itself is handled as in the reference move (:class:`~kejia_arm.control.hil.fault_recovery.RunRecovery`):
the drives reach their safe state, the cause must clear, the report (0x603F, 0x1001, 0x1003) is read and
acknowledged, the brakes close, the fault is reset (0x80 edge) and the drives are enabled again holding the
**measured** position. What differs is how the task goes on (:meth:`PickRecovery._resume`): the pick's
supervisor was playing one named segment (or waiting after one, e.g. for the gripper), so

1. the rest of that segment is taken from its planned path: the point of the path's polyline (through the via
   points the timed trajectory passes) nearest the measured position, on the leg the trajectory was on at the
   fault or a later one (the rejoin point: the quick stop ramps the joints past where the trajectory was, and
   the arm does not go back for it), then the path's via points after it up to the segment's end
   (:func:`resume_path`);
2. the straight joint line from the measured position to the rejoin point is checked with the pick's collision
   model as it was for that segment (:func:`segment_model`: fingers open before the grasp and touching allowed in
   the approach; the object attached to the closed fingers while it is carried; placed after the set-down); if it
   is not free, the project's transit planner (the joint line, else OMPL) plans the way back onto the path;
3. the new path is timed as the pick's segments are (:func:`~kejia_arm.planning.grasping.pick_plan.time_segments`,
   with the segment's payload), checked by the station's pre-flight against the drives' limits, and played from
   now; the supervisor then plays the rest of the plan as planned. The old set-point is never commanded.

The gripper's command is not touched: the fingers keep their commanded opening and force limit through the
recovery. While its drive is not enabled the simulated gripper's axis is held where it is (the reset's disable
voltage included), so a held object stays held.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.control.can.recovery import RecoveryPolicy
from kejia_arm.control.hil.fault_recovery import RecoveryRecord, RunRecovery
from kejia_arm.errors import ArmError, SafetyFault

#: A rejoin point closer than this (rad, max-norm) to the measured position is dropped: the line goes to the
#: next via point (the polyline's own leg, within this of the planned path).
JOIN_MERGE = 1e-3
#: A way back that stays in the contact the arm is in (no other) is accepted up to this long (rad, max-norm)
CONTACT_LINE = 5e-3
#: Via points closer than this (rad, max-norm) to the one before are dropped from the resumed path.
SAME_POINT = 1e-6


def rejoin_point(knots: NDArray[np.float64], knot_times: NDArray[np.float64], tau: float, q_now: NDArray[
    np.float64
]) -> tuple[NDArray[np.float64], int]:
    """Where the interrupted motion rejoins its path: the point nearest ``q_now`` (Euclidean, in joint space) on the
    legs of the polyline through ``knots`` from the one the trajectory was on at ``tau``
    (``knot_times``: when it passed each knot) to the end - never behind the fault: the quick stop ramps past
    where the trajectory was; and the index of the first knot after that point."""
    k = int(np.searchsorted(knot_times, tau, side="right"))
    if k >= len(knots):
        return knots[-1].copy(), len(knots)
    best: tuple[float, NDArray[np.float64], int] | None = None
    for j in range(max(k, 1), len(knots)):
        a, b = knots[j - 1], knots[j]
        d = b - a
        s = float(np.clip(np.dot(q_now - a, d) / max(float(np.dot(d, d)), 1e-18), 0.0, 1.0))
        p = a + s * d
        dist = float(np.linalg.norm(q_now - p))
        if best is None or dist < best[0] - 1e-12:
            best = (dist, p, j)
    assert best is not None
    return best[1], best[2]


def resume_path(q_now: NDArray[np.float64], join: NDArray[np.float64], rest: NDArray[np.float64]) -> NDArray[
    np.float64
]:
    """``q_now``, the rejoin point (dropped within :data:`JOIN_MERGE` of ``q_now``, unless it is the end), then
    ``rest`` (the via points after it); points within :data:`SAME_POINT` of the one before are dropped."""
    pts = [np.asarray(q_now, dtype=float)]
    if np.max(np.abs(join - pts[0])) > JOIN_MERGE or not len(rest):
        pts.append(np.asarray(join, dtype=float))
    for q in rest:
        pts.append(np.asarray(q, dtype=float))
    out = [pts[0]]
    for q in pts[1:]:
        if np.max(np.abs(q - out[-1])) > SAME_POINT:
            out.append(q)
    return np.array(out)


def way_back(cm: Any, q: NDArray[np.float64], target: NDArray[np.float64], settings: Any) -> tuple[
    NDArray[np.float64] | None, str
]:
    """The joint path from the measured ``q`` to the rejoin point ``target`` in the collision model ``cm``, and
    how it was found: the straight joint line where it is free (checked densely, as the planner checks); the line
    too where it only leaves a contact the arm is already in at ``q`` (its colliding points form its first stretch
    and collide in no pair that ``q`` does not: the lift's first steps, the carried object still on its support,
    as the planner accepted for the lift itself), or stays in that contact over at most :data:`CONTACT_LINE`;
    else the pick's transit planner (the joint line, else OMPL with the pick's settings); (None, why) when that
    fails too."""
    from kejia_arm.planning.grasping.pick_plan import transit
    from kejia_arm.planning.grasping.straight_moves import dense_path

    line = np.array([np.asarray(q, dtype=float), np.asarray(target, dtype=float)])
    D = dense_path(line)
    hit = np.asarray(cm.in_collision_batch(D), dtype=bool)
    if not hit.any():
        return line, "straight joint line (FCL-checked)"
    if hit[0]:
        first_free = len(hit) if hit.all() else int(np.argmin(hit))
        at_q = set(cm.check(line[0]).pairs)
        short = float(np.max(np.abs(line[1] - line[0]))) <= CONTACT_LINE
        if (first_free < len(hit) or short) and not hit[first_free:].any() and all(
            set(cm.check(p).pairs) <= at_q for p in D[1:first_free]
        ):
            touching = ", ".join(f"{a}-{b}" for a, b in sorted(at_q))
            return line, f"straight joint line (FCL-checked; no contact but the one it was in: {touching})"
    found, how = transit(cm, line[0], line[1], settings)
    return (None, how) if found is None else (np.asarray(found, dtype=float), how)


def segment_model(plan: Any, scene: Any, name: str, params: Any) -> Any:
    """The pick's collision model as the planner had it for segment ``name`` of ``plan`` in ``scene`` (the scene
    the planner was given): before the lift the fingers open (touching the object allowed in the approach); from
    the lift to the set-down the object attached to the closed fingers; after it the object where the set-down
    leaves it, the fingers open."""
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.system.kinematics.dh import fk

    c = plan.candidate
    names = [s.name for s in plan.segments]
    k = names.index(name) if name in names else 0
    held = [s.payload_kg > 0 for s in plan.segments]
    first_held = held.index(True) if any(held) else len(names)
    last_held = len(held) - 1 - held[::-1].index(True) if any(held) else -1
    cm = CollisionModel(scene, params, finger_position=c.finger_open)
    X_TO = np.asarray(c.X_TO)
    if k < first_held:
        if name == "approach":
            cm.allow_touch(plan.object_name)
    elif k <= last_held:
        cm.set_finger_position(c.finger_closed)
        cm.attach(plan.object_name, X_TO)
    else:
        q_placed = plan.segments[last_held].path[-1]
        X_WO = np.asarray(scene.X_WB) @ fk(params, q_placed) @ X_TO
        cm.attach(plan.object_name, X_TO)
        cm.detach(X_WO)
    return cm


class PickRecovery(RunRecovery):
    """The recovery of a pick over CAN (see the module doc). Called by the station session when the station
    stopped (``session.recover``): ``recovery(session, t_end)`` returns the sim time the session now waits to
    (the resumed motion's end plus what was left to wait after the interrupted one), or None when the run ends
    on the fault (the station's ``fault`` then says why it was not recovered)."""

    def __init__(
        self, policy: RecoveryPolicy, *, station: Any, session: Any, sim: Any, plan: Any, plan_scene: Any,
        scenario: Any,
    ) -> None:
        super().__init__(
            policy, arm=session.arm, sim=sim, ctx=session.ctx, loop=station.loop, hw=station.hw, traj=None,
            t_start=0.0, scenario=scenario, settle=0.0, enable_timeout=station.enable_timeout,
        )
        self.station, self.session, self.plan, self.plan_scene = station, session, plan, plan_scene
        self.settings = scenario.pick_plan_settings()
        # the drives' limits the station read at its set-up: no SDO read again
        self._drive_limits = list(station.segment_check.limits) if station.segment_check is not None else None
        self.records = station.recoveries  # the station reports them (stats["recoveries"])
        self._resumed: tuple[Any, Any] = (None, None)  # the last resumed motion: (its polynomial, TimedTrajectory)
        self._motion: tuple[str, float] = ("", 0.0)

    def __call__(self, session: Any, t_end: float) -> float | None:
        pp, t0, name, payload = session.motion
        self.traj, self.t_play = pp, t0
        self._motion = (name, payload)
        motion_end = t0 + pp.end_time() - pp.start_time()
        if self.hw.first_fault is None:  # stopped without a fault of the master's: nothing to recover from
            return None
        t_new: float = self.ctx.get_time()
        while self.hw.first_fault is not None:
            got = self.attempt()  # a new fault while enabling: attempted again (the window counts it)
            self.records[-1].detail = {**self._where(self.records[-1]), **self.records[-1].detail}
            if got is None:
                return None
            t_new = got
        rec = self.records[-1]
        after = max(0.0, t_end - max(rec.t_fault, motion_end))  # the settle or dwell left at the fault
        return t_new + after

    def _where(self, rec: RecoveryRecord) -> dict[str, Any]:
        """Where the pick was at the fault: the segment (or the start pose held), how far into it, the object held."""
        name, payload = self._motion
        t0, t1 = self.traj.start_time(), self.traj.end_time()
        tau = min(max(rec.t_fault - self.t_play, t0), t1)
        return {
            "segment": name or "(hold at the start)",
            "fraction": float((tau - t0) / max(t1 - t0, 1e-12)) if name else None,
            "object_held": payload > 0,
        }

    def _end(self, rec: RecoveryRecord, why: str) -> None:
        super()._end(rec, why)
        fault = self.hw.first_fault or SafetyFault(rec.fault, node=rec.node, code=rec.code)
        err = copy.copy(fault)
        err.args = (f"{fault}; not recovered: {why}",)
        self.station.fault = err

    def _resume(self, rec: RecoveryRecord) -> float | None:
        """The interrupted segment's rest from the measured position (see the module doc), checked and played."""
        from kejia_arm.planning.grasping.pick_plan import PickPlan, PickSegment, time_segments

        name, payload = self._motion
        q = self._measured()
        rec.q_resume = q.tolist()
        segs = {s.name: s for s in self.plan.segments}
        seg = segs.get(name)
        tau = min(max(rec.t_fault - self.t_play, self.traj.start_time()), self.traj.end_time())
        if seg is not None:
            # a second fault in a resumed segment (or while waiting after it): the resumed path's via points
            tt = self._resumed[1] if self.traj is self._resumed[0] else seg.timed()
            knot_t = np.asarray(tt.knot_times, dtype=float)
            knots = np.array([np.asarray(self.traj.value(t), dtype=float).ravel() for t in knot_t])
            join, k = rejoin_point(knots, knot_t, tau, q)
            rest = knots[k:]
        else:  # before the first segment: the start pose held
            join, rest = np.asarray(self.traj.value(self.traj.end_time()), dtype=float).ravel(), np.zeros((0, 6))
        path = resume_path(q, join, rest)
        cm = segment_model(self.plan, self.plan_scene, name if seg is not None else self.plan.segments[0].name,
                           self.settings.params)
        rec.detail = {**self._where(rec), "rejoin_distance": float(np.max(np.abs(join - q)))}
        if len(path) < 2:
            rec.outcome, rec.first_setpoint_error, rec.replanned_s = "recovered", 0.0, 0.0
            rec.detail["way_back"] = "already on the path's end"
            return self.ctx.get_time()
        way, how = way_back(cm, q, path[1], self.settings)
        if way is None:
            self._end(rec, f"no collision-free way back onto the {name or 'start'} path: {how}")
            return None
        full = np.vstack([way, path[2:]])
        rec.detail["way_back"] = how
        piece = PickSegment(name or "hold", full, how, payload)
        ok, why = time_segments(PickPlan(True, "", self.plan.object_name, segments=[piece]), self.settings)
        if not ok:
            self._end(rec, f"timing the rest of {name}: {why}")
            return None
        pp = piece.timed().to_piecewise_polynomial()
        self._resumed = (pp, piece.timed())
        try:
            self.station.preflight(pp, f"{name} (resumed)", payload)
        except ArmError as e:
            rec.preflight_ok = False
            self._end(rec, f"the resumed motion fails the pre-flight: {e}")
            return None
        rec.preflight_ok = True
        now = self.ctx.get_time()
        rec.outcome = "recovered"
        rec.first_setpoint_error = float(np.max(np.abs(np.asarray(pp.value(pp.start_time())).ravel() - q)))
        rec.replanned_s = float(pp.end_time() - pp.start_time())
        t0 = now - pp.start_time()
        self.traj, self.t_play = pp, t0
        self.session.motion = (pp, t0, name, payload)
        m = self.hw.master
        m._event(int(m.ex.cycle_now), "recovery",
                 f"{name}: resumed from the measured position ({how}), {rec.replanned_s:.3f} s to the segment's end")
        return float(self.arm.play(self.ctx, pp, t0))


class RecoverHook:
    """The station session's ``recover`` for a pick of ``plan`` on the CAN ``station``: its :class:`PickRecovery`
    is made at the first fault (the session's diagram and simulator exist by then) and kept for the run;
    :meth:`use` points it at another plan (the pick played again after the place:
    :func:`~kejia_arm.control.pick_task.place_again`)."""

    def __init__(self, policy: RecoveryPolicy, station: Any, plan: Any, plan_scene: Any, scenario: Any) -> None:
        self.policy, self.station, self.scenario = policy, station, scenario
        self.plan, self.plan_scene = plan, plan_scene
        self.recovery: PickRecovery | None = None

    def use(self, plan: Any, plan_scene: Any) -> None:
        """From now on a fault resumes the segments of ``plan`` (planned in ``plan_scene``)."""
        self.plan, self.plan_scene = plan, plan_scene
        if self.recovery is not None:
            self.recovery.plan, self.recovery.plan_scene = plan, plan_scene

    def __call__(self, session: Any, t_end: float) -> float | None:
        if self.recovery is None:
            self.recovery = PickRecovery(self.policy, station=self.station, session=session, sim=session.simulator,
                                         plan=self.plan, plan_scene=self.plan_scene, scenario=self.scenario)
        return self.recovery(session, t_end)


def recover_hook(policy: RecoveryPolicy, station: Any, plan: Any, plan_scene: Any, scenario: Any) -> RecoverHook:
    """The :class:`RecoverHook` of a pick of ``plan`` on the CAN ``station``."""
    return RecoverHook(policy, station, plan, plan_scene, scenario)


def held_through_a_fault(records: list[RecoveryRecord]) -> bool:
    """Whether a recovered fault of the run stopped the arm while the fingers held the object."""
    return any(r.outcome == "recovered" and r.detail.get("object_held") for r in records)

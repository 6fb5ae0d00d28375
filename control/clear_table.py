"""The clear-the-table task: every object of a scene picked and placed in one run, looking again after each pick.

A task is one :class:`~kejia_arm.control.station_session.StationSession` (one simulation, one Meshcat recording)
and a list of stages. First the task-level stages: **look** (one camera frame, every object's pose estimated:
:func:`look_all`) and **order** (:func:`order_objects`: the next object to pick). Then, for that object, the
stages of ``task.clear.stages`` (:data:`~kejia_arm.control.task_settings.CLEAR_STAGES`), each a function of
:data:`STAGES` that returns None to go on or a :class:`Stop`:

* ``look_again`` — a fresh frame (unless the last was taken at this instant after a pick): every remaining object
  re-estimated, an object that moved by more than :data:`MOVED` since it was last seen says so (re-estimated);
* ``plan`` — :func:`~kejia_arm.control.pick_task.plan_and_time` (the pick's own planning and timing step) on the
  scene as the camera sees it, to the object's target or to a free spot of the bin
  (:func:`~kejia_arm.planning.grasping.task_scenes.bin_targets`, the emptiest first), avoiding grasps that missed;
* ``approach`` / ``lift`` / ``transport`` / ``place`` / ``retreat`` — the plan's segments by
  :func:`~kejia_arm.control.pick_task.play_plan` (to_pregrasp + approach, lift, transport, set_down,
  retreat + return), the pick's own playing step;
* ``grasp`` — the fingers closed; a finger travel short of the grasp's by more than
  ``task.clear.grasp_opening_tolerance`` is a missed grasp (the fingers closed on nothing);
* ``verify_grasp`` — after the lift, the fingers' travel again (a slip) and the camera: colour points of the
  object still standing where it stood (:func:`still_there`) are a missed grasp;
* ``check_placed`` — a fresh frame: the object seen in the bin or within :data:`SEEN_PLACED` of its target; seen
  elsewhere it was dropped (picked again from there), not seen it is reported lost.

A missed grasp backs off (:func:`back_off`: the fingers opened, the played segments in reverse) and is retried
after looking again with the next grasp candidate; after ``task.clear.attempts`` it fails. An object that
cannot be picked or planned now (out of reach, blocked, not seen) is deferred until another object has left the
table, and skipped with its reason when nothing else is left. The task goes on with the rest.

The verdict (:func:`judge_task`) is taken on the simulated objects at the end, never on the plan or the camera:
in the bin (:func:`~kejia_arm.planning.grasping.task_scenes.in_bin`) or within
:data:`~kejia_arm.control.pick_task.PLACE_TOLERANCE` of the target with a lift of
:data:`~kejia_arm.control.pick_task.LIFT_SUCCESS` (:func:`~kejia_arm.control.pick_task.judge_pick`), and every
object that ended below its support (off the table, on the floor) is listed, with whether the task reported it.

Frames and the judge's poses come from the station (``camera_images``, ``object_poses`` of
:class:`~kejia_arm.control.station_session.PickStation`): the task runs alike over CAN (``kejia-arm hil --task``).
The single-object pick (:func:`~kejia_arm.control.pick_task.run_pick`) shares the planning, playing and judging
steps; ``task.clear.objects: 0`` with a one-object scene is the one-object case of this task.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import Meshcat

from kejia_arm.control.pick_task import (
    PLACE_TOLERANCE,
    PickStatus,
    PlayedPlan,
    close_gripper,
    judge_pick,
    object_positions_at,
    plan_and_time,
    play_plan,
)
from kejia_arm.control.scenario import Scenario
from kejia_arm.control.station_session import StationSession, open_station
from kejia_arm.errors import ScenarioError
from kejia_arm.planning.grasping.pick_plan import PickPlan, PickSegment, time_segments
from kejia_arm.planning.grasping.placement import footprint_radius, others_grown
from kejia_arm.planning.grasping.task_order import order_score
from kejia_arm.planning.grasping.task_scenes import Bin, bin_targets, find_bin, generate_scene, in_bin, upright
from kejia_arm.planning.world.scene import GraspableObject, Scene, shape_half_height

#: m an estimate may differ from the last one before the object counts as moved (about the estimate's p95)
MOVED = 0.008
#: m from its target within which the camera must see a placed object; farther, it is picked again from where it
#: stands and placed again (the judge's tolerance is 1 cm; the estimate's p95 error is about MOVED: the lying box
#: was set down 14-15 mm off and seen 13-14 mm off, accepted at the 2 cm this was)
SEEN_PLACED = 0.008
#: colour points within the object's old footprint, low above its support, that mean it is still there
STILL_THERE_POINTS = 30
#: m below which an object's centre has left its support (off the table, on the floor)
OFF_SUPPORT = 0.05
#: bin targets planned at most per attempt
BIN_TARGETS_TRIED = 6
#: m every other object is grown by in the plan's collision checks (tried first, then not grown): a carried cylinder
#: turning upright in its set-down swept within 4 mm of a neighbour in the bin standing 4 mm off its plan: tipped both
NEIGHBOUR_MARGIN = 0.006


class ObjectStatus(StrEnum):
    """What became of one object of the task."""

    PLACED = "placed"
    SKIPPED = "skipped"  # not tried to the end: out of reach, never planned, not seen
    FAILED = "failed"  # tried and not placed: missed every attempt, dropped, lost, or the judge said so


@dataclass
class Stop:
    """A stage's outcome that ends the object's stages: ``retry`` (look again and try again, one attempt spent),
    ``defer`` (try after another object has left), ``skip`` / ``fail`` (done with it), ``placed`` (seen placed),
    ``unconfirmed`` (set down, but not seen after it: the judge decides)."""

    kind: str
    reason: str


@dataclass
class ObjectRecord:
    """One object of the task: what the task saw and did, and the verdict. Lengths m, times s."""

    name: str
    status: str = ""
    reason: str = ""
    placement_error: float = math.nan
    time: float = 0.0
    attempts: int = 0
    notes: list[str] = field(default_factory=list)
    estimate: NDArray[np.float64] | None = None  # the last estimate of its pose (W)
    seen_status: str = ""
    target: NDArray[np.float64] | None = None  # the place pose of the plan that was played last
    avoid: list[NDArray[np.float64]] = field(default_factory=list)  # X_TO of grasps that missed
    played: PlayedPlan | None = None  # the attempt that lifted it (for the judge's lift)
    task_says: str = ""  # what the task concluded ("placed", "lost: ...", ...)
    deferred_at: int = -1  # how many objects had left when it was deferred
    done: bool = False
    lift_height: float = math.nan
    p_final: list[float] = field(default_factory=list)
    seen_at_end: str = ""  # what the final look found amiss ("" where it was left, or not looked)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "status": self.status,
            "reason": self.reason,
            "placement_error": self.placement_error if math.isfinite(self.placement_error) else None,
            "time": self.time,
            "attempts": self.attempts,
            "task_says": self.task_says,
            "lift_height": self.lift_height if math.isfinite(self.lift_height) else None,
            "p_final": self.p_final,
            "target": None if self.target is None else np.round(self.target[:3, 3], 5).tolist(),
            "seen_at_end": self.seen_at_end,
            "notes": self.notes,
        }


@dataclass
class TaskResult:
    """The task's outcome: per object, totals, times (s) and what the judge found off the supports."""

    scene: str
    place: str
    objects: list[ObjectRecord]
    sim_time: float = 0.0
    wall_time: float = 0.0
    times: dict[str, float] = field(default_factory=dict)
    left_off: list[str] = field(default_factory=list)  # objects that ended below their support
    unreported: list[str] = field(default_factory=list)  # of those, the ones the task did not report
    fault: str = ""
    seed: int = 0
    station: dict[str, Any] = field(default_factory=dict)  # over CAN: the station's statistics, logs, drives' ends

    def count(self, status: str) -> int:
        """How many objects ended with ``status`` (an :class:`ObjectStatus` or its value)."""
        return sum(1 for r in self.objects if r.status == status)

    @property
    def ok(self) -> bool:
        return not self.fault and all(r.status == ObjectStatus.PLACED for r in self.objects)

    def as_dict(self) -> dict[str, Any]:
        return {
            "scene": self.scene,
            "place": self.place,
            "seed": self.seed,
            "objects": [r.as_dict() for r in self.objects],
            "placed": self.count(ObjectStatus.PLACED),
            "skipped": self.count(ObjectStatus.SKIPPED),
            "failed": self.count(ObjectStatus.FAILED),
            "total": len(self.objects),
            "left_off": self.left_off,
            "unreported": self.unreported,
            "fault": self.fault,
            "sim_time": self.sim_time,
            "wall_time": self.wall_time,
            "real_time_factor": self.sim_time / self.wall_time if self.wall_time > 0 else None,
            "times": self.times,
            "ok": self.ok,
            **({"station": self.station} if self.station else {}),
        }


Hook = Callable[["TaskRun", "ObjectRecord | None"], None]


@dataclass
class TaskRun:
    """What the stages share: the scenario, the true scene (the simulation's), the session, what was seen."""

    scenario: Scenario
    scene: Scene
    session: StationSession
    q_start: NDArray[np.float64]
    bin: Bin | None
    records: dict[str, ObjectRecord]
    say: Callable[[str], None]
    hooks: Mapping[str, Hook] = field(default_factory=dict)
    q: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))  # where the arm was sent last
    seen_at: float = -1.0  # sim time of the last frame
    left: int = 0  # objects done so far
    plan: PickPlan | None = None
    played: PlayedPlan | None = None
    played_names: list[str] = field(default_factory=list)
    times: dict[str, float] = field(default_factory=dict)
    #: lifts (m) a plan is tried with, in turn: ``task.clear.lift_height``, then ``task.lift_height``
    lifts: tuple[float, ...] = (0.09, 0.06)

    # -------------------------------------------------------------- the world as the task sees it
    def model(self) -> Scene:
        """The scene as the task knows it: every object at its last estimate, a placed object not seen since at
        the pose it was set down to; objects never seen are left out."""
        objs = []
        for o in self.scene.objects:
            rec = self.records[o.name]
            placed = rec.done and rec.status == ObjectStatus.PLACED
            X = rec.estimate if rec.estimate is not None else (rec.target if placed else None)
            if X is not None:
                objs.append(replace(o, X_WO=np.array(X)))
        return replace(self.scene, objects=tuple(objs))

    def plant_pose(self, name: str) -> NDArray[np.float64]:
        """The simulated object's pose as the station reports it (for the judge and for injected faults)."""
        return self.session.station.object_poses(self.session.ctx)[name]

    def move_object(self, name: str, X_WO: NDArray[np.float64]) -> None:
        """Put the simulated object at ``X_WO``, at rest (fault injection: a nudge, a grasp made to miss)."""
        from pydrake.math import RigidTransform
        from pydrake.multibody.math import SpatialVelocity

        plant, pc = self._plant()
        body = plant.GetBodyByName(name)
        plant.SetFreeBodyPose(pc, body, RigidTransform(np.asarray(X_WO, dtype=float)))
        plant.SetFreeBodySpatialVelocity(pc, body, SpatialVelocity(np.zeros(6)))

    def _plant(self) -> tuple[Any, Any]:
        from kejia_arm.control.station import station_plant

        arm = self.session.arm
        assert arm is not None, "the session is not open"
        plant = station_plant(arm.station)
        if plant is None:
            raise ScenarioError("the task's station has no simulated plant")
        return plant, plant.GetMyMutableContextFromRoot(self.session.ctx)

    def hook(self, stage: str, rec: ObjectRecord | None) -> None:
        h = self.hooks.get(stage)
        if h is not None:
            h(self, rec)


# ------------------------------------------------------------------ perception
def look_all(run: TaskRun, names: list[str]) -> dict[str, Any]:
    """One camera frame of the running station, every object of ``names`` estimated from it (with the camera
    off: the simulated poses). Each record gets the estimate, and a note where it moved by more than
    :data:`MOVED`; returns the estimates by name (``PoseEstimate``) and the frame's cloud under ``"_cloud"``."""
    from kejia_arm.control.camera import intrinsics
    from kejia_arm.planning.perception.object_pose import estimate_object_pose
    from kejia_arm.planning.perception.point_cloud import depth_to_cloud

    t0 = time.perf_counter()
    sc = run.scenario
    out: dict[str, Any] = {}
    run.seen_at = run.session.now
    if not sc.camera.enabled:
        for n in names:
            _update(run, run.records[n], run.plant_pose(n), "ok (camera off: simulated pose)")
        return out
    rgb, depth, X_WC = run.session.station.camera_images(run.session.ctx)
    cloud = depth_to_cloud(depth, intrinsics(sc.camera), X_WC, rgb)
    out["_cloud"] = cloud
    for n in names:
        obj = run.scene.object(n)
        est = estimate_object_pose(cloud, obj.shape, obj.color, X_WC[:3, 3], seed=sc.seed)
        out[n] = est
        rec = run.records[n]
        rec.seen_status = est.status.value
        if est.ok and est.X_WO is not None:
            _update(run, rec, np.array(est.X_WO), est.message)
        else:
            rec.notes.append(f"not seen at {run.session.now:.1f} s: {est.status.value}: {est.message}")
    run.times["perception"] = run.times.get("perception", 0.0) + time.perf_counter() - t0
    return out


def _update(run: TaskRun, rec: ObjectRecord, X: NDArray[np.float64], message: str) -> None:
    if rec.estimate is not None and not rec.done:
        moved = float(np.linalg.norm(X[:3, 3] - rec.estimate[:3, 3]))
        if moved > MOVED:
            rec.notes.append(f"moved {moved * 1000:.0f} mm since it was last seen: re-estimated")
            run.say(f"{rec.name} moved {moved * 1000:.0f} mm: re-estimated")
    rec.estimate = X
    rec.seen_status = "ok"


def still_there(cloud: Any, obj: GraspableObject, X_WO: NDArray[np.float64]) -> int:
    """Colour points of ``obj`` inside its footprint circle at ``X_WO`` and between 5 and 30 mm above its bottom:
    what of it the camera sees still standing there (a lifted object is ``task.lift_height`` higher)."""
    from kejia_arm.planning.perception.object_pose import COLOR_TOLERANCE, chromaticity

    if cloud is None or cloud.colors is None:
        return 0
    P = cloud.points
    bottom = float(X_WO[2, 3]) - shape_half_height(obj.shape)
    near = np.linalg.norm(P[:, :2] - X_WO[:2, 3], axis=1) < footprint_radius(obj.shape) + 0.005
    low = (P[:, 2] > bottom + 0.005) & (P[:, 2] < bottom + 0.03)
    colour = np.linalg.norm(chromaticity(cloud.colors) - chromaticity(obj.color), axis=1) < COLOR_TOLERANCE
    return int(np.count_nonzero(near & low & colour))


# ------------------------------------------------------------------ ordering
def order_objects(run: TaskRun) -> ObjectRecord | None:
    """The next object (:func:`order_score`, highest first) among those not done and not deferred since the last
    object left; one that cannot be picked now (out of reach, blocked, not seen) is deferred with its reason. None
    when nothing is left to try now."""
    model = run.model()
    best: tuple[float, ObjectRecord] | None = None
    waiting = [r.name for r in run.records.values() if not r.done and r.estimate is not None]
    cands: dict[str, Any] = {}  # each object's grasp candidates, shared by the scores
    for rec in run.records.values():
        if rec.done or rec.deferred_at == run.left:
            continue
        if rec.estimate is None:
            rec.deferred_at = run.left
            rec.reason = (
                "seen, but the standing model does not fit it (knocked over?)"
                if rec.seen_status == "fit_failed"
                else f"not seen ({rec.seen_status or 'no estimate'})"
            )
            continue
        if not upright(rec.estimate):
            _finish(run, rec, Stop("skip", "not upright (knocked over?): the grasp planner takes standing objects"))
            continue
        score, why = order_score(
            model, rec.name, run.scenario.arm_params(), run.q, run.bin is not None, waiting, cands
        )
        if score == -math.inf:  # tried again once another object has left (a new estimate, more room)
            rec.deferred_at, rec.reason = run.left, why
            continue
        if best is None or score > best[0]:
            best = (score, rec)
    if best is not None:
        run.say(f"next: {best[1].name} (score {best[0]:.2f})")
        return best[1]
    return None


# ------------------------------------------------------------------ the object stages
def stage_look_again(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    if run.session.now > run.seen_at or rec.estimate is None or run.left == 0:
        look_all(run, [r.name for r in run.records.values() if not r.done])
    if rec.estimate is None or rec.seen_status != "ok":  # not planned on an old estimate
        return Stop("defer", f"not seen now ({rec.seen_status})")
    return None


def _occupied(run: TaskRun, rec: ObjectRecord) -> list[tuple[NDArray[np.float64], float]]:
    """What stands in the bin (xy, footprint radius): the objects placed there, where last seen or planned."""
    out = []
    for r in run.records.values():
        X = r.estimate if r.estimate is not None else r.target
        if r is rec or X is None or run.bin is None:
            continue
        if in_bin(run.bin, run.scene.object(r.name), X)[0]:
            out.append((np.asarray(X)[:2, 3], footprint_radius(run.scene.object(r.name).shape)))
    return out


def stage_plan(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    t0 = time.perf_counter()
    model = run.model()
    obj = model.object(rec.name)
    targets = (
        bin_targets(run.bin, obj, _occupied(run, rec), BIN_TARGETS_TRIED, np.asarray(run.scene.X_WB)[:2, 3])
        if run.bin is not None
        else [obj.X_WO_place]
    )
    if not targets:
        return Stop("defer", "no free spot left in the bin")
    why = ""
    for margin, lift in ((m, h) for m in (NEIGHBOUR_MARGIN, 0.0) for h in dict.fromkeys(run.lifts)):
        sc = copy.deepcopy(run.scenario)
        sc.task.lift_height = lift
        for X_target in targets:
            scene = others_grown(model, rec.name, margin, X_target)
            plan, status, message, _ = plan_and_time(scene, rec.name, run.q, sc, run.say, rec.avoid)
            if status is None:
                run.plan, run.played, run.played_names = plan, PlayedPlan(), []
                rec.target = np.array(X_target)
                if (margin, lift) != (NEIGHBOUR_MARGIN, run.lifts[0]):
                    rec.notes.append(f"planned with a {lift * 100:.0f} cm lift, others grown {margin * 1000:.0f} mm")
                run.times["planning"] = run.times.get("planning", 0.0) + time.perf_counter() - t0
                return None
            why = f"{status.value}: {message}"
    run.times["planning"] = run.times.get("planning", 0.0) + time.perf_counter() - t0
    return Stop("defer", why)


def _play(run: TaskRun, names: tuple[str, ...]) -> None:
    assert run.plan is not None and run.played is not None
    play_plan(run.session, run.plan, run.scenario, run.played, run.say, only=names)
    run.played_names += [s.name for s in run.plan.segments if s.name in names]
    last = [s for s in run.plan.segments if s.name in names]
    if last:
        run.q = np.asarray(last[-1].path[-1], dtype=float)


def stage_approach(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    _play(run, ("to_pregrasp", "approach"))
    return None


def _expected_travel(run: TaskRun) -> float:
    assert run.plan is not None and run.plan.candidate is not None
    return float(run.plan.candidate.finger_closed)


def stage_grasp(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    assert run.plan is not None and run.played is not None
    rec.attempts += 1
    close_gripper(run.session, run.scenario, run.plan)
    run.played.gripper = "close"
    _force, opening = run.session.gripper_measured()
    tol = run.scenario.task.clear.grasp_opening_tolerance
    if opening < _expected_travel(run) - tol:
        return _missed(
            run,
            rec,
            f"the fingers closed on nothing ({opening * 1000:.1f} mm per finger, "
            f"the grasp needs {_expected_travel(run) * 1000:.1f} mm)",
        )
    return None


def stage_lift(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    _play(run, ("lift",))
    return None


def stage_verify_grasp(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    assert run.played is not None and rec.estimate is not None
    tol = run.scenario.task.clear.grasp_opening_tolerance
    opening = run.played.grip_opening if math.isfinite(run.played.grip_opening) else run.session.gripper_measured()[1]
    if opening < _expected_travel(run) - tol:
        return _missed(run, rec, f"the object slipped out during the lift ({opening * 1000:.1f} mm per finger)")
    if run.scenario.camera.enabled:
        seen = look_all(run, [])
        n = still_there(seen.get("_cloud"), run.scene.object(rec.name), rec.estimate)
        if n >= STILL_THERE_POINTS:
            return _missed(run, rec, f"the camera still sees it where it stood ({n} points): not lifted")
    return None


def _missed(run: TaskRun, rec: ObjectRecord, why: str) -> Stop:
    """A missed grasp: its grasp avoided from now on, the arm backed off; retry (or fail after the last attempt)."""
    assert run.plan is not None and run.plan.candidate is not None
    rec.avoid.append(np.asarray(run.plan.candidate.X_TO))
    rec.notes.append(f"attempt {rec.attempts}: missed grasp: {why}")
    run.say(f"{rec.name}: missed grasp: {why}")
    back_off(run)
    if rec.attempts >= run.scenario.task.clear.attempts:
        return Stop("fail", f"missed grasp in each of {rec.attempts} attempts; the last: {why}")
    return Stop("retry", f"missed grasp: {why}")


def back_off(run: TaskRun) -> None:
    """Open the fingers and play the segments played so far in reverse (each was collision-checked forward)."""
    assert run.plan is not None and run.played is not None
    segs = {s.name: s for s in run.plan.segments}
    back = [
        PickSegment(f"back_{n}", np.asarray(segs[n].path, dtype=float)[::-1].copy(), "reversed " + n)
        for n in reversed(run.played_names)
    ]
    if not back:
        return
    back[0].gripper_before = "open"
    plan = PickPlan(True, "back off", run.plan.object_name, segments=back, finger_open=run.plan.finger_open)
    ok, msg = time_segments(plan, run.scenario.pick_plan_settings())
    if not ok:
        raise ScenarioError(f"the back-off could not be timed: {msg}")
    played = PlayedPlan(gripper="close")
    play_plan(run.session, plan, run.scenario, played, run.say)
    run.q = np.asarray(back[-1].path[-1], dtype=float)
    run.played_names = []


def stage_transport(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    _play(run, ("transport",))
    return None


def stage_place(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    _play(run, ("set_down",))
    return None


def stage_retreat(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    _play(run, ("retreat", "return"))
    rec.played = run.played
    return None


def stage_check_placed(run: TaskRun, rec: ObjectRecord) -> Stop | None:
    assert rec.target is not None
    rec.estimate = None
    look_all(run, [r.name for r in run.records.values() if not r.done])
    X = rec.estimate
    if X is None:  # hidden from the camera (by the arm, a wall, a neighbour) or gone: said, judged at the end
        return Stop("unconfirmed", f"not seen after the place ({rec.seen_status}): hidden, or dropped out of view")
    obj = run.scene.object(rec.name)
    if run.bin is not None:
        ok, where = in_bin(run.bin, obj, X)
        if ok:
            return Stop("placed", f"seen {where}")
    else:
        err = float(np.linalg.norm(X[:3, 3] - rec.target[:3, 3]))
        if err <= SEEN_PLACED:
            return Stop("placed", f"seen {err * 1000:.1f} mm from its target")
    msg = f"dropped: seen at {np.round(X[:3, 3], 3).tolist()} after the place"
    rec.notes.append(msg)
    if not upright(X):
        return Stop("fail", f"{msg}, knocked over")
    if rec.attempts >= run.scenario.task.clear.attempts:
        return Stop("fail", msg)
    return Stop("retry", msg)


#: the object stages by name (see the module docstring)
STAGES: dict[str, Callable[[TaskRun, ObjectRecord], Stop | None]] = {
    "look_again": stage_look_again,
    "plan": stage_plan,
    "approach": stage_approach,
    "grasp": stage_grasp,
    "lift": stage_lift,
    "verify_grasp": stage_verify_grasp,
    "transport": stage_transport,
    "place": stage_place,
    "retreat": stage_retreat,
    "check_placed": stage_check_placed,
}


def _finish(run: TaskRun, rec: ObjectRecord, stop: Stop) -> None:
    rec.done = True
    rec.task_says = f"{stop.kind}: {stop.reason}"
    rec.status = {"placed": ObjectStatus.PLACED, "unconfirmed": ObjectStatus.PLACED, "skip": ObjectStatus.SKIPPED}.get(
        stop.kind, ObjectStatus.FAILED
    )
    rec.reason = stop.reason
    run.left += 1
    run.say(f"{rec.name}: {rec.task_says}")


def run_object(run: TaskRun, rec: ObjectRecord, stages: list[str]) -> None:
    """The object's stages in order until one stops; what the stop means for the object (see :class:`Stop`)."""
    t0 = time.perf_counter()
    stop: Stop | None = None
    for name in stages:
        stop = STAGES[name](run, rec)
        run.hook(name, rec)
        if stop is not None:
            break
    rec.time += time.perf_counter() - t0
    if stop is None:
        stop = Stop("placed", "every stage ran (check_placed not among the stages)")
    if stop.kind == "retry":
        rec.reason = stop.reason
    elif stop.kind == "defer":  # tried again once another object has left; skipped at the end if never
        rec.deferred_at, rec.reason = run.left, stop.reason
    else:
        _finish(run, rec, stop)


# ------------------------------------------------------------------ the task
def task_scene(scenario: Scenario) -> Scene:
    """The task's scene: ``scenario.scene``, its objects replaced by ``task.clear.objects`` generated ones.

    A generated scene must also be seen: with the camera on, every object estimated from the start pose's frame
    (:func:`unseen_at_start`); else it is drawn again (seed ``seed * 7919 + k``, k = 1, 2, ...), at most
    :data:`VIEW_TRIES` times. An object the camera cannot see is not in the task's picture of the world, and the
    arm would meet it."""
    from kejia_arm.control.station import load_scene_for
    from kejia_arm.errors import InputError

    scene = load_scene_for(scenario)
    ct = scenario.task.clear
    if not ct.objects:
        return scene
    targets = {"": None, "bin": False, "target": True}[ct.place]
    hidden: list[str] = []
    for k in range(VIEW_TRIES):
        seed = scenario.seed if k == 0 else scenario.seed * 7919 + k
        g = generate_scene(scene, ct.objects, seed, scenario.arm_params(), lying=ct.lying, targets=targets)
        hidden = unseen_at_start(scenario, g) if scenario.camera.enabled else []
        if not hidden:
            return replace(g, name=f"{scene.name}_seed{scenario.seed}")
    raise InputError(
        f"{scene.source}: no scene of {ct.objects} objects with every object in view in {VIEW_TRIES} draws "
        f"(hidden in the last: {', '.join(hidden)})"
    )


#: scenes drawn at most by :func:`task_scene` until every object is in view
VIEW_TRIES = 8


def unseen_at_start(scenario: Scenario, scene: Scene) -> list[str]:
    """The objects of ``scene`` the camera does not estimate from one frame with the arm at the scene's start
    configuration and the fingers open (the task's first look)."""
    from kejia_arm.control.camera import intrinsics
    from kejia_arm.control.perceive import camera_images
    from kejia_arm.control.station import make_station, station_plant
    from kejia_arm.planning.perception.object_pose import estimate_object_pose
    from kejia_arm.planning.perception.point_cloud import depth_to_cloud
    from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS

    st = make_station(replace(scenario, driver="simulated"), scene=scene)  # the camera's view, whatever the driver
    ctx = st.CreateDefaultContext()
    plant = station_plant(st)
    assert plant is not None
    pc = plant.GetMyMutableContextFromRoot(ctx)
    inst = plant.GetModelInstanceByName("kejia_arm")
    q0 = scene.q_start if scene.q_start is not None else np.zeros(6)
    for j, q in zip(ARM_JOINTS, np.asarray(q0, dtype=float), strict=True):
        plant.GetJointByName(j, inst).set_angle(pc, float(q))
    for j in FINGER_JOINTS:
        plant.GetJointByName(j, inst).set_translation(pc, float(scenario.gripper.open_width))
    rgb, depth, X_WC = camera_images(st, ctx)
    cloud = depth_to_cloud(depth, intrinsics(scenario.camera), X_WC, rgb)
    return [
        o.name
        for o in scene.objects
        if not estimate_object_pose(cloud, o.shape, o.color, X_WC[:3, 3], seed=scenario.seed).ok
    ]


def final_look(run: TaskRun) -> None:
    """A last frame once every object is done. A placed object seen out of the bin, or off its target by more than
    ``PLACE_TOLERANCE``, or not seen (unless never seen since its place: ``unconfirmed``) is ``failed``; one not
    placed and gone from (or moved off) its last estimate keeps its status, its reason extended. What was found is
    ``seen_at_end`` (reported by the task)."""
    last = {n: (r.estimate if r.estimate is not None else r.target) for n, r in run.records.items()}
    for r in run.records.values():
        r.estimate = None
    look_all(run, list(run.records))
    for rec in run.records.values():
        X, prev, obj = rec.estimate, last[rec.name], run.scene.object(rec.name)
        if rec.status == ObjectStatus.PLACED and rec.target is not None:
            if X is None:
                if rec.task_says.startswith("unconfirmed"):
                    continue
                found = f"not seen at the end where it was placed ({rec.seen_status}): knocked off, or hidden"
            elif run.bin is not None:
                ok, where = in_bin(run.bin, obj, X)
                found = "" if ok else f"seen at the end out of place: {where}"
            else:
                err = float(np.linalg.norm(X[:3, 3] - rec.target[:3, 3]))
                found = "" if err <= PLACE_TOLERANCE else f"seen at the end {err * 1000:.0f} mm from its target"
            if found:
                rec.status, rec.reason = ObjectStatus.FAILED, found
                rec.task_says = f"{rec.task_says}; then fail: {found}"
        elif prev is not None:
            moved = math.inf if X is None else float(np.linalg.norm(X[:3, 3] - prev[:3, 3]))
            found = (
                "" if moved <= MOVED
                else "not seen at the end" if X is None
                else f"seen at the end {moved * 1000:.0f} mm from where it was last seen"
            )
            if found:
                rec.reason = f"{rec.reason}; {found}"
        else:
            found = ""
        if found:
            rec.seen_at_end = found
            rec.notes.append(found)
            run.say(f"{rec.name}: {found}")


def place_mode(scenario: Scenario, scene: Scene) -> tuple[str, Bin | None]:
    b = find_bin(scene)
    mode = scenario.task.clear.place or ("bin" if b is not None else "target")
    if mode == "bin" and b is None:
        raise ScenarioError(f"{scenario.source}: field 'task.clear.place': the scene {scene.name!r} has no bin")
    return mode, (b if mode == "bin" else None)


def run_task(
    scenario: Scenario,
    *,
    scene: Scene | None = None,
    meshcat: Meshcat | None = None,
    progress: Callable[[str], None] | None = None,
    hooks: Mapping[str, Hook] | None = None,
    **can: Any,
) -> TaskResult:
    """Run the clear-the-table task of ``scenario`` (on ``scene`` if given, else :func:`task_scene`) on its
    station (``driver``; ``can``: ``lockstep``, ``log_dir``, ``faults`` of :func:`open_station`, the CAN
    station's statistics in the result's ``station``); see the module docstring. ``hooks``: functions called
    after the stage of that name (``look`` and ``order`` included) with the run and the object (fault injection)."""
    from kejia_arm.system.kinematics.dh import HOME_Q

    say = progress or (lambda _m: None)
    wall0 = time.perf_counter()
    scene = scene if scene is not None else task_scene(scenario)
    mode, b = place_mode(scenario, scene)
    q_start = np.asarray(scene.q_start if scene.q_start is not None else HOME_Q, dtype=float)
    records = {o.name: ObjectRecord(o.name) for o in scene.objects}
    station = open_station(
        scenario, scene, q_start, scenario.gripper.open_width, progress=say, drives_scene="task", **can
    )
    session = StationSession(station, meshcat)
    run = TaskRun(scenario, scene, session, q_start, b, records, say, hooks or {}, q=q_start.copy())
    run.lifts = (scenario.task.clear.lift_height, scenario.task.lift_height)
    stages = list(scenario.task.clear.stages)
    finals: dict[str, NDArray[np.float64]] = {}
    with session:
        session.open(q_start, scenario.gripper.open_width, scenario.gripper.force_limit)
        look_all(run, list(records))
        run.hook("look", None)
        while True:
            rec = order_objects(run)
            run.hook("order", rec)
            if rec is None:
                break
            run_object(run, rec, stages)
        for rec in records.values():
            if not rec.done:
                _finish(run, rec, Stop("skip", rec.reason or "never tried"))
        final_look(run)
        run.hook("final_look", None)
        finals = {n: run.plant_pose(n) for n in records}
    session.finish()
    result = TaskResult(scene.name, mode, list(records.values()), seed=scenario.seed, station=dict(station.stats))
    result.times = {**session.times, **run.times}
    if "simulation" in result.times:  # the session's time less what the stages spent looking and planning
        result.times["session"] = result.times["simulation"]
        result.times["simulation"] = max(0.0, result.times["session"] - sum(run.times.values()))
    result.sim_time = session.sim_time
    result.wall_time = time.perf_counter() - wall0
    if session.fault is not None:
        result.fault = str(session.fault)
        for rec in (r for r in records.values() if not r.done):  # what the stop left unfinished says so
            rec.status = ObjectStatus.FAILED if rec.attempts else ObjectStatus.SKIPPED
            rec.reason = f"the station stopped: {result.fault}"
    if session.started and finals:
        judge_task(run, result, finals, session.log)
    return result


def judge_task(
    run: TaskRun, result: TaskResult, finals: dict[str, NDArray[np.float64]], log: dict[str, Any] | None
) -> None:
    """The verdict on every object from the simulation (see the module docstring); each record's ``status``,
    ``reason``, ``placement_error``, ``lift_height`` and ``p_final`` set, ``left_off`` / ``unreported`` filled."""
    for rec in result.objects:
        obj = run.scene.object(rec.name)
        X = finals[rec.name]
        rec.p_final = np.round(X[:3, 3], 5).tolist()
        if X[2, 3] < obj.X_WO[2, 3] - OFF_SUPPORT:
            result.left_off.append(rec.name)
            said = rec.task_says.startswith(("unconfirmed", "fail: dropped", "skip: not seen", "skip: seen"))
            if not (said or rec.seen_at_end):
                result.unreported.append(rec.name)
        if rec.played is not None and log and log.get("p"):
            cp = rec.played.checkpoints
            p0, p1 = object_positions_at(log, rec.name, [cp["start"], cp["lift"]])
            rec.lift_height = p1[2] - p0[2]
        if rec.target is None:
            continue
        if run.bin is not None:
            ok, where = in_bin(run.bin, obj, X)
            rec.placement_error = float(np.linalg.norm(X[:3, 3] - rec.target[:3, 3]))
            judged = (
                (ObjectStatus.PLACED, f"in the bin: {where}")
                if ok
                else (ObjectStatus.FAILED, f"not in the bin: {where}")
            )
        else:
            status, msg, err = judge_pick(replace(obj, X_WO_place=rec.target), rec.lift_height, X[:3, 3])
            rec.placement_error = err
            if not math.isfinite(rec.lift_height):  # never lifted by a played plan
                status, msg = PickStatus.NOT_LIFTED, f"not lifted; ended {err * 1000:.1f} mm from its target"
            ok = status == PickStatus.SUCCESS and err <= PLACE_TOLERANCE
            judged = (ObjectStatus.PLACED, msg) if ok else (ObjectStatus.FAILED, msg)
        if judged[0] == ObjectStatus.PLACED or rec.status == ObjectStatus.PLACED:
            if rec.status != judged[0]:
                rec.notes.append(f"the task said {rec.task_says!r}; the simulation says {judged[1]}")
            rec.status, rec.reason = judged

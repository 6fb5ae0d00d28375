"""The pick task: perceive, plan, time and play approach → grasp → lift → transport → place → retreat, then judge.

:func:`run_pick` is a few steps, each usable on its own (a task of several objects runs the same steps on one
station session):

1. :func:`prepare_pick` — the scene and the object (:func:`pick_scene`: with ``task.placement.randomize``
   a seeded start placement in reach, :func:`~kejia_arm.planning.grasping.placement.draw_placement`); with
   ``camera.enabled`` the camera's estimate of the object's pose
   (:func:`~kejia_arm.control.perceive.look_around`), which the planner then gets instead of the true pose;
   the geometric plan (:func:`~kejia_arm.planning.grasping.pick_plan.plan_pick`: grasp, straight moves,
   set-down, transits, retreat, all collision-checked) and its timing
   (:func:`~kejia_arm.planning.grasping.pick_plan.time_segments`), with the scenario's settings
   (:meth:`~kejia_arm.control.scenario.Scenario.pick_plan_settings`).
2. :func:`~kejia_arm.control.station_session.open_station` and a
   :class:`~kejia_arm.control.station_session.StationSession` — the simulated station (``driver: simulated``)
   or the CAN station (``driver: can``), the same code for both: the session talks to the station through
   its ports only (:mod:`kejia_arm.control.ports`) and catches the station's faults.
3. :func:`play_plan` — each segment's trajectory played in turn on the closed-loop diagram of
   :func:`~kejia_arm.control.controllers.make_controlled_arm`; before a segment the gripper is opened to
   the grasp's approach width or closed with ``gripper.force_limit``, and ``task.grasp_time`` (half of it
   to open) and after it ``task.settle_time`` are waited.
4. :func:`judge_run` — success, measured on the simulated object and not on the plan (the simulated
   station's log of it, or the log the simulated drives process reports): at the end of the lift (after the
   settle time) the object's centre is at least :data:`LIFT_SUCCESS` above where it stood, and at the end
   (after the retreat and the return) its centre is within :data:`PLACE_TOLERANCE` of the place target. A
   failed run says which phase failed and why.
5. :func:`~kejia_arm.control.station_session.tracking` and the :class:`PickResult` (:func:`pick_result`).

Size: the module is past the layout's 800 lines (about 1,040 with the unmodelled obstacles' screen and the survey's way
back, 12-25) since the additions of 12-24 (the look after a recovered stop and the second pick, the refusal look);
they belong with the pick's steps they call, and moving them to a module of their own (e.g.
``control/place_check.py``) is the next step, not done here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.geometry import Meshcat

from kejia_arm.control.scenario import Scenario
from kejia_arm.control.station_session import StationSession, Tracking, open_station, tracking
from kejia_arm.control.world_view import perceived_plan_scene
from kejia_arm.errors import InputError, ScenarioError
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.grasping.grasps import BETWEEN_TILTS_DEG, TILTS_DEG
from kejia_arm.planning.grasping.pick_plan import PickPlan, PickSegment, plan_pick, time_segments
from kejia_arm.planning.grasping.placement import PLACEMENT_DRAWS, draw_placement
from kejia_arm.planning.world.perceived import grown_perceived
from kejia_arm.planning.world.scene import GraspableObject, Obstacle, Scene
from kejia_arm.planning.world.unmodelled import grown, unmodelled_obstacles

LIFT_SUCCESS = 0.05  # m
PLACE_TOLERANCE = 0.01  # m

#: the modules a simulated pick imports as it runs (the station and its controllers, the camera's perception,
#: the planner's OMPL, the timing of the segments): :func:`import_pick_modules` imports them before the pick's
#: timers start
PICK_MODULES = (
    "kejia_arm.control.station",
    "kejia_arm.control.controllers",
    "kejia_arm.control.perceive",
    "kejia_arm.planning.perception.object_pose",
    "kejia_arm.planning.trajectory.timing",
    "kejia_arm.planning.trajectory._trajectory",
    "kejia_arm.planning.collision.allowed_collisions",
    "kejia_arm.system.model.arm_limits",
    "kejia_arm.system.dynamics.drake_dynamics",
    "kejia_arm.system.model.urdf_cache",
    "ompl.base",  # what planning.motion.ompl_planner imports when it first plans
    "ompl.geometric",
    "ompl.util",
    "pydrake.multibody.parsing",
    "pydrake.systems.sensors",
    "statistics",  # the camera's table of normal quantiles
)


def import_pick_modules() -> None:
    """Import :data:`PICK_MODULES` (a no-op once they are): the pick's reported times and real-time factor then
    measure the pick, not Python's loading and compiling of the modules it needs. Called by :func:`run_pick` and
    :func:`prepare_pick` before their clocks start, so that no command that imports this module and runs no
    pick pays for them."""
    import importlib

    for name in PICK_MODULES:
        importlib.import_module(name)


class PickStatus(StrEnum):
    """Outcome of one pick."""

    SUCCESS = "success"
    NO_GRASP = "no_grasp"  # no candidate gave a complete collision-free plan
    TIMING_FAILED = "timing_failed"  # time_path found no trajectory for a segment
    NOT_LIFTED = "not_lifted"  # the object did not rise 5 cm (slipped, not grasped)
    PLACE_MISSED = "place_missed"  # placed farther than 1 cm from the target
    STATION_FAULT = "station_fault"  # the station stopped (a drive fault, the bus, a signal) before the end
    UNOBSERVED = "unobserved"  # ran to the end, but nothing reported where the object is (real drives)
    INVALID_INPUT = "invalid_input"
    NOT_SEEN = "not_seen"  # the camera did not see the object well enough to estimate its pose


@dataclass
class PickResult:
    """Everything one pick measured. Lengths in m, angles in rad, torques in N m, times in s."""

    status: PickStatus
    message: str
    object_name: str = ""
    p_WO_start: list[float] = field(default_factory=list)
    p_WO_target: list[float] = field(default_factory=list)
    p_WO_final: list[float] = field(default_factory=list)
    lift_height: float = math.nan
    place_error: float = math.nan
    grip_force: float = math.nan
    grip_opening: float = math.nan
    tracking_rms: list[float] = field(default_factory=list)
    tracking_max: list[float] = field(default_factory=list)
    true_tracking_max: list[float] = field(default_factory=list)
    peak_torque: list[float] = field(default_factory=list)
    torque_limit: list[float] = field(default_factory=list)
    sim_time: float = 0.0
    wall_time: float = 0.0
    time_per_subsystem: dict[str, float] = field(default_factory=dict)
    segments: list[dict[str, Any]] = field(default_factory=list)
    grasp: dict[str, Any] = field(default_factory=dict)
    #: the perception step (control.perceive.Sighting.summary()); empty without a camera
    perception: dict[str, Any] = field(default_factory=dict)
    #: the perceived world the planner was given (``world: perceived`` or ``both``): voxels, boxes, points
    world: dict[str, Any] = field(default_factory=dict)
    #: the obstacles the planner was not told about (``unmodelled_obstacles``) and the plant's contacts
    #: with them over the whole run (per pair: steps, first and last time, deepest penetration)
    unmodelled: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    driver: str = "simulated"
    station: dict[str, Any] = field(default_factory=dict)  # over CAN: loop statistics, CAN log, drives' summary
    logs: dict[str, NDArray[np.float64]] = field(default_factory=dict, repr=False)

    @property
    def success(self) -> bool:
        return self.status == PickStatus.SUCCESS

    def as_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k != "logs"}
        d["status"] = self.status.value
        d["success"] = self.success
        d["real_time_factor"] = self.sim_time / self.wall_time if self.wall_time > 0 else None
        return d


# ------------------------------------------------------------------ the scene
def pick_scene(scenario: Scenario) -> tuple[Scene, str]:
    """The scene of the scenario and the name of the object to pick (``task.object``, else the scene's default).

    With ``task.placement.randomize`` the object is moved to a start pose drawn with the scenario's seed in
    the placement region ``task.placement.region`` (any region for ""), clear of the other objects and of
    the place target by ``task.placement.clearance`` and in reach
    (:func:`~kejia_arm.planning.grasping.placement.draw_placement`).
    """
    from kejia_arm.control.station import load_scene_for

    scene = load_scene_for(scenario)
    name = scenario.task.object or scene.default_object or (scene.objects[0].name if scene.objects else "")
    if not name:
        raise InputError(f"{scene.source}: the scene has no graspable object")
    scene.object(name)  # an unknown object fails here
    pl = scenario.task.placement
    if not pl.randomize:
        return scene, name
    if pl.region and pl.region not in {r.name for r in scene.regions}:
        raise ScenarioError(
            f"{scenario.source}: field 'task.placement.region': the scene {scene.name!r} has no placement "
            f"region {pl.region!r} (has {[r.name for r in scene.regions]})"
        )
    rng = np.random.default_rng(scenario.seed)
    moved = draw_placement(
        scene, name, rng, scenario.arm_params(), region=pl.region or None, clearance=pl.clearance
    )
    if moved is None:
        raise InputError(
            f"{scene.source}: no placement of {name} in reach and free of the other objects in {PLACEMENT_DRAWS} draws"
        )
    return moved, name


#: most sets of unmodelled obstacles :func:`with_unmodelled` draws for one pick before it gives up
SCREEN_MAX_SETS = 8


def with_unmodelled(
    scenario: Scenario, scene: Scene, name: str, screen: dict[str, Any] | None = None,
) -> tuple[Scene, tuple[Obstacle, ...]]:
    """The simulated scene: ``scene`` plus ``scenario.unmodelled_obstacles`` seeded obstacles around the
    pick of ``name`` (none: ``scene`` itself), and the obstacles drawn.

    A set is kept only if the problem stays feasible, with room, for a planner that knows it: the pick of ``name``
    with the set modelled and every drawn obstacle grown by ``scenario.unmodelled_room``
    (:func:`~kejia_arm.planning.world.unmodelled.grown`; the true object pose, no camera, ``world: modelled``) is
    planned (:func:`~kejia_arm.planning.grasping.pick_plan.plan_pick`, the cheap pre-check), timed, and then played
    in the simulated plant among the true (not grown) obstacles (:func:`run_pick` on that plan, ``driver:
    simulated`` whatever the scenario's driver), where it must succeed (lifted, placed within the pick's tolerance)
    with no contact between the robot (links, fingers, held object) and a drawn obstacle, as the plant's contact
    results count it (the bench's count). A set that fails any step is drawn again, up to :data:`SCREEN_MAX_SETS`
    sets, then :class:`~kejia_arm.errors.ScenarioError` ("found no set"). Deterministic in ``scenario.seed``, in
    any process: every seeded plan re-seeds OMPL for itself.
    The played check costs one simulated pick (no camera) per set that plans: measured 1.1-11 s of wall time a set,
    median 2.5 s, over 100 placements of table_pick, cluttered_table and shelf_pick on a 2-core machine at load 2-4
    (the plan-only pre-check alone: the planning part of that). ``screen``: a dict that gets the sets tried, why
    each refused one was refused, and the played checks' count and wall time."""
    import copy

    from kejia_arm.system.kinematics.dh import HOME_Q

    n = scenario.unmodelled_obstacles
    if n == 0:
        return scene, ()
    q0 = np.asarray(scene.q_start if scene.q_start is not None else HOME_Q, dtype=float)
    settings = scenario.pick_plan_settings()
    check = copy.deepcopy(scenario)
    check.driver, check.camera.enabled, check.world, check.unmodelled_obstacles = "simulated", False, "modelled", 0
    refused: list[dict[str, Any]] = []
    tried: list[str] = []
    timed: list[float] = []

    room = float(scenario.unmodelled_room)

    def feasible(extra: tuple[Obstacle, ...]) -> bool:
        t0 = time.perf_counter()
        full = replace(scene, obstacles=scene.obstacles + extra)
        roomy = replace(scene, obstacles=scene.obstacles + tuple(grown(o, room) for o in extra))
        plan = plan_pick(roomy, name, q0, settings)
        why = "" if plan.ok else f"not planned{f' with {room * 1000:g} mm of room' if room else ''}: {plan.message}"
        if not why:
            ok, msg = time_segments(plan, settings)
            why = "" if ok else f"not timed: {msg}"
        if not why:
            r = run_pick(check, prepared=PreparedPick(full, name, q0, plan, unmodelled=extra, plan_scene=roomy))
            touched = r.unmodelled.get("contacts")
            pairs = touched.get("robot_contacts", 0) if isinstance(touched, dict) else None
            if not r.success:
                why = f"played: {r.status.value}: {r.message}"
            elif pairs is None:
                why = f"played: the contacts were not observed ({touched})"
            elif pairs:
                why = f"played: touched a drawn obstacle ({pairs} pairs)"
            timed.append(time.perf_counter() - t0)
        tried.append(why)
        if why:
            refused.append({"set": len(tried), "why": why})
        return not why

    try:
        extra = unmodelled_obstacles(scene, name, n, scenario.seed, accept=feasible, max_sets=SCREEN_MAX_SETS)
    finally:
        if screen is not None:
            screen.update({"room": room, "sets": len(tried), "refused": refused, "played": len(timed),
                           "played_time": float(sum(timed))})
    return replace(scene, obstacles=scene.obstacles + extra), extra


# ------------------------------------------------------------------ perceiving and planning
def _perceive_step(
    scenario: Scenario,
    scene: Scene,
    name: str,
    q_start: NDArray[np.float64],
    offset: ArrayLike | None,
    meshcat: Meshcat | None,
) -> Any:
    """The camera's estimate of the object (``control.perceive.look_around``: from a second camera position where
    the first saw too little), offset if asked, drawn in Meshcat."""
    import copy

    from kejia_arm.control.perceive import look_around, show_in_meshcat

    if scenario.driver != "simulated":  # the camera is simulated in either case: the scene seen before the arm moves
        scenario = copy.deepcopy(scenario)
        scenario.driver = "simulated"
    sight = look_around(scenario, scene, name, q_start)
    X = None if sight.estimate.X_WO is None else np.array(sight.estimate.X_WO)
    if X is not None and offset is not None:
        d = np.asarray(offset, dtype=float).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.abs(d).max() > 0.1:
            raise InputError(f"estimate_offset needs 3 finite values within 0.1 m, got {d.tolist()}")
        X[:3, 3] += d
    sight.planned_X_WO = X
    if meshcat is not None:
        show_in_meshcat(meshcat, sight, scene.object(name))
    return sight


def object_positions_at(log: dict[str, Any], name: str, times: Sequence[float]) -> list[list[float]]:
    """The logged world position (m) of ``name`` at ``times`` (s, linear interpolation) from an objects' log
    ``{"t": [s], "p": {name: [[x, y, z], ...]}}``: the simulated station's
    (:func:`~kejia_arm.control.station.truth_log`) or the simulated drives process's, whose time (SYNC
    count x period) runs with the station's clock."""
    if name not in log.get("p", {}) or not log.get("t"):
        raise ScenarioError(f"no logged positions of {name!r} (logged: {sorted(log.get('p', {}))})")
    t = np.asarray(log["t"], dtype=float)
    p = np.asarray(log["p"][name], dtype=float)
    return [[float(np.interp(tt, t, p[:, i])) for i in range(3)] for tt in times]


@dataclass
class PreparedPick:
    """The pick of a scenario, planned and timed (:func:`prepare_pick`); ``status`` is set when it failed."""

    scene: Scene
    object_name: str
    q_start: NDArray[np.float64]
    plan: PickPlan
    status: PickStatus | None = None
    message: str = ""
    times: dict[str, float] = field(default_factory=dict)
    wall: float = 0.0
    perception: dict[str, Any] = field(default_factory=dict)  # the camera step's summary (camera.enabled)
    #: the obstacles the simulated scene holds and the planner is not told about (``unmodelled_obstacles``)
    unmodelled: tuple[Any, ...] = ()
    #: the unmodelled obstacles' screen: the sets drawn, those refused and why, the played checks' time
    #: (:func:`with_unmodelled`)
    screen: dict[str, Any] = field(default_factory=dict)
    #: the perceived world's summary (``world: perceived`` or ``both``)
    world: dict[str, Any] = field(default_factory=dict)
    #: the scene the planner was given
    plan_scene: Scene | None = None
    #: the perceived world, its views and the survey move (``world: perceived`` or ``both``)
    perceived: Any = None


#: clearances (m) to the perceived world's boxes a pick's plan is first asked to keep, in turn, before none
PERCEIVED_CLEARANCES = (0.006,)


def plan_and_time(
    plan_scene: Scene,
    name: str,
    q_start: NDArray[np.float64],
    scenario: Scenario,
    say: Callable[[str], None] = lambda _m: None,
    avoid_grasps: Sequence[NDArray[np.float64]] = (),
    lead: Sequence[PickSegment] = (),
    tilts_deg: tuple[float, ...] = TILTS_DEG,
) -> tuple[PickPlan, PickStatus | None, str, dict[str, float]]:
    """Plan (:func:`~kejia_arm.planning.grasping.pick_plan.plan_pick`) and time
    (:func:`~kejia_arm.planning.grasping.pick_plan.time_segments`) the pick of ``name`` in ``plan_scene`` (the
    scene as the planner sees it); ``avoid_grasps``: grasps (object in tool, ``X_TO``) not to plan with again;
    ``lead``: segments played before the pick's (it is planned from the last one's end), timed with it;
    ``tilts_deg``: the grasp family's tilts (as plan_pick takes them). Returns (plan, None or the failure's
    status, its message, wall times of ``planning`` and ``timing``)."""
    plan_obj = plan_scene.object(name)
    say(f"planning the pick of {name} at {np.round(plan_obj.X_WO[:3, 3], 3).tolist()}")
    settings = scenario.pick_plan_settings()
    t0 = time.perf_counter()
    plan = None
    if scenario.world != "modelled" and any(o.name.startswith("perceived_") for o in plan_scene.obstacles):
        # a plan that keeps a clearance to what the camera saw first, so that its noise does not become a touch
        for margin in PERCEIVED_CLEARANCES:
            grown = plan_pick(grown_perceived(plan_scene, margin), name, q_start, settings, avoid_grasps=avoid_grasps,
                              tilts_deg=tilts_deg)
            if grown.ok:
                grown.message += f" (clear of the perceived world by {margin * 1000:.0f} mm)"
                plan = grown
                break
    if plan is None:
        plan = plan_pick(plan_scene, name, q_start, settings, avoid_grasps=avoid_grasps, tilts_deg=tilts_deg)
    times = {"planning": time.perf_counter() - t0}
    if not plan.ok:
        return plan, PickStatus.NO_GRASP, plan.message, times
    plan.segments[:0] = list(lead)
    say(f"plan: {plan.message}; timing {len(plan.segments)} segments ({scenario.task.timing})")
    t0 = time.perf_counter()
    ok, msg = time_segments(plan, settings)
    times["timing"] = time.perf_counter() - t0
    return plan, (None if ok else PickStatus.TIMING_FAILED), msg, times


def _plan_refused_again(
    scenario: Scenario, prep: PreparedPick, name: str, q_plan: NDArray[np.float64], say: Callable[[str], None],
    lead: Sequence[PickSegment], plan: PickPlan, status: PickStatus | None, message: str, times: dict[str, float],
) -> tuple[PickPlan, PickStatus | None, str, dict[str, float]]:
    """Where every grasp is refused in the perceived world (after the refusal looks): the grasps of the tilts
    between the usual ones (:data:`~kejia_arm.planning.grasping.grasps.BETWEEN_TILTS_DEG`), planned in the same
    world seen. Returns (plan, status, message, times): the new plan where it planned, else the first with both
    refusals in its message."""
    assert prep.perceived is not None
    say("no plan with the grasps' usual tilts: planning with the tilts between them")
    plan2, status2, message2, times2 = plan_and_time(prep.perceived.scene, name, q_plan, scenario, say, lead=lead,
                                                     tilts_deg=BETWEEN_TILTS_DEG)
    times = {k: times.get(k, 0.0) + times2.get(k, 0.0) for k in {*times, *times2}}
    if status2 is not PickStatus.NO_GRASP:
        return plan2, status2, message2, times
    return plan, status, f"{message}; with the tilts between them: {message2}", times


def prepare_pick(
    scenario: Scenario,
    *,
    progress: Callable[[str], None] | None = None,
    meshcat: Meshcat | None = None,
    estimate_offset: ArrayLike | None = None,
    sightings: list[Any] | None = None,
) -> PreparedPick:
    """Perceive (with ``camera.enabled``), plan (:func:`~kejia_arm.planning.grasping.pick_plan.plan_pick`) and
    time (:func:`~kejia_arm.planning.grasping.pick_plan.time_segments`) the pick of ``scenario``;
    ``estimate_offset``, ``sightings``: as :func:`run_pick` takes them."""
    from kejia_arm.system.kinematics.dh import HOME_Q

    say = progress or (lambda _m: None)
    import_pick_modules()
    wall0 = t0 = time.perf_counter()
    modelled, name = pick_scene(scenario)
    screen: dict[str, Any] = {}
    scene, unmodelled = with_unmodelled(scenario, modelled, name, screen)  # what the simulator holds
    q_start = np.asarray(scene.q_start if scene.q_start is not None else HOME_Q, dtype=float)
    prep = PreparedPick(scene, name, q_start, PickPlan(False, "not planned", name), unmodelled=unmodelled,
                        screen=screen)
    plan_scene = modelled  # without a camera the planner gets the scene file's pose
    lead: list[PickSegment] = []  # a survey move before the pick (world: perceived)
    if scenario.camera.enabled:
        sight = _perceive_step(scenario, scene, name, q_start, estimate_offset, meshcat)
        if sightings is not None:
            sightings.append(sight)
        prep.times["perception"] = sight.wall_time
        prep.perception = sight.summary()
        if not sight.estimate.ok:
            prep.status = PickStatus.NOT_SEEN
            prep.message = f"perception: {sight.estimate.status.value}: {sight.estimate.message}"
            prep.wall = time.perf_counter() - wall0
            return prep
        say(f"perception: {name} seen at {np.round(sight.planned_X_WO[:3, 3], 4).tolist()} ({sight.estimate.message})")
        plan_scene = modelled.with_object_pose(name, sight.planned_X_WO)
        if scenario.world != "modelled":
            seen = perceived_plan_scene(scenario, plan_scene, name, sight, q_start, scenario.gripper.open_width, scene)
            plan_scene, prep.world, prep.perceived = seen.scene, seen.summary, seen
            prep.times["perceived_world"] = prep.world["world_time"]
            say(f"perceived world: {prep.world['boxes']} boxes from {prep.world['points']} points")
            if seen.survey_path is not None:  # one segment a leg: the arm stops at each pose and looks again
                P = seen.survey_path
                lead = [
                    PickSegment("survey" if k == 0 else f"survey_{k + 1}", P[k : k + 2],
                                "joint line (the world seen before it, FCL-checked)")
                    for k in range(len(P) - 1)
                ]
                say("looked again from a survey pose: the pick is planned from there")
                lead += back_to_free(plan_scene, P, scenario.gripper.open_width)
                if len(lead) > len(P) - 1:
                    say("the survey pose is in collision in the world seen from it: back along the survey path")
        t0 = time.perf_counter()
    prep.plan_scene = plan_scene
    q_plan = lead[-1].path[-1] if lead else q_start
    plan, status, message, times = plan_and_time(plan_scene, name, q_plan, scenario, say, lead=lead)
    if status is PickStatus.NO_GRASP and prep.perceived is not None:
        # no plan in the world seen so far: look where the refused grasps ran into unseen space, then plan again
        from kejia_arm.control.world_view import REFUSAL_LOOKS, look_where_refused

        for _ in range(REFUSAL_LOOKS):
            looked = look_where_refused(scenario, prep.perceived, name, q_plan, scenario.gripper.open_width,
                                        scenario.pick_plan_settings().params)
            if not looked or not looked.get("views_added"):
                break
            say(f"looked where the refused grasps met unseen space ({looked['views_added']} views): planning again")
            plan_scene, prep.world = prep.perceived.scene, prep.perceived.summary
            plan, status, message, times_again = plan_and_time(plan_scene, name, q_plan, scenario, say, lead=lead)
            times = {k: times.get(k, 0.0) + v for k, v in times_again.items()}
            if status is not PickStatus.NO_GRASP:
                break
        if status is PickStatus.NO_GRASP:
            plan, status, message, times = _plan_refused_again(scenario, prep, name, q_plan, say, lead,
                                                               plan, status, message, times)
        prep.plan_scene = plan_scene
    prep.plan = plan
    prep.times["planning"] = time.perf_counter() - t0 - times.get("timing", 0.0)  # with the scene's loading
    if "timing" in times:
        prep.times["timing"] = times["timing"]
    prep.status, prep.message = status, message
    prep.wall = time.perf_counter() - wall0
    if meshcat is not None:  # what the planner was given, and its plan (drawn before the recording starts)
        from kejia_arm.control.perceived_display import show_perceived_in_meshcat, show_plan_in_meshcat

        if prep.perceived is not None:
            show_perceived_in_meshcat(meshcat, prep.perceived.world)
        if plan.ok:
            show_plan_in_meshcat(meshcat, plan.segments, scenario.pick_plan_settings().params, plan_scene.X_WB)
    return prep


def back_to_free(scene: Scene, P: NDArray[np.float64], finger_position: float) -> list[PickSegment]:
    """The legs back along the survey path ``P`` (the poses the arm looked from, in order) to its last pose free in
    ``scene`` (the world seen from them all), where the pose it ended at is not: a look from close by may show an
    obstacle nearer the arm than the first world did. The arm has just moved along those legs, so it moves back
    along them (each leg reversed, "back along the survey path"). Empty where the end is free or no pose is."""
    cm = CollisionModel(scene)
    cm.set_finger_position(finger_position)
    cm.allow_touch(None)
    if not cm.in_collision(P[-1]):
        return []
    free = [k for k in range(len(P) - 1) if not cm.in_collision(P[k])]
    if not free:
        return []
    return [PickSegment(f"survey_back_{j + 1}", P[k + 1 : k - 1 if k > 0 else None : -1], "back along the survey path")
            for j, k in enumerate(range(len(P) - 2, free[-1] - 1, -1))]


# ------------------------------------------------------------------ playing and judging
@dataclass
class PlayedPlan:
    """What playing one plan (:func:`play_plan`) recorded: the sim time (s) at its start, after each segment
    (by name) and at its end; per segment its name, duration, source, waypoints and timing (the judge adds
    where the object was after it); the grip (N, m) at the end of the lift."""

    checkpoints: dict[str, float] = field(default_factory=dict)
    segments: list[dict[str, Any]] = field(default_factory=list)
    grip_force: float = math.nan
    grip_opening: float = math.nan
    #: the last gripper command ("" | "open" | "close"): a segment whose gripper command already holds skips it
    gripper: str = ""


def play_plan(
    session: StationSession,
    plan: PickPlan,
    scenario: Scenario,
    played: PlayedPlan,
    say: Callable[[str], None] = lambda _m: None,
    only: Collection[str] | None = None,
) -> None:
    """Play the timed segments of ``plan`` (those named in ``only``, all by default) on an open session, with
    the gripper commands between them.

    ``played`` is filled as the run goes, so that it holds what was played when a fault stops the run; one
    ``played`` may take several calls (a task plays a plan in stages): ``start`` is the first call's."""
    t = scenario.task
    played.checkpoints.setdefault("start", session.now)
    for s in plan.segments:
        if only is not None and s.name not in only:
            continue
        if s.gripper_before and s.gripper_before != played.gripper:
            if s.gripper_before == "close":
                say("closing the gripper")
                close_gripper(session, scenario, plan)
            else:
                open_gripper(session, scenario, plan)
            played.gripper = s.gripper_before
        traj = s.timed()
        say(f"{s.name}: {traj.duration:.2f} s ({s.source})")
        session.play(traj, t.settle_time, name=s.name, payload_kg=s.payload_kg)
        played.checkpoints[s.name] = session.now
        if s.name == "lift":
            played.grip_force, played.grip_opening = session.gripper_measured()
        played.segments.append(
            {
                "name": s.name,
                "duration": traj.duration,
                "source": s.source,
                "waypoints": int(s.path.shape[0]),
                "path": s.path.tolist(),
                "timing": s.timing_message,
            }
        )
    played.checkpoints["end"] = session.now


#: the segments played after the look that follows the place (``perceived.look_after_place``)
AFTER_PLACE = ("retreat", "return")


def play_with_look_after_place(
    session: StationSession, prep: PreparedPick, scenario: Scenario, played: PlayedPlan,
    say: Callable[[str], None] = lambda _m: None,
) -> None:
    """Play ``prep``'s plan up to the set-down, open the fingers, look again
    (:func:`~kejia_arm.control.world_view.look_after_place`: the placed object where the camera now sees it,
    the world rebuilt), plan the retreat and the return in that world
    (:func:`~kejia_arm.planning.grasping.pick_plan.plan_after_place`) and play them. Where that look or plan
    fails, the retreat and return planned before the run are played; ``prep.world["after_place"]`` says which."""
    from kejia_arm.control import ports
    from kejia_arm.control.world_view import look_after_place
    from kejia_arm.planning.grasping.pick_plan import plan_after_place

    plan = prep.plan
    play_plan(session, plan, scenario, played, say, only=[s.name for s in plan.segments if s.name not in AFTER_PLACE])
    down = next((s for s in plan.segments if s.name == "set_down"), None)
    c = plan.candidate
    if down is None or c is None:
        play_plan(session, plan, scenario, played, say, only=AFTER_PLACE)
        return
    open_gripper(session, scenario, plan)
    played.gripper = "open"
    if session.arm is None:
        raise ScenarioError("the station session was not opened")
    port = session.arm.diagram.GetOutputPort(ports.ARM_POSITION_MEASURED)
    q_meas: NDArray[np.float64] = np.array(port.Eval(session.ctx), dtype=np.float64)
    t0 = time.perf_counter()
    scene, X_placed, info = look_after_place(scenario, prep.perceived, prep.object_name, session, q_meas,
                                            plan.finger_open)
    note = info.get("why", "")
    if scene is not None and X_placed is not None:
        d_back = float(np.linalg.norm(np.asarray(c.X_WT)[:3, 3] - np.asarray(c.X_WT_pre)[:3, 3]))
        settings = scenario.pick_plan_settings()
        segs, note = plan_after_place(scene, prep.object_name, X_placed, down.path[-1], prep.q_start,
                                      plan.finger_open, d_back, settings)
        if segs is not None:
            fresh = PickPlan(True, "", prep.object_name, c, segs)
            ok, msg = time_segments(fresh, settings)
            if ok:
                plan.segments = [s for s in plan.segments if s.name not in AFTER_PLACE] + segs
                info["replanned"] = [s.name for s in segs]
            else:
                note = msg
    info["planning_time"] = time.perf_counter() - t0
    if "replanned" not in info:
        info["replanned"] = []
        info["why"] = note or "no plan"
        say(f"after the place: {info['why']}; the retreat planned before is played")
    else:
        say(f"after the place: looked again, {' and '.join(info['replanned'])} planned in the updated world")
    prep.world["after_place"] = info
    play_plan(session, plan, scenario, played, say, only=AFTER_PLACE)


def close_gripper(session: StationSession, scenario: Scenario, plan: PickPlan) -> None:
    """Close the fingers with the gripper's force limit and wait ``task.grasp_time``."""
    session.command_gripper(scenario.gripper.closed_width, scenario.task.grasp_time)


def open_gripper(session: StationSession, scenario: Scenario, plan: PickPlan) -> None:
    """Open the fingers to the plan's approach width and wait half of ``task.grasp_time``."""
    session.command_gripper(plan.finger_open, scenario.task.grasp_time * 0.5)


def judge_pick(obj: GraspableObject, lifted: float, p_final: ArrayLike) -> tuple[PickStatus, str, float]:
    """The pick's success criteria: (status, message, place error m) of ``obj`` that rose ``lifted`` m
    during the lift and ended at ``p_final`` (world, m)."""
    err = float(np.linalg.norm(np.asarray(p_final, dtype=float) - obj.X_WO_place[:3, 3]))
    if not lifted >= LIFT_SUCCESS:
        return (
            PickStatus.NOT_LIFTED,
            f"the object rose {lifted * 100:.1f} cm during the lift (needs {LIFT_SUCCESS * 100:.0f} cm)",
            err,
        )
    if not err <= PLACE_TOLERANCE:
        return (
            PickStatus.PLACE_MISSED,
            f"the object ended {err * 1000:.1f} mm from its target (tolerance {PLACE_TOLERANCE * 1000:.0f} mm)",
            err,
        )
    return PickStatus.SUCCESS, f"lifted {lifted * 100:.1f} cm, placed {err * 1000:.2f} mm from the target", err


@dataclass
class Judgement:
    """The verdict on one played plan (:func:`judge_run`): lengths in m, positions in the world frame."""

    status: PickStatus
    message: str
    p_WO_final: list[float] = field(default_factory=list)
    lift_height: float = math.nan
    place_error: float = math.nan


def judge_run(
    obj: GraspableObject, played: PlayedPlan, log: dict[str, Any] | None, fault: Exception | None
) -> Judgement:
    """The verdict on the pick of ``obj`` from the truth ``log`` (see :func:`object_positions_at`): a fault
    of the station, nothing observed (real drives), or :func:`judge_pick` at the played checkpoints. Each
    segment of ``played`` gets ``p_WO_after``, where the object was at its end."""
    if fault is not None:
        return Judgement(PickStatus.STATION_FAULT, f"the station stopped the pick: {fault}")
    if not log or not log.get("p"):
        return Judgement(PickStatus.UNOBSERVED, "nothing reported the object's position (real drives): not judged")
    cp = played.checkpoints
    names = [k for k in cp if k != "start"]
    pos = object_positions_at(log, obj.name, [cp["start"], *[cp[k] for k in names]])
    at = dict(zip(names, pos[1:], strict=True))
    for info in played.segments:
        info["p_WO_after"] = at[info["name"]]
    lifted = at["lift"][2] - pos[0][2]
    status, msg, err = judge_pick(obj, lifted, at["end"])
    return Judgement(status, msg, at["end"], lifted, err)


# ------------------------------------------------------------------ the place looked at after a recovered stop
#: m: after a fault with the object held, the placed object seen farther than this from its target is placed
#: again (:func:`place_again`): half the pick's 1 cm, leaving the other half to the camera's error
PLACE_AGAIN = 0.005
#: how many further grasps the second pick tries where its plan has no return to the start
PLACE_AGAIN_RETURN_TRIES = 2


def play_checking_the_place(
    session: StationSession, prep: PreparedPick, scenario: Scenario, played: PlayedPlan,
    say: Callable[[str], None] = lambda _m: None, info: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Play ``prep``'s plan on a recovering CAN session; where a fault stopped the arm with the object in the
    fingers (and was recovered), look at the placed object before the return and place it again where it is off.

    The quick stop, the faulted drive's brake and the ramps may turn or shift the object in the fingers, and the
    rest of the plan sets it down with the grasp it planned: the place is then off by what the object moved in
    the fingers (the shoulder's own EMCY: 9 degrees, 10-12 mm). So after the retreat (the fingers open above the
    placed object, out of the camera's way in most plans; at the plan's end pose the arm may hide the place from
    the head camera: where the first look saw too little, it looks again there) the camera looks at it (one
    frame, the object's model fitted as the task's looks are; the box in the fingers, tilted, is not measurable
    so: the estimator fits a box standing upright); where the estimate is more than :data:`PLACE_AGAIN` from the
    target, the object is picked from where the camera saw it and placed again after the plan's return
    (:func:`place_again`); a fault during that is recovered as in the first pick. What was done goes into
    ``info`` as it happens (kept where a fault ends the run; ``station["placed_again"]``; empty when no fault
    stopped the arm with the object held), which is returned."""
    from kejia_arm.control.hil.pick_recovery import held_through_a_fault

    plan = prep.plan
    # the drives' world asked for once while the objects stand where the scene has them: the first answer is
    # checked against the scene (DrivesWorld), which the look after the place could not be
    try:
        session.station.object_poses(session.ctx)
        unseen = ""
    except ScenarioError as e:  # real drives: nothing reports their world, and the camera renders it
        unseen = str(e)
    last = [s.name for s in plan.segments if s.name == "return"]
    play_plan(session, plan, scenario, played, say, only=[s.name for s in plan.segments if s.name not in last])
    info = {} if info is None else info
    X_seen = None
    held = held_through_a_fault(getattr(session.station, "recoveries", []))
    if held and unseen:
        info.update(placed_again=False, why=f"not looked at: {unseen}")
    elif held:
        X_seen, seen = look_at_the_place(session, prep, scenario)
        info.update(seen)
    play_plan(session, plan, scenario, played, say, only=last)
    if held and not unseen and "seen_off_target" not in info and scenario.camera.enabled:  # hidden: from the end
        first = f"after the retreat: {info.get('estimate', '')}"
        X_seen, seen = look_at_the_place(session, prep, scenario)
        info.clear()
        info.update(seen, first_look=first)
    if X_seen is not None:
        place_again(session, prep, scenario, played, X_seen, info, say)
    return info


def look_at_the_place(
    session: StationSession, prep: PreparedPick, scenario: Scenario
) -> tuple[NDArray[np.float64] | None, dict[str, Any]]:
    """One camera frame of the placed object, its model fitted (as the task's looks are); returns its pose where
    that is more than :data:`PLACE_AGAIN` from the target (else None) and what was seen."""
    from kejia_arm.control.camera import intrinsics
    from kejia_arm.planning.perception.object_pose import estimate_object_pose
    from kejia_arm.planning.perception.point_cloud import depth_to_cloud

    obj = prep.scene.object(prep.object_name)
    info: dict[str, Any] = {"looked_at": session.now, "placed_again": False}
    if not scenario.camera.enabled:
        info["why"] = "no camera to look at the placed object (camera.enabled: false)"
        return None, info
    rgb, depth, X_WC = session.station.camera_images(session.ctx)
    est = estimate_object_pose(depth_to_cloud(depth, intrinsics(scenario.camera), X_WC, rgb), obj.shape, obj.color,
                               X_WC[:3, 3], seed=scenario.seed)
    info["estimate"] = f"{est.status.value}: {est.message}"
    if not est.ok or est.X_WO is None:
        info["why"] = "the camera did not see the placed object well enough"
        return None, info
    X_seen = np.array(est.X_WO, dtype=float)
    off = float(np.linalg.norm(X_seen[:3, 3] - np.asarray(obj.X_WO_place)[:3, 3]))
    info["seen_off_target"] = off
    return (X_seen if off > PLACE_AGAIN else None), info


def place_again(
    session: StationSession, prep: PreparedPick, scenario: Scenario, played: PlayedPlan, X_seen: NDArray[np.float64],
    info: dict[str, Any], say: Callable[[str], None] = lambda _m: None,
) -> None:
    """The pick of the object from ``X_seen`` (where the camera saw it) to its target's position, as it lies (the
    seen orientation kept: the pick is judged on the position, and turning the object back to the target's yaw can
    take the wrist to its limits), planned from where the plan's last segment ended (the set-point the arm holds),
    in the plan's scene with the object moved (where that plan has no way back to the start, the next grasp's that
    has one, at most :data:`PLACE_AGAIN_RETURN_TRIES` more), and played on the session (see
    :func:`play_checking_the_place`); ``info`` gets what was done."""
    from kejia_arm.control import ports
    from kejia_arm.control.hil.pick_recovery import RecoverHook

    name = prep.object_name
    base = prep.plan_scene or prep.scene
    X_to = X_seen.copy()
    X_to[:3, 3] = np.asarray(base.object(name).X_WO_place)[:3, 3]
    scene = replace(base, objects=tuple(
        replace(o, X_WO=X_seen.copy(), X_WO_place=X_to) if o.name == name else o for o in base.objects
    ))
    last_name = played.segments[-1]["name"] if played.segments else ""
    played_last = [sg for sg in prep.plan.segments if sg.name == last_name]
    q: NDArray[np.float64]
    if played_last:
        q = np.asarray(played_last[-1].path[-1], dtype=np.float64)
    else:
        assert session.arm is not None, "the station session was not opened"
        q = np.asarray(session.arm.diagram.GetOutputPort(ports.ARM_POSITION_MEASURED).Eval(session.ctx), np.float64)
    say(f"the placed {name} was seen {info['seen_off_target'] * 1000:.1f} mm from its target: picked and placed again")
    plan, status, message, _times = plan_and_time(scene, name, q, scenario, say)
    if status is not None:
        info["why"] = f"no plan to place it again: {message}"
        return
    avoid: list[NDArray[np.float64]] = []
    tried = plan
    while "return" not in [sg.name for sg in plan.segments] and len(avoid) < PLACE_AGAIN_RETURN_TRIES:
        # a plan that cannot bring the arm back to where it starts: the next grasp's, where it can
        assert tried.candidate is not None
        avoid.append(np.asarray(tried.candidate.X_TO))
        tried, st2, _m, _t = plan_and_time(scene, name, q, scenario, say, avoid_grasps=avoid)
        if st2 is not None:
            break
        if "return" in [sg.name for sg in tried.segments]:
            plan = tried
            info["grasps_without_return"] = len(avoid)
    if isinstance(session.recover, RecoverHook):
        session.recover.use(plan, scene)
    again = PlayedPlan()  # the fingers opened again to the new grasp's approach width before its first segment
    info["placed_again"] = True
    info["plan"] = plan.message
    play_plan(session, plan, scenario, again, say)
    for k, t in again.checkpoints.items():
        if k not in ("start", "end"):
            played.checkpoints[f"again_{k}"] = t
    played.checkpoints["end"] = again.checkpoints["end"]
    played.segments += [{**seg, "name": f"again_{seg['name']}"} for seg in again.segments]
    played.gripper = again.gripper


# ------------------------------------------------------------------ the run
def _check_driver(scenario: Scenario, meshcat: Meshcat | None) -> None:
    if scenario.driver not in ("simulated", "can"):
        raise ScenarioError(f"{scenario.source}: field 'driver': unknown driver {scenario.driver!r}")
    if scenario.driver == "can" and meshcat is not None:
        raise ScenarioError(f"{scenario.source}: field 'driver': the CAN station has no geometry to draw in Meshcat")


def _start_fields(scenario: Scenario, prep: PreparedPick) -> dict[str, Any]:
    """The fields of the result known before the run: the object, where it stood and its target, the seed,
    the perception step."""
    obj = prep.scene.object(prep.object_name)
    base: dict[str, Any] = dict(
        object_name=prep.object_name,
        p_WO_start=obj.X_WO[:3, 3].tolist(),
        p_WO_target=obj.X_WO_place[:3, 3].tolist(),
        seed=scenario.seed,
    )
    if prep.perception:
        base["perception"] = prep.perception
    if prep.world:
        base["world"] = prep.world
    if prep.unmodelled:
        base["unmodelled"] = {
            "obstacles": [
                {"name": o.name, "kind": o.shape.kind, "p_W": np.round(o.X_WG[:3, 3], 4).tolist()}
                for o in prep.unmodelled
            ],
            "screen": prep.screen,
        }
    return base


def _arm_and_held_contacts(contacts: dict[str, Any] | None, held: str) -> dict[str, Any] | str:
    """The contact monitor's summary with the held object's pairs counted as the robot's too
    (``robot_contacts``: the arm's links, its fingers and the object it carries)."""
    if contacts is None:
        return "not observed (no simulated plant)"
    arm = int(contacts["robot_contacts"])
    held_pairs = [p for p in contacts["pairs"] if p["body"] == held]
    deepest = max([float(p["deepest_penetration"]) for p in held_pairs], default=0.0)
    return {
        **contacts,
        "arm_contacts": arm,
        "held_object_contacts": len(held_pairs),
        "robot_contacts": arm + len(held_pairs),
        "robot_deepest_penetration": max(float(contacts["robot_deepest_penetration"]), deepest),
    }


def grasp_summary(plan: PickPlan) -> dict[str, Any]:
    """The grasp of a plan as the result reports it: kind, tilt (deg), cost, candidates tried, the grasp's
    configuration (rad) and its closing and approach axes in the world."""
    c = plan.candidate
    if c is None:
        raise InputError(f"the plan of {plan.object_name} has no grasp: {plan.message}")
    return {
        "kind": c.kind,
        "tilt_deg": math.degrees(c.tilt),
        "cost": c.cost,
        "candidates_tried": plan.candidates_tried,
        "q_grasp": np.asarray(c.q_grasp).tolist(),
        "closing_axis_W": np.asarray(c.X_WT)[:3, 1].tolist(),
        "approach_axis_W": np.asarray(c.X_WT)[:3, 2].tolist(),
    }


def pick_result(
    verdict: Judgement,
    played: PlayedPlan,
    track: Tracking,
    plan: PickPlan,
    *,
    sim_time: float,
    wall_time: float,
    times: dict[str, float],
    driver: str,
    station: dict[str, Any],
    base: dict[str, Any],
) -> PickResult:
    """The :class:`PickResult` of a pick that ran on a station."""
    return PickResult(
        verdict.status,
        verdict.message,
        p_WO_final=verdict.p_WO_final,
        lift_height=verdict.lift_height,
        place_error=verdict.place_error,
        grip_force=played.grip_force,
        grip_opening=played.grip_opening,
        tracking_rms=track.rms,
        tracking_max=track.max,
        true_tracking_max=track.true_max,
        peak_torque=track.peak_torque,
        torque_limit=track.torque_limit,
        sim_time=sim_time,
        wall_time=wall_time,
        time_per_subsystem=times,
        segments=played.segments,
        grasp=grasp_summary(plan),
        driver=driver,
        station=station,
        logs=track.logs,
        **base,
    )


def run_pick(
    scenario: Scenario,
    *,
    meshcat: Meshcat | None = None,
    progress: Callable[[str], None] | None = None,
    estimate_offset: ArrayLike | None = None,
    sightings: list[Any] | None = None,
    lockstep: bool = False,
    log_dir: str = "out/can",
    drive_faults: Sequence[str] = (),
    prepared: PreparedPick | None = None,
    prepared_out: list[PreparedPick] | None = None,
    recovery: Any = None,
) -> PickResult:
    """Perceive, plan, time and run one pick of ``scenario`` on its station; see the module docstring.

    ``estimate_offset``: (dx, dy, dz) m added to the estimated object position before planning
    (fault injection: how a perception error carries into the placement). ``sightings``: a
    list the perception step's :class:`~kejia_arm.control.perceive.Sighting` is appended to
    (its images and cloud, for plots).

    ``driver: simulated`` runs on the simulated station, ``driver: can`` on the CAN station
    (:class:`kejia_arm.control.hil.hil_runner.CanPickStation`; ``lockstep``, ``log_dir`` and ``drive_faults``
    apply to it). The run is judged afterwards on the object as the simulation moved it: the simulated
    station's log, or the log the simulated drives process reports. ``prepared``: the plan of
    :func:`prepare_pick` for this scenario (e.g. one plan run on both stations), else it is planned here.
    ``prepared_out``: a list the :class:`PreparedPick` is appended to (its perceived world, for pictures).
    ``recovery`` (a :class:`~kejia_arm.control.can.recovery.RecoveryPolicy`, ``driver: can`` only): a fault is
    reset and the pick resumed from the measured position (:mod:`kejia_arm.control.hil.pick_recovery`).
    """
    _check_driver(scenario, meshcat)
    say = progress or (lambda _m: None)
    import_pick_modules()
    wall0 = time.perf_counter()
    prep = (
        prepared
        if prepared is not None
        else prepare_pick(
            scenario, progress=say, meshcat=meshcat, estimate_offset=estimate_offset, sightings=sightings
        )
    )
    if prepared_out is not None:
        prepared_out.append(prep)
    base = _start_fields(scenario, prep)
    times = dict(prep.times)
    if prep.status is not None:
        return PickResult(prep.status, prep.message, time_per_subsystem=times, wall_time=prep.wall, **base)
    plan = prep.plan
    station = open_station(
        scenario,
        prep.scene,
        prep.q_start,
        plan.finger_open,
        lockstep=lockstep,
        log_dir=log_dir,
        faults=drive_faults,
        progress=say,
    )
    session = StationSession(station, meshcat)
    if recovery is not None and scenario.driver == "can":
        from kejia_arm.control.hil.pick_recovery import recover_hook

        session.recover = recover_hook(recovery, station, plan, prep.plan_scene or prep.scene, scenario)
    played = PlayedPlan()
    again: dict[str, Any] = {}
    with session:
        session.open(prep.q_start, plan.finger_open, scenario.gripper.force_limit)
        if prep.perceived is not None and scenario.perceived.look_after_place and scenario.driver == "simulated":
            play_with_look_after_place(session, prep, scenario, played, say)
        elif session.recover is not None:  # over CAN, recovering: the place looked at after a stop with it held
            play_checking_the_place(session, prep, scenario, played, say, again)
        else:
            play_plan(session, plan, scenario, played, say)
    session.finish()
    if again and scenario.driver == "can":
        station.stats["placed_again"] = again
    times.update(session.times)
    if not session.started:
        return PickResult(
            PickStatus.STATION_FAULT,
            f"the station did not start: {session.fault}",
            time_per_subsystem=times,
            wall_time=time.perf_counter() - wall0,
            **base,
        )
    verdict = judge_run(prep.scene.object(prep.object_name), played, session.log, session.fault)
    if prep.unmodelled:
        base["unmodelled"]["contacts"] = _arm_and_held_contacts((session.log or {}).get("contacts"), prep.object_name)
    return pick_result(
        verdict,
        played,
        tracking(session),
        plan,
        sim_time=session.sim_time,
        wall_time=time.perf_counter() - wall0,
        times=times,
        driver=scenario.driver,
        station=station.stats if scenario.driver == "can" else {},
        base=base,
    )

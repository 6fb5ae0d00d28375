"""Joint-space motion planning with OMPL (2.0.1 nanobind bindings) on the FCL collision model.

* State space: ``RealVectorStateSpace(6)`` bounded by the joint limits; an open end of a
  range (theta3 < -90 deg, theta4 > 90 deg) is moved inward by ``OPEN_END_EPS`` (1e-6 rad).
* State validity: within the bounds and :meth:`CollisionModel.in_collision` is False.
* Motion validation (:class:`BatchMotionValidator`, an ``ob.MotionValidator`` subclass):
  the straight joint-space segment is sampled so that no joint moves more than
  ``MOTION_RESOLUTION`` (1 deg) between samples, and the samples are checked in one call of the
  compiled sphere filter (:meth:`CollisionModel.edge_in_collision`: end first, then by halving,
  stopping at the first collision; FCL decides the states the spheres leave open). The validator
  passes OMPL's state values as lists: no numpy in the per-edge path.
* Seeds: each plan with a ``seed`` re-seeds OMPL's seed generator with :func:`plan_seed` (a hash of
  the seed, the start and the goals) before it makes its planner, so every generator of that plan
  starts from the same place whatever the process planned before: the same problem gives the same
  path in any process, at any point of it. A planner with a seed ends by an iteration budget, not by the
  clock: each planner call stops after ``iterations`` evaluations of its termination condition
  (OMPL evaluates it once per planner iteration), summed over the calls of one :meth:`plan`. Its ``timeout``
  is then only a safety net; a plan it stopped says so (``time_limit_hit``). Without a seed, the
  planner stops at the timeout as before. PRM and PRMstar are driven from the calling thread
  (:mod:`kejia_arm.planning.motion.prm_drive`): OMPL's roadmap grown by a counted condition, and the
  query answered by PRM's own graph search with its solution thread idle, so that they repeat too.
* Planners by name: RRTConnect (default), RRTstar, BITstar, PRM, PRMstar, KPIECE1 (``RRT*``,
  ``BIT*``, ``PRM*``, ``KPIECE`` accepted). Planning stops at the first exact solution (or at the
  timeout); ``optimize=True`` lets the asymptotically optimal planners use the whole time.
* The solution is shortened with OMPL's ``PathSimplifier`` (``reduceVertices`` and
  ``ropeShortcutPath``, with OMPL's default effort; on the grasp problems they shorten the
  path by a third, and ``collapseCloseVertices`` after them by 1-2 % for a fifth of the
  simplification time, so it is left out), then **re-checked densely**: every segment sampled so that no joint
  moves more than 0.5 deg and no point of the arm (or of an attached object) moves more than
  1 mm between samples (the compiled filter's rule, a bound on every point's speed about each
  joint, see :meth:`JointSpacePlanner.densify`), one compiled call per segment. A
  path that fails the dense check is rejected and the planner runs again in the time left.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError, PlanningError, shown
from kejia_arm.planning.collision.collision_model import DENSE_CARTESIAN_STEP as DENSE_CARTESIAN_STEP
from kejia_arm.planning.collision.collision_model import DENSE_JOINT_STEP as DENSE_JOINT_STEP
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.system.kinematics.dh import N_JOINTS

#: Largest joint step (rad) between states checked by the planner's motion validator.
MOTION_RESOLUTION = math.radians(1.0)
#: Open ends of the joint ranges are moved inward by this much (rad).
OPEN_END_EPS = 1e-6
#: Planner names and their aliases.
PLANNERS = ("RRTConnect", "RRTstar", "BITstar", "PRM", "PRMstar", "KPIECE1")
_ALIASES = {
    "rrtconnect": "RRTConnect",
    "rrt*": "RRTstar",
    "rrtstar": "RRTstar",
    "bit*": "BITstar",
    "bitstar": "BITstar",
    "prm": "PRM",
    "prm*": "PRMstar",
    "prmstar": "PRMstar",
    "kpiece": "KPIECE1",
    "kpiece1": "KPIECE1",
}
#: Fraction of the time left that a planner call leaves for simplification and the dense check.
RESERVE_FRACTION = 0.15
#: Distance (rad) within which a single-tree planner (KPIECE1) counts a goal as reached.
GOAL_THRESHOLD = 0.02
#: Iteration budget of one :meth:`JointSpacePlanner.plan` with a seed: evaluations of the planner's
#: termination condition, summed over its planner calls.
PLANNER_ITERATIONS = 2_000

_OMPL_QUIET = False


def planner_name(name: str) -> str:
    """Canonical planner name; raises :class:`InputError` for an unknown one."""
    key = str(name).strip().lower()
    if key not in _ALIASES:
        raise InputError(
            f"unknown planner {shown(name)}; choose one of {', '.join(PLANNERS)} (aliases RRT*, BIT*, PRM*, KPIECE)"
        )
    return _ALIASES[key]


def ompl_seed(seed: int) -> int:
    """The value given to OMPL for ``seed`` (0 .. 2**32 - 1): OMPL refuses 0 (it warns and takes 1), so
    seeds are shifted by one; 2**32 - 1 wraps to 1 (the same as 0)."""
    return int(seed) % (2**32 - 1) + 1


def plan_seed(seed: int, q_start: NDArray[np.float64], goals: NDArray[np.float64]) -> int:
    """The seed OMPL gets for one seeded plan: a hash of the planner's ``seed``, the start and the goals (their
    float64 bytes), in 1 .. 2**32 - 1. Each plan draws its own stream, the same for the same problem whatever
    ran before it in the process; two different problems draw different streams."""
    import hashlib

    h = hashlib.blake2b(digest_size=8)
    h.update(int(seed).to_bytes(16, "little", signed=True))
    h.update(np.ascontiguousarray(q_start, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(goals, dtype=np.float64).tobytes())
    return ompl_seed(int.from_bytes(h.digest(), "little"))


def _reseed(ou: Any, value: int) -> None:
    """Re-seed OMPL's seed generator: every generator made from here on (the planner's, its samplers', the
    simplifier's, all made per plan) starts from ``value``. OMPL re-seeds its seed generator whenever
    ``RNG.setSeed`` is called (measured: a later call gives the same numbers as that seed in a fresh process),
    but after the first random number it also logs an error that the sequence is no longer deterministic,
    which holds only for generators made before the call; none of this planner's are, so that log is muted."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(value))
    finally:
        ou.setLogLevel(level)


def _ompl() -> tuple[Any, Any, Any]:
    global _OMPL_QUIET
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if not _OMPL_QUIET:
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
        _OMPL_QUIET = True
    return ob, og, ou


class JointPlanStatus(str, Enum):
    SUCCESS = "success"
    START_INVALID = "start_invalid"
    GOAL_INVALID = "goal_invalid"
    TIMEOUT = "timeout"


@dataclass
class JointPlanResult:
    """A joint-space plan: ``path`` (k, 6) rad from the start to the reached goal."""

    status: JointPlanStatus
    message: str
    path: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, N_JOINTS)))
    goal_index: int = -1
    planning_time: float = 0.0
    simplify_time: float = 0.0
    dense_check_time: float = 0.0
    collision_checks: int = 0
    attempts: int = 0
    raw_states: int = 0
    #: planner iterations used (counted only with a seed: the budget's unit)
    iterations: int = 0
    #: the timeout stopped a planner that had a seed before its iteration budget did (the result then
    #: depends on the machine's speed)
    time_limit_hit: bool = False

    @property
    def ok(self) -> bool:
        return self.status is JointPlanStatus.SUCCESS


class _IterationBudget:
    """Termination of a seeded planner: ``iterations`` evaluations in all, ``deadline`` (perf_counter
    seconds) only as a safety net that is recorded when it fires."""

    def __init__(self, iterations: int, deadline: float) -> None:
        self.iterations = int(iterations)
        self.deadline = deadline
        self.used = 0
        self.time_limit_hit = False

    @property
    def exhausted(self) -> bool:
        return self.used >= self.iterations or self.time_limit_hit

    def stop(self) -> bool:
        self.used += 1
        if self.used > self.iterations:
            return True
        if time.perf_counter() > self.deadline:
            self.time_limit_hit = True
            return True
        return False

    def condition(self, ob: Any) -> Any:
        return ob.PlannerTerminationCondition(self.stop)


def _path_array(path: Any) -> NDArray[np.float64]:
    """An OMPL geometric path's states as a (k, 6) array."""
    return np.array([[s[j] for j in range(N_JOINTS)] for s in path.getStates()])


def path_length(path: ArrayLike) -> float:
    """Sum of joint-space Euclidean segment lengths (rad)."""
    P = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0


class BatchMotionValidator:
    """Factory for an ``ob.MotionValidator`` that checks a segment in one call of the compiled filter."""

    def __new__(cls, si: Any, model: CollisionModel, resolution: float, lower: NDArray, upper: NDArray) -> Any:
        ob, _, _ = _ompl()
        bounds = list(zip(np.asarray(lower).tolist(), np.asarray(upper).tolist(), strict=True))
        edge = model.edge_in_collision
        step = float(resolution)

        class _MV(ob.MotionValidator):
            def __init__(self, si_: Any):
                super().__init__(si_)
                self.valid = 0
                self.invalid = 0
                #: segments (both ends' 12 values, either direction) that failed the dense re-check
                self.rejected: set[tuple[float, ...]] = set()

            def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:  # noqa: N802 (OMPL's name)
                va = [s1[0], s1[1], s1[2], s1[3], s1[4], s1[5]]
                vb = [s2[0], s2[1], s2[2], s2[3], s2[4], s2[5]]
                # the segment lies in the (convex) bounds if its ends do
                ok = all(lo <= x <= hi and lo <= y <= hi for x, y, (lo, hi) in zip(va, vb, bounds, strict=True))
                if ok and self.rejected and tuple(va + vb) in self.rejected:
                    ok = False
                if ok:
                    ok = not edge(va, vb, step=step)
                if ok:
                    self.valid += 1
                else:
                    self.invalid += 1
                return ok

        return _MV(si)


def _plan_input(
    q_start: ArrayLike, goals: ArrayLike, timeout: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The start (6,) and the goals (m, 6) of :meth:`JointSpacePlanner.plan` as float arrays; InputError
    for a wrong shape, a non-finite angle or a timeout that is not a positive number."""
    qs = np.asarray(q_start, dtype=float).reshape(-1)
    G = np.atleast_2d(np.asarray(goals, dtype=float))
    if qs.size != N_JOINTS or not np.all(np.isfinite(qs)):
        raise InputError(f"q_start must be 6 finite joint angles, got {qs.tolist()}")
    if G.ndim != 2 or G.shape[1] != N_JOINTS or G.shape[0] == 0 or not np.all(np.isfinite(G)):
        raise InputError(f"goals must be (m, 6) finite joint angles, got shape {G.shape}")
    if not (timeout > 0 and math.isfinite(timeout)):
        raise InputError(f"timeout must be a positive number of seconds, got {timeout}")
    return qs, G


def _no_path_reason(budget: _IterationBudget | None, timeout: float) -> str:
    """Why a search ended without a path: the timeout (unseeded), the time limit before the iteration
    budget, or the budget."""
    if budget is None:
        return f"no collision-free path within {timeout:.3g} s"
    if budget.time_limit_hit:
        return (
            f"no collision-free path: the time limit {timeout:.3g} s ended the search after "
            f"{budget.used} of its {budget.iterations} iterations"
        )
    return f"no collision-free path within {budget.iterations} planner iterations"


@dataclass
class _Problem:
    """One plan's OMPL objects: the set-up, its state space, space information and motion validator, the start, the
    goal (all goal states), the goal states, the goals as the caller gave them with the indices of the valid
    ones, and the planner."""

    ss: Any
    space: Any
    si: Any
    mv: Any
    start: Any
    goal: Any
    goal_states: list[Any]
    G: NDArray[np.float64]
    valid_goals: list[int]
    planner: Any = None


class JointSpacePlanner:
    """OMPL planning in joint space against a :class:`CollisionModel` (see the module docstring)."""

    def __init__(
        self,
        model: CollisionModel,
        *,
        planner: str = "RRTConnect",
        resolution: float = MOTION_RESOLUTION,
        optimize: bool = False,
        seed: int | None = None,
        range_rad: float | None = None,
        iterations: int = PLANNER_ITERATIONS,
    ):
        self.model = model
        if not (isinstance(iterations, int) and iterations > 0):
            raise InputError(f"iterations must be a positive integer, got {iterations!r}")
        self.iterations = iterations
        self.planner = planner_name(planner)
        if not (0 < resolution <= 0.2):
            raise InputError(f"motion resolution must lie in (0, 0.2] rad, got {resolution}")
        self.resolution = float(resolution)
        self.optimize = optimize
        self.seed = seed
        self.range_rad = range_rad
        lim = model.params.limits
        lo = lim.lower + np.where(np.array(lim.lower_open), OPEN_END_EPS, 0.0)
        hi = lim.upper - np.where(np.array(lim.upper_open), OPEN_END_EPS, 0.0)
        self.lower, self.upper = lo, hi

    @property
    def deterministic(self) -> bool:
        """Seeded: planning ends by the iteration budget, the timeout is a safety net (module docstring)."""
        return self.seed is not None

    # ---- validity
    def state_valid(self, q: NDArray[np.float64]) -> bool:
        return bool(np.all((q >= self.lower) & (q <= self.upper))) and not self.model.in_collision(q)

    def validity_checker(self) -> Any:
        """OMPL's state validity checker: a function of an OMPL state, within the bounds and
        collision-free (:meth:`CollisionModel.in_collision`)."""
        in_collision = self.model.in_collision
        bounds = list(zip(self.lower.tolist(), self.upper.tolist(), strict=True))

        def is_valid(s: Any) -> bool:
            v = [s[0], s[1], s[2], s[3], s[4], s[5]]
            for x, (a, b) in zip(v, bounds, strict=True):
                if not a <= x <= b:
                    return False
            return not in_collision(v)

        return is_valid

    def densify(self, path: ArrayLike) -> NDArray[np.float64]:
        """Samples of a joint path with joint steps <= 0.5 deg and every point of the arm moving <= 1 mm.

        Each straight segment is cut into n equal steps (:meth:`CollisionModel.edge_states` with
        ``dense``): n is the larger of the joint-step count and the Cartesian count from a bound on how
        far any point of the arm's spheres (and of an attached object) can move, the sum over the
        joints of the joint's step times the point's largest distance from that joint's axis along the
        segment. The samples lie on the straight joint-space lines, through every waypoint.
        """
        return self._dense_samples(path)[0]

    def _dense_parts(self, path: ArrayLike) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
        P = np.asarray(path, dtype=float).reshape(-1, N_JOINTS)
        parts = [self.model.edge_states(P[i], P[i + 1], dense=True)[(1 if i else 0) :] for i in range(len(P) - 1)]
        return P, parts

    def _dense_samples(self, path: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`densify`'s samples D and their frames (``CollisionModel.frames``)."""
        P, parts = self._dense_parts(path)
        D = np.concatenate(parts) if parts else P
        return D, self.model.frames(D)

    def dense_check(self, path: ArrayLike) -> tuple[bool, int]:
        """(collision-free?, index of the first :meth:`densify` sample out of the bounds or colliding, or -1).

        One compiled call per segment (:meth:`CollisionModel.edge_in_collision` with ``dense``); only a
        segment that collides has its samples checked in order, for the index."""
        P = np.asarray(path, dtype=float).reshape(-1, N_JOINTS)
        model = self.model
        inl = np.all((P >= self.lower - 1e-12) & (P <= self.upper + 1e-12), axis=1)
        if len(P) < 2:
            return (False, 0) if not inl.all() or model.in_collision(P[0]) else (True, -1)
        ends = [P[i].tolist() for i in range(len(P))]

        def start(i: int) -> int:  # index of waypoint i among the samples (asked only when a check fails)
            return sum(model.edge_state_count(ends[k], ends[k + 1], dense=True) - 1 for k in range(i))

        if not inl.all():  # the bounds are a box: between waypoints inside it, every sample is
            return False, start(int(np.argmin(inl)))
        for i in range(len(P) - 1):
            if model.edge_in_collision(ends[i], ends[i + 1], dense=True):
                D = model.edge_states(P[i], P[i + 1], dense=True)
                hit = model.in_collision_batch(D, stop_at_first=True)
                return False, start(i) + int(np.argmax(hit))
        return True, -1

    def coarse_check(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        """The motion validator's check of one segment (joint step <= the planning resolution)."""
        return not self.model.edge_in_collision(
            np.asarray(a, dtype=float).tolist(), np.asarray(b, dtype=float).tolist(), step=self.resolution
        )

    # ---- planning
    def setup(self) -> tuple[Any, Any, Any, Any]:
        """OMPL's ``SimpleSetup`` for this planner's joint space: (setup, state space, space information,
        motion validator), with the bounds, the validity checker and the batch motion validator set."""
        ob, og, _ = _ompl()
        space = ob.RealVectorStateSpace(N_JOINTS)
        bounds = ob.RealVectorBounds(N_JOINTS)
        for j in range(N_JOINTS):
            bounds.setLow(j, float(self.lower[j]))
            bounds.setHigh(j, float(self.upper[j]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        si = ss.getSpaceInformation()
        ss.setStateValidityChecker(self.validity_checker())
        mv = BatchMotionValidator(si, self.model, self.resolution, self.lower, self.upper)
        si.setMotionValidator(mv)
        si.setStateValidityCheckingResolution(self.resolution / max(space.getMaximumExtent(), 1e-9))
        return ss, space, si, mv

    def try_direct(self, q_start: ArrayLike, q_goal: ArrayLike) -> JointPlanResult | None:
        """The straight joint-space segment if it passes the motion check and the dense re-check, else None."""
        t0 = time.perf_counter()
        c0 = self.model.checks
        a = np.asarray(q_start, dtype=float).reshape(N_JOINTS)
        b = np.asarray(q_goal, dtype=float).reshape(N_JOINTS)
        if not (self.state_valid(a) and self.state_valid(b)) or not self.coarse_check(a, b):
            return None
        path = np.stack([a, b])
        if not self.dense_check(path)[0]:
            return None
        el = time.perf_counter() - t0
        return JointPlanResult(
            JointPlanStatus.SUCCESS, "direct joint-space segment", path, 0, el, 0.0, 0.0, self.model.checks - c0, 0, 2
        )

    def plan(
        self, q_start: ArrayLike, goals: ArrayLike, timeout: float, *, skip_direct: tuple[int, ...] = ()
    ) -> JointPlanResult:
        """Plan from ``q_start`` to any of ``goals`` ((m, 6) or (6,)) within ``timeout`` s.

        The straight segment to each goal is tried first (except for the goal indices in
        ``skip_direct``, already tried by the caller). With a seed, ``timeout`` is a safety net and
        the planner's iteration budget ends the search (module docstring)."""
        t0 = time.perf_counter()
        qs, G = _plan_input(q_start, goals, timeout)
        checks0 = self.model.checks
        if not self.state_valid(qs):
            return JointPlanResult(
                JointPlanStatus.START_INVALID,
                "start configuration is out of limits or in collision",
                collision_checks=self.model.checks - checks0,
            )
        valid_goals = [i for i in range(G.shape[0]) if self.state_valid(G[i])]
        if not valid_goals:
            return JointPlanResult(
                JointPlanStatus.GOAL_INVALID,
                "every goal configuration is out of limits or in collision",
                collision_checks=self.model.checks - checks0,
            )
        direct = self._plan_direct(qs, G, valid_goals, skip_direct, t0, timeout, checks0)
        if direct is not None:
            return direct
        return self._search(self._ompl_problem(qs, G, valid_goals), t0, timeout, checks0)

    def _plan_direct(
        self,
        qs: NDArray[np.float64],
        G: NDArray[np.float64],
        valid_goals: list[int],
        skip_direct: tuple[int, ...],
        t0: float,
        timeout: float,
        checks0: int,
    ) -> JointPlanResult | None:
        """The straight segment to the first valid goal (not in ``skip_direct``) that passes the motion check
        and the dense re-check, or None; without a seed it gives up after a quarter of ``timeout``."""
        for i in valid_goals:
            if i in skip_direct:
                continue
            path = np.stack([qs, G[i]])
            if not self.deterministic and time.perf_counter() - t0 > 0.25 * timeout:
                break
            if not self.coarse_check(qs, G[i]):
                continue
            ok, _ = self.dense_check(path)
            if ok:
                el = time.perf_counter() - t0
                return JointPlanResult(
                    JointPlanStatus.SUCCESS,
                    "direct joint-space segment",
                    path,
                    i,
                    el,
                    0.0,
                    0.0,
                    self.model.checks - checks0,
                    0,
                    2,
                )
        return None

    def _ompl_problem(self, qs: NDArray[np.float64], G: NDArray[np.float64], valid_goals: list[int]) -> _Problem:
        """OMPL set up for one plan: with a seed, OMPL re-seeded for this plan (:func:`plan_seed`), then the
        start, the goal states, the planner and the objective."""
        ob, og, ou = _ompl()
        if self.seed is not None:
            _reseed(ou, plan_seed(self.seed, qs, G[valid_goals]))
        ss, space, si, mv = self.setup()
        start = space.allocState()
        for j in range(N_JOINTS):
            start[j] = float(qs[j])
        goal = ob.GoalStates(si)
        goal.setThreshold(GOAL_THRESHOLD)
        goal_states = []
        for i in valid_goals:
            g = space.allocState()
            for j in range(N_JOINTS):
                g[j] = float(G[i, j])
            goal.addState(g)
            goal_states.append(g)
        ss.setStartState(start)
        ss.setGoal(goal)
        planner = getattr(og, self.planner)(si)
        if self.range_rad is not None and hasattr(planner, "setRange"):
            planner.setRange(float(self.range_rad))
        ss.setPlanner(planner)
        # path length objective; without optimize, any solution satisfies it, so RRT* and BIT*
        # (which report a solution only when they stop) return at the first one
        obj = ob.PathLengthOptimizationObjective(si)
        if not self.optimize:
            obj.setCostThreshold(ob.Cost(1e9))
        ss.setOptimizationObjective(obj)
        try:
            ss.setup()
        except Exception as e:  # pragma: no cover - OMPL setup errors are programming errors
            raise PlanningError(f"OMPL setup failed: {e}") from None
        return _Problem(ss, space, si, mv, start, goal, goal_states, G, valid_goals, planner)

    def _search(self, pb: _Problem, t0: float, timeout: float, checks0: int) -> JointPlanResult:
        """OMPL's attempts until a solution passes the dense re-check, or the budget (seeded) or the
        timeout ends the search: each solution simplified (while time is left) and checked densely; one
        that fails is dropped and the planner starts again."""
        ob, og, _ = _ompl()
        ss, goal = pb.ss, pb.goal
        pdef = ss.getProblemDefinition()
        attempts = 0
        plan_time = simp_time = dense_time = 0.0
        raw = 0
        budget = _IterationBudget(self.iterations, t0 + timeout) if self.deterministic else None
        while True:
            left = timeout - (time.perf_counter() - t0)
            if budget is not None:
                if budget.exhausted or left <= 0:
                    budget.time_limit_hit = budget.time_limit_hit or left <= 0
                    break
            elif left <= 1e-3:
                break
            attempts += 1
            ts = time.perf_counter()
            left *= 1.0 - RESERVE_FRACTION  # leave time for simplification and the dense check
            if pb.planner is not None and self.planner.startswith("PRM"):
                code = self._prm_solve(pb, budget, ts + left)
            else:
                stop = budget.condition(ob) if budget is not None else ob.timedPlannerTerminationCondition(left)
                if self.optimize:
                    ptc = stop
                else:
                    ptc = ob.plannerOrTerminationCondition(stop, ob.exactSolnPlannerTerminationCondition(pdef))
                code = ss.solve(ptc).getStatus()
            plan_time += time.perf_counter() - ts
            exact = code == ob.PlannerStatus.EXACT_SOLUTION
            if not exact and code == ob.PlannerStatus.APPROXIMATE_SOLUTION:
                exact = self._close_approximate(ss, pb.goal_states, pb.mv)
            if not exact:
                continue
            raw = ss.getSolutionPath().getStateCount()
            prm = self.planner.startswith("PRM")
            raw_path = _path_array(ss.getSolutionPath()) if prm else None
            ts = time.perf_counter()
            left = timeout - (time.perf_counter() - t0)
            simplify = left > 2e-3 if budget is None else not budget.time_limit_hit
            if simplify:
                ps = og.PathSimplifier(pb.si)
                sol = ss.getSolutionPath()
                ps.reduceVertices(sol)
                ps.ropeShortcutPath(sol)
            simp_time += time.perf_counter() - ts
            P = _path_array(ss.getSolutionPath())
            ts = time.perf_counter()
            ok, _ = self.dense_check(P)
            dense_time += time.perf_counter() - ts
            if ok:
                gi = int(np.argmin(np.abs(pb.G[pb.valid_goals] - P[-1]).max(axis=1)))
                P[-1] = pb.G[pb.valid_goals[gi]]
                return JointPlanResult(
                    JointPlanStatus.SUCCESS,
                    f"{self.planner}: exact solution",
                    P,
                    pb.valid_goals[gi],
                    plan_time,
                    simp_time,
                    dense_time,
                    self.model.checks - checks0,
                    attempts,
                    raw,
                    budget.used if budget is not None else 0,
                    budget is not None and budget.time_limit_hit,
                )
            if raw_path is not None:
                # PRM would find the same edges (and the simplifier the same shortcut) again in any roadmap
                # through the same start and goals: the motion validator refuses from now on the segment that
                # failed and every edge of the raw path that fails the dense re-check
                self._reject_segments(pb.mv, P, raw_path)
            ss.clear()  # the dense check found a collision between motion-validator samples: plan again
            ss.setStartState(pb.start)
            ss.setGoal(goal)
        return JointPlanResult(
            JointPlanStatus.TIMEOUT,
            f"{self.planner}: {_no_path_reason(budget, timeout)}",
            planning_time=plan_time,
            simplify_time=simp_time,
            dense_check_time=dense_time,
            collision_checks=self.model.checks - checks0,
            attempts=attempts,
            raw_states=raw,
            iterations=budget.used if budget is not None else 0,
            time_limit_hit=budget is not None and budget.time_limit_hit,
        )

    def _reject_segments(self, mv: Any, P: NDArray[np.float64], raw: NDArray[np.float64]) -> None:
        """Add to the motion validator's refused segments the first segment of P, and every segment of ``raw``,
        that fails the dense re-check (both directions)."""
        bad = [raw[i : i + 2] for i in range(len(raw) - 1) if not self.dense_check(raw[i : i + 2])[0]]
        bad += [P[i : i + 2] for i in range(len(P) - 1) if not self.dense_check(P[i : i + 2])[0]][:1]
        for seg in bad:
            a, b = seg[0].tolist(), seg[1].tolist()
            mv.rejected.update({tuple(a + b), tuple(b + a)})

    def _prm_solve(self, pb: _Problem, budget: _IterationBudget | None, deadline: float) -> Any:
        """PRM's attempt (:func:`prm_drive.drive`): EXACT_SOLUTION when its path reaches a goal milestone, else
        TIMEOUT; ends by the budget (seeded) or at ``deadline`` (perf_counter s)."""
        from kejia_arm.planning.motion import prm_drive

        ob, _, _ = _ompl()
        if budget is not None:
            stop, exhausted = budget.stop, (lambda: budget.exhausted)
        else:
            stop = exhausted = lambda: time.perf_counter() > deadline
        ok = prm_drive.drive(ob, pb.ss, pb.planner, pb.goal_states, N_JOINTS, stop, exhausted, optimize=self.optimize)
        return ob.PlannerStatus.EXACT_SOLUTION if ok else ob.PlannerStatus.TIMEOUT

    def _close_approximate(self, ss: Any, goal_states: list[Any], mv: Any) -> bool:
        """An approximate solution ending within GOAL_THRESHOLD of a goal is closed by one checked segment."""
        path = ss.getSolutionPath()
        if path.getStateCount() == 0:
            return False
        last = path.getState(path.getStateCount() - 1)
        q = np.array([last[j] for j in range(N_JOINTS)])
        for g in goal_states:
            qg = np.array([g[j] for j in range(N_JOINTS)])
            if np.linalg.norm(qg - q) <= GOAL_THRESHOLD and mv.checkMotion(last, g):
                path.append(g)
                return True
        return False

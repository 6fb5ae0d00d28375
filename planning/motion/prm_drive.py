"""OMPL's PRM (and PRMstar) driven from the calling thread, so that a seeded PRM repeats exactly.

``PRM::solve`` (OMPL 2.0.1, ``geometric/planners/prm/src/PRM.cpp``) adds the start and a goal milestone,
then grows the roadmap in the calling thread (``constructRoadmap``: ``growRoadmap`` for 0.4 s and
``expandRoadmap`` for 0.2 s of the wall clock in turn) while a second thread (``checkForSolution``)
looks for a path every millisecond and samples further goal states. Which roadmap the path is found
in depends on the scheduler; a Python termination condition, validity checker or goal sampling in
that thread waits for the interpreter lock, which the caller holds while it joins the thread.

Here the same planner object is driven by its public calls, all in the calling thread:

* **Growth**: ``growRoadmapPtc`` and ``expandRoadmapPtc`` (OMPL's own sampling, ``addMilestone`` and
  random bounces) with a termination condition that counts its evaluations, alternating 2:1 as
  ``constructRoadmap`` does (:data:`GROW_EVALUATIONS`, :data:`EXPAND_EVALUATIONS`); the plan's
  iteration budget is charged once per OMPL iteration (a milestone tried, a bounce). These calls
  start no thread, so a Python condition is safe in them.
* **Query**: ``solve`` with OMPL's C++ ``plannerAlwaysTerminatingCondition``. PRM then adds the start
  milestone and one goal milestone per call (so it is called once per goal state first), starts its
  solution thread, which sees the condition true and returns before it reads the graph or samples a
  goal, does not grow the roadmap, and answers from the roadmap as it stands with
  ``constructApproximateSolution``: the same A* (``boost::astar_search``, path length, PRM's cost
  heuristic) as its solution search, from the start toward each goal milestone. When a goal milestone
  is in the start's component the answer ends exactly on it (distance 0): PRM's exact answer, reported
  by OMPL as an approximate solution of difference 0. :func:`query` checks that the path's last state
  equals a goal state bit for bit.

What calls Python, and where: the validity checker (start and goal milestones, sampling), the motion
validator (``addMilestone``'s connections, the bounces) and the growth conditions, all from the
calling thread; OMPL's solution thread evaluates only the C++ condition. The random numbers come from
the planner's samplers and its own generator, created and drawn in the calling thread in a fixed
order, so a seeded process draws the same sequence.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

#: Evaluations of the termination condition in one ``growRoadmapPtc`` call between two queries (about
#: half as many milestones: growRoadmap evaluates it before and after each valid sample).
GROW_EVALUATIONS = 16
#: Evaluations in one ``expandRoadmapPtc`` call (one random bounce each), half the growth's as in OMPL's
#: ``constructRoadmap``.
EXPAND_EVALUATIONS = 8
#: A query searches the whole start component for each goal (its cost grows with the roadmap): after a
#: growth step the roadmap is queried again only once it has this many times the milestones it had at the
#: last query (so the queries cost a bounded multiple of the growth, and a connection is seen at most
#: a tenth of the roadmap later).
QUERY_GROWTH = 1.1


def _chunk(evaluations: int, stop: Callable[[], bool], per_step: int) -> Callable[[], bool]:
    """A growth call's condition: true after ``evaluations`` evaluations, or when ``stop`` is; ``stop`` is asked
    at every ``per_step``-th evaluation of the chunk (one per planner iteration: growRoadmap evaluates its
    condition twice per milestone, expandRoadmap once per bounce), so that it counts OMPL's iterations."""
    count = 0

    def done() -> bool:
        nonlocal count
        count += 1
        if count > evaluations:
            return True
        return stop() if count % per_step == 0 else False

    return done


def _same_state(a: Any, b: Any, n: int) -> bool:
    return all(a[j] == b[j] for j in range(n))


def query(ob: Any, ss: Any, goal_states: Sequence[Any], n: int) -> bool:
    """PRM's answer from its roadmap as it stands (module docstring): True if the set-up's solution path now
    runs through the roadmap from the start to a goal milestone (its last state equal to a goal state)."""
    pdef = ss.getProblemDefinition()
    pdef.clearSolutionPaths()
    status = ss.solve(ob.plannerAlwaysTerminatingCondition())
    if status.getStatus() not in (ob.PlannerStatus.APPROXIMATE_SOLUTION, ob.PlannerStatus.EXACT_SOLUTION):
        return False
    path = ss.getSolutionPath()
    if path.getStateCount() < 2:
        return False
    last = path.getState(path.getStateCount() - 1)
    return any(_same_state(last, g, n) for g in goal_states)


def drive(
    ob: Any,
    ss: Any,
    planner: Any,
    goal_states: Sequence[Any],
    n: int,
    stop: Callable[[], bool],
    exhausted: Callable[[], bool],
    *,
    optimize: bool = False,
) -> bool:
    """Grow the PRM roadmap of ``planner`` (the set-up's planner) until a query reaches a goal (queries as
    :data:`QUERY_GROWTH` says; with ``optimize``, none until ``exhausted``), and a last query when the budget
    ends: True if the set-up's solution path is then PRM's path to a goal milestone.

    ``stop`` is evaluated once per growth step and says when to end; ``exhausted`` is asked between steps.
    The start and the goals are made milestones first (one query per goal state)."""
    found = False
    for _ in goal_states:
        found = query(ob, ss, goal_states, n)
        if found and not optimize:
            return True
    grow = True
    asked = planner.milestoneCount()
    while not exhausted():
        if grow:
            planner.growRoadmapPtc(ob.PlannerTerminationCondition(_chunk(GROW_EVALUATIONS, stop, 2)))
        else:
            planner.expandRoadmapPtc(ob.PlannerTerminationCondition(_chunk(EXPAND_EVALUATIONS, stop, 1)))
        grow = not grow
        if optimize or planner.milestoneCount() < asked * QUERY_GROWTH:
            continue
        asked = planner.milestoneCount()
        if query(ob, ss, goal_states, n):
            return True
    return query(ob, ss, goal_states, n)

"""OMPL's PRM driven from the calling thread (planning/motion/prm_drive.py): a seeded PRM repeats in fresh
processes, its answer is the shortest path through its own roadmap, and no Python runs in its solution thread."""

from __future__ import annotations

import heapq
import json
import subprocess
import sys
import threading

import numpy as np
import pytest

from kejia_arm.bench.benchmark_suites import load_suite
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.motion import ompl_planner, prm_drive
from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner, _ompl

#: seeded problems of several suites (scenes), each planned in one fresh process per run
_PROBLEMS = ("table_pick_000", "box_000", "cage_001", "clutter_004", "bookshelf_003", "table_under_pick_002")

_PLAN_SUITE_PROBLEMS = """
import json, sys
from kejia_arm.bench.benchmark_suites import load_suite
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner
planner, seed, ids = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(",")
out = {}
for pid in ids:
    p = [q for q in load_suite(pid.rsplit("_", 1)[0]).problems if q.id == pid][0]
    model = CollisionModel(p.build_scene(), finger_position=p.finger_open)
    r = JointSpacePlanner(model, planner=planner, seed=seed).plan(p.q_start, p.goals, 60.0)
    out[pid] = {"ok": r.ok, "path": r.path.tolist(), "iterations": r.iterations, "attempts": r.attempts,
                "time_limit_hit": r.time_limit_hit, "goal": r.goal_index}
print(json.dumps(out))
"""


def _plan_in_fresh_process(planner: str, seed: int) -> dict:
    argv = [planner, str(seed), ",".join(_PROBLEMS)]
    # the timeout is a safety net against a hang, not part of the verdict
    r = subprocess.run([sys.executable, "-c", _PLAN_SUITE_PROBLEMS, *argv], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("planner", ["PRM", "PRMstar"])
def test_seeded_prm_repeats_in_fresh_processes(planner: str) -> None:
    """The same seed in two fresh processes: the same waypoints (to 1e-12), iterations and attempts on every
    problem; most problems need OMPL (not the straight segment), and another seed changes some path."""
    a, b = _plan_in_fresh_process(planner, 4), _plan_in_fresh_process(planner, 4)
    for pid in _PROBLEMS:
        ra, rb = a[pid], b[pid]
        assert ra["ok"] and rb["ok"], pid
        assert not ra["time_limit_hit"] and not rb["time_limit_hit"], pid
        assert (ra["iterations"], ra["attempts"], ra["goal"]) == (rb["iterations"], rb["attempts"], rb["goal"]), pid
        np.testing.assert_allclose(np.array(ra["path"]), np.array(rb["path"]), rtol=0, atol=1e-12, err_msg=pid)
    searched = [pid for pid in _PROBLEMS if a[pid]["attempts"] >= 1]
    assert len(searched) >= 4, "most problems must be solved by PRM, not by the straight segment"
    c = _plan_in_fresh_process(planner, 5)
    differs = [len(c[p]["path"]) != len(a[p]["path"]) or not np.allclose(c[p]["path"], a[p]["path"]) for p in searched]
    assert any(differs), "a different seed must give a different roadmap"


def _suite_problem(pid: str):
    return [q for q in load_suite(pid.rsplit("_", 1)[0]).problems if q.id == pid][0]


def _roadmap(planner) -> tuple[list[tuple[float, ...]], dict[int, list[int]], list[int], list[int]]:
    """PRM's roadmap as OMPL exports it: vertex states, adjacency, start and goal vertex indices."""
    ob, _, _ = _ompl()
    pd = ob.PlannerData(planner.getSpaceInformation())
    planner.getPlannerData(pd)
    states = [tuple(pd.getVertex(i).getState()[j] for j in range(6)) for i in range(pd.numVertices())]
    adj = {i: list(pd.getEdges(i)) for i in range(pd.numVertices())}
    starts = [pd.getStartIndex(i) for i in range(pd.numStartVertices())]
    goals = [pd.getGoalIndex(i) for i in range(pd.numGoalVertices())]
    return states, adj, starts, goals


def _dijkstra(states, adj, source: int) -> list[float]:
    dist = [np.inf] * len(states)
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for v in adj[u]:
            nd = d + float(np.linalg.norm(np.subtract(states[u], states[v])))
            if nd < dist[v]:
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist


@pytest.mark.parametrize("pid", ["clutter_004", "cage_001", "box_000"])
def test_prm_answer_is_the_shortest_path_through_its_roadmap(pid: str) -> None:
    """The drive's raw answer runs along roadmap edges from the start to a goal milestone, and its length is
    the shortest start-goal distance through the roadmap, found here by an independent Dijkstra (1e-9)."""
    p = _suite_problem(pid)
    jp = JointSpacePlanner(CollisionModel(p.build_scene(), finger_position=p.finger_open), planner="PRM", seed=7)
    G = np.atleast_2d(p.goals)
    valid = [i for i in range(len(G)) if jp.state_valid(G[i])]
    pb = jp._ompl_problem(np.asarray(p.q_start, float), G, valid)
    ob, _, _ = _ompl()
    budget = ompl_planner._IterationBudget(jp.iterations, float("inf"))
    assert prm_drive.drive(ob, pb.ss, pb.planner, pb.goal_states, 6, budget.stop, lambda: budget.exhausted)
    path = [tuple(s[j] for j in range(6)) for s in pb.ss.getSolutionPath().getStates()]
    states, adj, starts, goals = _roadmap(pb.planner)
    assert len(states) > len(valid) + 1, "the roadmap must have grown"
    index = {s: i for i, s in enumerate(states)}
    assert index[path[0]] in starts and index[path[-1]] in goals
    for u, v in zip(path, path[1:], strict=False):
        assert index[v] in adj[index[u]], "every step of the answer is a roadmap edge"
    length = sum(float(np.linalg.norm(np.subtract(u, v))) for u, v in zip(path, path[1:], strict=False))
    dist = _dijkstra(states, adj, index[path[0]])
    reached = [g for g in goals if np.isfinite(dist[g])]
    # PRM's A* stops at the first goal milestone it reaches in goal order; that one's shortest distance
    assert reached and length == pytest.approx(dist[index[path[-1]]], abs=1e-9)


_THREADS = """
import json, threading
import numpy as np
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner
from kejia_arm.planning.world.scene import load_scene
seen = {"in_collision": set(), "edge_in_collision": set(), "condition": set()}
model = CollisionModel(load_scene("cluttered_table"))
for name in ("in_collision", "edge_in_collision"):
    fn = getattr(model, name)
    def traced(*a, _fn=fn, _name=name, **k):
        seen[_name].add(threading.get_ident())
        return _fn(*a, **k)
    setattr(model, name, traced)
from kejia_arm.planning.motion import ompl_planner
stop = ompl_planner._IterationBudget.stop
def traced_stop(self):
    seen["condition"].add(threading.get_ident())
    return stop(self)
ompl_planner._IterationBudget.stop = traced_stop
jp = JointSpacePlanner(model, planner="PRM", seed=3)
lim = model.params.limits
rng = np.random.default_rng(5)
Q = lim.lower + (lim.upper - lim.lower) * rng.random((4000, 6))
V = Q[~model.in_collision_batch(Q)]
start = V[0]
goals = [g for g in V[1:] if not jp.coarse_check(start, g)][:4]
r = jp.plan(start, np.array(goals), 60.0)
print(json.dumps({"ok": r.ok, "attempts": r.attempts, "main": threading.get_ident(),
                  "seen": {k: sorted(v) for k, v in seen.items()}}))
"""


def test_prm_with_several_goals_calls_python_only_from_the_calling_thread() -> None:
    """OMPL's PRM deadlocked (GIL) when its solution thread sampled several goal states through the Python
    checker. Driven from the calling thread, every Python call of a plan with four goals (validity checker,
    motion validator, growth condition) is made from the calling thread."""
    # in a fresh process: a deadlock would hang there, the timeout is only the safety net
    r = subprocess.run([sys.executable, "-c", _THREADS], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["ok"] and out["attempts"] >= 1
    for name, threads in out["seen"].items():
        assert threads == [out["main"]], name


def test_drive_needs_no_thread_of_its_own() -> None:
    """In this process too: the drive's Python calls all come from the calling thread (no helper thread)."""
    p = _suite_problem("cage_001")
    model = CollisionModel(p.build_scene(), finger_position=p.finger_open)
    seen: set[int] = set()
    edge = model.edge_in_collision

    def traced(*a, **k):
        seen.add(threading.get_ident())
        return edge(*a, **k)

    model.edge_in_collision = traced  # type: ignore[method-assign]
    r = JointSpacePlanner(model, planner="PRMstar", seed=2).plan(p.q_start, p.goals, 60.0)
    assert r.ok and seen == {threading.get_ident()}


def test_prm_does_not_return_to_a_segment_the_dense_check_refused() -> None:
    """cluttered_table problem 13 (bench planning's random problems): PRM's first answer runs along the
    straight start-goal edge, which passes the motion validator's 1 deg steps but not the dense re-check.
    A new roadmap through the same start and goals would find that edge again (this plan used to repeat it
    until the timeout, with no iteration spent): the validator now refuses it, and the second attempt plans."""
    from kejia_arm.bench.planning import random_problems
    from kejia_arm.planning.grasping.grasp_planning import plan_grasp

    p = list(random_problems("cluttered_table", 13, planner="PRM"))[-1]
    r = plan_grasp(p.scene, p.object_name, p.q_start, planner="PRM", timeout=60.0, seed=p.seed)
    assert r.ok, r.message
    assert r.stats["planner_attempts"] >= 2 and r.stats["planner_iterations"] > 0
    assert not r.stats.get("time_limit_hit")

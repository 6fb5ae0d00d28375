"""The collision kernel's figures for ``kejia-arm bench planning`` (issue 23), all measured in one process.

* ``checks``: microseconds per configuration and per state along an edge, on seeded random
  configurations of a scene (fingers open), for the compiled sphere filter
  (:meth:`CollisionModel.in_collision` with a list, :meth:`CollisionModel.edge_in_collision`), the
  numpy culling (``in_collision_numpy``, and a motion check on it: the
  segment's states made in numpy and checked by ``in_collision_batch_numpy``), FCL alone
  (``in_collision_fcl``) and Drake's ``SceneGraphCollisionChecker`` on the same scene and ACM
  (``CheckConfigCollisionFree``, ``CheckEdgeCollisionFree`` with a 1 deg edge step: its states per
  edge are ceil(|dq|_2 / step), ours ceil(|dq|_inf / step)). Edges: straight segments between
  random collision-free configurations, shortened to ``EDGE_FRACTION`` of the way (RRTConnect's
  edges are of that order), only those FCL finds free, so every state of every edge is checked.
  Each method runs ``repeats`` times interleaved with the others; the figure is the median.
* ``suites``: RRTConnect on every feasible problem of the stored benchmark suites, seeded:
  median OMPL planning time and median plan() time (direct try, planning, simplification and the
  dense re-check).
* ``sphere_fits``: per URDF collision geometry, the outer and inner sphere counts and the excess volume
  of the outer union (over the shape's volume);
* ``grasp``: ``plan_grasp`` on seeded random table_pick problems: median total time; and the same
  problems with 10 and with 1,000 boxes out of the arm's reach added to the scene.
* the far boxes' figures (suites and grasp, :func:`far_scaling`) are the exception to "one process": each count
  runs in fresh interpreters making the same calls, so that both make the same OMPL searches.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Edges of the per-state figure: this fraction of the way between two random free configurations.
EDGE_FRACTION = 0.3
EDGE_STEP = math.radians(1.0)
#: Far obstacles of the scaling figure: 5 cm boxes on a ring this far from the arm's axis 1 (m).
FAR_RING = 2.0


def drake_checker(scene: Any, finger_position: float = 0.04) -> tuple[Any, Callable[[NDArray[np.float64]], Any]]:
    """Drake's ``SceneGraphCollisionChecker`` of the arm in ``scene`` (objects welded where they stand), the
    stored ACM as collision filters; and a function of six joint angles to the checker's configuration
    (the two finger joints at ``finger_position``)."""
    from pydrake.math import RigidTransform
    from pydrake.planning import RobotDiagramBuilder, SceneGraphCollisionChecker

    from kejia_arm.planning.collision.allowed_collisions import load_allowed_collisions
    from kejia_arm.planning.world.drake_scene import add_scene_to_plant
    from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS, add_arm

    builder = RobotDiagramBuilder(time_step=0.0)
    plant = builder.plant()
    arm = add_arm(plant, X_WB=RigidTransform(np.asarray(scene.X_WB)))
    add_scene_to_plant(plant, scene, free_objects=False)
    plant.Finalize()
    checker = SceneGraphCollisionChecker(
        model=builder.Build(),
        robot_model_instances=[arm],
        edge_step_size=EDGE_STEP,
        env_collision_padding=0.0,
        self_collision_padding=0.0,
    )
    for a, b in load_allowed_collisions().pairs:
        checker.SetCollisionFilteredBetween(plant.GetBodyByName(a, arm), plant.GetBodyByName(b, arm), True)
    idx = [plant.GetJointByName(j, arm).position_start() for j in ARM_JOINTS]
    fidx = [plant.GetJointByName(j, arm).position_start() for j in FINGER_JOINTS]
    n = plant.num_positions()

    def to_drake(q: NDArray[np.float64]) -> Any:
        x = np.zeros(n)
        x[idx] = q
        x[fidx] = finger_position
        return x

    return checker, to_drake


def _median_us(runs: list[float]) -> float:
    return float(np.median(runs)) * 1e6


def check_costs(scene_name: str, *, n: int = 2000, repeats: int = 5, seed: int = 1) -> dict[str, Any]:
    """Microseconds per configuration and per edge state, per method (see the module docstring)."""
    from kejia_arm.planning.collision import _sphere_kernel
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.world.scene import load_scene

    scene = load_scene(scene_name)
    model = CollisionModel(scene)
    checker, to_drake = drake_checker(scene)
    lim = model.params.limits
    rng = np.random.default_rng(seed)
    Q = lim.lower + (lim.upper - lim.lower) * rng.random((n, 6))
    ref = np.array([model.in_collision_fcl(q) for q in Q])
    free = Q[~ref]
    edges = []
    for k in range(0, len(free) - 1, 2):
        a = free[k]
        b = a + (free[k + 1] - a) * EDGE_FRACTION
        if not any(model.in_collision_fcl(s) for s in model.edge_states(a, b, step=EDGE_STEP)):
            edges.append((a, b))
    edges = edges[: max(1, n // 8)]
    n_states = sum(len(model.edge_states(a, b, step=EDGE_STEP)) for a, b in edges)
    n_drake = sum(max(1, math.ceil(float(np.linalg.norm(b - a)) / EDGE_STEP)) for a, b in edges)
    Ql = [q.tolist() for q in Q]
    El = [(a.tolist(), b.tolist()) for a, b in edges]
    Xd = [to_drake(q) for q in Q]
    Ed = [(to_drake(a), to_drake(b)) for a, b in edges]
    m_fcl = min(n, 500)  # the slow references on a subset

    def old_edge(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        k = max(1, int(math.ceil(np.abs(b - a).max() / EDGE_STEP)))
        S = a + (b - a) * (np.arange(1, k + 1)[:, None] / k)
        return bool(model.in_collision_batch_numpy(S, stop_at_first=True).any())

    def fcl_edge(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        return any(model.in_collision_fcl(s) for s in model.edge_states(a, b, step=EDGE_STEP))

    m_edges_fcl = max(1, len(edges) // 8)
    n_states_fcl = sum(len(model.edge_states(a, b, step=EDGE_STEP)) for a, b in edges[:m_edges_fcl])
    jobs: dict[str, tuple[Callable[[], object], int]] = {
        "config_kernel": (lambda: [model.in_collision(q) for q in Ql], n),
        "config_numpy": (lambda: [model.in_collision_numpy(q) for q in Q], n),
        "config_fcl": (lambda: [model.in_collision_fcl(q) for q in Q[:m_fcl]], m_fcl),
        "config_drake": (lambda: [checker.CheckConfigCollisionFree(x) for x in Xd], n),
        "state_kernel": (lambda: [model.edge_in_collision(a, b, step=EDGE_STEP) for a, b in El], n_states),
        "state_numpy": (lambda: [old_edge(a, b) for a, b in edges], n_states),
        "state_fcl": (lambda: [fcl_edge(a, b) for a, b in edges[:m_edges_fcl]], n_states_fcl),
        "state_drake": (lambda: [checker.CheckEdgeCollisionFree(a, b) for a, b in Ed], n_drake),
    }
    avx2 = _sphere_kernel.avx2()
    names = [*jobs, "config_kernel_scalar", "state_kernel_scalar"]
    runs: dict[str, list[float]] = {k: [] for k in names}
    cpu: dict[str, list[float]] = {k: [] for k in names}  # process CPU time: less at the mercy of the load

    def timed(key: str, fn: Callable[[], object], count: int) -> None:
        t, c = time.perf_counter(), time.process_time()
        fn()
        runs[key].append((time.perf_counter() - t) / count)
        cpu[key].append((time.process_time() - c) / count)

    for _ in range(repeats):
        for key, (fn, count) in jobs.items():
            timed(key, fn, count)
        _sphere_kernel.set_avx2(False)
        for key in ("config_kernel", "state_kernel"):
            fn, count = jobs[key]
            timed(key + "_scalar", fn, count)
        _sphere_kernel.set_avx2(avx2)
    out: dict[str, Any] = {k: _median_us(v) for k, v in runs.items()}
    out.update({f"{k}_cpu": _median_us(v) for k, v in cpu.items()})
    codes = model.kernel_verdicts(Q)
    out.update(
        scene=scene_name,
        configs=n,
        colliding_share=float(ref.mean()),
        fcl_asked_share=float(np.mean(codes == 2)),
        edges=len(edges),
        states_per_edge=n_states / max(1, len(edges)),
        drake_states_per_edge=n_drake / max(1, len(edges)),
        avx2=avx2,
        kernel=dict(model.kernel_summary),
    )
    return out


def suite_planning(*, timeout: float = 1.0, seed: int = 0, rounds: int = 2) -> dict[str, Any]:
    """RRTConnect on every feasible problem of each stored suite (seeded): median OMPL planning time and
    median plan() time in ms, and the success count; and with far boxes added (:func:`far_scaling`, ``rounds``
    rounds)."""
    from kejia_arm.bench.benchmark_suites import SUITES, load_suite
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner

    out: dict[str, Any] = {}
    for name in SUITES:
        suite = load_suite(name)
        plan_ms, total_ms, solved, tried = [], [], 0, 0
        for p in suite.problems:
            if len(p.goals) == 0:
                continue
            tried += 1
            model = CollisionModel(p.build_scene(), finger_position=p.finger_open)
            jp = JointSpacePlanner(model, seed=seed)
            t = time.perf_counter()
            res = jp.plan(p.q_start, p.goals, timeout)
            total_ms.append((time.perf_counter() - t) * 1e3)
            if res.ok:
                solved += 1
                plan_ms.append(res.planning_time * 1e3)
        out[name] = {
            "problems": tried,
            "solved": solved,
            "planning_ms_median": float(np.median(plan_ms)) if plan_ms else None,
            "plan_call_ms_median": float(np.median(total_ms)) if total_ms else None,
        }
    meds = [v["planning_ms_median"] for v in out.values() if v["planning_ms_median"] is not None]
    out["all_planning_ms_median_of_suites"] = float(np.median(meds)) if meds else None
    out.update(far_scaling("suites", rounds=rounds, timeout=timeout, seed=seed))
    return out


def _with_far_boxes(scene: Any, k: int) -> Any:
    from kejia_arm.planning.world.scene import Box, Obstacle, pose

    X_WB = np.asarray(scene.X_WB)
    far = []
    for i, t in enumerate(np.linspace(0.0, 2 * np.pi, k, endpoint=False)):
        p_B = np.array([FAR_RING * np.cos(t), FAR_RING * np.sin(t), 0.0, 1.0])
        far.append(Obstacle(f"far_{i}", Box((0.05, 0.05, 0.05)), pose((X_WB @ p_B)[:3])))
    return dataclasses.replace(scene, obstacles=tuple(scene.obstacles) + tuple(far))


def grasp_planning(*, problems: int = 10, timeout: float = 1.0, repeats: int = 3) -> dict[str, Any]:
    """plan_grasp on seeded random table_pick problems: median total time (ms, wall and CPU) over ``repeats``
    passes (each problem's scene made before its clock starts) and the success count (of the first pass); and
    the same problems with 10 and with 1,000 far boxes added (:func:`far_scaling`, ``repeats`` rounds)."""
    from kejia_arm.bench.planning import random_problems
    from kejia_arm.planning.grasping.grasp_planning import plan_grasp

    probs = list(random_problems("table_pick", problems, timeout=timeout))
    wall: list[float] = []
    cpu: list[float] = []
    ok = 0
    for rep in range(repeats):
        for p in probs:
            t, c = time.perf_counter(), time.process_time()
            res = plan_grasp(p.scene, p.object_name, p.q_start, planner=p.planner, timeout=p.timeout, seed=p.seed)
            wall.append((time.perf_counter() - t) * 1e3)
            cpu.append((time.process_time() - c) * 1e3)
            ok += rep == 0 and res.status.value == "success"
    out: dict[str, Any] = {
        "table_pick": {"problems": len(probs), "success": ok, "total_ms_median": float(np.median(wall)),
                       "cpu_ms_median": float(np.median(cpu)), "runs": len(wall)},
    }
    far = far_scaling("grasp", rounds=repeats, timeout=timeout, problems=problems)
    for label in ("far_10", "far_1000"):
        out[label] = {"problems": len(probs), "success": far["far_success"][label],
                      "total_ms_median": far["far_plan_call_ms_median"][label],
                      "cpu_ms_median": far["far_cpu_ms_median"][label], "runs": far["far_runs"]}
    out["far_1000_over_far_10"] = far["far_1000_over_far_10"]
    out["far_1000_over_far_10_cpu"] = far["far_1000_over_far_10_cpu"]
    out["far_median_of_ratios"] = far["far_median_of_ratios"]
    out["far_same_paths"] = far["far_same_paths"]
    return out


#: Far-box counts of the scaling figure.
FAR_COUNTS = (10, 1000)


def _far_child(argv: list[str]) -> None:
    """One child of :func:`far_scaling`: ``what`` (suites | grasp), the far-box count, the timeout, the seed and
    the problem count; prints one JSON line: per problem the wall and CPU ms of the call, whether it planned and a
    digest of the path (to 1e-12 rad)."""
    import gc
    import json

    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner

    what, k, timeout, seed, problems = argv[0], int(argv[1]), float(argv[2]), int(argv[3]), int(argv[4])
    rows = []
    if what == "suites":
        from kejia_arm.bench.benchmark_suites import SUITES, load_suite

        for name in SUITES:
            for sp in load_suite(name).problems:
                if len(sp.goals):
                    model = CollisionModel(_with_far_boxes(sp.build_scene(), k), finger_position=sp.finger_open)
                    jp = JointSpacePlanner(model, seed=seed)
                    gc.collect()  # as timeit: no collection of the earlier problems' garbage inside the clock
                    t, c = time.perf_counter(), time.process_time()
                    r = jp.plan(sp.q_start, sp.goals, timeout)
                    rows.append(_far_row(t, c, r.ok, r.path if r.ok else None))
                    del r, jp, model  # freed here, not in the next problem's clock
    else:
        from kejia_arm.bench.planning import random_problems
        from kejia_arm.planning.grasping.grasp_planning import plan_grasp

        for gp in random_problems("table_pick", problems, timeout=timeout):
            scene = _with_far_boxes(gp.scene, k)
            gc.collect()
            t, c = time.perf_counter(), time.process_time()
            g = plan_grasp(scene, gp.object_name, gp.q_start, planner=gp.planner, timeout=gp.timeout, seed=gp.seed)
            rows.append(_far_row(t, c, g.ok, g.path if g.ok else None))
            del g, scene
    print(json.dumps(rows))


def _far_row(t: float, c: float, ok: bool, path: Any) -> list[Any]:
    wall, cpu = (time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3
    digest = "-" if path is None else hashlib.sha1(np.round(np.asarray(path, float), 12).tobytes()).hexdigest()
    return [wall, cpu, bool(ok), digest]


def far_scaling(
    what: str, *, rounds: int = 2, timeout: float = 1.0, seed: int = 0, problems: int = 10
) -> dict[str, Any]:
    """The cost of far obstacles, like for like: ``what`` = ``suites`` (``plan()`` with RRTConnect on every
    feasible stored-suite problem) or ``grasp`` (``plan_grasp`` on ``problems`` random table_pick problems), with
    :data:`FAR_COUNTS` boxes out of reach added.

    Each count runs in a fresh interpreter of its own, which makes the same calls in the same order (the far
    boxes change no verdict, so both draw the same random numbers and search alike: ``far_same_paths`` says
    whether every path agreed to 1e-12 rad). ``rounds`` pairs of children, in alternating order (10 then 1,000,
    then 1,000 then 10); per problem the median over the rounds, then the median over the problems;
    ``far_1000_over_far_10`` is the ratio of those medians, ``far_median_of_ratios`` the median of the
    per-problem ratios."""
    import json
    import subprocess
    import sys

    rounds = max(1, int(rounds))
    lo, hi = FAR_COUNTS
    runs: dict[int, list[list[Any]]] = {lo: [], hi: []}
    code = "import sys; from kejia_arm.bench.collision_kernel import _far_child; _far_child(sys.argv[1:])"
    for r in range(rounds):
        for k in ((lo, hi) if r % 2 == 0 else (hi, lo)):
            proc = subprocess.run(
                [sys.executable, "-c", code, what, str(k), repr(float(timeout)), str(int(seed)), str(int(problems))],
                capture_output=True, text=True, check=False,
            )
            if proc.returncode != 0:
                tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
                raise RuntimeError(f"far-obstacle child ({what}, {k} boxes) failed: {tail}")
            runs[k].append(json.loads(proc.stdout.strip().splitlines()[-1]))
    wall = {k: np.median(np.array([[row[0] for row in run] for run in v]), axis=0) for k, v in runs.items()}
    cpu = {k: np.median(np.array([[row[1] for row in run] for run in v]), axis=0) for k, v in runs.items()}
    digests = {tuple(row[3] for row in run) for v in runs.values() for run in v}
    lab = {lo: f"far_{lo}", hi: f"far_{hi}"}
    return {
        "far_plan_call_ms_median": {lab[k]: float(np.median(v)) for k, v in wall.items()},
        "far_cpu_ms_median": {lab[k]: float(np.median(v)) for k, v in cpu.items()},
        "far_1000_over_far_10": float(np.median(wall[hi]) / np.median(wall[lo])),
        "far_1000_over_far_10_cpu": float(np.median(cpu[hi]) / np.median(cpu[lo])),
        "far_median_of_ratios": float(np.median(wall[hi] / wall[lo])),
        "far_same_paths": len(digests) == 1,
        "far_success": {lab[k]: int(sum(row[2] for row in v[0])) for k, v in runs.items()},
        "far_problems": int(len(wall[lo])),
        "far_runs": rounds,
    }


#: Iteration budgets of :func:`budget_sweep` (the seeded planner's PLANNER_ITERATIONS revisited).
BUDGETS = (250, 500, 1000, 2000, 4000)


def budget_sweep(*, problems: int = 20, timeout: float = 10.0, seed: int = 0) -> dict[str, Any]:
    """The seeded planner's iteration budget: RRTConnect on every feasible problem of the stored suites at each
    of :data:`BUDGETS` (solved, median plan() time, the iterations the searches used); and the iterations the
    seeded ``plan_grasp`` of ``problems`` random problems of each built-in scene used at the default budget.
    ``timeout`` is only the safety net (reported if it fired). Each plan re-seeds OMPL for itself
    (``ompl_planner.plan_seed``), so every budget searches each problem from the same start: a budget that binds
    shows as unsolved problems."""
    from kejia_arm.bench.benchmark_suites import SUITES, load_suite
    from kejia_arm.bench.planning import random_problems
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.grasping.grasp_planning import plan_grasp
    from kejia_arm.planning.motion.ompl_planner import PLANNER_ITERATIONS, JointSpacePlanner
    from kejia_arm.planning.world.scene import BUILTIN_SCENES

    probs = [p for name in SUITES for p in load_suite(name).problems if len(p.goals)]
    out: dict[str, Any] = {"default": PLANNER_ITERATIONS, "suite_problems": len(probs), "budgets": {}}
    for budget in BUDGETS:
        ms, used, solved, fired = [], [], 0, 0
        for p in probs:
            jp = JointSpacePlanner(CollisionModel(p.build_scene(), finger_position=p.finger_open), seed=seed,
                                   iterations=budget)
            t = time.perf_counter()
            r = jp.plan(p.q_start, p.goals, timeout)
            ms.append((time.perf_counter() - t) * 1e3)
            used.append(r.iterations)
            solved += r.ok
            fired += bool(r.time_limit_hit)
        out["budgets"][str(budget)] = {"solved": solved, "plan_ms_median": float(np.median(ms)),
                                       "iterations_max": int(max(used)), "time_limit_hit": fired}
    grasp_used, planned, tried = [], 0, 0
    for name in BUILTIN_SCENES:
        for gp in random_problems(name, problems, seed=seed + 1):
            gr = plan_grasp(gp.scene, gp.object_name, gp.q_start, timeout=timeout, seed=gp.seed)
            tried += 1
            planned += gr.ok
            grasp_used.append(int(gr.stats.get("planner_iterations", 0)))
    u = np.array(grasp_used)
    out["grasp"] = {"problems": tried, "planned": planned, "iterations_median": float(np.median(u)),
                    "iterations_p99": float(np.percentile(u, 99)), "iterations_max": int(u.max()),
                    "searched": int((u > 0).sum())}
    return out


def sphere_fits() -> list[dict[str, Any]]:
    """Per URDF collision geometry: its shape, outer and inner sphere counts, the excess volume of the outer
    union (m^3, and over the shape's volume)."""
    from kejia_arm.planning.collision.arm_geometry import load_arm_geometry
    from kejia_arm.planning.collision.sphere_fit import fit_spheres

    out = []
    for g in load_arm_geometry().geometries:
        f = fit_spheres(g.shape)
        out.append({"link": g.link, "shape": g.shape.kind, "outer": len(f.radii), "inner": len(f.inner_radii),
                    "excess_volume": f.excess_volume, "excess_ratio": f.excess_ratio})
    return out


def kernel_report(
    scene_name: str, *, n: int, repeats: int, problems: int, timeout: float
) -> tuple[dict[str, Any], list[str]]:
    """The three parts above, and their lines of text."""
    c = check_costs(scene_name, n=n, repeats=repeats)
    s = suite_planning(timeout=timeout, rounds=repeats)
    g = grasp_planning(problems=problems, timeout=timeout, repeats=repeats)
    b = budget_sweep(problems=problems)
    fits = sphere_fits()
    lines = [
        f"collision kernel on {scene_name} ({c['configs']} configurations, {c['edges']} free edges of "
        f"{c['states_per_edge']:.1f} states; AVX2 {'on' if c['avx2'] else 'off'}; medians of {repeats} runs; "
        f"spheres leave {c['fcl_asked_share'] * 100:.1f} % of configurations to FCL)",
        f"{'us':<28} {'kernel':>8} {'scalar':>8} {'numpy':>8} {'FCL':>8} {'Drake':>8}  numpy/kernel  Drake/kernel",
    ]
    for what, key in (("one configuration", "config"), ("a state along an edge", "state")):
        for clock, sfx in (("wall", ""), ("CPU", "_cpu")):
            k = c[f"{key}_kernel{sfx}"]
            lines.append(
                f"{what + ', ' + clock:<28} {k:>8.2f} {c[f'{key}_kernel_scalar{sfx}']:>8.2f} "
                f"{c[f'{key}_numpy{sfx}']:>8.2f} {c[f'{key}_fcl{sfx}']:>8.2f} {c[f'{key}_drake{sfx}']:>8.2f}  "
                f"{c[f'{key}_numpy{sfx}'] / k:>11.1f}x {c[f'{key}_drake{sfx}'] / k:>12.1f}x"
            )
    lines.append(
        "sphere fit, outer spheres / inner / excess volume over the shape's: "
        + ", ".join(f"{f['link']} {f['shape']} {f['outer']}/{f['inner']}/{f['excess_ratio']:.2f}" for f in fits)
    )
    lines.append("RRTConnect on the stored suites (seeded): median OMPL planning time / median plan() call, ms")
    for name, v in s.items():
        if isinstance(v, dict) and "solved" in v:
            pm = "-" if v["planning_ms_median"] is None else f"{v['planning_ms_median']:.2f}"
            cm = "-" if v["plan_call_ms_median"] is None else f"{v['plan_call_ms_median']:.2f}"
            lines.append(f"  {name:<18} {pm:>7} / {cm:>7}   solved {v['solved']}/{v['problems']}")
    fm = s["far_plan_call_ms_median"]
    lines.append(
        f"  plan() with far boxes added, all suites: median {fm['far_10']:.2f} ms with 10, {fm['far_1000']:.2f} ms "
        f"with 1,000 (ratio {s['far_1000_over_far_10']:.2f}, median of the per-problem ratios "
        f"{s['far_median_of_ratios']:.2f}; each count in fresh processes, {s['far_runs']} rounds, same paths: "
        f"{'yes' if s['far_same_paths'] else 'NO'})"
    )
    lines.append(
        f"plan_grasp on table_pick: median {g['table_pick']['total_ms_median']:.2f} ms (CPU "
        f"{g['table_pick']['cpu_ms_median']:.2f}; {g['table_pick']['success']}/{g['table_pick']['problems']} planned, "
        f"{g['table_pick']['runs']} runs); with 10 far boxes {g['far_10']['total_ms_median']:.2f} ms, with 1,000 "
        f"{g['far_1000']['total_ms_median']:.2f} ms (ratio {g['far_1000_over_far_10']:.2f}, CPU "
        f"{g['far_1000_over_far_10_cpu']:.2f}; same paths: {'yes' if g['far_same_paths'] else 'NO'})"
    )
    lines.append(
        f"iteration budget of a seeded plan (default {b['default']}), RRTConnect on the {b['suite_problems']} feasible "
        "suite problems: " + "; ".join(
            f"{k}: {v['solved']} solved, median {v['plan_ms_median']:.2f} ms, most used {v['iterations_max']}"
            for k, v in b["budgets"].items()
        )
    )
    bg = b["grasp"]
    lines.append(
        f"  seeded plan_grasp, {bg['problems']} random problems of the built-in scenes ({bg['planned']} planned, "
        f"{bg['searched']} needed OMPL): iterations used median {bg['iterations_median']:g}, p99 "
        f"{bg['iterations_p99']:.0f}, most {bg['iterations_max']}"
    )
    lines.append(
        "targets (issue 23): <= 0.6 us a state along an edge, <= 3 us one configuration, RRTConnect median "
        "<= 1 ms per suite, plan_grasp on table_pick <= 5 ms median, 1,000 far obstacles within 1.2x of 10"
    )
    return {"checks": c, "suites": s, "grasp": g, "budgets": b, "sphere_fits": fits}, lines

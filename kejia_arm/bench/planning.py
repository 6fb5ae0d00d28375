"""``kejia-arm bench planning``: state-validity checks per second and grasp-planning times per scene.

Figures (each the median of ``--repeats`` runs unless stated):

* ``checks_per_s``: configurations judged by :class:`CollisionModel` per second,
  - ``batch64``: random in-limit configurations in batches of 64 (``in_collision_batch``);
  - ``motion``: the planner's motion validator on straight segments between random valid
    configurations, sampled at 1 deg (batches of a whole segment, stopping at a collision);
  - ``single``: one configuration per call (``CollisionModel.in_collision``, what OMPL's state
    validity checker calls);
  - ``single_ompl``: one OMPL state per call through OMPL itself (``SpaceInformation.isValid`` ->
    the planner's validity checker: state conversion, bounds, ``in_collision``);
* per scene: ``plan_grasp`` on seeded random feasible placements of the scene's objects from
  its start pose: success rate, total time median / p95 (everything: candidates, IK, checks,
  OMPL, simplification, dense re-check; no trajectory timing) and the OMPL part alone;
* the collision kernel (``--kernel on``, the default, or ``only``;
  :mod:`kejia_arm.bench.collision_kernel`): per configuration and per edge state, the compiled
  filter against the numpy path, FCL alone and Drake's ``SceneGraphCollisionChecker``; RRTConnect
  on the stored suites; ``plan_grasp`` on table_pick, and with 10 and 1,000 far obstacles.

:func:`random_problems` and :func:`run_problem` are the reusable pieces (one problem in, one
result record out) for the full benchmark suite.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from kejia_arm.bench import perceived_world
from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import Progress
from kejia_arm.errors import InputError


@dataclass
class PlanningProblem:
    """One grasp-planning problem: a scene (with the object placed), an object, a start, a planner."""

    scene: Any
    object_name: str
    q_start: Any = None
    planner: str = "RRTConnect"
    timeout: float = 1.0
    seed: int | None = None
    label: str = ""


def random_problems(scene_name: str, n: int, seed: int = 0, *, planner: str = "RRTConnect", timeout: float = 1.0,
                    max_draws: int | None = None) -> Iterator[PlanningProblem]:
    """``n`` feasible problems on a scene: its objects in turn, placed at random in its placement regions
    (feasible = some grasp has a collision-free grasp, pre-grasp, approach and lift)."""
    from kejia_arm.planning.grasping.grasp_planning import feasible_grasps
    from kejia_arm.planning.world.scene import load_scene, sample_placement

    scene = load_scene(scene_name)
    rng = np.random.default_rng(seed)
    made = draws = 0
    limit = max_draws or 30 * n
    while made < n and draws < limit:
        draws += 1
        obj = scene.objects[draws % len(scene.objects)].name
        s = scene.with_object_pose(obj, sample_placement(scene, obj, rng)) if scene.regions else scene
        if not feasible_grasps(s, obj, limit=1)[0]:
            continue
        made += 1
        yield PlanningProblem(s, obj, None, planner, timeout, seed * 100_000 + made, f"{scene_name}#{made}")


def run_problem(p: PlanningProblem) -> dict[str, Any]:
    """Plan one problem; a flat JSON-able record (status, times in s, checks, path length)."""
    from kejia_arm.planning.grasping.grasp_planning import plan_grasp

    t0, c0 = time.perf_counter(), time.process_time()
    res = plan_grasp(p.scene, p.object_name, p.q_start, planner=p.planner, timeout=p.timeout, seed=p.seed)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    st = res.stats
    return {
        "label": p.label,
        "scene": p.scene.name,
        "object": p.object_name,
        "planner": p.planner,
        "status": res.status.value,
        "wall_time": wall,
        "cpu_time": cpu,
        "total_time": st.get("total_time", wall),
        "planning_time": st.get("planning_time"),
        "dense_check_time": st.get("dense_check_time"),
        "collision_checks": st.get("collision_checks"),
        "path_length": st.get("path_length"),
        "grasp": res.grasp.kind if res.grasp else None,
    }


def _checks_per_s(scene_name: str, repeats: int, n: int) -> dict[str, float]:
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.motion.ompl_planner import MOTION_RESOLUTION
    from kejia_arm.planning.world.scene import load_scene

    model = CollisionModel(load_scene(scene_name))
    lim = model.params.limits
    rng = np.random.default_rng(1)
    Q = lim.lower + (lim.upper - lim.lower) * rng.random((n, 6))
    V = Q[~model.in_collision_batch(Q)]
    segs = []
    for k in range(0, len(V) - 1, 2):
        a, b = V[k], V[k + 1]
        m = max(1, int(np.ceil(np.abs(b - a).max() / MOTION_RESOLUTION)))
        segs.append(a + (b - a) * (np.arange(1, m + 1)[:, None] / m))
    keys = ("batch64", "motion", "single", "single_ompl")
    out: dict[str, list[float]] = {k: [] for k in keys + tuple(k + "_cpu" for k in keys)}

    def timed(key: str, count: int, fn: Any) -> None:
        t, c = time.perf_counter(), time.process_time()
        fn()
        out[key].append(count / (time.perf_counter() - t))
        out[key + "_cpu"].append(count / max(time.process_time() - c, 1e-9))

    m = min(n, 2000)  # one at a time: 2,000 per run (short runs suffer most from the other jobs)
    from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner

    _ss, space, si, _mv = JointSpacePlanner(model).setup()
    states = []
    for q in Q[:m]:
        s = space.allocState()
        for j in range(6):
            s[j] = float(q[j])
        states.append(s)
    for _ in range(repeats):
        timed("batch64", n, lambda: [model.in_collision_batch(Q[k : k + 64]) for k in range(0, n, 64)])
        c0 = model.checks
        t, c = time.perf_counter(), time.process_time()
        for S in segs:
            model.in_collision_batch(S, stop_at_first=True)
        out["motion"].append((model.checks - c0) / (time.perf_counter() - t))
        out["motion_cpu"].append((model.checks - c0) / max(time.process_time() - c, 1e-9))
        timed("single", m, lambda: [model.in_collision(q) for q in Q[:m]])
        timed("single_ompl", m, lambda: [si.isValid(s) for s in states])
    return {k: float(np.median(v)) for k, v in out.items()}


#: plausible range of each number option (dest -> lowest, highest, unit), held by kejia_arm.cli
RANGES: dict[str, tuple[float, float, str]] = {
    'problems': (1, 100000, 'problems'),
    'timeout': (0.001, 600, 's'),
    'repeats': (1, 1000, 'runs'),
    'configs': (1, 10000000, 'configurations'),
    **perceived_world.RANGES,
}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenes", nargs="+", default=None, help="scenes (default: the built-in ones)")
    p.add_argument("--problems", type=int, default=20, help="random feasible problems per scene (default 20)")
    p.add_argument("--planner", default="RRTConnect")
    p.add_argument("--timeout", type=float, default=1.0)
    p.add_argument("--repeats", type=int, default=3, help="runs of the validity-check timing (median)")
    p.add_argument("--configs", type=int, default=4096, help="configurations per validity-check timing run")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--kernel", choices=("on", "off", "only"), default="on",
                   help="the collision kernel's figures: with the rest (on), not (off), alone (only)")
    p.add_argument("--kernel-scene", default="cluttered_table", help="scene of the kernel's check costs")
    perceived_world.configure(p)


def run(args: argparse.Namespace) -> CommandOutput:
    from kejia_arm.planning.motion.ompl_planner import planner_name
    from kejia_arm.planning.world.scene import BUILTIN_SCENES

    if args.problems < 1 or args.repeats < 1 or args.configs < 64:
        raise InputError("--problems and --repeats must be >= 1, --configs >= 64")
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        raise InputError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    planner = planner_name(args.planner)
    perceived_world.check_options(args)
    only_perceived = args.perceived == "only"
    scenes = [] if args.kernel == "only" or only_perceived else (args.scenes or list(BUILTIN_SCENES))
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    data: dict[str, Any] = {"planner": planner, "timeout": args.timeout, "problems_per_scene": args.problems,
                            "load_average_1min": load, "cpus": os.cpu_count(), "scenes": {}}
    lines = [
        f"planning benchmark: {planner}, timeout {args.timeout} s, {args.problems} random feasible problems per scene "
        f"(load average {load:.1f} on {os.cpu_count()} CPUs; '_cpu' figures use process CPU time)"
    ]
    lines.append(
        f"{'scene':<16} {'checks/s batch64':>16} {'(cpu)':>7} {'motion':>7} {'(cpu)':>7} {'single':>7} {'(cpu)':>6} "
        f"{'via OMPL':>8} {'(cpu)':>6}  {'success':>7} {'total med':>9} {'p95':>7} {'cpu med':>7} {'p95':>6} "
        f"{'OMPL med':>8} {'p95':>6}  (ms)"
    )
    for name in scenes:
        cps = _checks_per_s(name, args.repeats, args.configs)
        bar = Progress(args.problems, f"bench planning {name}", quiet=args.quiet)
        recs = []
        for prob in random_problems(name, args.problems, planner=planner, timeout=args.timeout):
            recs.append(run_problem(prob))
            bar.update()
        bar.close()
        ok = [r for r in recs if r["status"] == "success"]
        tot = np.array([r["total_time"] for r in recs]) * 1000
        cpu = np.array([r["cpu_time"] for r in recs]) * 1000
        omp = np.array([r["planning_time"] for r in ok if r["planning_time"] is not None]) * 1000
        row = {
            "checks_per_s": cps,
            "problems": len(recs),
            "success_rate": len(ok) / max(1, len(recs)),
            "total_ms_median": float(np.median(tot)) if tot.size else None,
            "total_ms_p95": float(np.percentile(tot, 95)) if tot.size else None,
            "ompl_ms_median": float(np.median(omp)) if omp.size else None,
            "ompl_ms_p95": float(np.percentile(omp, 95)) if omp.size else None,
            "cpu_ms_median": float(np.median(cpu)) if cpu.size else None,
            "cpu_ms_p95": float(np.percentile(cpu, 95)) if cpu.size else None,
            "records": recs,
        }
        data["scenes"][name] = row

        def f(x: float | None) -> str:
            return "-" if x is None else f"{x:.1f}"

        lines.append(
            f"{name:<16} {cps['batch64']:>16.0f} {cps['batch64_cpu']:>7.0f} {cps['motion']:>7.0f} {cps['motion_cpu']:>7.0f} "  # noqa: E501
            f"{cps['single']:>7.0f} {cps['single_cpu']:>6.0f} {cps['single_ompl']:>8.0f} {cps['single_ompl_cpu']:>6.0f}  "  # noqa: E501
            f"{row['success_rate'] * 100:>6.1f}% "
            f"{f(row['total_ms_median']):>9} {f(row['total_ms_p95']):>7} "
            f"{f(row['cpu_ms_median']):>7} {f(row['cpu_ms_p95']):>6} "
            f"{f(row['ompl_ms_median']):>8} {f(row['ompl_ms_p95']):>6}"
        )
    if scenes:
        lines.append("goals: >= 20,000 validity checks/s; median planning time <= 50 ms on table_pick")
    if args.kernel != "off" and not only_perceived:
        from kejia_arm.bench.collision_kernel import kernel_report

        kd, kl = kernel_report(args.kernel_scene, n=min(args.configs, 4096), repeats=args.repeats,
                               problems=min(args.problems, 20), timeout=args.timeout)
        data["kernel"] = kd
        lines += kl
    if args.perceived != "off":
        data["perceived"], pl = perceived_world.perceived_report(args)
        lines += pl
    return CommandOutput(data, "\n".join(lines))


__all__ = ["PlanningProblem", "random_problems", "run_problem", "asdict"]

"""``kejia-arm bench planning --perceived on|only``: the cost of the perceived world beside the modelled scene.

On the pick's own problems (the scenario's seeded placement on each scene, with ``--perceived-obstacles``
seeded unmodelled obstacles, :func:`~kejia_arm.control.pick_task.with_unmodelled`; the camera's estimate of
the object from :func:`~kejia_arm.control.perceive.look_around`), for each voxel edge of ``--perceived-voxels``:

* **a check**: the planner's scene for ``world: modelled`` (the scene file's obstacles, the target at its
  estimated pose) and for ``world: perceived`` (the boxes of the world the pick builds from all its views,
  :func:`~kejia_arm.control.world_view.perceived_plan_scene`, the support box, the objects), each a
  :class:`~kejia_arm.planning.collision.collision_model.CollisionModel` (the path the planner uses); the same
  seeded in-limit configurations checked by both, one per call (``in_collision``, what OMPL's validity checker
  calls) and in batches of 64 (``in_collision_batch``), interleaved run by run in one process (the one-at-a-time checks
  taking turns every :data:`CHECK_CHUNK` configurations); also the
  configurations free in both (a free configuration is the one a check cannot end early on). Medians of the
  runs, and the ratio perceived / modelled of the medians.
* **one view into the collision world**: the head camera's view from its first position, rendered by one
  :class:`~kejia_arm.control.camera.ViewRenderer` (its construction timed once): the render alone
  (``clean_depth``), the depth-noise model alone (``noisy_depth`` on that image), the build (support box,
  voxel grid, filters, carving, box decomposition: the pick's ``_world_of``) and the collision model made from
  the resulting scene; medians over the runs (:data:`ONE_VIEW_RUNS` per ``--repeats``, each with its own noise).

The world's size is reported with it: points kept (in the grid and in all), voxels, blocking voxels, boxes (the box
obstacles the planner is given, the support box not counted; the one view's too).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

#: plausible range of the options (dest -> lowest, highest, unit), merged into the planning bench's RANGES
RANGES: dict[str, tuple[float, float, str]] = {
    "perceived_obstacles": (0, 12, "obstacles"),
    "perceived_seed": (0, 2**31 - 1, "seed"),
}
#: configurations checked one at a time per run (and in batches of 64)
SINGLE_CONFIGS = 2000
#: the one-at-a-time checks of the two scenes take turns every this many configurations (:func:`_check_costs`)
CHECK_CHUNK = 100
#: one-view builds per ``--repeats`` (each with its own depth noise): a build takes ~50 ms, so five of them span a
#: quarter of a second, over which this machine's speed moves by a third; the median of 15 holds still
ONE_VIEW_RUNS = 3


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--perceived", choices=("on", "off", "only"), default="off",
                   help="the perceived world's check and build costs beside the modelled scene: with the rest (on), "
                   "not (off, the default), alone (only)")
    p.add_argument("--perceived-scenes", default="table_pick,cluttered_table,shelf_pick", metavar="A,B",
                   help="scenes of the perceived-world costs (default table_pick,cluttered_table,shelf_pick)")
    p.add_argument("--perceived-voxels", default="0.02,0.01", metavar="M,M",
                   help="voxel edges (m) of the perceived worlds (default 0.02 (the pick's),0.01)")
    p.add_argument("--perceived-obstacles", type=int, default=5, help="unmodelled obstacles per problem (default 5)")
    p.add_argument("--perceived-seed", type=int, default=2, help="the placement's seed (default 2)")


def _voxels(text: str) -> list[float]:
    from kejia_arm.errors import InputError

    try:
        out = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InputError(f"--perceived-voxels: expected voxel edges in m such as 0.02,0.01, got {text!r}") from None
    if not out or not all(math.isfinite(v) and 0.005 <= v <= 0.1 for v in out):
        raise InputError(f"--perceived-voxels: each voxel edge must lie in [0.005, 0.1] m, got {text!r}")
    return out


def _scenes(text: str) -> list[str]:
    from kejia_arm.errors import InputError
    from kejia_arm.planning.world.scene import BUILTIN_SCENES

    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if n not in BUILTIN_SCENES]
    if not names or bad:
        raise InputError(
            f"--perceived-scenes: unknown scene(s) {bad or text!r} (built in: {', '.join(BUILTIN_SCENES)})"
        )
    return names


def check_options(args: argparse.Namespace) -> None:
    """Refuse bad ``--perceived-*`` values before any work."""
    _voxels(args.perceived_voxels)
    _scenes(args.perceived_scenes)


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _check_costs(modelled: Any, perceived: Any, repeats: int, n: int, seed: int) -> dict[str, Any]:
    """Seconds per configuration (median of ``repeats`` interleaved runs) of both scenes' collision models on
    the same seeded in-limit configurations: one per call (the two models taking turns every :data:`CHECK_CHUNK`
    configurations), batches of 64, and one per call on those free in both."""
    from kejia_arm.planning.collision.collision_model import CollisionModel

    models = {"modelled": CollisionModel(modelled), "perceived": CollisionModel(perceived)}
    lim = models["modelled"].params.limits
    Q = lim.lower + (lim.upper - lim.lower) * np.random.default_rng(seed).random((n, 6))
    verdict = {k: m.in_collision_batch(Q) for k, m in models.items()}
    free = Q[~verdict["modelled"] & ~verdict["perceived"]]
    runs: dict[str, dict[str, list[float]]] = {
        k: {"single": [], "batch64": [], "single_free": [], "kernel_only": [], "single_cpu": []} for k in models
    }
    clock = time.perf_counter
    chunks = [Q[i : i + CHECK_CHUNK] for i in range(0, len(Q), CHECK_CHUNK)]
    free_chunks = [free[i : i + CHECK_CHUNK] for i in range(0, len(free), CHECK_CHUNK)]
    for _ in range(repeats):
        for k, m in models.items():
            t = clock()
            m.kernel_verdicts(Q)  # the compiled kernel alone, without FCL
            runs[k]["kernel_only"].append((clock() - t) / len(Q))
            t = clock()
            for i in range(0, len(Q), 64):
                m.in_collision_batch(Q[i : i + 64])
            runs[k]["batch64"].append((clock() - t) / len(Q))
        # one at a time, the two models taking turns every CHECK_CHUNK configurations: both are timed over the same
        # stretch of the run, so a change of the machine's speed within it falls on both
        for name, parts, n, key in (("all", chunks, len(Q), "single"), ("free", free_chunks, len(free), "single_free")):
            if not n:
                continue
            wall = dict.fromkeys(models, 0.0)
            cpu = dict.fromkeys(models, 0.0)
            for part in parts:
                for k, m in models.items():
                    t, c = clock(), time.process_time()
                    for q in part:
                        m.in_collision(q)
                    wall[k] += clock() - t
                    cpu[k] += time.process_time() - c
            for k in models:
                runs[k][key].append(wall[k] / n)
                if name == "all":
                    runs[k]["single_cpu"].append(cpu[k] / n)
    med: dict[str, dict[str, float | None]] = {
        k: {f: float(np.median(v)) if v else None for f, v in r.items()} for k, r in runs.items()
    }
    ratio = {}
    for f in ("single", "single_cpu", "batch64", "single_free", "kernel_only"):
        a, b = med["modelled"][f], med["perceived"][f]
        ratio[f] = b / a if a and b else None
    left_open = {k: m.kernel_verdicts(Q) == 2 for k, m in models.items()}
    return {
        "configs": int(len(Q)),
        "free_in_both": int(len(free)),
        "colliding": {k: float(v.mean()) for k, v in verdict.items()},
        "environment_objects": {k: len(m.environment_names) for k, m in models.items()},
        # the configurations the kernel leaves to FCL (a pair its spheres and boxes could not decide)
        "left_to_fcl": {k: float(v.mean()) for k, v in left_open.items()},
        "left_to_fcl_free": {k: float(v[~verdict["modelled"] & ~verdict["perceived"]].mean()) if len(free) else None
                             for k, v in left_open.items()},
        "s_per_config": med,
        "ratio_perceived_over_modelled": ratio,
    }


def _one_view(sc: Any, truth: Any, plan_scene: Any, name: str, sight: Any, q0: Any, repeats: int) -> dict[str, Any]:
    """Render, noise and build of one head-camera view into the collision world (medians, s)."""
    from kejia_arm.control.camera import intrinsics, noisy_depth
    from kejia_arm.control.world_view import _world_of, camera_poses, shapes_at, view_renderer
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.world.perceived import DepthView

    cam = sc.camera
    K = intrinsics(cam)
    t_make, renderer = _timed(lambda: view_renderer(sc, truth))
    finger = sc.gripper.open_width
    renderer.set_arm(q0, finger)
    cm0 = CollisionModel(dataclasses.replace(plan_scene, obstacles=(), objects=()))
    cm0.set_finger_position(finger)
    robot = tuple(shapes_at(cm0, q0))
    X = camera_poses(sc, plan_scene)[0]
    parts: dict[str, list[float]] = {
        "render": [], "noise": [], "build": [], "collision_model": [], "build_cpu": [], "collision_model_cpu": []
    }
    world = None
    clock = time.perf_counter
    for k in range(repeats):
        t = clock()
        clean = renderer.clean_depth(X)
        parts["render"].append(clock() - t)
        rng = np.random.default_rng([sc.seed & 0xFFFFFFFF, k])
        t = clock()
        depth = noisy_depth(
            clean, K, rng, scale=cam.noise_scale if cam.depth_noise else 0.0,
            dropout_angle=math.radians(cam.dropout_angle_deg), depth_range=(cam.depth_min, cam.depth_max),
        )
        parts["noise"].append(clock() - t)
        view = DepthView(np.asarray(depth, dtype=float), K, X, robot)
        t, c = clock(), time.process_time()
        world, seen, has_support = _world_of(sc, plan_scene, name, sight.estimate, [view])
        parts["build"].append(clock() - t)
        parts["build_cpu"].append(time.process_time() - c)
        scene = dataclasses.replace(plan_scene, obstacles=seen)
        t, c = clock(), time.process_time()
        CollisionModel(scene)
        parts["collision_model"].append(clock() - t)
        parts["collision_model_cpu"].append(time.process_time() - c)
    med = {f"{k}_s": float(np.median(v)) for k, v in parts.items()}
    assert world is not None
    return {
        **med,
        "view_to_world_s": med["build_s"] + med["collision_model_s"],
        "view_to_world_cpu_s": med["build_cpu_s"] + med["collision_model_cpu_s"],
        "renderer_construction_s": t_make,
        "points_kept": int(world.points.shape[0]),
        # the box obstacles the pick would plan against from this view (the coarse and the finer grids', cut to
        # their points), the support box not counted: as the world's "boxes"
        "boxes": len(seen) - int(has_support),
        "pixels": int(K.width * K.height),
    }


def _problem(scene_name: str, voxel: float, args: argparse.Namespace) -> dict[str, Any]:
    from kejia_arm.control.perceive import look_around
    from kejia_arm.control.pick_task import pick_scene, with_unmodelled
    from kejia_arm.control.scenario import apply_overrides, load_scenario
    from kejia_arm.control.world_view import perceived_plan_scene

    sc = apply_overrides(load_scenario(), [
        f"scene={scene_name}", "world=perceived", f"unmodelled_obstacles={args.perceived_obstacles}",
        f"seed={args.perceived_seed}", "task.placement.randomize=true", f"perceived.voxel={voxel}",
    ])
    modelled, name = pick_scene(sc)
    truth, extra = with_unmodelled(sc, modelled, name)
    q0 = np.asarray(truth.q_start if truth.q_start is not None else modelled.q_start, dtype=float)
    sight = look_around(sc, truth, name, q0)
    if sight.estimate.X_WO is None:
        return {"scene": scene_name, "voxel": voxel, "status": "not_seen", "message": sight.estimate.message}
    plan_scene = modelled.with_object_pose(name, sight.estimate.X_WO)
    t_world, seen = _timed(lambda: perceived_plan_scene(sc, plan_scene, name, sight, q0, sc.gripper.open_width, truth))
    w = seen.world
    size = {
        "points_kept": int(w.points.shape[0]),
        "points_in_grid": int(w.grid.index(w.points)[1].sum()),
        "voxels": int(np.prod(w.grid.shape)),
        "blocking_voxels": int(w.blocked.sum()),
        "boxes": int(seen.summary["boxes"]),
        "views": int(seen.summary["views"]),
        "build_s_all_views": float(seen.summary["build_time"]),
        "render_s_all_views": float(seen.summary["render_time"]),
        "world_s": t_world,
    }
    return {
        "scene": scene_name, "voxel": voxel, "status": "ok", "object": name, "seed": args.perceived_seed,
        "unmodelled_obstacles": len(extra), "world": size,
        "check": _check_costs(plan_scene, seen.scene, args.repeats, SINGLE_CONFIGS, 1),
        "one_view": _one_view(sc, truth, plan_scene, name, sight, q0, ONE_VIEW_RUNS * max(1, args.repeats)),
    }


def perceived_report(args: argparse.Namespace) -> tuple[dict[str, Any], list[str]]:
    """The figures (JSON-able) and the text lines of the perceived world's costs (see the module docstring)."""
    import os

    from kejia_arm.cli_util import Progress

    scenes, voxels = _scenes(args.perceived_scenes), _voxels(args.perceived_voxels)
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    bar = Progress(len(scenes) * len(voxels), "bench planning --perceived", quiet=args.quiet)
    rows = []
    for s in scenes:
        for v in voxels:
            rows.append(_problem(s, v, args))
            bar.update()
    bar.close()
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    data = {"problems": rows, "load_average_1min": [load0, load1], "configs": SINGLE_CONFIGS,
            "one_view_runs": ONE_VIEW_RUNS * max(1, args.repeats),
            "goals": {"check_ratio": 2.0, "view_to_world_s": 0.05}}
    lines = [
        f"perceived world beside the modelled scene ({args.perceived_obstacles} unmodelled obstacles, seed "
        f"{args.perceived_seed}; medians of {args.repeats} runs, of {ONE_VIEW_RUNS * max(1, args.repeats)} for one "
        f"view; load average {load0:.1f} -> {load1:.1f})",
        f"{'scene':<16} {'voxel':>5} {'points':>8} {'in grid':>7} {'boxes':>5}  {'check us: modelled':>18} "
        f"{'perceived':>9} {'ratio':>5} {'free ratio':>10}  {'one view ms: render':>19} {'noise':>6} {'build':>6} "
        f"{'model':>6} {'(cpu)':>6}",
    ]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['scene']:<16} {r['voxel']:>5g} {r['status']}: {r['message']}")
            continue
        c, w, o = r["check"], r["world"], r["one_view"]
        s, q = c["s_per_config"], c["ratio_perceived_over_modelled"]
        lines.append(
            f"{r['scene']:<16} {r['voxel']:>5g} {w['points_kept']:>8} {w['points_in_grid']:>7} {w['boxes']:>5}  "
            f"{s['modelled']['single'] * 1e6:>18.1f} {s['perceived']['single'] * 1e6:>9.1f} {q['single']:>5.2f} "
            f"{q['single_free'] if q['single_free'] is not None else math.nan:>10.2f}  "
            f"{o['render_s'] * 1e3:>19.1f} {o['noise_s'] * 1e3:>6.1f} {o['build_s'] * 1e3:>6.1f} "
            f"{o['collision_model_s'] * 1e3:>6.1f} {o['view_to_world_cpu_s'] * 1e3:>6.1f}"
        )
    lines.append("goals: a check within 2x of the modelled scene's; one view into the collision world <= 50 ms "
                 "(build + collision model; render and noise are the simulated camera's)")
    return data, lines


def render_table(rec: dict[str, Any] | None) -> str:
    """The generated table of docs/planning.md (region ``planning_perceived``) from the saved planning results."""
    command = "kejia-arm bench planning --perceived on --save"
    data = None if rec is None else rec.get("data", {}).get("perceived")
    if data is None:
        return f"(not in the saved planning results yet: `{command}` measures it)"

    def fig(v: float) -> str:
        return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"

    def us(x: float | None) -> str:
        return "–" if x is None else fig(x * 1e6)

    def ms(x: float | None) -> str:
        return "–" if x is None else fig(x * 1e3)

    def times(x: float | None) -> str:
        return "–" if x is None else f"{x:.2f}×"

    lines = [
        "| scene | voxel | points kept (in the grid) | boxes | one check, µs wall: modelled / perceived (ratio; CPU) "
        "| free in both: ratio | kernel alone: ratio | one view, ms: render / noise / build / collision model "
        "| view → world: wall (CPU) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in data["problems"]:
        if r["status"] != "ok":
            lines.append(f"| {r['scene']} | {r['voxel'] * 100:g} cm | {r['status']} | | | | | | |")
            continue
        w, c, v = r["world"], r["check"], r["one_view"]
        s, q = c["s_per_config"], c["ratio_perceived_over_modelled"]
        lines.append(
            f"| {r['scene']} | {r['voxel'] * 100:g} cm | {w['points_kept']:,} ({w['points_in_grid']:,}) | {w['boxes']} "
            f"| {us(s['modelled']['single'])} / {us(s['perceived']['single'])} ({times(q['single'])}; "
            f"{times(q.get('single_cpu'))}) "
            f"| {times(q.get('single_free'))} | {times(q.get('kernel_only'))} "
            f"| {ms(v['render_s'])} / {ms(v['noise_s'])} / {ms(v['build_s'])} / {ms(v['collision_model_s'])} "
            f"| {ms(v['view_to_world_s'])} ({ms(v.get('view_to_world_cpu_s'))}) ms |"
        )
    load = data.get("load_average_1min", [None, None])
    lines.append(
        f"\n`{rec['command'] if rec else command}` ({rec['date'][:10] if rec else ''}; 1-min load average "
        f"{load[0]:.1f} → {load[1]:.1f} during this part; {data['configs']} configurations per run"
        + (f"; one view: medians of {data['one_view_runs']} builds)" if "one_view_runs" in data else ")")
    )
    return "\n".join(lines)

"""``kejia-arm bench task``: the clear-the-table task over seeded scenes of 3-6 objects, judged on the simulated
objects (in the bin, or within 1 cm of the target; none left off the supports unless the task reported it)."""

from __future__ import annotations

import argparse
import statistics
import sys
from typing import Any

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import Progress
from kejia_arm.errors import InputError

#: plausible range of each number option (dest -> lowest, highest, unit), held by kejia_arm.cli
RANGES: dict[str, tuple[float, float, str]] = {"n": (1, 10000, "scenes"), "jobs": (1, 64, "processes")}
#: the scenes benchmarked by default
SCENES = ("cluttered_table", "table_bin")
#: objects per scene (3 + seed mod 4) and the most each scene holds with its targets (see docs/task.md)
MAX_OBJECTS = {"cluttered_table": 3}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=int, default=3, help="seeded scenes per scene name (seeds 1..N; default 3)")
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (default urdf/scenario_default.yaml)")
    p.add_argument(
        "--scene",
        action="append",
        default=[],
        metavar="NAME",
        help=f"scene (repeatable; default {' and '.join(SCENES)})",
    )
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a scenario field")
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="scenes run at once, each in its own process (default 1; the real-time factors then share the CPUs)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def objects_for(scene: str, seed: int) -> int:
    """Objects of the scene of ``seed``: 3 + seed mod 4, at most what the scene holds (:data:`MAX_OBJECTS`)."""
    return min(3 + seed % 4, MAX_OBJECTS.get(scene, 6))


def _scenario(args: argparse.Namespace, scene: str, seed: int) -> Any:
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario

    sc = load_scenario(args.scenario) if args.scenario else default_scenario()
    sc = apply_overrides(sc, [*args.set, f"scene={scene}"])
    sc.seed = seed
    sc.task.clear.objects = objects_for(scene, seed)
    return sc


def _one(job: tuple[argparse.Namespace, str, int]) -> dict[str, Any]:
    """One seeded scene's task: its result as a dict, or ``{"not_generated": ...}`` where its objects did not fit."""
    from kejia_arm.control.clear_table import run_task, task_scene

    args, s, seed = job
    sc = _scenario(args, s, seed)
    try:
        scene = task_scene(sc)
    except InputError as e:  # the seed's objects did not fit: said, not counted as objects
        return {"not_generated": {"seed": seed, "objects": sc.task.clear.objects, "error": str(e)}}
    return run_task(sc, scene=scene).as_dict()


def _runs(args: argparse.Namespace, s: str) -> list[dict[str, Any]]:
    """The results of seeds 1..n of scene ``s``, in seed order (``--jobs`` processes at once)."""
    bar = Progress(args.n, f"bench task ({s})", quiet=args.quiet)
    jobs = [(args, s, seed) for seed in range(1, args.n + 1)]

    def info(r: dict[str, Any]) -> str:
        return "not generated" if "not_generated" in r else f"{r['placed']}/{r['total']} placed"

    out: list[dict[str, Any]] = []
    if args.jobs <= 1:
        for j in jobs:
            out.append(_one(j))
            bar.update(info=info(out[-1]))
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # fresh interpreters (spawn), not forks of this one: it may hold Drake's state
        with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            for r in pool.map(_one, jobs):
                out.append(r)
                bar.update(info=info(r))
    bar.close()
    return out


def run(args: argparse.Namespace) -> CommandOutput:
    if args.n < 1:
        raise InputError(f"--n must be >= 1, got {args.n}")
    scenes = args.scene or list(SCENES)
    for s in scenes:
        _scenario(args, s, 1)  # a bad --set, --scenario or --scene fails here, before any run
    data: dict[str, Any] = {"n": args.n, "jobs": args.jobs, "by_scene": {}}
    lines: list[str] = []
    all_objects = all_placed = 0
    for s in scenes:
        results = _runs(args, s)
        not_generated = [r["not_generated"] for r in results if "not_generated" in r]
        runs = [r for r in results if "not_generated" not in r]
        objs = [o for r in runs for o in r["objects"]]
        n_obj = len(objs)
        placed = sum(o["status"] == "placed" for o in objs)
        all_objects += n_obj
        all_placed += placed
        rtf = [r["sim_time"] / r["wall_time"] for r in runs if r["wall_time"] > 0]
        sim_rtf = [r["sim_time"] / r["times"]["simulation"] for r in runs if r["times"].get("simulation")]
        errs = [o["placement_error"] for o in objs if o["status"] == "placed" and o["placement_error"] is not None]
        rd = {
            "scene": s,
            "scenes": len(runs),
            "not_generated": not_generated,
            "objects": n_obj,
            "placed": placed,
            "placed_rate": placed / n_obj if n_obj else None,
            "skipped": sum(o["status"] == "skipped" for o in objs),
            "failed": sum(o["status"] == "failed" for o in objs),
            "left_off": sum(len(r["left_off"]) for r in runs),
            "unreported": sum(len(r["unreported"]) for r in runs),
            "faults": [r["fault"] for r in runs if r["fault"]],
            "real_time_factor_median": statistics.median(rtf) if rtf else None,
            "simulation_real_time_factor_median": statistics.median(sim_rtf) if sim_rtf else None,
            "placement_error_median": statistics.median(errs) if errs else None,
            "placement_error_max": max(errs) if errs else None,
            "not_placed": [
                {"seed": r["seed"], "object": o["name"], "status": o["status"], "reason": o["reason"]}
                for r in runs
                for o in r["objects"]
                if o["status"] != "placed"
            ],
            "runs": runs,
        }
        data["by_scene"][s] = rd
        lines.append(
            f"{s} (seeds 1..{args.n}, {len(runs)} scenes): {placed}/{n_obj} objects placed "
            f"({100 * placed / max(n_obj, 1):.0f} %), "
            f"{rd['skipped']} skipped, {rd['failed']} failed; off the supports {rd['left_off']} "
            f"(unreported {rd['unreported']})"
        )
        if rtf:
            lines.append(
                f"  real-time factor (median): {rd['real_time_factor_median']:.2f} end to end"
                + (f", {rd['simulation_real_time_factor_median']:.2f} simulation alone" if sim_rtf else "")
            )
        if errs:
            lines.append(
                f"  placement error of the placed (from the planned target): median "
                f"{1000 * rd['placement_error_median']:.1f} mm, max {1000 * rd['placement_error_max']:.1f} mm"
            )
        for g in not_generated:
            lines.append(f"  seed {g['seed']}: no scene of {g['objects']} objects: {g['error']}")
        for f in rd["not_placed"]:
            lines.append(f"  seed {f['seed']} {f['object']}: {f['status']}: {f['reason']}")
    data["objects"], data["placed"] = all_objects, all_placed
    data["placed_rate"] = all_placed / all_objects if all_objects else None
    lines.append(f"all: {all_placed}/{all_objects} objects placed ({100 * all_placed / max(all_objects, 1):.0f} %)")
    if not args.quiet:
        print("bench task: done", file=sys.stderr)
    return CommandOutput(data, "\n".join(lines))

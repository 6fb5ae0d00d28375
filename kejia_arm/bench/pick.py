"""``kejia-arm bench pick``: real-time factor of the default pick (median of ``--runs``, the whole pick and
its simulation alone), time per subsystem, and the success rate over seeded random object placements
(``--n``)."""

from __future__ import annotations

import argparse
import statistics
import sys

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import Progress
from kejia_arm.errors import InputError

#: plausible range of each number option (dest -> lowest, highest, unit), held by kejia_arm.cli
RANGES: dict[str, tuple[float, float, str]] = {
    "runs": (0, 1000, "runs"),
    "n": (0, 100000, "placements"),
}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=5, help="runs of the default pick for the medians (default 5; 0 = none)")
    p.add_argument("--n", type=int, default=0, help="seeded random placements to run (seeds 1..N; default 0)")
    p.add_argument(
        "--seeds",
        metavar="LIST",
        default="",
        help="the random placements' seeds instead of 1..N, e.g. 1,5,20-24 (to re-run chosen placements)",
    )
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (default urdf/scenario_default.yaml)")
    p.add_argument(
        "--scene",
        action="append",
        default=[],
        metavar="NAME",
        help="scene of the random placements (repeatable: each in turn; default the scenario's)",
    )
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a scenario field")
    p.add_argument(
        "--obstacles",
        metavar="LO-HI",
        default="",
        help="per random placement, a seeded number of unmodelled obstacles in LO..HI (e.g. 3-8; default none)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> CommandOutput:
    from kejia_arm.control.pick_task import PickStatus, run_pick
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario

    args.seed_list = _seed_list(args.seeds, args.n)
    if args.seed_list:
        args.n = len(args.seed_list)
    if args.runs < 0 or args.n < 0 or (args.runs == 0 and args.n == 0):
        raise InputError("--runs and --n (or --seeds) must be >= 0, and one of them > 0")

    def scenario(scene: str | None = None):
        sc = load_scenario(args.scenario) if args.scenario else default_scenario()
        return apply_overrides(sc, [*args.set, *([f"scene={scene}"] if scene else [])])

    scenario()  # a bad --set or --scenario fails here, before any run
    args.obstacle_range = _obstacle_range(args.obstacles)

    runs = []
    data: dict[str, object] = {"runs": args.runs}
    lines: list[str] = []
    if args.runs:
        bar = Progress(args.runs, "bench pick: default", quiet=args.quiet)
        for _ in range(args.runs):
            r = run_pick(scenario())
            runs.append(r)
            bar.update(info=r.status.value)
        bar.close()
        _default_summary(runs, data, lines)
    if args.n:
        scenes = args.scene or [None]
        data["random_by_scene"] = {}
        for scene in scenes:
            rd, rl = _random_placements(args, scenario, run_pick, PickStatus, scene)
            name = scene or scenario().scene
            data["random_by_scene"][name] = rd  # type: ignore[index]
            if len(scenes) == 1:
                data["random"] = rd
            lines += rl
    if not args.quiet:
        print("bench pick: done", file=sys.stderr)
    return CommandOutput(data, "\n".join(lines))


def _spread(values: list[float]) -> dict[str, float] | None:
    """Median, min and max of ``values`` (None when empty)."""
    if not values:
        return None
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def _default_summary(runs: list, data: dict[str, object], lines: list[str]) -> None:
    """Medians of the default pick runs into ``data`` and ``lines``: the real-time factor of the whole pick
    (simulated time over the pick's wall time, perception to judging) and of its simulation alone (over the
    wall time of playing the plan), each as the median of the runs with their range."""
    rtf = [r.sim_time / r.wall_time for r in runs if r.sim_time > 0 and r.wall_time > 0]
    sim_rtf = [
        r.sim_time / r.time_per_subsystem["simulation"]
        for r in runs
        if r.sim_time > 0 and r.time_per_subsystem.get("simulation")
    ]
    keys = sorted({k for r in runs for k in r.time_per_subsystem})
    per = {k: statistics.median(r.time_per_subsystem.get(k, 0.0) for r in runs) for k in keys}
    whole, alone = _spread(rtf), _spread(sim_rtf)
    data.update(
        {
            "default_success": [r.success for r in runs],
            "sim_time": statistics.median(r.sim_time for r in runs),
            "wall_time_median": statistics.median(r.wall_time for r in runs),
            "real_time_factor_median": whole["median"] if whole else None,
            "real_time_factor": whole,
            "real_time_factor_runs": rtf,
            "simulation_real_time_factor_median": alone["median"] if alone else None,
            "simulation_real_time_factor": alone,
            "simulation_real_time_factor_runs": sim_rtf,
            "time_per_subsystem_median": per,
        }
    )
    lines.append(
        f"default pick x{len(runs)}: success {sum(r.success for r in runs)}/{len(runs)};"
        f" simulated {data['sim_time']:.2f} s,"
        f" wall {data['wall_time_median']:.2f} s (median)"
    )
    for label, sp in (("whole pick", whole), ("simulation alone", alone)):
        lines.append(
            f"  real-time factor, {label}: {sp['median']:.2f} (median of {len(runs)}; {sp['min']:.2f}-{sp['max']:.2f})"
            if sp
            else f"  real-time factor, {label}: n/a (no run reached the simulation)"
        )
    lines.append("  time per subsystem (median, s): " + ", ".join(f"{k} {v:.2f}" for k, v in per.items()))


def _obstacle_range(text: str) -> tuple[int, int] | None:
    """``LO-HI`` as two ints within 0..12 (the scenario's range of ``unmodelled_obstacles``); "" = None."""
    if not text:
        return None
    try:
        lo, hi = (int(x) for x in text.split("-"))
    except ValueError:
        raise InputError(f"--obstacles: expected LO-HI (e.g. 3-8), got {text[:40]!r}") from None
    if not 0 <= lo <= hi <= 12:
        raise InputError(f"--obstacles: need 0 <= LO <= HI <= 12, got {lo}-{hi}")
    return lo, hi


def _contacts(res: list) -> dict[str, object]:
    """The plant's contacts between the robot (links, fingers, held object) and the unmodelled obstacles."""
    touched = [
        r for r in res if isinstance(r.unmodelled.get("contacts"), dict) and r.unmodelled["contacts"]["robot_contacts"]
    ]
    return {
        "runs_with_obstacles": sum(bool(r.unmodelled.get("obstacles")) for r in res),
        "obstacles": sum(len(r.unmodelled.get("obstacles", [])) for r in res),
        "runs_with_robot_contact": len(touched),
        "robot_contact_pairs": sum(int(r.unmodelled["contacts"]["robot_contacts"]) for r in touched),
        "deepest_penetration": max(
            (float(r.unmodelled["contacts"]["robot_deepest_penetration"]) for r in touched), default=0.0
        ),
        "seeds_with_robot_contact": [r.seed for r in touched],
        # the screen of the drawn sets (control.pick_task.with_unmodelled): per seed whose first set was refused,
        # the sets refused and why; where no set of the drawn count passed, the count was lowered (``fewer``)
        "screen_redrawn": {
            str(r.seed): {"refused": r.unmodelled["screen"].get("refused", []), "fewer": r.unmodelled.get("fewer", 0)}
            for r in res
            if r.unmodelled.get("screen", {}).get("refused") or r.unmodelled.get("fewer")
        },
        "screen_played_time": sum(float(r.unmodelled.get("screen", {}).get("played_time", 0.0)) for r in res),
        "screen_played": sum(int(r.unmodelled.get("screen", {}).get("played", 0)) for r in res),
    }


def _run_with_obstacles(sc, seed: int, bounds: tuple[int, int], run_pick):
    """The pick of ``sc`` with a seeded number of unmodelled obstacles in ``bounds``; where the generator
    finds no feasible set of that many, one fewer, down to the lower bound (else the generator's error)."""
    import numpy as np

    from kejia_arm.errors import ScenarioError

    drawn = n = int(np.random.default_rng([seed, 24]).integers(bounds[0], bounds[1] + 1))
    while True:
        sc.unmodelled_obstacles = n
        try:
            r = run_pick(sc)
            if n < drawn and isinstance(r.unmodelled, dict):
                r.unmodelled["fewer"] = drawn - n
            return r
        except ScenarioError as e:
            if "found no set" not in str(e) or n <= bounds[0]:
                raise
            n -= 1


def _seed_list(text: str, n: int) -> list[int]:
    """``--seeds`` as a list: comma-separated seeds and LO-HI ranges, each seed once, in the order given."""
    if not text.strip():
        return []
    if n:
        raise InputError("give --n or --seeds, not both")
    out: list[int] = []
    have: set[int] = set()
    for part in text.split(","):
        lo_s, _, hi_s = part.strip().partition("-")
        try:
            lo, hi = int(lo_s), int(hi_s or lo_s)
        except ValueError:
            raise InputError(f"--seeds: {part.strip()!r} is not a seed or a LO-HI range of seeds") from None
        if not 1 <= lo <= hi <= 100000:
            raise InputError(f"--seeds: {part.strip()!r} is outside 1..100000 or not LO <= HI")
        for s in range(lo, hi + 1):
            if s not in have:
                have.add(s)
                out.append(s)
    return out


def _seeds_text(args: argparse.Namespace) -> str:
    seeds = getattr(args, "seed_list", None)
    return f"seeds {args.seeds}" if seeds else f"seeds 1..{args.n}"


def _random_placements(args, scenario, run_pick, PickStatus, scene) -> tuple[dict, list[str]]:
    """Seeds 1..n on ``scene``: success, failures, and the perception errors where the camera is on."""

    import numpy as np

    res = []
    name = scene or scenario().scene
    bar = Progress(args.n, f"bench pick: random placements ({name})", quiet=args.quiet)
    for seed in args.seed_list or range(1, args.n + 1):
        sc = scenario(scene)
        sc.seed = seed
        sc.task.placement.randomize = True
        if args.obstacle_range is None:
            r = run_pick(sc)
        else:
            r = _run_with_obstacles(sc, seed, args.obstacle_range, run_pick)
        res.append(r)
        bar.update(info=f"{sum(x.success for x in res)} ok")
    bar.close()
    planned = [r for r in res if r.status not in (PickStatus.NO_GRASP, PickStatus.TIMING_FAILED, PickStatus.NOT_SEEN)]
    fails = [
        {"seed": r.seed, "status": r.status.value, "message": r.message, "p_WO": r.p_WO_start}
        for r in res
        if not r.success
    ]
    by_status: dict[str, int] = {}
    for f in fails:
        by_status[f["status"]] = by_status.get(f["status"], 0) + 1
    rd: dict[str, object] = {
        "scene": name,
        "n": args.n,
        "seeds": list(args.seed_list) if getattr(args, "seed_list", None) else None,
        "success": sum(r.success for r in res),
        "success_rate": sum(r.success for r in res) / args.n,
        "planned": len(planned),
        "success_rate_of_planned": (sum(r.success for r in planned) / len(planned)) if planned else None,
        "failures_by_status": by_status,
        "failures": fails,
        "world": scenario(scene).world,
        "unmodelled_room": scenario(scene).unmodelled_room if args.obstacle_range is not None else None,
        "unmodelled": _contacts(res),
        "place_error_max": max((r.place_error for r in res if r.success), default=None),
        "place_error_median": float(np.median([r.place_error for r in res if r.success]))
        if any(r.success for r in res)
        else None,
    }
    pe = [r.perception for r in res if r.perception and r.perception["X_WO_estimated"] is not None]
    lines = [
        f"random placements on {name} ({_seeds_text(args)}): {rd['success']}/{args.n} succeeded"
        f" ({100 * sum(r.success for r in res) / args.n:.0f} %); {len(planned)} planned, of which"
        f" {sum(r.success for r in planned)} succeeded"
    ]
    u = rd["unmodelled"]
    if u["obstacles"]:  # type: ignore[index]
        room = float(rd["unmodelled_room"] or 0) * 1000  # type: ignore[arg-type]
        kept = (f"keeps {room:g} mm from it" if room > 0 else "plays among them without a contact")
        lines.append(
            f"  world {rd['world']}: {u['obstacles']} unmodelled obstacles; the robot touched one in"  # type: ignore[index]
            f" {u['runs_with_robot_contact']} runs ({u['robot_contact_pairs']} pairs, deepest"  # type: ignore[index]
            f" {float(u['deepest_penetration']) * 1000:.1f} mm); each set kept only if the all-knowing pick {kept}"
        )
    if pe:
        e_p = np.array([p["position_error_mm"] for p in pe])
        e_y = np.array([p["yaw_error_deg"] for p in pe if p["yaw_error_deg"] is not None])
        rd["perception"] = {
            "estimated": len(pe),
            "position_error_mm_median": float(np.median(e_p)),
            "position_error_mm_p95": float(np.percentile(e_p, 95)),
            "yaw_error_deg_median": float(np.median(e_y)) if len(e_y) else None,
            "yaw_error_deg_p95": float(np.percentile(e_y, 95)) if len(e_y) else None,
        }
        q = rd["perception"]
        lines.append(
            f"  perception: {len(pe)} estimated; position error median {q['position_error_mm_median']:.2f} mm"
            f" (p95 {q['position_error_mm_p95']:.2f})"
            + (
                f", yaw median {q['yaw_error_deg_median']:.2f} deg (p95 {q['yaw_error_deg_p95']:.2f})"
                if len(e_y)
                else ""
            )
        )
    if rd["place_error_median"] is not None and rd["place_error_max"] is not None:
        lines.append(
            f"  placement error of the successes: median {float(rd['place_error_median']) * 1000:.2f} mm,"  # type: ignore[arg-type]
            f" max {float(rd['place_error_max']) * 1000:.2f} mm"  # type: ignore[arg-type]
        )
    for f in fails:
        lines.append(f"  seed {f['seed']}: {f['status']}: {f['message']}")
    return rd, lines

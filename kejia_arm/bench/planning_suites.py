"""``kejia-arm bench planning --suite ...``: the planning benchmark over problem suites
(:mod:`kejia_arm.bench.benchmark_runner` runs it; see there for executors, outputs and resume).

``bench planning`` without ``--suite`` is the per-scene benchmark of
:mod:`kejia_arm.bench.planning`; ``kejia_arm/commands/bench.py`` dispatches on ``--suite``
and shows both option sets in ``bench planning --help``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kejia_arm.bench.benchmark_runner import RunInterruptedWithSummary, run_benchmark
from kejia_arm.bench.planning_config import (
    DEFAULT_PLANNERS,
    EXECUTORS,
    TIMING_METHODS,
    WATCHDOG_GRACE,
    BenchConfig,
    reproduce_command,
)
from kejia_arm.bench.planning_report import format_table
from kejia_arm.cli import CommandOutput


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--suite",
        required=True,
        help="suite name(s), comma separated, or 'all' (" + "table_pick, table_under_pick, "
        "box, bookshelf, cage, clutter), or a suite YAML file",
    )
    p.add_argument("--planners", default=",".join(DEFAULT_PLANNERS), help="OMPL planners, comma separated")
    p.add_argument("--timeout", type=float, default=2.0, help="planning time limit per run (s)")
    p.add_argument("--runs", type=int, default=3, help="runs per planner and problem")
    p.add_argument("--problems", type=int, default=None, help="use only the first N problems of each suite")
    p.add_argument("--timing", default=",".join(TIMING_METHODS), help="timing methods for solved paths, or 'none'")
    p.add_argument("--executor", choices=EXECUTORS, default="process")
    p.add_argument("--workers", type=int, default=None, help="worker processes / Ray CPUs (default: all cores)")
    p.add_argument("--ray-address", default=None, help="address of a running Ray cluster (default: start a local one)")
    p.add_argument("--out", default="out/bench_planning", help="output folder")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    p.add_argument("--plot", action="store_true", help="write plots/*.png")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed every run (from this and the run's key) and end it by the planner's iteration budget, each in "
        "a process of its own: the same results whatever worker runs it",
    )
    p.add_argument(
        "--watchdog",
        type=float,
        default=WATCHDOG_GRACE,
        help="a run that has not returned after 2 x timeout + this many s counts as hung and its worker is ended",
    )


def config_from_args(a: argparse.Namespace) -> BenchConfig:
    timing = [] if a.timing.strip().lower() == "none" else [t.strip() for t in a.timing.split(",") if t.strip()]
    return BenchConfig(
        suites=[s for s in a.suite.split(",") if s.strip()],
        planners=[p for p in a.planners.split(",") if p.strip()],
        timeout=a.timeout,
        runs=a.runs,
        problems=a.problems,
        timing=timing,
        executor=a.executor,
        workers=a.workers,
        ray_address=a.ray_address,
        out=Path(a.out),
        resume=a.resume,
        plot=a.plot,
        quiet=a.quiet,
        watchdog_grace=a.watchdog,
        seed=a.seed,
    )


def run(a: argparse.Namespace) -> CommandOutput:
    """``kejia-arm bench planning --suite ...``."""
    cfg = config_from_args(a)
    command = reproduce_command(cfg)
    methods = list(cfg.timing if cfg.timing is not None else TIMING_METHODS)
    try:
        summary = run_benchmark(cfg, command=command)
    except RunInterruptedWithSummary as e:
        s = e.summary
        text = format_table(s["per_suite_planner"], methods)
        return CommandOutput(
            s,
            text,
            ok=False,
            files=s.get("files", []),
            reason=f"{e.status}; {s['tasks_recorded']} finished run(s) kept in {cfg.out}; continue with --resume",
        )
    text = format_table(summary["per_suite_planner"], methods)
    text += (
        "\n(t/o: timeouts; hung: runs the watchdog ended; t: OMPL solve time of solved runs, s;"
        " simp: simplification, s; len: joint-space path length; checks: configurations collision-checked;"
        " T: trajectory duration, s)"
        f"\n{summary['tasks_recorded']} runs in {cfg.out}"
    )
    return CommandOutput(summary, text, files=summary.get("files", []))

"""``kejia-arm bench AREA``: benchmarks. Each area's harness lives in ``kejia_arm/bench/<area>.py``.

An area module provides ``configure(parser)`` and ``run(args) -> CommandOutput`` like any
subcommand. ``bench all`` runs every available area with its defaults and gathers the
figures into one report (JSON and text).
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import time
from pathlib import Path
from types import ModuleType

from kejia_arm.cli import CommandOutput, _bound_numbers, _SubcommandParser
from kejia_arm.errors import InputError
from kejia_arm.jsonable import to_jsonable
from kejia_arm.system.output_files import write_file

AREAS = ("model", "trajectory", "planning", "cartesian", "pick", "task", "perception", "hil")


def _load(area: str) -> ModuleType:
    """The module of a benchmark area (``kejia_arm/bench/<area>.py``; every area in AREAS has one)."""
    return importlib.import_module(f"kejia_arm.bench.{area}")


def _suite_help() -> str:
    """The options of ``bench planning --suite ...`` (a parser of its own: several option names,
    such as ``--problems`` and ``--timeout``, mean something else there), shown at the end of
    ``bench planning --help``."""
    from kejia_arm.bench import planning_suites as bench_planning_suites

    p = argparse.ArgumentParser(prog="kejia-arm bench planning", add_help=False)
    bench_planning_suites.configure(p)
    intro = "With --suite, the planning benchmark over problem suites runs instead, with these options:"
    return intro + "\n\n" + p.format_help()


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("area", choices=AREAS + ("all",), help="what to benchmark")
    p.add_argument("rest", nargs=argparse.REMAINDER, help="options of the area's benchmark (see bench AREA --help)")


def machine_info() -> dict[str, object]:
    import os

    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def _without_save(argv: list[str]) -> list[str]:
    """The area's options as they reproduce the figures: ``--save [DIR]`` left out."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a == "--save":
            i += 2 if i + 1 < len(argv) and not argv[i + 1].startswith("-") else 1
            continue
        if not a.startswith("--save="):
            out.append(a)
        i += 1
    return out


def _parse_all_options(rest: list[str]) -> argparse.Namespace:
    """``bench all`` runs every area with its defaults: it takes ``--json`` and ``--help`` only
    (so ``bench all --help`` prints help instead of starting the whole benchmark suite)."""
    p = argparse.ArgumentParser(
        prog="kejia-arm bench all",
        description="Run every benchmark area with its defaults (several minutes) and gather the figures "
        "into out/bench_all.json. For an area's options run 'kejia-arm bench AREA --help'.",
    )
    p.add_argument("--json", action="store_true")
    p.add_argument("--force", action="store_true")
    p.add_argument(
        "--save",
        action="store_true",
        help="also write each area's result to the checkout's benchmarks/results/AREA/bench_AREA.json "
        "(as 'bench AREA --save')",
    )
    ns, unknown = p.parse_known_args(rest)
    if unknown:
        raise InputError(
            f"bench all runs every area with its defaults and takes no options (got {' '.join(unknown)}); "
            "run 'kejia-arm bench AREA ...' for an area's options"
        )
    return ns


#: where 'bench all' runs its small planning-suite benchmark (replaced only with --force)
SUITES_OUT = Path("out/bench_all_planning_suites")


def run(args: argparse.Namespace) -> CommandOutput:
    opts = argparse.Namespace(save=False)
    if args.area == "all":
        opts = _parse_all_options(list(args.rest))
        args.json = args.json or opts.json
        args.force = args.force or opts.force
        if SUITES_OUT.exists() and not args.force:
            raise InputError(
                f"{SUITES_OUT} holds an earlier 'bench all' planning-suite run: pass --force to replace it, "
                "or move it away"
            )
    areas = AREAS if args.area == "all" else (args.area,)
    reports: dict[str, object] = {}
    texts = []
    files: list[str] = []
    failures: list[str] = []
    for area in areas:
        mod = _load(area)
        if (
            area == "planning"
            and args.area == "planning"
            and any(a == "--suite" or a.startswith("--suite=") for a in args.rest)
        ):
            # problem suites: the same configure/run interface
            mod = importlib.import_module("kejia_arm.bench.planning_suites")
        per_scene = area == "planning" and mod.__name__ == "kejia_arm.bench.planning"
        sub = _SubcommandParser(
            prog=f"kejia-arm bench {area}",
            epilog=_suite_help() if per_scene else None,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        sub.json_requested = args.json or "--json" in args.rest
        sub.add_argument("--json", action="store_true")
        if args.area != "all":
            sub.add_argument(
                "--save",
                metavar="DIR",
                nargs="?",
                const="",
                help=f"also write the result, with the command, date, machine and load average, to "
                f"DIR/bench_{area}.json (default DIR: the checkout's benchmarks/results/{area}, from any folder); the "
                "tables of README.md and docs/ are generated from these files "
                "(python -m kejia_arm.bench.report --write)",
            )
        sub.add_argument("--force", action="store_true", help="replace output files that already exist")
        mod.configure(sub)
        _bound_numbers(sub, getattr(mod, "RANGES", {}))
        area_argv = list(args.rest) if args.area != "all" else []
        sub_args = sub.parse_args(area_argv)
        sub_args.force = sub_args.force or args.force
        if getattr(sub_args, "json", False):  # 'bench AREA ... --json': the remainder swallowed the top-level flag
            args.json = True
        save = getattr(sub_args, "save", None)
        if args.area == "all" and opts.save:
            save = ""
        recorder = saved = None
        if save is not None:
            from kejia_arm.bench.results import ResultRecorder, result_path

            saved = result_path(area, save or None)  # before the run: an installed copy without DIR is refused now
            recorder = ResultRecorder(area, _without_save(area_argv))
        out = mod.run(sub_args)
        if recorder is not None and saved is not None:
            files.append(str(recorder.write(saved, out.data, ok=out.ok, reason=out.reason)))
        if not out.ok:  # an area's failure (e.g. an interrupted planning suite) is the command's failure
            failures.append(f"{area}: {out.reason}" if args.area == "all" else out.reason)
        reports[area] = out.data
        texts.append(f"== bench {area} ==\n{out.text}")
        files += out.files
    if args.area == "all":
        # planning problem suites: a small fresh run - problem 0 of every suite, RRTConnect, one run
        # (the full table: benchmarks/results/planning_suites_all/, README "Planning benchmarks")
        import shutil

        from kejia_arm.bench import planning_suites as suites_runner

        suite_out = SUITES_OUT
        shutil.rmtree(suite_out, ignore_errors=True)  # asked for: --force (checked before the areas ran)
        suite_parser = argparse.ArgumentParser(prog="kejia-arm bench planning --suite")
        suites_runner.configure(suite_parser)
        out = suites_runner.run(
            suite_parser.parse_args(
                [
                    "--suite",
                    "all",
                    "--problems",
                    "1",
                    "--planners",
                    "RRTConnect",
                    "--runs",
                    "1",
                    "--timeout",
                    "1",
                    "--out",
                    str(suite_out),
                    "--quiet",
                ]
            )
        )
        if not out.ok:
            failures.append(f"planning suites: {out.reason}")
        reports["planning_suites"] = out.data
        texts.append(f"== bench planning --suite all --problems 1 --planners RRTConnect --runs 1 ==\n{out.text}")
        files += out.files
    data = {"machine": machine_info(), "benchmarks": reports}
    if args.area == "all":
        path = Path("out/bench_all.json")
        files.append(str(write_file(path, json.dumps(to_jsonable(data), indent=2), force=True)))
    return CommandOutput(data, "\n\n".join(texts), files=files, ok=not failures, reason="; ".join(failures))

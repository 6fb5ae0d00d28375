"""``kejia-arm task``: the clear-the-table task (every object of the scene picked and placed, the camera looking
again after each pick) on the simulated station; :mod:`kejia_arm.control.clear_table`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import check_output_path
from kejia_arm.errors import InputError


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (default urdf/scenario_default.yaml)")
    p.add_argument(
        "--seed",
        type=int,
        help="generate the scene's objects with this seed (task.clear.objects of them, 3..6 by the seed where 0)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a scenario field, e.g. scene=table_bin or task.clear.objects=4 (repeatable)",
    )
    p.add_argument("--record", metavar="FILE.html", help="write the Meshcat recording of the whole task as HTML")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def load(args: argparse.Namespace) -> Any:
    """The scenario of the command line: ``--scenario``, ``--set``, then ``--seed`` (with no object count set,
    3 + seed mod 4 objects)."""
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario

    sc = load_scenario(args.scenario) if args.scenario else default_scenario()
    sc = apply_overrides(sc, args.set)
    if args.seed is not None:
        if not 0 <= args.seed < 2**32:
            raise InputError(f"--seed must be in 0..2^32-1, got {args.seed}")
        sc.seed = args.seed
        if sc.task.clear.objects == 0:
            sc.task.clear.objects = 3 + args.seed % 4
    if sc.driver != "simulated":
        raise InputError(
            "kejia-arm task runs on the simulated station (driver: simulated); over CAN: kejia-arm hil --task"
        )
    return sc


def text_report(r: Any) -> str:
    lines = [
        f"task on {r.scene} ({'into the bin' if r.place == 'bin' else 'each at its target'}): "
        f"{r.count('placed')} placed, {r.count('skipped')} skipped, {r.count('failed')} failed of {len(r.objects)}"
    ]
    for o in r.objects:
        err = f"{o.placement_error * 1000:6.1f} mm" if o.placement_error == o.placement_error else "     - "
        lines.append(f"  {o.name:<22} {o.status:<8} {err} {o.time:6.1f} s  {o.reason}")
        for n in o.notes:
            lines.append(f"      {n}")
    if r.left_off:
        lines.append(f"  off the supports: {', '.join(r.left_off)}; not reported by the task: {r.unreported or 'none'}")
    if r.fault:
        lines.append(f"  the station stopped: {r.fault}")
    rtf = f" (real-time factor {r.sim_time / r.wall_time:.2f})" if r.wall_time > 0 else ""
    lines.append(
        f"  simulated {r.sim_time:.2f} s in {r.wall_time:.2f} s wall{rtf}; "
        + ", ".join(f"{k} {v:.2f} s" for k, v in r.times.items())
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> CommandOutput:
    from kejia_arm.control.clear_table import place_mode, run_task, task_scene

    sc = load(args)  # a bad --set, scenario field or scene: an ArmError, one line and exit 1, before anything runs
    scene = task_scene(sc)  # an unknown scene, a bin asked of a scene without one, objects that do not fit
    place_mode(sc, scene)
    files: list[str] = []
    meshcat = None
    if args.record:
        check_output_path(args.record, "--record", suffixes=(".html", ".htm"), force=args.force)
        from kejia_arm.control.recording import start_meshcat

        meshcat = start_meshcat()
    say = None if args.quiet else (lambda m: print(f"task: {m}", file=sys.stderr, flush=True))
    r = run_task(sc, scene=scene, meshcat=meshcat, progress=say)
    if args.record and meshcat is not None:
        from kejia_arm.control.recording import save_recording

        files.append(save_recording(meshcat, args.record, force=args.force))
    data = r.as_dict()
    data["scenario"] = sc.source
    reason = objects_reason(r.objects) or r.fault
    return CommandOutput(
        data, text_report(r), ok=r.ok, reason=f"task not complete: {reason}" if reason else "", files=files
    )


def objects_reason(objects: Sequence[Any]) -> str:
    """Why the objects of a task that were not placed were not, each reason said once with the objects it
    concerns (a stop of the station ends every object still to do with the same one), in the objects' order:
    ``a, b: failed: the station stopped ...``; where they ended in different states, each object's in brackets."""
    groups: dict[str, list[Any]] = {}
    for o in objects:
        if o.status != "placed":
            groups.setdefault(o.reason, []).append(o)
    parts = []
    for why, objs in groups.items():
        states = {o.status for o in objs}
        if len(states) == 1:
            parts.append(f"{', '.join(o.name for o in objs)}: {objs[0].status}: {why}")
        else:
            parts.append(f"{', '.join(f'{o.name} ({o.status})' for o in objs)}: {why}")
    return "; ".join(parts)

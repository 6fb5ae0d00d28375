"""``kejia-arm drives``: the simulated CiA 402 drives as a process, behind an emulated slcan adapter.

With ``--transport slcan`` (default) the process creates a pseudo-terminal, plays a Lawicel
serial CAN adapter on it and prints one JSON line ``{"ready": true, "tty": "/dev/pts/N", "channel":
"kejialink:///dev/pts/N?tx=...", ...}`` on stdout; a controller then opens either with python-can's ``slcan``
interface: the tty (both directions through the pty), or the channel (its writes by the adapter's socket, as a USB
adapter's reach the device; ``kejia_arm.control.can.protocol_kejialink``), which the project's masters use. With
``--transport virtual`` / ``socketcan`` it joins ``--channel`` directly. Faults fire at drive
time ``at`` (SYNCs x cycle period) and are reported as JSON lines ``{"fault": ...}``.
The process ends when its stdin closes, on SIGTERM/SIGINT, or after ``--duration`` s. Its stdin is also a
control pipe: a line ``{"world_state": k}`` is answered with one line ``{"world_state": k, "drive_time": s,
"syncs": n, "q": [8 axes], "objects": {name: [16 floats of X_WO]}}``, the plant between two cycles (what a camera
beside the bus sees: :mod:`kejia_arm.control.hil.drives_world`).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import signal
import sys
import threading
import time

import numpy as np

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import parse_vector
from kejia_arm.control.can.can_transport import BITRATES, TRANSPORTS, BusConfig, open_bus
from kejia_arm.control.hil.simulated_drives import FAULT_KINDS, parse_fault
from kejia_arm.errors import InputError, RunInterrupted

#: plausible range of each number option (dest -> lowest, highest, unit), held by kejia_arm.cli
RANGES: dict[str, tuple[float, float, str]] = {
    "duration": (0, 86400, "s"),
    "finger": (0, 0.04, "m"),
    "timeout": (0, 3600, "s"),
    "period": (0.001, 0.1, "s"),
    "method": (-128, 37, ""),
}
#: SYNCs a ``--trace`` has room for (400 s at 250 Hz; the stamps of later ones are not kept)
TRACE_SYNCS = 100_000


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "action",
        nargs="?",
        choices=("scan", "home", "snapshot", "diff", "restore"),
        help="scan: bring-up diagnostics of the drives on a bus (nodes by NMT/heartbeat/SDO, device type and "
        "identity, EDS compared, error history 0x1003; --walk: each drive through the CiA 402 transitions); "
        "home: home the joints (CiA 402 mode 6, the drive parameter file's method, speeds, offset); "
        "snapshot: every readable object of each node uploaded into a DCF (CiA 306) per node; diff A.dcf [B.dcf]: "
        "what changed between two snapshots, or from a snapshot to its live drive; restore A.dcf ...: download "
        "the writable parameters and read each back; without an action: run the simulated drives",
    )
    p.add_argument("files", nargs="*", metavar="DCF", help="diff, restore: snapshot files (node<N>.dcf)")
    p.add_argument("--out", help="snapshot: the folder for node<N>.dcf (default out/params; created when missing)")
    p.add_argument("--joints", help="home: the joints to home, e.g. 1-6 or 2,3 (default all six)")
    p.add_argument("--method", type=int, help="home: this CiA 402 homing method for every joint (default the file's)")
    p.add_argument("--period", type=float, default=0.01, help="home: SYNC period while homing, s (default 0.01)")
    p.add_argument(
        "--interface",
        help="scan: python-can interface (pcan, kvaser, socketcan, slcan, ...; default the scenario's can.interface)",
    )
    p.add_argument("--walk", action="store_true", help="scan: walk each drive through the CiA 402 transitions")
    p.add_argument("--eds", help="scan: the drives' EDS (default the scenario's can.eds, else the packaged one)")
    p.add_argument("--nodes", help="scan: node ids that must answer, e.g. 1-7 or 1,2,3 (default the scenario's + 7)")
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="scan --walk: time-out per transition, s (default 1); home: per joint, s of drive time (default 60)",
    )
    p.add_argument(
        "--log", metavar="ASC", help="scan, home: write the CAN log here (home: default out/can/homing-<time>.asc)"
    )
    p.add_argument(
        "--transport",
        choices=TRANSPORTS,
        default="slcan",
        help="slcan: emulate a serial adapter on a new pty (default); virtual/socketcan: join --channel",
    )
    p.add_argument(
        "--channel", default=None, help="channel for virtual / socketcan (default kejia0); scan: the adapter's channel"
    )
    p.add_argument("--bitrate", type=int, default=1_000_000, help="bit rate, bit/s (default 1000000)")
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND[:k=v,...]",
        help=f"inject a fault ({', '.join(FAULT_KINDS)}), e.g. loss:p=0.01, delay:node=3,ms=8,at=1, "
        "emcy:node=5,code=0x4310,at=1, heartbeat_stop:node=2,at=1[,ms=300], bus_error:at=1,ms=100, adapter_close:at=1 "
        "(repeatable)",
    )
    p.add_argument("--q0", nargs=6, metavar="Q", help="initial joint angles (rad; default the home pose)")
    p.add_argument("--finger", type=float, default=0.035, help="initial finger opening (m, default 0.035)")
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (plant time step, gripper gains, scene)")
    p.add_argument(
        "--with-scene",
        action="store_true",
        help="simulate the scenario's whole plant (scene objects, contact; ~15x slower per step)",
    )
    p.add_argument(
        "--pick-scene",
        action="store_true",
        help="simulate the scene of the scenario's pick (its object at the seeded placement of kejia-arm pick); "
        "implies --with-scene",
    )
    p.add_argument(
        "--task-scene",
        action="store_true",
        help="simulate the scene of the scenario's clear-the-table task (task.clear.objects generated with the "
        "seed, as kejia-arm task generates them); implies --with-scene",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a scenario field, e.g. plant.time_step=0.002 or seed=3 (repeatable)",
    )
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0 = until stdin closes)")
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="lock-step with a lock-step master: heartbeats per 0x1017 of drive time (SYNCs x period), delays in "
        "SYNCs, no synchronous window; nothing depends on the wall clock",
    )
    p.add_argument(
        "--unhomed",
        action="store_true",
        help="the joints power up without a home position (0x2011 = 0, as drives with incremental encoders): a run "
        "that requires homed joints refuses them until they are homed (default: homed, as with absolute encoders)",
    )
    p.add_argument(
        "--trace",
        metavar="FILE.npz",
        help="stamp every SYNC's handling (pty read, handler, plant step, answers; CPU, page faults, context "
        "switches, the collector's runs) and write them to FILE.npz at the end (bench hil --trace-misses reads it)",
    )
    p.add_argument(
        "--no-realtime",
        action="store_true",
        help="do not ask for SCHED_FIFO and locked memory (by default asked for; a printed note where refused)",
    )


def _id_list(text: str, flag: str, top: int, *, one: str, range_of: str, example: str) -> tuple[int, ...]:
    """Numbers and ranges such as ``1,3-5`` within 1..``top``, sorted and without repeats; otherwise a
    one-line :class:`InputError` naming ``flag`` (``one``: what a number is, ``range_of``: what 1..top
    holds, ``example``: a range to show)."""
    out: list[int] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        a, dash, b = part.partition("-")
        try:
            lo, hi = int(a), int(b) if dash else int(a)
        except ValueError:
            raise InputError(f"{flag}: {part!r} is not a {one} or a range like {example}") from None
        if not 1 <= lo <= hi <= top:
            raise InputError(f"{flag}: {part!r} is outside the {range_of} 1..{top}")
        out += range(lo, hi + 1)
    if not out:
        raise InputError(f"{flag}: no {range_of.removeprefix('CANopen ')} given")
    return tuple(sorted(set(out)))


def _node_list(text: str) -> tuple[int, ...]:
    return _id_list(text, "--nodes", 127, one="node id", range_of="CANopen node ids", example="1-7")


def bring_up_output(report) -> CommandOutput:  # noqa: ANN001 - a bring_up.ScanReport
    from kejia_arm.control.can.bring_up import check_transport_error

    check_transport_error(report)
    problems = [f"node(s) {', '.join(map(str, report.missing))} missing"] if report.missing else []
    problems += [f"node {r.node}: {r.walk_message or 'see the report'}" for r in report.nodes if not r.ok]
    return CommandOutput(report.as_dict(), report.text(), ok=report.ok, reason="; ".join(problems))


def _scenario_of(args: argparse.Namespace):  # noqa: ANN202 - a control.scenario.Scenario
    """The scenario of ``--scenario`` (else the default) with ``--set`` applied."""
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario

    scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    return apply_overrides(scenario, args.set)


def _check_bitrate(bitrate: int) -> None:
    if bitrate not in BITRATES:
        raise InputError(f"--bitrate {bitrate} is not a classic CAN rate ({', '.join(map(str, BITRATES))})")


def _adapter(args: argparse.Namespace, can_settings) -> BusConfig:  # noqa: ANN001 - a scenario's CanSettings
    """The bus of the scenario's ``can`` settings with ``--interface``, ``--channel`` and ``--bitrate`` applied,
    checked as present on this machine (nothing is opened)."""
    import copy

    from kejia_arm.control.can.can_transport import bus_config_of, check_adapter

    settings = copy.deepcopy(can_settings)
    if args.interface is not None:
        settings.interface = args.interface
    if args.channel is not None:
        settings.channel = args.channel
    settings.bitrate = args.bitrate
    config = bus_config_of(settings)
    check_adapter(config, detect=settings.detect)
    return config


def _can_log(args: argparse.Namespace, prefix: str):  # noqa: ANN202 - a Path
    """``--log`` (refused if it exists, unless --force), else a new ``out/can/<prefix>-<time>.asc``."""
    import time as _time
    from pathlib import Path

    from kejia_arm.cli_util import check_output_dir, check_output_path
    from kejia_arm.system.output_files import reserve_new_files

    if args.log:
        check_output_path(args.log, "--log", suffixes=("asc",), force=args.force)
        return Path(args.log)
    folder = check_output_dir("out/can", "the CAN log folder")
    folder.mkdir(parents=True, exist_ok=True)
    (log,) = reserve_new_files(folder, [f"{prefix}-{_time.strftime('%Y%m%d-%H%M%S')}.asc"])
    return log


def _drives_process_args(args: argparse.Namespace, *extra: str) -> list[str]:
    """The simulated drives' command line for this command's ``--scenario`` and ``--set``."""
    out = list(extra) + (["--scenario", str(args.scenario)] if args.scenario else [])
    for o in args.set:
        out += ["--set", o]
    return out


def _scan(args: argparse.Namespace) -> CommandOutput:
    from kejia_arm.control.can.bring_up import scan
    from kejia_arm.control.can.canopen_drive import EDS_PATH, GRIPPER_NODE

    settings = _scenario_of(args).can
    config = _adapter(args, settings)
    if args.timeout is None:
        args.timeout = 1.0
    if not (np.isfinite(args.timeout) and 0 < args.timeout <= 60):
        raise InputError(f"--timeout must be in (0, 60] s, got {args.timeout}")
    nodes = _node_list(args.nodes) if args.nodes else tuple(settings.node_ids) + (GRIPPER_NODE,)
    eds = args.eds or settings.eds or EDS_PATH
    if args.log:
        from kejia_arm.cli_util import check_output_path

        check_output_path(args.log, "--log", suffixes=("asc",), force=args.force)
    report = scan(config, eds=eds, expected=nodes, walk=args.walk, timeout_s=args.timeout, log_path=args.log)
    return bring_up_output(report)


def _joint_list(text: str) -> tuple[int, ...]:
    return _id_list(text, "--joints", 6, one="joint number", range_of="joints", example="1-6")


def _home(args: argparse.Namespace) -> CommandOutput:
    """``drives home``: CiA 402 homing of the chosen joints, on the scenario's adapter or (``can.interface:
    virtual`` without ``--interface``) on the simulated drives, started behind their slcan adapter."""
    from kejia_arm.control.can.canopen_drive import EDS_PATH
    from kejia_arm.control.can.homing import home_over_bus, homing_plan

    if args.walk or args.nodes is not None:
        raise InputError("--walk and --nodes apply to 'drives scan'")
    scenario = _scenario_of(args)
    joints = _joint_list(args.joints) if args.joints else (1, 2, 3, 4, 5, 6)
    plans = homing_plan(scenario.drive_params(), joints, args.method)
    timeout = 60.0 if args.timeout is None else args.timeout
    if not (np.isfinite(timeout) and 0.01 <= timeout <= 3600):
        raise InputError(f"--timeout must be in [0.01, 3600] s, got {timeout}")
    if not (np.isfinite(args.period) and 0.001 <= args.period <= 0.1):
        raise InputError(f"--period must be in [0.001, 0.1] s, got {args.period}")
    _check_bitrate(args.bitrate)
    settings = scenario.can
    simulated = args.interface is None and settings.interface == "virtual"
    log = _can_log(args, "homing")
    eds = args.eds or settings.eds or EDS_PATH
    kw = {"eds": eds, "log_path": log, "period_s": args.period, "timeout_s": timeout, "lockstep": args.lockstep}
    from kejia_arm.control.hil.hil_runner import DrivesProcess, stop_signals_as_interrupt

    with stop_signals_as_interrupt() as got:  # SIGTERM / SIGHUP end it as Ctrl-C does: the drives disabled first
        try:
            if simulated:
                # the simulated drives power up unhomed here, as incremental encoders do: the homing sets them
                extra = _drives_process_args(args, "--unhomed")
                with DrivesProcess(faults=args.fault, extra=extra, lockstep=args.lockstep) as dp:
                    results = home_over_bus(BusConfig("slcan", dp.channel, args.bitrate), plans, **kw)
                where = "simulated drives" + (" (lock-step)" if args.lockstep else "")
            else:
                config = _adapter(args, settings)
                results = home_over_bus(config, plans, **kw)
                where = f"{config.transport} {config.channel}"
        except KeyboardInterrupt:
            name = got[0] if got else "SIGINT"
            raise RunInterrupted(f"homing interrupted by {name}; the drives were disabled", signal=name) from None
    lines = [f"homing joint(s) {', '.join(map(str, joints))} on {where}, SYNC every {1e3 * args.period:g} ms"]
    for r in results:
        flag = "" if r.homed is None else f"; 0x2011 homed {int(r.homed)}"
        pos = "?" if r.position is None else str(r.position)
        lines.append(
            f"joint {r.joint} (node {r.node}) method {r.method}: {r.outcome.upper() if not r.ok else r.outcome}; "
            f"{r.message}; position {pos} counts{flag}"
        )
    ok = all(r.ok for r in results)
    bad = [f"joint {r.joint}: {r.outcome}: {r.message}" for r in results if not r.ok]
    lines.append("homing: " + ("ok" if ok else "FAILED"))
    lines.append(f"CAN log {log}")
    data = {"joints": [r.as_dict() for r in results], "ok": ok, "can_log": str(log), "period_s": args.period}
    data["lockstep"] = args.lockstep
    return CommandOutput(data, "\n".join(lines), ok=ok, reason="; ".join(bad))


def _on_drives(args: argparse.Namespace, nodes: tuple[int, ...], work, dcf=None):  # noqa: ANN001, ANN202
    """Run ``work({node: RemoteNode})`` on the scenario's adapter or (``can.interface: virtual`` without
    ``--interface``) on the simulated drives, started as ``drives home`` starts them; returns (its result,
    where, the CAN log)."""
    from kejia_arm.control.can.canopen_drive import EDS_PATH
    from kejia_arm.control.can.parameter_snapshot import on_network
    from kejia_arm.control.hil.hil_runner import DrivesProcess

    settings = _scenario_of(args).can
    _check_bitrate(args.bitrate)
    log = _can_log(args, "params")
    kw = {"eds": args.eds or settings.eds or EDS_PATH, "log_path": log, "dcf": dcf}
    if args.interface is None and settings.interface == "virtual":
        with DrivesProcess(faults=args.fault, extra=_drives_process_args(args), lockstep=args.lockstep) as dp:
            return on_network(BusConfig("slcan", dp.channel, args.bitrate), nodes, work, **kw), "simulated drives", log
    config = _adapter(args, settings)
    return on_network(config, nodes, work, **kw), f"{config.transport} {config.channel}", log


def _snapshot(args: argparse.Namespace) -> CommandOutput:
    """``drives snapshot``: node<N>.dcf per node into ``--out``; no existing file replaced without --force."""
    from pathlib import Path

    from kejia_arm.control.can.canopen_drive import ALL_NODES
    from kejia_arm.control.can.parameter_snapshot import take_snapshot, write_dcf

    if args.files:
        raise InputError("snapshot takes no files (it writes node<N>.dcf into --out)")
    nodes = _node_list(args.nodes) if args.nodes else ALL_NODES
    out = Path(args.out or "out/params")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is not a folder")
    paths = {n: out / f"node{n}.dcf" for n in nodes}
    existing = [str(p) for p in paths.values() if p.exists()]
    if existing and not args.force:
        raise InputError(f"{existing[0]} exists; not overwriting a snapshot (--force replaces it)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"--out {out}: cannot create it ({e.strerror or e})") from None

    def work(remote):  # noqa: ANN001, ANN202
        return {n: take_snapshot(remote[n], source=f"node {n}") for n in nodes}

    snaps, where, log = _on_drives(args, nodes, work)
    rows, lines = [], [f"parameter snapshot of node(s) {', '.join(map(str, nodes))} on {where}"]
    for n, s in snaps.items():
        write_dcf(s, paths[n], bitrate=args.bitrate, force=True)
        rows.append({"node": n, "file": str(paths[n]), "values": len(s.values), "refused": len(s.refused)})
        lines.append(f"node {n}: {len(s.values)} objects uploaded, {len(s.refused)} refused -> {paths[n]}")
        lines += [f"  not uploaded: {s.label(k)}: {why}" for k, why in sorted(s.refused.items())]
    lines.append(f"CAN log {log}")
    ok = all(r["values"] for r in rows)
    data = {"nodes": rows, "can_log": str(log), "ok": ok}
    return CommandOutput(
        data,
        "\n".join(lines),
        ok=ok,
        reason="" if ok else "a node answered no upload",
        files=[str(p) for p in paths.values()],
    )


def _diff(args: argparse.Namespace) -> CommandOutput:
    """``drives diff A.dcf B.dcf`` (two snapshots) or ``drives diff A.dcf`` (the snapshot against its drive)."""
    from kejia_arm.control.can.parameter_snapshot import diff_snapshots, read_dcf, take_snapshot

    if len(args.files) not in (1, 2):
        raise InputError("diff takes one snapshot (against its live drive) or two (against each other)")
    a = read_dcf(args.files[0])
    log = None
    if len(args.files) == 2:
        b = read_dcf(args.files[1])
        where = args.files[1]
    else:
        b, where, log = _on_drives(args, (a.node,), lambda r: take_snapshot(r[a.node]), dcf={a.node: a.od})
        where = f"node {a.node} on {where}"
    changes = diff_snapshots(a, b)
    lines = [f"{args.files[0]} (node {a.node}) -> {where}: {len(changes)} object(s) differ"]
    lines += [f"  {c.line()}" for c in changes]
    if log:
        lines.append(f"CAN log {log}")
    data = {
        "a": args.files[0],
        "b": where,
        "node": a.node,
        "changes": [c.as_dict() for c in changes],
        "can_log": str(log) if log else None,
    }
    return CommandOutput(data, "\n".join(lines))


def _restore(args: argparse.Namespace) -> CommandOutput:
    """``drives restore A.dcf ...``: each snapshot's writable parameters downloaded to its node, read back."""
    from kejia_arm.control.can.parameter_snapshot import read_dcf, restore_snapshot

    if not args.files:
        raise InputError("restore needs snapshot files (node<N>.dcf)")
    snaps = [read_dcf(f) for f in args.files]
    nodes = tuple(s.node for s in snaps)
    if len(set(nodes)) != len(nodes):
        raise InputError(f"two snapshots of one node among {', '.join(args.files)}")

    def work(remote):  # noqa: ANN001, ANN202
        return [restore_snapshot(remote[s.node], s) for s in snaps]

    reports, where, log = _on_drives(args, nodes, work, dcf={s.node: s.od for s in snaps})
    lines = [f"restore on {where}"]
    for f, r in zip(args.files, reports, strict=True):
        lines.append(
            f"node {r.node} from {f}: {len(r.written)} written and read back, {len(r.mismatched)} mismatched, "
            f"{len(r.refused)} read-only differing (not written), {len(r.skipped)} commands / records skipped"
        )
        lines += [f"  MISMATCH {m}" for m in r.mismatched] + [f"  refused {m}" for m in r.refused]
    lines.append(f"CAN log {log}")
    ok = all(r.ok for r in reports)
    bad = [f"node {r.node}: {m}" for r in reports for m in r.mismatched]
    data = {"nodes": [r.as_dict() for r in reports], "ok": ok, "can_log": str(log)}
    return CommandOutput(data, "\n".join(lines), ok=ok, reason="; ".join(bad[:3]))


def run(args: argparse.Namespace) -> CommandOutput:
    from kejia_arm.control.hil.simulated_drives import SimulatedDrives

    if args.action in ("snapshot", "diff", "restore"):
        if args.walk or args.joints is not None or args.method is not None:
            raise InputError("--walk, --joints and --method do not apply to snapshot / diff / restore")
        return {"snapshot": _snapshot, "diff": _diff, "restore": _restore}[args.action](args)
    if args.files or args.out is not None:
        raise InputError("snapshot files and --out apply to 'drives snapshot|diff|restore'")
    if args.action == "scan":
        return _scan(args)
    if args.action == "home":
        return _home(args)
    for flag in ("interface", "eds", "nodes", "log", "joints", "method", "timeout"):
        if getattr(args, flag) is not None:
            raise InputError(f"--{flag} applies to 'drives scan' / 'drives home'")
    if args.walk:
        raise InputError("--walk applies to 'drives scan'")
    if args.channel is None:
        args.channel = "kejia0"
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario
    from kejia_arm.system.kinematics.dh import HOME_Q

    faults = [parse_fault(f) for f in args.fault]
    if not (args.duration >= 0 and np.isfinite(args.duration)):
        raise InputError(f"--duration must be a finite number >= 0 s, got {args.duration}")
    if not (np.isfinite(args.finger) and 0.0 <= args.finger <= 0.04):
        raise InputError(f"--finger must be in [0, 0.04] m, got {args.finger}")
    _check_bitrate(args.bitrate)
    scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    q0 = parse_vector(args.q0, what="--q0") if args.q0 else HOME_Q
    from kejia_arm.system.kinematics.dh import seed_limits

    lim = seed_limits()
    outside = np.flatnonzero((q0 < lim.lower - 1e-9) | (q0 > lim.upper + 1e-9))
    if outside.size:
        j = int(outside[0])
        raise InputError(
            f"--q0: joint {j + 1} at {q0[j]:.6g} rad is outside its range [{lim.lower[j]:.4g}, {lim.upper[j]:.4g}] rad"
        )
    apply_overrides(scenario, args.set)  # before the bus opens: a refused input leaves nothing open
    scene = None
    if args.pick_scene and args.task_scene:
        raise InputError("--pick-scene and --task-scene: one scene at a time")
    if args.pick_scene:
        from kejia_arm.control.pick_task import pick_scene

        scene, _name = pick_scene(scenario)
    if args.task_scene:
        from kejia_arm.control.clear_table import task_scene

        scene = task_scene(scenario)
    from kejia_arm.control.can.realtime import RealtimeSetup, cpu_latency_from_env

    if args.trace and os.path.exists(args.trace):
        raise InputError(f"--trace: {args.trace} exists (not overwritten; give a new file)")
    # before any thread starts (they inherit the policy): SCHED_FIFO, memory locked, the collector out. Not in
    # lock-step: nothing there waits for the clock, and a real-time process would only starve the rest of the
    # machine (a test suite's other processes among them); the master does the same
    rt_on = not args.no_realtime and not args.lockstep
    rt = RealtimeSetup(fifo=rt_on, lock=rt_on, cpu_latency_us=cpu_latency_from_env() if rt_on else None).enter()
    adapter = None
    if args.transport == "slcan":
        from kejia_arm.control.hil.slcan_emulator import SlcanAdapterBus

        adapter = SlcanAdapterBus()
        bus = adapter
        where = adapter.tty_path
    else:
        bus = open_bus(BusConfig(args.transport, args.channel, args.bitrate))
        where = args.channel
    try:
        drives = SimulatedDrives(
            bus,
            scenario,
            q0=q0,
            finger0=args.finger,
            faults=faults,
            adapter=adapter,
            with_scene=args.with_scene,
            scene=scene,
            lockstep=args.lockstep,
            homed=not args.unhomed,
        )
    except BaseException:
        bus.shutdown()  # the bus is ours until the drives own it
        raise
    trace = None
    if args.trace:
        from kejia_arm.control.can.cycle_trace import DRIVES_MARKS, CycleTrace

        trace = drives.trace = CycleTrace(DRIVES_MARKS, TRACE_SYNCS).hook_gc()
    out_lock = threading.Lock()

    def emit(obj: dict) -> None:
        with out_lock:
            sys.stdout.write(json.dumps(obj) + "\n")
            sys.stdout.flush()

    # fault reports come from the cycle: queued there, printed by this thread (no JSON or stdout in the cycle)
    events: queue.SimpleQueue[dict] = queue.SimpleQueue()

    def emit_events() -> None:
        while True:
            try:
                emit(events.get_nowait())
            except queue.Empty:
                return

    drives.on_event = events.put
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())

    def watch_stdin() -> None:
        # the control pipe: a line {"world_state": k} is answered on stdout with the plant between two cycles
        # (the camera beside the bus: kejia_arm.control.hil.drives_world); other lines are ignored; EOF stops
        try:
            for line in sys.stdin:
                try:
                    req = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(req, dict) and "world_state" in req:
                    emit({"world_state": req["world_state"], **drives.world_state()})
        except (OSError, ValueError):
            pass
        stop.set()

    if args.duration == 0:
        threading.Thread(target=watch_stdin, daemon=True).start()
    rt.enter_collector()  # what the set-up allocated is frozen too
    sys.setswitchinterval(0.0005)  # hand the interpreter lock to the I/O threads within 0.5 ms, not 5 ms
    drives.start()
    emit(
        {
            "ready": True,
            "transport": args.transport,
            "tty": where,
            # the project's masters open this (kejia_arm.control.can.protocol_kejialink); any slcan master the tty
            "channel": adapter.link_url if adapter is not None else where,
            "link_note": adapter.link_note if adapter is not None else "",  # why the channel is the tty, if it is
            "nodes": sorted(drives.drives),
            "faults": [f.__dict__ for f in faults],
            "lockstep": args.lockstep,
            "sched_fifo": rt.fifo_active,
            "cpu_latency_held": rt.cpu_latency_held,
            "realtime_notes": rt.notes,
        }
    )
    t0 = time.monotonic()
    cpu0 = time.process_time()
    while not stop.wait(0.05):
        emit_events()
        if args.duration and time.monotonic() - t0 >= args.duration:
            break
    drives.stop()
    emit_events()
    if adapter is not None:
        adapter.shutdown()
    cpu = time.process_time() - cpu0  # the loop's CPU time (all threads), set-up excluded
    if trace is not None:
        trace.unhook_gc()
        trace.save(args.trace)
    rt.exit()
    data = {
        "cpu_s": cpu,
        "cpu_ms_per_sync": 1e3 * cpu / drives.syncs if drives.syncs else None,
        # the same from the first SYNC's start to the last one's end: the cyclic phase only (not the bring-up's SDO)
        "cpu_ms_per_sync_cycling": (
            1e3 * (drives.cpu_cycling[1] - drives.cpu_cycling[0]) / drives.syncs if drives.syncs else None
        ),
        "wall_s": time.monotonic() - t0,
        "syncs": drives.syncs,
        "lost_syncs": drives.lost_syncs,
        "sync_length_errors": drives.sync_length_errors,
        "window_expired": drives.window_expired,
        "drive_time": drives.time,
        "dropped": drives.bus.dropped,
        "dropped_heartbeats": {str(k): v for k, v in sorted(drives.bus.dropped_heartbeats.items())},
        "delayed": drives.bus.delayed,
        "truncated": drives.bus.truncated,
        "faults_fired": drives.fired,
        "plant_failure": drives.plant_failure,
        "cycle_ms_mean": 1e3 * float(np.mean(drives.cycle_time.values())) if drives.cycle_time.count else None,
        "cycle_ms_max": 1e3 * drives.cycle_time.max if drives.cycle_time.count else None,
        # the SYNC handler's work (s -> ms; median, p99 over the most recent, max over all) and the answer path:
        # the SYNC line read from the pty -> the last byte of its answers written to it
        "cycle_ms": drives.cycle_time.summary(),
        "answer_ms": adapter.answer_latency.summary() if adapter is not None else None,
        "frames_from_host": getattr(adapter, "frames_from_host", None),
        "frames_to_host": getattr(adapter, "frames_to_host", None),
    }
    if drives.object_log:  # the scene objects' positions after every cycle (drive time, s; m; thinned if long)
        log = drives.object_log.entries()
        names = sorted(log[0][1])
        data["objects"] = {"t": [t for t, _ in log], "p": {n: [p[n] for _, p in log] for n in names}}
    text = (
        f"drives: {drives.syncs} SYNC cycles ({drives.time:.3f} s drive time); frames dropped {drives.bus.dropped}, "
        f"delayed {drives.bus.delayed}, truncated {drives.bus.truncated}; faults fired {len(drives.fired)}"
    )
    return CommandOutput(data, text)

"""``kejia-arm hil``: a reference trajectory, or the pick task, through the CAN station and the simulated drives,
beside pure simulation.

Starts ``kejia-arm drives`` as a child process behind the emulated slcan adapter (a pty), opens
it with python-can's ``slcan`` interface, runs the project's inverse-dynamics controller on the
CAN station (``driver: can``), then the same controller and trajectory on the simulated station,
and reports: loop period statistics (mean, p99 and max jitter, missed deadlines), the bus load,
the tracking error of both, any fault with its reaction, and the CAN log (``.asc``).

``--pick``: ``kejia-arm pick`` itself (``run_pick``, the one pick supervisor) with ``driver: can``
instead of the reference move, then the same in pure simulation. The drives process then simulates
the pick's scene (``--pick-scene``: the same seeded placement), logs the objects' positions every
cycle, and the pick is judged on the object the drives moved, with the pick task's criteria
(lifted >= 5 cm, placed within 1 cm).

``--task``: the clear-the-table task (``run_task``, the stages of ``kejia-arm task``) on the CAN station; the drives
process simulates the task's scene (``--task-scene``) and the camera renders the world it reports between cycles
(:mod:`kejia_arm.control.hil.drives_world`). The output is ``kejia-arm task``'s with the CAN run's statistics,
logs and the drives' end states.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import Progress, check_output_dir, check_output_path, fmt_vec, parse_vector
from kejia_arm.errors import InputError, RunInterrupted
from kejia_arm.system.output_files import reserve_new_files

#: The HIL run passes when its largest tracking error exceeds pure simulation's by at most this (rad).
DEFAULT_TOLERANCE = 1.0e-3
#: Cycle rate of the reference move (Hz).
REFERENCE_RATE = 50.0
#: With --pick the drives simulate the scene with contact, which must keep up with the bus cycle:
#: the pick runs at 25 Hz, with a 2 ms plant step and TAMSI (half SAP's cost here) in both simulations.
PICK_RATE = 25.0
PICK_OVERRIDES = ("plant.time_step=0.002", "plant.discrete_contact_approximation=tamsi")


#: plausible range of each number option (dest -> lowest, highest, unit), held by kejia_arm.cli
RANGES: dict[str, tuple[float, float, str]] = {
    "heartbeat_ms": (1, 65535, "ms (object 0x1017 holds 16 bits)"),
    "segment": (0.05, 60, "s"),
    "rate": (1, 2000, "Hz"),
}


def _drives_death(status: int | None) -> str:
    """'was killed by SIGKILL' / 'exited with status 3' for a drives process that ended on its own ('' if not)."""
    if status is None or status == 0:
        return ""
    if status < 0:
        import signal

        try:
            return f"was killed by {signal.Signals(-status).name}"
        except ValueError:
            return f"was killed by signal {-status}"
    return f"exited with status {status}"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        help=f"SYNC / PDO cycle rate, Hz (default {REFERENCE_RATE:g}; {PICK_RATE:g} with --pick)",
    )
    p.add_argument("--bitrate", type=int, default=1_000_000, help="CAN bit rate, bit/s (default 1000000)")
    p.add_argument("--heartbeat-ms", type=int, default=50, help="drive heartbeat period, ms (default 50)")
    p.add_argument("--segment", type=float, default=1.2, help="duration of each half of the out-and-back move, s")
    p.add_argument("--amplitude", nargs=6, metavar="DQ", help="joint excursion of the move, rad (default 0.3 0.3 ...)")
    p.add_argument(
        "--bandwidth",
        type=float,
        default=None,
        help="controller bandwidth, Hz (default: the scenario's, at most rate / 12.5 for the sampled loop)",
    )
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (controller gains, plant)")
    p.add_argument(
        "--fault", action="append", default=[], metavar="SPEC", help="fault for the drives (see kejia-arm drives)"
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=DEFAULT_TOLERANCE,
        help=f"allowed excess of the HIL max tracking error over pure simulation, rad (default {DEFAULT_TOLERANCE})",
    )
    p.add_argument("--log-dir", default="out/can", help="where the .asc CAN log and the event log go (default out/can)")
    p.add_argument("--plot", metavar="PNG", help="plot the tracking errors of both runs")
    p.add_argument("--no-sim", action="store_true", help="skip the pure-simulation comparison")
    p.add_argument(
        "--compare-modes",
        metavar="RATES",
        help="instead of a run: tracking of the reference move in CST and in CSP + torque feed-forward at each of "
        "these bus rates (Hz, e.g. 50,100,250), lock-step against the simulated drives in this process",
    )
    p.add_argument(
        "--drive-rate",
        type=float,
        default=4000.0,
        help="with --compare-modes: the drives' own loop and plant rate, Hz (default 4000)",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="bring-up check instead of a run: start the drives, scan the bus (NMT/heartbeat/SDO), read device "
        "type and identity, compare the EDS, walk each drive through the CiA 402 transitions (kejia-arm drives scan "
        "--walk on the simulated drives)",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="lock-step instead of real time: each cycle waits for its answers (no wall-clock deadline), the "
        "drives count heartbeats and delays in SYNCs; same protocol and supervision, verdicts independent of load",
    )
    p.add_argument(
        "--auto-recover",
        action="store_true",
        help="after a drive or bus fault: report it, reset the fault and go on from where the arm is, without asking "
        "(on a terminal the run asks; otherwise, without this, a fault ends the run); a fault that repeats within "
        "can.recovery_window_s still ends it",
    )
    p.add_argument(
        "--allow-unhomed",
        action="store_true",
        help="run even if a joint's drive does not report homed (sets can.require_homed: false)",
    )
    p.add_argument(
        "--pick",
        action="store_true",
        help="run the pick task (planned as kejia-arm pick plans it) instead of the reference move: the drives "
        "simulate the scene with its objects, and the pick is judged on the object they moved",
    )
    p.add_argument(
        "--task",
        action="store_true",
        help="run the clear-the-table task (kejia-arm task's stages) on the CAN station: the drives simulate the "
        "task's scene, the camera renders their world beside the bus between picks",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="with --pick: random placement of the object drawn with this seed; with --task: the task's objects "
        "generated with it (as kejia-arm task --seed)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a scenario field in both simulations (drives and pure), e.g. plant.time_step=0.001 "
        f"(repeatable; --pick sets {' '.join(PICK_OVERRIDES)} first)",
    )


def run(args: argparse.Namespace) -> CommandOutput:
    from kejia_arm.control.hil.hil_runner import (
        DrivesProcess,
        hil_scenario,
        pure_scenario,
        reference_trajectory,
        run_reference,
    )
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario
    from kejia_arm.system.kinematics.dh import HOME_Q

    if args.pick and args.task:
        raise InputError("--pick and --task: one run at a time")
    if args.rate is None:
        args.rate = PICK_RATE if args.pick or args.task else REFERENCE_RATE
    if not (args.rate > 0 and np.isfinite(args.rate)):
        raise InputError("--rate must be a positive number of Hz")
    if not args.segment > 0:
        raise InputError("--segment must be positive")
    if args.heartbeat_ms <= 0:
        raise InputError(f"--heartbeat-ms must be a positive number of ms, got {args.heartbeat_ms}")
    if not (args.tolerance >= 0 and np.isfinite(args.tolerance)):
        raise InputError(f"--tolerance must be a finite number >= 0 rad, got {args.tolerance}")
    if args.seed is not None and not (args.pick or args.task):
        raise InputError("--seed applies to --pick and --task (the reference move has nothing random)")
    if args.auto_recover and (args.check or args.compare_modes):
        raise InputError("--auto-recover applies to the reference move, --pick and --task (--check and "
                         "--compare-modes do not recover from a fault)")
    from kejia_arm.control.hil.simulated_drives import parse_fault

    for f in args.fault:  # the drives process would refuse it; say so before starting it
        parse_fault(f)
    if args.check:
        return _check(args)
    if args.compare_modes:
        return _compare_modes(args)
    if args.plot:
        check_output_path(args.plot, "--plot", plot=True, force=args.force)
    check_output_dir(args.log_dir, "--log-dir")
    base = load_scenario(args.scenario) if args.scenario else default_scenario()
    if args.bandwidth is not None:
        if not args.bandwidth > 0:
            raise InputError("--bandwidth must be positive")
        base.controller.bandwidth_hz = args.bandwidth
    else:  # a controller sampled at the CAN rate needs its bandwidth well below it (4 Hz at 50 Hz)
        base.controller.bandwidth_hz = min(base.controller.bandwidth_hz, args.rate / 12.5)
    base.can.bitrate = args.bitrate
    if args.allow_unhomed:
        base.can.require_homed = False
    amp = parse_vector(args.amplitude, what="--amplitude", bound=math.pi) if args.amplitude else None
    overrides = list(PICK_OVERRIDES) if args.pick or args.task else []
    if args.seed is not None:
        if not 0 <= args.seed < 2**32:
            raise InputError(f"--seed must be in 0..2^32-1, got {args.seed}")
        overrides += [f"seed={args.seed}"] + (["task.placement.randomize=true"] if args.pick else [])
    overrides += args.set
    apply_overrides(base, overrides)
    if args.task and args.seed is not None and base.task.clear.objects == 0:
        base.task.clear.objects = 3 + args.seed % 4  # as kejia-arm task --seed
    # refuse an over-loaded bus before starting anything
    from kejia_arm.control.can.bus_load import require_within_bound
    from kejia_arm.control.can.canopen_drive import bus_load_of

    load = require_within_bound(bus_load_of(args.rate, args.bitrate, heartbeat_ms=args.heartbeat_ms))
    if args.pick:
        return _pick(args, base, load)
    if args.task:
        return _task(args, base, load)
    bar = Progress(None, "hil")
    q0 = HOME_Q
    traj = reference_trajectory(q0, amp, args.segment)
    drives_args: list[str] = ["--scenario", str(args.scenario)] if args.scenario else []
    for o in overrides:
        drives_args += ["--set", o]
    run_kw: dict = {}
    recovery = recovery_policy(base, auto=args.auto_recover, bar=bar)
    bar.update(0, "starting the drives process")
    with DrivesProcess(q0=q0, faults=args.fault, extra=drives_args, lockstep=args.lockstep) as dp:
        bar.update(
            0,
            f"drives on {dp.tty}; running {traj.end_time() - traj.start_time():.1f} s "
            + ("in lock-step" if args.lockstep else "in real time"),
        )
        sc = hil_scenario(base, cycle_hz=args.rate, tty=dp.channel, heartbeat_ms=args.heartbeat_ms)
        res = run_reference(sc, traj, q0, log_dir=args.log_dir, lockstep=args.lockstep, recovery=recovery, **run_kw)
    sim = None
    interrupted = isinstance(res.fault, RunInterrupted)
    if not args.no_sim and not interrupted:  # a signal ends the command, not only the HIL part
        bar.update(0, "pure simulation")
        sim = run_reference(pure_scenario(base, cycle_hz=args.rate), traj, q0, **run_kw)
    bar.close()
    ok = res.completed and res.fault is None
    reason = "" if ok else f"HIL run stopped: {res.fault}"
    if res.recovery_ended and not ok:
        reason += f"; not recovered: {res.recovery_ended}"
    recovered = [r for r in res.recoveries if r.outcome == "recovered"]
    died = _drives_death(dp.proc.returncode)
    if died and not ok:  # the bus error is what the master saw; the cause is the drives process ending
        reason = f"HIL run stopped: the drives process {died} during the run (the master saw: {res.fault})"
    excess = None
    if sim is not None and ok and not recovered:  # a recovered run stopped on the way: no like-for-like comparison
        excess = res.max_error - sim.max_error
        if excess > args.tolerance:
            ok, reason = (
                False,
                (
                    f"HIL tracking error {1e3 * res.max_error:.3f} mrad exceeds pure simulation's "
                    f"{1e3 * sim.max_error:.3f} mrad by more than {1e3 * args.tolerance:.3f} mrad"
                ),
            )
    data = {
        "rate_hz": args.rate,
        "lockstep": args.lockstep,
        "bitrate": args.bitrate,
        "bus_load": load.load,
        "bus_load_nominal": load.load_nominal,
        "completed": res.completed,
        "fault": str(res.fault) if res.fault else None,
        "fault_node": getattr(res.fault, "node", None),
        "fault_code": getattr(res.fault, "code", None),
        "fault_cycle": res.fault_cycle,
        "safe_cycle": res.safe_cycle,
        "status": res.status,
        "loop": res.stats,
        "hil_max_error": res.max_error,
        "hil_rms_error": res.rms_error,
        "hil_max_error_per_joint": res.per_joint_max(),
        "sim_max_error": sim.max_error if sim else None,
        "sim_rms_error": sim.rms_error if sim else None,
        "sim_max_error_per_joint": sim.per_joint_max() if sim else None,
        "excess": excess,
        "tolerance": args.tolerance,
        "can_log": res.can_log,
        "event_log": res.event_log,
        "frames_logged": res.frames_logged,
        "drives": {k: v for k, v in dp.summary.items() if k != "objects"},
        "faults_injected": dp.events,
        "interrupted_by": res.fault.signal if interrupted else None,
        "drives_at_end": {str(n): v for n, v in res.stop_states.items()},
        "preflight": res.preflight.as_dict() if res.preflight is not None else None,
        "recoveries": [r.__dict__ for r in res.recoveries],
        "recovery_ended": res.recovery_ended,
    }
    st = res.stats
    nan = float("nan")
    g = {
        k: st.get(k, nan)
        for k in (
            "period_mean_ms",
            "wakeup_jitter_mean_ms",
            "wakeup_jitter_p99_ms",
            "wakeup_jitter_max_ms",
            "exchange_p99_ms",
            "answer_p99_ms",
            "sync_period_mean_ms",
            "sync_jitter_mean_ms",
            "sync_jitter_p99_ms",
            "sync_jitter_max_ms",
        )
    }
    cpu = st.get("cpu_ms_per_cycle")
    drives_cpu = dp.summary.get("cpu_ms_per_sync")
    csp_vs_cst = sim is not None and base.can.mode == "csp"
    lines = [
        load.text(),
        "",
        f"loop at {args.rate:g} Hz: {st.get('cycles', 0)} cycles, missed deadlines {st.get('missed_deadlines', 0)} "
        f"(frames missed {st.get('missed_frames', 0)}, late {st.get('late_frames', 0)})",
        f"  SYNC period on the bus (CAN log timestamps): mean {g['sync_period_mean_ms']:.3f} ms, deviation mean "
        f"{g['sync_jitter_mean_ms']:.3f} / p99 {g['sync_jitter_p99_ms']:.3f} / max {g['sync_jitter_max_ms']:.3f} ms",
        f"  loop wake-up jitter: mean {g['wakeup_jitter_mean_ms']:.3f} / p99 {g['wakeup_jitter_p99_ms']:.3f} / max "
        f"{g['wakeup_jitter_max_ms']:.3f} ms; last answer after its SYNC p99 {g['answer_p99_ms']:.3f} ms",
        "  CPU per cycle: master "
        + (f"{cpu:.2f} ms" if cpu is not None else "?")
        + ", drives "
        + (f"{drives_cpu:.2f} ms" if drives_cpu is not None else "?"),
        f"tracking max |q_d - q|: HIL {1e3 * res.max_error:.3f} mrad (rms {1e3 * res.rms_error:.3f})"
        + (f", pure simulation {1e3 * sim.max_error:.3f} mrad (rms {1e3 * sim.rms_error:.3f})" if sim else "")
        + (" (the pure simulation runs CST: the simulated station has no CSP)" if csp_vs_cst else ""),
        f"  per joint HIL {fmt_vec(1e3 * res.per_joint_max(), prec=3)} mrad"
        + (f"\n  per joint sim {fmt_vec(1e3 * sim.per_joint_max(), prec=3)} mrad" if sim else ""),
    ]
    if res.preflight is not None:
        lines.append(res.preflight.summary())
    if res.fault is not None:
        lines.append(
            f"fault at cycle {res.fault_cycle}: {res.fault}; safe state reported at cycle {res.safe_cycle}; "
            f"arm_status {res.status.tolist() if res.status is not None else None}"
        )
    for r in res.recoveries:
        lines.append(
            f"fault at t = {r.t_fault:.3f} s: {r.fault}; "
            + (
                f"recovered: enabled again at t = {r.t_enabled:.3f} s, the rest re-planned from the measured position "
                f"({r.replanned_s:.2f} s, first set-point {1e3 * (r.first_setpoint_error or 0.0):.3f} mrad from it)"
                if r.outcome == "recovered"
                else f"not recovered: {r.outcome}"
            )
        )
    if recovered and sim is not None:
        lines.append("(the tracking errors include the stop and the re-planned motion: not compared with pure "
                     "simulation)")
    if res.stop_states:
        lines.append("drives at the end: " + ", ".join(f"{n}: {v}" for n, v in res.stop_states.items()))
    lines.append(f"CAN log {res.can_log} ({res.frames_logged} frames), events {res.event_log}")
    files = [res.can_log, res.event_log]
    if args.plot:
        from kejia_arm.plotting import figure, save_figure

        fig, ax = figure(figsize=(8, 4))
        ax.plot(res.t, 1e3 * np.max(np.abs(res.error), axis=0), label=f"HIL over CAN ({args.rate:g} Hz)")
        if sim is not None:
            ax.plot(sim.t, 1e3 * np.max(np.abs(sim.error), axis=0), label="pure simulation", ls="--")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("max joint tracking error (mrad)")
        ax.legend()
        files.append(save_figure(fig, args.plot))
    return CommandOutput(data, "\n".join(lines), ok=ok, reason=reason, files=files)


def recovery_policy(base, *, auto: bool, bar=None):
    """The run's recovery: acknowledged without asking (``--auto-recover``), asked on the terminal when stdin and
    stderr are one, else none can be given (a fault ends the run, saying why)."""
    import sys

    from kejia_arm.control.can.recovery import auto_acknowledge, policy_of

    if auto:
        return policy_of(base.can, auto_acknowledge)
    if sys.stdin.isatty() and sys.stderr.isatty():

        def ask(report) -> bool:
            if bar is not None:
                bar.close()
            print(report.text(), file=sys.stderr)
            print("reset the fault and go on from where the arm is? [y/N] ", end="", file=sys.stderr, flush=True)
            answer = sys.stdin.readline()  # "" at the end of input: no
            return answer.strip().lower() in ("y", "yes")

        return policy_of(base.can, ask, declined_reason="the fault was not acknowledged at the prompt")
    return policy_of(base.can, None, declined_reason="stdin is not a terminal to ask and --auto-recover was not given")


def _pick_row(r) -> dict:
    return {
        "success": r.success,
        "status": r.status.value,
        "message": r.message,
        "lift_height": r.lift_height,
        "place_error": r.place_error,
        "p_end": r.p_WO_final,
        "tracking_max": max(r.tracking_max) if r.tracking_max else None,
        "tracking_max_per_joint": r.tracking_max,
        "tracking_rms": r.tracking_rms,
        "sim_time": r.sim_time,
        "wall_time": r.wall_time,
    }


def _pick(args: argparse.Namespace, base, load) -> CommandOutput:
    """``hil --pick``: ``run_pick`` (the pick supervisor of ``kejia-arm pick``) on the CAN station - the drives
    process behind the slcan emulator simulating the scene - then on the simulated station, side by side."""
    import copy
    import os

    from kejia_arm.control.hil.hil_runner import pure_scenario
    from kejia_arm.control.pick_task import prepare_pick, run_pick

    sc = copy.deepcopy(base)
    sc.driver = "can"
    sc.can.interface, sc.can.channel = "virtual", "kejia0"  # no adapter: run_pick starts the drives process
    sc.can.cycle_hz = float(args.rate)
    sc.can.heartbeat_ms = int(args.heartbeat_ms)
    bar = Progress(None, "hil")
    bar.update(0, "planning the pick")
    prep = prepare_pick(base)  # one plan for both stations
    bar.update(0, "the pick over CAN " + ("in lock-step" if args.lockstep else "in real time"))
    recovery = recovery_policy(base, auto=args.auto_recover, bar=bar)
    hil = run_pick(sc, lockstep=args.lockstep, log_dir=args.log_dir, drive_faults=args.fault, prepared=prep,
                   recovery=recovery)
    st = hil.station
    recoveries = st.get("recoveries", [])
    recovered = [r for r in recoveries if r["outcome"] == "recovered"]
    interrupted = "interrupted by" in hil.message
    sim = None
    if not args.no_sim and not interrupted:
        bar.update(0, "the pick in pure simulation")
        sim = run_pick(pure_scenario(base, cycle_hz=args.rate), prepared=prep)
    bar.close()
    la = os.getloadavg()
    h, m = _pick_row(hil), (_pick_row(sim) if sim is not None else None)
    ok, reason = hil.success, ("" if hil.success else f"pick over CAN failed: {hil.status.value}: {hil.message}")
    died = _drives_death(st.get("drives_exit_status"))
    if died and not ok:
        reason = f"pick over CAN failed: the drives process {died} during the run ({hil.message})"
    excess = None
    if ok and m is not None and not recovered and h["tracking_max"] is not None and m["tracking_max"] is not None:
        excess = h["tracking_max"] - m["tracking_max"]
        if excess > args.tolerance:
            ok = False
            reason = (
                f"HIL tracking error {1e3 * h['tracking_max']:.3f} mrad exceeds pure simulation's "
                f"{1e3 * m['tracking_max']:.3f} mrad by more than {1e3 * args.tolerance:.3f} mrad"
            )
    data = {
        "rate_hz": args.rate,
        "lockstep": args.lockstep,
        "bitrate": args.bitrate,
        "bus_load": load.load,
        "load_average": list(la),
        "completed": hil.status.value not in ("station_fault",),
        "fault": hil.message if hil.status.value == "station_fault" else None,
        "loop": {
            k: v
            for k, v in st.items()
            if k not in ("drives", "drives_at_end", "can_log", "event_log", "preflight", "recoveries", "placed_again")
        },
        "recoveries": recoveries,
        "placed_again": st.get("placed_again", {}),
        "preflight": st.get("preflight"),
        "drives": st.get("drives", {}),
        "drives_at_end": st.get("drives_at_end", {}),
        "can_log": st.get("can_log"),
        "event_log": st.get("event_log"),
        "frames_logged": st.get("frames_logged", 0),
        "hil_max_error": h["tracking_max"],
        "sim_max_error": m["tracking_max"] if m else None,
        "excess": excess,
        "tolerance": args.tolerance,
        "pick": {"object": hil.object_name, "segments": hil.segments, "hil": h, "sim": m},
    }
    cpu = st.get("cpu_ms_per_cycle")
    drives_cpu = st.get("drives", {}).get("cpu_ms_per_sync")
    lines = [
        load.text(),
        "",
        f"pick over CAN at {args.rate:g} Hz, "
        + ("lock-step" if args.lockstep else "real time")
        + f" (load average {la[0]:.2f}): {st.get('cycles', 0)} cycles, missed deadlines "
        f"{st.get('missed_deadlines', 0)}; CPU per cycle: master "
        + (f"{cpu:.2f} ms" if cpu is not None else "?")
        + ", drives "
        + (f"{drives_cpu:.2f} ms" if drives_cpu is not None else "?"),
        f"{'':<18}{'result':<14}{'lifted cm':>10}{'placed mm':>10}{'track max mrad':>15}",
    ]
    for label, row in (("over CAN", h), ("pure simulation", m)):
        if row is None:
            continue
        tm = row["tracking_max"]
        lines.append(
            f"{label:<18}{row['status']:<14}{100 * row['lift_height']:10.1f}{1e3 * row['place_error']:10.2f}"
            + (f"{1e3 * tm:15.3f}" if tm is not None else f"{'-':>15}")
        )
    lines.append(f"pick of {hil.object_name} over CAN: {hil.message}")
    if st.get("preflight"):
        from kejia_arm.control.segment_preflight import segments_line

        lines.append(segments_line(st["preflight"]))
    from kejia_arm.commands.pick import placed_again_lines, recovery_lines

    lines += recovery_lines(recoveries) + placed_again_lines(st.get("placed_again"))
    if recovered and sim is not None:
        lines.append("(the tracking errors include the stop and the resumed motion: not compared with pure simulation)")
    if sim is not None:
        lines.append(f"pick of {sim.object_name} in pure simulation: {sim.message}")
    if st.get("drives_at_end"):
        lines.append("drives at the end: " + ", ".join(f"{n}: {v}" for n, v in st["drives_at_end"].items()))
    files = [f for f in (st.get("can_log"), st.get("event_log")) if f]
    lines.append(f"CAN log {st.get('can_log')}, events {st.get('event_log')}")
    if args.plot:
        from kejia_arm.plotting import figure, save_figure

        fig, ax = figure(figsize=(8, 4))
        for r, label, ls in ((hil, f"over CAN ({args.rate:g} Hz)", "-"), (sim, "pure simulation", "--")):
            if r is not None and r.logs.get("t") is not None and len(r.logs["t"]):
                e = np.abs(r.logs["q_desired"] - r.logs["q_measured"]).max(axis=0)
                ax.plot(r.logs["t"] - r.logs["t"][0], 1e3 * e, label=label, ls=ls)
        ax.set_xlabel("t from the pick's start (s)")
        ax.set_ylabel("max joint tracking error (mrad)")
        ax.legend()
        files.append(save_figure(fig, args.plot))
    return CommandOutput(data, "\n".join(lines), ok=ok, reason=reason, files=files)


def _task(args: argparse.Namespace, base, load) -> CommandOutput:
    """``hil --task``: ``run_task`` (the stages of ``kejia-arm task``) on the CAN station, the drives process
    behind the slcan emulator simulating the task's scene; the report of ``kejia-arm task`` and the CAN run's."""
    import copy
    import os

    from kejia_arm.commands.task import text_report
    from kejia_arm.control.clear_table import place_mode, run_task, task_scene

    for flag in ("plot", "amplitude"):
        if getattr(args, flag, None):
            raise InputError(f"--{flag} does not apply to --task")
    sc = copy.deepcopy(base)
    sc.driver = "can"
    sc.can.interface, sc.can.channel = "virtual", "kejia0"  # no adapter: the station starts the drives process
    sc.can.cycle_hz = float(args.rate)
    sc.can.heartbeat_ms = int(args.heartbeat_ms)
    scene = task_scene(base)  # the drives process draws the same scene from the same scenario
    place_mode(sc, scene)
    bar = Progress(None, "hil")
    from kejia_arm.control.hil.task_recovery import task_recovery_hooks

    recovery = recovery_policy(base, auto=args.auto_recover, bar=bar)
    r = run_task(
        sc,
        scene=scene,
        progress=lambda m: bar.update(0, f"task: {m}"),
        hooks=task_recovery_hooks(recovery, sc) if recovery is not None else None,
        lockstep=args.lockstep,
        log_dir=args.log_dir,
        faults=args.fault,
    )
    bar.close()
    st = r.station
    la = os.getloadavg()
    data = r.as_dict()
    data |= {
        "scenario": base.source,
        "rate_hz": args.rate,
        "lockstep": args.lockstep,
        "bitrate": args.bitrate,
        "bus_load": load.load,
        "load_average": list(la),
        "loop": {
            k: v for k, v in st.items() if k not in ("drives", "drives_at_end", "can_log", "event_log", "recoveries")
        },
        "recoveries": st.get("recoveries", []),
        "drives": st.get("drives", {}),
        "drives_at_end": st.get("drives_at_end", {}),
        "can_log": st.get("can_log"),
        "event_log": st.get("event_log"),
        "frames_logged": st.get("frames_logged", 0),
    }
    from kejia_arm.commands.task import objects_reason

    reason = objects_reason(r.objects) or r.fault
    died = _drives_death(st.get("drives_exit_status"))
    if died and r.fault:
        reason = f"the drives process {died} during the run ({r.fault})"
    cpu, drives_cpu = st.get("cpu_ms_per_cycle"), st.get("drives", {}).get("cpu_ms_per_sync")
    lines = [
        text_report(r),
        f"over CAN at {args.rate:g} Hz, "
        + ("lock-step" if args.lockstep else "real time")
        + f" (load average {la[0]:.2f}): {st.get('cycles', 0)} cycles, missed deadlines "
        f"{st.get('missed_deadlines', 0)}; CPU per cycle: master "
        + (f"{cpu:.2f} ms" if cpu is not None else "?")
        + ", drives "
        + (f"{drives_cpu:.2f} ms" if drives_cpu is not None else "?"),
    ]
    from kejia_arm.commands.pick import recovery_lines

    lines += recovery_lines(st.get("recoveries", []))
    if st.get("drives", {}).get("plant_failure"):
        lines.append(f"the drives' plant could not be stepped (the drives faulted): {st['drives']['plant_failure']}")
    if st.get("drives_at_end"):
        lines.append("drives at the end: " + ", ".join(f"{n}: {v}" for n, v in st["drives_at_end"].items()))
    lines.append(f"CAN log {st.get('can_log')}, events {st.get('event_log')}")
    files = [f for f in (st.get("can_log"), st.get("event_log")) if f]
    return CommandOutput(
        data, "\n".join(lines), ok=r.ok, reason=f"task over CAN not complete: {reason}" if reason else "", files=files
    )


def _check(args: argparse.Namespace) -> CommandOutput:
    """``hil --check``: the bring-up diagnostics of ``drives scan --walk`` against the simulated drives process."""
    from kejia_arm.commands.drives import bring_up_output
    from kejia_arm.control.can.bring_up import scan
    from kejia_arm.control.can.can_transport import BusConfig
    from kejia_arm.control.can.canopen_drive import ALL_NODES
    from kejia_arm.control.hil.hil_runner import DrivesProcess

    extra = ["--scenario", str(args.scenario)] if args.scenario else []
    for o in args.set:
        extra += ["--set", o]
    log_dir = check_output_dir(args.log_dir, "--log-dir")
    import time

    try:
        log_dir.mkdir(parents=True, exist_ok=True)  # a fresh clone has no out/can yet
    except OSError as e:
        raise InputError(f"--log-dir {log_dir}: cannot create it ({e.strerror or e})") from None
    (log,) = reserve_new_files(log_dir, [f"bring-up-{time.strftime('%Y%m%d-%H%M%S')}.asc"])
    with DrivesProcess(faults=args.fault, extra=extra) as dp:
        report = scan(BusConfig("slcan", dp.channel, args.bitrate), expected=ALL_NODES, walk=True, log_path=log)
        out = bring_up_output(report)
        if report.nodes:  # the reference move against the limits the drives hold, after the master's set-up
            out = _with_preflight(out, args, dp.channel, log_dir)
    return out


def _with_preflight(out: CommandOutput, args: argparse.Namespace, tty: str, log_dir) -> CommandOutput:  # noqa: ANN001
    """``hil --check``'s pre-flight: the master's set-up (SDO; NMT start, no drive enabled) with the pre-flight
    of the reference move at ``--rate``, then its safe end; the report joins the bring-up's."""
    from kejia_arm.control.can.master import CanMaster
    from kejia_arm.control.can_station import station_limits
    from kejia_arm.control.hil.hil_runner import hil_scenario, reference_trajectory
    from kejia_arm.control.preflight_samples import preflight_samples
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario
    from kejia_arm.errors import SafetyFault
    from kejia_arm.system.kinematics.dh import HOME_Q

    base = load_scenario(args.scenario) if args.scenario else default_scenario()
    apply_overrides(base, args.set)
    base.can.bitrate = args.bitrate
    sc = hil_scenario(base, cycle_hz=args.rate or REFERENCE_RATE, tty=tty, heartbeat_ms=args.heartbeat_ms)
    lim = station_limits(sc)
    master = CanMaster(
        sc.can,
        joint_limits=lim.position,
        drives=sc.drive_params(),
        velocity_limits=lim.velocity,
        effort=lim.torque,
        log_dir=log_dir,
        realtime=False,
    )
    amp = parse_vector(args.amplitude, what="--amplitude", bound=math.pi) if args.amplitude else None
    master.preflight = preflight_samples(reference_trajectory(HOME_Q, amp, args.segment), urdf=sc.arm_urdf())
    try:
        master.connect()
    except SafetyFault:
        pass  # the refusal is in the report
    finally:
        master.close()
    rep = master.preflight_report
    data = dict(out.data)
    data["preflight"] = rep.as_dict() if rep is not None else None
    data["preflight_can_log"] = str(master.can_log)
    text = out.text + "\n" + (rep.text() if rep is not None else "pre-flight: not run (the set-up failed)")
    text += f"\npre-flight CAN log {master.can_log}"
    ok = out.ok and rep is not None and rep.ok
    reasons = [r for r in (out.reason, rep.refusal() if rep is not None else "pre-flight not run") if r]
    return CommandOutput(data, text, ok=ok, reason="; ".join(reasons) if not ok else "")


def _compare_modes(args: argparse.Namespace) -> CommandOutput:
    """``hil --compare-modes``: CST vs CSP + torque feed-forward at equal bus rates (lock-step)."""
    import os

    from kejia_arm.control.hil.hil_runner import compare_modes
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario

    rates = parse_vector(args.compare_modes.replace(",", " ").split(), None, what="--compare-modes", bound=1000.0)
    if not 1 <= len(rates) <= 10:
        raise InputError(f"--compare-modes takes 1..10 rates, got {len(rates)}")
    base = load_scenario(args.scenario) if args.scenario else default_scenario()
    apply_overrides(base, args.set)
    rows = compare_modes([float(r) for r in rates], base=base, drive_rate_hz=args.drive_rate, log_dir=args.log_dir)
    load = os.getloadavg()
    lines = [
        f"reference move ({2 * 1.2:.1f} s out and back, 0.3 rad), lock-step, drives' loop and plant at "
        f"{args.drive_rate:g} Hz; load average {load[0]:.2f}",
        f"{'bus Hz':>7} {'mode':<16} {'max |e| mrad':>12} {'rms mrad':>9} {'bus load':>9}  per-joint max (mrad)",
    ]
    for r in rows:
        name = "CST" if r.mode == "cst" else "CSP + torque ff"
        lines.append(
            f"{r.rate_hz:7g} {name:<16} {1e3 * r.max_error:12.3f} {1e3 * r.rms_error:9.3f} {100 * r.bus_load:8.1f}%  "
            + " ".join(f"{1e3 * v:.3f}" for v in r.per_joint_max)
            + ("" if r.completed and r.fault is None else f"  STOPPED: {r.fault}")
        )
    ok = all(r.completed and r.fault is None for r in rows)
    data = {"rows": [r.__dict__ for r in rows], "drive_rate_hz": args.drive_rate, "load_average": list(load)}
    bad = [f"{r.mode} at {r.rate_hz:g} Hz: {r.fault}" for r in rows if not (r.completed and r.fault is None)]
    return CommandOutput(data, "\n".join(lines), ok=ok, reason="; ".join(bad))

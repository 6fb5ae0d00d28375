"""``kejia-arm bench hil``: the highest SYNC cycle rate the HIL loop sustains with no missed deadline, with
what each cycle costs and how regular the SYNCs are on the bus.

For each rate (ascending) it starts ``kejia-arm drives`` behind the slcan emulator, runs the
inverse-dynamics controller on the CAN station for ``--duration`` seconds (an out-and-back move,
repeated), and reports per rate: missed deadlines (a cycle whose 14 answers were not all in within
80 % of the period after its SYNC, or that started more than a period late), the CPU per cycle of
the master and of the drives process, the SYNC period as the CAN log's frame timestamps give it
(mean, and the deviation from the period: mean, p99, max), and the loop's wake-up jitter. Rates
over the 70 % bus-load bound are refused, not run. ``--load N`` starts N CPU-bound processes
(``python3 -c 'while True: pass'``) for the run and stops them after; the output says so.
Before the rates a host baseline runs for ``--host-probe-duration`` s (``--no-host-probe`` skips it;
:mod:`kejia_arm.bench.host_probe`): wake-up gaps of a pinned SCHED_FIFO sleeper on every CPU and a
pty round trip with zero work at the highest rate, against the same deadline; each rate's row
also has the host's steal time over its run (``host_steal_pct``, from /proc/stat).
``--save`` (the bench command's) writes the result with the command, machine and load average to
``benchmarks/results/hil/bench_hil.json``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from typing import Any

from kejia_arm.bench.host_probe import LINKS
from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import Progress
from kejia_arm.errors import ArmError, InputError

MAX_LOAD_PROCESSES = 16

#: plausible range of each number option (dest -> lowest, highest, unit), held by kejia_arm.cli
RANGES: dict[str, tuple[float, float, str]] = {
    "duration": (0.1, 3600, "s"),
    "load": (0, MAX_LOAD_PROCESSES, "CPU-bound processes"),
    "host_probe_duration": (0.1, 600, "s"),
}

DEFAULT_PROBE_S = 20.0
#: how the link ``--link`` chose (:data:`kejia_arm.bench.host_probe.LINKS`) carries each way
LINK_TEXT = {"split": "the master's bytes by socket, the drives' by pty", "pty": "pty both ways"}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rates", default="50,100,125,200,250", help="cycle rates to try, Hz, comma separated")
    p.add_argument("--duration", type=float, default=60.0, help="seconds per rate (default 60; shorter for dev)")
    p.add_argument("--bitrate", type=int, default=1_000_000, help="CAN bit rate, bit/s")
    p.add_argument("--keep-going", action="store_true", help="try every rate even after one missed deadlines")
    p.add_argument(
        "--load",
        type=int,
        default=0,
        metavar="N",
        help="start N CPU-bound processes beside the run (stopped after it; default 0)",
    )
    p.add_argument(
        "--no-host-probe",
        action="store_true",
        help="skip the host baseline (wake-up gaps and a pty round trip with no HIL work) run before the rates",
    )
    p.add_argument(
        "--host-probe-duration",
        type=float,
        default=DEFAULT_PROBE_S,
        metavar="S",
        help=f"seconds of the host baseline (default {DEFAULT_PROBE_S:g})",
    )
    p.add_argument(
        "--link",
        choices=LINKS,
        default="split",
        help="how the master reaches the simulated drives: split (default: the master's bytes by a Unix socket, "
        "as a USB adapter's write reaches the device; the drives' by the pty) or pty (both ways through the pty, "
        "each direction through the kernel's tty worker); the host probe's round trip takes the same link",
    )
    p.add_argument(
        "--trace-misses",
        metavar="FILE.json",
        help="stamp every cycle on both sides of the link and write, per rate, where the time of each missed "
        "deadline (and of the slowest cycles) went to FILE.json (a new file; kejia_arm.bench.miss_trace)",
    )
    p.add_argument(
        "--lockstep-cost",
        action="store_true",
        help="also run each rate's move in lock-step, back to back and paced at the rate (up to 10 s each), and "
        "print both CPU costs per cycle: the same cycles, so the difference is what idling between cycles costs",
    )


def _start_load(n: int) -> list[subprocess.Popen]:
    """N CPU-bound child processes (stopped by their pids in :func:`_stop_load`)."""
    return [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL) for _ in range(n)
    ]


def _stop_load(procs: list[subprocess.Popen]) -> None:
    for pr in procs:
        if pr.poll() is None:
            pr.terminate()
    for pr in procs:
        try:
            pr.wait(5)
        except subprocess.TimeoutExpired:
            pr.kill()
            pr.wait(5)


def run(args: argparse.Namespace) -> CommandOutput:
    try:
        rates = sorted(float(r) for r in args.rates.split(",") if r.strip())
    except ValueError:
        raise InputError(f"--rates: expected numbers, got {args.rates!r}") from None
    if not rates or not all(1 <= r <= 2000 for r in rates) or not args.duration > 0:
        raise InputError("--rates must be cycle rates in [1, 2000] Hz and --duration > 0")
    if len(rates) > 20 or len(set(rates)) != len(rates):
        raise InputError("--rates: at most 20 rates, each once")
    if not 0 <= args.load <= MAX_LOAD_PROCESSES:
        raise InputError(f"--load must be 0..{MAX_LOAD_PROCESSES} CPU-bound processes, got {args.load}")
    if args.trace_misses and os.path.exists(args.trace_misses):
        raise InputError(f"--trace-misses: {args.trace_misses} exists (not overwritten; give a new file)")
    from kejia_arm.commands.bench import machine_info

    command = (
        f"kejia-arm bench hil --rates {args.rates} --duration {args.duration:g} --bitrate {args.bitrate}"
        + (f" --load {args.load}" if args.load else "")
        + (" --lockstep-cost" if args.lockstep_cost else "")
        + (" --keep-going" if args.keep_going else "")
        + (" --no-host-probe" if args.no_host_probe else "")
        + (f" --link {args.link}" if args.link != "split" else "")
        + (f" --trace-misses {args.trace_misses}" if args.trace_misses else "")
        + (
            f" --host-probe-duration {args.host_probe_duration:g}"
            if not args.no_host_probe and args.host_probe_duration != DEFAULT_PROBE_S
            else ""
        )
    )
    loadavg_before = os.getloadavg()
    load_procs = _start_load(args.load)
    try:
        probe = None if args.no_host_probe else _host_probe(args.host_probe_duration, max(rates), args.link)
        rows, best = _run_rates(args, rates)
    finally:
        _stop_load(load_procs)
    loadavg_after = os.getloadavg()
    if args.trace_misses:
        _write_traces(args.trace_misses, rows, command, machine_info(), loadavg_before, loadavg_after)
    return _report(args, rows, best, command, machine_info(), loadavg_before, loadavg_after, probe)


def _host_probe(duration: float, rate_hz: float, link: str = "split") -> dict:
    """The host baseline (:mod:`kejia_arm.bench.host_probe`); a failure is reported, not raised."""
    from kejia_arm.bench.host_probe import run_probe

    bar = Progress(1, "host baseline")
    try:
        probe = run_probe(duration, rate_hz, link=link)
    except (OSError, RuntimeError, ValueError) as e:
        probe = {"duration_s": duration, "rate_hz": rate_hz, "error": str(e)}
    bar.update(1, "done")
    bar.close()
    return probe


def _run_rates(args: argparse.Namespace, rates: list[float]) -> tuple[list[dict], dict | None]:
    import numpy as np
    from pydrake.trajectories import PiecewisePolynomial

    from kejia_arm.bench.host_probe import read_cpu_ticks, steal_pct
    from kejia_arm.control.can.bus_load import require_within_bound
    from kejia_arm.control.can.canopen_drive import bus_load_of
    from kejia_arm.errors import RunInterrupted
    from kejia_arm.system.kinematics.dh import HOME_Q

    rows: list[dict] = []
    best = None
    bar = Progress(len(rates), "bench hil")
    for rate in rates:
        row: dict = {"rate_hz": rate}
        try:
            load = require_within_bound(bus_load_of(rate, args.bitrate, heartbeat_ms=50))
            row["bus_load"] = load.load
        except InputError as e:
            row.update(refused=str(e))
            rows.append(row)
            bar.update(1, f"{rate:g} Hz refused (bus load)")
            continue
        # a slow out-and-back move repeated over the duration (0.2 rad on every joint, 2 s per leg)
        n_legs = max(1, int(args.duration // 2))
        times = np.linspace(0.0, 2.0 * n_legs, n_legs + 1)
        amp = np.array([0.2, -0.2, -0.2, 0.2, -0.15, 0.15])
        knots = np.column_stack([HOME_Q + (amp if k % 2 else 0 * amp) for k in range(n_legs + 1)])
        traj = PiecewisePolynomial.CubicHermite(times, knots, np.zeros_like(knots))
        ticks0 = read_cpu_ticks()
        try:
            res, dp = _run_move(rate, traj, trace_s=args.duration if args.trace_misses else None, link=args.link)
        except ArmError as e:
            row.update(error=str(e), host_steal_pct=steal_pct(ticks0, read_cpu_ticks()))
            rows.append(row)
            bar.update(1, f"{rate:g} Hz failed")
            continue
        row["host_steal_pct"] = steal_pct(ticks0, read_cpu_ticks())
        st = res.stats
        interrupted = isinstance(res.fault, RunInterrupted)
        if args.lockstep_cost and not interrupted:
            try:
                row["lockstep_cost"] = _lockstep_cost(rate, traj, min(args.duration, LOCKSTEP_COST_S), args.link)
            except ArmError as e:
                row["lockstep_cost"] = {"error": str(e)}
                interrupted = isinstance(e, RunInterrupted)
        row.update({k: v for k, v in st.items() if not isinstance(v, list | dict)})
        row["completed"] = res.completed
        row["fault"] = str(res.fault) if res.fault else None
        row["master_cpu_ms_per_cycle"] = st.get("cpu_ms_per_cycle")
        row["drives_cpu_ms_per_sync"] = dp.summary.get("cpu_ms_per_sync")
        row["drives_sync_work_ms_mean"] = dp.summary.get("cycle_ms_mean")
        row["drives_sync_work_ms_max"] = dp.summary.get("cycle_ms_max")
        row["drives_window_expired"] = dp.summary.get("window_expired")
        row["drives_sched_fifo"] = dp.ready.get("sched_fifo")
        row["drives_cpu_latency_held"] = dp.ready.get("cpu_latency_held")
        row["can_log"] = res.can_log
        row["max_tracking_error_mrad"] = 1e3 * res.max_error
        if getattr(res, "miss_trace", None) is not None:
            from kejia_arm.bench.miss_trace import summary_lines

            row["miss_trace"] = res.miss_trace  # to the --trace-misses file (taken out of the row there)
            row["trace_text"] = summary_lines(rate, res.miss_trace)
        sustained = res.completed and res.fault is None and st.get("missed_deadlines", 1) == 0
        row["sustained"] = sustained
        rows.append(row)
        bar.update(1, f"{rate:g} Hz: {st.get('missed_deadlines')} missed")
        if interrupted:  # SIGINT / SIGTERM / SIGHUP end the benchmark, not one rate
            break
        if sustained:
            best = row
        elif not args.keep_going:
            break
    bar.close()
    return rows, best


def _run_move(
    rate: float,
    traj: object,
    *,
    lockstep: bool = False,
    paced: bool = False,
    trace_s: float | None = None,
    link: str = "split",
) -> tuple[Any, Any]:
    """The move through the CAN station at ``rate`` against a fresh drives process; (the run's result, the drives
    process, whose summary is read after it stopped). ``trace_s``: the run's length, its cycles stamped on both
    sides (``res.miss_trace``: :func:`kejia_arm.bench.miss_trace.analyse` of them)."""
    import tempfile

    from kejia_arm.control.can.cycle_trace import MASTER_MARKS, CycleTrace, load_trace
    from kejia_arm.control.can.supervision import SupervisionLimits

    tmp = tempfile.TemporaryDirectory(prefix="kejia-trace-") if trace_s is not None else None
    trace = CycleTrace(MASTER_MARKS, int(rate * (trace_s + 30.0))).hook_gc() if trace_s is not None else None
    extra = ["--trace", os.path.join(tmp.name, "drives.npz")] if tmp is not None else None
    try:
        res, dp = _run_move_with(rate, traj, lockstep, paced, trace, extra, link)
        if trace is not None and tmp is not None:
            trace.unhook_gc()
            from kejia_arm.bench.miss_trace import analyse

            path = os.path.join(tmp.name, "drives.npz")
            drives = load_trace(path) if os.path.exists(path) else None
            res.miss_trace = analyse(trace.arrays(), drives, 1.0 / rate, SupervisionLimits().deadline_fraction)
    finally:
        if trace is not None:
            trace.unhook_gc()
        if tmp is not None:
            tmp.cleanup()
    return res, dp


def _run_move_with(
    rate: float, traj: object, lockstep: bool, paced: bool, trace: Any, extra: list[str] | None, link: str
) -> tuple[Any, Any]:
    from kejia_arm.control.hil.hil_runner import DrivesProcess, hil_scenario, run_reference
    from kejia_arm.control.scenario import default_scenario
    from kejia_arm.system.kinematics.dh import HOME_Q

    with DrivesProcess(q0=HOME_Q, lockstep=lockstep, extra=extra) as dp:
        base = default_scenario()
        # a sampled controller needs bandwidth well below the rate: at most rate / 12.5 (4 Hz at 50 Hz)
        base.controller.bandwidth_hz = min(base.controller.bandwidth_hz, rate / 12.5)
        res = run_reference(
            hil_scenario(base, cycle_hz=rate, tty=dp.channel if link == "split" else dp.tty, heartbeat_ms=50),
            traj,
            HOME_Q,
            settle=0.0,
            log_dir="out/can/bench",
            lockstep=lockstep,
            paced=paced,
            trace=trace,
        )
    return res, dp


def _write_traces(path: str, rows: list[dict], command: str, machine: dict, before: Any, after: Any) -> None:
    """The per-rate miss breakdowns (taken out of the rows) to ``path``, as JSON."""
    import json

    traces = [
        {"rate_hz": r["rate_hz"], "host_steal_pct": r.get("host_steal_pct"), **r.pop("miss_trace")}
        for r in rows
        if "miss_trace" in r
    ]
    doc = {"command": command, "machine": machine, "loadavg_before": list(before), "loadavg_after": list(after)}
    with open(path, "x") as f:
        json.dump({**doc, "rates": traces}, f, indent=1)


#: the longest lock-step run of ``--lockstep-cost`` (s of the move): enough cycles for a stable per-cycle mean
LOCKSTEP_COST_S = 10.0


def _lockstep_cost(rate: float, traj: object, seconds: float, link: str = "split") -> dict:
    """CPU per cycle of both processes with the move run in lock-step, back to back and paced at ``rate``.

    Lock-step cycles are the same cycles whichever way they are started (``run_reference(paced=True)`` only
    starts them on the wall clock); back to back the loop never idles, paced it idles between cycles as in real
    time. Neither has SCHED_FIFO (lock-step never asks for it), so the two differ in the idling alone.
    """
    from pydrake.trajectories import PiecewisePolynomial

    from kejia_arm.errors import RunInterrupted

    assert isinstance(traj, PiecewisePolynomial)
    t0 = traj.start_time()
    legs = sum(1 for i in range(traj.get_number_of_segments()) if traj.end_time(i) <= t0 + seconds + 1e-9)
    part = traj.slice(0, max(1, legs))  # the move's first legs, up to ``seconds``
    out: dict = {"seconds": float(part.end_time() - part.start_time())}
    for paced in (False, True):
        res, dp = _run_move(rate, part, lockstep=True, paced=paced, link=link)
        if isinstance(res.fault, RunInterrupted):
            raise res.fault
        if res.fault is not None:
            raise ArmError(f"lock-step {'paced' if paced else 'back to back'} at {rate:g} Hz: {res.fault}")
        out["paced" if paced else "back_to_back"] = {
            "master_cpu_ms_per_cycle": res.stats.get("cpu_ms_per_cycle"),
            "drives_cpu_ms_per_sync": dp.summary.get("cpu_ms_per_sync"),
            "cycles": res.stats.get("cycles"),
        }
    return out


def _cost_line(c: dict) -> str:
    if "error" in c:
        return f"          lock-step cost: {c['error']}"
    b, p = c["back_to_back"], c["paced"]
    return (
        f"          lock-step CPU per cycle, master / drives: back to back {_ms(b['master_cpu_ms_per_cycle'], 2)} / "
        f"{_ms(b['drives_cpu_ms_per_sync'], 2)} ms, paced at the rate {_ms(p['master_cpu_ms_per_cycle'], 2)} / "
        f"{_ms(p['drives_cpu_ms_per_sync'], 2)} ms ({c['seconds']:g} s each; the same cycles: the difference "
        "is what idling between them costs)"
    )


def _compare_with_probe(rows: list[dict], probe: dict | None, duration: float) -> None:
    """Put ``probe_comparison`` in the row of the probe's rate: its misses against the probe's round trip. Only where
    the probe ran as long as the rate did and at its rate, without error (the figures are counts over a window)."""
    rt = (probe or {}).get("roundtrip") or {}
    if not probe or "error" in rt or "missed_deadlines" not in rt or probe.get("duration_s") != duration:
        return
    for r in rows:
        if r.get("rate_hz") == probe.get("rate_hz") and isinstance(r.get("missed_deadlines"), int):
            r["probe_comparison"] = {
                "probe_s": probe["duration_s"],
                "probe_rate_hz": probe["rate_hz"],
                "hil_missed": r["missed_deadlines"],
                "probe_missed": rt["missed_deadlines"],
                "hil_not_above_probe": r["missed_deadlines"] <= rt["missed_deadlines"],
            }


def _bound_line(r: dict) -> str:
    """The SYNC intervals of the log against the jitter bound (sync_schedule.jitter_bound), the safe end's apart."""
    text = (
        f"          SYNC intervals beyond period ± {_ms(r.get('sync_bound_ms'))} ms: {r['sync_outside_bound']} of "
        f"{r.get('sync_intervals')}"
    )
    if "safe_end_intervals" in r:
        text += (
            f"; the safe end's: {r['safe_end_outside_bound']} of {r['safe_end_intervals']} "
            f"({_ms(r.get('safe_end_interval_min_ms'))}–{_ms(r.get('safe_end_interval_max_ms'))} ms)"
        )
    return text


def _ms(v: object, prec: int = 3) -> str:
    return f"{v:.{prec}f}" if isinstance(v, int | float) else "?"


def _steal(r: dict) -> str:
    v = r.get("host_steal_pct")
    out = f"  (host steal {v:.2f} %)" if isinstance(v, int | float) else ""
    held = [r.get("cpu_latency_held"), r.get("drives_cpu_latency_held")]
    if any(h is False for h in held):  # a record from before the request existed has neither key
        out += "  (no CPU latency request: idle CPUs may halt between cycles)"
    return out


def _report(
    args: argparse.Namespace,
    rows: list[dict],
    best: dict | None,
    command: str,
    machine: dict,
    loadavg_before: tuple[float, float, float],
    loadavg_after: tuple[float, float, float],
    probe: dict | None = None,
) -> CommandOutput:
    from kejia_arm.bench.host_probe import describe

    _compare_with_probe(rows, probe, args.duration)
    lines = [
        f"HIL loop over slcan ({LINK_TEXT[args.link]}), {args.duration:g} s per rate, {args.bitrate / 1000:g} kbit/s; "
        f"load average {loadavg_before[0]:.2f} before, {loadavg_after[0]:.2f} after"
        + (f"; {args.load} CPU-bound process(es) started beside it by this benchmark" if args.load else ""),
    ]
    lines += describe(probe)
    for r in rows:
        if "refused" in r:
            lines.append(f"  {r['rate_hz']:6.0f} Hz  refused: {r['refused']}")
        elif "error" in r:
            lines.append(f"  {r['rate_hz']:6.0f} Hz  error: {r['error']}{_steal(r)}")
        else:
            lines.append(
                f"  {r['rate_hz']:6.0f} Hz  bus {100 * r['bus_load']:4.1f} %  missed deadlines "
                f"{r.get('missed_deadlines')}/{r.get('cycles')}  CPU per cycle: master "
                f"{_ms(r['master_cpu_ms_per_cycle'], 2)} ms, drives {_ms(r['drives_cpu_ms_per_sync'], 2)} ms  "
                + (
                    "sustained"
                    if r["sustained"]
                    else "NOT sustained" + (": " + r["fault"] if r["fault"] else "")
                )
                + _steal(r)
            )
            lines.append(
                f"          SYNC period on the bus (CAN log): mean {_ms(r.get('sync_period_mean_ms'))} ms, "
                f"deviation mean {_ms(r.get('sync_jitter_mean_ms'))} / p99 {_ms(r.get('sync_jitter_p99_ms'))} / "
                f"max {_ms(r.get('sync_jitter_max_ms'))} ms; loop wake-up jitter mean "
                f"{_ms(r.get('wakeup_jitter_mean_ms'))} / p99 {_ms(r.get('wakeup_jitter_p99_ms'))} / max "
                f"{_ms(r.get('wakeup_jitter_max_ms'))} ms; last answer p99 {_ms(r.get('answer_p99_ms'))} ms"
            )
            if "sync_outside_bound" in r:
                lines.append(_bound_line(r))
            if "probe_comparison" in r:
                c = r["probe_comparison"]
                lines.append(
                    f"          against the host probe ({c['probe_s']:g} s at {c['probe_rate_hz']:g} Hz): HIL missed "
                    f"{c['hil_missed']}, probe {c['probe_missed']}: "
                    + ("no more than the probe" if c["hil_not_above_probe"] else "MORE than the probe")
                )
            if "lockstep_cost" in r:
                lines.append(_cost_line(r["lockstep_cost"]))
            lines += r.get("trace_text", [])
    lines.append(
        f"highest sustained rate: {best['rate_hz']:g} Hz (SYNC deviation on the bus p99 "
        f"{_ms(best.get('sync_jitter_p99_ms'))} ms, max {_ms(best.get('sync_jitter_max_ms'))} ms)"
        if best
        else "no rate was sustained without a missed deadline"
    )
    data = {
        "command": command,
        "machine": machine,
        "loadavg_before": list(loadavg_before),
        "loadavg_after": list(loadavg_after),
        "load_processes": args.load,
        "duration_s": args.duration,
        "link": args.link,
        "rows": rows,
        "sustained_rate_hz": best["rate_hz"] if best else None,
        "host_probe": probe,
    }
    measured = [r for r in rows if "refused" not in r and "error" not in r]
    if not measured:  # every rate refused (bus load) or failed: nothing was benchmarked
        why = "; ".join(f"{r['rate_hz']:g} Hz: {r.get('refused') or r.get('error')}" for r in rows)
        return CommandOutput(data, "\n".join(lines), ok=False, reason=f"no rate was measured ({why})")
    return CommandOutput(data, "\n".join(lines))

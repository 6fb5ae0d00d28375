"""What this host allows a SCHED_FIFO loop, measured with no HIL work: the baseline of ``bench hil``.

Three measurements, run before the HIL rates (``run_probe``):

* wake-up gaps: one process per CPU, pinned to it, under SCHED_FIFO at the HIL loop's priority,
  sleeping a short fixed time in a loop; each wake-up's distance from the previous one, less the
  requested sleep, is a gap the loop could not have avoided (``gap_stats``);
* a round trip of the HIL's shape over the HIL's link: a parent writes a SYNC-sized slcan line every
  period, a child answers at once with 14 TPDO-sized lines, both SCHED_FIFO. With ``link="split"``
  (the HIL's default) the SYNC goes by a Unix socket pair and the answers by a pty (as
  ``kejia_arm.control.can.protocol_kejialink`` does), with ``"pty"`` both ways by the pty; a
  cycle misses as the HIL's does: its answer is not back within 80 % of the period after the write,
  or the cycle started more than a period late (``roundtrip_stats``);
* steal time: the ``steal`` column of the ``cpu`` line of /proc/stat, before and after, as a share
  of all the CPU time the line accounts over the window (``steal_pct``).

Each measurement runs in processes of its own (``python -m kejia_arm.bench.host_probe gaps|roundtrip``,
the round trip starting its ``echo`` child), so nothing in the benchmark's process changes scheduling.
Where the OS refuses SCHED_FIFO, memory locking or the affinity, the measurement still runs and
its ``notes`` say what was refused. Standard library only.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import socket
import subprocess
import sys
import time
import tty
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from kejia_arm.control.can.realtime import RealtimeSetup

NS = 1_000_000_000
#: gap thresholds besides the deadline window, ns
GAP_THRESHOLDS_NS = (1_000_000, 2_000_000)
#: the HIL's deadline: answers within this share of the period after the SYNC's write
DEADLINE_SHARE = 0.8
#: the reply the drives send a SYNC: 14 TPDOs (7 nodes x 2)
REPLY_FRAMES = 14
#: the links the round trip takes (the HIL's, ``bench hil --link``): the SYNC by a socket and the answers by a pty,
#: or both by the pty
LINKS = ("split", "pty")


# ------------------------------------------------------------------ accounting (pure)
def gap_stats(wakes_ns: Sequence[int], sleep_ns: int, window_ns: int) -> dict:
    """Gaps between consecutive wake-ups beyond the requested sleep: how many exceed 1 ms, 2 ms and
    the deadline window (strictly), the largest (ms; 0 with fewer than two wake-ups)."""
    over1 = over2 = overw = 0
    t1, t2 = GAP_THRESHOLDS_NS
    worst = 0
    for a, b in zip(wakes_ns, wakes_ns[1:], strict=False):
        g = b - a - sleep_ns
        if g > t1:
            over1 += 1
            if g > t2:
                over2 += 1
            if g > window_ns:
                overw += 1
        if g > worst:
            worst = g
    return {
        "wakeups": len(wakes_ns),
        "gaps_over_1ms": over1,
        "gaps_over_2ms": over2,
        "gaps_over_window": overw,
        "max_gap_ms": worst / 1e6,
    }


def merge_gap_stats(per_cpu: Sequence[dict]) -> dict:
    """The counts of several CPUs' ``gap_stats`` added up, the largest gap of all."""
    keys = ("wakeups", "gaps_over_1ms", "gaps_over_2ms", "gaps_over_window")
    out: dict = {k: sum(int(s[k]) for s in per_cpu) for k in keys}
    out["max_gap_ms"] = max((float(s["max_gap_ms"]) for s in per_cpu), default=0.0)
    return out


def roundtrip_stats(
    targets_ns: Sequence[int],
    starts_ns: Sequence[int],
    sent_ns: Sequence[int],
    answered_ns: Sequence[int | None],
    period_ns: int,
) -> dict:
    """Per cycle: when it was due, when it started, when its write returned, when its whole answer
    was read (None: never). A cycle misses its deadline if it started more than a period after it
    was due, or its answer was not read within 80 % of the period after the write (counted once)."""
    window = DEADLINE_SHARE * period_ns
    missed = late_start = late_answer = unanswered = 0
    rtts: list[int] = []
    for due, start, sent, got in zip(targets_ns, starts_ns, sent_ns, answered_ns, strict=True):
        late = start - due > period_ns
        late_start += late
        if got is None:
            unanswered += 1
            bad = True
        else:
            rtts.append(got - sent)
            bad = got - sent > window
            late_answer += bad
        missed += late or bad
    rtts.sort()
    return {
        "cycles": len(sent_ns),
        "missed_deadlines": missed,
        "late_starts": late_start,
        "late_answers": late_answer,
        "unanswered": unanswered,
        "rtt_median_ms": rtts[len(rtts) // 2] / 1e6 if rtts else None,
        "rtt_p99_ms": rtts[min(len(rtts) - 1, int(0.99 * len(rtts)))] / 1e6 if rtts else None,
        "max_rtt_ms": rtts[-1] / 1e6 if rtts else None,
    }


def cpu_ticks(stat_text: str) -> tuple[int, int] | None:
    """(steal, total) ticks of the aggregate ``cpu`` line of /proc/stat; total is user .. steal
    (guest time is already inside user and nice). None if there is no such line or no steal column."""
    for line in stat_text.splitlines():
        f = line.split()
        if f and f[0] == "cpu":
            try:
                vals = [int(x) for x in f[1:9]]
            except ValueError:
                return None
            return (vals[7], sum(vals)) if len(vals) == 8 else None
    return None


def steal_pct(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float | None:
    """Steal ticks between two ``cpu_ticks`` readings, in % of all the ticks between them."""
    if before is None or after is None or after[1] <= before[1]:
        return None
    return 100.0 * max(0, after[0] - before[0]) / (after[1] - before[1])


def read_cpu_ticks(path: str = "/proc/stat") -> tuple[int, int] | None:
    try:
        with open(path) as f:
            return cpu_ticks(f.read())
    except OSError:
        return None


# ------------------------------------------------------------------ the measuring processes
def _realtime(priority: int) -> tuple[RealtimeSetup, bool, list[str]]:
    """SCHED_FIFO at ``priority``, memory locked, collector off, as the HIL's processes do."""
    from kejia_arm.control.can.realtime import RealtimeSetup

    rt = RealtimeSetup(priority=priority)
    real_stderr = sys.stderr
    sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - the notes go into the JSON instead
    try:
        rt.enter()
    finally:
        sys.stderr.close()
        sys.stderr = real_stderr
    return rt, rt.fifo_active, list(rt.notes)


def _gaps_main(a: argparse.Namespace) -> dict:
    notes: list[str] = []
    pinned = True
    try:
        os.sched_setaffinity(0, {a.cpu})
    except (OSError, AttributeError) as e:
        pinned = False
        notes.append(f"pinning to CPU {a.cpu} refused ({getattr(e, 'strerror', None) or e})")
    rt, fifo, rt_notes = _realtime(a.priority)
    notes += rt_notes
    sleep_s = a.sleep_us / 1e6
    n_max = int(a.duration / sleep_s) + 10
    wakes = [0] * n_max
    now = time.monotonic_ns
    end = now() + int(a.duration * NS)
    n = 0
    t = now()
    while t < end and n < n_max:
        time.sleep(sleep_s)
        t = now()
        wakes[n] = t
        n += 1
    held = rt.cpu_latency_held
    rt.exit()
    out = gap_stats(wakes[:n], int(a.sleep_us * 1000), int(a.window_ms * 1e6))
    out.update(cpu=a.cpu, pinned=pinned, sched_fifo=fifo, cpu_latency_held=held, notes=notes)
    return out


def sync_line(k: int) -> bytes:
    """The slcan line of SYNC number k (COB-ID 0x080, one counter byte)."""
    return b"t0801%02X\r" % (k % 256)


def reply_lines(counter: bytes) -> bytes:
    """14 slcan lines of 7-byte TPDOs (0x181.. / 0x281..), the SYNC's counter as their first byte."""
    lines = [
        b"t%03X7%s000000000000\r" % (base + node, counter)
        for base in (0x180, 0x280)
        for node in range(1, REPLY_FRAMES // 2 + 1)
    ]
    return b"".join(lines)


REPLY_BYTES = len(reply_lines(b"00"))
SYNC_BYTES = len(sync_line(0))


def _echo_main(a: argparse.Namespace) -> dict:
    """The drives' side: answer every SYNC line read (from ``--rx-fd``, else the pty) at once, on the pty."""
    fd = a.fd
    rx = fd if a.rx_fd is None else a.rx_fd
    rt, fifo, notes = _realtime(a.priority)
    print(json.dumps({"ready": True}), flush=True)
    buf = bytearray()
    answered = 0
    while True:
        try:
            chunk = os.read(rx, 4096)
        except OSError:  # EIO: the other end is closed
            break
        if not chunk:
            break
        buf += chunk
        while len(buf) >= SYNC_BYTES:
            line, buf = bytes(buf[:SYNC_BYTES]), buf[SYNC_BYTES:]
            os.write(fd, reply_lines(line[5:7]))
            answered += 1
    rt.exit()
    return {"answered": answered, "sched_fifo": fifo, "notes": notes}


def _roundtrip_main(a: argparse.Namespace) -> dict:
    """The master's side: a SYNC line every period, its answer awaited until the deadline."""
    master, slave = os.openpty()
    tty.setraw(slave)
    tx, rx = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM) if a.link == "split" else (None, None)
    child = subprocess.Popen(
        [sys.executable, "-m", "kejia_arm.bench.host_probe", "echo", "--fd", str(master)]
        + (["--rx-fd", str(rx.fileno())] if rx is not None else [])
        + ["--priority", str(a.priority)],
        pass_fds=(master,) + ((rx.fileno(),) if rx is not None else ()),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    os.close(master)
    if rx is not None:
        rx.close()
    out_fd = tx.fileno() if tx is not None else slave
    try:
        assert child.stdout is not None
        ready = child.stdout.readline()
        if not ready.strip():
            raise RuntimeError(f"the echo process did not start: {child.stderr.read() if child.stderr else ''}".strip())
        rt, fifo, notes = _realtime(a.priority)
        period = int(NS / a.rate)
        window = int(DEADLINE_SHARE * period)
        n = max(1, int(a.duration * a.rate))
        targets = [0] * n
        starts = [0] * n
        sent = [0] * n
        answered: list[int | None] = [None] * n
        os.set_blocking(slave, False)
        now = time.monotonic_ns
        t0 = now() + 20_000_000
        buf = bytearray()
        got = 0  # replies read so far (the pty keeps them in order: reply j answers cycle j)

        def take(wait_ns: int) -> None:
            nonlocal buf, got
            r, _, _ = select.select([slave], [], [], max(0, wait_ns) / NS)
            if not r:
                return
            try:
                buf += os.read(slave, 65536)
            except BlockingIOError:
                return
            t = now()
            while len(buf) >= REPLY_BYTES and got < n:
                buf = buf[REPLY_BYTES:]
                answered[got] = t
                got += 1

        for k in range(n):
            due = t0 + k * period
            t = now()
            if due > t:
                time.sleep((due - t) / NS)
                t = now()
            targets[k], starts[k] = due, t
            os.write(out_fd, sync_line(k))
            sent[k] = now()
            deadline = sent[k] + window
            while got <= k:
                left = deadline - now()
                if left <= 0:
                    break
                take(left)
        end = now() + 200_000_000  # late answers of the last cycles, for the largest round trip
        while got < n and now() < end:
            take(end - now())
        held = rt.cpu_latency_held
        rt.exit()
    finally:
        os.close(slave)
        if tx is not None:
            tx.close()
        try:
            out_text, err_text = child.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            out_text, err_text = child.communicate()
    echo = json.loads(out_text.strip().splitlines()[-1]) if out_text.strip() else {}
    if not echo or "answered" not in echo:
        raise RuntimeError(f"the echo process ended without its report: {err_text.strip()[-300:]}")
    out = roundtrip_stats(targets, starts, sent, answered, period)
    out.update(
        rate_hz=a.rate,
        link=a.link,
        window_ms=window / 1e6,
        sched_fifo=fifo,
        cpu_latency_held=held,
        echo_sched_fifo=bool(echo.get("sched_fifo")),
        notes=notes + [f"echo: {x}" for x in echo.get("notes", [])],
    )
    return out


# ------------------------------------------------------------------ the probe, from the benchmark
def _child(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "kejia_arm.bench.host_probe", *args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _collect(p: subprocess.Popen, timeout: float, what: str) -> dict:
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        raise RuntimeError(f"{what}: no report after {timeout:g} s") from None
    lines = out.strip().splitlines()
    if p.returncode != 0 or not lines:
        tail = err.strip().splitlines()[-1:] or [f"exit {p.returncode}"]
        raise RuntimeError(f"{what}: {tail[0]}")
    return json.loads(lines[-1])


def run_probe(
    duration: float, rate_hz: float, priority: int | None = None, sleep_us: float = 300.0, link: str = "split"
) -> dict:
    """The baseline: wake-up gaps on every CPU this process may use and the round trip over ``link``
    (``split`` or ``pty``, see the module doc) at ``rate_hz``, at the same time for ``duration`` s, with the
    steal time over the window. A part that fails is reported as ``error`` in its place; the rest still stands."""
    if link not in LINKS:
        raise ValueError(f"link must be one of {', '.join(LINKS)}, got {link!r}")
    from kejia_arm.control.can.realtime import LOOP_PRIORITY

    prio = LOOP_PRIORITY if priority is None else priority
    window_ms = 1e3 * DEADLINE_SHARE / rate_hz
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except AttributeError:
        cpus = list(range(os.cpu_count() or 1))
    common = ["--duration", f"{duration!r}", "--priority", str(prio)]
    ticks0 = read_cpu_ticks()
    t0 = time.monotonic()
    gaps = [
        _child(["gaps", "--cpu", str(c), "--sleep-us", f"{sleep_us!r}", "--window-ms", f"{window_ms!r}", *common])
        for c in cpus
    ]
    rtp = _child(["roundtrip", "--rate", f"{rate_hz!r}", "--link", link, *common])
    limit = duration + 30.0
    result: dict = {
        "duration_s": duration,
        "priority": prio,
        "sleep_ms": sleep_us / 1e3,
        "window_ms": window_ms,
        "rate_hz": rate_hz,
        "link": link,
    }
    per_cpu = []
    errors = []
    for c, p in zip(cpus, gaps, strict=True):
        try:
            per_cpu.append(_collect(p, limit, f"wake-up probe on CPU {c}"))
        except (RuntimeError, ValueError) as e:
            errors.append(str(e))
    try:
        result["roundtrip"] = _collect(rtp, limit, f"{link} round trip")
    except (RuntimeError, ValueError) as e:
        result["roundtrip"] = {"error": str(e)}
    result["wall_s"] = time.monotonic() - t0
    result["host_steal_pct"] = steal_pct(ticks0, read_cpu_ticks())
    result["wakeup"] = dict(merge_gap_stats(per_cpu), per_cpu=per_cpu) if per_cpu else {}
    if errors:
        result["wakeup"]["error"] = "; ".join(errors)
    notes = sorted({n for s in per_cpu for n in s.get("notes", [])} | set(result["roundtrip"].get("notes", [])))
    result["notes"] = notes
    return result


# ------------------------------------------------------------------ in words
def _num(x: object, fmt: str = ".2f") -> str:
    return format(x, fmt) if isinstance(x, int | float) and not isinstance(x, bool) else "?"


def describe(probe: dict | None) -> list[str]:
    """The baseline in one or two lines of text (for the command's output and the docs' table); a
    record written by an older or a failed probe gives what it has."""
    if not probe:
        return []
    head = f"host baseline (no HIL work, {_num(probe.get('duration_s'), 'g')} s)"
    if "error" in probe:
        return [f"{head}: failed: {probe['error']}"]
    rt = probe.get("roundtrip") or {}
    wk = probe.get("wakeup") or {}
    win = _num(probe.get("window_ms"), "g")
    parts = []
    # results saved before the link was a choice went both ways by the pty
    what = {"split": "socket/pty round trip", "pty": "pty round trip"}.get(str(probe.get("link", "pty")), "round trip")
    if "error" in rt:
        parts.append(f"{what} failed: {rt['error']}")
    elif rt:
        parts.append(
            f"{_num(rt.get('rate_hz'), 'g')} Hz {what} missed {rt.get('missed_deadlines', '?')} / "
            f"{rt.get('cycles', '?')} deadlines ({win} ms), round trip p99 {_num(rt.get('rtt_p99_ms'))} ms, "
            f"max {_num(rt.get('max_rtt_ms'))} ms"
            + ("" if rt.get("sched_fifo") and rt.get("echo_sched_fifo") else " (not both under SCHED_FIFO)")
            + (" (no CPU latency request)" if rt.get("cpu_latency_held") is False else "")
        )
    if "wakeups" in wk:
        cpus = wk.get("per_cpu") or []
        parts.append(
            f"wake-up gaps beyond a {_num(probe.get('sleep_ms'), 'g')} ms sleep on {len(cpus)} CPU(s) "
            f"> 1 / 2 / {win} ms: {wk['gaps_over_1ms']} / {wk['gaps_over_2ms']} / {wk['gaps_over_window']} "
            f"(max {_num(wk.get('max_gap_ms'))} ms)"
            + ("" if cpus and all(c.get("sched_fifo") and c.get("pinned") for c in cpus) else " (not all pinned, FIFO)")
        )
    if wk.get("error"):
        parts.append(f"wake-up probe failed: {wk['error']}")
    parts.append(f"steal {_num(probe.get('host_steal_pct'))} % of CPU time")
    lines = [f"{head}: " + "; ".join(parts)]
    detail = [
        f"CPU {c.get('cpu')}: {c.get('gaps_over_1ms')} / {c.get('gaps_over_2ms')} / {c.get('gaps_over_window')} "
        f"(max {_num(c.get('max_gap_ms'))} ms)"
        for c in wk.get("per_cpu") or []
    ]
    notes = probe.get("notes") or []
    if detail or notes:
        lines.append(
            f"  per CPU, gaps > 1 / 2 / {win} ms: " + ", ".join(detail) + ("; " + "; ".join(notes) if notes else "")
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m kejia_arm.bench.host_probe", description=__doc__)
    sub = ap.add_subparsers(dest="part", required=True)
    g = sub.add_parser("gaps", help="wake-up gaps on one CPU")
    g.add_argument("--cpu", type=int, required=True)
    g.add_argument("--sleep-us", type=float, default=300.0)
    g.add_argument("--window-ms", type=float, default=3.2)
    r = sub.add_parser("roundtrip", help="the pty round trip (starts its echo process)")
    r.add_argument("--rate", type=float, default=250.0)
    r.add_argument("--link", choices=LINKS, default="split")
    e = sub.add_parser("echo", help="the answering end of the round trip (started by roundtrip)")
    e.add_argument("--fd", type=int, required=True, help="the pty's end the answers go to (and SYNCs come from)")
    e.add_argument("--rx-fd", type=int, default=None, help="where the SYNCs come from instead (a socket)")
    for p in (g, r):
        p.add_argument("--duration", type=float, default=1.0)
    for p in (g, r, e):
        p.add_argument("--priority", type=int, default=50)
    a = ap.parse_args(argv)
    out = {"gaps": _gaps_main, "roundtrip": _roundtrip_main, "echo": _echo_main}[a.part](a)
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How long a pty takes to hand a write to a waiting reader, with and without a CPU latency request.

One process writes an 8-byte stamp every 4 ms to the slave end of a pty (the host's side of an slcan adapter);
a child blocked in ``select`` on the master end reads it and records the time from the write to its wake-up.
Both run under SCHED_FIFO (where allowed). With ``--latency-request`` both hold a PM QoS request of 0 us
(``/dev/cpu_dma_latency``, as ``control/can/realtime.py`` does for the HIL), so idle CPUs poll instead of halting.

    .venv/bin/python benchmarks/pty_handoff.py --writes 5000 [--latency-request] [--socket]

Prints one line: median, p99 and largest hand-off (us) and how many took over 1 and 2 ms. ``--socket`` uses a
Unix socket pair instead of a pty (no kernel worker between the two ends). Standard library only.
"""

from __future__ import annotations

import argparse
import os
import pty
import select
import socket
import struct
import sys
import time
import tty


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--writes", type=int, default=5000)
    ap.add_argument("--period-ms", type=float, default=4.0)
    ap.add_argument("--latency-request", action="store_true")
    ap.add_argument("--socket", action="store_true")
    a = ap.parse_args(argv)
    if not (1 <= a.writes <= 10**7 and 0.1 <= a.period_ms <= 1000):
        ap.error("--writes in 1..1e7 and --period-ms in 0.1..1000")
    if a.socket:
        s1, s2 = socket.socketpair()
        w_fd, r_fd = s1.fileno(), s2.fileno()
    else:
        m, s = pty.openpty()
        tty.setraw(s)
        w_fd, r_fd = s, m
    held = None
    if a.latency_request:
        held = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
        os.write(held, (0).to_bytes(4, sys.byteorder, signed=True))
    pid = os.fork()
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(os.sched_get_priority_min(os.SCHED_FIFO)))
    except (OSError, AttributeError):
        pass
    if pid == 0:
        out: list[int] = []
        buf = b""
        while len(out) < a.writes:
            r, _, _ = select.select([r_fd], [], [], 2.0)
            if not r:
                break
            t = time.monotonic_ns()
            buf += os.read(r_fd, 4096)
            while len(buf) >= 8:
                out.append(t - struct.unpack("q", buf[:8])[0])
                buf = buf[8:]
        out.sort()
        n = len(out)
        kind = "socket pair" if a.socket else "pty"
        print(
            f"{kind}, latency request {'held' if held is not None else 'none'}: {n} hand-offs, median "
            f"{out[n // 2] / 1e3:.1f} us, p99 {out[min(n - 1, int(0.99 * n))] / 1e3:.1f} us, "
            f"max {out[-1] / 1e3:.1f} us,"
            f" over 1 ms {sum(x > 1_000_000 for x in out)}, over 2 ms {sum(x > 2_000_000 for x in out)}",
            flush=True,
        )
        os._exit(0)
    t0 = time.monotonic()
    for k in range(a.writes):
        dt = t0 + (k + 1) * a.period_ms / 1e3 - time.monotonic()
        if dt > 0:
            time.sleep(dt)
        os.write(w_fd, struct.pack("q", time.monotonic_ns()))
    os.waitpid(pid, 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())

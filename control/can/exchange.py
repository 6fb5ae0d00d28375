"""The master's side of the cyclic exchange: the RPDOs and the SYNC out, the TPDOs that answer it in.

:class:`PdoExchange` owns what the bus delivers between two SYNCs: the TPDOs decoded by their compiled
layouts (straight from the frame's bytes, not through canopen's ``PdoMap``), the EMCYs, the TPDOs of the
wrong length and each node's last heartbeat. During the set-up canopen's notifier thread reads the bus;
once the cycles run, the loop's own thread reads it (:meth:`PdoExchange.read_inline`), each frame where
it is needed: a TPDO decoded at once, every other frame handed to canopen.

Freshness: with a SYNC echo mapped, a TPDO counts for the SYNC whose counter it echoes; without one, for
the SYNC that went out before it came (the window between two SYNCs). An answer that is not the current
SYNC's is counted late, and what is known of its age is kept for the fault text.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import can

from kejia_arm.control.can.can_transport import RecordingBus
from kejia_arm.control.can.canopen_drive import ECHO, PdoPlan
from kejia_arm.control.can.pdo_codec import PdoLayout
from kejia_arm.control.can.supervision import SYNC_COUNTER_OVERFLOW, LoopStats
from kejia_arm.errors import TransportError

#: One node's TPDO key: (node id, TPDO number).
TpdoKey = tuple[int, int]


class PdoExchange:
    """The RPDO + SYNC writes and the TPDO, EMCY and heartbeat reads of one master.

    ``plan``: the PDO maps; ``stats``: where late and missing frames and answer times are counted;
    ``deadline_fraction`` and ``lockstep`` word the late answers' text.
    """

    def __init__(self, plan: PdoPlan, stats: LoopStats, *, period: float, deadline_fraction: float, lockstep: bool):
        self.plan = plan
        self.stats = stats
        self.period = period
        self.deadline_fraction = deadline_fraction
        self.lockstep = lockstep
        self.bus: RecordingBus | None = None
        self.network: Any = None
        #: the TPDO that carries the statusword (the safe-state checks read it)
        self.sw_tpdo = next(k for k, m in plan.tpdo.items() if any(name == "Statusword" for name, _ in m))
        self.cv = threading.Condition()
        self.rx: dict[TpdoKey, tuple[int, dict[str, int], float]] = {}  # key -> (SYNC it counts for, values, t)
        self.bad_length: list[tuple[int, int, int]] = []
        self.emcy: list[tuple[int, int, int]] = []
        #: error frames received (their identifiers: the error classes) since the supervision last looked
        self.error_frames: list[int] = []
        self.last_hb: dict[int, float] = {}  # node -> monotonic time of its last heartbeat
        self.last_hb_cycle: dict[int, int] = {}  # node -> the cycle its last heartbeat came in
        self.cycle_now = 0
        self.sync_counter = 0  # 1..SYNC_COUNTER_OVERFLOW, on the bus only when ``with_counter``
        self.with_counter = False  # every drive's 0x1019 was written: the SYNC carries its counter byte
        self.t_sync = 0.0  # monotonic time of the last SYNC's write
        self.sync_t: dict[int, tuple[int, float]] = {}  # SYNC counter -> (cycle, monotonic time of its write)
        self.window_open = False  # between this cycle's SYNC and the next: TPDOs count for it (timing freshness)
        self.inline_rx = False
        self.tpdo_lay: dict[TpdoKey, PdoLayout] = {}
        self.tpdo_of_cob: dict[int, TpdoKey] = {}  # TPDO COB-ID -> (node, TPDO number)
        self.late_info: dict[int, str] = {}  # node -> what was last seen of its answers, for the fault text
        self.late_sw: dict[int, tuple[int, int]] = {}  # node -> (cycle received, statusword), fresh or late

    # ------------------------------------------------------------------ receive callbacks
    def listen(self, n: int, node: Any, layouts: dict[int, PdoLayout]) -> None:
        """Receive node ``n``'s TPDOs (by ``layouts``, TPDO number -> layout), heartbeats and EMCYs here."""
        self.last_hb[n] = time.monotonic()
        self.last_hb_cycle[n] = 0
        node.nmt.add_heartbeat_callback(lambda state, n=n: self.on_heartbeat(n))
        node.emcy.add_callback(lambda e, n=n: self.on_emcy(n, e))
        for k, lay in layouts.items():
            self.tpdo_lay[(n, k)] = lay
            try:
                self.network.unsubscribe(lay.cob_id, node.tpdo[k].on_message)
            except (KeyError, ValueError):
                pass  # canopen had not subscribed it
            self.network.subscribe(lay.cob_id, lambda _id, data, _ts, n=n, k=k: self.on_tpdo(n, k, data))
            self.tpdo_of_cob[lay.cob_id] = (n, k)

    def on_tpdo(self, n: int, k: int, data: bytes | bytearray, t: float | None = None) -> None:
        """A TPDO of node ``n`` (``t``: when it was read, monotonic s; now if not given)."""
        if t is None:
            t = time.monotonic()
        lay = self.tpdo_lay[(n, k)]
        with self.cv:
            if len(data) != lay.size:
                self.bad_length.append((n, k, len(data)))
            else:
                vals = dict(zip(lay.names, lay.unpack(data), strict=True))
                if self.plan.echo:
                    echo = vals[ECHO]
                else:  # freshness by timing: it counts for the cycle whose SYNC went out before it came
                    echo = self.sync_counter if self.window_open else -1
                self.rx[(n, k)] = (echo, vals, t)
            if not self.inline_rx:  # inline, nobody waits on the condition: the loop read the frame itself
                self.cv.notify_all()

    def on_heartbeat(self, n: int) -> None:
        self.last_hb[n] = time.monotonic()
        self.last_hb_cycle[n] = self.cycle_now

    def on_emcy(self, n: int, e: Any) -> None:
        with self.cv:
            self.emcy.append((n, int(e.code), int(e.register)))
            self.cv.notify_all()

    def take_frame_faults(self) -> tuple[list[tuple[int, int, int]], list[tuple[int, int, int]]]:
        """The EMCYs (node, code, register) and wrong-length TPDOs (node, TPDO, bytes) since the last look."""
        with self.cv:
            emcy, self.emcy = self.emcy, []
            bad_len, self.bad_length = self.bad_length, []
        return emcy, bad_len

    # ------------------------------------------------------------------ reading the bus
    def read_inline(self) -> None:
        """Stop the notifier thread: from now on the loop reads the bus itself (:meth:`pump`).

        Every frame would otherwise go through a second thread and the interpreter lock twice (read there,
        handed to the loop by a condition variable); read in the loop, a TPDO is decoded as it arrives.
        """
        notifier = getattr(self.network, "notifier", None)
        if notifier is not None:
            notifier.stop(1.0)
        self.inline_rx = True

    @contextlib.contextmanager
    def notifier_for_sdo(self) -> Iterator[None]:
        """An SDO exchange during the cycles (its answer is awaited by canopen): a notifier thread reads the
        bus meanwhile, and is stopped again after."""
        if not self.inline_rx or self.bus is None:
            yield
            return
        notifier = can.Notifier(self.bus, self.network.listeners, 0.02)
        try:
            yield
        finally:
            notifier.stop(1.0)

    def pump(self, timeout: float) -> bool:
        """Read the frames waiting (up to ``timeout`` s for the first) and dispatch them; False when none came."""
        bus = self.bus
        if bus is None or bus.error is not None:
            if timeout > 0:
                time.sleep(min(timeout, 0.01))
            return False
        t_wall, items = bus.recv_frames(max(0.0, timeout))
        t_read = time.monotonic()
        data: bytes | bytearray
        for it in items:
            if isinstance(it, tuple):  # a standard data frame, as (COB-ID, data)
                cob, data = it
            elif it.is_error_frame:  # the adapter reports a bus error: the master's supervision takes it
                self.error_frames.append(int(it.arbitration_id))
                continue
            elif it.is_remote_frame:
                continue
            else:
                cob, data = it.arbitration_id, it.data
            nk = self.tpdo_of_cob.get(cob)
            if nk is not None:
                self.on_tpdo(nk[0], nk[1], data, t_read)
                continue
            try:  # heartbeats, EMCY, SDO: canopen's own handling, as its notifier thread would do it
                self.network.notify(cob, data, t_wall)
            except Exception as e:  # noqa: BLE001 - a failing handler is a failure of the receive side
                if bus.error is None:
                    bus.error = TransportError(f"CAN receive handling failed: {type(e).__name__}: {e}")
        return bool(items)

    def drain(self) -> None:
        """Dispatch everything that has come since the last look (inline reading), without waiting."""
        if self.inline_rx:
            for _ in range(10_000):  # bounded: a bus flooding faster than this is read on the next cycle
                if not self.pump(0.0):
                    break

    def wait_until(self, done: Callable[[], bool], t_end: float) -> None:
        """Until ``done()`` (evaluated with ``cv`` held) or ``t_end``: frames read here (inline) or by the
        notifier thread (during the set-up)."""
        while True:
            with self.cv:
                if done():
                    return
                remaining = t_end - time.monotonic()
                if remaining <= 0:
                    return
                if not self.inline_rx:
                    self.cv.wait(remaining)
                    continue
            self.pump(remaining)

    # ------------------------------------------------------------------ the SYNC and its answers
    def next_sync(self) -> bytes:
        """Advance the SYNC counter; the SYNC's data (its counter byte, or none unless every drive expects it)."""
        self.sync_counter = self.sync_counter % SYNC_COUNTER_OVERFLOW + 1
        return bytes([self.sync_counter]) if self.with_counter else b""

    def close_window(self, cycle: int | None = None) -> None:
        """Before a SYNC's write: what is in the buffer is not its answer (noted late when ``cycle`` is given)."""
        with self.cv:
            if cycle is not None:
                self.note_late(cycle)
            self.rx.clear()
            self.window_open = False

    def open_window(self) -> None:
        with self.cv:
            self.window_open = True

    def send_cycle(self, cycle: int, frames: list[tuple[int, bytes]]) -> None:
        """Every node's RPDO (``frames``), then the SYNC, in one write (one serial write on the slcan path)."""
        frames.append((0x80, self.next_sync()))
        self.close_window(cycle)
        assert self.bus is not None
        self.bus.send_frames(frames)
        self.t_sync = time.monotonic()
        self.sync_t[self.sync_counter] = (cycle, self.t_sync)
        self.open_window()

    def note_late(self, cycle: int) -> None:
        """Answers in the buffer that are not this cycle's (called with ``cv`` held): late, with by how much."""
        for (n, k), (echo, vals, t) in self.rx.items():
            if echo == self.sync_counter:
                continue
            self.stats.late_frames += 1
            if k == self.sw_tpdo:  # a late answer still tells the drive's state (safe-state check only)
                self.late_sw[n] = (cycle, vals["Statusword"])
            seen = self.sync_t.get(echo)
            if not self.plan.echo:
                self.late_info[n] = f"TPDO{k} came after its SYNC's window (no SYNC echo mapped: age unknown)"
                continue
            if seen is None:
                self.late_info[n] = f"TPDO{k} answered SYNC {echo}, which this master did not send recently"
                continue
            c, t_sync = seen
            window = self.deadline_fraction * self.period
            self.late_info[n] = (
                f"TPDO{k} answering SYNC {echo} (cycle {c}) came {1e3 * (t - t_sync):.1f} ms after it"
                + (
                    ""
                    if self.lockstep
                    else f", {1e3 * (t - t_sync - window):.1f} ms past the {1e3 * window:.1f} ms window"
                )
            )

    def collect(self, want: set[TpdoKey], wait: float) -> tuple[dict[TpdoKey, dict[str, int]], float | None]:
        """This SYNC's answers, waited for until ``wait`` s after the SYNC (or until all of ``want`` are in, or
        an EMCY or a malformed TPDO came); returns them and the time from the SYNC to the last of them."""
        counter = self.sync_counter

        def done() -> bool:
            fresh = {key for key, (echo, _, _) in self.rx.items() if echo == counter}
            return want <= fresh or bool(self.bad_length or self.emcy)

        self.wait_until(done, self.t_sync + wait)
        with self.cv:
            got = {key: vals for key, (echo, vals, _) in self.rx.items() if echo == counter}
            t_last = max((t for echo, _, t in self.rx.values() if echo == counter), default=None)
            self.note_late(self.cycle_now)
            self.rx.clear()  # what comes from now on until the next SYNC is late
        return got, (t_last - self.t_sync if t_last is not None else None)

    def fresh_statuswords(self) -> dict[int, int]:
        """Node -> statusword of the TPDOs in the buffer that answer the current SYNC (called with ``cv`` held)."""
        return {
            n: vals["Statusword"]
            for (n, k), (echo, vals, _) in self.rx.items()
            if k == self.sw_tpdo and echo == self.sync_counter
        }

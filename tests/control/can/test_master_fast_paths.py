"""The master's cyclic fast paths against the library code they stand in for.

- :class:`FastASCWriter` writes the very lines python-can's ``ASCWriter`` writes (seeded random frames of
  every kind: standard / extended, data / remote, DLC 0..8, Rx / Tx, error frames, CAN FD);
- the slcan bus's ``recv_frames`` (every waiting line in one read, standard data frames parsed directly)
  gives the frames python-can's own slcan parser gives for the same bytes, acknowledgements and bell
  (error) replies mixed in, lines split across reads.
"""

from __future__ import annotations

import os
import pty
import random
import select
import time
import tty
from pathlib import Path

import can
import pytest

from kejia_arm.control.can.can_transport import FastASCWriter, _slcan_class


def _random_frames(rng: random.Random, n: int) -> list[can.Message]:
    out = []
    t = 1_766_000_000.0 + rng.random()
    for _ in range(n):
        t += rng.choice([0.0, 1e-6, rng.random() * 1e-3, rng.random() * 0.05])
        kind = rng.random()
        ext = rng.random() < 0.2
        cid = rng.randrange(1 << 29) if ext else rng.randrange(1 << 11)
        dlc = rng.randrange(9)
        if kind < 0.03:
            m = can.Message(timestamp=t, is_error_frame=True, channel=rng.choice([0, 1]))
        elif kind < 0.06:
            m = can.Message(
                timestamp=t,
                arbitration_id=cid,
                is_extended_id=ext,
                is_fd=True,
                bitrate_switch=rng.random() < 0.5,
                data=bytes(rng.randrange(256) for _ in range(rng.choice([12, 16, 24, 64]))),
                channel=1,
            )
        elif kind < 0.15:
            m = can.Message(
                timestamp=t, arbitration_id=cid, is_extended_id=ext, is_remote_frame=True, dlc=dlc, channel=1
            )
        else:
            m = can.Message(
                timestamp=t,
                arbitration_id=cid,
                is_extended_id=ext,
                data=bytes(rng.randrange(256) for _ in range(dlc)),
                channel=rng.choice([0, 1, 3]),
            )
        m.is_rx = rng.random() < 0.6
        out.append(m)
    return out


@pytest.mark.parametrize(("seed", "background"), [(1, False), (2, True), (3, True)])
def test_fast_asc_writer_writes_python_cans_lines(tmp_path: Path, seed: int, background: bool) -> None:
    frames = _random_frames(random.Random(seed), 3000)
    ref, fast = tmp_path / "ref.asc", tmp_path / "fast.asc"
    # background: the writer thread writes every 1 ms while frames come, interleaved with the slow path
    w_ref, w_fast = can.ASCWriter(str(ref)), FastASCWriter(str(fast), background=background, interval=0.001)
    for k, m in enumerate(frames):
        w_ref.on_message_received(m)
        w_fast.on_message_received(m)
        if background and k % 500 == 0:
            time.sleep(0.005)
    w_ref.stop()
    w_fast.stop()
    a, b = ref.read_text().splitlines(), fast.read_text().splitlines()
    # line 0: the file's creation date (datetime.now(), may differ by a second); everything else is equal
    assert a[0].startswith("date ") and b[0].startswith("date ")
    assert len(a) == len(b) == 3000 + 6
    assert a[1:] == b[1:]
    # and python-can reads the fast file back to the same frames
    back = list(can.ASCReader(str(fast)))
    assert len(back) == 3000
    for m, r in zip(frames, back, strict=True):
        assert r.is_error_frame == m.is_error_frame
        if not m.is_error_frame:
            assert (r.arbitration_id, r.is_extended_id, r.is_remote_frame) == (
                m.arbitration_id,
                m.is_extended_id,
                m.is_remote_frame,
            )
            assert bytes(r.data) == (b"" if m.is_remote_frame else bytes(m.data))


def _slcan_line(m: can.Message) -> bytes:
    if m.is_remote_frame:
        head = f"R{m.arbitration_id:08X}" if m.is_extended_id else f"r{m.arbitration_id:03X}"
        return f"{head}{m.dlc}\r".encode()
    head = f"T{m.arbitration_id:08X}" if m.is_extended_id else f"t{m.arbitration_id:03X}"
    return f"{head}{m.dlc}{bytes(m.data).hex().upper()}\r".encode()


class _Pty:
    """A pty pair: the bus opens the slave's path; the test writes the adapter's bytes to the master."""

    def __init__(self) -> None:
        self.master, self.slave = pty.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


def _open(path: str, fast: bool) -> can.BusABC:
    from can.interfaces.slcan import slcanBus

    cls = _slcan_class() if fast else slcanBus
    return cls(channel=path, bitrate=1_000_000, sleep_after_open=0.0)


@pytest.mark.parametrize("seed", [11, 12])
def test_recv_frames_parses_as_python_can_does(seed: int) -> None:
    rng = random.Random(seed)
    frames = [m for m in _random_frames(rng, 1500) if not (m.is_error_frame or m.is_fd)]
    stream = b""
    for m in frames:
        stream += _slcan_line(m)
        r = rng.random()
        if r < 0.2:
            stream += rng.choice([b"z\r", b"Z\r"])  # transmit acknowledgements
        elif r < 0.23:
            stream += b"\a"  # the adapter's error reply
    # python-can's own parser, one frame per recv(), over the same bytes
    p_ref, p_fast = _Pty(), _Pty()
    try:
        ref = _open(p_ref.path, fast=False)
        fast = _open(p_fast.path, fast=True)
        for p in (p_ref, p_fast):  # the bus's opening commands: read off and dropped
            os.read(p.master, 4096)
        got_ref: list[can.Message] = []
        got_fast: list[tuple[int, bytes] | can.Message] = []
        # the bytes in chunks cut anywhere (a line split across reads), each chunk read before the next
        i = 0
        while i < len(stream):
            j = min(len(stream), i + rng.choice([1, 7, 40, 300, 2000]))
            chunk = stream[i:j]
            os.write(p_ref.master, chunk)
            os.write(p_fast.master, chunk)
            i = j
            while (m := ref.recv(0.02)) is not None:
                got_ref.append(m)
            while batch := fast.recv_frames(0.02)[1]:
                got_fast.extend(batch)
        ref.shutdown()
        fast.shutdown()
    finally:
        p_ref.close()
        p_fast.close()
    assert len(got_ref) == len(frames)

    def key(m: can.Message) -> tuple[object, ...]:
        return (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc, bytes(m.data), m.is_fd)

    def fast_key(it: tuple[int, bytes] | can.Message) -> tuple[object, ...]:  # a pair is a standard data frame
        return key(it) if isinstance(it, can.Message) else (it[0], False, False, len(it[1]), it[1], False)

    assert [fast_key(it) for it in got_fast] == [key(m) for m in got_ref]


def _random_pairs(rng: random.Random, n: int) -> list[tuple[int, bytes]]:
    return [(rng.randrange(1 << 11), bytes(rng.randrange(256) for _ in range(rng.randrange(9)))) for _ in range(n)]


@pytest.mark.parametrize(("seed", "background"), [(21, False), (22, True)])
def test_log_frames_writes_the_lines_of_one_message_each(tmp_path: Path, seed: int, background: bool) -> None:
    """The batch entry (COB-ID, data pairs at one time) writes what python-can's writer writes for the same
    frames one ``can.Message`` at a time, the header included when a batch is the file's first entry."""
    rng = random.Random(seed)
    ref, fast = tmp_path / "ref.asc", tmp_path / "fast.asc"
    w_ref, w_fast = can.ASCWriter(str(ref)), FastASCWriter(str(fast), background=background, interval=0.001)
    t = 1_766_000_000.0 + rng.random()
    n = 0
    for _ in range(600):
        t += rng.choice([0.0, 1e-6, rng.random() * 1e-3, rng.random() * 0.05])
        pairs = _random_pairs(rng, rng.randrange(1, 16))
        rx = rng.random() < 0.5
        for cob, d in pairs:
            w_ref.on_message_received(
                can.Message(timestamp=t, arbitration_id=cob, data=d, is_extended_id=False, is_rx=rx, channel=1)
            )
        w_fast.log_frames(t, pairs, rx, channel=1)
        n += len(pairs)
    w_ref.stop()
    w_fast.stop()
    a, b = ref.read_text().splitlines(), fast.read_text().splitlines()
    assert a[0].startswith("date ") and b[0].startswith("date ")
    assert len(a) == len(b) == n + 6
    assert a[1:] == b[1:]


def test_send_frames_writes_python_cans_slcan_lines() -> None:
    """A batch of (COB-ID, data) pairs goes out as the bytes python-can's ``send`` writes for each frame, in
    order, in one write; a pair that is no classic standard frame is refused before anything is written."""
    rng = random.Random(31)
    p_ref, p_fast = _Pty(), _Pty()
    try:
        ref = _open(p_ref.path, fast=False)
        fast = _open(p_fast.path, fast=True)
        for p in (p_ref, p_fast):
            os.read(p.master, 4096)
        for _ in range(200):
            pairs = _random_pairs(rng, rng.randrange(1, 9))
            for cob, d in pairs:
                ref.send(can.Message(arbitration_id=cob, data=d, is_extended_id=False))
            fast.send_frames(pairs)
            want = b"".join(_slcan_line(can.Message(arbitration_id=c, data=d, is_extended_id=False)) for c, d in pairs)
            got_ref = got_fast = b""
            while len(got_ref) < len(want):
                got_ref += os.read(p_ref.master, 4096)
            while len(got_fast) < len(want):
                got_fast += os.read(p_fast.master, 4096)
            assert got_fast == got_ref == want
        for bad in ([(0x800, b"")], [(0x181, bytes(9))], [(0x181, b"\x01"), (-1, b"")]):
            with pytest.raises(ValueError, match="11-bit identifier"):
                fast.send_frames(bad)
        ready, _, _ = select.select([p_fast.master], [], [], 0.05)
        assert not ready  # nothing of a refused batch went out
        ref.shutdown()
        fast.shutdown()
    finally:
        p_ref.close()
        p_fast.close()


def test_recording_bus_recv_frames_keeps_bus_order_in_items_and_log(tmp_path: Path) -> None:
    """Through the recording bus: standard data frames come as pairs and every other frame as its message, in
    the order of the bytes, and the ``.asc`` log lists them in that order (python-can reads it back)."""
    from kejia_arm.control.can.can_transport import RecordingBus

    rng = random.Random(41)
    frames = [m for m in _random_frames(rng, 800) if not (m.is_error_frame or m.is_fd)]
    stream = b"".join(_slcan_line(m) + (b"z\r" if rng.random() < 0.3 else b"") for m in frames)
    p = _Pty()
    log = tmp_path / "bus.asc"
    try:
        bus = RecordingBus(_open(p.path, fast=True), log)
        os.read(p.master, 4096)
        items: list[object] = []
        i = 0
        while i < len(stream):
            j = min(len(stream), i + rng.choice([5, 60, 700]))
            os.write(p.master, stream[i:j])
            i = j
            while True:
                _, batch = bus.recv_frames(0.02)
                if not batch:
                    break
                items.extend(batch)
        assert bus.received == len(frames)
        bus.shutdown()
    finally:
        p.close()

    def key(m: can.Message) -> tuple[object, ...]:
        return (m.arbitration_id, m.is_extended_id, m.is_remote_frame, bytes(m.data) if not m.is_remote_frame else b"")

    got = [
        (it[0], False, False, it[1]) if isinstance(it, tuple) else key(it)  # type: ignore[arg-type]
        for it in items
    ]
    assert got == [key(m) for m in frames]
    assert all(
        isinstance(it, tuple) == (not m.is_extended_id and not m.is_remote_frame)
        for it, m in zip(items, frames, strict=True)
    )
    assert [key(m) for m in can.ASCReader(str(log))] == [key(m) for m in frames]


class _FakeClock:
    """``time.monotonic`` / ``time.sleep`` of the master's module, on a clock the test moves."""

    def __init__(self) -> None:
        self.now = 1000.0

    def monotonic(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += max(0.0, s)


@pytest.mark.parametrize("seed", range(4))
def test_pacing_restarts_the_schedule_after_a_stall_instead_of_bursting(monkeypatch, seed: int) -> None:
    """The loop's pacing on a fake clock (no scheduler involved): cycles start one period apart; a cycle held up
    by more than a period is one overrun, and the cycles after it start one period apart from it again (no
    back-to-back catch-up); a hold-up under a period is absorbed by the next sleep and not counted."""
    import types

    from kejia_arm.control.can import master as cm
    from kejia_arm.control.can import sync_schedule

    clock = _FakeClock()
    monkeypatch.setattr(sync_schedule.time, "monotonic", clock.monotonic)
    monkeypatch.setattr(sync_schedule.time, "sleep", clock.sleep)
    rng = random.Random(seed)
    period = rng.choice([0.004, 0.01, 0.02])
    hw = types.SimpleNamespace(
        realtime=True, schedule=sync_schedule.SyncSchedule(period), stats=types.SimpleNamespace(overruns=0)
    )
    pace = cm.CanMaster._pace
    starts: list[float] = []
    anchor: tuple[int, float] | None = None  # the spec: cycle k is due at anchor time + (k - anchor cycle) x period
    stalls = 0
    for k in range(3000):
        r = rng.random()
        if r < 0.01:
            clock.now += rng.uniform(1.0, 6.0) * period  # a stall
        elif r < 0.05:
            clock.now += rng.uniform(0.0, 0.5) * period  # a short hold-up
        arrival = clock.now
        start = pace(hw, k * period)
        if anchor is None:
            anchor = (k, start)
        due = anchor[1] + (k - anchor[0]) * period
        late = arrival - due
        assert hw._overran_now == (late > period)
        if late > period:
            stalls += 1
            assert start == arrival
            anchor = (k, start)  # the schedule starts again from this cycle
        else:
            assert start == pytest.approx(max(arrival, due), abs=1e-9)
        starts.append(start)
        clock.now += rng.uniform(0.1, 0.7) * period  # the cycle's work
    assert hw.stats.overruns == stalls > 0
    assert list(hw.schedule.due) == [k * period for k in range(3000)]  # each cycle's due time noted, in order
    # never a burst: after an overrun the next cycle still waits its full period
    over = [k for k in range(1, len(starts)) if starts[k] - starts[k - 1] > 2 * period]
    assert over and all(starts[k + 1] - starts[k] >= period - 1e-9 for k in over if k + 1 < len(starts))

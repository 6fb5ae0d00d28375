"""A Lawicel (slcan) serial CAN adapter, emulated on a pseudo-terminal.

The simulated drives process has no CAN controller and these machines have no vcan; so
it plays the adapter: :class:`SlcanAdapterBus` opens a pty pair, publishes the slave's path
(``/dev/pts/N``), and is the drives' CAN bus. The controller opens that path with
python-can's ``slcan`` interface exactly as it would open a USB adapter.

It also listens on a Unix stream socket (in a folder of its own under the temporary directory) and
takes the host's bytes from it as from the pty: :attr:`SlcanAdapterBus.link_url` is the
``kejialink://`` URL (``kejia_arm.control.can.protocol_kejialink``) whose port reads the pty and
writes to that socket, so the host's lines reach the adapter inside the host's ``write`` (as a USB
adapter's do) instead of through the pty's kernel worker; the adapter's lines reach the host through
the pty either way.

Host -> adapter (ASCII lines ending in CR, the Lawicel command set the python-can client uses)::

    S0..S8      set bit rate (10k..1M)     -> CR
    O / L / C   open / listen-only / close -> CR
    V / v / N   versions, serial number    -> "V1013" CR ...
    F           status flags               -> "F00" CR
    tiiildd..   standard frame (also T extended, r/R remote) -> "z" CR (or BELL if closed)

Adapter -> host: every frame from the bus as ``tiiildd..`` CR. Unknown commands answer BELL.

One thread reads the host's bytes and answers them. Frames go to the bus's receive queue (python-can's
``recv``, i.e. canopen's Notifier thread), except those whose COB-ID a consumer registered with
:meth:`SlcanAdapterBus.fast_path` (the cyclic PDOs and SYNC of the simulated drives): these are handed
to the consumer's handler right in the reading thread, in the order of the byte stream. What the
reading thread and the handler send while one read of the host's bytes is processed (the ``z``
acknowledgements, a cycle's answers) is written to the pty in one go, directly when nothing is
waiting in the writer thread's queue and the pty takes it, else through that queue.
"""

from __future__ import annotations

import binascii
import os
import pty
import queue
import select
import shutil
import socket
import sys
import tempfile
import threading
import time
import tty
from collections.abc import Callable, Container

import can
import numpy as np

from kejia_arm.errors import TransportError

OK, ERROR = b"\r", b"\a"
BITRATE_CODES = {
    b"S0": 10_000,
    b"S1": 20_000,
    b"S2": 50_000,
    b"S3": 100_000,
    b"S4": 125_000,
    b"S5": 250_000,
    b"S6": 500_000,
    b"S7": 800_000,
    b"S8": 1_000_000,
}


def encode_frame(msg: can.Message) -> bytes:
    """A frame as the adapter sends it to the host (Lawicel ASCII, no CR)."""
    if msg.is_extended_id:
        head = f"{'R' if msg.is_remote_frame else 'T'}{msg.arbitration_id:08X}{msg.dlc:d}"
    else:
        head = f"{'r' if msg.is_remote_frame else 't'}{msg.arbitration_id:03X}{msg.dlc:d}"
    return (head + ("" if msg.is_remote_frame else bytes(msg.data).hex().upper())).encode()


def decode_frame(line: bytes) -> can.Message | None:
    """Parse a host transmit command (``t``/``T``/``r``/``R``); ``None`` if malformed."""
    try:
        kind = chr(line[0])
        ext = kind in "TR"
        n_id = 8 if ext else 3
        can_id = int(line[1 : 1 + n_id], 16)
        dlc = int(line[1 + n_id : 2 + n_id])
        if dlc > 8:
            return None
        remote = kind in "rR"
        data = b"" if remote else bytes.fromhex(line[2 + n_id : 2 + n_id + 2 * dlc].decode())
        if not remote and len(data) != dlc:
            return None
    except (ValueError, IndexError, UnicodeDecodeError):
        return None
    return can.Message(
        arbitration_id=can_id, is_extended_id=ext, is_remote_frame=remote, dlc=dlc, data=data, timestamp=time.time()
    )


#: the longest close_adapter waits for the reader and writer to end (each wakes within 0.1 s when nothing blocks it)
THREAD_END_S = 1.0

#: how many answer latencies (SYNC read -> answer written) are kept for the statistics (the most recent)
LATENCY_SAMPLES = 1 << 17


class LatencyRecorder:
    """Durations in a preallocated ring (no allocation per sample); ``summary`` in ms over what is kept."""

    def __init__(self, size: int = LATENCY_SAMPLES) -> None:
        self._v = np.zeros(size)
        self.count = 0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        self._v[self.count % self._v.size] = seconds
        self.count += 1
        if seconds > self.max:
            self.max = seconds

    def values(self) -> np.ndarray:
        return self._v[: min(self.count, self._v.size)].copy()

    def summary(self) -> dict[str, float | int] | None:
        if not self.count:
            return None
        v = self.values()
        return {
            "n": self.count,
            "median_ms": 1e3 * float(np.median(v)),
            "p99_ms": 1e3 * float(np.percentile(v, 99)),
            "max_ms": 1e3 * self.max,
        }


class SlcanAdapterBus(can.BusABC):
    """The adapter's side of the pty, as a python-can bus for the drives' canopen network.

    ``tty_path`` is what the host opens. ``close_adapter()`` pulls the plug: the pty master is
    closed, the host's next read or write fails (the "bus gone" fault).
    """

    def __init__(self, **kwargs: object) -> None:
        self._master, self._slave = pty.openpty()
        self._closed = False  # the pty's two descriptors closed (once: their numbers are free for reuse after it)
        tty.setraw(self._slave)
        # the adapter's end does not block: what the pty does not take now goes to the writer thread
        os.set_blocking(self._master, False)
        self.tty_path = os.ttyname(self._slave)
        # the host's other way in: a Unix stream socket (see the module doc)
        # (where none can be made - no room, a temporary folder whose path is too long for a socket - the host's
        # link is the pty both ways: link_url is the tty, and link_note says why)
        self._listen: socket.socket | None = None
        self._sock_dir = self.socket_path = self.link_note = ""
        try:
            self._sock_dir = tempfile.mkdtemp(prefix="kejia-link-")
            path = os.path.join(self._sock_dir, "adapter.sock")
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                sock.bind(path)
                sock.listen(4)
                sock.setblocking(False)
            except OSError:
                sock.close()
                raise
            self._listen, self.socket_path = sock, path
        except OSError as e:
            self.link_note = f"no socket for the host's bytes ({e.strerror or e}): the link is the pty both ways"
            if self._sock_dir:
                shutil.rmtree(self._sock_dir, ignore_errors=True)
            self._sock_dir = ""
        self._conns: list[socket.socket] = []  # hosts connected to the socket (read by the reader thread only)
        #: the host's bytes read from the pty and from the socket (each counter has one writer: the reader)
        self.bytes_from_pty = 0
        self.bytes_from_socket = 0
        self._wlock = threading.Lock()
        self._out_ready = threading.Condition(self._wlock)
        self._out = bytearray()  # bytes waiting for the writer thread
        self._writing = False  # the writer thread holds bytes it took from _out and has not written yet
        self._buf = bytearray()
        self._rx: queue.Queue[can.Message] = queue.Queue()
        self.is_open = False
        self.bitrate: int | None = None
        self.gone = False
        self.unplugged = False  # pulled out: nothing goes to the host any more; the pty closes soon (unplug)
        self._corked = bytearray()
        self._cork_depth = 0
        self.frames_from_host = 0
        self.frames_to_host = 0
        self._heads: dict[tuple[int, int], bytes] = {}  # (COB-ID, length) -> b"tIIIL"
        # the fast path: COB-IDs handed to a handler in the reading thread (see fast_path)
        self._fast_ids: Container[int] = ()
        self._fast_handler: Callable[[int, bytes, float], None] | None = None
        # frames put on the receive queue / taken off it and dispatched (each counter has one writer):
        # while the queue's consumer has not finished a frame, later frames queue behind it (order kept)
        self.frames_queued = 0
        self.frames_dispatched = 0
        self._answering = False  # the current read held a fast-path SYNC
        self._acks = 0  # fast-path frames of the current read not acknowledged yet (written together)
        #: SYNC line read -> the last byte of what was sent while processing it handed to the pty (s)
        self.answer_latency = LatencyRecorder()
        self._latency_t0 = 0.0  # read time of a SYNC whose answer is still in the writer's queue (0: none)
        self.channel_info = f"slcan emulator on {self.tty_path}" + (
            f" (host's bytes also from {self.socket_path})" if self.socket_path else ""
        )
        super().__init__(channel=self.tty_path)
        #: the writer and reader threads (close_adapter lets them end before it closes the pty)
        self.threads = (
            threading.Thread(target=self._writer, name="slcan-emulator-writer", daemon=True),
            threading.Thread(target=self._reader, name="slcan-emulator-reader", daemon=True),
        )
        for t in self.threads:
            t.start()

    # ------------------------------------------------------------------ output
    def _write_locked(self, data: bytes | bytearray | memoryview) -> bool:
        """Hand ``data`` to the pty (``_wlock`` held): directly if nothing waits before it and the pty takes
        it now, the rest (or all) through the writer thread. Returns whether all of it went directly."""
        if self.gone or self.unplugged or not data:
            return not (self.gone or self.unplugged)
        if not self._out and not self._writing:
            try:
                n = os.write(self._master, data)
            except BlockingIOError:
                n = 0
            except OSError:
                self.gone = True
                self._out_ready.notify_all()
                return False
            if n == len(data):
                return True
            data = memoryview(data)[n:]
        self._out.extend(data)
        self._out_ready.notify()
        return False

    def _write(self, data: bytes) -> None:
        """Bytes for the host (collected while corked; the writer thread drains what the pty cannot take now)."""
        with self._wlock:
            if self._cork_depth:
                self._corked.extend(data)
            else:
                self._write_locked(data)

    def _writer(self) -> None:
        fd = self._master
        while True:
            with self._wlock:
                while not self._out and not self.gone:
                    self._out_ready.wait(0.1)
                if self.gone:
                    return
                data = bytes(self._out)
                self._out.clear()
                self._writing = True
            try:
                view = memoryview(data)
                while view:  # a pty takes what fits in its buffer: write the rest too, or a line arrives cut
                    try:
                        view = view[os.write(fd, view) :]
                    except BlockingIOError:  # the host is not reading: wait until it does
                        select.select([], [fd], [], 0.1)
                        if self.gone:
                            return
            except (OSError, ValueError):
                self.gone = True
                return
            finally:
                with self._wlock:
                    self._writing = False
                    t0, done = self._latency_t0, not self._out
                    if t0 and done:
                        self._latency_t0 = 0.0
            if t0 and done:
                self.answer_latency.add(time.monotonic() - t0)

    # ------------------------------------------------------------------ input
    def fast_path(self, cob_ids: Container[int], handler: Callable[[int, bytes, float], None] | None) -> None:
        """Standard data frames with a COB-ID in ``cob_ids`` (a live container: its owner may change it) go to
        ``handler(cob_id, data, timestamp)`` in the reading thread instead of the receive queue, as long as no
        queued frame is still being dispatched (then they queue behind it, so the bus order holds)."""
        self._fast_ids = cob_ids if handler is not None else ()
        self._fast_handler = handler

    def frame_dispatched(self) -> None:
        """The receive queue's consumer is done with a frame it took (dispatched or dropped)."""
        self.frames_dispatched += 1

    def _fast(self, line: bytes, t: float) -> bool:
        """A cyclic frame of the fast path, handled; False if ``line`` is not one (the general path takes it)."""
        n = len(line)
        if n < 5 or line[0] != 0x74 or self.frames_queued != self.frames_dispatched or self._fast_handler is None:
            return False  # 't' only; not while queued frames wait for their consumer
        try:
            cob = int(line[1:4], 16)
        except ValueError:
            return False
        dlc = line[4] - 0x30
        if cob not in self._fast_ids or not 0 <= dlc <= 8 or n != 5 + 2 * dlc:
            return False
        try:
            data = binascii.unhexlify(line[5:])
        except (binascii.Error, ValueError):
            return False
        self.frames_from_host += 1
        self._acks += 1  # acknowledged together, before anything else this read writes
        if cob != 0x080:
            try:
                self._fast_handler(cob, data, t)
            except Exception as e:  # noqa: BLE001 - the reading thread must go on (the Notifier would log it too)
                print(f"slcan emulator: handler of 0x{cob:03X} failed: {e!r}", file=sys.stderr, flush=True)
            return True
        self._flush_acks()
        sent = self.frames_to_host
        try:
            self._fast_handler(cob, data, t)
        except Exception as e:  # noqa: BLE001 - the reading thread must go on (the Notifier would log it too)
            print(f"slcan emulator: handler of 0x{cob:03X} failed: {e!r}", file=sys.stderr, flush=True)
        if cob == 0x080 and self.frames_to_host != sent:
            self._answering = True  # a SYNC answered: its latency is measured when this read's output is out
        return True

    def _flush_acks(self) -> None:
        if self._acks:
            self._write(b"z\r" * self._acks)
            self._acks = 0

    def _handle(self, line: bytes, t: float = 0.0) -> None:
        if not line:
            return
        c = line[:1]
        if c == b"t" and self.is_open and self._fast(line, t):
            return
        self._flush_acks()
        if c in (b"t", b"T", b"r", b"R"):
            if not self.is_open:
                self._write(ERROR)
                return
            msg = decode_frame(line)
            if msg is None:
                self._write(ERROR)
                return
            self.frames_from_host += 1
            self.frames_queued += 1
            self._rx.put(msg)
            self._write(b"z\r" if c in (b"t", b"r") else b"Z\r")
        elif line[:2] in BITRATE_CODES:
            self.bitrate = BITRATE_CODES[line[:2]]
            self._write(OK)
        elif c in (b"O", b"L"):
            self.is_open = True
            self._write(OK)
        elif c == b"C":
            self.is_open = False
            self._write(OK)
        elif c == b"V":
            self._write(b"V1013\r")
        elif c == b"v":
            self._write(b"v1013\r")
        elif c == b"N":
            self._write(b"NKJ01\r")
        elif c == b"F":
            self._write(b"F00\r")
        elif c in (b"Y", b"s", b"Z", b"M", b"m", b"X", b"W", b"Q"):
            self._write(OK)  # FD rate, BTR, timestamps, filters, auto-poll: accepted and ignored
        else:
            self._write(ERROR)

    def _reader(self) -> None:
        """Read the host's bytes as they come (the adapter's USB endpoint), from the pty and from every host
        connected to the socket: answer commands, queue frames or hand them to the fast path; what one read
        brings about is written in one go."""
        fd = self._master
        listen = self._listen.fileno() if self._listen is not None else -1
        bufs: dict[int, bytearray] = {fd: self._buf}
        conns: dict[int, socket.socket] = {}
        while not self.gone:
            try:
                ready, _, _ = select.select([fd, *([listen] if listen >= 0 else []), *conns], [], [], 0.1)
            except (OSError, ValueError):
                break
            if self.unplugged:  # the host's next write, or 0.1 s without one, finds the adapter gone
                self.close_adapter()
                break
            if self.gone:  # closed by another thread, which waits for this one to end before it closes the pty
                break
            for r in ready:
                if r == listen and self._listen is not None:
                    try:
                        conn, _ = self._listen.accept()
                    except OSError:
                        continue
                    conns[conn.fileno()] = conn
                    bufs[conn.fileno()] = bytearray()
                    self._conns.append(conn)
                    continue
                try:
                    chunk = os.read(r, 4096)
                except BlockingIOError:
                    continue
                except OSError:
                    chunk = b""
                if not chunk:
                    if r in conns:  # that host closed its port: forget it
                        conn = conns.pop(r)
                        del bufs[r]
                        self._conns.remove(conn)
                        conn.close()
                    else:
                        time.sleep(0.001)
                    continue
                if r == fd:
                    self.bytes_from_pty += len(chunk)
                else:
                    self.bytes_from_socket += len(chunk)
                self._take(bufs[r], chunk)

    def _take(self, buf: bytearray, chunk: bytes) -> None:
        """The host's bytes ``chunk`` after what ``buf`` holds of one source: its complete lines handled."""
        t, stamp = time.monotonic(), time.time()  # latency clock; the frames' timestamp (as decode_frame's)
        buf.extend(chunk)
        if b"\r" not in chunk:
            return
        *lines, rest = bytes(buf).split(b"\r")
        buf[:] = rest
        self.cork()
        try:
            for line in lines:
                self._handle(line, stamp)
            self._flush_acks()
        finally:
            answering, self._answering = self._answering, False
            direct = self._uncork(latency_t0=t if answering else 0.0)
        if answering and direct:
            self.answer_latency.add(time.monotonic() - t)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        try:
            return self._rx.get(timeout=timeout if timeout is None or timeout > 0 else 0.0001), False
        except queue.Empty:
            return None, False

    # ------------------------------------------------------------------ frames to the host
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.gone or self.unplugged:
            raise can.CanOperationError("slcan emulator: adapter closed")
        if not self.is_open:
            return  # a closed adapter does not forward bus traffic to the host
        self.frames_to_host += 1
        self._write(encode_frame(msg) + b"\r")

    def send_frame(self, cob_id: int, data: bytes) -> None:
        """A standard data frame given as COB-ID and bytes (no ``can.Message``): the same line as :meth:`send`."""
        if self.gone or self.unplugged:
            raise can.CanOperationError("slcan emulator: adapter closed")
        if not self.is_open:
            return
        self.frames_to_host += 1
        key = (cob_id, len(data))
        head = self._heads.get(key)
        if head is None:
            head = self._heads[key] = b"t%03X%d" % key
        self._write(head + binascii.hexlify(data).upper() + b"\r")

    def send_frames(self, frames: list[tuple[int, bytes]]) -> None:
        """Standard data frames (COB-ID, bytes) in this order, written as one piece (their lines joined)."""
        if self.gone or self.unplugged:
            raise can.CanOperationError("slcan emulator: adapter closed")
        if not self.is_open or not frames:
            return
        heads, parts = self._heads, []
        for cob_id, data in frames:
            key = (cob_id, len(data))
            head = heads.get(key)
            if head is None:
                head = heads[key] = b"t%03X%d" % key
            parts.append(head + binascii.hexlify(data).upper())
        parts.append(b"")
        self.frames_to_host += len(frames)
        self._write(b"\r".join(parts))

    def report_status(self, flags: int) -> None:
        """Report the adapter's status flags to the host unasked: ``F`` and the flags byte in hex, the answer
        Lawicel's ``F`` command gives (bit 7 bus error, bit 5 error passive, bit 2 error warning). python-can's
        own slcan parser ignores such a line; the project's reader (``can_transport``) makes it an error frame."""
        if self.gone or self.unplugged or not self.is_open:
            return
        self._write(b"F%02X\r" % (flags & 0xFF))

    def cork(self) -> None:
        """Collect what is sent from now on and write it in one go at the matching :meth:`uncork` (one USB
        packet); corks nest (the reader corks each read, a cycle corks its answers)."""
        with self._wlock:
            self._cork_depth += 1

    def uncork(self) -> None:
        self._uncork()

    def _uncork(self, latency_t0: float = 0.0) -> bool:
        """Returns whether the collected bytes went to the pty directly (False: some wait in the writer's queue,
        which then records the latency from ``latency_t0``)."""
        with self._wlock:
            self._cork_depth = max(0, self._cork_depth - 1)
            if self._cork_depth or not self._corked:
                return True
            data = bytes(self._corked)
            self._corked.clear()
            direct = self._write_locked(data)
            if not direct and latency_t0 and not self._latency_t0:  # one outstanding at a time: the oldest
                self._latency_t0 = latency_t0
            return direct

    @property
    def link_url(self) -> str:
        """The ``kejialink://`` URL a host opens for this adapter (reads the pty, writes to the socket); the tty's path
        where the adapter has no socket (:attr:`link_note`)."""
        from kejia_arm.control.can.protocol_kejialink import link_url

        return link_url(self.tty_path, self.socket_path) if self._listen is not None else self.tty_path

    def unplug(self) -> None:
        """Pull the adapter out: from now on nothing reaches the host, and the pty is closed (the host's reads and
        writes fail) when the host next writes or has written nothing for 0.1 s, whichever comes first. Called
        from the reading thread while it handles the host's write (a SYNC): the host then fails in its next I/O
        on the adapter after that write, not in an instant after it."""
        self.unplugged = True

    def close_adapter(self) -> None:
        """Pull the adapter out: close the pty so the host's reads and writes fail.

        The reader and writer know the pty by its descriptor numbers, and the next pty this process opens may
        get the same numbers: a reader still in ``select`` would then read (and drop) the new adapter's bytes, a
        writer write into it. So both are let end first (but the caller: the reader closes on unplug), within
        THREAD_END_S (a handler stuck on a lock the caller holds is not waited for longer); the descriptors are
        closed once, under the write lock (no write to them is under way)."""
        self.gone = True
        with self._wlock:
            self._out_ready.notify_all()
        me = threading.current_thread()
        for t in self.threads:
            if t is not me and t.is_alive():
                t.join(THREAD_END_S)
        with self._wlock:
            if self._closed:
                return
            self._closed = True
            for fd in (self._master, self._slave):
                try:
                    os.close(fd)
                except OSError:
                    pass
            for sock in ([self._listen] if self._listen is not None else []) + self._conns:
                sock.close()
            self._conns.clear()
            if self._sock_dir:
                shutil.rmtree(self._sock_dir, ignore_errors=True)

    def shutdown(self) -> None:
        if not self._closed:  # also after an I/O error set ``gone`` without closing the pty
            self.close_adapter()
        super().shutdown()


def check_pty_available() -> None:
    """Raise :class:`TransportError` if this machine cannot make a pseudo-terminal."""
    try:
        m, s = pty.openpty()
    except OSError as e:
        raise TransportError(f"cannot create a pseudo-terminal for the slcan emulator: {e}") from None
    os.close(m)
    os.close(s)

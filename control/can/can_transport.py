"""CAN adapters by python-can's own names, and the recording wrapper every master bus goes through.

Any interface python-can knows (``can.interfaces.VALID_INTERFACES``: ``pcan``, ``kvaser``,
``ixxat``, ``gs_usb``, ``socketcan``, ``slcan``, ``vector``, ``virtual``, ``udp_multicast``, ...)
is opened through ``can.Bus`` with the scenario's channel and bit rate plus its ``options``
(python-can keyword arguments, e.g. ``{fd: false}`` or ``{serial: 1234}``). With an empty
interface name the adapter comes from python-can's own configuration
(:func:`can.util.load_config`: ``can.config_file`` or ``~/can.conf`` / ``~/.canrc`` /
``/etc/can.conf``, section ``can.config_context``, and the ``CAN_INTERFACE`` / ``CAN_CHANNEL`` /
``CAN_BITRATE`` / ``CAN_CONFIG`` variables).

:func:`check_adapter` is what the scenario's validation calls, before anything is opened:

* the name must be one python-can knows, and its backend must import here (a missing vendor
  module or library is named in one line);
* option names must be keywords the backend takes (where its constructor takes no ``**kwargs``);
* the adapter must be present, as far as the machine can tell without opening it: a SocketCAN
  link in ``/sys/class/net``, a serial port path that exists (slcan, serial, robotell,
  seeedstudio), and for the vendor backends python-can's own detection
  (``_detect_available_configs``) must list the channel. ``virtual``, ``udp_multicast`` and
  ``socketcand`` need nothing local. ``can.detect: false`` skips this last step (the bus is then
  checked when it opens).

Two interfaces get more than python-can gives them:

* ``slcan``: python-can's bus with a reader that takes every waiting byte in one system call;
* ``socketcan``: python-can cannot set a link's bit rate (that takes ``ip link`` and root), so the
  link's bit rate is read (``ip -details -json link show``) and a mismatch is refused in one line.

:class:`RecordingBus` wraps the opened bus: every frame sent or received is written to a
CAN log (python-can's ``.asc`` writer, which Vector tools and ``can.ASCReader`` open) and
counted, and a failing adapter is turned into a recorded :class:`TransportError` instead of
a dead receive thread.
"""

from __future__ import annotations

import contextlib
import inspect
import json
import logging
import os
import select
import subprocess
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from kejia_arm.control.can.bus_load import BITRATES
from kejia_arm.errors import InputError, TransportError

#: The transports the simulated drives process can serve (``kejia-arm drives --transport``).
TRANSPORTS = ("virtual", "socketcan", "slcan")
#: Every interface name python-can knows.
INTERFACES = tuple(sorted(can.interfaces.VALID_INTERFACES))
#: Interfaces that need no local device: nothing to detect at load.
_NO_DEVICE = ("virtual", "udp_multicast", "socketcand")
#: Interfaces whose channel is a serial port (a path, ``path@baud`` for slcan, or a pyserial URL).
_SERIAL = ("slcan", "serial", "robotell", "seeedstudio")
#: Keyword arguments that have their own scenario fields.
_RESERVED = ("interface", "bustype", "channel", "bitrate", "context", "config_context")


@dataclass(frozen=True)
class BusConfig:
    """How to open a bus: python-can interface name, channel, bit rate (bit/s), extra keyword arguments.

    ``transport`` is the python-can interface name (the field keeps its old name).
    ``options``: (keyword, value) pairs passed to the backend as they are.
    """

    transport: str = "virtual"
    channel: str = "kejia-arm"
    bitrate: int = 1_000_000
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.transport not in INTERFACES:
            raise InputError(f"unknown CAN interface {self.transport!r}; python-can knows {', '.join(INTERFACES)}")
        if not self.channel:
            raise InputError(f"the {self.transport} interface needs a channel")
        if isinstance(self.bitrate, bool) or self.bitrate not in BITRATES:
            raise InputError(f"bit rate {self.bitrate} is not a classic CAN rate ({', '.join(map(str, BITRATES))})")
        for key, _ in self.options:
            if key in _RESERVED:
                own = "interface" if key in ("bustype", "interface") else key
                raise InputError(f"CAN option {key!r} has its own field (can.{own})")

    def bus_kwargs(self) -> dict[str, Any]:
        """The keyword arguments for ``can.Bus`` (what :func:`open_bus` passes)."""
        extra = dict(self.options)
        if self.transport == "virtual":
            return {"interface": "virtual", "channel": self.channel, "receive_own_messages": False, **extra}
        if self.transport == "socketcan":  # the bit rate is the link's (checked by open_bus)
            return {"interface": "socketcan", "channel": self.channel, **extra}
        if self.transport == "slcan":
            # A pty answers at once: no 2 s settle time as a USB adapter's firmware might need.
            return {
                "interface": "slcan",
                "channel": self.channel,
                "bitrate": self.bitrate,
                "sleep_after_open": 0.0,
                "timeout": 0.001,
                **extra,
            }
        return {"interface": self.transport, "channel": self.channel, "bitrate": self.bitrate, **extra}


def option_value(text: Any) -> Any:
    """A scenario option's value as python-can's configuration reader types it ("1000" -> 1000, "true" -> True)."""
    from can.util import cast_from_string

    return cast_from_string(text) if isinstance(text, str) else text


def bus_config_of(settings: Any) -> BusConfig:
    """The :class:`BusConfig` of a scenario's ``can`` settings, python-can's configuration file resolved.

    ``settings`` needs ``interface``, ``channel``, ``bitrate``; ``options``, ``config_file`` and
    ``config_context`` are optional. With an empty ``interface``, python-can's configuration gives the
    interface, the channel (unless the scenario names one) and the bit rate (if it gives one).
    Raises :class:`InputError` with one line.
    """
    options = {str(k): option_value(v) for k, v in (getattr(settings, "options", None) or {}).items()}
    interface, channel, bitrate = settings.interface, settings.channel, settings.bitrate
    if not interface:
        path = getattr(settings, "config_file", "") or None
        context = getattr(settings, "config_context", "") or None
        if path is not None and not Path(path).expanduser().is_file():
            raise InputError(f"python-can configuration file {path} not found")
        try:
            with _quiet_python_can():
                cfg = dict(can.util.load_config(path=path, context=context))
        except can.CanInterfaceNotImplementedError as e:
            if '"None"' in str(e):  # python-can's words for "no source named an interface"
                raise InputError(
                    f"can.interface is empty and {path or 'python-can configuration'} names no interface "
                    "(python-can looks in ~/can.conf, ~/.canrc, /etc/can.conf and CAN_INTERFACE)"
                ) from None
            raise InputError(f"python-can's configuration is unusable: {_first_line(e)}") from None
        except (can.CanError, ValueError, TypeError, OSError) as e:
            raise InputError(f"python-can's configuration is unusable: {_first_line(e)}") from None
        except Exception as e:  # noqa: BLE001 - configparser's errors, a malformed CAN_CONFIG
            raise InputError(f"python-can's configuration is unusable: {type(e).__name__}: {_first_line(e)}") from None
        where = path or "python-can's configuration (~/can.conf, ~/.canrc, /etc/can.conf, CAN_INTERFACE)"
        interface = cfg.pop("interface", None)
        if not interface:
            raise InputError(f"can.interface is empty and {where} names no interface")
        file_channel = cfg.pop("channel", None)
        channel = channel or (str(file_channel) if file_channel is not None else "")
        file_bitrate = cfg.pop("bitrate", None)
        if file_bitrate is not None:
            bitrate = file_bitrate
        options = {**{k: v for k, v in cfg.items() if k not in _RESERVED and v is not None}, **options}
    if isinstance(bitrate, bool) or not isinstance(bitrate, int):
        raise InputError(f"CAN bit rate must be an integer (bit/s), got {bitrate!r}")
    return BusConfig(str(interface), str(channel), bitrate, tuple(sorted(options.items())))


@contextlib.contextmanager
def _quiet_python_can() -> Iterator[None]:
    """python-can's backends log warnings when their vendor library is missing; our refusal says it once."""
    log = logging.getLogger("can")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def backend_class(interface: str) -> type:
    """python-can's bus class for ``interface`` (its own lookup); one-line :class:`TransportError` if unusable."""
    from can.interface import _get_class_for_interface

    try:
        with _quiet_python_can():
            return _get_class_for_interface(interface)
    except (NotImplementedError, can.CanInterfaceNotImplementedError, ImportError) as e:
        raise TransportError(f"CAN interface {interface!r} cannot be used on this machine: {_first_line(e)}") from None


def check_adapter(config: BusConfig, *, detect: bool = True) -> None:
    """Refuse, in one line (:class:`TransportError`), an adapter this machine cannot open (see the module doc)."""
    from can.bus import BusABC

    cls = backend_class(config.transport)
    params = inspect.signature(cls.__init__).parameters.values()
    if not any(p.kind is p.VAR_KEYWORD for p in params):
        known = {p.name for p in params} - {"self"}
        unknown = sorted(k for k, _ in config.options if k not in known)
        if unknown:
            raise TransportError(
                f"CAN interface {config.transport!r} takes no option {', '.join(map(repr, unknown))} "
                f"(it takes {', '.join(sorted(known - {'channel', 'bitrate'}))})"
            )
    if not detect or config.transport in _NO_DEVICE:
        return
    if config.transport == "socketcan":
        if not Path("/sys/class/net", config.channel).exists():
            raise TransportError(
                f"CAN interface 'socketcan': no link {config.channel!r} on this machine (see `ip link`)"
            )
        return
    if config.transport in _SERIAL:
        port = config.channel.split("@")[0] if config.transport == "slcan" else config.channel
        if "://" not in port and not Path(port).exists():
            raise TransportError(f"CAN interface {config.transport!r}: serial port {port} does not exist")
        return
    if cls._detect_available_configs is BusABC._detect_available_configs:
        return  # python-can cannot detect this adapter: the bus is checked when it opens
    try:
        with _quiet_python_can():
            found = list(cls._detect_available_configs())
    except Exception as e:  # noqa: BLE001 - a vendor library failing during detection
        raise TransportError(
            f"CAN interface {config.transport!r}: adapter detection failed: {_first_line(e)}"
        ) from None
    channels = [str(c.get("channel")) for c in found]
    if not channels:
        raise TransportError(
            f"CAN interface {config.transport!r}: python-can finds no adapter on this machine "
            "(driver library missing or no device attached; can.detect: false skips this check)"
        )
    if config.channel not in channels:
        raise TransportError(
            f"CAN interface {config.transport!r}: no channel {config.channel!r}; python-can finds {', '.join(channels)}"
        )


def socketcan_bitrate(ip_json: str, channel: str) -> int | None:
    """The bit rate of a SocketCAN link from ``ip -details -json link show dev CH`` (None if it has none)."""
    try:
        links = json.loads(ip_json)
    except json.JSONDecodeError:
        return None
    for link in links if isinstance(links, list) else []:
        if link.get("ifname") != channel:
            continue
        info = (link.get("linkinfo") or {}).get("info_data") or {}
        rate = (info.get("bittiming") or {}).get("bitrate")
        return int(rate) if isinstance(rate, int) else None
    return None


def _check_socketcan_bitrate(config: BusConfig) -> None:
    try:
        out = subprocess.run(
            ["ip", "-details", "-json", "link", "show", "dev", config.channel],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        ).stdout
    except (OSError, subprocess.TimeoutExpired):
        return  # no iproute2: nothing to compare with
    rate = socketcan_bitrate(out, config.channel)
    if rate is not None and rate != config.bitrate:
        raise TransportError(
            f"SocketCAN link {config.channel} runs at {rate} bit/s, the scenario says {config.bitrate}; "
            f"set it with `ip link set {config.channel} down type can bitrate {config.bitrate}` (as root)"
        )


def _slcan_class() -> type:
    """python-can's slcan bus with a reader that takes everything waiting in one system call.

    python-can 4.6's ``slcanBus._read`` reads the serial port one byte per call (select + read,
    ~15 us a byte here): 14 TPDO lines a cycle cost ~4 ms. This subclass overrides only ``_read``;
    opening, bit rate, sending and frame parsing are python-can's.
    """
    import serial
    from can.interfaces.slcan import error_check, slcanBus

    class SlcanBus(slcanBus):  # type: ignore[misc]
        def send_frames(self, frames: Sequence[tuple[int, bytes]]) -> None:
            """Write standard data frames, given as (11-bit COB-ID, data) pairs, as one serial write (the lines back
            to back), no drain, no ``can.Message`` made.

            python-can's ``send`` writes a frame and then drains the port (``tcdrain``): on a pty that waits
            until the other side has read it, ~0.3-1 ms a frame. A cycle's RPDOs and its SYNC go out here in
            one ``write``; the adapter forwards them in order.
            """
            if not all(0 <= cob <= 0x7FF and len(d) <= 8 for cob, d in frames):
                raise ValueError("send_frames takes (11-bit identifier, at most 8 data bytes) pairs")
            out = "".join([f"t{cob:03X}{len(d):d}{d.hex().upper()}\r" for cob, d in frames])
            with error_check("Could not write to serial device"):
                self.serialPortOrig.write(out.encode())

        def recv_frames(self, timeout: float | None) -> tuple[float, list[tuple[int, bytes] | can.Message]]:
            """Every frame waiting now (after waiting up to ``timeout`` s for the first), parsed in one pass,
            with the wall time they were read (``time.time()``, their timestamp).

            Standard data frames (``tIIIL...``: every cyclic frame here) come as (COB-ID, data) pairs, parsed
            directly; any other line goes through python-can's own parser and comes as its ``can.Message``.
            Acknowledgements are dropped as in :meth:`_read`. Bus order is kept.
            """
            out: list[tuple[int, bytes] | can.Message] = []
            first = self._read(timeout)
            if first is None:
                return time.time(), out
            lines = [first]
            buf = self._buffer
            with error_check("Could not read from serial device"):
                waiting = self.serialPortOrig.in_waiting
                if waiting:
                    buf.extend(self.serialPortOrig.read(waiting))
            if buf:
                *complete, rest = bytes(buf).replace(b"\a", b"\a\r").split(b"\r")
                buf[:] = rest
                lines += [ln.decode() + "\r" for ln in complete if ln and ln not in (b"z", b"Z")]
            now = time.time()
            for line in lines:
                if line[0] == "F" and len(line) == 4:  # the adapter's status flags, reported unasked
                    out.append(status_error_frame(int(line[1:3], 16), now))
                    continue
                if line[0] == "t" and len(line) >= 6 and "0" <= line[4] <= "8":
                    dlc = int(line[4])
                    try:
                        data = bytes.fromhex(line[5 : 5 + 2 * dlc])
                    except ValueError:
                        data = b""  # not hex: python-can's parser below decides what it is
                    if len(data) == dlc and len(line) == 6 + 2 * dlc:
                        out.append((int(line[1:4], 16), data))
                        continue
                self._queue.put_nowait(line)  # python-can parses it (its receive path reads this queue first)
                while self._queue.qsize():
                    msg, _ = slcanBus._recv_internal(self, 0)
                    if msg is not None:
                        out.append(msg)
            return now, out

        def _read(self, timeout: float | None) -> str | None:
            """The next line from the adapter; the adapter's transmit acknowledgements (``z`` / ``Z``) are
            dropped here (python-can would parse each into nothing and call again)."""
            buf = self._buffer
            deadline = serial.Timeout(timeout)
            port = self.serialPortOrig
            fd = getattr(port, "fd", None)  # a POSIX port: wait in one select for the time left, not 1 ms polls
            with error_check("Could not read from serial device"):
                while True:
                    line = _next_line(buf)
                    if line is not None:
                        return line
                    if fd is not None:
                        ready, _, _ = select.select([fd], [], [], deadline.time_left())
                        chunk = os.read(fd, 4096) if ready else b""
                        if ready and not chunk:
                            raise serial.SerialException("the serial device returned no data (closed?)")
                    else:
                        chunk = port.read(max(1, port.in_waiting))
                    if chunk:
                        buf.extend(chunk)
                    elif deadline.expired():
                        return None

    def _next_line(buf: bytearray) -> str | None:
        """Take the first complete line (ended by CR or BEL) that is not an acknowledgement out of ``buf``."""
        while True:
            i, j = buf.find(b"\r"), buf.find(b"\a")
            end = i if j < 0 else (j if i < 0 else min(i, j))
            if end < 0:
                return None
            line = bytes(buf[: end + 1])
            del buf[: end + 1]
            if line not in (b"z\r", b"Z\r"):
                return line.decode()

    return SlcanBus


#: SocketCAN's error classes (``linux/can/error.h``), as python-can gives them in an error frame's identifier
CAN_ERR_CRTL, CAN_ERR_BUSOFF, CAN_ERR_BUSERROR = 0x004, 0x040, 0x080


def status_error_frame(flags: int, t: float) -> can.Message:
    """An slcan adapter's status flags (Lawicel ``F``: bit 7 bus error, bit 5 error passive, bit 2 error
    warning) as an error frame of SocketCAN's classes, with the flags byte as its data."""
    cls = (CAN_ERR_BUSERROR if flags & 0x80 else 0) | (CAN_ERR_CRTL if flags & 0x24 else 0)
    return can.Message(timestamp=t, arbitration_id=cls, is_error_frame=True, data=bytes([flags & 0xFF]))


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the configured bus; failures become one-line :class:`TransportError` naming interface and channel."""
    try:
        if config.transport == "slcan":
            kw = config.bus_kwargs()
            kw.pop("interface")
            if config.channel.lower().startswith("kejialink://"):
                from kejia_arm.control.can.protocol_kejialink import register

                register()  # the simulated drives' link (its module doc): pyserial opens it by URL
            return _slcan_class()(**kw)
        if config.transport == "socketcan":
            _check_socketcan_bitrate(config)
        with _quiet_python_can():
            return can.Bus(**config.bus_kwargs())
    except TransportError:
        raise
    except (can.CanError, OSError, ValueError, TypeError, ImportError, NotImplementedError) as e:
        # serial.SerialException is an OSError; a backend's refusal of an option a TypeError
        raise TransportError(
            f"cannot open {config.transport} CAN channel {config.channel!r}: {_first_line(e)}"
        ) from None


class FastASCWriter(can.ASCWriter):
    """python-can's ``.asc`` writer, with classic frames formatted by one f-string and, with
    ``background=True``, written to the file by a thread of its own.

    The lines are exactly python-can's (``tests/control/can/test_master_fast_paths.py`` compares the two
    writers' files on seeded random frames); only the general ``str.format`` path per frame is skipped
    (~4x less time a frame; at 250 Hz a cycle has ~30 frames). In the background mode the loop only
    appends the line to a list: a file write that waits for the disk (page-cache write-back) stalls the
    writer thread, not the real-time loop. :meth:`stop` writes everything still pending, then the end.
    """

    def __init__(self, file: str, channel: int = 1, *, background: bool = False, interval: float = 0.02):
        super().__init__(file, channel=channel)
        self._pending: list[str] = []
        self._pending_lock = threading.Lock()
        self._io = threading.Lock()  # the file: the writer thread and the slow path below
        self._done = threading.Event()
        self._interval = float(interval)
        self._thread: threading.Thread | None = None
        if background:
            self._thread = threading.Thread(target=self._write_loop, name="asc-writer", daemon=True)
            self._thread.start()

    def _write_loop(self) -> None:
        # under the loop's SCHED_FIFO (inherited) this thread drops to the lowest real-time priority, not to the
        # normal scheduler: it takes the interpreter lock to hand over its lines, and a holder of the lock that
        # a CPU-bound normal process keeps off the core would stall the real-time loop behind it
        try:
            if os.sched_getscheduler(0) == os.SCHED_FIFO:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(os.sched_get_priority_min(os.SCHED_FIFO)))
        except (AttributeError, OSError):
            pass
        while not self._done.wait(self._interval):
            self._flush()

    def _flush(self) -> None:
        with self._pending_lock:
            lines, self._pending = self._pending, []
        if lines:
            with self._io:
                self.file.write("".join(lines))

    def on_message_received(self, msg: can.Message) -> None:
        if not self.header_written or msg.is_fd or msg.is_error_frame or not isinstance(msg.channel, int):
            self._flush()  # in order: what is pending goes first
            with self._io:
                super().on_message_received(msg)
            return
        if msg.is_remote_frame:
            dtype, data = f"r {msg.dlc:x}", ""
        else:
            dtype, data = f"d {msg.dlc:x}", msg.data.hex(" ").upper()
        arb = f"{msg.arbitration_id:X}x" if msg.is_extended_id else f"{msg.arbitration_id:X}"
        t = msg.timestamp
        if t is None:
            t = self.last_timestamp
        if t >= self.started:
            t -= self.started
        line = f"{t: 9.6f} {msg.channel + 1}  {arb:<15} {'Rx' if msg.is_rx else 'Tx':<4} {dtype} {data}\n"
        if self._thread is None:
            self.file.write(line)
            return
        with self._pending_lock:
            self._pending.append(line)

    def log_frames(self, t: float, frames: Sequence[tuple[int, bytes]], rx: bool, channel: int = 1) -> None:
        """Log classic standard data frames given as (COB-ID, data) pairs, all at wall time ``t``: the same lines
        :meth:`on_message_received` writes for them, without a ``can.Message`` each."""
        if not self.header_written:  # the first frame writes the header: python-can's path
            for cob, d in frames:
                self.on_message_received(
                    can.Message(
                        timestamp=t, arbitration_id=cob, data=d, is_extended_id=False, is_rx=rx, channel=channel
                    )
                )
            return
        if t >= self.started:
            t -= self.started
        head = f"{t: 9.6f} {channel + 1}  "
        way = "Rx  " if rx else "Tx  "
        lines = [f"{head}{cob:<15X} {way} d {len(d):x} {d.hex(' ').upper()}\n" for cob, d in frames]
        if self._thread is None:
            self.file.write("".join(lines))
            return
        with self._pending_lock:
            self._pending += lines

    def stop(self) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join(5.0)
        self._flush()
        with self._io:
            super().stop()


class RecordingBus(can.BusABC):
    """A bus wrapper that logs every frame both ways to an ``.asc`` file and records adapter failures.

    ``sent`` / ``received`` count frames; ``error`` holds the first transport failure (the
    receive side then returns nothing instead of raising into python-can's notifier thread).
    """

    def __init__(self, inner: can.BusABC, log_path: str | Path | None = None):
        self.inner = inner
        self.channel_info = f"recording({getattr(inner, 'channel_info', '?')})"
        self._lock = threading.Lock()
        self._writer = FastASCWriter(str(log_path), background=True) if log_path else None
        self.log_path = Path(log_path) if log_path else None
        self.sent = 0
        self.received = 0
        self.error: TransportError | None = None
        self._closed = False
        super().__init__(channel=getattr(inner, "channel", None))

    def _log(self, msg: can.Message, rx: bool) -> None:
        with self._lock:
            if rx:
                self.received += 1
            else:
                self.sent += 1
            if self._writer is not None and not self._closed:
                msg.is_rx = rx
                msg.channel = 1
                self._writer.on_message_received(msg)

    def _fail(self, what: str, e: BaseException) -> TransportError:
        err = TransportError(f"CAN adapter failed while {what}: {type(e).__name__}: {e}")
        if self.error is None:
            self.error = err
        return err

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.error is not None:
            raise self.error
        try:
            self.inner.send(msg, timeout)
        except (can.CanError, OSError, ValueError) as e:
            raise self._fail("sending", e) from None
        if msg.timestamp == 0.0:
            msg.timestamp = time.time()
        self._log(msg, rx=False)

    def send_frames(self, frames: Sequence[tuple[int, bytes]]) -> float:
        """Send classic standard data frames, given as (COB-ID, data) pairs, in order: as one write where the
        adapter's bus takes such pairs (slcan; no ``can.Message`` made), else one ``send`` each. Each is logged.

        Returns the wall time (``time.time()``) the write completed: the frames' timestamp in the log.
        """
        if self.error is not None:
            raise self.error
        try:
            raw = getattr(self.inner, "send_frames", None)
            if raw is not None:
                raw(frames)
            else:
                for cob, d in frames:
                    self.inner.send(can.Message(arbitration_id=cob, data=d, is_extended_id=False))
        except (can.CanError, OSError, ValueError) as e:
            raise self._fail("sending", e) from None
        now = time.time()
        self._log_frames(now, frames, rx=False)
        return now

    def recv_frames(self, timeout: float | None) -> tuple[float, list[tuple[int, bytes] | can.Message]]:
        """The frames waiting now (after waiting up to ``timeout`` s for the first), each logged, with the wall
        time they were read: standard data frames as (COB-ID, data) pairs where the adapter's bus parses them so
        (slcan), every other frame as its ``can.Message``; in bus order."""
        if self.error is not None or self._closed:
            time.sleep(timeout or 0.0)
            return time.time(), []
        raw = getattr(self.inner, "recv_frames", None)
        try:
            if raw is not None:
                t, items = raw(timeout)
            else:
                msg = self.inner.recv(timeout)
                t, items = time.time(), ([] if msg is None else [msg])
        except (can.CanError, OSError, ValueError) as e:
            self._fail("receiving", e)
            return time.time(), []
        run: list[tuple[int, bytes]] = []  # consecutive pairs, logged together (the log keeps bus order)
        for it in items:
            if isinstance(it, can.Message):
                if run:
                    self._log_frames(t, run, rx=True)
                    run = []
                self._log(it, rx=True)
            else:
                run.append(it)
        if run:
            self._log_frames(t, run, rx=True)
        return t, items

    def _log_frames(self, t: float, frames: Sequence[tuple[int, bytes]], rx: bool) -> None:
        with self._lock:
            if rx:
                self.received += len(frames)
            else:
                self.sent += len(frames)
            if self._writer is not None and not self._closed:
                self._writer.log_frames(t, frames, rx, channel=1)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.error is not None or self._closed:
            time.sleep(timeout or 0.01)
            return None, False
        try:
            msg = self.inner.recv(timeout)
        except (can.CanError, OSError, ValueError) as e:
            self._fail("receiving", e)
            return None, False
        if msg is not None:
            self._log(msg, rx=True)
        return msg, False

    def shutdown(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._writer is not None:
                self._writer.stop()  # flushes and closes the log: nothing written so far is lost
        try:
            self.inner.shutdown()
        except (can.CanError, OSError, ValueError):
            pass
        super().shutdown()


@contextlib.contextmanager
def recorded_network(
    config: BusConfig, log_path: str | Path | None = None, *, make_log_folder: bool = False
) -> Iterator[Any]:
    """``config``'s bus opened, every frame on it logged to ``log_path`` (``.asc``; None: not logged) by a
    :class:`RecordingBus`, and a connected canopen ``Network`` on that: what a short session on the bus (a scan,
    a homing, a parameter snapshot) works with. On leaving, the network is disconnected and the bus shut down
    (the log flushed), whatever happened. A log that cannot be written is a one-line :class:`InputError`, the bus
    closed again; ``make_log_folder``: the log's folder is made first where it is missing."""
    import canopen

    inner = open_bus(config)
    try:
        if make_log_folder and log_path:
            Path(log_path).parent.mkdir(parents=True, exist_ok=True)
        bus = RecordingBus(inner, log_path)
    except OSError as e:
        inner.shutdown()
        raise InputError(f"cannot write the CAN log {log_path}: {e.strerror or e}") from None
    network = canopen.Network(bus)
    network.connect()
    try:
        yield network
    finally:
        try:
            network.disconnect()
        except Exception:  # noqa: BLE001 - closing must not fail on a dead bus
            pass
        bus.shutdown()

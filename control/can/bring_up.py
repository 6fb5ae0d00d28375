"""Bring-up diagnostics of CiA 402 drives: who is on the bus, what they are, and each drive walked through
the CiA 402 power states one transition at a time.

:func:`scan` (``kejia-arm drives scan``):

1. listens for boot-up and heartbeat frames (0x700 + node) for ``listen_s`` and records the NMT state each
   one reports;
2. asks every node id 1..127 for its device type by SDO (canopen's ``NodeScanner``: an upload of 0x1000 to
   each id) and collects who answers;
3. for every node that answered: device type 0x1000 (profile 402 in the low word), identity 0x1018
   (vendor, product, revision, serial) compared with the EDS's ``[DeviceInfo]``; every readable object of
   the EDS uploaded once, and those the drive refuses (with the SDO abort code's text) or that hold a
   different value than a ``const`` / ``ro`` default listed;
4. nodes that answered SDO but sent no heartbeat get 0x1017 = 100 ms for a moment, so their NMT state is
   read from a heartbeat as well (0x1017 is then written back).

:func:`walk_cia402` (``--walk``, ``kejia-arm hil --check``) then takes one drive at a time through
transitions 2, 3, 4, 5, 6 and 7 (fault reset 15 first if it is in FAULT) by SDO writes of the controlword
0x6040, polling the statusword 0x6041 until the expected state or ``timeout_s`` for that transition. A joint
drive is enabled in CSP with its target position 0x607A set to its actual position 0x6064 first (so that
enabling does not move or drop the joint), and disabled again after ``hold_s``. Every step records the
controlword, the statusword decoded bit by bit, the state, the 0x603F error code with its CiA 402 meaning,
and the time it took; a transition that times out stops that drive's walk and says in which state it was
stuck and with which error code.

Nothing here runs in the control loop: the station does not use this module.
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import can

from kejia_arm.control.can.can_transport import BusConfig, recorded_network
from kejia_arm.control.can.canopen_drive import EDS_PATH, load_object_dictionary
from kejia_arm.control.can.cia402 import (
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_FAULT_RESET,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    MODE_CSP,
    DriveState,
    state_of,
)
from kejia_arm.errors import InputError, TransportError

NMT_STATES = {0x00: "BOOT-UP", 0x04: "STOPPED", 0x05: "OPERATIONAL", 0x7F: "PRE-OPERATIONAL"}
#: Statusword bits (CiA 402), low to high.
SW_BITS = (
    "ready to switch on",
    "switched on",
    "operation enabled",
    "fault",
    "voltage enabled",
    "quick stop",
    "switch on disabled",
    "warning",
    "manufacturer 8",
    "remote",
    "target reached",
    "internal limit active",
    "mode specific 12",
    "mode specific 13",
    "manufacturer 14",
    "manufacturer 15",
)
#: The walk: (controlword, its name, the CiA 402 transition, the state it must lead to).
WALK = (
    (CW_SHUTDOWN, "shutdown", 2, DriveState.READY_TO_SWITCH_ON),
    (CW_SWITCH_ON, "switch on", 3, DriveState.SWITCHED_ON),
    (CW_ENABLE_OPERATION, "enable operation", 4, DriveState.OPERATION_ENABLED),
    (CW_SWITCH_ON, "disable operation", 5, DriveState.SWITCHED_ON),
    (CW_SHUTDOWN, "shutdown", 6, DriveState.READY_TO_SWITCH_ON),
    (CW_DISABLE_VOLTAGE, "disable voltage", 7, DriveState.SWITCH_ON_DISABLED),
)
_READABLE = ("ro", "rw", "rwr", "rww", "const")


def decode_statusword(sw: int) -> list[str]:
    """The names of the statusword bits that are set."""
    return [name for bit, name in enumerate(SW_BITS) if sw >> bit & 1]


def error_code_text(code: int) -> str:
    """The CiA 301 / 402 meaning of an error code (0x603F, EMCY), as canopen names its ranges."""
    if code == 0:
        return "no error"
    from canopen.emcy import EmcyError

    return EmcyError(code, 0, b"", 0.0).get_desc() or "manufacturer-specific or unknown"


def abort_text(code: int) -> str:
    from canopen.sdo.exceptions import SdoAbortedError

    return str(SdoAbortedError(code))


@dataclass
class NodeReport:
    """What one node answered."""

    node: int
    nmt_state: str = "?"
    heartbeat_seen: bool = False
    device_type: int | None = None
    profile: int | None = None
    identity: dict[str, int] = field(default_factory=dict)
    identity_mismatch: list[str] = field(default_factory=list)
    objects_checked: int = 0
    objects_refused: list[str] = field(default_factory=list)
    values_differing: list[str] = field(default_factory=list)
    #: 0x1003, the newest first: {"code", "name", "extra"} each (None: the device has no 0x1003 or refused it)
    error_history: list[dict[str, Any]] | None = None
    walk: list[dict[str, Any]] = field(default_factory=list)
    walk_ok: bool | None = None
    walk_message: str = ""

    @property
    def ok(self) -> bool:
        return (
            self.profile == 402
            and not self.identity_mismatch
            and not self.objects_refused
            and self.walk_ok is not False
        )


@dataclass
class ScanReport:
    interface: str
    channel: str
    eds: str
    heard: dict[int, str]  # node -> NMT state from boot-up / heartbeat frames heard while listening
    nodes: list[NodeReport]
    expected: list[int]
    can_log: str = ""

    @property
    def missing(self) -> list[int]:
        found = {r.node for r in self.nodes}
        return [n for n in self.expected if n not in found]

    @property
    def ok(self) -> bool:
        return not self.missing and all(r.ok for r in self.nodes)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["missing"] = self.missing
        d["ok"] = self.ok
        for r, rd in zip(self.nodes, d["nodes"], strict=True):
            rd["ok"] = r.ok
        return d

    def text(self) -> str:
        lines = [
            f"bus {self.interface} {self.channel}: {len(self.nodes)} node(s) answered SDO "
            f"({', '.join(str(r.node) for r in self.nodes) or 'none'}); EDS {self.eds}"
        ]
        if self.missing:
            lines.append(f"  MISSING: node(s) {', '.join(map(str, self.missing))} did not answer")
        for r in self.nodes:
            ident = r.identity
            lines.append(
                f"node {r.node}: NMT {r.nmt_state}{'' if r.heartbeat_seen else ' (no heartbeat)'}; device type "
                + (f"0x{r.device_type:08X} (profile {r.profile})" if r.device_type is not None else "?")
                + "; vendor 0x{:08X} product 0x{:08X} revision 0x{:08X} serial 0x{:08X}".format(
                    ident.get("vendor", 0), ident.get("product", 0), ident.get("revision", 0), ident.get("serial", 0)
                )
            )
            for m in r.identity_mismatch:
                lines.append(f"  identity differs from the EDS: {m}")
            lines.append(
                f"  EDS: {r.objects_checked} readable object(s) uploaded, {len(r.objects_refused)} refused"
                + (f", {len(r.values_differing)} differ from the EDS's constant" if r.values_differing else "")
            )
            for m in r.objects_refused + r.values_differing:
                lines.append(f"    {m}")
            if r.error_history is not None:
                from kejia_arm.control.can.error_history import ErrorEntry, history_text

                lines.append(f"  error history 0x1003: {history_text([ErrorEntry(**e) for e in r.error_history])}")
            for st in r.walk:
                lines.append(
                    f"  {st['step']:<22} cw 0x{st['controlword']:04X} -> sw 0x{st['statusword']:04X} "
                    f"{st['state']:<22} 0x603F 0x{st['error_code']:04X} ({st['error_text']}) "
                    f"{st['ms']:.0f} ms {'ok' if st['ok'] else 'FAILED'}"
                )
                lines.append(f"      bits: {', '.join(st['bits']) or 'none'}")
            if r.walk_ok is not None:
                why = f": {r.walk_message}" if r.walk_message else ""
                lines.append(f"  CiA 402 walk: {'ok' if r.walk_ok else 'FAILED'}{why}")
        lines.append("bring-up: " + ("ok" if self.ok else "PROBLEMS (see above)"))
        if self.can_log:
            lines.append(f"CAN log {self.can_log}")
        return "\n".join(lines)


class _Heartbeats(can.Listener):
    def __init__(self) -> None:
        self.seen: dict[int, int] = {}
        self.lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        if 0x701 <= msg.arbitration_id <= 0x77F and len(msg.data) == 1 and not msg.is_remote_frame:
            with self.lock:
                self.seen[msg.arbitration_id - 0x700] = msg.data[0] & 0x7F


def scan(
    config: BusConfig,
    *,
    eds: str | Path = EDS_PATH,
    expected: tuple[int, ...] = (),
    listen_s: float = 0.3,
    sdo_timeout: float = 0.3,
    walk: bool = False,
    timeout_s: float = 1.0,
    hold_s: float = 0.1,
    log_path: str | Path | None = None,
    network: Any = None,
) -> ScanReport:
    """Scan the bus and (``walk``) walk every drive found through CiA 402; see the module doc.

    ``network``: an already connected canopen ``Network`` to use instead of opening ``config``.
    """
    import canopen

    for name, v in (("listen", listen_s), ("sdo timeout", sdo_timeout), ("timeout", timeout_s), ("hold", hold_s)):
        if not (v == v and 0 <= v <= 60):
            raise InputError(f"{name} must be within 0..60 s, got {v}")
    eds = Path(eds)
    load_object_dictionary(1, eds)  # refuse an unreadable EDS before opening anything
    stack = contextlib.ExitStack()
    if network is None:
        network = stack.enter_context(recorded_network(config, log_path, make_log_folder=True))
    hb = _Heartbeats()
    network.notifier.add_listener(hb)
    try:
        time.sleep(listen_s)
        network.scanner.reset()
        network.scanner.search()
        t_end = time.monotonic() + max(sdo_timeout, 0.2)
        while time.monotonic() < t_end:
            time.sleep(0.02)
        found = sorted(set(network.scanner.nodes))
        with hb.lock:
            heard = {n: NMT_STATES.get(s, f"0x{s:02X}") for n, s in hb.seen.items()}
        reports = []
        for n in found:
            od = load_object_dictionary(n, eds)
            node = canopen.RemoteNode(n, od)
            node.sdo.RESPONSE_TIMEOUT = sdo_timeout
            node.sdo.MAX_RETRIES = 2
            network.add_node(node)
            reports.append(_identify(node, od, hb, sdo_timeout))
        if walk:
            for r in reports:
                if r.profile == 402:
                    _walk(network[r.node], r, timeout_s=timeout_s, hold_s=hold_s)
        return ScanReport(
            config.transport,
            config.channel,
            str(eds),
            heard,
            reports,
            list(expected),
            str(log_path) if log_path else "",
        )
    finally:
        try:
            network.notifier.remove_listener(hb)
        except (ValueError, AttributeError):
            pass
        stack.close()  # an own bus: the network disconnected, the bus shut down


def _identify(node: Any, od: Any, hb: _Heartbeats, sdo_timeout: float) -> NodeReport:
    import canopen

    r = NodeReport(node.id)
    try:
        r.device_type = int(node.sdo[0x1000].raw)
        r.profile = r.device_type & 0xFFFF
    except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
        r.objects_refused.append(f"0x1000 device type: {e}")
    for sub, key in ((1, "vendor"), (2, "product"), (3, "revision"), (4, "serial")):
        try:
            r.identity[key] = int(node.sdo[0x1018][sub].raw)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError, KeyError) as e:
            r.objects_refused.append(f"0x1018 sub {sub} ({key}): {e}")
    info = od.device_information
    for key, want in (
        ("vendor", info.vendor_number),
        ("product", info.product_number),
        ("revision", info.revision_number),
    ):
        if want is not None and key in r.identity and r.identity[key] != int(want):
            r.identity_mismatch.append(f"{key} 0x{r.identity[key]:08X}, EDS 0x{int(want):08X}")
    for obj in od.values():
        single = isinstance(obj, canopen.objectdictionary.ODVariable)
        for var in [obj] if single else list(obj.values()):
            if var.access_type not in _READABLE or var.index in (0x1000, 0x1018):
                continue
            where = f"0x{var.index:04X}" + ("" if single else f" sub {var.subindex}")
            r.objects_checked += 1
            try:
                data = node.sdo.upload(var.index, var.subindex)
            except canopen.SdoAbortedError as e:
                r.objects_refused.append(f"{where} {var.name}: refused, {abort_text(e.code)}")
                continue
            except canopen.SdoCommunicationError as e:
                r.objects_refused.append(f"{where} {var.name}: no answer ({e})")
                continue
            if var.access_type == "const" and var.default is not None:
                try:
                    value = var.decode_raw(data)
                except Exception:  # noqa: BLE001 - a length the EDS does not expect
                    r.values_differing.append(
                        f"{where} {var.name}: {len(data)} bytes, the EDS type needs {len(var) // 8}"
                    )
                    continue
                if value != var.default:
                    r.values_differing.append(f"{where} {var.name}: {value!r}, EDS constant {var.default!r}")
    if 0x1003 in od:
        from kejia_arm.control.can.error_history import read_error_history

        try:
            r.error_history = [asdict(e) for e in read_error_history(node.sdo)]
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
            r.objects_refused.append(f"0x1003 error history: {e}")
    # the NMT state from a heartbeat: heard while listening, or asked for by setting 0x1017 for a moment
    with hb.lock:
        state = hb.seen.get(node.id)
    if state is None:
        try:
            old = int(node.sdo[0x1017].raw)
            node.sdo[0x1017].raw = 100
            t_end = time.monotonic() + 0.35
            while time.monotonic() < t_end and state is None:
                time.sleep(0.01)
                with hb.lock:
                    state = hb.seen.get(node.id)
            node.sdo[0x1017].raw = old
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError, KeyError):
            pass
    else:
        r.heartbeat_seen = True
    if state is not None:
        r.nmt_state = NMT_STATES.get(state, f"0x{state:02X}")
        r.heartbeat_seen = True
    return r


def _walk(node: Any, r: NodeReport, *, timeout_s: float, hold_s: float) -> None:
    """One drive through CiA 402, one transition at a time (see the module doc)."""
    import canopen

    def read() -> tuple[int, int]:
        sw = int(node.sdo[0x6041].raw)
        code = int(node.sdo[0x603F].raw) if 0x603F in node.object_dictionary else 0
        return sw, code

    def step(name: str, cw: int | None, want: DriveState, transition: int | None) -> bool:
        t0 = time.monotonic()
        if cw is not None:
            node.sdo[0x6040].raw = cw
        while True:
            sw, code = read()
            s = state_of(sw)
            if s is want or time.monotonic() - t0 >= timeout_s:
                break
            time.sleep(0.005)
        ok = s is want
        r.walk.append(
            {
                "step": name + (f" ({transition})" if transition else ""),
                "controlword": cw if cw is not None else 0,
                "statusword": sw,
                "state": s.value if s else "?",
                "bits": decode_statusword(sw),
                "error_code": code,
                "error_text": error_code_text(code),
                "expected": want.value,
                "ms": 1e3 * (time.monotonic() - t0),
                "ok": ok,
            }
        )
        if not ok:
            r.walk_ok = False
            r.walk_message = (
                f"{name} ({transition}) timed out after {1e3 * timeout_s:.0f} ms: stuck in "
                f"{s.value if s else f'an undefined state (0x{sw:04X})'}, expected {want.value}; "
                f"0x603F 0x{code:04X} ({error_code_text(code)})"
            )
        return ok

    try:
        sw, code = read()
        s = state_of(sw)
        if s in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            node.sdo[0x6040].raw = 0  # a rising edge of bit 7 is needed
            if not step(f"fault reset (was 0x{code:04X})", CW_FAULT_RESET, DriveState.SWITCH_ON_DISABLED, 15):
                return
        elif s is not DriveState.SWITCH_ON_DISABLED:
            if not step("disable voltage", CW_DISABLE_VOLTAGE, DriveState.SWITCH_ON_DISABLED, None):
                return
        else:
            step("initial state", None, DriveState.SWITCH_ON_DISABLED, None)
        if 0x607A in node.object_dictionary and 0x6064 in node.object_dictionary:
            # enable holding the joint where it is: CSP, target = actual position
            node.sdo[0x6060].raw = MODE_CSP
            node.sdo[0x607A].raw = int(node.sdo[0x6064].raw)
        for cw, name, transition, want in WALK:
            if not step(name, cw, want, transition):
                node.sdo[0x6040].raw = CW_DISABLE_VOLTAGE  # leave it disabled whatever happened
                return
            if want is DriveState.OPERATION_ENABLED:
                time.sleep(hold_s)
        r.walk_ok = True
    except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
        r.walk_ok = False
        r.walk_message = f"SDO failed during the walk: {e}"
        try:
            node.sdo[0x6040].raw = CW_DISABLE_VOLTAGE
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError):
            pass


def check_transport_error(report: ScanReport) -> None:
    """Raise :class:`TransportError` when no node answered at all (a wrong channel or bit rate, most often)."""
    if not report.nodes:
        raise TransportError(
            f"no node answered SDO on {report.interface} {report.channel} (check the channel, the bit rate "
            "and the termination)"
        )

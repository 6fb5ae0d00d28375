"""Parameter snapshots of the drives: upload, save as DCF, compare, restore. No Drake, no control loop.

* :func:`take_snapshot` uploads by SDO every readable object (access ro, rw, rwr, rww, const) of a node's
  object dictionary; what the drive refuses is kept with its SDO abort text.
* :func:`write_dcf` writes one node's snapshot as a device configuration file (CiA 306 DCF: the EDS's
  sections with ``ParameterValue=`` for each uploaded value, ``[DeviceComissioning]`` with the node id and
  bit rate), through canopen's ``export_dcf``; :func:`read_dcf` reads one back (canopen's ``import_od``).
  canopen writes a value as ``0x`` + its hexadecimal digits, which for a negative number gives ``0x-1F4``,
  a text its own reader (and CiA 306) does not take: every value is therefore handed to it as its text
  already (``value_raw``: decimal for signed types, ``0x..`` for unsigned ones). Its time stamps put the
  month where the minutes go; the file information is given here instead.
* :func:`diff_snapshots`: what differs between two snapshots, by index:sub and name, old -> new.
* :func:`restore_snapshot` downloads the writable objects of a snapshot to a drive that is not enabled,
  reads each back and reports what did not take; read-only objects are not written (those that differ are
  listed as refused), nor the commands and records that are not parameters (controlword, set-points and
  offsets, the error history). PDO parameters follow CiA 301's order: the PDO made invalid (COB-ID bit 31),
  its mapping count 0, the entries, the count, then its COB-ID; 0x1019 only while 0x1006 is 0.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kejia_arm.control.can.cia402 import DriveState, state_of
from kejia_arm.errors import InputError

READABLE = ("ro", "rw", "rwr", "rww", "const")
WRITABLE = ("rw", "rww", "wo")
#: writable objects that are commands or records rather than parameters: never restored
NOT_PARAMETERS = {
    0x6040: "controlword: a command",
    0x6071: "target torque: a set-point",
    0x607A: "target position: a set-point",
    0x60B1: "velocity offset: a set-point",
    0x60B2: "torque offset: a set-point",
    0x1003: "error history: a record (cleared on request, not restored)",
}
PDO_COMM = (range(0x1400, 0x1600), range(0x1800, 0x1A00))
PDO_MAP = (range(0x1600, 0x1800), range(0x1A00, 0x1C00))
COB_INVALID = 0x8000_0000

Key = tuple[int, int]


def key_text(key: Key, single: bool = False) -> str:
    return f"0x{key[0]:04X}" if single else f"0x{key[0]:04X}.{key[1]}"


@dataclass
class Snapshot:
    """One node's uploaded values by (index, subindex), and what it refused; ``od`` names the objects."""

    node: int
    od: Any
    values: dict[Key, Any] = field(default_factory=dict)
    refused: dict[Key, str] = field(default_factory=dict)
    source: str = ""

    def variable(self, key: Key) -> Any:
        obj = self.od[key[0]]
        return obj if _single(obj) else obj[key[1]]

    def name(self, key: Key) -> str:
        obj = self.od[key[0]]
        return obj.name if _single(obj) else f"{obj.name} / {obj[key[1]].name}"

    def label(self, key: Key) -> str:
        return f"{key_text(key, _single(self.od[key[0]]))} {self.name(key)}"


def _single(obj: Any) -> bool:
    import canopen

    return isinstance(obj, canopen.objectdictionary.ODVariable)


def _variables(od: Any) -> list[Any]:
    out = []
    for obj in od.values():
        out += [obj] if _single(obj) else list(obj.values())
    return out


def take_snapshot(node: Any, *, source: str = "") -> Snapshot:
    """Upload every readable object of ``node`` (a canopen ``RemoteNode``) by SDO."""
    import canopen

    from kejia_arm.control.can.bring_up import abort_text

    snap = Snapshot(int(node.id), node.object_dictionary, source=source)
    for var in _variables(node.object_dictionary):
        if var.access_type not in READABLE:
            continue
        key = (var.index, var.subindex)
        try:
            snap.values[key] = var.decode_raw(node.sdo.upload(var.index, var.subindex))
        except canopen.SdoAbortedError as e:
            snap.refused[key] = f"refused: {abort_text(e.code)}"
        except canopen.SdoCommunicationError as e:
            snap.refused[key] = f"no answer ({e})"
        except Exception as e:  # noqa: BLE001 - a length the dictionary does not expect: reported, not fatal
            snap.refused[key] = f"cannot decode: {e}"
    return snap


def _text(var: Any, value: Any) -> str:
    from canopen.objectdictionary import datatypes

    if var.data_type in (datatypes.OCTET_STRING, datatypes.DOMAIN):
        return bytes(value).hex()
    if var.data_type in (datatypes.VISIBLE_STRING, datatypes.UNICODE_STRING):
        return str(value)
    if var.data_type in datatypes.FLOAT_TYPES:
        return repr(float(value))
    if var.data_type in datatypes.SIGNED_TYPES:
        return str(int(value))
    return f"0x{int(value):X}"


def write_dcf(snap: Snapshot, path: str | Path, *, bitrate: int | None = None, force: bool = False) -> Path:
    """Write ``snap`` as a CiA 306 DCF at ``path`` (never over an existing file unless ``force``)."""
    import copy

    from canopen.objectdictionary.eds import export_dcf

    path = Path(path)
    if path.exists() and not force:
        raise InputError(f"{path} exists; not overwriting a snapshot (--force replaces it)")
    od = copy.deepcopy(snap.od)
    for var in _variables(od):
        var.value_raw = None
        var.value = None
        key = (var.index, var.subindex)
        if key in snap.values:
            var.value_raw = _text(var, snap.values[key])
    od.node_id = snap.node
    if bitrate:
        od.bitrate = int(bitrate)
    stamp = time.localtime()
    lines = [f"parameter snapshot of node {snap.node}" + (f" on {snap.source}" if snap.source else "")]
    lines += [f"not uploaded: {snap.label(k)}: {why}" for k, why in sorted(snap.refused.items())]
    od.comments = "\n".join(lines)
    info = {
        "FileName": path.name,
        "FileVersion": 1,
        "FileRevision": 0,
        "CreationDate": time.strftime("%m-%d-%Y", stamp),
        "CreationTime": time.strftime("%I:%M%p", stamp),
        "ModificationDate": time.strftime("%m-%d-%Y", stamp),
        "ModificationTime": time.strftime("%I:%M%p", stamp),
        "CreatedBy": "kejia-arm drives snapshot",
        "Description": lines[0],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        export_dcf(od, f, info)
    return path


def read_dcf(path: str | Path, node: int | None = None) -> Snapshot:
    """A snapshot read back from a DCF (its ``[DeviceComissioning]`` node id unless ``node`` is given)."""
    import configparser

    import canopen

    from kejia_arm.errors import ModelError

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such snapshot file")
    try:
        od = canopen.import_od(str(path), node)
    except (configparser.Error, OSError, ValueError, KeyError, TypeError, IndexError) as e:
        raise ModelError(f"{path}: not a readable DCF ({type(e).__name__})") from None
    if not od.node_id:
        raise InputError(f"{path}: the DCF names no node ([DeviceComissioning] NodeID)")
    snap = Snapshot(int(od.node_id), od, source=str(path))
    for var in _variables(od):
        if var.value is not None:
            snap.values[(var.index, var.subindex)] = var.value
    return snap


@dataclass(frozen=True)
class Change:
    key: Key
    label: str  # "0x607F Max profile velocity"
    access: str
    old: Any  # None: not in the first snapshot
    new: Any  # None: not in the second

    def line(self) -> str:
        def show(v: Any) -> str:
            return "(absent)" if v is None else (f"{v} (0x{v:X})" if isinstance(v, int) and v > 9 else repr(v))

        return f"{self.label}: {show(self.old)} -> {show(self.new)}" + (
            " [read-only]" if self.access in ("ro", "const") else ""
        )

    def as_dict(self) -> dict[str, Any]:
        old, new = (v.hex() if isinstance(v, bytes) else v for v in (self.old, self.new))
        return {"object": key_text(self.key), "name": self.label, "access": self.access, "old": old, "new": new}


def diff_snapshots(a: Snapshot, b: Snapshot) -> list[Change]:
    """What differs from ``a`` to ``b``, in index order (an object uploaded in one only counts as changed)."""
    out = []
    for key in sorted(set(a.values) | set(b.values)):
        old, new = a.values.get(key), b.values.get(key)
        if old != new:
            s = a if key in a.values else b
            out.append(Change(key, s.label(key), s.variable(key).access_type, old, new))
    return out


@dataclass
class RestoreReport:
    node: int
    written: list[str] = field(default_factory=list)
    mismatched: list[str] = field(default_factory=list)  # read back differently, or the download refused
    refused: list[str] = field(default_factory=list)  # read-only objects whose snapshot value differs
    skipped: list[str] = field(default_factory=list)  # commands / records, not parameters

    @property
    def ok(self) -> bool:
        return not self.mismatched

    def as_dict(self) -> dict[str, Any]:
        return {
            "node": self.node,
            "ok": self.ok,
            "written": self.written,
            "mismatched": self.mismatched,
            "refused": self.refused,
            "skipped": self.skipped,
        }


def _order(keys: list[Key]) -> list[tuple[Key, str]]:
    """(key, step) in the order CiA 301 allows: step 'invalidate' / 'count0' / 'value'."""
    comm = [k for k in keys if any(k[0] in r for r in PDO_COMM)]
    maps = [k for k in keys if any(k[0] in r for r in PDO_MAP)]
    rest = [k for k in keys if k not in comm and k not in maps]
    steps: list[tuple[Key, str]] = [(k, "invalidate") for k in comm if k[1] == 1]
    steps += [(k, "count0") for k in maps if k[1] == 0]
    steps += [(k, "value") for k in maps if k[1] != 0] + [(k, "value") for k in maps if k[1] == 0]
    steps += [(k, "value") for k in comm if k[1] != 1] + [(k, "value") for k in comm if k[1] == 1]
    if (0x1019, 0) in rest and (0x1006, 0) in rest:  # the SYNC counter overflow only while the cycle is 0
        steps.append(((0x1006, 0), "count0"))
    steps += [(k, "value") for k in sorted(rest, key=lambda k: (k != (0x1019, 0), k))]
    return steps


def restore_snapshot(node: Any, snap: Snapshot) -> RestoreReport:
    """Download ``snap``'s writable parameters to ``node`` (a canopen ``RemoteNode`` of the same node id, not
    OPERATION ENABLED) and read each back; see the module doc."""
    import canopen

    from kejia_arm.control.can.bring_up import abort_text

    if int(node.id) != snap.node:
        raise InputError(f"snapshot of node {snap.node} cannot be restored to node {node.id}")
    rep = RestoreReport(snap.node)
    sw = int(node.sdo[0x6041].raw) if 0x6041 in node.object_dictionary else 0
    state = state_of(sw)
    if state in (DriveState.OPERATION_ENABLED, DriveState.QUICK_STOP_ACTIVE):
        assert state is not None
        raise InputError(f"node {snap.node} is {state.value}; disable it before restoring parameters")
    live = take_snapshot(node)
    todo = []
    for key, value in sorted(snap.values.items()):
        var = snap.variable(key)
        if key[0] in NOT_PARAMETERS:
            why = f"0x{key[0]:04X} {snap.od[key[0]].name}: {NOT_PARAMETERS[key[0]]}"
            if why not in rep.skipped:
                rep.skipped.append(why)
        elif var.access_type not in WRITABLE:
            if key in live.values and live.values[key] != value:
                rep.refused.append(
                    f"{snap.label(key)}: read-only, not restored ({live.values[key]!r}, snapshot {value!r})"
                )
        else:
            todo.append(key)
    for key, step in _order(todo):
        var, value = snap.variable(key), snap.values[key]
        if step == "invalidate":
            value = int(value) | COB_INVALID
        elif step == "count0":
            value = 0
        try:
            node.sdo.download(key[0], key[1], var.encode_raw(value))
        except canopen.SdoAbortedError as e:
            rep.mismatched.append(f"{snap.label(key)}: download refused: {abort_text(e.code)}")
        except canopen.SdoCommunicationError as e:
            rep.mismatched.append(f"{snap.label(key)}: no answer ({e})")
        else:
            if step == "value":
                rep.written.append(snap.label(key))
    failed = {m.split(":")[0] for m in rep.mismatched}
    for key in todo:
        label = snap.label(key)
        if label in failed:
            continue
        try:
            back = snap.variable(key).decode_raw(node.sdo.upload(key[0], key[1]))
        except (canopen.SdoAbortedError, canopen.SdoCommunicationError) as e:
            rep.mismatched.append(f"{label}: read-back failed ({e})")
            continue
        if back != snap.values[key]:
            rep.mismatched.append(f"{label}: wrote {snap.values[key]!r}, reads back {back!r}")
    return rep


def on_network(
    config: Any,
    nodes: tuple[int, ...],
    work: Any,
    *,
    eds: Any = None,
    log_path: Any = None,
    dcf: dict[int, Any] | None = None,
    sdo_timeout: float = 1.0,
) -> Any:
    """Open ``config`` (a :class:`~kejia_arm.control.can.can_transport.BusConfig`), log it to ``log_path``, add
    ``nodes`` as canopen ``RemoteNode`` s (their dictionary from ``dcf[node]`` where given, else the EDS) and
    return ``work({node: RemoteNode})``; the bus is closed whatever happens."""
    import canopen

    from kejia_arm.control.can.can_transport import recorded_network
    from kejia_arm.control.can.canopen_drive import EDS_PATH, load_object_dictionary

    with recorded_network(config, log_path) as network:
        remote = {}
        for n in nodes:
            od = (dcf or {}).get(n) or load_object_dictionary(n, eds or EDS_PATH)
            node = canopen.RemoteNode(n, od)
            node.sdo.RESPONSE_TIMEOUT = sdo_timeout
            node.sdo.MAX_RETRIES = 2
            network.add_node(node)
            remote[n] = node
        return work(remote)

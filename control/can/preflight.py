"""The pre-flight check: a trajectory against the limits the drives themselves hold, before anything moves.

Plain arrays in, no Drake: :class:`TrajectorySamples` holds a trajectory sampled in time (positions, rad;
velocities, rad/s; and, where they are known, the torques the inverse dynamics asks, N m), and
:func:`read_drive_limits` reads one joint drive's limits by SDO into a :class:`DriveLimits`:

=========  ============================  ==================  ==========================================
object     what                          drive unit          compared with
=========  ============================  ==================  ==========================================
0x607D.1   software position limit min   counts              round(q x counts/rad), as the PDO codec
0x607D.2   software position limit max   counts              the same
0x607F     max profile velocity          counts/s            abs(v) x counts/rad
0x6080     max motor speed               rpm (motor side)    abs(v) x gear ratio 0x6091 x 60 / 2 pi
0x6072     max torque                    per mille of 0x6076 abs(tau) x 10^6 / 0x6076 (mN m)
0x60C2     interpolation period          s (value x 10^idx)  the SYNC period
=========  ============================  ==================  ==========================================

counts/rad is 0x608F x 0x6091 / 2 pi, the scaling the master decodes 0x6064 with; 0x6076 is read at the
joint, as the rest of this stack reads it (a 0x6071 of 1000 is 0x6076 at the joint). The bus load of the
cycle is checked against its bound as one more item. :func:`check_trajectory` compares every sample with
every limit in the drive's own unit and returns a :class:`PreflightReport`: one :class:`PreflightItem` per
joint and object (the worst sample, its time, the limit), ``ok`` when none is exceeded, and the binding
item - the one exceeded by the largest share of its limit - named in one line by :meth:`PreflightReport.refusal`.
An object the drive does not have (its EDS lacks it) is reported as not checked, not refused.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError

#: the EMCY / SafetyFault code of a refusal: CiA 402 0x8612, reference limit
CODE_PREFLIGHT = 0x8612
#: two interpolation periods closer than this are the same (s)
PERIOD_TOLERANCE_S = 1e-9
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
OBJECT_NAMES = {
    "0x607D.1": "min position limit",
    "0x607D.2": "max position limit",
    "0x607F": "max profile velocity",
    "0x6080": "max motor speed",
    "0x6072": "max torque",
    "0x60C2": "interpolation period",
    "bus": "bus load",
}


@dataclass(frozen=True)
class TrajectorySamples:
    """A trajectory sampled at times ``t`` (N,): ``q`` (N, 6) rad, ``v`` (N, 6) rad/s, ``tau`` (N, 6) N m or
    None (torques not known: 0x6072 is then not checked)."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    tau: NDArray[np.float64] | None = None

    @staticmethod
    def of(t: ArrayLike, q: ArrayLike, v: ArrayLike, tau: ArrayLike | None = None) -> TrajectorySamples:
        """Checked copies: finite, one row per time, six columns; otherwise a one-line :class:`InputError`."""
        tt = np.asarray(t, dtype=float).reshape(-1)
        out: list[NDArray[np.float64] | None] = []
        for name, x in (("q", q), ("v", v), ("tau", tau)):
            if x is None:
                out.append(None)
                continue
            a = np.asarray(x, dtype=float)
            if a.ndim != 2 or a.shape != (tt.size, 6):
                raise InputError(f"pre-flight: {name} must be ({tt.size}, 6) samples, got shape {a.shape}")
            out.append(a)
        if tt.size == 0:
            raise InputError("pre-flight: the trajectory has no samples")
        arrays: list[tuple[str, NDArray[np.float64] | None]] = [
            ("t", tt),
            ("q", out[0]),
            ("v", out[1]),
            ("tau", out[2]),
        ]
        for name, arr in arrays:
            if arr is not None and not np.all(np.isfinite(arr)):
                raise InputError(f"pre-flight: {name} has a non-finite sample")
        q_, v_ = out[0], out[1]
        assert q_ is not None and v_ is not None
        return TrajectorySamples(tt, q_, v_, out[2])


@dataclass(frozen=True)
class DriveLimits:
    """One joint drive's limits as it holds them (None: the drive has no such object)."""

    joint: int  # 1..6
    node: int
    counts_per_rad: float  # 0x608F x 0x6091 / 2 pi
    gear_ratio: float  # 0x6091 motor revolutions per shaft revolution
    rated_mNm: float  # 0x6076, at the joint
    position_min: int | None = None  # 0x607D sub 1, counts
    position_max: int | None = None  # 0x607D sub 2, counts
    max_profile_velocity: int | None = None  # 0x607F, counts/s
    max_motor_speed: int | None = None  # 0x6080, rpm
    max_torque: int | None = None  # 0x6072, per mille of 0x6076
    interpolation_period_s: float | None = None  # 0x60C2


@dataclass(frozen=True)
class PreflightItem:
    """One limit of one drive against the trajectory's worst sample (``value`` in ``unit``; ``t`` its time)."""

    joint: int | None
    node: int | None
    object: str  # e.g. "0x607F", "0x607D.2", "bus"
    value: float | None
    limit: float | None
    unit: str
    t: float | None = None
    ok: bool = True
    checked: bool = True
    note: str = ""

    @property
    def name(self) -> str:
        return OBJECT_NAMES.get(self.object, self.object)

    @property
    def excess(self) -> float:
        """How far past the limit, as a share of the limit's size (0 when within)."""
        if self.ok or self.value is None or self.limit is None:
            return 0.0
        return abs(self.value - self.limit) / max(abs(self.limit), 1.0)

    def where(self) -> str:
        return "bus" if self.joint is None else f"joint {self.joint} (drive {self.node})"

    def line(self) -> str:
        if not self.checked:
            return f"{self.where()}: {self.object} {self.name}: not checked ({self.note})"
        if self.object == "0x60C2":
            verb = "matches" if self.ok else "differs from"
            return (
                f"{self.where()}: 0x60C2 interpolation period {_num(self.value)} s {verb} the SYNC period "
                f"{_num(self.limit)} s"
            )
        if self.object == "bus":
            verb = "within" if self.ok else "beyond"
            return f"bus: load {self.value:.1f} {self.unit} is {verb} the bound {self.limit:.0f} %"
        at = f" at t = {self.t:.3f} s" if self.t is not None else ""
        low = self.object == "0x607D.1"
        what = ("lowest " if low else "highest ") + ("sample" if self.joint is not None else "")
        verb = "within" if self.ok else ("below" if low else "beyond")
        return (
            f"{self.where()}: {self.object} {self.name}: {what.strip()} {_num(self.value)} {self.unit}{at} is {verb} "
            f"the limit {_num(self.limit)} {self.unit}"
        )


def _num(x: float | None) -> str:
    if x is None:
        return "?"
    if float(x).is_integer() and abs(x) < 1e15:
        return f"{int(x)}"
    return f"{x:.6g}"


@dataclass
class PreflightReport:
    """One check's outcome: an item per joint and object, the samples checked, and the drives' ``limits`` it was
    checked against (as read by SDO; a later trajectory can be checked against them without reading again)."""

    items: list[PreflightItem] = field(default_factory=list)
    samples: int = 0
    torques_checked: bool = False
    limits: list[DriveLimits] = field(default_factory=list)

    @property
    def failed(self) -> list[PreflightItem]:
        return [i for i in self.items if not i.ok]

    @property
    def ok(self) -> bool:
        return not self.failed

    @property
    def binding(self) -> PreflightItem | None:
        """The exceeded item with the largest excess (None when all are within)."""
        bad = self.failed
        return max(bad, key=lambda i: i.excess) if bad else None

    def refusal(self, what: str = "") -> str:
        """One line naming the binding item ("" when none is exceeded); ``what`` names the trajectory, e.g.
        ``" segment transport"`` gives ``pre-flight refused segment transport: joint ...``."""
        b = self.binding
        if b is None:
            return ""
        more = len(self.failed) - 1
        return f"pre-flight refused{what}: {b.line()}" + (f"; {more} more limit(s) exceeded" if more else "")

    @property
    def closest(self) -> PreflightItem | None:
        """The checked upper-bound item nearest its limit (the largest value / limit)."""
        up = [i for i in self.items if i.checked and i.object not in ("0x607D.1", "0x60C2") and i.limit]
        return max(up, key=lambda i: (i.value or 0.0) / abs(i.limit or 1.0)) if up else None

    def summary(self) -> str:
        """One line: the outcome and the binding (refused) or the closest (passed) item."""
        if not self.ok:
            return self.refusal()
        c = self.closest
        n = sum(i.checked for i in self.items)
        near = f"; closest: {c.line()}" if c is not None else ""
        return f"pre-flight ok: {self.samples} samples against {n} limits{near}"

    def text(self) -> str:
        head = (
            f"pre-flight: {self.samples} samples, {sum(i.checked for i in self.items)} limits checked"
            + ("" if self.torques_checked else " (torques not given: 0x6072 not checked)")
            + (": ok" if self.ok else f": REFUSED ({len(self.failed)} exceeded)")
        )
        return "\n".join([head] + [f"  {i.line()}" for i in self.items])

    def as_dict(self) -> dict[str, Any]:
        b = self.binding
        return {
            "ok": self.ok,
            "samples": self.samples,
            "torques_checked": self.torques_checked,
            "binding": None if b is None else {**asdict(b), "name": b.name},
            "refusal": self.refusal() or None,
            "items": [{**asdict(i), "name": i.name} for i in self.items],
            "limits": [asdict(d) for d in self.limits],
        }


def _upper(
    joint: int, node: int, obj: str, values: NDArray[np.float64], t: NDArray[np.float64], limit: float | None, unit: str
) -> PreflightItem:
    if limit is None:
        return PreflightItem(joint, node, obj, None, None, unit, checked=False, note="the drive has no such object")
    k = int(np.argmax(values))
    return PreflightItem(joint, node, obj, float(values[k]), float(limit), unit, float(t[k]), bool(values[k] <= limit))


def check_trajectory(
    samples: TrajectorySamples,
    drives: Sequence[DriveLimits],
    *,
    sync_period_s: float,
    bus_load: float | None = None,
    bus_load_bound: float | None = None,
) -> PreflightReport:
    """Every sample of ``samples`` against every limit of ``drives`` (joint ``d.joint`` is column
    ``d.joint - 1``), the interpolation periods against ``sync_period_s`` and ``bus_load`` (worst case,
    fraction of the bit rate) against ``bus_load_bound``; see the module doc."""
    if not (np.isfinite(sync_period_s) and sync_period_s > 0):
        raise InputError(f"pre-flight: the SYNC period must be a positive number of s, got {sync_period_s}")
    s = samples
    rep = PreflightReport(samples=int(s.t.size), torques_checked=s.tau is not None, limits=list(drives))
    for d in drives:
        if not 1 <= d.joint <= 6:
            raise InputError(f"pre-flight: joint {d.joint} does not exist (joints 1..6)")
        i = d.joint - 1
        counts = np.round(s.q[:, i] * d.counts_per_rad)
        if d.position_min is None:
            rep.items.append(_upper(d.joint, d.node, "0x607D.1", counts, s.t, None, "counts"))
        else:
            k = int(np.argmin(counts))
            ok = bool(counts[k] >= d.position_min)
            rep.items.append(
                PreflightItem(
                    d.joint, d.node, "0x607D.1", float(counts[k]), float(d.position_min), "counts", float(s.t[k]), ok
                )
            )
        rep.items.append(_upper(d.joint, d.node, "0x607D.2", counts, s.t, d.position_max, "counts"))
        speed = np.abs(s.v[:, i])
        rep.items.append(
            _upper(d.joint, d.node, "0x607F", speed * d.counts_per_rad, s.t, d.max_profile_velocity, "counts/s")
        )
        rep.items.append(
            _upper(d.joint, d.node, "0x6080", speed * (d.gear_ratio * RPM_PER_RAD_S), s.t, d.max_motor_speed, "rpm")
        )
        if s.tau is None:
            rep.items.append(
                PreflightItem(
                    d.joint,
                    d.node,
                    "0x6072",
                    None,
                    d.max_torque,
                    "per mille",
                    checked=False,
                    note="the trajectory's torques are not known",
                )
            )
        else:
            permille = np.abs(s.tau[:, i]) * (1e6 / d.rated_mNm)
            rep.items.append(_upper(d.joint, d.node, "0x6072", permille, s.t, d.max_torque, "per mille"))
        if d.interpolation_period_s is None:
            rep.items.append(
                PreflightItem(
                    d.joint,
                    d.node,
                    "0x60C2",
                    None,
                    sync_period_s,
                    "s",
                    checked=False,
                    note="the drive has no such object",
                )
            )
        else:
            ok = abs(d.interpolation_period_s - sync_period_s) <= PERIOD_TOLERANCE_S
            rep.items.append(
                PreflightItem(d.joint, d.node, "0x60C2", d.interpolation_period_s, sync_period_s, "s", ok=ok)
            )
    if bus_load is not None and bus_load_bound is not None:
        rep.items.append(
            PreflightItem(
                None,
                None,
                "bus",
                100 * bus_load,
                100 * bus_load_bound,
                "% worst case",
                ok=bool(bus_load <= bus_load_bound),
            )
        )
    return rep


def read_drive_limits(node: Any, joint: int, counts_per_rad: float, rated_mNm: float) -> DriveLimits:
    """One joint drive's limits by SDO (``node``: a canopen ``RemoteNode``; the scaling as the set-up read it).
    An object the node's dictionary lacks is None."""
    from kejia_arm.control.can.canopen_drive import period_from_entries

    od, sdo = node.object_dictionary, node.sdo

    def get(index: int, sub: int | None = None) -> int | None:
        if index not in od:
            return None
        return int(sdo[index].raw if sub is None else sdo[index][sub].raw)

    gear = 1.0
    if 0x6091 in od:
        gear = int(sdo[0x6091][1].raw) / int(sdo[0x6091][2].raw)
    period = None
    if 0x60C2 in od:
        period = period_from_entries(int(sdo[0x60C2][1].raw), int(sdo[0x60C2][2].raw))
    return DriveLimits(
        joint,
        int(node.id),
        float(counts_per_rad),
        float(gear),
        float(rated_mNm),
        get(0x607D, 1),
        get(0x607D, 2),
        get(0x607F),
        get(0x6080),
        get(0x6072),
        period,
    )


def preflight_over_sdo(
    samples: TrajectorySamples,
    nodes: Mapping[int, Any],
    arm_nodes: Sequence[int],
    scaling: Mapping[int, Any],
    *,
    sync_period_s: float,
    bus_load: float | None = None,
    bus_load_bound: float | None = None,
) -> tuple[PreflightReport, list[DriveLimits]]:
    """Read every joint drive's limits by SDO and check ``samples`` against them (``scaling``: node ->
    :class:`~kejia_arm.control.can.canopen_drive.AxisScaling`)."""
    drives = [
        read_drive_limits(nodes[n], j + 1, scaling[n].counts_per_unit, scaling[n].rated)
        for j, n in enumerate(arm_nodes)
    ]
    rep = check_trajectory(
        samples, drives, sync_period_s=sync_period_s, bus_load=bus_load, bus_load_bound=bus_load_bound
    )
    return rep, drives


def master_preflight(master: Any) -> PreflightReport | None:
    """The pre-flight of a :class:`~kejia_arm.control.can.master.CanMaster` during its set-up: its
    ``preflight`` samples (nothing to do when None) against its joint drives (read by SDO), its SYNC period
    and its bus load; the report goes to its ``preflight_report`` (its ``limits``: what the drives held, for
    later trajectories of the run, checked without SDO while the PDOs cycle) and its event log. A refusal is a
    :class:`~kejia_arm.errors.SafetyFault` naming the binding limit (code :data:`CODE_PREFLIGHT`), raised
    before any drive is started."""
    from kejia_arm.errors import SafetyFault

    if master.preflight is None:
        return None
    rep, _ = preflight_over_sdo(
        master.preflight,
        master.nodes,
        master.arm_nodes,
        master.scaling,
        sync_period_s=master.period,
        bus_load=master.bus_load.load,
        bus_load_bound=master.bus_load.bound,
    )
    master.preflight_report = rep
    master._event(0, "preflight", rep.text(), ok=rep.ok)
    if rep.ok:
        return rep
    b = rep.binding
    err = SafetyFault(rep.refusal() + "; no drive enabled", node=b.node if b else None, code=CODE_PREFLIGHT)
    master._event(0, "fault", str(err), err.node, err.code, reaction="not enabled")
    raise err

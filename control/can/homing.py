"""Homing the joint drives from the master (CiA 402 homing mode 6), by SDO; no Drake, no control loop.

For each joint (:class:`JointHoming`, from the drive parameter file by :func:`homing_plan`) the drive is taken
to SWITCH ON DISABLED, then by SDO: 0x6060 = 6 (checked back in 0x6061), 0x6098 method, 0x6099 sub 1 / sub 2
speeds and 0x609A acceleration (in the drive's increments), 0x607C home offset; it is enabled (shutdown,
switch on, enable operation, each confirmed by the statusword) and started by a rising edge of controlword
bit 4 (0x0F then 0x1F). The joints home together. Every cycle the master sends a SYNC (the simulated drives'
time advances by SYNC; a real drive homes by itself and takes no harm from it) and reads each running joint's
statusword; bits 13, 12, 10 tell in progress / completed / error. A joint that has not finished within its
time-out (drive time: cycles x period) is reported with where it is stuck: its last statusword, what it means,
its state, its position and 0x603F. Whatever happens, every drive that was touched is disabled at the end
(disable voltage, confirmed), then its position and, where the EDS has it, the homed flag 0x2011 are read.

``lockstep``: the next cycle follows the last one's reads at once (the simulated drives in lock-step); else
cycles are paced at ``period_s`` of wall time.

Before a run (the master's set-up): :func:`home_before_run` homes the scenario's ``can.home_joints`` (or the
joints not homed) on the master's own nodes, and :func:`refuse_unhomed` enables nothing while a joint's drive
does not report homed (0x2011), unless ``can.require_homed`` is false. The home offset 0x607C has one source,
the drive parameter file's ``home_offset`` (rad), converted to counts by :func:`home_offset_counts` for the
homing and the run's start-up alike.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kejia_arm.control.can.canopen_drive import ARM_NODES, EDS_PATH, load_object_dictionary
from kejia_arm.control.can.cia402 import (
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    DriveState,
    state_of,
)
from kejia_arm.control.can.error_history import emcy_name
from kejia_arm.errors import InputError, SafetyFault

MODE_HOMING = 6
CW_HOMING_START = 0x10
SW_TARGET_REACHED, SW_HOMING_ATTAINED, SW_HOMING_ERROR = 1 << 10, 1 << 12, 1 << 13
HOMED_INDEX = 0x2011  # the project's drives: 1 once homed since power-up
#: CiA 402's reading of statusword bits 13, 12, 10 in homing mode
HOMING_STATUS = {
    (0, 0, 0): "homing in progress",
    (0, 0, 1): "homing not started or interrupted",
    (0, 1, 0): "homing attained, target not reached",
    (0, 1, 1): "homing completed",
    (1, 0, 0): "homing error, velocity not zero",
    (1, 0, 1): "homing error, velocity zero",
}
#: cycles each enabling transition may take before the joint is reported stuck there
TRANSITION_CYCLES = 50
#: plausible ranges of the run's own numbers
PERIOD_RANGE = (1e-3, 0.1)  # s
TIMEOUT_RANGE = (0.01, 3600.0)  # s per joint


def homing_status(sw: int) -> str:
    bits = (sw >> 13 & 1, sw >> 12 & 1, sw >> 10 & 1)
    return HOMING_STATUS.get(bits, f"reserved (bits 13, 12, 10 = {bits[0]}{bits[1]}{bits[2]})")


@dataclass(frozen=True)
class JointHoming:
    """One joint's homing set-up, in the drive's units: counts/s, counts/s^2, counts."""

    joint: int  # 1..6
    node: int
    method: int
    switch_speed: int
    zero_speed: int
    acceleration: int
    home_offset: int
    #: the joint's holding brake engage delay (s; None: no brake): closed before the power goes at the end
    brake_delay: float | None = None


def homing_plan(
    params: Any, joints: tuple[int, ...] = (1, 2, 3, 4, 5, 6), method: int | None = None
) -> list[JointHoming]:
    """The homing set-up of ``joints`` from a :class:`~kejia_arm.system.model.drive_parameters.DriveParameters`
    (rad units converted with each joint's encoder counts); ``method`` overrides the file's for all of them."""
    from kejia_arm.system.model.drive_parameters import HOMING_METHODS

    if method is not None and method not in HOMING_METHODS:
        raise InputError(f"--method {method} is not a CiA 402 homing method (1-14, 17-30, 33-35, 37)")
    out = []
    offsets = home_offset_counts(params)
    delays = np.asarray(getattr(params, "brake_engage_delay", np.full(6, np.nan)), dtype=float)
    for j in joints:
        if not 1 <= j <= 6:
            raise InputError(f"joint {j} does not exist (joints 1..6)")
        i = j - 1
        cpr = float(params.encoder_counts[i]) / (2 * np.pi)
        out.append(
            JointHoming(
                j,
                ARM_NODES[i],
                int(params.homing_method[i]) if method is None else int(method),
                int(round(params.homing_switch_speed[i] * cpr)),
                int(round(params.homing_zero_speed[i] * cpr)),
                int(round(params.homing_acceleration[i] * cpr)),
                int(offsets[i]),
                float(delays[i]) if np.isfinite(delays[i]) else None,
            )
        )
    return out


@dataclass
class HomingResult:
    joint: int
    node: int
    method: int
    ok: bool = False
    outcome: str = "not started"  # homed | error | timeout | fault | refused | not started
    statusword: int = 0
    status: str = ""
    state: str = ""
    position: int | None = None
    homed: bool | None = None  # 0x2011 where the EDS has it
    error_code: int = 0
    drive_time_s: float = 0.0
    message: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class _Joint:
    def __init__(self, plan: JointHoming, node: Any) -> None:
        self.plan = plan
        self.node = node
        self.result = HomingResult(plan.joint, plan.node, plan.method)
        self.touched = False
        self.running = False
        self.t0 = 0.0


def home_joints(
    network: Any,
    plans: list[JointHoming],
    *,
    eds: str | Path = EDS_PATH,
    period_s: float = 0.01,
    timeout_s: float = 60.0,
    lockstep: bool = False,
    sdo_timeout: float = 1.0,
    nodes: dict[int, Any] | None = None,
) -> list[HomingResult]:
    """Home the joints of ``plans`` on a connected canopen ``network`` (see the module doc); ``nodes``: the
    network's own ``RemoteNode`` of each (a master's), else one is added per joint."""
    import canopen

    for name, v, (lo, hi) in (("period", period_s, PERIOD_RANGE), ("timeout", timeout_s, TIMEOUT_RANGE)):
        if not (np.isfinite(v) and lo <= v <= hi):
            raise InputError(f"homing {name} must be within {lo:g}..{hi:g} s, got {v}")
    joints = []
    for p in plans:
        if nodes is not None:
            joints.append(_Joint(p, nodes[p.node]))
            continue
        node = canopen.RemoteNode(p.node, load_object_dictionary(p.node, eds))
        node.sdo.RESPONSE_TIMEOUT = sdo_timeout
        network.add_node(node)
        joints.append(_Joint(p, node))
    clock = _Cycles(network, period_s, lockstep)
    try:
        for j in joints:
            _prepare(j, clock)
        for j in joints:
            if j.running:
                _enable(j, clock)
        for j in joints:
            if j.running:
                j.node.sdo[0x6040].raw = CW_ENABLE_OPERATION | CW_HOMING_START  # bit 4: 0 -> 1
                j.t0 = clock.time
        while any(j.running for j in joints):
            clock.tick()
            for j in joints:
                if j.running:
                    _watch(j, clock, timeout_s)
    finally:
        for j in joints:
            if j.touched:
                _disable(j, clock)
    return [j.result for j in joints]


class _Cycles:
    """The master's SYNC: one per cycle; drive time is cycles x period."""

    def __init__(self, network: Any, period_s: float, lockstep: bool) -> None:
        self.network, self.period, self.lockstep = network, period_s, lockstep
        self.cycles = 0
        self._next = time.monotonic()

    @property
    def time(self) -> float:
        return self.cycles * self.period

    def tick(self) -> None:
        if not self.lockstep:
            self._next += self.period
            delay = self._next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                self._next = time.monotonic()
        self.network.sync.transmit()
        self.cycles += 1


def _read(j: _Joint) -> int:
    sw = int(j.node.sdo[0x6041].raw)
    r = j.result
    r.statusword, r.status = sw, homing_status(sw)
    s = state_of(sw)
    r.state = s.value if s else f"undefined (0x{sw:04X})"
    return sw


def _error_code(j: _Joint) -> int:
    try:
        return int(j.node.sdo[0x603F].raw) if 0x603F in j.node.object_dictionary else 0
    except Exception:  # noqa: BLE001 - only for the report
        return 0


def _stop(j: _Joint, outcome: str, message: str) -> None:
    r = j.result
    r.outcome, r.message, r.ok = outcome, message, outcome == "homed"
    j.running = False


def _prepare(j: _Joint, clock: _Cycles) -> None:
    """Disabled, mode 6, the homing objects written; a refusal is the joint's result."""
    import canopen

    p, sdo = j.plan, j.node.sdo
    try:
        j.touched = True
        sw = _read(j)
        if state_of(sw) in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            code = _error_code(j)
            j.result.error_code = code
            _stop(j, "fault", f"in FAULT, 0x603F 0x{code:04X} ({emcy_name(code)}); reset the fault first")
            return
        if state_of(sw) is not DriveState.SWITCH_ON_DISABLED:
            sdo[0x6040].raw = CW_DISABLE_VOLTAGE
        sdo[0x6060].raw = MODE_HOMING
        sdo[0x6098].raw = p.method
        sdo[0x6099][1].raw = p.switch_speed
        sdo[0x6099][2].raw = p.zero_speed
        sdo[0x609A].raw = p.acceleration
        sdo[0x607C].raw = p.home_offset
        if 0x60C2 in j.node.object_dictionary:  # the drive's cycle: the period of the master's SYNC
            from kejia_arm.control.can.canopen_drive import interpolation_period_entries

            value, index = interpolation_period_entries(clock.period)
            sdo[0x60C2][1].raw = value
            sdo[0x60C2][2].raw = index
        shown = int(sdo[0x6061].raw)
        if shown != MODE_HOMING:
            _stop(j, "refused", f"0x6061 shows mode {shown} after 0x6060 = 6")
            return
        j.running = True
    except canopen.SdoAbortedError as e:
        from kejia_arm.control.can.bring_up import abort_text

        _stop(j, "refused", f"the drive refused the homing set-up: {abort_text(e.code)}")
    except (canopen.SdoCommunicationError, KeyError) as e:
        _stop(j, "refused", f"homing set-up failed: {e}")


def _enable(j: _Joint, clock: _Cycles) -> None:
    """Transitions 2, 3, 4 by SDO, each confirmed within TRANSITION_CYCLES cycles."""
    for cw, name, want in (
        (CW_SHUTDOWN, "shutdown (2)", DriveState.READY_TO_SWITCH_ON),
        (CW_SWITCH_ON, "switch on (3)", DriveState.SWITCHED_ON),
        (CW_ENABLE_OPERATION, "enable operation (4)", DriveState.OPERATION_ENABLED),
    ):
        j.node.sdo[0x6040].raw = cw
        for _ in range(TRANSITION_CYCLES):
            if state_of(_read(j)) is want:
                break
            clock.tick()
        else:
            code = _error_code(j)
            j.result.error_code = code
            _stop(
                j,
                "refused",
                f"{name} timed out after {TRANSITION_CYCLES} cycles: stuck in {j.result.state}, expected "
                f"{want.value}; 0x603F 0x{code:04X} ({emcy_name(code)})",
            )
            return


def _watch(j: _Joint, clock: _Cycles, timeout_s: float) -> None:
    sw = _read(j)
    r = j.result
    r.drive_time_s = clock.time - j.t0
    done = sw & SW_TARGET_REACHED
    if state_of(sw) is not DriveState.OPERATION_ENABLED:
        r.error_code = _error_code(j)
        _stop(
            j,
            "fault",
            f"left OPERATION ENABLED while homing: {r.state}, 0x603F 0x{r.error_code:04X} ({emcy_name(r.error_code)})",
        )
    elif sw & SW_HOMING_ERROR and done:
        _stop(j, "error", f"method {j.plan.method}: {r.status} after {r.drive_time_s:.2f} s")
    elif sw & SW_HOMING_ATTAINED and done:
        _stop(j, "homed", f"method {j.plan.method}: {r.status} in {r.drive_time_s:.2f} s")
    elif r.drive_time_s >= timeout_s:
        pos = int(j.node.sdo[0x6064].raw)
        _stop(
            j,
            "timeout",
            f"method {j.plan.method} timed out after {timeout_s:g} s: statusword 0x{sw:04X} ({r.status}), "
            f"{r.state}, position {pos} counts",
        )


def _disable(j: _Joint, clock: _Cycles) -> None:
    """Bit 4 off; where the joint has a holding brake, the brake closed (0x60FE) and its engage delay waited while
    the drive still holds; disable voltage, confirmed by the statusword; the brake request cleared (the brake
    stays closed while unpowered); then the position and the homed flag."""
    import canopen

    try:
        enabled = j.result.state == DriveState.OPERATION_ENABLED.value
        j.node.sdo[0x6040].raw = CW_ENABLE_OPERATION if enabled else 0
        brake = j.plan.brake_delay is not None and 0x60FE in j.node.object_dictionary
        if brake:
            j.node.sdo[0x60FE][2].raw = 1  # bit 0 (the brake) handed to the master
            j.node.sdo[0x60FE][1].raw = 1  # set brake
            for _ in range(int(np.ceil((j.plan.brake_delay or 0.0) / clock.period - 1e-9)) + 1 if enabled else 0):
                clock.tick()
        j.node.sdo[0x6040].raw = CW_DISABLE_VOLTAGE
        for _ in range(TRANSITION_CYCLES):
            sw = int(j.node.sdo[0x6041].raw)
            if state_of(sw) in (DriveState.SWITCH_ON_DISABLED, DriveState.FAULT):
                break
            clock.tick()
        if brake:
            j.node.sdo[0x60FE][1].raw = 0
        j.result.position = int(j.node.sdo[0x6064].raw)
        if HOMED_INDEX in j.node.object_dictionary:
            j.result.homed = bool(j.node.sdo[HOMED_INDEX].raw)
        if j.result.ok and j.result.homed is False:
            _stop(j, "error", "the drive reports not homed (0x2011 = 0) after a completed homing")
    except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
        j.result.message += f"; disabling by SDO failed: {e}"


def home_over_bus(
    config: Any,
    plans: list[JointHoming],
    *,
    eds: str | Path = EDS_PATH,
    log_path: str | Path | None = None,
    **kw: Any,
) -> list[HomingResult]:
    """Open ``config`` (a :class:`~kejia_arm.control.can.can_transport.BusConfig`), log the CAN traffic to
    ``log_path`` (``.asc``) and run :func:`home_joints` on it."""
    from kejia_arm.control.can.can_transport import recorded_network

    load_object_dictionary(1, eds)  # refuse an unreadable EDS before opening anything
    with recorded_network(config, log_path) as network:
        return home_joints(network, plans, eds=eds, **kw)


def home_offset_counts(params: Any) -> np.ndarray:
    """0x607C per joint in the drive's counts: the drive parameter file's ``home_offset`` (rad) x its encoder
    counts per rad, rounded; the one conversion the homing and the run's start-up both use."""
    cpr = np.asarray(params.encoder_counts, dtype=float) / (2 * np.pi)
    return np.array([int(round(float(h) * c)) for h, c in zip(params.home_offset, cpr, strict=True)], dtype=np.int64)


def homed_flags(nodes: dict[int, Any], arm_nodes: tuple[int, ...]) -> dict[int, bool | None]:
    """Each joint drive's homed flag 0x2011 read by SDO (None where its dictionary has no such object)."""
    return {n: bool(nodes[n].sdo[HOMED_INDEX].raw) if HOMED_INDEX in nodes[n].object_dictionary else None
            for n in arm_nodes}


def home_before_run(
    network: Any, nodes: dict[int, Any], arm_nodes: tuple[int, ...], params: Any, joints: list[int], **kw: Any
) -> list[HomingResult]:
    """Home ``joints`` (1..6; empty = every joint whose drive does not report homed) on the master's ``nodes``
    before its set-up; a joint that does not home is a :class:`SafetyFault` naming it and why. ``kw`` go to
    :func:`home_joints` (period, lock-step, time-out)."""
    import dataclasses

    flags = homed_flags(nodes, arm_nodes)
    todo = tuple(joints) or tuple(j for j, n in enumerate(arm_nodes, 1) if flags[n] is not True)
    if not todo:
        return []
    plans = [dataclasses.replace(p, node=arm_nodes[p.joint - 1]) for p in homing_plan(params, todo)]
    results = home_joints(network, plans, nodes=nodes, **kw)
    failed = [r for r in results if not r.ok]
    if failed:
        what = "; ".join(f"joint {r.joint}: {r.outcome}: {r.message}" for r in failed)
        raise SafetyFault(f"homing before the run failed: {what}; not enabling any drive", node=failed[0].node)
    return results


def refuse_unhomed(nodes: dict[int, Any], arm_nodes: tuple[int, ...]) -> None:
    """Enable nothing while a joint's drive does not report homed: a one-line :class:`SafetyFault` naming the
    joints (a drive without 0x2011 cannot tell, and counts as not homed)."""
    flags = homed_flags(nodes, arm_nodes)
    bad = [(j, n, f) for j, (n, f) in enumerate(flags.items(), 1) if f is not True]
    if not bad:
        return
    names = ", ".join(f"{j} (drive {n}: " + ("0x2011 = 0" if f is False else "no 0x2011") + ")" for j, n, f in bad)
    raise SafetyFault(
        f"joint{'s' if len(bad) > 1 else ''} {names} not homed; not enabling any drive: home them (kejia-arm drives "
        "home, or can.home_before_run: true) or allow it (can.require_homed: false; hil --allow-unhomed)",
        node=bad[0][1],
    )

"""Recovery from a drive or bus fault without a restart: what the master reports, and when it may go on.

After a fault the master brings every drive to its safe state as always (quick stop or disable, confirmed
by statusword). A run with a :class:`RecoveryPolicy` then does not end: :func:`wait_for_cause_cleared`
cycles until the cause is gone (every drive's heartbeat fresh again, its TPDOs answering, the adapter
still there), :func:`read_fault_report` reads what the drives say by SDO (the CiA 402 state, 0x603F with
its name, the error register 0x1001 and the error history 0x1003), the policy's ``acknowledge`` decides,
and :meth:`~kejia_arm.control.can.master.CanMaster.reset_after_fault` sends disable voltage, the fault
reset edge (controlword 0x80) and the enable transitions, the set-points holding where the joints are
measured. The task's user re-plans the rest of its motion from the measured state (the HIL runner:
:mod:`kejia_arm.control.hil.fault_recovery`). :class:`FaultWindow` ends a run whose faults repeat: the
``max_faults``-th fault within ``window_s`` of station time is not recovered.

Nothing here knows Drake: the caller advances the cycles (``step``) between the checks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from kejia_arm.control.can.cia402 import state_of
from kejia_arm.control.can.error_history import ErrorEntry, emcy_name, history_text, read_error_history
from kejia_arm.errors import ArmError, InputError, TransportError

#: Defaults: two faults within 30 s of station time end the run; the cause may take 5 s to clear.
DEFAULT_WINDOW_S, DEFAULT_MAX_FAULTS, DEFAULT_WAIT_S = 30.0, 2, 5.0


@dataclass(frozen=True)
class DriveReport:
    """What one drive says after a fault: its CiA 402 state, 0x603F (code and name), 0x1001, 0x1003."""

    node: int
    state: str
    error_code: int | None  # 0x603F (None: not readable)
    error_register: int | None  # 0x1001
    history: list[ErrorEntry] = field(default_factory=list)
    unreadable: str = ""  # why an SDO read failed, if one did

    def text(self) -> str:
        code = "?" if self.error_code is None else f"0x{self.error_code:04X} {emcy_name(self.error_code)}"
        reg = "?" if self.error_register is None else f"0x{self.error_register:02X}"
        out = (
            f"drive {self.node}: {self.state}; 0x603F {code}; error register 0x1001 {reg}; "
            f"error history 0x1003 {history_text(self.history)}"
        )
        return out + (f" ({self.unreadable})" if self.unreadable else "")


@dataclass(frozen=True)
class FaultReport:
    """One fault as the station reports it before asking to recover: the fault, the station time (s) and
    cycle it was seen, and what the drives concerned say."""

    fault: str
    node: int | None
    code: int | None
    t: float
    cycle: int | None
    drives: list[DriveReport]

    def text(self) -> str:
        head = f"fault at t = {self.t:.3f} s (cycle {self.cycle}): {self.fault}"
        return "\n".join([head, *("  " + d.text() for d in self.drives)])

    def as_dict(self) -> dict[str, Any]:
        return {
            "fault": self.fault,
            "node": self.node,
            "code": self.code,
            "t": self.t,
            "cycle": self.cycle,
            "drives": [
                {
                    "node": d.node,
                    "state": d.state,
                    "error_code": d.error_code,
                    "error_name": emcy_name(d.error_code) if d.error_code is not None else None,
                    "error_register": d.error_register,
                    "history": [e.text() for e in d.history],
                    "unreadable": d.unreadable or None,
                }
                for d in self.drives
            ],
        }


#: An acknowledgement: given the report, True to reset the fault and go on, False to end the run.
Acknowledge = Callable[[FaultReport], bool]


def auto_acknowledge(report: FaultReport) -> bool:
    """Acknowledge every fault (tests and scripts: ``--auto-recover``); the window still ends repeats."""
    return True


@dataclass
class RecoveryPolicy:
    """Whether and how a CAN run recovers from a fault.

    ``acknowledge``: called with the :class:`FaultReport`; None = nobody can be asked (no terminal and no
    ``--auto-recover``): the run ends as without recovery, saying why. ``max_faults`` faults within
    ``window_s`` s of station time end the run; ``wait_s``: how long (station time) the cause may take to
    clear before the run ends.
    """

    acknowledge: Acknowledge | None = auto_acknowledge
    window_s: float = DEFAULT_WINDOW_S
    max_faults: int = DEFAULT_MAX_FAULTS
    wait_s: float = DEFAULT_WAIT_S
    declined_reason: str = "the fault was not acknowledged"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and 0 < self.window_s <= 86_400):
            raise InputError(f"recovery window must be in (0, 86400] s, got {self.window_s}")
        if not 1 <= int(self.max_faults) <= 100:
            raise InputError(f"recovery max_faults must be 1..100, got {self.max_faults}")
        if not (math.isfinite(self.wait_s) and 0 < self.wait_s <= 600):
            raise InputError(f"recovery wait must be in (0, 600] s, got {self.wait_s}")


def policy_of(settings: Any, acknowledge: Acknowledge | None = auto_acknowledge, **kw: Any) -> RecoveryPolicy:
    """The :class:`RecoveryPolicy` of a scenario's ``can`` settings (``recovery_window_s``, ``recovery_max_faults``,
    ``recovery_wait_s``) with this ``acknowledge``; ``kw``: further fields (``declined_reason``)."""
    return RecoveryPolicy(
        acknowledge,
        window_s=float(settings.recovery_window_s),
        max_faults=int(settings.recovery_max_faults),
        wait_s=float(settings.recovery_wait_s),
        **kw,
    )


class FaultWindow:
    """The station times (s) of the faults of one run; :meth:`admit` says whether one more may be recovered."""

    def __init__(self, window_s: float, max_faults: int) -> None:
        self.window_s, self.max_faults = float(window_s), int(max_faults)
        self.times: list[float] = []

    def admit(self, t: float) -> bool:
        """Record a fault at ``t``; False when it is the ``max_faults``-th within ``window_s`` (it ends the run)."""
        self.times.append(float(t))
        recent = [s for s in self.times if t - s < self.window_s - 1e-9]
        return len(recent) < self.max_faults

    def reason(self) -> str:
        return f"{self.max_faults} faults within {self.window_s:g} s: the fault repeats, the run ends"


def unrecoverable(fault: ArmError | None) -> str | None:
    """Why a fault cannot be recovered from (the adapter gone: nothing can be sent), else None."""
    if isinstance(fault, TransportError):
        return "the CAN adapter is gone; nothing can be sent to reset the drives"
    return None


def stale_heartbeats(master: Any) -> list[int]:
    """The nodes whose heartbeat is older than the consumer time now (as the supervision counts it)."""
    timeout = master.limits.heartbeat_consumer_factor * master.settings.heartbeat_ms / 1000.0
    cycle = int(master.ex.cycle_now)
    out = []
    for n in master.nodes_all:
        if master.lockstep:
            age = (cycle - master.ex.last_hb_cycle.get(n, -(10**9))) * master.period
        else:
            age = time.monotonic() - master.ex.last_hb.get(n, -1e9)
        if age > timeout + 1e-9:
            out.append(n)
    return out


def cause_cleared(master: Any) -> str | None:
    """None when a reset may be tried: the safe state confirmed (every drive answered after the fault) and
    every heartbeat fresh; else what is still awaited."""
    if master.bus is None or master.bus.error is not None:
        return "the CAN adapter is gone"
    if master.safe_cycle() is None:
        return "the drives have not all answered since the fault"
    stale = stale_heartbeats(master)
    if stale:
        return "no heartbeat from drive " + ", ".join(str(n) for n in stale)
    return None


def wait_for_cause_cleared(master: Any, step: Callable[[], None], wait_s: float) -> str | None:
    """Cycle (``step``: one cycle of the station) until :func:`cause_cleared` and every joint at rest (|velocity|
    below the safe end's ``REST_VELOCITY`` for its ``REST_TIME``: the quick-stop ramps are over), or ``wait_s`` s of
    cycles; returns what is still awaited then (None: cleared)."""
    from kejia_arm.control.can.safe_end import REST_TIME, REST_VELOCITY

    master.awaiting_recovery = True
    rest_cycles = max(3, math.ceil(REST_TIME / master.period - 1e-9))
    still = 0

    def check() -> str | None:
        nonlocal still
        moving = [n for i, n in enumerate(master.arm_nodes) if abs(master.x[6 + i]) >= REST_VELOCITY]
        still = 0 if moving else still + 1
        why = cause_cleared(master)
        if why is None and still < rest_cycles:
            why = "joint " + ", ".join(str(master.arm_nodes.index(n) + 1) for n in moving) + " still moving" if moving \
                else "the joints coming to rest"
        return why

    why = check()
    for _ in range(max(1, math.ceil(wait_s / master.period))):
        if why is None:
            break
        step()
        why = check()
    return why


def close_brakes(master: Any, step: Callable[[], None]) -> list[int]:
    """Before a reset removes the power: each joint whose drive parameter file declares a holding brake gets it
    closed (0x60FE sub 1 bit 0 by SDO, the drive still holding the joint in QUICK STOP ACTIVE), and its engage
    delay is waited in cycles, as the safe end does; returns those nodes."""
    from kejia_arm.control.can.safe_end import SET_BRAKE, stop_plan

    plan = stop_plan(master.arm_nodes, master.drive_params, master.v_max, master.period)
    nodes = [n for n in plan.brake_delay if 0x60FE in master.nodes[n].object_dictionary]
    if not nodes:
        return []
    with master.ex.notifier_for_sdo():
        for n in nodes:
            master.nodes[n].sdo[0x60FE][1].raw = SET_BRAKE
    for _ in range(math.ceil(max(plan.brake_delay[n] for n in nodes) / master.period - 1e-9) + 1):
        step()
    return nodes


def release_brakes(master: Any, nodes: list[int]) -> None:
    """After the reset's disable voltage (the drives unpowered, the brakes holding): the set-brake request
    cleared, so that enabling opens the brake again."""
    with master.ex.notifier_for_sdo():
        for n in nodes:
            master.nodes[n].sdo[0x60FE][1].raw = 0


def read_fault_report(master: Any, fault: ArmError, t: float) -> FaultReport:
    """What the drives say about ``fault`` (the drive it names, and every drive in FAULT; all drives when it
    names none) by SDO: state, 0x603F, 0x1001, 0x1003. A read that fails is reported, not raised."""
    import canopen

    node = getattr(fault, "node", None)
    sw = dict(master._statusword)
    states = {n: state_of(sw[n]) for n in master.nodes_all if n in sw}
    faulted = [n for n, st in states.items() if st is not None and st.value.startswith("FAULT")]
    named: list[int] = [int(node)] if node is not None and node in master.nodes_all else []
    nodes = sorted(set(named + faulted)) or list(master.nodes_all)
    drives = []
    with master.ex.notifier_for_sdo():
        for n in nodes:
            sdo = master.nodes[n].sdo
            st = states.get(n)
            code = reg = None
            hist: list[ErrorEntry] = []
            why = ""
            try:
                code = int(sdo["Error code"].raw)
                reg = int.from_bytes(sdo.upload(0x1001, 0), "little")
                hist = read_error_history(sdo)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError, KeyError) as e:
                why = f"SDO: {e}"
            drives.append(DriveReport(int(n), st.value if st else "no statusword", code, reg, hist, why))
    report = FaultReport(str(fault), node, getattr(fault, "code", None), t, master.fault_cycle(), drives)
    master._event(int(master.ex.cycle_now), "fault_report", report.text(), node, getattr(fault, "code", None))
    return report

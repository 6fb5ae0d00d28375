"""What the CAN master watches in every cycle, how it reacts, and the figures it keeps of its loop.

Supervision, with the reaction and the number of cycles within which it is taken (``n`` = the cycle
the event is seen):

================================  =================  ===========================================
event                             seen in cycle      reaction (quick stop = HOLDING, status 1;
                                                     disable = FAULT, status 2: the
                                                     others quick-stopped, then the safe end)
================================  =================  ===========================================
TPDO missing / late (one cycle)   n (its deadline)   hold: the last value is kept (the position
                                                     extrapolated with the last velocity), counted
TPDO missing in a row for one    n                  quick stop, SafetyFault 0x8250
  drive for max(3 cycles, 100 ms) (while enabling, the enable timeout applies instead)
TPDO of the wrong length          n                  quick stop, SafetyFault 0x8210
heartbeat lost                    n = consumer time  quick stop, SafetyFault 0x8130
                                  (3 x 0x1017)
EMCY (error code != 0)            n = next cycle     disable all drives, SafetyFault(EMCY code)
a drive leaves OPERATION ENABLED  n                  disable all drives, SafetyFault(0x603F code)
bus error reported (error frame)  n                  disable all drives, SafetyFault 0x8100
adapter gone                      n                  disable (nothing can be sent), TransportError
out-of-range command              n (before send)    quick stop, never sent, SafetyFault 0x6320
out-of-range measurement          n                  quick stop, SafetyFault 0x8611 (position)
                                                     or 0x8400 (velocity)
enable timeout                    ``enable_timeout`` disable, SafetyFault naming the state
================================  =================  ===========================================

The quick-stop / disable controlword goes out in the next cycle's RPDO. The supervisor's modes are
:data:`ENABLING`, :data:`OPERATING`, :data:`HOLDING` and :data:`FAULT`; :data:`STATUS_OF_MODE` maps
them to the station's ``arm_status`` state. :class:`LoopStats` holds the wall-clock figures of the
cycles (wake-ups, exchange and answer times, missed deadlines).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from canopen.emcy import EmcyError

from kejia_arm.control import ports
from kejia_arm.control.can.canopen_drive import GRIPPER_NODE
from kejia_arm.control.can.cycle_trace import NO_TRACE
from kejia_arm.errors import SafetyFault

ENABLING, OPERATING, HOLDING, FAULT = 0, 1, 2, 3
MODE_NAMES = {ENABLING: "enabling", OPERATING: "operating", HOLDING: "holding (quick stop)", FAULT: "disabled (fault)"}
STATUS_OF_MODE = {
    ENABLING: ports.STATE_HOLDING,
    OPERATING: ports.STATE_OPERATING,
    HOLDING: ports.STATE_HOLDING,
    FAULT: ports.STATE_FAULT,
}
#: 0x1019, the synchronous counter overflow the master writes: the SYNC counter runs 1..240 (CiA 301 allows
#: 2..240; 240 is a multiple of every divisor a transmission type 1..240 may use)
SYNC_COUNTER_OVERFLOW = 240
#: Cycles of quick stop a drive gets at the end of a run before disable voltage is sent without its answer.
QUICK_STOP_CYCLES = 5
CODE_PDO_TIMEOUT, CODE_PDO_LENGTH, CODE_HEARTBEAT, CODE_BUS = 0x8250, 0x8210, 0x8130, 0x8100
CODE_COMMAND_RANGE, CODE_POSITION_RANGE, CODE_VELOCITY_RANGE, CODE_ENABLE = 0x6320, 0x8611, 0x8400, 0x5441


@dataclass(frozen=True)
class SupervisionLimits:
    """The supervision's bounds (see the module docstring for the reactions)."""

    max_missed: int = 3  # consecutive cycles without a drive's TPDOs before quick stop ...
    pdo_timeout_s: float = 0.1  # ... and at least this long (the effective bound: max of the two)

    def missed_bound(self, period: float) -> int:
        """Consecutive cycles without a drive's TPDOs that trigger the quick stop."""
        return max(self.max_missed, math.ceil(self.pdo_timeout_s / period - 1e-9))

    deadline_fraction: float = 0.8  # TPDOs must be in within this fraction of the period after the SYNC
    # (the drives' synchronous window 0x1007 is set to the same time: a drive sends no TPDO after it)
    lockstep_timeout_s: float = 0.5  # lock-step mode: how long a cycle waits for answers that do not come
    heartbeat_consumer_factor: float = 3.0  # consumer time = factor x producer time: one lost
    # heartbeat plus up to a whole producer period of scheduling jitter is tolerated; two in a row are not
    enable_timeout_cycles: int = 25  # for each CiA 402 transition
    position_margin: float = 0.05  # rad beyond the joint limits
    velocity_factor: float = 1.5  # x the joint's velocity limit
    safe_state_cycles: int = 10  # cycles after a fault to wait for the drives to report the safe state
    bus_load_bound: float = 0.70
    sdo_timeout: float = 0.3


@dataclass
class LoopStats:
    """Wall-clock statistics of the cycles (s)."""

    starts: list[float] = field(default_factory=list)  # the loop's wake-ups (monotonic s)
    exchange: list[float] = field(default_factory=list)  # from the wake-up to the end of the cycle's I/O
    answer: list[float] = field(default_factory=list)  # from the SYNC's write to its last answer
    missed_deadlines: int = 0  # cycles that started more than a period late or lacked answers (once each)
    overruns: int = 0
    missed_frames: int = 0
    late_frames: int = 0
    #: per-cycle stamps (a :class:`~kejia_arm.control.can.cycle_trace.CycleTrace` when ``bench hil --trace-misses``)
    trace: Any = NO_TRACE

    def summary(self, period: float) -> dict[str, float]:
        s = np.asarray(self.starts)
        if s.size < 3:
            return {"cycles": int(s.size)}
        d = np.diff(s)
        jit = np.abs(d - period)
        ex = np.asarray(self.exchange)
        return {
            "cycles": int(s.size),
            "period_mean_ms": 1e3 * float(d.mean()),
            # the loop's wake-up jitter: |interval between wake-ups - period| (not the bus: see bus_timing)
            "wakeup_jitter_mean_ms": 1e3 * float(jit.mean()),
            "wakeup_jitter_p99_ms": 1e3 * float(np.percentile(jit, 99)),
            "wakeup_jitter_max_ms": 1e3 * float(jit.max()),
            "exchange_mean_ms": 1e3 * float(ex.mean()),
            "exchange_p99_ms": 1e3 * float(np.percentile(ex, 99)),
            "exchange_max_ms": 1e3 * float(ex.max()),
            **(
                {
                    "answer_mean_ms": 1e3 * float(np.mean(self.answer)),
                    "answer_p99_ms": 1e3 * float(np.percentile(self.answer, 99)),
                    "answer_max_ms": 1e3 * float(np.max(self.answer)),
                }
                if self.answer
                else {}
            ),
            "missed_deadlines": self.missed_deadlines,
            "overruns": self.overruns,
            "missed_frames": self.missed_frames,
            "late_frames": self.late_frames,
        }


def command_fault(
    tau: np.ndarray,
    grip: float,
    force: float,
    *,
    arm_nodes: tuple[int, ...],
    effort: np.ndarray,
    gripper_stroke: float,
    gripper_force: float,
) -> SafetyFault | None:
    """The fault of a set-point outside its range (a torque over the joint's effort, an opening outside the
    stroke, a force limit outside [0, max]), or None: such a command is never sent."""
    for i, n in enumerate(arm_nodes):
        if not math.isfinite(tau[i]) or abs(tau[i]) > effort[i]:
            return SafetyFault(
                f"joint {i + 1} (drive {n}): torque command {tau[i]:.4g} N m is outside "
                f"+-{effort[i]:g} N m; not sent, quick stop",
                node=n,
                code=CODE_COMMAND_RANGE,
            )
    if not (math.isfinite(grip) and -1e-9 <= grip <= gripper_stroke + 1e-9):
        return SafetyFault(
            f"gripper (drive {GRIPPER_NODE}): opening command {grip:.4g} m is outside "
            f"[0, {gripper_stroke:g}] m; not sent, quick stop",
            node=GRIPPER_NODE,
            code=CODE_COMMAND_RANGE,
        )
    if not (math.isfinite(force) and 0 <= force <= gripper_force + 1e-9):
        return SafetyFault(
            f"gripper (drive {GRIPPER_NODE}): force limit {force:.4g} N is outside "
            f"[0, {gripper_force:g}] N; not sent, quick stop",
            node=GRIPPER_NODE,
            code=CODE_COMMAND_RANGE,
        )
    return None


def emcy_text(code: int) -> str:
    """CiA 301's description of an EMCY error code."""
    return EmcyError(code, 0, b"", 0.0).get_desc() or "unknown error"


# ---------------------------------------------------------------------- the faults the supervision raises
def heartbeat_fault(n: int, age: float, timeout: float) -> SafetyFault:
    return SafetyFault(
        f"drive {n}: heartbeat lost (none for {1e3 * age:.0f} ms, consumer time {1e3 * timeout:.0f} ms); quick stop",
        node=n,
        code=CODE_HEARTBEAT,
    )


def emcy_fault(n: int, code: int, register: int) -> SafetyFault:
    return SafetyFault(
        f"drive {n} sent EMCY 0x{code:04X} (error register 0x{register:02X}): {emcy_text(code)}; all drives disabled",
        node=n,
        code=code,
    )


def bus_error_fault(classes: list[int]) -> SafetyFault:
    """The adapter reported a bus error (error frames of these SocketCAN error classes)."""
    what = ", ".join(sorted({f"0x{c:03X}" for c in classes}))
    return SafetyFault(
        f"the CAN adapter reported a bus error (error frame class {what}); all drives disabled", code=CODE_BUS
    )


def pdo_length_fault(n: int, k: int, length: int, needed: int) -> SafetyFault:
    return SafetyFault(
        f"drive {n}: TPDO{k} has {length} bytes, the map needs {needed}; quick stop", node=n, code=CODE_PDO_LENGTH
    )


def pdo_timeout_fault(
    n: int, misses: int, syncs: tuple[int, int], cycles: tuple[int, int], ms: float, what: str
) -> SafetyFault:
    """No TPDO of drive ``n`` in time for ``misses`` SYNCs (``syncs``, ``cycles``: first and last; ``what``:
    what was seen of its answers)."""
    return SafetyFault(
        f"drive {n}: no TPDO in time for {misses} consecutive SYNCs ({syncs[0]}..{syncs[1]}, cycles "
        f"{cycles[0]}..{cycles[1]}, {ms:.0f} ms); {what}; quick stop",
        node=n,
        code=CODE_PDO_TIMEOUT,
    )


def left_enabled_fault(n: int, state: str, code: int) -> SafetyFault:
    return SafetyFault(
        f"drive {n} left OPERATION ENABLED (now {state}, error code 0x{code:04X}); all drives disabled",
        node=n,
        code=code,
    )


def enable_timeout_fault(n: int, cycles: int, state: str) -> SafetyFault:
    return SafetyFault(
        f"drive {n}: not OPERATION ENABLED after {cycles} cycles (stuck in {state})", node=n, code=CODE_ENABLE
    )


def position_fault(i: int, n: int, q: float, lo: float, hi: float) -> SafetyFault:
    return SafetyFault(
        f"joint {i + 1} (drive {n}): position {q:.4f} rad outside [{lo:.4f}, {hi:.4f}] + margin; quick stop",
        node=n,
        code=CODE_POSITION_RANGE,
    )


def velocity_fault(i: int, n: int, v: float, factor: float, v_max: float) -> SafetyFault:
    return SafetyFault(
        f"joint {i + 1} (drive {n}): velocity {v:.3f} rad/s over {factor:g} x {v_max:g}; quick stop",
        node=n,
        code=CODE_VELOCITY_RANGE,
    )

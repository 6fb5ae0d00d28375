"""The end of every run: each joint brought to rest, its brake closed, *then* its power removed, by controlword
on the SYNC period, confirmed by statusword; only then NMT.

An NMT state change does not move a drive's CiA 402 power state machine: without this a CST drive
would stay enabled, holding its last torque. And removing the power (disable voltage 0x00) while a joint
still moves, or before its holding brake holds, lets it coast or fall under gravity. So the master calls
one of these before NMT:

* :func:`sdo_safe_stop` - before the PDOs run: each statusword read by SDO, and a drive that is enabled
  told disable voltage by SDO (nothing has moved yet);
* :func:`pdo_safe_stop` - once the PDOs run, one cycle per SYNC period, each cycle paced as the run's cycles
  were (the same schedule, continued; lock-step: the drives' clock is the SYNC count, so the pacing is the
  count). Per joint:

  1. OPERATION ENABLED -> quick stop 0x02 (transition 11): the drive ramps the joint to rest at its 0x6085
     (written from the drive parameter file at set-up, with 0x605A);
  2. at rest: |velocity actual value| below :data:`REST_VELOCITY` for :data:`REST_TIME` in a row, or the drive
     left QUICK STOP ACTIVE by itself (0x605A option 1 / 2), or the time-out (:attr:`StopPlan.timeout_s`: twice
     the ramp from top speed plus :data:`TIMEOUT_MARGIN_S`), which still removes the power and says so;
  3. a joint whose drive parameter file declares a holding brake: the brake told to close (0x60FE sub 1 bit 0,
     an expedited SDO download in the cycle's write, its answer read among the cycle's), and its engage delay
     waited on the SYNC count while the drive still holds (QUICK STOP ACTIVE, option 5 / 6);
  4. disable voltage 0x00 (transition 12; 7, 9, 10 from the lower states), confirmed by the statusword;
  5. with every drive confirmed, :data:`WATCH_TIME` more cycles watch the joints: one that moves more than
     :data:`MOVED_BOUND` after its power went is reported (no brake, or a brake that does not hold).

  The gripper gets quick stop while enabled, then disable voltage. Drives that fall silent get disable
  voltage after :data:`QUICK_STOP_CYCLES` cycles without an answer, unconfirmed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import canopen
import numpy as np

from kejia_arm.control.can.cia402 import CW_DISABLE_VOLTAGE, CW_QUICK_STOP, DriveState, state_of
from kejia_arm.control.can.exchange import PdoExchange
from kejia_arm.control.can.supervision import QUICK_STOP_CYCLES
from kejia_arm.errors import TransportError

#: The CiA 402 states a run must not end in.
ENABLED_STATES = (DriveState.OPERATION_ENABLED, DriveState.QUICK_STOP_ACTIVE)
#: A joint is at rest once |velocity| stays below this (rad/s) ...
REST_VELOCITY = 0.01
#: ... for this long (s; at least 3 cycles)
REST_TIME = 0.06
#: the time-out to rest: twice the quick-stop ramp from the joint's top speed, plus this (s)
TIMEOUT_MARGIN_S = 0.5
#: after the power went, the joints are watched this long (s; at least 3 cycles) ...
WATCH_TIME = 0.1
#: ... and one that moves more than this (rad) from where its power went is reported
MOVED_BOUND = 1e-3
#: 0x60FE sub 1 bit 0: "set brake" (the brake's coil loses power; the mask sub 2 bit 0 was set at set-up)
SET_BRAKE = 0x1
#: an SDO brake command not answered within this many cycles is sent again
BRAKE_RETRY_CYCLES = 5


@dataclass(frozen=True)
class StopPlan:
    """How the safe end brings each joint drive to rest: per arm node its time-out to rest (s) and, where it has a
    holding brake, the brake's engage delay (s); the rest and watch bounds in cycles of ``period``."""

    period: float
    timeout_s: dict[int, float]
    brake_delay: dict[int, float] = field(default_factory=dict)

    @property
    def rest_cycles(self) -> int:
        return max(3, math.ceil(REST_TIME / self.period - 1e-9))

    @property
    def watch_cycles(self) -> int:
        return max(3, math.ceil(WATCH_TIME / self.period - 1e-9))

    def brake_cycles(self, n: int) -> int:
        """Cycles from the brake command's answer to disable voltage: its delay on the SYNC count, plus the cycle
        in which the drive may only then have taken the command."""
        return math.ceil(self.brake_delay[n] / self.period - 1e-9) + 1

    def max_cycles(self, enable_timeout_cycles: int) -> int:
        """A bound on the whole stop: the longest time-out and brake delay, the watch, and the transitions."""
        longest = max(self.timeout_s.values(), default=0.0) + max(self.brake_delay.values(), default=0.0)
        return math.ceil(longest / self.period) + self.watch_cycles + 3 * enable_timeout_cycles


def stop_plan(arm_nodes: tuple[int, ...], drives: Any, v_max: np.ndarray, period: float) -> StopPlan:
    """The :class:`StopPlan` of a run from the drive parameters (``drives``: quick-stop deceleration, brakes) and the
    joints' velocity limits ``v_max`` (rad/s)."""
    decel = np.asarray(getattr(drives, "quick_stop_deceleration", np.full(6, 20.0)), dtype=float)
    delays = np.asarray(getattr(drives, "brake_engage_delay", np.full(6, np.nan)), dtype=float)
    timeout = {n: 2.0 * float(v_max[i]) / float(decel[i]) + TIMEOUT_MARGIN_S for i, n in enumerate(arm_nodes)}
    brakes = {n: float(delays[i]) for i, n in enumerate(arm_nodes) if np.isfinite(delays[i])}
    return StopPlan(period, timeout, brakes)


def sdo_safe_stop(nodes: dict[int, Any], answered: set[int]) -> dict[int, str]:
    """Before the PDOs run: each statusword read by SDO, and what is enabled disabled by SDO.

    ``answered``: the nodes that answered SDO during the set-up (the others are reported unconfirmed).
    Returns {node: final state name}.
    """
    result: dict[int, str] = {}
    for n, node in nodes.items():
        if n not in answered:
            result[n] = "unconfirmed (did not answer SDO)"
            continue
        try:
            s = state_of(int(node.sdo[0x6041].raw))
            if s in ENABLED_STATES:
                node.sdo[0x6040].raw = CW_DISABLE_VOLTAGE
                s = state_of(int(node.sdo[0x6041].raw))
            result[n] = s.value if s else "no statusword"
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
            result[n] = f"unconfirmed (SDO: {e})"
    return result


@dataclass
class _Joint:
    """Where one arm drive is in the safe end."""

    phase: str = "stop"  # stop -> brake -> off
    still: int = 0  # fresh answers in a row with |v| below REST_VELOCITY
    cycles: int = 0  # cycles in the stop phase
    brake_sent: int | None = None  # cycle the brake command last went out
    brake_ok: int | None = None  # cycle its answer came
    q_off: float | None = None  # position (rad) where its power was confirmed off
    moved: float = 0.0  # the largest motion since (rad)


def _brake_request(n: int) -> tuple[int, bytes]:
    """An expedited SDO download of 4 bytes to 0x60FE sub 1: set brake."""
    return 0x600 + n, bytes([0x23, 0xFE, 0x60, 0x01]) + SET_BRAKE.to_bytes(4, "little")


def _fresh_values(ex: PdoExchange) -> dict[int, dict[str, int]]:
    """Node -> every value of its TPDOs in the buffer that answer the current SYNC (called with ``cv`` held)."""
    out: dict[int, dict[str, int]] = {}
    for (n, _k), (echo, vals, _t) in ex.rx.items():
        if echo == ex.sync_counter:
            out.setdefault(n, {}).update(vals)
    return out


def pdo_safe_stop(
    m: Any,
    plan: StopPlan,
    *,
    max_cycles: int,
    wait_s: float,
    pace: Callable[[int], object],
) -> tuple[dict[int, str], set[int], int]:
    """Once the PDOs run: rest, brake, then disable voltage, one paced cycle at a time (module docstring).

    ``m``: the :class:`~kejia_arm.control.can.master.CanMaster` (its exchange, nodes, scaling, RPDO layouts, last
    statuswords and readings, event log); at most ``max_cycles`` cycles, each waiting ``wait_s`` after its SYNC
    for the answers; ``pace(k)``: wait until the k-th cycle after the run's last is due. Returns ({node: final
    state name}, the nodes confirmed disabled, the last cycle).
    """
    ex: PdoExchange = m.ex
    assert ex.bus is not None and ex.network is not None
    nodes, arm_nodes, statusword = m.nodes, m.arm_nodes, m._statusword
    all_nodes = set(nodes)
    last: dict[int, DriveState | None] = {n: (state_of(statusword[n]) if n in statusword else None) for n in nodes}
    joints = {n: _Joint() for n in arm_nodes}
    q = {n: float(m.x[i]) for i, n in enumerate(arm_nodes)}  # the joints' last positions (rad)
    brake_answers: dict[int, bytes] = {}

    def on_sdo(cob: int, data: bytes | bytearray, _ts: float) -> None:
        brake_answers[cob - 0x580] = bytes(data)

    sdo_cobs = [0x580 + n for n in plan.brake_delay if n in nodes]
    for cob in sdo_cobs:
        ex.network.subscribe(cob, on_sdo)
    confirmed: set[int] = set()
    quick_stops = dict.fromkeys(nodes, 0)
    silent = 0  # cycles in a row in which no drive answered
    watch = 0  # cycles watched with every drive confirmed disabled
    cycle = ex.cycle_now
    try:
        for k in range(1, max_cycles + 1):
            cycle += 1
            ex.cycle_now = cycle
            frames = []
            for n in nodes:
                cw = _controlword(m, n, last[n], joints.get(n), quick_stops, silent, cycle, plan)
                if n in joints and joints[n].phase == "brake" and _brake_due(joints[n], cycle):
                    frames.append(_brake_request(n))
                    joints[n].brake_sent = cycle
                frames.append(_rpdo_frame(m, n, cw, q.get(n)))
            pace(k)
            try:
                ex.send_cycle(cycle, frames)
            except (TransportError, can.CanError, OSError, ValueError) as e:
                if ex.bus.error is None:
                    ex.bus.error = e if isinstance(e, TransportError) else TransportError(f"CAN send failed: {e}")
                break

            def all_answered() -> bool:
                assert ex.bus is not None
                return set(ex.fresh_statuswords()) >= all_nodes or ex.bus.error is not None

            ex.wait_until(all_answered, ex.t_sync + wait_s)
            with ex.cv:
                fresh = _fresh_values(ex)
                ex.rx.clear()
            silent = 0 if fresh else silent + 1
            for n, vals in fresh.items():
                if "Statusword" in vals:
                    statusword[n] = vals["Statusword"]
                    last[n] = state_of(vals["Statusword"])
                    if last[n] not in ENABLED_STATES and last[n] is not None:
                        confirmed.add(n)
                    else:
                        confirmed.discard(n)
                if n in joints:
                    _absorb(m, n, vals, joints[n], q, last[n], cycle, plan, brake_answers.pop(n, None))
            if confirmed >= all_nodes:
                watch += 1
            if watch >= plan.watch_cycles or ex.bus.error is not None or silent >= QUICK_STOP_CYCLES + 3:
                break
    finally:
        for cob in sdo_cobs:
            ex.network.unsubscribe(cob, on_sdo)
    _report_motion(m, joints, cycle)
    result: dict[int, str] = {}
    for n in nodes:
        s = last[n]
        result[n] = (s.value if s else "no statusword") + ("" if n in confirmed else " (unconfirmed)")
    return result, confirmed, cycle


def _brake_due(j: _Joint, cycle: int) -> bool:
    """The brake command goes out now: not answered yet, and not sent within the last few cycles."""
    return j.brake_ok is None and (j.brake_sent is None or cycle - j.brake_sent >= BRAKE_RETRY_CYCLES)


def _controlword(
    m: Any,
    n: int,
    s: DriveState | None,
    j: _Joint | None,
    quick_stops: dict[int, int],
    silent: int,
    cycle: int,
    plan: StopPlan,
) -> int:
    """This cycle's controlword for node ``n`` (last seen in state ``s``)."""
    if silent >= QUICK_STOP_CYCLES:
        return CW_DISABLE_VOLTAGE  # nothing answers: the power is removed unconfirmed
    if j is None:  # the gripper: quick stop while enabled (a few cycles at most), then disable voltage
        if s is DriveState.OPERATION_ENABLED and quick_stops[n] < QUICK_STOP_CYCLES:
            quick_stops[n] += 1
            return CW_QUICK_STOP
        return CW_DISABLE_VOLTAGE
    if j.phase == "brake" and j.brake_ok is not None and cycle - j.brake_ok >= plan.brake_cycles(n):
        j.phase = "off"
        m._event(cycle, "stop", f"drive {n}: brake closed ({1e3 * plan.brake_delay[n]:.0f} ms); power removed", n)
    if j.phase == "off":
        return CW_DISABLE_VOLTAGE
    if s is DriveState.OPERATION_ENABLED:
        # quick stop (for at most QUICK_STOP_CYCLES without a QUICK STOP ACTIVE answer: a drive that does not
        # take it gets disable voltage after it all the same)
        quick_stops[n] += 1
        if quick_stops[n] > QUICK_STOP_CYCLES:
            j.phase = "off"
            return CW_DISABLE_VOLTAGE
        return CW_QUICK_STOP
    if s is DriveState.QUICK_STOP_ACTIVE or s is None:
        return CW_QUICK_STOP  # ramping / holding at rest (the brake's delay included)
    j.phase = "off"  # power already off (fault, left QUICK STOP ACTIVE by itself, never enabled)
    return CW_DISABLE_VOLTAGE


def _absorb(
    m: Any,
    n: int,
    vals: dict[str, int],
    j: _Joint,
    q: dict[int, float],
    s: DriveState | None,
    cycle: int,
    plan: StopPlan,
    brake_answer: bytes | None,
) -> None:
    """One fresh answer of arm drive ``n``: its position, whether it is at rest, its brake's answer."""
    sc = m.scaling[n]
    if "Position actual value" in vals:
        q[n] = sc.from_counts(vals["Position actual value"])
    if brake_answer is not None and j.brake_ok is None:
        if brake_answer[:4] == bytes([0x60, 0xFE, 0x60, 0x01]):
            j.brake_ok = cycle
        else:  # an abort (or anything else): the brake cannot be commanded; power goes as it would without
            j.phase = "off"
            m._event(cycle, "stop", f"drive {n}: brake command refused ({brake_answer.hex()}); power removed", n)
    if j.phase == "stop":
        j.cycles += 1
        v = sc.from_counts(vals["Velocity actual value"]) if "Velocity actual value" in vals else None
        j.still = j.still + 1 if v is not None and abs(v) < REST_VELOCITY else 0
        rest = s is DriveState.QUICK_STOP_ACTIVE and j.still >= plan.rest_cycles
        if rest or j.cycles * plan.period >= plan.timeout_s[n]:
            if not rest:
                speed = "unknown" if v is None else f"{abs(v):.3f} rad/s"
                m._event(
                    cycle,
                    "stop",
                    f"drive {n}: not at rest within {plan.timeout_s[n]:.2f} s (|velocity| {speed}); "
                    "power removed anyway",
                    n,
                )
            # timed out: a brake closes on the moving joint once the power goes
            # (a drive whose EDS has no 0x60FE cannot be told: its brake closes as the power goes)
            braked = n in plan.brake_delay and 0x60FE in m.nodes[n].object_dictionary
            j.phase = "brake" if rest and braked else "off"
            if rest:
                m._event(cycle, "stop", f"drive {n}: at rest after {j.cycles} cycles", n)
    elif j.phase == "off" and s not in ENABLED_STATES and s is not None:
        if j.q_off is None:
            j.q_off = q[n]
        j.moved = max(j.moved, abs(q[n] - j.q_off))


def _rpdo_frame(m: Any, n: int, cw: int, q_now: float | None) -> tuple[int, bytes]:
    """Node ``n``'s RPDO with controlword ``cw``: no torque, a position target where the joint is (csp)."""
    lay = m._rpdo_lay[n]
    sc = m.scaling[n]
    values = {"Controlword": cw}
    if q_now is not None:
        values["Target position"] = sc.to_counts(q_now)
    elif "Target position" in lay.names:  # the gripper: where it is
        values["Target position"] = sc.to_counts(m.measurements().gripper_position)
    return lay.cob_id, lay.pack(*[values.get(nm, 0) for nm in lay.names])


def _report_motion(m: Any, joints: dict[int, _Joint], cycle: int) -> None:
    """A joint that moved after its power went (no brake, or a brake that does not hold) is reported."""
    for n, j in joints.items():
        if j.q_off is not None and j.moved > MOVED_BOUND:
            m._event(
                cycle,
                "stop",
                f"drive {n}: the joint moved {j.moved:.4f} rad after its power was removed (no brake holds it)",
                n,
            )


def pdo_stop_result(m: Any, plan: StopPlan, wait_s: float, pace: Callable[[int], object]) -> dict[int, str]:
    """:func:`pdo_safe_stop` for the master ``m``, its ``safe_stop`` event logged; returns {node: final state}."""
    result, confirmed, cycle = pdo_safe_stop(
        m, plan, max_cycles=plan.max_cycles(m.limits.enable_timeout_cycles), wait_s=wait_s, pace=pace
    )
    ok = confirmed >= set(m.nodes_all)
    m._event(
        cycle,
        "safe_stop",
        ("all drives disabled by controlword: " if ok else "drives NOT all confirmed disabled: ")
        + ", ".join(f"{n}: {v}" for n, v in result.items()),
        confirmed=sorted(confirmed),
    )
    return result

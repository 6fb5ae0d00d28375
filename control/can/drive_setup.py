"""The set-up of one drive by SDO, before the cycles start, and the check of where the joints are.

:func:`configure_drive` checks that the node is a CiA 402 drive (device type 0x1000) and writes its
heartbeat 0x1017, the SYNC counter overflow 0x1019 (where the EDS has it), the cycle 0x1006 / 0x60C2,
the synchronous window 0x1007, the mode 0x6060 and the home offset 0x607C, reads its scaling (0x6076,
0x608F, 0x6091), and writes the PDO maps. The max torque 0x6072 and the software position limits 0x607D
are the drive's own, as it was commissioned: :func:`tighten_limits` reads them and writes the planner's
value (the joint's effort; the URDF's limits in the drive's counts) only where that is tighter, so the set-up
never loosens a limit a drive holds (see its doc). :func:`refuse_outside_limits` refuses to enable anything
while a joint is outside its limits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import canopen
import numpy as np

from kejia_arm.control.can.canopen_drive import (
    GRIPPER_COUNTS_PER_M,
    AxisScaling,
    PdoPlan,
    configure_pdo_maps,
    interpolation_period_entries,
    joint_scaling,
)
from kejia_arm.control.can.cia402 import MODE_CSP
from kejia_arm.control.can.supervision import CODE_POSITION_RANGE, SYNC_COUNTER_OVERFLOW
from kejia_arm.errors import SafetyFault, TransportError


@dataclass(frozen=True)
class DriveSetup:
    """What every drive of a run is configured with.

    ``window_s``: the synchronous window 0x1007 (0: none). ``arm_nodes``: the joint drives in joint order
    (any other node is the gripper); ``effort``, ``home_offset`` (counts), ``q_lo`` / ``q_hi`` (rad) per joint.
    """

    heartbeat_ms: int
    period: float
    window_s: float
    arm_mode: int
    arm_nodes: tuple[int, ...]
    effort: np.ndarray
    home_offset: np.ndarray
    q_lo: np.ndarray
    q_hi: np.ndarray
    plan: PdoPlan
    channel: str
    #: per joint the quick-stop option code 0x605A and deceleration 0x6085 (rad/s^2); None: left as the drive has them
    quick_stop_option: np.ndarray | None = None
    quick_stop_deceleration: np.ndarray | None = None


@dataclass(frozen=True)
class ConfiguredDrive:
    """What the set-up learnt of one drive: its unit scaling, its mode, and whether its SYNC counter was set."""

    scaling: AxisScaling
    mode: int
    rated: int
    sync_counter: bool
    #: what :func:`tighten_limits` did, e.g. ``"0x6072 300 kept (the planner's 1000 is looser)"`` (empty: not a joint)
    limits: tuple[str, ...] = ()

    def note(self) -> str:
        """The limits' outcome for the set-up's event line ("" for the gripper)."""
        return ("; " + ", ".join(self.limits)) if self.limits else ""


def configure_drive(n: int, node: Any, setup: DriveSetup, answered: set[int]) -> ConfiguredDrive:
    """Configure node ``n`` (a canopen ``RemoteNode``) by SDO; raises :class:`TransportError` if it does not
    answer or is not a CiA 402 drive. ``n`` is added to ``answered`` once it has answered an SDO."""
    try:
        dev = int(node.sdo[0x1000].raw)
    except canopen.SdoCommunicationError as e:
        raise TransportError(f"node {n} does not answer SDO on {setup.channel} ({e})") from None
    answered.add(n)
    if dev & 0xFFFF != 402:
        raise TransportError(f"node {n} is not a CiA 402 drive (device type 0x{dev:08X})")
    node.sdo["Producer heartbeat time"].raw = int(setup.heartbeat_ms)
    counter = False
    if 0x1019 in node.object_dictionary:
        # CiA 301: the SYNC carries a counter byte only where 0x1019 says so, and 0x1019 may change
        # only while the communication cycle period 0x1006 is 0
        node.sdo["Communication cycle period"].raw = 0
        node.sdo[0x1019].raw = SYNC_COUNTER_OVERFLOW
        counter = True
    node.sdo["Communication cycle period"].raw = int(round(setup.period * 1e6))
    # the synchronous window: TPDOs come within the master's deadline after the SYNC, or not at all
    if 0x1007 in node.object_dictionary:  # optional in CiA 301: a drive without it is not told
        node.sdo[0x1007].raw = int(round(setup.window_s * 1e6))
    value, index = interpolation_period_entries(setup.period)
    node.sdo[0x60C2][1].raw = value
    node.sdo[0x60C2][2].raw = index
    is_arm = n in setup.arm_nodes
    mode = setup.arm_mode if is_arm else MODE_CSP
    node.sdo["Modes of operation"].raw = mode
    rated = int(node.sdo["Motor rated torque"].raw)
    if is_arm:
        scaling = joint_scaling(
            int(node.sdo[0x608F][1].raw),
            int(node.sdo[0x608F][2].raw),
            int(node.sdo[0x6091][1].raw),
            int(node.sdo[0x6091][2].raw),
            rated,
        )
        i = setup.arm_nodes.index(n)
        od = node.object_dictionary
        if 0x607C in od:  # the encoder count at the joint's zero: 0x6064 is counted from it
            node.sdo[0x607C].raw = int(setup.home_offset[i])
        elif setup.home_offset[i]:
            raise TransportError(f"node {n}: the scenario sets a home offset, but its EDS has no 0x607C")
        limits = tighten_limits(
            node,
            max_torque=min(1000, int(setup.effort[i] * 1e6 / rated)),
            position=(
                int(math.floor(setup.q_lo[i] * scaling.counts_per_unit)),
                int(math.ceil(setup.q_hi[i] * scaling.counts_per_unit)),
            ),
        )
        configure_stop(n, node, setup, i, scaling)
    else:
        scaling = AxisScaling(GRIPPER_COUNTS_PER_M, float(rated))
        limits = ()
    plan = setup.plan
    node.tpdo.read()
    node.rpdo.read()
    configure_pdo_maps(node.tpdo, plan.tpdo, set(plan.tpdo))
    rpdo = plan.arm_rpdo if is_arm else plan.gripper_rpdo
    configure_pdo_maps(node.rpdo, {**plan.arm_rpdo, **plan.gripper_rpdo}, set(rpdo))
    node.tpdo.save()
    node.rpdo.save()
    return ConfiguredDrive(scaling, mode, rated, counter, limits)


def tighten_limits(node: Any, *, max_torque: int, position: tuple[int, int]) -> tuple[str, ...]:
    """The planner's limits written to a joint drive only where they are tighter than what it holds.

    ``max_torque``: 0x6072 per mille of 0x6076 (the joint's effort); ``position``: 0x607D (min, max) in the
    drive's counts (the URDF's limits). Each value the drive holds is read first; the planner's is written only
    where it is tighter (a lower 0x6072, a higher minimum, a lower maximum), so a drive commissioned tighter keeps
    its value and the pre-flight check afterwards reads what the drive really enforces. A fresh drive (its EDS's
    defaults: 1000 per mille, the whole 32-bit range) gets the planner's values. A 0x607D of 0 / 0, which several
    drives ship with to mean no software limits, counts as no limits. An object the EDS lacks is left alone.
    Returns one phrase per object for the event log, e.g. ``0x607D.2 120000 kept (the planner's 2827434 is looser)``.
    """
    od, out = node.object_dictionary, []

    def one(label: str, entry: Any, planner: int, tighter: Callable[[int, int], bool], unset: bool = False) -> None:
        held = int(entry.raw)
        if unset or tighter(planner, held):
            entry.raw = planner
            out.append(f"{label} {planner} written" + ("" if unset else f" (held {held})"))
        else:
            same = "the same" if held == planner else "looser"
            out.append(f"{label} {held} kept (the planner's {planner} is {same})")

    if 0x6072 in od:
        one("0x6072", node.sdo[0x6072], int(max_torque), lambda p, h: p < h)
    if 0x607D in od:
        lo, hi = node.sdo[0x607D][1], node.sdo[0x607D][2]
        unset = int(lo.raw) == 0 and int(hi.raw) == 0
        one("0x607D.1", lo, int(position[0]), lambda p, h: p > h, unset)
        one("0x607D.2", hi, int(position[1]), lambda p, h: p < h, unset)
    return tuple(out)


def configure_stop(n: int, node: Any, setup: DriveSetup, i: int, scaling: AxisScaling) -> None:
    """Joint ``i``'s quick stop (0x605A option code, 0x6085 deceleration in counts/s^2), each written and read back,
    where the EDS has it; and the brake output 0x60FE sub 1 bit 0 handed to the master (mask sub 2 bit 0) and
    cleared: the brake opens with the power stage and closes when either goes. A read-back that differs (a drive
    that clipped or refused the value) is a :class:`TransportError` naming the object."""
    od = node.object_dictionary
    wanted: list[tuple[int, int, int, str]] = []
    if setup.quick_stop_option is not None and 0x605A in od:
        wanted.append((0x605A, 0, int(setup.quick_stop_option[i]), "quick stop option code"))
    if setup.quick_stop_deceleration is not None and 0x6085 in od:
        decel = int(round(float(setup.quick_stop_deceleration[i]) * scaling.counts_per_unit))
        wanted.append((0x6085, 0, decel, "quick stop deceleration"))
    if 0x60FE in od:
        wanted += [(0x60FE, 2, 1, "digital outputs bit mask"), (0x60FE, 1, 0, "digital outputs")]
    for index, sub, value, name in wanted:
        var = node.sdo[index][sub] if sub else node.sdo[index]
        var.raw = value
        back = int(var.raw)
        if back != value:
            raise TransportError(
                f"node {n}: 0x{index:04X}{f' sub {sub}' if sub else ''} ({name}) reads back {back} "
                f"after {value} was written"
            )


def refuse_outside_limits(
    q0: np.ndarray,
    arm_nodes: tuple[int, ...],
    scaling: dict[int, AxisScaling],
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    log: Callable[[SafetyFault], None],
) -> None:
    """Read before anything is enabled: a joint outside its limits (the URDF's) is not enabled at all.

    Within one encoder count of a limit counts as inside. The fault is handed to ``log``, then raised.
    """
    for i, n in enumerate(arm_nodes):
        tol = 1.0 / scaling[n].counts_per_unit  # one encoder count
        if not (q_lo[i] - tol <= q0[i] <= q_hi[i] + tol):
            err = SafetyFault(
                f"joint {i + 1} (drive {n}) is at {q0[i]:.4f} rad, outside its limits "
                f"[{q_lo[i]:.4f}, {q_hi[i]:.4f}] rad; not enabling any drive (bring the joint "
                "inside first; check can.home_offset if the reading is wrong)",
                node=n,
                code=CODE_POSITION_RANGE,
            )
            log(err)
            raise err


def joint_bounds(limits: Any) -> list[tuple[float, float]]:
    """(lower, upper) per joint from a JointLimits object or a (6, 2) array."""
    if hasattr(limits, "lower") and hasattr(limits, "upper"):
        return list(zip(np.asarray(limits.lower, dtype=float), np.asarray(limits.upper, dtype=float), strict=True))
    arr = np.asarray(limits, dtype=float).reshape(6, 2)
    return [(float(a), float(b)) for a, b in arr]

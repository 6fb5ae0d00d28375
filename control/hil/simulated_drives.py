"""Six simulated CiA 402 joint drives (plus the gripper's linear drive) moving a Drake simulation of the arm.

Each drive is a canopen ``LocalNode`` built from ``urdf/kejia_drive.eds``: it answers SDO,
produces heartbeats when 0x1017 is written, sends EMCY, and exchanges the PDOs of
:mod:`kejia_arm.control.can.canopen_drive` on every SYNC. On SYNC the drives

1. apply the controlwords and set-points received since the last SYNC (CiA 402 state machine),
2. step the Drake plant by one cycle period (0x60C2) with the resulting torques:
   saturated at the drive's max torque (0x6072 per mille of 0x6076) and the joint's effort
   limit; QUICK STOP ACTIVE runs the quick-stop ramp (0x605A / 0x6085) and a joint's holding
   brake closes its engage delay after its coil loses power (the joint is then locked in the plant;
   unpowered and unbraked it moves under gravity; :mod:`kejia_arm.control.hil.simulated_stop`).
   The power state follows the controlword only: a drive taken out of NMT OPERATIONAL stays
   enabled with its last set-point, as a real one does,
3. answer with TPDO1/TPDO2: statusword, encoder position (increments, rounded: the encoder
   resolution of 0x608F x 0x6091), velocity (increments/s), applied torque (per mille) and the
   SYNC counter they answer.

The plant is the simulated station's (``kejia_arm.control.station.build_plant``: the arm, the
gripper, the scene and its objects, 1 ms discrete steps), so a controller sees the same
dynamics over CAN as in pure simulation. Simulated time advances only on SYNC.

Faults are injected on request (:func:`parse_fault`), at a drive-time ``at`` (s):
``overcurrent`` / ``emcy`` (the drive faults and sends EMCY), ``following_error`` (CSP),
``heartbeat_stop`` (for good, or for ``ms`` and then produced again); and on the bus
(:class:`FaultInjectingBus`): ``loss`` (random frame loss, both directions), ``delay`` (a node's TPDOs
arrive late), ``short_pdo`` (a TPDO of the wrong length), ``bus_error`` (the adapter reports a bus error
and nothing the drives send gets through for ``ms``, then the bus works again), ``adapter_close`` (the
slcan adapter goes away).

Size: the module stays one file of about 1,500 lines, past the layout's 800: the SYNC handler steps the
drives' state machines, the plant and the injected faults on shared per-cycle state, and a split
would put that state behind an interface on the drives' fast path.
"""

from __future__ import annotations

import operator
import random
import threading
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import can
import numpy as np
from canopen.sdo import SdoAbortedError

from kejia_arm.control.can.canopen_drive import (
    ALL_NODES,
    ARM_NODES,
    GRIPPER_COUNTS_PER_M,
    GRIPPER_NODE,
    eds_path,
    load_object_dictionary,
    period_from_entries,
)
from kejia_arm.control.can.cia402 import MODE_CSP, MODE_CST, DriveState, DriveStateMachine
from kejia_arm.control.can.cycle_trace import NO_TRACE
from kejia_arm.control.can.pdo_codec import PdoLayout, compile_layout
from kejia_arm.control.hil.simulated_homing import (
    CW_HOMING_START,
    MODE_HOMING,
    SUPPORTED_METHODS,
    DriveHoming,
    HomingSettings,
)
from kejia_arm.control.hil.simulated_stop import OPTIONS_TO_DISABLED, STOP_OPTIONS, DriveStop
from kejia_arm.errors import InputError

FAULT_KINDS = (
    "loss",
    "delay",
    "short_pdo",
    "heartbeat_stop",
    "emcy",
    "overcurrent",
    "following_error",
    "adapter_close",
    "bus_error",
)
EMCY_OVERCURRENT = 0x2310
EMCY_FOLLOWING_ERROR = 0x8611
EMCY_SYNC_LENGTH = 0x8240  # CiA 301: unexpected SYNC data length
EMCY_PLANT = 0x6100  # CiA 301: internal software (here: the simulated plant could not be stepped)
#: Bandwidth of the simulated drives' own position loop in csp (Hz).
CSP_LOOP_HZ = 25.0
SW_INTERNAL_LIMIT = 1 << 11  # statusword: internal limit active (here: outside the software limits 0x607D)
#: Error register (0x1001) bits: generic, current, communication, manufacturer.
ERR_GENERIC, ERR_CURRENT, ERR_COMM = 0x01, 0x02, 0x10
#: the operation modes these drives have (0x6502: bits 5, 7, 9); 0x6060 refuses others by SDO abort
SUPPORTED_MODES = (MODE_HOMING, MODE_CSP, MODE_CST)
#: SDO abort codes (CiA 301): value range exceeded, no data available
ABORT_VALUE_RANGE, ABORT_NO_DATA = 0x06090030, 0x08000024
#: entries of the error history 0x1003 (the newest at sub-index 1)
ERROR_HISTORY_LENGTH = 8
#: manufacturer object: 1 once a homing has set the home position since power-up
HOMED_INDEX = 0x2011
#: a bus error as the adapter reports it: the slcan status flags' bus error bit (Lawicel ``F``), and on
#: python-can's virtual bus an error frame of SocketCAN's bus-error class
STATUS_BUS_ERROR, CAN_ERR_BUSERROR = 0x80, 0x080


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault: ``kind``, the node it hits (0 = all / the bus), drive time ``at`` (s) and a value.

    ``value``: loss probability (loss), delay in ms (delay), EMCY code (emcy), how long in ms (heartbeat_stop:
    0 = for good; bus_error).
    """

    kind: str
    node: int = 0
    at: float = 0.0
    value: float = 0.0
    seed: int = 0


#: the latest a fault may start (s of drive time) and the longest a TPDO may be held back (ms)
FAULT_MAX_AT = 86_400.0
FAULT_MAX_DELAY_MS = 10_000.0


def parse_fault(text: str) -> FaultSpec:
    """Parse ``kind[:key=value,...]``, e.g. ``loss:p=0.01``, ``delay:node=3,ms=8,at=1``, ``emcy:node=5,code=0x4310``."""
    kind, _, rest = text.strip().partition(":")
    if kind not in FAULT_KINDS:
        raise InputError(f"unknown fault {kind!r}; choose one of {', '.join(FAULT_KINDS)}")
    kw: dict[str, str] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        k, eq, v = item.partition("=")
        if not eq:
            raise InputError(f"fault {text!r}: expected key=value, got {item!r}")
        if k.strip() in kw:
            raise InputError(f"fault {text!r}: key {k.strip()!r} is given twice")
        kw[k.strip()] = v.strip()
    allowed = {"node", "at", "p", "ms", "code", "seed"}
    if set(kw) - allowed:
        raise InputError(f"fault {text!r}: unknown key(s) {sorted(set(kw) - allowed)}; use {sorted(allowed)}")
    try:
        node = int(kw.get("node", "0"), 0)
        at = float(kw.get("at", "0"))
        seed = int(kw.get("seed", "0"), 0)
        value = {
            "loss": float(kw.get("p", "0.01")),
            "delay": float(kw.get("ms", "10")),
            "emcy": float(int(kw.get("code", "0x1000"), 0)),
            "overcurrent": float(EMCY_OVERCURRENT),
            "following_error": float(EMCY_FOLLOWING_ERROR),
            "heartbeat_stop": float(kw.get("ms", "0")),
            "bus_error": float(kw.get("ms", "100")),
        }.get(kind, 0.0)
    except ValueError as e:
        raise InputError(f"fault {text!r}: {e}") from None
    if (
        kind in ("delay", "short_pdo", "heartbeat_stop", "emcy", "overcurrent", "following_error")
        and node not in ALL_NODES
    ):
        raise InputError(f"fault {text!r}: needs node=1..{GRIPPER_NODE}")
    if kind == "loss" and not 0.0 <= value <= 1.0:
        raise InputError(f"fault {text!r}: p must be in [0, 1]")
    if not 0 <= at <= FAULT_MAX_AT:
        raise InputError(f"fault {text!r}: at must be a time in [0, {FAULT_MAX_AT:g}] s")
    if kind in ("delay", "bus_error") and not 0 < value <= FAULT_MAX_DELAY_MS:
        raise InputError(f"fault {text!r}: ms must be a time in (0, {FAULT_MAX_DELAY_MS:g}] ms")
    if kind == "heartbeat_stop" and not 0 <= value <= FAULT_MAX_DELAY_MS:
        raise InputError(f"fault {text!r}: ms must be 0 (for good) or a time in (0, {FAULT_MAX_DELAY_MS:g}] ms")
    if kind == "emcy" and not 0 < value <= 0xFFFF:
        raise InputError(f"fault {text!r}: code must be an EMCY error code in 0x0001..0xFFFF")
    if not 0 <= seed < 2**32:
        raise InputError(f"fault {text!r}: seed must be in [0, 2^32)")
    return FaultSpec(kind, node, at, value, seed)


class FaultInjectingBus(can.BusABC):
    """The drives' bus with transport faults: random loss (both ways), late TPDOs, a short TPDO."""

    def __init__(self, inner: can.BusABC, faults: list[FaultSpec], clock: Any, *, lockstep_period: float = 0.0):
        self.inner = inner
        #: lock-step: a delayed frame is held for ceil(ms / period) SYNCs instead of a wall-clock time
        self.lockstep_period = float(lockstep_period)
        self._held: list[tuple[int, can.Message]] = []  # (SYNC number it goes out at, frame)
        self.sync_number = 0
        self.faults = [f for f in faults if f.kind in ("loss", "delay", "short_pdo")]
        #: the COB-IDs a node fault (short_pdo, delay) may act on: only these leave the cyclic path's shortcut
        self._node_fault_cobs = frozenset(c for f in self.faults if f.node for c in (0x180 + f.node, 0x280 + f.node))
        self._clock = clock  # callable -> drive time (s)
        loss = [f for f in self.faults if f.kind == "loss"]
        self._p = loss[0].value if loss else 0.0
        self._loss_at = loss[0].at if loss else 0.0
        self._rng = random.Random(loss[0].seed if loss else 0)
        self._short_done: set[int] = set()
        self.dropped = 0
        self.dropped_heartbeats: dict[int, int] = {}  # node -> heartbeats (0x700 + node) lost on the way out
        self.delayed = 0
        self.truncated = 0
        self._timers: list[threading.Timer] = []
        self.gone = False  # adapter_close without an slcan adapter: the drives fall silent
        #: bus_error: until this drive time (s) nothing the drives send gets through (the bus is in error)
        self.silent_until = -1.0
        self.silenced = 0  # frames lost to a bus error
        self.channel_info = f"faults({getattr(inner, 'channel_info', '?')})"
        super().__init__(channel=getattr(inner, "channel", None))

    def _drop(self) -> bool:
        if self._p > 0 and self._clock() >= self._loss_at and self._rng.random() < self._p:
            self.dropped += 1
            return True
        return False

    def rx_lost(self) -> bool:
        """A frame from the master, on the fast path: lost (random loss, or the drives gone)? The same draw
        from the same generator as a frame taken through :meth:`recv`."""
        return self.gone or self._drop()

    def bus_error(self, until: float) -> None:
        """The bus goes into error until drive time ``until`` (s): the adapter reports it to the host (an error
        frame; behind the slcan emulator its status flags line, bus error bit 7), and nothing the drives send
        gets through meanwhile (see :meth:`_silent`)."""
        self.silent_until = until
        report = getattr(self.inner, "report_status", None)
        try:
            if report is not None:
                report(STATUS_BUS_ERROR)
            else:  # python-can's virtual bus carries the error frame itself (SocketCAN's bus-error class)
                self.inner.send(can.Message(arbitration_id=CAN_ERR_BUSERROR, is_error_frame=True, data=b""))
        except can.CanError:
            pass

    def _silent(self) -> bool:
        if self._clock() < self.silent_until - 1e-9:
            self.silenced += 1
            return True
        return False

    def _lost_on_the_way_out(self, cob: int) -> bool:
        if self.silent_until >= 0 and self._silent():
            return True
        if not self._drop():
            return False
        if 0x701 <= cob <= 0x77F:
            node = cob - 0x700
            self.dropped_heartbeats[node] = self.dropped_heartbeats.get(node, 0) + 1
        return True

    def _node_faults(self, msg: can.Message) -> can.Message | None:
        """The node faults (short_pdo, delay) on an outgoing frame: the frame to send now, or None (held back)."""
        now = self._clock()
        cob = msg.arbitration_id
        for f in self.faults:
            if now < f.at or f.node == 0:
                continue
            if f.kind == "short_pdo" and cob == 0x180 + f.node and f.node not in self._short_done:
                self._short_done.add(f.node)
                self.truncated += 1
                msg = can.Message(arbitration_id=cob, data=bytes(msg.data[:3]), is_extended_id=False)
            elif f.kind == "delay" and cob in (0x180 + f.node, 0x280 + f.node):
                self.delayed += 1
                if self.lockstep_period > 0:
                    n_syncs = max(1, int(np.ceil(f.value / 1000.0 / self.lockstep_period - 1e-9)))
                    self._held.append((self.sync_number + n_syncs, msg))
                    return None
                t = threading.Timer(f.value / 1000.0, self._send_now, args=(msg,))
                t.daemon = True
                self._timers.append(t)
                t.start()
                return None
        return msg

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.gone or self._lost_on_the_way_out(msg.arbitration_id):
            return
        out = self._node_faults(msg)
        if out is not None:
            self._send_now(out)

    def _survivor(self, cob: int, data: bytes) -> tuple[int, bytes] | None:
        """A cyclic frame after the bus faults: None if lost or held back, else (COB-ID, bytes) as it goes out."""
        if self._lost_on_the_way_out(cob):
            return None
        if self._node_fault_cobs and cob in self._node_fault_cobs:
            out = self._node_faults(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
            if out is None:
                return None
            return out.arbitration_id, bytes(out.data)
        return cob, data

    def send_frame(self, cob: int, data: bytes) -> None:
        """The cyclic path: a standard data frame as COB-ID and bytes, with the same faults as :meth:`send`
        (the same loss draw; a frame a node fault may act on takes :meth:`send`'s way). Written through the
        inner bus's ``send_frame`` where it has one (the slcan emulator: no ``can.Message`` is built)."""
        if self.gone:
            return
        frame = self._survivor(cob, data)
        if frame is None:
            return
        cob, data = frame
        raw = getattr(self.inner, "send_frame", None)
        try:
            if raw is not None:
                raw(cob, data)
            else:
                self.inner.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
        except can.CanError:
            pass  # the adapter is gone: nothing reaches the master any more

    def send_frames(self, frames: list[tuple[int, bytes]]) -> None:
        """:meth:`send_frame` of each frame in order, the survivors handed to the inner bus together (the
        emulator writes them as one piece)."""
        if self.gone:
            return
        if self._p > 0 or self._node_fault_cobs or self.silent_until >= 0:
            frames = [f for f in (self._survivor(cob, data) for cob, data in frames) if f is not None]
        batch = getattr(self.inner, "send_frames", None)
        try:
            if batch is not None:
                batch(frames)
            else:
                for cob, data in frames:
                    self.inner.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
        except can.CanError:
            pass  # the adapter is gone: nothing reaches the master any more

    def release_held(self, sync_number: int) -> None:
        """Lock-step: send the delayed frames whose SYNC has come (before that SYNC's own answers)."""
        self.sync_number = sync_number
        if not self._held:
            return
        due = [m for k, m in self._held if k <= sync_number]
        self._held = [(k, m) for k, m in self._held if k > sync_number]
        for m in due:
            self._send_now(m)

    def _send_now(self, msg: can.Message) -> None:
        try:
            self.inner.send(msg)
        except can.CanError:
            pass  # the adapter is gone: nothing reaches the master any more

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self.inner.recv(timeout)
        if msg is not None and (self.gone or self._drop()):
            done = getattr(self.inner, "frame_dispatched", None)
            if done is not None:
                done()  # a frame taken off the emulator's queue and dropped: its consumer is done with it
            return None, False
        return msg, False

    def shutdown(self) -> None:
        for t in self._timers:
            t.cancel()
        self.inner.shutdown()
        super().shutdown()


class ArmSimulation:
    """The arm (with ``with_scene``: the simulated station's whole plant) under the drives' inner loops.

    The inner loops are evaluated before every plant step (a drive's current and position loops
    are much faster than the bus cycle): for each of the 8 axes (joints 1..6,
    fingers) ``u = clip(ff + kp (target - x) - kd xdot, -limit, limit)``, set once per cycle by
    :meth:`set_setpoints`. A CST axis has only ``ff``; a CSP axis / the gripper a PD; an engaged
    brake locks the joint (Drake joint locking) in the arm-only plant; with the scene (SAP, where
    Drake 1.51's joint locking crashed) it is a stiff PD about the position where it engaged
    (stiffness = reflected inertia x (300 rad/s)^2, damping ratio 0.8). A gripper whose position
    loop has settled (within 0.2 mm, 1 mm/s) is held the same way, so the plant can take the whole
    cycle in one advance while only feed-forward torques act.
    """

    def __init__(self, scenario: Any, q0: np.ndarray, finger0: float, *, with_scene: bool = False, scene: Any = None):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS, add_arm

        builder = DiagramBuilder()
        with_scene = with_scene or scene is not None
        self.arm_only = not with_scene
        self.object_bodies: dict[str, Any] = {}  # the scene's free objects, by name (with_scene)
        if with_scene:  # the simulated station's plant: arm, gripper, scene objects, contact (~0.5 ms a step)
            from kejia_arm.control.station import build_plant

            plant, _sg, instance, info = build_plant(builder, scenario, scene)
            self.object_bodies = {n: plant.GetBodyByName(n) for n in info.object_names}
        else:  # the arm and gripper alone, same URDF and time step: free-space motions
            from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant

            plant = builder.AddSystem(MultibodyPlant(time_step=scenario.plant.time_step))
            plant.set_name("plant")
            # no contact in this plant: TAMSI steps it ~4x faster than SAP (0.1 vs 0.4 ms a step here)
            plant.set_discrete_contact_approximation(DiscreteContactApproximation.kTamsi)
            instance = add_arm(plant, scenario.arm_urdf())
            plant.Finalize()
        self.plant = plant
        self.arm_joints = [plant.GetJointByName(j, instance) for j in ARM_JOINTS]
        self.finger_joints = [plant.GetJointByName(j, instance) for j in FINGER_JOINTS]
        joints = self.arm_joints + self.finger_joints
        self.effort = np.array(
            [plant.GetJointActuatorByName(f"{j}_actuator", instance).effort_limit() for j in ARM_JOINTS]
        )
        self.effort_list = self.effort.tolist()  # the same, as Python floats (the drives' per-cycle arithmetic)
        nq = plant.num_positions()
        qi = np.array([j.position_start() for j in joints])
        vi = nq + np.array([j.velocity_start() for j in joints])
        self._qi, self._vi = qi, vi

        order = list(ARM_JOINTS) + list(FINGER_JOINTS)
        self._u_index = np.array(
            [int(plant.GetJointActuatorByName(f"{j}_actuator", instance).input_start()) for j in order]
        )
        self._u = np.zeros(plant.num_actuators())
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.root = self.simulator.get_mutable_context()
        self.ctx = plant.GetMyMutableContextFromRoot(self.root)
        self._port = plant.get_actuation_input_port()
        # the actuation is written in place each step; GetMutableData tells Drake that what depends on it is stale
        self._u_fixed = self._port.FixValue(self.ctx, self._u)
        for j, q in zip(self.arm_joints, q0, strict=True):
            j.set_angle(self.ctx, float(q))
        for j in self.finger_joints:
            j.set_translation(self.ctx, float(finger0))
        self.h = float(plant.time_step())
        w = 300.0
        drive_params = scenario.drive_params()
        inertia = np.concatenate([drive_params.reflected_inertia, [0.05, 0.05]])
        self.brake_kp, self.brake_kd = inertia * w**2, 2 * 0.8 * inertia * w
        self.brake_limit = np.concatenate([self.effort, [200.0, 200.0]])
        self._sp = np.zeros((5, 8))
        # the gripper's position loop: the station's law (control/gripper.py) on the mean opening, its
        # reference slewed at the finger speed limit, the fingers coupled by a stiff spring-damper
        self._grip_active = False
        self._w_ref = float(finger0)
        self._grip_speed = float(drive_params.gripper.velocity)
        from kejia_arm.control.gripper import D_SYM, K_SYM

        self._k_sym, self._d_sym = K_SYM, D_SYM
        x = self.plant.GetPositionsAndVelocities(self.ctx)
        self.hold = x[qi].copy()
        self.braked = np.zeros(8, dtype=bool)
        self._braked_list = [False] * 8  # the same as a list
        self.set_setpoints(
            np.zeros(8), np.zeros(8), np.zeros(8), np.zeros(8), np.zeros(8), brake=np.ones(8, dtype=bool)
        )
        self.simulator.Initialize()

    def positions(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qdot) of the 8 axes: joints 1..6 (rad, rad/s) then the fingers (m, m/s)."""
        x = self.plant.GetPositionsAndVelocities(self.ctx)
        return x[self._qi], x[self._vi]

    def set_setpoints(
        self,
        ff: np.ndarray,
        kp: np.ndarray,
        kd: np.ndarray,
        target: np.ndarray,
        limit: np.ndarray,
        brake: Any = None,
        rate: Any = None,
        vff: Any = None,
        state: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """The inner loops for the next cycle; ``brake`` (8 bools) engages brakes (overrides the axis).

        ``rate``: the target moves at this rate from now on (csp interpolation; also the velocity reference),
        ``vff``: a velocity offset added to the velocity reference; ``state``: :meth:`positions` if the caller
        has it already (the plant has not moved since). Arrays or sequences of 8 floats."""
        sp = np.array([ff, kp, kd, target, limit], dtype=float)
        self._rate = np.zeros(8) if rate is None else np.asarray(rate, dtype=float)
        self._vff = np.zeros(8) if vff is None else np.asarray(vff, dtype=float)
        self._rate_vff = self._rate + self._vff
        self._t_set = self.root.get_time()
        if brake is not None:
            q, v = self.positions() if state is None else state
            if self.arm_only:
                engaged = [bool(b) for b in brake]
                for k in (6, 7):  # the gripper's position loop has settled: its axis is held like a brake
                    if not engaged[k] and sp[1, k] > 0 and abs(sp[3, k] - q[k]) < 2e-4 and abs(v[k]) < 1e-3:
                        engaged[k] = True
                if engaged != self._braked_list:
                    for k in range(8):  # exact brakes: Drake joint locking
                        if engaged[k] != self._braked_list[k]:
                            joint = (self.arm_joints + self.finger_joints)[k]
                            joint.Lock(self.ctx) if engaged[k] else joint.Unlock(self.ctx)
                brake = np.array(engaged)
                if any(engaged):
                    sp[:, brake] = 0.0
            else:
                brake = np.asarray(brake, dtype=bool)
                newly = brake & ~self.braked
                self.hold[newly] = q[newly]
                sp[:, brake] = np.array([np.zeros(8), self.brake_kp, self.brake_kd, self.hold, self.brake_limit])[
                    :, brake
                ]
            self.braked = brake
            self._braked_list = brake.tolist()
        active = bool(sp[1, 6] > 0 and not (self._braked_list[6] or self._braked_list[7]))
        if active and not self._grip_active:  # the reference starts where the fingers are
            self._w_ref = float(np.mean(self.positions()[0][6:]))
        self._grip_active = active
        self._sp = sp
        self._neg_limit = -sp[4]
        # only feed-forward torques: the efforts do not depend on the state, computed once (the same numbers)
        self._u_ff = None if sp[1:3].any() else np.minimum(np.maximum(sp[0], self._neg_limit), sp[4])

    def _effort(self, state: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        if self._u_ff is not None:
            return self._u_ff.copy()
        ff, kp, kd, target, limit = self._sp
        q, v = self.positions() if state is None else state
        dt = self.root.get_time() - self._t_set
        u = np.minimum(
            np.maximum(ff + kp * (target + self._rate * dt - q) + kd * (self._rate_vff - v), self._neg_limit), limit
        )
        if self._grip_active:
            w, wd = 0.5 * (q[6] + q[7]), 0.5 * (v[6] + v[7])
            f = min(max(float(kp[6] * (self._w_ref - w) - kd[6] * wd), -limit[6]), limit[6])
            c = -self._k_sym * 0.5 * (q[6] - q[7]) - self._d_sym * 0.5 * (v[6] - v[7])
            u[6], u[7] = f + c, f - c
        return u

    def advance(self, dt: float) -> None:
        """Advance ``dt`` in plant steps, the inner loops evaluated before each step."""
        if self.braked.all() and self.arm_only:
            return  # every axis locked and nothing else in the plant: nothing moves; the plant is not stepped
        root, u, h = self.root, self._u, self.h
        t_end = root.get_time() + dt
        pure_ff = self._u_ff is not None
        step = self._grip_speed * h
        t = root.get_time()
        while t < t_end - 1e-9:
            if self._grip_active:
                self._w_ref += min(max(float(self._sp[3, 6]) - self._w_ref, -step), step)
            u[self._u_index] = self._effort()
            self._u_fixed.GetMutableData().get_mutable_value().SetFromVector(u)
            self.simulator.AdvanceTo(t_end if pure_ff else min(t_end, t + h))
            t = root.get_time()

    def object_positions(self) -> dict[str, list[float]]:
        """World positions (m) of the scene's free objects (empty for the arm-only plant)."""
        return {
            n: self.plant.EvalBodyPoseInWorld(self.ctx, b).translation().tolist() for n, b in self.object_bodies.items()
        }

    def object_poses(self) -> dict[str, list[float]]:
        """World poses X_WO of the scene's free objects, each a 4x4 matrix row by row (16 floats)."""
        return {
            n: self.plant.EvalBodyPoseInWorld(self.ctx, b).GetAsMatrix4().ravel().tolist()
            for n, b in self.object_bodies.items()
        }

    def applied(self, state: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """The 8 efforts the inner loops apply now (N m, N); ``state``: :meth:`positions`, if the caller has it."""
        return self._effort(state)


@dataclass
class _DriveConfig:
    mode: int = MODE_CST
    period: float = 0.004
    rated: float = 1.0
    max_permille: int = 1000
    following_window: int = 50000
    sync_overflow: int = 0  # 0x1019


#: what a drive puts in its TPDOs each cycle, by the mapped object's name; the order of the cycle's values tuple
TX_VALUES = ("Statusword", "Position actual value", "SYNC counter echo", "Velocity actual value", "Torque actual value")
#: the actual values SDO reads see (index -> (position in SimulatedDrive.actual, bytes, signed))
ACTUAL_OBJECTS = {0x6041: (0, 2, False), 0x6064: (1, 4, True), 0x606C: (2, 4, True), 0x6077: (3, 2, True)}
_ACTUAL_NAMES = {"Statusword": 0, "Position actual value": 1, "Velocity actual value": 2, "Torque actual value": 3}


#: what a drive does with an object an RPDO writes, beyond storing it (0: only stored)
_ACTIONS = {0x6040: 1, 0x6071: 2, 0x607A: 3, 0x60B2: 4, 0x60B1: 5, 0x6072: 6, 0x6060: 7}
_ACT_CW, _ACT_TORQUE, _ACT_POSITION, _ACT_TORQUE_OFF, _ACT_VELOCITY_OFF, _ACT_MAX_TORQUE, _ACT_MODE = range(1, 8)


@dataclass(frozen=True)
class RpdoPlan:
    """One enabled RPDO compiled for the drive: its number, COB-ID, struct, whether it is synchronous (its data
    taken at the next SYNC; transmission types 0..240) or applied on reception (254, 255), and per mapped
    object where it is stored (the drive's dictionary entry of that index, the subindex), its bytes in the
    frame (start, end) and what the drive does with it (:data:`_ACTIONS`)."""

    number: int
    cob_id: int
    layout: PdoLayout
    synchronous: bool
    size: int
    slots: tuple[tuple[dict[int, bytes], int, int, int, int], ...]


def compile_rpdo(number: int, lay: PdoLayout, pdo_map: Any, store: dict[int, dict[int, bytes]]) -> RpdoPlan:
    """``store``: the drive's ``LocalNode.data_store`` (the entries the RPDO writes are made here once)."""
    slots = []
    offset = 0
    for var in pdo_map.map:
        size = var.length // 8
        index = int(var.index)
        slots.append((store.setdefault(index, {}), int(var.subindex), offset, offset + size, _ACTIONS.get(index, 0)))
        offset += size
    trans = pdo_map.trans_type if pdo_map.trans_type is not None else 1
    return RpdoPlan(number, lay.cob_id, lay, int(trans) <= 240, lay.size, tuple(slots))


@dataclass(frozen=True)
class TpdoPlan:
    """One TPDO compiled for the cycle: its COB-ID, the struct, and where each mapped value comes from.

    ``select`` picks the packed values from the cycle's tuple ``TX_VALUES + custom``: an index < 5 is one
    of :data:`TX_VALUES`; ``custom`` lists the other mapped objects (read from the object dictionary
    each cycle, as the master chose to map them) as (position in the tuple, variable)."""

    cob_id: int
    fmt: Any  # struct.Struct
    select: tuple[int, ...]
    custom: tuple[tuple[int, Any], ...] = ()

    def __post_init__(self) -> None:
        # the packed values as one tuple from the cycle's (itemgetter of one index gives the value itself)
        pick = operator.itemgetter(*self.select) if self.select else (lambda v: ())
        if len(self.select) == 1:
            single = pick
            pick = lambda v: (single(v),)  # noqa: E731
        object.__setattr__(self, "_pick", pick)

    def pack(self, values: tuple[int, ...], node: Any) -> bytes:
        if self.custom:
            extra = [0] * (max(i for i, _ in self.custom) + 1 - len(values))
            vals = list(values) + extra
            for i, var in self.custom:
                vals[i] = int(var.od.decode_raw(node.get_data(var.index, var.subindex)))
            values = tuple(vals)
        return self.fmt.pack(*self._pick(values))  # type: ignore[attr-defined]


def compile_tpdo(lay: PdoLayout, pdo_map: Any) -> TpdoPlan:
    """A :class:`TpdoPlan` from a compiled layout and its canopen map (for the variables of custom objects)."""
    select: list[int] = []
    custom: list[tuple[int, Any]] = []
    for name in lay.names:
        if name in TX_VALUES:
            select.append(TX_VALUES.index(name))
        else:
            var = next(v for v in pdo_map.map if v.name == name)
            select.append(len(TX_VALUES) + len(custom))
            custom.append((select[-1], var))
    return TpdoPlan(lay.cob_id, lay.fmt, tuple(select), tuple(custom))


@dataclass
class SimulatedDrive:
    """One node: its canopen LocalNode, CiA 402 state machine and latched set-points."""

    node_id: int
    node: Any
    sm: DriveStateMachine = field(default_factory=DriveStateMachine)
    cfg: _DriveConfig = field(default_factory=_DriveConfig)
    target_permille: int = 0
    target_position: int = 0
    max_permille: int = 1000
    applied: float = 0.0
    last_rpdo_seen: int = 0
    heartbeat_stopped: bool = False
    heartbeat_resume_at: float = 0.0  # heartbeat_stop with ms: the drive time it is produced again (0: never)
    sync_length_reported: bool = False
    home_offset: int = 0  # 0x607C
    torque_offset: int = 0  # 0x60B2, per mille
    velocity_offset: int = 0  # 0x60B1, increments/s
    controlword: int = 0  # 0x6040 as last received (RPDO or SDO)
    reference: float | None = None  # csp: where the position loop's reference ended last cycle (rad)
    limits_counts: tuple[int, int] = (-(2**31), 2**31 - 1)  # 0x607D, read at NMT start
    heartbeat_ms: int = 0  # 0x1017 as the master wrote it (lock-step: produced per SYNC, not by a timer)
    window_s: float = 0.0  # 0x1007 synchronous window (0 = none)
    layouts: dict[int, PdoLayout] = field(default_factory=dict)  # TPDO number -> its compiled map
    rpdo_layouts: dict[int, PdoLayout] = field(default_factory=dict)
    #: the TPDOs the cycle sends, compiled (in TPDO number order)
    tpdo_plans: tuple[TpdoPlan, ...] = ()
    #: every enabled RPDO, compiled (in RPDO number order), and the data of each as last received until the
    #: next SYNC takes it (None: nothing since); a drive applies every enabled RPDO it receives
    rpdo_plans: tuple[RpdoPlan, ...] = ()
    rx_data: list[bytes | None] = field(default_factory=list)
    #: statusword, position, velocity, torque actual values (0x6041, 0x6064, 0x606C, 0x6077) as last produced;
    #: SDO reads see these (a read callback), None where none was produced yet (the dictionary's value then)
    actual: list[int | None] = field(default_factory=lambda: [None, None, None, None])
    #: the homing function (joint drives; None for the gripper's axis) and controlword bit 4 as last sampled
    homing: DriveHoming | None = None
    homing_bit4: bool = False
    #: the error history 0x1003: EMCY error codes, the newest first
    error_history: list[int] = field(default_factory=list)
    #: the quick-stop ramp and the holding brake (joint drives; None for the gripper's axis)
    stop: DriveStop | None = None

    def position_limits(self) -> tuple[int, int]:
        """0x607D (min, max) position limit, in 0x6064's counts."""
        if 0x607D not in self.node.object_dictionary:
            return -(2**31), 2**31 - 1
        return self.od(0x607D, 1), self.od(0x607D, 2)

    def od(self, index: int, sub: int = 0) -> int:
        obj = self.node.object_dictionary[index]
        if sub or not hasattr(obj, "decode_raw"):
            obj = obj[sub]
        return int(obj.decode_raw(self.node.get_data(index, sub)))

    @property
    def position_zero(self) -> int:
        """The encoder count where 0x6064 reads 0: the home position plus the home offset 0x607C."""
        return (self.homing.home_count if self.homing is not None else 0) + self.home_offset

    def load_config(self) -> None:
        """Read the SDO-written configuration (at NMT start), then the PDO maps the master wrote."""
        self.read_drive_config()
        self.sync_length_reported = False
        self.limits_counts = self.position_limits()
        self.heartbeat_ms = self.od(0x1017)
        self.window_s = self.od(0x1007) * 1e-6 if 0x1007 in self.node.object_dictionary else 0.0
        self.node.tpdo.read(from_od=False)
        self.node.rpdo.read(from_od=False)
        self.layouts = {k: compile_layout(self.node.tpdo[k]) for k in self.node.tpdo if self.node.tpdo[k].enabled}
        self.rpdo_layouts = {k: compile_layout(self.node.rpdo[k]) for k in self.node.rpdo if self.node.rpdo[k].enabled}
        self.tpdo_plans = tuple(compile_tpdo(lay, self.node.tpdo[k]) for k, lay in self.layouts.items())
        self.compile_rx()

    def read_drive_config(self) -> None:
        """Mode, cycle period, rated and max torque, following window, SYNC counter from the dictionary (at
        power-up and at NMT start; SDO writes of some act at once, see ``SimulatedDrives._on_sdo_write``)."""
        self.cfg = _DriveConfig(
            mode=self.od(0x6060),
            period=period_from_entries(self.od(0x60C2, 1), self.od(0x60C2, 2)),
            rated=float(self.od(0x6076)),
            max_permille=self.od(0x6072),
            following_window=self.od(0x6065),
            sync_overflow=self.od(0x1019) if 0x1019 in self.node.object_dictionary else 0,
        )
        self.max_permille = self.cfg.max_permille
        self.limits_counts = self.position_limits()

    def compile_rx(self) -> None:
        """The RPDOs the drive takes (every enabled one, from ``rpdo_layouts``), compiled."""
        self.rpdo_plans = tuple(
            compile_rpdo(k, self.rpdo_layouts[k], self.node.rpdo[k], self.node.data_store)
            for k in sorted(self.rpdo_layouts)
        )
        self.rx_data = [None] * len(self.rpdo_plans)

    def clear_error_after_reset(self) -> None:
        """A fault reset clears 0x603F (and the error register 0x1001), as the drive's state machine did."""
        if self.sm.error_code == 0 and self.node.data_store.get(0x603F, {}).get(0, b"\0\0") != b"\0\0":
            self.node.set_data(0x603F, 0, b"\0\0")
            self.node.set_data(0x1001, 0, b"\0")

    def take_rpdos(self) -> None:
        """Apply the synchronous RPDOs received since the last SYNC, in RPDO number order."""
        rx = self.rx_data
        for k, data in enumerate(rx):
            if data is not None:
                rx[k] = None
                self.apply_rpdo(self.rpdo_plans[k], data)

    def drop_rpdos(self) -> None:
        """Not operational: RPDOs are not processed (CiA 301)."""
        for k in range(len(self.rx_data)):
            self.rx_data[k] = None

    def apply_rpdo(self, plan: RpdoPlan, data: bytes) -> None:
        """Write one RPDO's objects into the dictionary and act on those the drive uses (controlword, mode,
        set-points, max torque), whatever the mode. One shorter than its map is not processed (EMCY 0x8210)."""
        if len(data) < plan.size:
            self.emcy(0x8210, ERR_COMM)
            return
        for (entry, sub, start, end, act), v in zip(plan.slots, plan.layout.fmt.unpack_from(data), strict=True):
            if act == _ACT_MODE and v not in SUPPORTED_MODES:
                continue  # a mode the drive does not have: it stays in its mode, as 0x6060 and 0x6061 show
            entry[sub] = data[start:end]
            if not act:
                continue
            if act == _ACT_CW:
                self.apply_controlword(v)
            elif act == _ACT_TORQUE:
                self.target_permille = v
            elif act == _ACT_POSITION:
                self.target_position = v
            elif act == _ACT_TORQUE_OFF:
                self.torque_offset = v
            elif act == _ACT_VELOCITY_OFF:
                self.velocity_offset = v
            elif act == _ACT_MAX_TORQUE:
                self.max_permille = min(v, self.cfg.max_permille)
            else:
                try:
                    self.set_mode(v)
                except SdoAbortedError:
                    pass  # homing asked of the gripper's axis, which has none: it stays in its mode

    def apply_controlword(self, cw: int) -> None:
        self.controlword = cw
        self.sm.apply_controlword(cw)
        self.clear_error_after_reset()

    def set_mode(self, mode: int) -> None:
        """0x6060 written: the mode from the next cycle on (0x6061 shows it); an unknown mode is refused."""
        if mode not in SUPPORTED_MODES or (mode == MODE_HOMING and self.homing is None):
            raise SdoAbortedError(ABORT_VALUE_RANGE)
        if mode != self.cfg.mode:
            self.reference = None  # the position loop starts afresh from where the joint is
            if self.homing is not None:
                self.homing.interrupt()
        self.cfg.mode = mode

    def statusword(self) -> int:
        """0x6041: the state machine's bits, and in homing mode bits 10, 12, 13 of the homing function."""
        sw = self.sm.statusword()
        if self.cfg.mode == MODE_HOMING and self.homing is not None:
            sw |= self.homing.status_bits()
        return sw

    def homing_settings(self) -> HomingSettings:
        """0x6098, 0x6099 sub 1 / 2 and 0x609A as written."""
        return HomingSettings(self.od(0x6098), self.od(0x6099, 1), self.od(0x6099, 2), self.od(0x609A))

    def emcy(self, code: int, register: int) -> None:
        """Send an EMCY and record its code in the error history 0x1003 (the newest at sub-index 1)."""
        if code:
            self.error_history.insert(0, code & 0xFFFF)
            del self.error_history[ERROR_HISTORY_LENGTH:]
        self.node.emcy.send(code, register)

    def read_actual(self, index: int, subindex: int) -> int | None:
        """LocalNode read callback: the actual values as last produced, the mode display, the error history and
        the homed flag (None: the dictionary answers)."""
        spec = ACTUAL_OBJECTS.get(index)
        if spec is not None:
            return None if subindex else self.actual[spec[0]]
        if index == 0x6061:
            return self.cfg.mode
        if index == 0x1003:
            if subindex == 0:
                return len(self.error_history)
            return self.error_history[subindex - 1] if subindex <= len(self.error_history) else 0
        if index == HOMED_INDEX:
            return int(self.homing is not None and self.homing.homed)
        return None


class ThinningLog:
    """A time series that keeps at most ``max_entries`` samples however long the run: past that, every second
    kept sample is dropped and from then on every second one is taken (the stride doubles), so the whole run
    stays covered at a resolution that halves as it grows; the first sample and the latest one are always
    kept. A pick (tens of seconds at the cycle rate) is logged in full."""

    def __init__(self, max_entries: int = 20_000) -> None:
        if max_entries < 2:
            raise ValueError("ThinningLog keeps at least 2 entries")
        self.max_entries = int(max_entries)
        self.stride = 1  # the k-th sample appended (from 0) is kept when k is a multiple of it
        self._kept: list[tuple[float, Any]] = []
        self._n = 0
        self._latest: tuple[float, Any] | None = None  # the newest sample, when it is not a kept one

    def append(self, t: float, value: Any) -> None:
        k = self._n
        self._n += 1
        if k % self.stride:
            self._latest = (t, value)
            return
        self._latest = None
        self._kept.append((t, value))
        if len(self._kept) > self.max_entries:
            self._kept = self._kept[::2]  # the multiples of twice the stride
            self.stride *= 2
            if k % self.stride:
                self._latest = (t, value)

    def entries(self) -> list[tuple[float, Any]]:
        """The kept samples in time order, the latest appended last."""
        return self._kept + ([self._latest] if self._latest is not None else [])

    def __len__(self) -> int:
        return len(self._kept) + (self._latest is not None)

    def __bool__(self) -> bool:
        return bool(self._kept)


class SimulatedDrives:
    """Nodes 1..7 on one canopen network, stepping :class:`ArmSimulation` on every SYNC.

    The cyclic frames (each drive's set-point RPDO, SYNC) come either through canopen (``Network.notify``
    from python-can's Notifier thread: any bus) or, behind the slcan emulator, straight from its reading
    thread (:meth:`SlcanAdapterBus.fast_path`): the same handlers, the same loss draws. Everything else
    (NMT, SDO, ...) goes through canopen, whose ``LocalNode`` answers it. TPDOs are packed from the
    compiled maps and sent as bytes (:meth:`FaultInjectingBus.send_frame`).
    """

    def __init__(
        self,
        bus: can.BusABC,
        scenario: Any,
        *,
        q0: np.ndarray,
        finger0: float = 0.035,
        encoder_offset: Any = None,
        faults: list[FaultSpec] | None = None,
        adapter: Any = None,
        with_scene: bool = False,
        scene: Any = None,
        lockstep: bool = False,
        homed: bool = True,
    ):
        import canopen

        self.faults = list(faults or [])
        #: the joints power up with their home position set (0x2011 = 1, the home at encoder count 0), as drives
        #: whose multi-turn absolute encoders keep it do; False: as incremental ones, unhomed until a homing
        self.homed_at_power_up = bool(homed)
        #: per joint, the encoder's count at the joint's zero angle (how the encoder happens to be mounted);
        #: 0x6064 = encoder count - home offset 0x607C, so a master that writes the matching 0x607C reads angles
        self.encoder_offset = np.zeros(6, dtype=np.int64) if encoder_offset is None else np.asarray(encoder_offset)
        self.time = 0.0  # drive time: SYNCs x period
        self.syncs = 0
        self.adapter = adapter
        self._t_cycle = 0.0  # drive time at the start of the current SYNC's cycle: the bus faults' clock
        #: lock-step: heartbeats every 0x1017 of drive time (SYNCs x period), delays counted in SYNCs, no
        #: synchronous window; the drives' clock is then the SYNC count alone
        self.lockstep = bool(lockstep)
        self.window_expired = 0  # cycles whose answers were not sent: their work ended after the 0x1007 window
        self.plant_failure: str | None = None  # why the plant could not be stepped (it is not stepped again)
        self.bus = FaultInjectingBus(bus, self.faults, lambda: self._t_cycle)
        self.network = canopen.Network(self.bus)
        self.sim = ArmSimulation(scenario, np.asarray(q0, dtype=float), finger0, with_scene=with_scene, scene=scene)
        #: (drive time, {object: [x, y, z]}) after every cycle, when the plant has scene objects (thinned past
        #: 20 000 cycles: a run of hours does not grow without bound)
        self.object_log = ThinningLog()
        self.params = scenario.drive_params()
        # csp position loop of a joint drive: PD tuned on the reflected rotor inertia J N^2 (what the drive knows
        # of its axis): kp = J w^2, kd = 2 zeta J w, w = 2 pi 25 Hz, zeta = 0.8 (at the 1 kHz plant step: w h = 0.16)
        w = 2 * np.pi * CSP_LOOP_HZ
        inertia = self.params.reflected_inertia
        self.csp_kp, self.csp_kd = inertia * w**2, 2 * 0.8 * inertia * w
        g = scenario.gripper
        self.gripper_kp, self.gripper_kd = g.kp, g.kd
        #: encoder increments per rad of each joint (0x608F x 0x6091 / 2 pi), as Python floats for the cycle
        self._cpr_list = [float(c) / (2 * np.pi) for c in self.params.encoder_counts]
        self._enc_list = [int(e) for e in self.encoder_offset]
        self.drives: dict[int, SimulatedDrive] = {}
        self.eds = eds_path(scenario.can)  # the scenario's EDS: the drives are what it describes
        od = {n: load_object_dictionary(n, self.eds) for n in ALL_NODES}
        for n in ALL_NODES:
            node = canopen.LocalNode(n, od[n])
            self.network.add_node(node)
            d = SimulatedDrive(n, node)
            self._preset(d)
            self.drives[n] = d
            node.add_write_callback(
                lambda index, subindex, od, data, d=d: self._on_sdo_write(d, index, subindex, data)
            )
            node.add_read_callback(lambda index, subindex, od, d=d: d.read_actual(index, subindex))
        self._drive_list = [self.drives[n] for n in ALL_NODES]
        #: the shared plant's step per SYNC: drive 1's 0x60C2 at NMT start, or the last 0x60C2 written by SDO to
        #: any drive (the master writes one period to all)
        self.period = self.drives[1].cfg.period
        self.network.subscribe(0, self._on_nmt)
        self.network.subscribe(0x80, self._on_sync)
        #: the cyclic frames: RPDO COB-ID -> the drive it sets; the fast path's COB-IDs (SYNC and those)
        self._rx_of: dict[int, tuple[SimulatedDrive, int]] = {}
        self._subscribed: set[int] = set()
        self.cyclic_ids: set[int] = {0x80}
        if adapter is not None and hasattr(adapter, "fast_path"):
            # the frames the emulator's queue consumer (the Notifier) is done with: the last listener
            self.network.listeners.append(_Dispatched(adapter))
            adapter.fast_path(self.cyclic_ids, self._on_fast)
        self._lock = threading.RLock()  # the cycle vs the configuration (NMT start, SDO writes acting on it)
        self._fired: set[int] = set()
        self.fired: list[dict[str, Any]] = []
        self.on_event: Any = None
        from kejia_arm.control.hil.slcan_emulator import LatencyRecorder

        #: wall time of each SYNC's work, from its handler's start to the answers sent (s; the most recent kept)
        self.cycle_time = LatencyRecorder()
        self.trace: Any = NO_TRACE  # a CycleTrace (drives --trace FILE): the stamps of every SYNC's handling
        #: the process's CPU time (all threads) at the first SYNC's start and the latest SYNC's end (s)
        self.cpu_cycling = [0.0, 0.0]
        self._last_counter = 0
        self._own_counter = 0
        self.sync_length_errors = 0  # drives that saw a SYNC of the wrong length for their 0x1019
        self._config_generation = 0  # NMT starts so far (each reads the drives' configuration anew)
        self._sync_checked: tuple[int, int] | None = None  # (SYNC length, generation) last checked
        self.lost_syncs = 0
        self._hb_resume: list[SimulatedDrive] = []  # heartbeat_stop with ms: the drives to produce it again
        for i, f in enumerate(self.faults):  # bus faults act from their time on; report when they start
            if f.kind in ("loss", "delay", "short_pdo") and f.at == 0.0:
                self._fired.add(i)
                self.fired.append({"fault": f.kind, "node": f.node, "sync": 1, "drive_time": 0.0})

    def _preset(self, d: SimulatedDrive) -> None:
        """Drive-specific OD values (what a drive's firmware knows about its motor and encoder)."""
        node, n = d.node, d.node_id
        if n in ARM_NODES:
            i = n - 1
            # 0x608F increments per motor revolutions and 0x6091 motor per shaft revolutions, exact for any
            # gear ratio (as a fraction) and any whole number of counts per joint revolution
            ratio = Fraction(float(self.params.gear_ratio[i])).limit_denominator(1000)
            counts = int(self.params.encoder_counts[i])
            inc, revs = (counts // ratio.numerator * ratio.denominator, 1)
            if counts % ratio.numerator or ratio.denominator != 1:
                inc, revs = counts * ratio.denominator, ratio.numerator
            vals = {
                (0x608F, 1): inc,
                (0x608F, 2): revs,
                (0x6091, 1): ratio.numerator,
                (0x6091, 2): ratio.denominator,
                (0x6076, 0): int(round(self.params.effort[i] * 1000)),
            }
        else:  # the gripper's linear axis: micrometres, rated force in mN
            vals = {
                (0x608F, 1): 1000,
                (0x608F, 2): 1,
                (0x6091, 1): 1,
                (0x6091, 2): 1,
                (0x6076, 0): int(round(self.params.gripper.force_limit * 1000)),
                (0x6060, 0): MODE_CSP,
                (0x6502, 0): 0x280,  # CSP and CST: the linear axis has no homing
            }
        if n in ARM_NODES:
            # the homing parameters the drive holds from power-up (its non-volatile memory): the parameter file's
            cpr = self._cpr_list[i]
            p = self.params
            vals[(0x6098, 0)] = int(p.homing_method[i])
            vals[(0x6099, 1)] = int(round(p.homing_switch_speed[i] * cpr))
            vals[(0x6099, 2)] = int(round(p.homing_zero_speed[i] * cpr))
            vals[(0x609A, 0)] = int(round(p.homing_acceleration[i] * cpr))
            # the drive's own motion limits, from the parameter file: what a master's pre-flight reads
            vals[(0x607F, 0)] = int(round(p.velocity[i] * cpr))  # max profile velocity, counts/s
            vals[(0x6080, 0)] = int(round(p.max_motor_speed[i]))  # max motor speed, rpm
            vals[(0x6072, 0)] = int(round(1000 * p.drive_max_torque[i] / p.effort[i]))  # max torque, per mille
            pitch = int(round(p.encoder_counts[i] / p.gear_ratio[i]))  # one index pulse per motor revolution
            d.homing = DriveHoming(cpr, self._enc_list[i], float(p.home_switch[i]), pitch)
            # the quick stop and the brake as the parameter file gives them (the master writes 0x605A / 0x6085 again)
            vals[(0x605A, 0)] = int(p.quick_stop_option[i])
            vals[(0x6085, 0)] = int(round(p.quick_stop_deceleration[i] * cpr))
            delay = float(p.brake_engage_delay[i])
            d.stop = DriveStop(delay if np.isfinite(delay) else None)
            d.homing.homed = self.homed_at_power_up
        od = node.object_dictionary
        for (idx, sub), v in vals.items():
            if idx not in od:
                continue  # an EDS without the object: the drive has none
            obj = od[idx]
            obj = obj[sub] if sub or not hasattr(obj, "encode_raw") else obj
            node.set_data(idx, sub, obj.encode_raw(v))
        node.set_data(0x1018, 4, od[0x1018][4].encode_raw(0x4B4A0000 + n))
        d.read_drive_config()

    def start(self) -> None:
        """Connect the network (starts the receive thread) and announce the nodes (boot-up)."""
        q, _ = self.sim.positions()
        for n, d in self.drives.items():
            pos = self._counts(d, q[n - 1]) if n in ARM_NODES else float(np.mean(q[6:])) * GRIPPER_COUNTS_PER_M
            self._store_actuals(
                d,
                {
                    "Statusword": d.statusword(),
                    "Position actual value": int(round(pos)),
                    "Velocity actual value": 0,
                    "Torque actual value": 0,
                },
            )
        self.network.connect()
        for d in self.drives.values():
            d.sm.tick()  # self test done: SWITCH ON DISABLED
            self._store_actuals(d, {"Statusword": d.statusword()})
            d.node.nmt.state = "PRE-OPERATIONAL"
            self.network.send_message(0x700 + d.node_id, b"\x00")  # boot-up

    def _on_sdo_write(self, d: SimulatedDrive, index: int, subindex: int, data: bytes) -> None:
        """What an SDO write does at once, as on a real drive: a controlword acts (the statusword that SDO reads
        then see follows it), set-points and max torque are taken, a mode or homing method the drive lacks is
        refused (SDO abort 0x06090030), 0 written to 0x1003 sub 0 clears the error history."""

        def signed() -> int:
            return int.from_bytes(data, "little", signed=True)

        with self._lock:
            if index == 0x6040:
                d.sm.tick()
                d.apply_controlword(int.from_bytes(data[:2], "little"))
                self._store_actuals(d, {"Statusword": d.statusword()})
            elif index == 0x6060:
                d.set_mode(signed())
                self._store_actuals(d, {"Statusword": d.statusword()})
            elif index == 0x6071:
                d.target_permille = signed()
            elif index == 0x607A:
                d.target_position = signed()
            elif index == 0x60B1:
                d.velocity_offset = signed()
            elif index == 0x60B2:
                d.torque_offset = signed()
            elif index == 0x6072:
                d.cfg.max_permille = d.max_permille = int.from_bytes(data, "little")
            elif index == 0x60C2 and subindex in (1, 2):  # the cycle period, from the next SYNC on
                value = int.from_bytes(data, "little", signed=subindex == 2)
                other = d.od(0x60C2, 2 if subindex == 1 else 1)
                d.cfg.period = period_from_entries(*((value, other) if subindex == 1 else (other, value)))
                self.period = d.cfg.period
            elif index == 0x6098 and signed() not in SUPPORTED_METHODS:
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            elif index == 0x605A and signed() not in STOP_OPTIONS:
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            elif index == 0x60FE and subindex in (1, 2) and d.stop is not None:
                value = int.from_bytes(data, "little")
                d.stop.outputs, d.stop.mask = (value, d.stop.mask) if subindex == 1 else (d.stop.outputs, value)
            elif index == 0x1003 and subindex == 0:
                if any(data):
                    raise SdoAbortedError(ABORT_VALUE_RANGE)  # CiA 301: only 0 may be written (it clears)
                d.error_history.clear()
            elif index == 0x607D and subindex in (1, 2):
                lo, hi = d.limits_counts
                v = signed()
                d.limits_counts = (v, hi) if subindex == 1 else (lo, v)
            elif index == 0x607C and d.node_id in ARM_NODES:  # the position actual value moves with the home offset
                d.home_offset = signed()
                q, _ = self.sim.positions()
                self._store_actuals(d, {"Position actual value": self._counts(d, q[d.node_id - 1])})

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) < 2:
            return
        cmd, target = data[0], data[1]
        if cmd != 0x01:
            return
        with self._lock:
            for n, d in self.drives.items():
                if target in (0, n):
                    try:
                        d.load_config()
                        if self.lockstep:
                            d.node.nmt.stop_heartbeat()  # produced by the SYNCs instead
                            self.bus.lockstep_period = d.cfg.period
                    except Exception as e:  # noqa: BLE001 - a misconfigured node reports and stays put
                        d.emcy(0x6320, ERR_GENERIC)
                        print(f"drives: node {n}: bad configuration: {e}", flush=True)
            self.period = self.drives[1].cfg.period
            self._route_cyclic()
            self._config_generation += 1

    def _route_cyclic(self) -> None:
        """The RPDO COB-IDs the drives now take set-points from: for canopen's dispatch and the fast path."""
        self._rx_of = {p.cob_id: (d, k) for d in self._drive_list for k, p in enumerate(d.rpdo_plans)}
        for cob in self._rx_of:
            if cob not in self._subscribed:
                self._subscribed.add(cob)
                self.network.subscribe(cob, self._on_rpdo)
        ids = {0x80, *self._rx_of}
        self.cyclic_ids.intersection_update(ids)  # changed in place: the emulator holds this set
        self.cyclic_ids.update(ids)

    # ------------------------------------------------------------------ the cyclic frames
    def _on_fast(self, can_id: int, data: bytes, timestamp: float) -> None:
        """A cyclic frame straight from the slcan emulator's reading thread (no queue, no canopen dispatch)."""
        if self.bus.rx_lost():  # the same loss as a frame through FaultInjectingBus.recv
            return
        if can_id == 0x80:
            self._on_sync(can_id, data, timestamp)
        else:
            self._on_rpdo(can_id, data, timestamp)

    def _on_rpdo(self, can_id: int, data: bytes | bytearray, timestamp: float) -> None:
        """A set-point RPDO: kept until the next SYNC applies it (the latest one counts)."""
        entry = self._rx_of.get(can_id)
        if entry is None:
            return
        d, k = entry
        plans, rx = d.rpdo_plans, d.rx_data
        if k >= len(plans) or k >= len(rx) or plans[k].cob_id != can_id:
            return  # the maps are being recompiled (NMT start): this frame belongs to the old ones
        plan = plans[k]
        if plan.synchronous:
            rx[k] = bytes(data)
        elif d.node.nmt.state == "OPERATIONAL":  # an event-driven RPDO acts on reception
            with self._lock:
                d.sm.tick()
                d.apply_rpdo(plan, bytes(data))
                self._store_actuals(d, {"Statusword": d.statusword()})

    # ------------------------------------------------------------------ the cycle
    def _due(self, kind: str) -> list[FaultSpec]:
        """Faults of ``kind`` whose time has come (each fires once; reported through ``on_event``)."""
        out = []
        for i, f in enumerate(self.faults):
            if f.kind == kind and self.time >= f.at and i not in self._fired:
                self._fired.add(i)
                out.append(f)
                self._report({"fault": f.kind, "node": f.node, "sync": self.syncs + 1, "drive_time": self.time})
        return out

    def _report(self, event: dict[str, Any]) -> None:
        self.fired.append(event)
        if self.on_event is not None:
            self.on_event(event)

    def _on_sync(self, can_id: int, data: bytes | bytearray, timestamp: float) -> None:
        tr = self.trace  # per-SYNC stamps (control/can/cycle_trace.py; a no-op unless traced)
        tr.begin()
        tr.rusage(0)
        tr.extra(int(timestamp * 1e9))  # when the adapter read the SYNC's line (wall clock, ns)
        expired = self.window_expired
        with self._lock:
            t0 = time.monotonic()
            if not self.cpu_cycling[1]:
                self.cpu_cycling[0] = time.process_time()
            self._check_sync_length(len(data))
            if len(data):
                counter = data[0]
            else:  # no counter on the bus: the drives count SYNCs themselves (their echo is that count)
                self._own_counter = self._own_counter % 240 + 1
                counter = self._own_counter
            self._catch_up(counter)
            self._cycle(counter, timestamp)
            self.cycle_time.add(time.monotonic() - t0)
            self.cpu_cycling[1] = time.process_time()
        tr.flag(self.window_expired - expired)  # 1: the answers were not sent (the window had passed)
        tr.stamp(3, 1)

    def _check_sync_length(self, dlc: int) -> None:
        """CiA 301: a drive whose 0x1019 is 0 expects SYNC without data, one with 0x1019 > 1 a counter byte.
        A mismatch is answered with EMCY 0x8240 (unexpected SYNC data length), once per drive, as a strict
        drive does; the SYNC is still processed."""
        key = (dlc, self._config_generation)
        if key == self._sync_checked:
            return  # the same SYNC length as last time, no drive configured since: nothing new to report
        self._sync_checked = key
        for d in self._drive_list:
            if d.sync_length_reported or d.node.nmt.state != "OPERATIONAL":
                continue
            if (dlc == 0) != (d.cfg.sync_overflow <= 1):
                d.sync_length_reported = True
                self.sync_length_errors += 1
                try:
                    d.emcy(EMCY_SYNC_LENGTH, ERR_COMM)
                except can.CanError:
                    pass

    def _catch_up(self, counter: int) -> None:
        """SYNCs lost on the bus (the counter jumped): the arm kept moving; integrate those cycles with
        the set-points the drives still held, so drive time stays the master's time."""
        last, self._last_counter = self._last_counter, counter
        if not (last and counter):
            return
        lost = (counter - last - 1) % 240
        if 0 < lost < 10:
            self.lost_syncs += lost
            for _ in range(lost):
                self.sim.advance(self.period)
                self.time += self.period
                self.syncs += 1

    def _cycle(self, counter: int, t_sync: float = 0.0) -> None:
        drives = self.drives
        self._t_cycle = self.time
        if self._pending_faults():
            for f in self._due("heartbeat_stop"):
                drives[f.node].node.nmt.stop_heartbeat()
                drives[f.node].heartbeat_stopped = True
                if f.value > 0:
                    drives[f.node].heartbeat_resume_at = self.time + f.value / 1000.0
                    self._hb_resume.append(drives[f.node])
            for f in self._due("bus_error"):
                self.bus.bus_error(self.time + f.value / 1000.0)
            for kind in ("emcy", "overcurrent", "following_error"):
                for f in self._due(kind):
                    self._drive_fault(drives[f.node], int(f.value))
            for _ in self._due("delay") + self._due("short_pdo") + self._due("loss"):
                pass  # acted on by FaultInjectingBus; reported here when their time comes
            if self._due("adapter_close"):
                if self.adapter is not None:  # no answer to this SYNC; the host fails in its next I/O
                    getattr(self.adapter, "unplug", self.adapter.close_adapter)()
                else:
                    self.bus.faults.append(FaultSpec("adapter_close", 0, 0.0))
                    self.bus.gone = True
                return
        if self._hb_resume:
            self._resume_heartbeats()
        sim = self.sim
        dt = self.period
        cpr, enc = self._cpr_list, self._enc_list
        effort = sim.effort_list
        locked = [True] * 8
        csp: list[tuple[int, float, float, float, float]] = []  # (joint, target rad, limit, ff N m, v ff rad/s)
        cst = [0.0] * 6
        arm_limit = [0.0] * 6
        grip: tuple[float, float] | None = None  # (target m, force limit N)
        homing: list[tuple[int, float, float, float]] = []  # (joint, reference rad, its rate rad/s, limit N m)
        operational = [d.node.nmt.state == "OPERATIONAL" for d in self._drive_list]
        x_now = sim.positions()
        q_now = x_now[0].tolist()
        for d, up in zip(self._drive_list, operational, strict=True):
            n = d.node_id
            d.sm.tick()
            if up:
                d.take_rpdos()
            else:
                d.drop_rpdos()
            # as a real drive: the power state is the controlword's alone; an NMT state change (e.g. to
            # pre-operational) stops the PDOs, not the motor, which keeps its last set-point
            enabled = d.sm.state is DriveState.OPERATION_ENABLED
            rated = d.cfg.rated
            limit = d.max_permille * rated / 1e6
            if n <= 6:
                i = n - 1
                lim = arm_limit[i] = min(limit, effort[i])
                if d.homing is not None:
                    self._homing_edge(d, enabled, q_now[i])
                held = self._stop_step(d)
                if d.sm.state is DriveState.QUICK_STOP_ACTIVE and not held:  # the ramp, on the position loop
                    assert d.stop is not None
                    od = d.node.object_dictionary  # without 0x6085: the parameter file's deceleration
                    decel = d.od(0x6085) / cpr[i] if 0x6085 in od else float(self.params.quick_stop_deceleration[i])
                    homing.append((i, *d.stop.ramp(dt, decel, q_now[i], float(x_now[1][i])), lim))
                    locked[i], d.reference = False, None
                elif enabled and not held:
                    locked[i] = False
                    if d.cfg.mode == MODE_CST:
                        cst[i] = min(max(d.target_permille * rated / 1e6, -lim), lim)
                    elif d.cfg.mode == MODE_HOMING and d.homing is not None:
                        homing.append((i, *d.homing.step(dt, q_now[i]), lim))
                    else:
                        lo, hi = d.limits_counts  # 0x607D: the drive does not go beyond its limits
                        target = min(max(d.target_position, lo), hi)
                        t_rad = (target + d.position_zero - enc[i]) / cpr[i]
                        ff_off = min(max(d.torque_offset * rated / 1e6, -lim), lim)
                        csp.append((i, t_rad, lim, ff_off, d.velocity_offset / cpr[i]))
                else:
                    d.reference = None  # re-enabled: the position loop starts from where the joint is
                    locked[i] = held  # unpowered: held by the brake once closed, else free under gravity
            elif enabled:
                locked[6] = locked[7] = False
                grip = (d.target_position / GRIPPER_COUNTS_PER_M, limit)
        for i, target, *_rest in csp:
            d = drives[i + 1]
            if abs(target - q_now[i]) * cpr[i] > d.cfg.following_window:
                self._drive_fault(d, EMCY_FOLLOWING_ERROR)
        ff = cst + [0.0, 0.0]
        limit = arm_limit + [0.0, 0.0]
        kp, kd, target, rate, vff = ([0.0] * 8 for _ in range(5))
        for i, t, lim, tau_off, v_off in csp:
            # the drive's position loop (evaluated every plant step, 1 kHz): a reference interpolated linearly
            # from the last target to this one over the cycle (0x60C2), its slope the velocity reference
            d = drives[i + 1]
            start = q_now[i] if d.reference is None else d.reference
            d.reference = t
            kp[i], kd[i], target[i], limit[i] = self.csp_kp[i], self.csp_kd[i], start, lim
            rate[i], vff[i], ff[i] = (t - start) / dt, v_off, tau_off
        for i, start, slope, lim in homing:  # the same position loop on the homing function's reference
            kp[i], kd[i], target[i], limit[i], rate[i] = self.csp_kp[i], self.csp_kd[i], start, lim, slope
        if grip is not None:
            kp[6] = kp[7] = self.gripper_kp
            kd[6] = kd[7] = self.gripper_kd
            target[6] = target[7] = grip[0]
            limit[6] = limit[7] = grip[1]
        sim.set_setpoints(ff, kp, kd, target, limit, brake=locked, rate=rate, vff=vff, state=x_now)
        self.trace.mark(1)
        if self.plant_failure is None:
            try:
                sim.advance(dt)
            except RuntimeError as e:  # e.g. the contact solver did not converge: the drives fault, and answer on
                self._plant_failed(str(e).splitlines()[0] if str(e) else type(e).__name__)
        self.trace.mark(2)
        x = sim.positions()
        u = sim.applied(x).tolist()
        qa, va = x[0].tolist(), x[1].tolist()
        for d in self._drive_list:
            n = d.node_id
            if n <= 6:
                d.applied = 0.0 if locked[n - 1] else u[n - 1]
            else:
                d.applied = 0.0 if locked[6] else (abs(u[6]) + abs(u[7])) / 2
        self.time += dt
        self.syncs += 1
        if sim.object_bodies:
            self.object_log.append(self.time, sim.object_positions())
        window = drives[1].window_s
        if not self.lockstep and window > 0 and t_sync > 0 and time.time() - t_sync > window:
            self.window_expired += 1  # CiA 301: no synchronous PDO after the window; the master sees them missing
            return
        adapter = self.adapter
        if adapter is not None:
            adapter.cork()
        try:
            frames: list[tuple[int, bytes]] = []
            if self.lockstep:
                self.bus.release_held(self.syncs)
                self._lockstep_heartbeats(dt, frames, operational)
            self._transmit_tpdos(counter, qa, va, frames, operational)
            self.bus.send_frames(frames)
        finally:
            if adapter is not None:
                adapter.uncork()

    def _stop_step(self, d: SimulatedDrive) -> bool:
        """Joint drive ``d``'s brake coil and quick stop at this cycle's start; True when its brake holds the joint.

        A ramp that came to rest ends QUICK STOP ACTIVE by itself for option codes 1 / 2 (SWITCH ON DISABLED)."""
        st = d.stop
        if st is None:
            return d.sm.state is not DriveState.OPERATION_ENABLED
        if d.sm.state is DriveState.QUICK_STOP_ACTIVE:
            if st.at_rest and d.od(0x605A) in OPTIONS_TO_DISABLED:
                d.sm.state = DriveState.SWITCH_ON_DISABLED
                st.end_ramp()
        else:
            st.end_ramp()
        st.update_coil(d.sm.power_stage_on, self.time)
        return st.brake_closed(self.time)

    def _homing_edge(self, d: SimulatedDrive, enabled: bool, q: float) -> None:
        """Controlword bit 4, sampled once a cycle: its rising edge while enabled in homing mode starts the
        method of 0x6098, its falling edge (or the drive leaving OPERATION ENABLED) interrupts a search."""
        hm = d.homing
        assert hm is not None
        bit4 = bool(d.controlword & CW_HOMING_START)
        if enabled and d.cfg.mode == MODE_HOMING:
            if bit4 and not d.homing_bit4:
                i = d.node_id - 1
                lo, hi = d.limits_counts
                zero = d.position_zero - self._enc_list[i]
                cpr = self._cpr_list[i]
                hm.start(d.homing_settings(), q, ((lo + zero) / cpr, (hi + zero) / cpr))
            elif not bit4 and d.homing_bit4 and hm.running:
                hm.interrupt()
        elif hm.engaged:  # not enabled in homing mode: a search stops, and holding starts afresh later
            hm.interrupt()
        d.homing_bit4 = bit4

    def _resume_heartbeats(self) -> None:
        """heartbeat_stop with ms: the drives whose time has come produce their heartbeat again."""
        for d in [d for d in self._hb_resume if self.time >= d.heartbeat_resume_at - 1e-9]:
            self._hb_resume.remove(d)
            d.heartbeat_stopped = False
            event = {"fault": "heartbeat_resumed", "node": d.node_id, "sync": self.syncs + 1, "drive_time": self.time}
            self._report(event)
            if not self.lockstep and d.heartbeat_ms > 0:
                d.node.nmt.start_heartbeat(d.heartbeat_ms)

    def _pending_faults(self) -> bool:
        """Any injected fault not fired yet (the cycle then looks at which are due)."""
        return len(self._fired) < len(self.faults)

    def _lockstep_heartbeats(self, dt: float, frames: list[tuple[int, bytes]], operational: list[bool]) -> None:
        """Lock-step: each drive's heartbeat when drive time crosses a multiple of its 0x1017 (before the TPDOs),
        added to ``frames``; ``operational``: the drives' NMT state in this cycle."""
        for d, up in zip(self._drive_list, operational, strict=True):
            if d.heartbeat_stopped or d.heartbeat_ms <= 0 or not up:
                continue
            hb = d.heartbeat_ms / 1000.0
            if int(self.time / hb + 1e-9) > int((self.time - dt) / hb + 1e-9):
                frames.append((0x700 + d.node_id, b"\x05"))

    def _transmit_tpdos(
        self, counter: int, q: list[float], v: list[float], frames: list[tuple[int, bytes]], operational: list[bool]
    ) -> None:
        """TPDO1/TPDO2 of every operational node, packed by the plans compiled from the (SDO-written) maps, added
        to ``frames``; the actual values of every node kept for SDO reads. ``operational``: the drives' NMT state
        in this cycle (nothing in the cycle changes it; NMT is handled between cycles)."""
        cpr, enc = self._cpr_list, self._enc_list
        for d, up in zip(self._drive_list, operational, strict=True):
            n = d.node_id
            if n <= 6:
                i = n - 1
                pos = int(round(q[i] * cpr[i])) + enc[i] - d.position_zero
                vel = int(round(v[i] * cpr[i]))
                lo, hi = d.limits_counts
                outside = not lo <= pos <= hi
            else:
                pos, vel, outside = int(round((q[6] + q[7]) / 2 * GRIPPER_COUNTS_PER_M)), 0, False
            permille = min(max(int(round(d.applied * 1e6 / d.cfg.rated)), -32768), 32767)
            sw = d.statusword() | (SW_INTERNAL_LIMIT if outside else 0)
            act = d.actual
            act[0], act[1], act[2], act[3] = sw, pos, vel, permille
            if not up:
                continue  # no PDO outside OPERATIONAL; SDO reads still see the drive's values
            values = (sw, pos, counter, vel, permille)
            try:
                for plan in d.tpdo_plans:
                    frames.append((plan.cob_id, plan.pack(values, d.node)))
            except KeyError:
                return

    @staticmethod
    def _store_actuals(d: SimulatedDrive, values: dict[str, int]) -> None:
        """Keep the actual values for SDO reads (0x6041, 0x6064, 0x606C, 0x6077: the read callback answers them)."""
        for name, value in values.items():
            d.actual[_ACTUAL_NAMES[name]] = int(value)

    def _counts(self, d: SimulatedDrive, q: float) -> int:
        """0x6064 of a joint drive at angle ``q``: its encoder count less the home offset 0x607C."""
        i = d.node_id - 1
        return int(round(float(q) * self._cpr_list[i])) + self._enc_list[i] - d.position_zero

    def _cpr(self, i: int) -> float:
        """Encoder increments per rad of joint ``i`` (0x608F x 0x6091 / 2 pi)."""
        return self._cpr_list[i]

    def _drive_fault(self, d: SimulatedDrive, code: int) -> None:
        if d.sm.state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            return
        d.sm.fault(code)
        self._store_actuals(d, {"Statusword": d.statusword()})
        reg = ERR_GENERIC | (ERR_CURRENT if code & 0xF000 == 0x2000 else 0)
        d.node.set_data(0x603F, 0, d.node.object_dictionary[0x603F].encode_raw(code))
        d.node.set_data(0x1001, 0, d.node.object_dictionary[0x1001].encode_raw(reg))
        try:
            d.emcy(code, reg)
        except can.CanError:
            pass

    def _plant_failed(self, why: str) -> None:
        """The plant could not be stepped (its simulator is unusable from here): every drive faults with EMCY
        0x6100 and goes on answering from the state the plant was left in, so that a master sees a drive fault
        and can disable and confirm every drive, as it would with drives whose axis failed."""
        self.plant_failure = why
        self._report({"fault": "plant", "node": 0, "sync": self.syncs + 1, "drive_time": self.time, "why": why[:300]})
        for d in self._drive_list:
            self._drive_fault(d, EMCY_PLANT)

    def world_state(self) -> dict[str, Any]:
        """The plant as it stands between two cycles (the cycle's lock held): drive time (s), SYNCs so far, the
        8 axes' true positions (joints 1..6 rad, fingers m) and every scene object's pose (4x4 row by row) - what
        a camera beside the bus sees (:mod:`kejia_arm.control.hil.drives_world`)."""
        with self._lock:
            q, _ = self.sim.positions()
            return {"drive_time": self.time, "syncs": self.syncs, "q": q.tolist(), "objects": self.sim.object_poses()}

    def stop(self) -> None:
        if self.adapter is not None and hasattr(self.adapter, "fast_path"):
            self.adapter.fast_path((), None)
        for d in self.drives.values():
            try:
                d.node.nmt.stop_heartbeat()
            except Exception:  # noqa: BLE001
                pass
        try:
            self.network.disconnect()
        except Exception:  # noqa: BLE001 - the adapter may already be gone
            pass


class _Dispatched(can.Listener):
    """The last listener of the drives' Notifier: tells the slcan emulator a queued frame was dispatched."""

    def __init__(self, adapter: Any) -> None:
        self._adapter = adapter

    def on_message_received(self, msg: can.Message) -> None:
        self._adapter.frame_dispatched()

"""``CanHardwareInterface``: the Drake system that runs the arm's six CiA 402 drives (and the gripper) over CAN.

It is the only system of the project that does I/O, and it does it only in its events:

* **initialization event** - open the bus (:mod:`kejia_arm.control.can.can_transport`), refuse a cycle
  whose worst-case bus load is over the bound, check every node by SDO (device type 0x1000),
  configure it by SDO (heartbeat 0x1017, mode 0x6060, cycle 0x60C2/0x1006, max torque 0x6072),
  read its scaling (0x6076, 0x608F, 0x6091) and position, write the PDO maps, NMT start;
* **periodic event** (one per SYNC cycle) - send every node's RPDO (controlword + set-point),
  the SYNC (with a counter byte where every drive's 0x1019 was written to 240, else DLC 0, as CiA 301
  asks), wait until the deadline for the TPDOs that answer it, decode them into the discrete state,
  and supervise;
* **the end** (:meth:`CanHardwareInterface.close`, at every ending of a run) - every drive taken out of
  OPERATION ENABLED by controlword (quick stop, then disable voltage) and confirmed by statusword
  (:meth:`CanHardwareInterface.safe_stop`), *then* NMT pre-operational: NMT alone leaves a drive enabled.

The CiA 402 state machine is driven one transition per cycle (switch on disabled -> ready to
switch on -> switched on -> operation enabled) with a timeout. Supervision, with the reaction
and the number of cycles within which it is taken (``n`` = the cycle the event is seen):

================================  =================  ===========================================
event                             seen in cycle      reaction (quick stop = HOLDING, status 1;
                                                     disable = FAULT, status 2)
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
bus error / adapter gone          n                  disable (nothing can be sent), TransportError
out-of-range command              n (before send)    quick stop, never sent, SafetyFault 0x6320
out-of-range measurement          n                  quick stop, SafetyFault 0x8611 (position)
                                                     or 0x8400 (velocity)
enable timeout                    ``enable_timeout`` disable, SafetyFault naming the state
================================  =================  ===========================================

The quick-stop / disable controlword goes out in the next cycle's RPDO; the faults are kept in
:attr:`CanHardwareInterface.faults` and the event log, and :meth:`CanHardwareInterface.monitor`
(a Simulator monitor) ends the simulation once the drives report the safe state (or after
``safe_state_cycles`` if they cannot, e.g. when the bus is gone). Every frame is logged to an
``.asc`` file; supervision events go to a JSON-lines file next to it.

Discrete state layout (one vector): q (6, rad), v (6, rad/s), tau (6, N m), gripper opening (m),
grip force (N), status state, status code, supervisor mode, cycle count, consecutive misses (7).
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import can
import numpy as np
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem

from kejia_arm.control import ports
from kejia_arm.control.can.bus_load import require_within_bound
from kejia_arm.control.can.can_transport import RecordingBus, open_bus
from kejia_arm.control.can.canopen_drive import (
    ECHO,
    GRIPPER_COUNTS_PER_M,
    GRIPPER_NODE,
    AxisScaling,
    bus_load_of,
    configure_pdo_maps,
    eds_path,
    interpolation_period_entries,
    joint_scaling,
    load_object_dictionary,
    resolve_pdo_plan,
)
from kejia_arm.control.can.cia402 import (
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_QUICK_STOP,
    MODE_CSP,
    MODE_CST,
    DriveState,
    next_controlword,
    state_of,
)
from kejia_arm.control.can.pdo_codec import PdoLayout, compile_layout
from kejia_arm.errors import ArmError, InputError, ModelError, SafetyFault, ScenarioError, TransportError
from kejia_arm.system.output_files import reserve_new_files

if TYPE_CHECKING:
    from kejia_arm.control.scenario import Scenario

ENABLING, OPERATING, HOLDING, FAULT = 0, 1, 2, 3
MODE_NAMES = {ENABLING: "enabling", OPERATING: "operating", HOLDING: "holding (quick stop)", FAULT: "disabled (fault)"}
_STATUS_OF_MODE = {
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
ARM_POSITION_DESIRED, ARM_VELOCITY_DESIRED = ports.ARM_POSITION_DESIRED, ports.ARM_VELOCITY_DESIRED
CODE_PDO_TIMEOUT, CODE_PDO_LENGTH, CODE_HEARTBEAT, CODE_BUS = 0x8250, 0x8210, 0x8130, 0x8100
CODE_COMMAND_RANGE, CODE_POSITION_RANGE, CODE_VELOCITY_RANGE, CODE_ENABLE = 0x6320, 0x8611, 0x8400, 0x5441

# state vector layout
X_Q, X_V, X_TAU = slice(0, 6), slice(6, 12), slice(12, 18)
X_GP, X_GF, X_STATE, X_CODE, X_MODE, X_CYCLE = 18, 19, 20, 21, 22, 23
X_MISS = slice(24, 31)
N_STATE = 31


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
    """Wall-clock statistics of the periodic event (s)."""

    starts: list[float] = field(default_factory=list)  # the loop's wake-ups (monotonic s)
    exchange: list[float] = field(default_factory=list)  # from the wake-up to the end of the cycle's I/O
    answer: list[float] = field(default_factory=list)  # from the SYNC's write to its last answer
    missed_deadlines: int = 0  # cycles that started more than a period late or lacked answers (once each)
    overruns: int = 0
    missed_frames: int = 0
    late_frames: int = 0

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


class CanHardwareInterface(LeafSystem):
    """The CAN station's one leaf system: the station ports on one side, CANopen on the other.

    ``settings``: the scenario's ``CanSettings`` (interface, channel, bitrate, cycle_hz, node_ids,
    eds, mode, heartbeat_ms, timeout_s). ``log_dir``: where the ``.asc`` CAN log and the event log go.
    """

    def __init__(
        self,
        settings: Any,
        *,
        log_dir: str | Path = "out/can",
        limits: SupervisionLimits | None = None,
        joint_limits: Any = None,
        velocity_limits: Any = None,
        effort: Any = None,
        gripper_stroke: float | None = None,
        gripper_force: float | None = None,
        realtime: bool = True,
        drives: Any = None,
        lockstep: bool = False,
    ):
        super().__init__()
        from kejia_arm.control.can.can_transport import bus_config_of
        from kejia_arm.system.kinematics.dh import seed_limits
        from kejia_arm.system.model.drive_parameters import load_drive_parameters

        self.settings = settings
        self.limits = limits or SupervisionLimits()
        if settings.mode not in ("cst", "csp"):
            raise ScenarioError(f"field 'can.mode': must be cst or csp, got {settings.mode!r}")
        #: csp: cyclic synchronous position with torque feed-forward: the drives close the position loop on
        #: target position 0x607A, the station's torque input is their torque offset 0x60B2
        self.csp = settings.mode == "csp"
        self.arm_mode = MODE_CSP if self.csp else MODE_CST
        if len(settings.node_ids) != 6 or len(set(settings.node_ids)) != 6 or GRIPPER_NODE in settings.node_ids:
            raise ScenarioError(f"field 'can.node_ids': need 6 distinct ids other than the gripper's {GRIPPER_NODE}")
        self.period = 1.0 / float(settings.cycle_hz)
        self._missed_bound = self.limits.missed_bound(self.period)
        self.eds = eds_path(settings)
        try:
            self.pdo = resolve_pdo_plan(settings, self.eds)
        except (InputError, ModelError) as e:
            raise ScenarioError(f"field 'can': {e}") from None
        self._grip_force_mapped = any(name == "Max torque" for m in self.pdo.gripper_rpdo.values() for name, _ in m)
        self._sw_tpdo = next(k for k, m in self.pdo.tpdo.items() if any(name == "Statusword" for name, _ in m))
        self.bus_load = require_within_bound(
            bus_load_of(
                settings.cycle_hz,
                settings.bitrate,
                arm_mode=self.arm_mode,
                heartbeat_ms=settings.heartbeat_ms,
                bound=self.limits.bus_load_bound,
                plan=self.pdo,
            )
        )
        interpolation_period_entries(self.period)  # refuses a period 0x60C2 cannot hold
        try:
            self.bus_config = bus_config_of(settings)
        except InputError as e:
            raise ScenarioError(f"field 'can.interface': {e}") from None
        drives = drives if drives is not None else load_drive_parameters()
        jl = joint_limits if joint_limits is not None else seed_limits()
        self.home_offset = np.zeros(6, dtype=np.int64)
        if getattr(settings, "home_offset", None):
            self.home_offset = np.asarray(settings.home_offset, dtype=np.int64)
        self.q_lo = np.array([lo for lo, _ in _bounds(jl)])
        self.q_hi = np.array([hi for _, hi in _bounds(jl)])
        self.v_max = np.asarray(velocity_limits if velocity_limits is not None else drives.velocity, dtype=float)
        self.effort = np.asarray(effort if effort is not None else drives.effort, dtype=float)
        self.gripper_stroke = float(gripper_stroke if gripper_stroke is not None else drives.gripper.stroke)
        self.gripper_force = float(gripper_force if gripper_force is not None else drives.gripper.force_limit)
        self.arm_nodes = tuple(int(n) for n in settings.node_ids)
        self.nodes_all = self.arm_nodes + (GRIPPER_NODE,)
        self._joint_of = {n: i for i, n in enumerate(self.arm_nodes)}  # drive -> joint index (not the gripper)
        stamp = time.strftime("%Y%m%d-%H%M%S") + f"-{int(time.time() * 1e3) % 1000:03d}"
        self.log_dir = Path(log_dir)
        self.can_log = self.log_dir / f"can-{stamp}.asc"
        self.event_log = self.log_dir / f"events-{stamp}.jsonl"

        self.tau_in = self.DeclareVectorInputPort(ports.ARM_TORQUE_COMMANDED, 6)
        self.grip_in = self.DeclareVectorInputPort(ports.GRIPPER_POSITION_COMMANDED, 1)
        self.force_in = self.DeclareVectorInputPort(ports.GRIPPER_FORCE_LIMIT, 1)
        if self.csp:  # the CAN station's extra inputs in csp: where the drives' own position loops should go
            self.qd_in = self.DeclareVectorInputPort(ARM_POSITION_DESIRED, 6)
            self.vd_in = self.DeclareVectorInputPort(ARM_VELOCITY_DESIRED, 6)
        self._xi = self.DeclareDiscreteState(N_STATE)
        for name, sl in (
            (ports.ARM_POSITION_MEASURED, X_Q),
            (ports.ARM_VELOCITY_ESTIMATED, X_V),
            (ports.ARM_TORQUE_MEASURED, X_TAU),
            (ports.GRIPPER_POSITION_MEASURED, slice(X_GP, X_GP + 1)),
            (ports.GRIPPER_FORCE_MEASURED, slice(X_GF, X_GF + 1)),
            (ports.ARM_STATUS, slice(X_STATE, X_CODE + 1)),
        ):
            n = sl.stop - sl.start
            self.DeclareVectorOutputPort(
                name,
                n,
                lambda ctx, out, sl=sl: out.SetFromVector(ctx.get_discrete_state(self._xi).value()[sl]),
                prerequisites_of_calc={self.xd_ticket()},
            )
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        # 0.1 ms after the cycle's start: a torque hold sampled at the cycle's start (the controller's
        # ZeroOrderHold at the CAN period) is then read fresh - no extra cycle of delay
        self.event_offset = min(1e-4, 0.1 * self.period)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, self.event_offset, self._update)

        # I/O handles and records (the bus is outside the Context by nature)
        self.network: Any = None
        self.bus: RecordingBus | None = None
        self.nodes: dict[int, Any] = {}
        self.scaling: dict[int, AxisScaling] = {}
        self.faults: list[ArmError] = []
        self.events: list[dict[str, Any]] = []
        self.stats = LoopStats()
        self._cv = threading.Condition()
        self._rx: dict[tuple[int, int], tuple[int, dict[str, int], float]] = {}
        self._bad_length: list[tuple[int, int, int]] = []
        self._emcy: list[tuple[int, int, int]] = []
        self._last_hb: dict[int, float] = {}
        self._sync_counter = 0  # 1..SYNC_COUNTER_OVERFLOW, on the bus only when sync_counter
        self._counter_nodes: set[int] = set()  # nodes whose 0x1019 was written
        self.stop_states: dict[int, str] = {}  # what safe_stop left each drive in
        self._started = False  # NMT start sent
        self._q_target = np.zeros(6)  # csp: the targets of this cycle (rad)
        self._vd_last: np.ndarray | None = None  # csp: the desired velocity of the last cycle
        self._window_open = False  # between this cycle's SYNC and the next: TPDOs count for it (timing freshness)
        self._answered: set[int] = set()  # nodes that answered SDO during the set-up
        self.sync_counter = False
        self._fault_cycle: int | None = None
        self._safe_cycle: int | None = None
        self._statusword: dict[int, int] = {}
        self._late_sw: dict[int, tuple[int, int]] = {}  # node -> (cycle received, statusword), fresh or late
        self._cycle_now = 0
        self._enable_since = 0
        self._event_file: Any = None
        self._closed = False
        self._wall0: float | None = None
        #: lock-step: no pacing and no wall-clock deadline; each cycle waits for its answers (up to
        #: ``limits.lockstep_timeout_s``); heartbeat ages are counted in cycles x period
        self.lockstep = bool(lockstep)
        self.realtime = realtime and not self.lockstep
        self._rpdo_lay: dict[int, PdoLayout] = {}
        self._tpdo_lay: dict[tuple[int, int], PdoLayout] = {}
        self._sync_t: dict[int, tuple[int, float]] = {}  # SYNC counter -> (cycle, monotonic time of its write)
        self._t_sync = 0.0
        self._want = {(n, k) for n in self.nodes_all for k in self.pdo.tpdo}
        self._late_info: dict[int, str] = {}  # node -> what was last seen of its answers, for the fault text
        self._last_hb_cycle: dict[int, int] = {}
        self._miss_since: dict[int, tuple[int, int]] = {}  # node -> (cycle, SYNC counter) its misses began
        #: once the drives are started, the loop's own thread reads the bus (no notifier thread): each frame
        #: is read where it is needed, a TPDO decoded at once, every other frame handed to canopen
        self._inline_rx = False
        self._tpdo_of_cob: dict[int, tuple[int, int]] = {}  # TPDO COB-ID -> (node, TPDO number)
        #: True while the cycles run (drives started, not closed): a stop signal is then raised here, at a cycle's
        #: start (``stop_request`` holds its name; see ``hil_runner.stop_signals_as_interrupt``)
        self.cycling = False
        self.stop_request: list[str] = []
        self._stop_raised = False
        self._overran_now = False  # this cycle started more than a period late

    # ------------------------------------------------------------------ logging
    def _event(
        self, cycle: int, kind: str, message: str, node: int | None = None, code: int | None = None, **extra: Any
    ) -> None:
        e = {"cycle": cycle, "wall": time.time(), "kind": kind, "node": node, "code": code, "message": message, **extra}
        self.events.append(e)
        if self._event_file is not None:
            self._event_file.write(json.dumps(e) + "\n")
            self._event_file.flush()

    def _raise_fault(self, cycle: int, err: ArmError, mode: int, x: np.ndarray) -> None:
        """Record a fault and move the supervisor to ``mode`` if that is more severe."""
        self.faults.append(err)
        node = getattr(err, "node", None)
        code = getattr(err, "code", None)
        self._event(cycle, "fault", str(err), node, code, reaction=MODE_NAMES[mode], error=type(err).__name__)
        if x[X_MODE] in (ENABLING, OPERATING) or (mode == FAULT and x[X_MODE] != FAULT):
            x[X_MODE] = mode
            x[X_CODE] = float(code or 0)
        if self._fault_cycle is None:
            self._fault_cycle = cycle

    # ------------------------------------------------------------------ initialization
    def _initialize(self, context: Any, discrete_state: Any) -> EventStatus:
        x = discrete_state.get_mutable_vector(self._xi).get_mutable_value()
        x[:] = 0.0
        self.connect()
        x[X_Q] = self._q0
        x[X_GP] = self._grip0
        x[X_MODE] = ENABLING
        x[X_STATE] = ports.STATE_HOLDING
        return EventStatus.Succeeded()

    def connect(self) -> None:
        """Open the bus, configure every node by SDO, write the PDO maps, NMT start (blocking, with timeouts)."""
        import canopen

        if self.network is not None:
            return
        self.log_dir.mkdir(parents=True, exist_ok=True)
        # the names are reserved on disk: an earlier run's logs of the same name are never replaced
        self.can_log, self.event_log = reserve_new_files(self.log_dir, [self.can_log.name, self.event_log.name])
        self._event_file = open(self.event_log, "a")
        self.bus = RecordingBus(open_bus(self.bus_config), self.can_log)
        self.network = canopen.Network(self.bus)
        # the notifier thread serves the set-up (SDO); it is stopped before the cycles start, and a short
        # receive time-out lets it stop at once
        self.network.NOTIFIER_CYCLE = 0.02
        for n in self.nodes_all:
            node = canopen.RemoteNode(n, load_object_dictionary(n, self.eds))
            node.sdo.RESPONSE_TIMEOUT = self.limits.sdo_timeout
            node.sdo.MAX_RETRIES = 3  # an SDO frame lost on the bus is requested again
            self.network.add_node(node)
            self.nodes[n] = node
        self.network.connect()
        self._event(
            0, "info", f"bus open: {self.bus_config.transport} {self.bus_config.channel}; {self.bus_load.text()}"
        )
        try:
            self.network.nmt.state = "PRE-OPERATIONAL"
            q0 = np.zeros(6)
            for n in self.nodes_all:
                self._configure(n)
            # a SYNC counter only if every drive was told to expect it; otherwise SYNC has no data (DLC 0)
            self.sync_counter = set(self.nodes_all) <= self._counter_nodes
            for i, n in enumerate(self.arm_nodes):
                q0[i] = self.scaling[n].from_counts(int(self.nodes[n].sdo["Position actual value"].raw))
            self._grip0 = self.scaling[GRIPPER_NODE].from_counts(
                int(self.nodes[GRIPPER_NODE].sdo["Position actual value"].raw)
            )
            self._q0 = q0
            self._refuse_outside_limits(q0)
            now = time.monotonic()
            for n in self.nodes_all:
                self._last_hb[n] = now
                self._last_hb_cycle[n] = 0
                node = self.nodes[n]
                rpdo = self.pdo.arm_rpdo if n in self.arm_nodes else self.pdo.gripper_rpdo
                self._rpdo_lay[n] = compile_layout(node.rpdo[next(iter(rpdo))])
                for k in self.pdo.tpdo:
                    self._tpdo_lay[(n, k)] = compile_layout(node.tpdo[k])
                node.nmt.add_heartbeat_callback(lambda state, n=n: self._on_heartbeat(n))
                node.emcy.add_callback(lambda e, n=n: self._on_emcy(n, e))
                for k in self.pdo.tpdo:  # the frame's bytes straight to the decoder, not through canopen's PdoMap
                    cob = self._tpdo_lay[(n, k)].cob_id
                    try:
                        self.network.unsubscribe(cob, node.tpdo[k].on_message)
                    except (KeyError, ValueError):
                        pass  # canopen had not subscribed it
                    self.network.subscribe(cob, lambda _id, data, _ts, n=n, k=k: self._on_tpdo(n, k, data))
                    self._tpdo_of_cob[cob] = (n, k)
            self._read_inline()
            self.network.nmt.state = "OPERATIONAL"
            self._started = True
            self.cycling = True
            self._event(0, "info", "all nodes configured and started (NMT operational)")
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
            self.close()
            raise TransportError(f"CAN set-up failed on {self.bus_config.channel}: {e}") from None
        except (TransportError, SafetyFault):
            self.close()
            raise

    def _refuse_outside_limits(self, q0: np.ndarray) -> None:
        """Read before anything is enabled: a joint outside its limits (the URDF's) is not enabled at all."""
        for i, n in enumerate(self.arm_nodes):
            tol = 1.0 / self.scaling[n].counts_per_unit  # one encoder count
            if not (self.q_lo[i] - tol <= q0[i] <= self.q_hi[i] + tol):
                err = SafetyFault(
                    f"joint {i + 1} (drive {n}) is at {q0[i]:.4f} rad, outside its limits "
                    f"[{self.q_lo[i]:.4f}, {self.q_hi[i]:.4f}] rad; not enabling any drive (bring the joint "
                    "inside first; check can.home_offset if the reading is wrong)",
                    node=n,
                    code=CODE_POSITION_RANGE,
                )
                self._event(0, "fault", str(err), n, CODE_POSITION_RANGE, reaction="not enabled")
                raise err

    def _configure(self, n: int) -> None:
        import canopen

        node = self.nodes[n]
        try:
            dev = int(node.sdo[0x1000].raw)
        except canopen.SdoCommunicationError as e:
            raise TransportError(f"node {n} does not answer SDO on {self.bus_config.channel} ({e})") from None
        self._answered.add(n)
        if dev & 0xFFFF != 402:
            raise TransportError(f"node {n} is not a CiA 402 drive (device type 0x{dev:08X})")
        s = self.settings
        node.sdo["Producer heartbeat time"].raw = int(s.heartbeat_ms)
        if 0x1019 in node.object_dictionary:
            # CiA 301: the SYNC carries a counter byte only where 0x1019 says so, and 0x1019 may change
            # only while the communication cycle period 0x1006 is 0
            node.sdo["Communication cycle period"].raw = 0
            node.sdo[0x1019].raw = SYNC_COUNTER_OVERFLOW
            self._counter_nodes.add(n)
        node.sdo["Communication cycle period"].raw = int(round(self.period * 1e6))
        # the synchronous window: TPDOs come within the master's deadline after the SYNC, or not at all
        # (0 = no window: lock-step waits for the answers whenever they come)
        window = 0 if self.lockstep else int(round(self.limits.deadline_fraction * self.period * 1e6))
        if 0x1007 in node.object_dictionary:  # optional in CiA 301: a drive without it is not told
            node.sdo[0x1007].raw = window
        value, index = interpolation_period_entries(self.period)
        node.sdo[0x60C2][1].raw = value
        node.sdo[0x60C2][2].raw = index
        mode = self.arm_mode if n in self.arm_nodes else MODE_CSP
        node.sdo["Modes of operation"].raw = mode
        rated = int(node.sdo["Motor rated torque"].raw)
        if n in self.arm_nodes:
            self.scaling[n] = joint_scaling(
                int(node.sdo[0x608F][1].raw),
                int(node.sdo[0x608F][2].raw),
                int(node.sdo[0x6091][1].raw),
                int(node.sdo[0x6091][2].raw),
                rated,
            )
            i = self.arm_nodes.index(n)
            node.sdo["Max torque"].raw = min(1000, int(self.effort[i] * 1e6 / rated))
            od = node.object_dictionary
            if 0x607C in od:  # the encoder count at the joint's zero: 0x6064 is counted from it
                node.sdo[0x607C].raw = int(self.home_offset[i])
            elif self.home_offset[i]:
                raise TransportError(f"node {n}: the scenario sets a home offset, but its EDS has no 0x607C")
            if 0x607D in od:  # the drive's own position limits: the URDF's, in its counts
                sc = self.scaling[n]
                node.sdo[0x607D][1].raw = int(math.floor(self.q_lo[i] * sc.counts_per_unit))
                node.sdo[0x607D][2].raw = int(math.ceil(self.q_hi[i] * sc.counts_per_unit))
        else:
            self.scaling[n] = AxisScaling(GRIPPER_COUNTS_PER_M, float(rated))
        node.tpdo.read()
        node.rpdo.read()
        configure_pdo_maps(node.tpdo, self.pdo.tpdo, set(self.pdo.tpdo))
        rpdo = self.pdo.arm_rpdo if n in self.arm_nodes else self.pdo.gripper_rpdo
        configure_pdo_maps(node.rpdo, {**self.pdo.arm_rpdo, **self.pdo.gripper_rpdo}, set(rpdo))
        node.tpdo.save()
        node.rpdo.save()
        self._event(
            0,
            "info",
            f"node {n} configured: mode {mode}, rated {rated} m, {self.scaling[n].counts_per_unit:.1f} counts/unit",
        )

    # ------------------------------------------------------------------ receive callbacks (notifier thread)
    def _on_tpdo(self, n: int, k: int, data: bytes | bytearray, t: float | None = None) -> None:
        """A TPDO of node ``n`` (``t``: when it was read, monotonic s; now if not given)."""
        if t is None:
            t = time.monotonic()
        lay = self._tpdo_lay[(n, k)]
        with self._cv:
            if len(data) != lay.size:
                self._bad_length.append((n, k, len(data)))
            else:
                vals = dict(zip(lay.names, lay.unpack(data), strict=True))
                if self.pdo.echo:
                    echo = vals[ECHO]
                else:  # freshness by timing: it counts for the cycle whose SYNC went out before it came
                    echo = self._sync_counter if self._window_open else -1
                self._rx[(n, k)] = (echo, vals, t)
            if not self._inline_rx:  # inline, nobody waits on the condition: the loop read the frame itself
                self._cv.notify_all()

    def _on_heartbeat(self, n: int) -> None:
        self._last_hb[n] = time.monotonic()
        self._last_hb_cycle[n] = self._cycle_now

    def _on_emcy(self, n: int, e: Any) -> None:
        with self._cv:
            self._emcy.append((n, int(e.code), int(e.register)))
            self._cv.notify_all()

    def _read_inline(self) -> None:
        """Stop the notifier thread: from now on the loop reads the bus itself (:meth:`_pump`).

        Every frame would otherwise go through a second thread and the interpreter lock twice (read there,
        handed to the loop by a condition variable); read in the loop, a TPDO is decoded as it arrives.
        """
        notifier = getattr(self.network, "notifier", None)
        if notifier is not None:
            notifier.stop(1.0)
        self._inline_rx = True

    @contextlib.contextmanager
    def _notifier_for_sdo(self) -> Iterator[None]:
        """An SDO exchange during the cycles (its answer is awaited by canopen): a notifier thread reads the
        bus meanwhile, and is stopped again after."""
        if not self._inline_rx or self.bus is None:
            yield
            return
        import can

        notifier = can.Notifier(self.bus, self.network.listeners, 0.02)
        try:
            yield
        finally:
            notifier.stop(1.0)

    def _pump(self, timeout: float) -> bool:
        """Read the frames waiting (up to ``timeout`` s for the first) and dispatch them; False when none came."""
        bus = self.bus
        if bus is None or bus.error is not None:
            if timeout > 0:
                time.sleep(min(timeout, 0.01))
            return False
        t_wall, items = bus.recv_frames(max(0.0, timeout))
        t_read = time.monotonic()
        for it in items:
            if isinstance(it, tuple):  # a standard data frame, as (COB-ID, data)
                cob, data = it
            elif it.is_error_frame or it.is_remote_frame:
                continue
            else:
                cob, data = it.arbitration_id, it.data
            nk = self._tpdo_of_cob.get(cob)
            if nk is not None:
                self._on_tpdo(nk[0], nk[1], data, t_read)
                continue
            try:  # heartbeats, EMCY, SDO: canopen's own handling, as its notifier thread would do it
                self.network.notify(cob, data, t_wall)
            except Exception as e:  # noqa: BLE001 - a failing handler is a failure of the receive side
                if bus.error is None:
                    bus.error = TransportError(f"CAN receive handling failed: {type(e).__name__}: {e}")
        return bool(items)

    def _drain(self) -> None:
        """Dispatch everything that has come since the last look (inline reading), without waiting."""
        if self._inline_rx:
            for _ in range(10_000):  # bounded: a bus flooding faster than this is read on the next cycle
                if not self._pump(0.0):
                    break

    def _wait_until(self, done: Any, t_end: float) -> None:
        """Until ``done()`` (evaluated with ``_cv`` held) or ``t_end``: frames read here (inline) or by the
        notifier thread (during the set-up)."""
        while True:
            with self._cv:
                if done():
                    return
                remaining = t_end - time.monotonic()
                if remaining <= 0:
                    return
                if not self._inline_rx:
                    self._cv.wait(remaining)
                    continue
            self._pump(remaining)

    # ------------------------------------------------------------------ the cycle
    def _update(self, context: Any, discrete_state: Any) -> EventStatus:
        if self.stop_request and not self._stop_raised:  # a stop signal came: end here, before this cycle's I/O
            self._stop_raised = True
            raise KeyboardInterrupt(self.stop_request[0])
        x = discrete_state.get_mutable_vector(self._xi).get_mutable_value()
        x[:] = context.get_discrete_state(self._xi).value()
        t_start = self._pace(context.get_time())
        self.stats.starts.append(t_start)
        cycle = int(x[X_CYCLE]) + 1
        x[X_CYCLE] = cycle
        self._cycle_now = cycle
        self._drain()  # heartbeats, EMCY, late answers that came since the last cycle
        self._supervise_async(cycle, x, t_start)
        mode = int(x[X_MODE])
        tau = np.asarray(self.tau_in.Eval(context), dtype=float)
        if self.csp:
            # the target for the end of this cycle (the drives interpolate towards it over the cycle): the desired
            # state one period ahead, to second order (the acceleration from the last cycle's desired velocity)
            qd = np.asarray(self.qd_in.Eval(context), dtype=float)
            vd = np.asarray(self.vd_in.Eval(context), dtype=float)
            ad = (vd - self._vd_last) / self.period if self._vd_last is not None else np.zeros(6)
            self._vd_last = vd
            target = qd + self.period * vd + 0.5 * self.period**2 * ad
            self._q_target = np.clip(target, self.q_lo, self.q_hi)
        grip = float(self.grip_in.Eval(context)[0])
        force = float(self.force_in.Eval(context)[0])
        if mode in (ENABLING, OPERATING):
            bad = self._check_command(tau, grip, force)
            if bad is not None:
                self._raise_fault(cycle, bad, HOLDING, x)
                mode = int(x[X_MODE])
        if self.bus is not None and self.bus.error is None:
            try:
                self._send(cycle, mode, tau, grip, force, x[X_Q].copy())
            except (TransportError, Exception) as e:  # noqa: BLE001 - any send failure is a bus failure
                err = e if isinstance(e, TransportError) else TransportError(f"CAN send failed: {e}")
                if self.bus is not None and self.bus.error is None:
                    self.bus.error = err
        if self.bus is not None and self.bus.error is not None:
            if not any(isinstance(f, TransportError) for f in self.faults):
                self._raise_fault(
                    cycle, TransportError(f"CAN bus lost on {self.bus_config.channel}: {self.bus.error}"), FAULT, x
                )
                x[X_CODE] = CODE_BUS
            x[X_STATE] = _STATUS_OF_MODE[int(x[X_MODE])]
            self.stats.exchange.append(time.monotonic() - t_start)
            if self._overran_now:
                self.stats.missed_deadlines += 1
            return EventStatus.Succeeded()
        got = self._collect(t_start)
        self.stats.exchange.append(time.monotonic() - t_start)
        self._supervise_frames(cycle, x)  # an EMCY that came with this cycle's answers is named first
        self._absorb(cycle, x, got)
        x[X_STATE] = _STATUS_OF_MODE[int(x[X_MODE])]
        return EventStatus.Succeeded()

    def _pace(self, t: float) -> float:
        """Wait (GIL released) until this cycle's wall-clock time; returns the cycle's start time.

        The interface paces the loop itself rather than the Simulator's real-time rate: the
        receive thread must run while the loop waits, and a C++ sleep inside ``AdvanceTo``
        would hold the interpreter lock. A cycle that starts more than one period late is an
        overrun (counted as a missed deadline), and the schedule starts again from it: the cycles
        after it come one period apart, not back to back to catch up (a burst of SYNCs would put
        several cycles' frames on a bus that has room for one per period, and each would be late
        again). The simulation's clock then runs behind the wall clock by the stall.
        """
        now = time.monotonic()
        self._overran_now = False
        if not self.realtime:
            return now
        if self._wall0 is None:
            self._wall0 = now - t
        target = self._wall0 + t
        if target > now:
            time.sleep(target - now)
            now = time.monotonic()
        elif now - target > self.period:
            self.stats.overruns += 1
            self._overran_now = True  # a missed deadline: counted once for the cycle, with its answers' verdict
            self._wall0 += now - target  # the next cycle one period after this one
        return now

    def _supervise_async(self, cycle: int, x: np.ndarray, now: float) -> None:
        self._supervise_frames(cycle, x)
        timeout = self.limits.heartbeat_consumer_factor * self.settings.heartbeat_ms / 1000.0
        for n in self.nodes_all:
            if self.lockstep:  # the drives' clock is the SYNC count: a heartbeat's age in cycles x period
                age = (cycle - 1 - self._last_hb_cycle.get(n, cycle)) * self.period
            else:
                age = now - self._last_hb.get(n, now)
            if age > timeout + 1e-9 and not any(
                getattr(f, "code", None) == CODE_HEARTBEAT and getattr(f, "node", None) == n for f in self.faults
            ):
                self._raise_fault(
                    cycle,
                    SafetyFault(
                        f"drive {n}: heartbeat lost (none for {1e3 * age:.0f} ms, consumer time "
                        f"{1e3 * timeout:.0f} ms); quick stop",
                        node=n,
                        code=CODE_HEARTBEAT,
                    ),
                    HOLDING,
                    x,
                )

    def _supervise_frames(self, cycle: int, x: np.ndarray) -> None:
        """EMCYs and malformed PDOs received since the last look."""
        with self._cv:
            emcy, self._emcy = self._emcy, []
            bad_len, self._bad_length = self._bad_length, []
        for n, code, reg in emcy:
            if code & 0xFF00 == 0:
                self._event(cycle, "emcy", f"drive {n}: error reset", n, code)
                continue
            self._raise_fault(
                cycle,
                SafetyFault(
                    f"drive {n} sent EMCY 0x{code:04X} (error register 0x{reg:02X}): "
                    f"{_emcy_text(code)}; all drives disabled",
                    node=n,
                    code=code,
                ),
                FAULT,
                x,
            )
        for n, k, length in bad_len:
            self._raise_fault(
                cycle,
                SafetyFault(
                    f"drive {n}: TPDO{k} has {length} bytes, the map needs "
                    f"{self.nodes[n].tpdo[k].length // 8}; quick stop",
                    node=n,
                    code=CODE_PDO_LENGTH,
                ),
                HOLDING,
                x,
            )

    def _check_command(self, tau: np.ndarray, grip: float, force: float) -> ArmError | None:
        for i, n in enumerate(self.arm_nodes):
            if not math.isfinite(tau[i]) or abs(tau[i]) > self.effort[i]:
                return SafetyFault(
                    f"joint {i + 1} (drive {n}): torque command {tau[i]:.4g} N m is outside "
                    f"+-{self.effort[i]:g} N m; not sent, quick stop",
                    node=n,
                    code=CODE_COMMAND_RANGE,
                )
        if not (math.isfinite(grip) and -1e-9 <= grip <= self.gripper_stroke + 1e-9):
            return SafetyFault(
                f"gripper (drive {GRIPPER_NODE}): opening command {grip:.4g} m is outside "
                f"[0, {self.gripper_stroke:g}] m; not sent, quick stop",
                node=GRIPPER_NODE,
                code=CODE_COMMAND_RANGE,
            )
        if not (math.isfinite(force) and 0 <= force <= self.gripper_force + 1e-9):
            return SafetyFault(
                f"gripper (drive {GRIPPER_NODE}): force limit {force:.4g} N is outside "
                f"[0, {self.gripper_force:g}] N; not sent, quick stop",
                node=GRIPPER_NODE,
                code=CODE_COMMAND_RANGE,
            )
        return None

    def _send(
        self, cycle: int, mode: int, tau: np.ndarray, grip: float, force: float, x_q: np.ndarray | None = None
    ) -> None:
        """Every node's RPDO, then the SYNC, in one write (one serial write on the slcan path)."""
        if mode == OPERATING:
            cw_all: int | None = CW_ENABLE_OPERATION
        elif mode == HOLDING:
            cw_all = CW_QUICK_STOP
        elif mode == FAULT:
            cw_all = CW_DISABLE_VOLTAGE
        else:
            cw_all = None  # enabling: one transition per drive and cycle
        live = mode in (ENABLING, OPERATING)
        frames: list[tuple[int, bytes]] = []
        for n in self.nodes_all:
            if cw_all is None:
                sw = self._statusword.get(n)
                cw = next_controlword(state_of(sw) if sw is not None else None)
            else:
                cw = cw_all
            sc = self.scaling[n]
            lay = self._rpdo_lay[n]
            if n in self.arm_nodes:
                i = self.arm_nodes.index(n)
                # while enabling, the set-point is already the controller's (gravity held when the brake opens)
                tau_cmd = sc.to_permille(tau[i]) if live else 0
                if self.csp:
                    # enabling: hold where the joint is; operating: the trajectory's next target
                    assert x_q is not None
                    q_t = self._q_target[i] if mode == OPERATING else x_q[i]
                    values = {"Controlword": cw, "Target position": sc.to_counts(q_t), "Torque offset": tau_cmd}
                else:
                    values = {"Controlword": cw, "Target torque": tau_cmd}
            else:
                values = {
                    "Controlword": cw,
                    "Target position": sc.to_counts(min(max(grip, 0.0), self.gripper_stroke)),
                    # where mapped; else the force limit stays the drive's 0x6072
                    "Max torque": max(0, min(1000, sc.to_permille(force))) if live else 0,
                }
            # an object the scenario mapped that this master does not drive goes out as 0 (canopen's default)
            frames.append((lay.cob_id, lay.pack(*[values.get(nm, 0) for nm in lay.names])))
        self._sync_counter = self._sync_counter % SYNC_COUNTER_OVERFLOW + 1
        sync = bytes([self._sync_counter]) if self.sync_counter else b""  # no counter unless every drive expects one
        frames.append((0x80, sync))
        with self._cv:
            self._note_late(cycle)
            self._rx.clear()
            self._window_open = False
        assert self.bus is not None
        self.bus.send_frames(frames)
        self._t_sync = time.monotonic()
        self._sync_t[self._sync_counter] = (cycle, self._t_sync)
        with self._cv:
            self._window_open = True

    def _note_late(self, cycle: int) -> None:
        """Answers in the buffer that are not this cycle's (called with ``_cv`` held): late, with by how much."""
        for (n, k), (echo, vals, t) in self._rx.items():
            if echo == self._sync_counter:
                continue
            self.stats.late_frames += 1
            if k == self._sw_tpdo:  # a late answer still tells the drive's state (safe-state check only)
                self._late_sw[n] = (cycle, vals["Statusword"])
            seen = self._sync_t.get(echo)
            if not self.pdo.echo:
                self._late_info[n] = f"TPDO{k} came after its SYNC's window (no SYNC echo mapped: age unknown)"
                continue
            if seen is None:
                self._late_info[n] = f"TPDO{k} answered SYNC {echo}, which this master did not send recently"
                continue
            c, t_sync = seen
            window = self.limits.deadline_fraction * self.period
            self._late_info[n] = (
                f"TPDO{k} answering SYNC {echo} (cycle {c}) came {1e3 * (t - t_sync):.1f} ms after it"
                + (
                    ""
                    if self.lockstep
                    else f", {1e3 * (t - t_sync - window):.1f} ms past the {1e3 * window:.1f} ms window"
                )
            )

    def _collect(self, t_start: float) -> dict[tuple[int, int], dict[str, int]]:
        """Wait for this SYNC's answers: until the deadline counted from the SYNC (lock-step: until all are in,
        or the lock-step time-out)."""
        wait = self.limits.lockstep_timeout_s if self.lockstep else self.limits.deadline_fraction * self.period
        deadline = self._t_sync + wait
        want = self._want
        counter = self._sync_counter

        def done() -> bool:
            fresh = {key for key, (echo, _, _) in self._rx.items() if echo == counter}
            return want <= fresh or bool(self._bad_length or self._emcy)

        self._wait_until(done, deadline)
        with self._cv:
            got = {key: vals for key, (echo, vals, _) in self._rx.items() if echo == counter}
            t_last = max((t for echo, _, t in self._rx.values() if echo == counter), default=None)
            self._note_late(self._cycle_now)
            self._rx.clear()  # what comes from now on until the next SYNC is late
        if t_last is not None:
            self.stats.answer.append(t_last - self._t_sync)
        missing = len(want - set(got))
        self.stats.missed_frames += missing
        if missing or self._overran_now:  # one count per cycle, whether it started late or lacked answers
            self.stats.missed_deadlines += 1
        return got

    def _absorb(self, cycle: int, x: np.ndarray, got: dict[tuple[int, int], dict[str, int]]) -> None:
        miss = x[X_MISS]
        joint_of = self._joint_of
        for j, n in enumerate(self.nodes_all):
            parts = [got.get((n, k)) for k in self.pdo.tpdo]  # this cycle's TPDOs of node n (None: missing)
            vals = {name: v for part in parts if part is not None for name, v in part.items()}
            sc = self.scaling[n]
            if any(part is None for part in parts):
                miss[j] += 1
                if miss[j] == 1:
                    k_missing = [k for k, part in zip(self.pdo.tpdo, parts, strict=True) if part is None]
                    self._late_info.pop(n, None)
                    self._miss_since[n] = (cycle, self._sync_counter)
                    self._event(
                        cycle,
                        "missed",
                        f"drive {n}: TPDO{k_missing[0]} answering SYNC {self._sync_counter} not in "
                        + ("by the lock-step time-out" if self.lockstep else "by the deadline")
                        + "; last value held",
                        n,
                    )
                if miss[j] >= self._missed_bound and x[X_MODE] == OPERATING:  # enabling: its timeout rules
                    c0, s0 = self._miss_since[n]
                    seen = self._late_info.get(n)
                    what = f"late: {seen}" if seen else "missing: nothing from it answered them"
                    self._raise_fault(
                        cycle,
                        SafetyFault(
                            f"drive {n}: no TPDO in time for {int(miss[j])} consecutive SYNCs "
                            f"({s0}..{self._sync_counter}, cycles {c0}..{cycle}, {1e3 * miss[j] * self.period:.0f} ms)"
                            f"; {what}; quick stop",
                            node=n,
                            code=CODE_PDO_TIMEOUT,
                        ),
                        HOLDING,
                        x,
                    )
            else:
                miss[j] = 0
            if "Statusword" in vals:
                self._statusword[n] = vals["Statusword"]
            i = joint_of.get(n)
            if i is None:  # the gripper
                if "Position actual value" in vals:
                    x[X_GP] = sc.from_counts(vals["Position actual value"])
                if "Torque actual value" in vals:
                    x[X_GF] = sc.from_permille(vals["Torque actual value"])
                continue
            if "Position actual value" in vals:
                x[X_Q.start + i] = sc.from_counts(vals["Position actual value"])
            elif x[X_MODE] == OPERATING:  # hold: extrapolate with the last velocity
                x[X_Q.start + i] += self.period * x[X_V.start + i]
            if "Velocity actual value" in vals:
                x[X_V.start + i] = sc.from_counts(vals["Velocity actual value"])
            if "Torque actual value" in vals:
                x[X_TAU.start + i] = sc.from_permille(vals["Torque actual value"])
        states = {n: state_of(self._statusword[n]) for n in self.nodes_all if n in self._statusword}
        mode = int(x[X_MODE])
        if mode == ENABLING:
            if len(states) == len(self.nodes_all) and all(s is DriveState.OPERATION_ENABLED for s in states.values()):
                x[X_MODE] = OPERATING
                self._event(cycle, "info", "all drives OPERATION ENABLED")
            else:
                self._enable_since += 1
                if self._enable_since % 10 == 0:  # a node that missed the NMT start (lost frame) gets it again
                    for n in self.nodes_all:
                        if n not in self._statusword:
                            self.nodes[n].nmt.send_command(0x01)
                if self._enable_since > 4 * self.limits.enable_timeout_cycles:
                    n, s = next(
                        ((n, s) for n, s in states.items() if s is not DriveState.OPERATION_ENABLED),
                        (self.nodes_all[0], None),
                    )
                    self._raise_fault(
                        cycle,
                        SafetyFault(
                            f"drive {n}: not OPERATION ENABLED after {self._enable_since} cycles (stuck in "
                            f"{s.value if s else 'no statusword'})",
                            node=n,
                            code=CODE_ENABLE,
                        ),
                        FAULT,
                        x,
                    )
        elif mode == OPERATING:
            for n, s in states.items():
                if s is not DriveState.OPERATION_ENABLED:
                    code = 0
                    if s is DriveState.FAULT:
                        with self._notifier_for_sdo():
                            code = int(self.nodes[n].sdo["Error code"].raw)
                    self._raise_fault(
                        cycle,
                        SafetyFault(
                            f"drive {n} left OPERATION ENABLED (now {s.value if s else '?'}"
                            f", error code 0x{code:04X}); all drives disabled",
                            node=n,
                            code=code,
                        ),
                        FAULT,
                        x,
                    )
                    break
            q, v = x[X_Q], x[X_V]
            for i, n in enumerate(self.arm_nodes):
                if int(x[X_MODE]) != OPERATING:
                    break
                if (
                    q[i] < self.q_lo[i] - self.limits.position_margin
                    or q[i] > self.q_hi[i] + self.limits.position_margin
                ):
                    self._raise_fault(
                        cycle,
                        SafetyFault(
                            f"joint {i + 1} (drive {n}): position {q[i]:.4f} rad outside "
                            f"[{self.q_lo[i]:.4f}, {self.q_hi[i]:.4f}] + margin; quick stop",
                            node=n,
                            code=CODE_POSITION_RANGE,
                        ),
                        HOLDING,
                        x,
                    )
                elif abs(v[i]) > self.limits.velocity_factor * self.v_max[i]:
                    self._raise_fault(
                        cycle,
                        SafetyFault(
                            f"joint {i + 1} (drive {n}): velocity {v[i]:.3f} rad/s over "
                            f"{self.limits.velocity_factor:g} x {self.v_max[i]:g}; quick stop",
                            node=n,
                            code=CODE_VELOCITY_RANGE,
                        ),
                        HOLDING,
                        x,
                    )
        for n in self.nodes_all:
            if (n, self._sw_tpdo) in got:
                self._late_sw[n] = (cycle, got[(n, self._sw_tpdo)]["Statusword"])
        if self._fault_cycle is not None and self._safe_cycle is None:
            latest = {n: self._late_sw.get(n) for n in self.nodes_all}
            after = all(v is not None and v[0] > self._fault_cycle for v in latest.values())
            safe = after and all(state_of(v[1]) is not DriveState.OPERATION_ENABLED for v in latest.values() if v)
            if safe:
                states = {n: state_of(v[1]) for n, v in latest.items() if v}
                self._safe_cycle = cycle
                self._event(
                    cycle,
                    "safe",
                    "all drives report a safe state: "
                    + ", ".join(f"{n}: {s.value}" for n, s in states.items() if s is not None),
                )

    # ------------------------------------------------------------------ results
    def monitor(self, root_context: Any) -> EventStatus:
        """A Simulator monitor: terminate once a fault's safe state is reached (or cannot be confirmed)."""
        if self._fault_cycle is None:
            return EventStatus.Succeeded()
        cycle = int(self.GetMyContextFromRoot(root_context).get_discrete_state(self._xi).value()[X_CYCLE])
        if self._safe_cycle is not None or cycle - self._fault_cycle >= self.limits.safe_state_cycles:
            return EventStatus.ReachedTermination(self, str(self.faults[0]))
        return EventStatus.Succeeded()

    @property
    def first_fault(self) -> ArmError | None:
        return self.faults[0] if self.faults else None

    def fault_cycle(self) -> int | None:
        return self._fault_cycle

    def safe_cycle(self) -> int | None:
        return self._safe_cycle

    def safe_stop(self) -> dict[int, str]:
        """Bring every drive to a non-enabled CiA 402 state by controlword, confirmed by statusword.

        Called by :meth:`close` at every ending (completion, fault, interruption, an exception), before
        NMT: an NMT state change does not move a drive's power state machine, so without this a CST drive
        would stay enabled, holding its last torque. Per drive, one cycle at a time (RPDO + SYNC, the
        set-points left as they were, i.e. the last torque held): OPERATION ENABLED -> quick stop 0x02
        (transition 11) -> QUICK STOP ACTIVE -> disable voltage 0x00 (transition 12); a drive that is
        switched on / ready to switch on gets 0x00 as well (transitions 7, 9, 10). Done when every drive's
        statusword, answering a SYNC sent during this stop, decodes to a non-enabled state; a drive that
        does not answer within ``enable_timeout_cycles`` per transition is reported unconfirmed.
        Returns {node: final state name} and logs a ``safe_stop`` event. Not real-time: each cycle waits
        for its answers (or ``period`` + 50 ms).
        """

        result: dict[int, str] = {}
        if self.network is None or self.bus is None or not self.nodes:
            return result
        if self.bus.error is not None:
            result = {n: "unconfirmed (bus gone)" for n in self.nodes_all}
            self._event(self._cycle_now, "safe_stop", f"drives not confirmed disabled: {self.bus.error}")
            self.stop_states = result
            return result
        enabled = (DriveState.OPERATION_ENABLED, DriveState.QUICK_STOP_ACTIVE)
        if not self._started:  # no PDOs yet: read each statusword by SDO, and disable by SDO what is enabled
            with self._notifier_for_sdo():
                result = self._sdo_safe_stop(enabled)
            self._event(
                self._cycle_now,
                "safe_stop",
                "drives never started; read by SDO: " + ", ".join(f"{n}: {v}" for n, v in result.items()),
            )
            self.stop_states = result
            return result
        return self._pdo_safe_stop(enabled)

    def _sdo_safe_stop(self, enabled: tuple[DriveState, ...]) -> dict[int, str]:
        """Before the PDOs run: each statusword read by SDO, and what is enabled disabled by SDO."""
        import canopen

        result: dict[int, str] = {}
        for n, node in self.nodes.items():
            if n not in self._answered:
                result[n] = "unconfirmed (did not answer SDO)"
                continue
            try:
                s = state_of(int(node.sdo[0x6041].raw))
                if s in enabled:
                    node.sdo[0x6040].raw = CW_DISABLE_VOLTAGE
                    s = state_of(int(node.sdo[0x6041].raw))
                result[n] = s.value if s else "no statusword"
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
                result[n] = f"unconfirmed (SDO: {e})"
        return result

    def _pdo_safe_stop(self, enabled: tuple[DriveState, ...]) -> dict[int, str]:
        """Once the PDOs run: quick stop, then disable voltage by controlword, one cycle at a time."""
        import canopen

        assert self.bus is not None and self.network is not None
        result: dict[int, str] = {}
        last: dict[int, DriveState | None] = {
            n: (state_of(self._statusword[n]) if n in self._statusword else None) for n in self.nodes_all
        }
        max_cycles = 3 * self.limits.enable_timeout_cycles
        cycle = self._cycle_now
        confirmed: set[int] = set()
        quick_stops = dict.fromkeys(self.nodes_all, 0)
        silent = 0  # cycles in a row in which no drive answered
        for _ in range(max_cycles):
            cycle += 1
            for n in self.nodes_all:
                s = last[n]
                # quick stop while enabled (for at most QUICK_STOP_CYCLES without a QUICK STOP ACTIVE answer:
                # a drive that does not answer gets disable voltage after it all the same)
                if s is DriveState.OPERATION_ENABLED and quick_stops[n] < QUICK_STOP_CYCLES:
                    cw = CW_QUICK_STOP
                    quick_stops[n] += 1
                else:
                    cw = CW_DISABLE_VOLTAGE
                m = self.nodes[n].rpdo[1 if n in self.arm_nodes else 2]
                try:
                    m["Controlword"].raw = cw
                    m.transmit()
                except (TransportError, can.CanError, canopen.SdoError, OSError, ValueError, KeyError):
                    break
            self._sync_counter = self._sync_counter % SYNC_COUNTER_OVERFLOW + 1
            with self._cv:
                self._rx.clear()
                self._window_open = False
            try:
                self.network.sync.transmit(self._sync_counter if self.sync_counter else None)
            except (TransportError, can.CanError, OSError):
                break
            with self._cv:
                self._window_open = True
            t_end = time.monotonic() + self.period + 0.05

            def all_answered() -> bool:
                assert self.bus is not None
                fresh = {
                    n for (n, k), (echo, _, _) in self._rx.items() if k == self._sw_tpdo and echo == self._sync_counter
                }
                return fresh >= set(self.nodes_all) or self.bus.error is not None

            self._wait_until(all_answered, t_end)
            with self._cv:
                answered = {
                    n for (n, k), (echo, _, _) in self._rx.items() if k == self._sw_tpdo and echo == self._sync_counter
                }
                silent = 0 if answered else silent + 1
                for (n, k), (echo, vals, _) in self._rx.items():
                    if k == self._sw_tpdo and echo == self._sync_counter:
                        self._statusword[n] = vals["Statusword"]
                        last[n] = state_of(vals["Statusword"])
                        if last[n] not in enabled and last[n] is not None:
                            confirmed.add(n)
                        else:
                            confirmed.discard(n)
            if confirmed >= set(self.nodes_all) or self.bus.error is not None or silent >= QUICK_STOP_CYCLES + 3:
                break
        for n in self.nodes_all:
            s = last[n]
            result[n] = (s.value if s else "no statusword") + ("" if n in confirmed else " (unconfirmed)")
        ok = confirmed >= set(self.nodes_all)
        self._event(
            cycle,
            "safe_stop",
            ("all drives disabled by controlword: " if ok else "drives NOT all confirmed disabled: ")
            + ", ".join(f"{n}: {v}" for n, v in result.items()),
            confirmed=sorted(confirmed),
        )
        self.stop_states = result
        return result

    def close(self) -> None:
        """Disable every drive by controlword (:meth:`safe_stop`), then NMT pre-operational, and close the bus
        and the logs (flushed: nothing written is lost)."""
        if self._closed:
            return
        self.cycling = False
        try:
            self.safe_stop()
        except Exception as e:  # noqa: BLE001 - closing goes on: NMT, the logs' end
            self._event(self._cycle_now, "safe_stop", f"safe stop failed: {type(e).__name__}: {e}")
        self._closed = True
        if self.network is not None:
            try:
                if self.bus is not None and self.bus.error is None:
                    self.network.nmt.state = "PRE-OPERATIONAL"
            except Exception:  # noqa: BLE001 - closing must not fail on a dead bus
                pass
            try:
                self.network.disconnect()
            except Exception:  # noqa: BLE001
                pass
        if self.bus is not None:
            self.bus.shutdown()
        if self._event_file is not None:
            self._event_file.close()
            self._event_file = None


def _bounds(limits: Any) -> list[tuple[float, float]]:
    """(lower, upper) per joint from a JointLimits object or a (6, 2) array."""
    if hasattr(limits, "lower") and hasattr(limits, "upper"):
        return list(zip(np.asarray(limits.lower, dtype=float), np.asarray(limits.upper, dtype=float), strict=True))
    arr = np.asarray(limits, dtype=float).reshape(6, 2)
    return [(float(a), float(b)) for a, b in arr]


def urdf_joint_limits(urdf: str | Path) -> np.ndarray:
    """(6, 2) lower/upper limits (rad) of joint1..joint6 as the URDF states them (its ``<limit>`` elements)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(str(urdf)).getroot()
    except (OSError, ET.ParseError) as e:
        raise ScenarioError(f"{urdf}: cannot read the joint limits: {e}") from None
    out = np.zeros((6, 2))
    for i in range(6):
        lim = root.find(f"./joint[@name='joint{i + 1}']/limit")
        if lim is None or "lower" not in lim.attrib or "upper" not in lim.attrib:
            raise ScenarioError(f"{urdf}: joint{i + 1} has no <limit lower upper>")
        out[i] = float(lim.attrib["lower"]), float(lim.attrib["upper"])
    return out


def _emcy_text(code: int) -> str:
    from canopen.emcy import EmcyError

    return EmcyError(code, 0, b"", 0.0).get_desc() or "unknown error"


@dataclass(frozen=True)
class CanRuntime:
    """How a CAN station runs, beside what the scenario says about the bus: where its logs go, the
    supervision's limits, and lock-step (no wall clock: each cycle waits for its answers)."""

    log_dir: str | Path = "out/can"
    limits: SupervisionLimits | None = None
    lockstep: bool = False


def make_can_station(scenario: Scenario, runtime: CanRuntime | None = None) -> Any:
    """The CAN station: a Diagram around one :class:`CanHardwareInterface`, exporting the station ports.

    The interface is the subsystem named ``can_hardware_interface`` (see :func:`can_interface_of`).
    """
    rt = runtime or CanRuntime()
    builder = DiagramBuilder()
    hw = builder.AddNamedSystem(
        "can_hardware_interface",
        CanHardwareInterface(
            scenario.can,
            log_dir=rt.log_dir,
            limits=rt.limits,
            drives=scenario.drive_params(),
            joint_limits=urdf_joint_limits(scenario.arm_urdf()),
            lockstep=rt.lockstep,
        ),
    )
    for name in ports.INPUTS:
        builder.ExportInput(hw.GetInputPort(name), name)
    if scenario.can.mode == "csp":
        for name in (ARM_POSITION_DESIRED, ARM_VELOCITY_DESIRED):
            builder.ExportInput(hw.GetInputPort(name), name)
    for name in ports.OUTPUTS:
        builder.ExportOutput(hw.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram


def can_interface_of(station: Any) -> CanHardwareInterface:
    """The :class:`CanHardwareInterface` inside a CAN station (or inside a diagram that holds the station)."""
    for path in ("can_hardware_interface",):
        try:
            return station.GetSubsystemByName(path)
        except RuntimeError:
            pass
    try:
        return station.GetSubsystemByName("station").GetSubsystemByName("can_hardware_interface")
    except RuntimeError:
        raise InputError("this diagram has no CAN station") from None

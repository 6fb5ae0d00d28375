"""``CanMaster``: the CANopen master that runs the arm's six CiA 402 drives (and the gripper) over CAN.

It knows nothing of Drake: give it the scenario's ``CanSettings`` and the joint limits, call
:meth:`CanMaster.start` once, then :meth:`CanMaster.cycle` once per SYNC cycle with the cycle's
:class:`Setpoints`, and :meth:`CanMaster.close` at every ending of a run.

* :meth:`CanMaster.connect` - open the bus (:mod:`kejia_arm.control.can.can_transport`; a cycle over the
  bus-load bound is refused when the master is made), configure every node by SDO
  (:mod:`kejia_arm.control.can.drive_setup`), refuse to enable anything while a joint is outside its
  limits, write the PDO maps, NMT start;
* :meth:`CanMaster.cycle` - pace (real time) or not (lock-step), send every node's RPDO and the SYNC (with
  a counter byte where every drive's 0x1019 was written to 240, else DLC 0, as CiA 301 asks), wait for
  the TPDOs that answer it (:mod:`kejia_arm.control.can.exchange`), decode and supervise them
  (:mod:`kejia_arm.control.can.supervision`); returns the cycle's :class:`Measurements`;
* :meth:`CanMaster.close` - every drive taken out of OPERATION ENABLED by controlword and confirmed by
  statusword (:mod:`kejia_arm.control.can.safe_end`), *then* NMT pre-operational.

The CiA 402 state machine is driven one transition per cycle with a timeout. The faults are kept in
:attr:`CanMaster.faults` and the event log; :meth:`CanMaster.end_reason` says when a run should end once
the drives report the safe state (or after ``safe_state_cycles``), unless a recovery
(:meth:`CanMaster.reset_after_fault`) takes the run on. Every frame is logged to an ``.asc`` file,
supervision events to a JSON-lines file next to it.

State vector (:attr:`CanMaster.x`): q (6, rad), v (6, rad/s), tau (6, N m), gripper opening (m), grip
force (N), status state, status code, supervisor mode, cycle count, consecutive misses (7).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import canopen
import numpy as np
from numpy.typing import NDArray

from kejia_arm.control import ports
from kejia_arm.control.can.bus_load import require_within_bound
from kejia_arm.control.can.can_transport import RecordingBus, bus_config_of, open_bus
from kejia_arm.control.can.canopen_drive import (
    GRIPPER_NODE,
    AxisScaling,
    bus_load_of,
    eds_path,
    interpolation_period_entries,
    load_object_dictionary,
    resolve_pdo_plan,
)
from kejia_arm.control.can.cia402 import (
    CW_DISABLE_VOLTAGE,
    CW_ENABLE_OPERATION,
    CW_FAULT_RESET,
    CW_QUICK_STOP,
    MODE_CSP,
    MODE_CST,
    DriveState,
    next_controlword,
    state_of,
)
from kejia_arm.control.can.drive_setup import DriveSetup, configure_drive, joint_bounds, refuse_outside_limits
from kejia_arm.control.can.exchange import PdoExchange
from kejia_arm.control.can.homing import home_before_run, home_offset_counts, refuse_unhomed
from kejia_arm.control.can.pdo_codec import PdoLayout, compile_layout
from kejia_arm.control.can.preflight import master_preflight
from kejia_arm.control.can.safe_end import pdo_stop_result, sdo_safe_stop, stop_plan
from kejia_arm.control.can.supervision import (
    CODE_BUS,
    CODE_HEARTBEAT,
    ENABLING,
    FAULT,
    HOLDING,
    MODE_NAMES,
    OPERATING,
    STATUS_OF_MODE,
    LoopStats,
    SupervisionLimits,
    bus_error_fault,
    command_fault,
    emcy_fault,
    enable_timeout_fault,
    heartbeat_fault,
    left_enabled_fault,
    pdo_length_fault,
    pdo_timeout_fault,
    position_fault,
    velocity_fault,
)
from kejia_arm.control.can.sync_schedule import SyncSchedule
from kejia_arm.errors import ArmError, InputError, ModelError, SafetyFault, ScenarioError, TransportError
from kejia_arm.system.output_files import reserve_new_files

# state vector layout
X_Q, X_V, X_TAU = slice(0, 6), slice(6, 12), slice(12, 18)
X_GP, X_GF, X_STATE, X_CODE, X_MODE, X_CYCLE = 18, 19, 20, 21, 22, 23
X_MISS = slice(24, 31)
N_STATE = 31


@dataclass(frozen=True)
class Setpoints:
    """One cycle's commands: joint torques (6, N m; in csp the drives' torque offset), the gripper's opening
    (m) and force limit (N), and in csp the desired joint positions (6, rad) and velocities (6, rad/s)."""

    tau: NDArray[np.float64]
    gripper_position: float
    gripper_force: float
    q_desired: NDArray[np.float64] | None = None
    v_desired: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class Measurements:
    """One cycle's readings: joint positions (6, rad), velocities (6, rad/s), applied torques (6, N m), the
    gripper's opening (m) and force (N), and the station's status: ``state`` (``ports.STATE_*``) and
    ``code`` (the fault's error code, 0 if none)."""

    q: NDArray[np.float64]
    v: NDArray[np.float64]
    tau: NDArray[np.float64]
    gripper_position: float
    gripper_force: float
    state: int
    code: int


class CanMaster:
    """The CANopen / CiA 402 master of one arm on one bus.

    ``settings``: the scenario's ``CanSettings`` (interface, channel, bitrate, cycle_hz, node_ids, eds,
    mode, heartbeat_ms, home_offset, pdo maps). ``joint_limits``: (6, 2) lower/upper joint positions (rad),
    or an object with ``lower`` and ``upper``; ``velocity_limits`` (rad/s), ``effort`` (N m),
    ``gripper_stroke`` (m) and ``gripper_force`` (N): taken from ``drives`` (the drive parameters) where not
    given. ``log_dir``: where the ``.asc`` CAN log and the event log go. ``lockstep``: no pacing and no
    wall-clock deadline; each cycle waits for its answers (up to ``limits.lockstep_timeout_s``) and
    heartbeat ages are counted in cycles x period. ``realtime``: pace the cycles to the wall clock.
    """

    def __init__(
        self,
        settings: Any,
        *,
        joint_limits: Any,
        drives: Any,
        log_dir: str | Path = "out/can",
        limits: SupervisionLimits | None = None,
        velocity_limits: Any = None,
        effort: Any = None,
        gripper_stroke: float | None = None,
        gripper_force: float | None = None,
        realtime: bool = True,
        lockstep: bool = False,
    ):
        self.settings = settings
        self._limits = limits or SupervisionLimits()
        if settings.mode not in ("cst", "csp"):
            raise ScenarioError(f"field 'can.mode': must be cst or csp, got {settings.mode!r}")
        #: csp: cyclic synchronous position with torque feed-forward: the drives close the position loop on
        #: target position 0x607A, the torque set-point is their torque offset 0x60B2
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
        self.home_offset = home_offset_counts(drives)  # 0x607C: the drive parameter file's home_offset (rad)
        self.homing: list[Any] = []  # the homing before the run (can.home_before_run), joint by joint
        bounds = joint_bounds(joint_limits)
        self.q_lo = np.array([lo for lo, _ in bounds])
        self.q_hi = np.array([hi for _, hi in bounds])
        self.v_max = np.asarray(velocity_limits if velocity_limits is not None else drives.velocity, dtype=float)
        self.effort = np.asarray(effort if effort is not None else drives.effort, dtype=float)
        self.gripper_stroke = float(gripper_stroke if gripper_stroke is not None else drives.gripper.stroke)
        self.gripper_force = float(gripper_force if gripper_force is not None else drives.gripper.force_limit)
        self.drive_params = drives  # the quick stop and the brakes of the safe end (safe_end.StopPlan)
        self.arm_nodes = tuple(int(n) for n in settings.node_ids)
        self.nodes_all = self.arm_nodes + (GRIPPER_NODE,)
        self._joint_of = {n: i for i, n in enumerate(self.arm_nodes)}  # drive -> joint index (not the gripper)
        stamp = time.strftime("%Y%m%d-%H%M%S") + f"-{int(time.time() * 1e3) % 1000:03d}"
        self.log_dir = Path(log_dir)
        self.can_log = self.log_dir / f"can-{stamp}.asc"
        self.event_log = self.log_dir / f"events-{stamp}.jsonl"

        #: the master's state (see the module docstring); :meth:`cycle` returns the readings of it
        self.x = np.zeros(N_STATE)
        self.network: Any = None
        self.bus: RecordingBus | None = None
        self.nodes: dict[int, Any] = {}
        self.scaling: dict[int, AxisScaling] = {}
        self.faults: list[ArmError] = []
        self.events: list[dict[str, Any]] = []
        self.stats = LoopStats()
        self.lockstep = bool(lockstep)
        self.realtime = realtime and not self.lockstep
        self.ex = PdoExchange(
            self.pdo,
            self.stats,
            period=self.period,
            deadline_fraction=self.limits.deadline_fraction,
            lockstep=self.lockstep,
        )
        self.stop_states: dict[int, str] = {}  # what safe_stop left each drive in
        self._started = False  # NMT start sent
        self._q0 = np.zeros(6)
        self._grip0 = 0.0
        self._q_target = np.zeros(6)  # csp: the targets of this cycle (rad)
        self._vd_last: np.ndarray | None = None  # csp: the desired velocity of the last cycle
        self._answered: set[int] = set()  # nodes that answered SDO during the set-up
        self._fault_cycle: int | None = None
        self._safe_cycle: int | None = None
        self._statusword: dict[int, int] = {}
        self._enable_since = 0
        self._event_file: Any = None
        self._closed = False
        self.schedule = SyncSchedule(self.period)  # every SYNC's due time; the wall-clock pacing
        self._t_last = 0.0
        self._rpdo_lay: dict[int, PdoLayout] = {}
        self._want = {(n, k) for n in self.nodes_all for k in self.pdo.tpdo}
        self._miss_since: dict[int, tuple[int, int]] = {}  # node -> (cycle, SYNC counter) its misses began
        #: True while the cycles run (drives started, not closed): a stop signal is then raised here, at a
        #: cycle's start (``stop_request`` holds its name)
        self.cycling = False
        self.stop_request: list[str] = []
        self._stop_raised = False
        self._overran_now = False  # this cycle started more than a period late
        self.preflight: Any = None  # TrajectorySamples: checked against the drives' limits before NMT start
        self.preflight_report: Any = None  # its PreflightReport (control/can/preflight.py)
        #: a recovery (:mod:`kejia_arm.control.can.recovery`) is deciding: :meth:`end_reason` does not end the run
        self.awaiting_recovery = False
        self.reset_steps: list[int] = []  # controlwords to every drive before enabling again (a recovery)

    # ------------------------------------------------------------------ records
    @property
    def limits(self) -> SupervisionLimits:
        """The supervision's bounds (read at each use: a change before :meth:`connect` applies to the run)."""
        return self._limits

    @limits.setter
    def limits(self, value: SupervisionLimits) -> None:
        self._limits = value
        self.ex.deadline_fraction = value.deadline_fraction

    @property
    def sync_counter(self) -> bool:
        """The SYNC carries a counter byte (every drive's 0x1019 was written)."""
        return self.ex.with_counter

    @property
    def first_fault(self) -> ArmError | None:
        return self.faults[0] if self.faults else None

    def fault_cycle(self) -> int | None:
        return self._fault_cycle

    def safe_cycle(self) -> int | None:
        return self._safe_cycle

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

    def measurements(self) -> Measurements:
        """The readings of the last cycle (after :meth:`start`: the positions read by SDO)."""
        x = self.x
        return Measurements(
            x[X_Q].copy(), x[X_V].copy(), x[X_TAU].copy(), float(x[X_GP]), float(x[X_GF]), int(x[X_STATE]),
            int(x[X_CODE]),
        )

    def end_reason(self) -> str | None:
        """Once a fault's safe state is reached (or cannot be confirmed within ``safe_state_cycles``): the
        fault's text, the run should end; else None."""
        if self._fault_cycle is None or self.awaiting_recovery:
            return None
        cycle = int(self.x[X_CYCLE])
        if self._safe_cycle is not None or cycle - self._fault_cycle >= self.limits.safe_state_cycles:
            return str(self.faults[0])
        return None

    def reset_after_fault(self) -> list[ArmError]:
        """For a recovery (:mod:`kejia_arm.control.can.recovery`): the faults are forgotten (and returned), and
        from the next cycle every drive gets disable voltage, then the fault reset edge (0x80), then the
        transitions to OPERATION ENABLED one a cycle, its set-point holding where the joint is measured."""
        faults, self.faults = list(self.faults), []
        self._fault_cycle = self._safe_cycle = None
        self.awaiting_recovery = False
        self.reset_steps = [CW_DISABLE_VOLTAGE, CW_FAULT_RESET]
        self._enable_since, self._vd_last = 0, None
        self._miss_since.clear()
        x = self.x
        x[X_MODE], x[X_CODE], x[X_MISS], x[X_STATE] = ENABLING, 0.0, 0.0, ports.STATE_HOLDING
        self._event(int(x[X_CYCLE]), "recovery", "fault reset (0x80 edge), enabling at the measured position")
        return faults

    # ------------------------------------------------------------------ set-up
    def start(self) -> Measurements:
        """:meth:`connect`, and the state reset to the positions read (supervisor enabling)."""
        x = self.x
        x[:] = 0.0
        self.connect()
        x[X_Q] = self._q0
        x[X_GP] = self._grip0
        x[X_MODE] = ENABLING
        x[X_STATE] = ports.STATE_HOLDING
        return self.measurements()

    def connect(self) -> None:
        """Open the bus, configure every node by SDO, write the PDO maps, NMT start (blocking, with timeouts)."""
        if self.network is not None:
            return
        self.log_dir.mkdir(parents=True, exist_ok=True)
        # the names are reserved on disk: an earlier run's logs of the same name are never replaced
        self.can_log, self.event_log = reserve_new_files(self.log_dir, [self.can_log.name, self.event_log.name])
        self._event_file = open(self.event_log, "a")
        self.bus = RecordingBus(open_bus(self.bus_config), self.can_log)
        self.network = canopen.Network(self.bus)
        self.ex.bus, self.ex.network = self.bus, self.network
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
            if getattr(self.settings, "home_before_run", False):  # its SYNCs are the drives', not cycles of the run
                self.homing = home_before_run(self.network, self.nodes, self.arm_nodes, self.drive_params,
                                              list(self.settings.home_joints), eds=self.eds, period_s=self.period,
                                              lockstep=self.lockstep, sdo_timeout=self.limits.sdo_timeout)
            self._configure_all()
            if getattr(self.settings, "require_homed", True):
                refuse_unhomed(self.nodes, self.arm_nodes)
            self._read_positions()
            master_preflight(self)  # self.preflight against the drives' own limits: a refusal starts nothing
            for n in self.nodes_all:
                node = self.nodes[n]
                rpdo = self.pdo.arm_rpdo if n in self.arm_nodes else self.pdo.gripper_rpdo
                self._rpdo_lay[n] = compile_layout(node.rpdo[next(iter(rpdo))])
                self.ex.listen(n, node, {k: compile_layout(node.tpdo[k]) for k in self.pdo.tpdo})
            self.network.nmt.state = "OPERATIONAL"
            self._started = True
            self._confirm_started()
            self.ex.read_inline()
            self.cycling = True
            self._event(0, "info", "all nodes configured and started (NMT operational)")
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as e:
            self.close()
            raise TransportError(f"CAN set-up failed on {self.bus_config.channel}: {e}") from None
        except (TransportError, SafetyFault):
            self.close()
            raise

    def _confirm_started(self) -> None:
        """Every node's error register (0x1001) read by SDO after the NMT start, before the first SYNC: a device acts
        on its frames in order, so its answer says it has started, and the first cycle's frames do not wait behind
        the start's handling (1.8 ms at 250 Hz in the simulated drives). A register that is not 0 is logged."""
        for n in self.nodes_all:
            reg = int(self.nodes[n].sdo[0x1001].raw)
            if reg:
                self._event(0, "info", f"node {n}: error register 0x{reg:02X} after NMT start", n, reg)

    def _configure_all(self) -> None:
        setup = DriveSetup(
            heartbeat_ms=int(self.settings.heartbeat_ms),
            period=self.period,
            # 0 = no window: lock-step waits for the answers whenever they come
            window_s=0.0 if self.lockstep else self.limits.deadline_fraction * self.period,
            arm_mode=self.arm_mode,
            arm_nodes=self.arm_nodes,
            effort=self.effort,
            home_offset=self.home_offset,
            q_lo=self.q_lo,
            q_hi=self.q_hi,
            plan=self.pdo,
            channel=self.bus_config.channel,
            quick_stop_option=getattr(self.drive_params, "quick_stop_option", None),
            quick_stop_deceleration=getattr(self.drive_params, "quick_stop_deceleration", None),
        )
        counters = set()
        for n in self.nodes_all:
            done = configure_drive(n, self.nodes[n], setup, self._answered)
            self.scaling[n] = done.scaling
            if done.sync_counter:
                counters.add(n)
            self._event(
                0,
                "info",
                f"node {n} configured: mode {done.mode}, rated {done.rated} m, "
                f"{done.scaling.counts_per_unit:.1f} counts/unit{done.note()}",
            )
        # a SYNC counter only if every drive was told to expect it; otherwise SYNC has no data (DLC 0)
        self.ex.with_counter = set(self.nodes_all) <= counters

    def _read_positions(self) -> None:
        """Every drive's position by SDO; none is enabled while a joint is outside its limits."""
        q0 = np.zeros(6)
        for i, n in enumerate(self.arm_nodes):
            q0[i] = self.scaling[n].from_counts(int(self.nodes[n].sdo["Position actual value"].raw))
        self._grip0 = self.scaling[GRIPPER_NODE].from_counts(
            int(self.nodes[GRIPPER_NODE].sdo["Position actual value"].raw)
        )
        self._q0 = q0

        def log(err: SafetyFault) -> None:
            self._event(0, "fault", str(err), err.node, err.code, reaction="not enabled")

        refuse_outside_limits(q0, self.arm_nodes, self.scaling, self.q_lo, self.q_hi, log)

    # ------------------------------------------------------------------ the cycle
    def cycle(self, t: float, setpoints: Setpoints) -> Measurements:
        """One SYNC cycle at station time ``t`` (s): pace, supervise, send ``setpoints``, read the answers. A stop
        signal handed over in :attr:`stop_request` is raised here as ``KeyboardInterrupt``, before the I/O."""
        if self.stop_request and not self._stop_raised:  # a stop signal came: end here, before this cycle's I/O
            self._stop_raised = True
            raise KeyboardInterrupt(self.stop_request[0])
        x, tr = self.x, self.stats.trace  # tr: per-cycle stamps (cycle_trace.py; a no-op unless traced)
        tr.begin()
        self._t_last = t  # the station time of the last cycle (the safe end's cycles follow it)
        t_start = self._pace(t)
        tr.stamp(1, 0)
        self.stats.starts.append(t_start)
        cycle = int(x[X_CYCLE]) + 1
        x[X_CYCLE] = cycle
        self.ex.cycle_now = cycle
        self.ex.drain()  # heartbeats, EMCY, late answers that came since the last cycle
        self._supervise_async(cycle, x, t_start)
        mode = int(x[X_MODE])
        tau = np.asarray(setpoints.tau, dtype=float)
        if self.csp:
            # the target for the end of this cycle (the drives interpolate towards it over the cycle): the desired
            # state one period ahead, to second order (the acceleration from the last cycle's desired velocity)
            assert setpoints.q_desired is not None and setpoints.v_desired is not None
            qd = np.asarray(setpoints.q_desired, dtype=float)
            vd = np.asarray(setpoints.v_desired, dtype=float)
            ad = (vd - self._vd_last) / self.period if self._vd_last is not None else np.zeros(6)
            self._vd_last = vd
            target = qd + self.period * vd + 0.5 * self.period**2 * ad
            self._q_target = np.clip(target, self.q_lo, self.q_hi)
        grip = float(setpoints.gripper_position)
        force = float(setpoints.gripper_force)
        if mode in (ENABLING, OPERATING):
            bad = command_fault(
                tau,
                grip,
                force,
                arm_nodes=self.arm_nodes,
                effort=self.effort,
                gripper_stroke=self.gripper_stroke,
                gripper_force=self.gripper_force,
            )
            if bad is not None:
                self._raise_fault(cycle, bad, HOLDING, x)
                mode = int(x[X_MODE])
        if self.bus is not None and self.bus.error is None:
            try:
                self._send(cycle, mode, tau, grip, force, x[X_Q].copy())
                tr.mark(2)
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
            x[X_STATE] = STATUS_OF_MODE[int(x[X_MODE])]
            self.stats.exchange.append(time.monotonic() - t_start)
            if self._overran_now:
                self.stats.missed_deadlines += 1
            return self.measurements()
        missed0 = self.stats.missed_deadlines
        got = self._collect()
        tr.mark(3)
        self.stats.exchange.append(time.monotonic() - t_start)
        self._supervise_frames(cycle, x)  # an EMCY that came with this cycle's answers is named first
        self._absorb(cycle, x, got)
        self._supervise_state(cycle, x)
        self._check_safe_state(cycle, got)
        x[X_STATE] = STATUS_OF_MODE[int(x[X_MODE])]
        tr.flag((self.stats.missed_deadlines > missed0) + 2 * self._overran_now)  # 1: answers late, 2: overrun
        tr.stamp(4, 1)
        return self.measurements()

    def _pace(self, t: float) -> float:
        """Wait until this cycle's SYNC is due (:class:`SyncSchedule`; a C++ sleep in ``AdvanceTo`` would hold the
        interpreter lock); returns the cycle's start time. More than a period late is an overrun (a missed deadline)."""
        now, self._overran_now = self.schedule.pace(t, self.realtime)
        self.stats.overruns += self._overran_now  # counted once for the cycle, with its answers' verdict
        return now

    def _supervise_async(self, cycle: int, x: np.ndarray, now: float) -> None:
        """EMCYs, malformed PDOs and heartbeats, before the cycle's I/O."""
        self._supervise_frames(cycle, x)
        timeout = self.limits.heartbeat_consumer_factor * self.settings.heartbeat_ms / 1000.0
        for n in self.nodes_all:
            if self.lockstep:  # the drives' clock is the SYNC count: a heartbeat's age in cycles x period
                age = (cycle - 1 - self.ex.last_hb_cycle.get(n, cycle)) * self.period
            else:
                age = now - self.ex.last_hb.get(n, now)
            if age > timeout + 1e-9 and not any(
                getattr(f, "code", None) == CODE_HEARTBEAT and getattr(f, "node", None) == n for f in self.faults
            ):
                self._raise_fault(cycle, heartbeat_fault(n, age, timeout), HOLDING, x)

    def _supervise_frames(self, cycle: int, x: np.ndarray) -> None:
        """EMCYs and malformed PDOs received since the last look."""
        emcy, bad_len = self.ex.take_frame_faults()
        for n, code, reg in emcy:
            if code & 0xFF00 == 0:
                self._event(cycle, "emcy", f"drive {n}: error reset", n, code)
                continue
            self._raise_fault(cycle, emcy_fault(n, code, reg), FAULT, x)
        if self.ex.error_frames:  # the adapter reported a bus error: one fault until a recovery forgets it
            classes, self.ex.error_frames = self.ex.error_frames, []
            if not any(getattr(f, "code", None) == CODE_BUS for f in self.faults):
                self._raise_fault(cycle, bus_error_fault(classes), FAULT, x)
        for n, k, length in bad_len:
            fault = pdo_length_fault(n, k, length, self.nodes[n].tpdo[k].length // 8)
            self._raise_fault(cycle, fault, HOLDING, x)

    def _send(
        self, cycle: int, mode: int, tau: np.ndarray, grip: float, force: float, x_q: np.ndarray | None = None
    ) -> None:
        """Every node's RPDO, then the SYNC, in one write (one serial write on the slcan path)."""
        if mode == ENABLING and self.reset_steps:  # a recovery: disable voltage, then the fault reset edge
            cw_all: int | None = self.reset_steps.pop(0)
        elif mode == OPERATING:
            cw_all = CW_ENABLE_OPERATION
        elif mode in (HOLDING, FAULT):
            # a fault too: the healthy drives ramp to rest (quick stop); the safe end removes their power once at
            # rest and braked (safe_end.py); a faulted drive's own fault reaction has removed its power
            cw_all = CW_QUICK_STOP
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
        self.ex.send_cycle(cycle, frames)

    def _collect(self) -> dict[tuple[int, int], dict[str, int]]:
        """Wait for this SYNC's answers: until the deadline counted from the SYNC (lock-step: until all are in,
        or the lock-step time-out)."""
        wait = self.limits.lockstep_timeout_s if self.lockstep else self.limits.deadline_fraction * self.period
        got, answer = self.ex.collect(self._want, wait)
        if answer is not None:
            self.stats.answer.append(answer)
        missing = len(self._want - set(got))
        self.stats.missed_frames += missing
        if missing or self._overran_now:  # one count per cycle, whether it started late or lacked answers
            self.stats.missed_deadlines += 1
        return got

    def _absorb(self, cycle: int, x: np.ndarray, got: dict[tuple[int, int], dict[str, int]]) -> None:
        """This cycle's TPDOs into the state; a drive missing them too long is a fault."""
        miss = x[X_MISS]
        joint_of = self._joint_of
        counter = self.ex.sync_counter
        for j, n in enumerate(self.nodes_all):
            parts = [got.get((n, k)) for k in self.pdo.tpdo]  # this cycle's TPDOs of node n (None: missing)
            vals = {name: v for part in parts if part is not None for name, v in part.items()}
            sc = self.scaling[n]
            if any(part is None for part in parts):
                miss[j] += 1
                if miss[j] == 1:
                    k_missing = [k for k, part in zip(self.pdo.tpdo, parts, strict=True) if part is None]
                    self.ex.late_info.pop(n, None)
                    self._miss_since[n] = (cycle, counter)
                    by = "by the lock-step time-out" if self.lockstep else "by the deadline"
                    msg = f"drive {n}: TPDO{k_missing[0]} answering SYNC {counter} not in {by}; last value held"
                    self._event(cycle, "missed", msg, n)
                if miss[j] >= self._missed_bound and x[X_MODE] == OPERATING:  # enabling: its timeout rules
                    c0, s0 = self._miss_since[n]
                    seen = self.ex.late_info.get(n)
                    what = f"late: {seen}" if seen else "missing: nothing from it answered them"
                    ms = 1e3 * miss[j] * self.period
                    fault = pdo_timeout_fault(n, int(miss[j]), (s0, counter), (c0, cycle), ms, what)
                    self._raise_fault(cycle, fault, HOLDING, x)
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

    def _supervise_state(self, cycle: int, x: np.ndarray) -> None:
        """The drives' CiA 402 states: enabling one transition per cycle (with its timeout), and while
        operating, a drive that leaves OPERATION ENABLED or a joint outside its position or velocity range."""
        states = {n: state_of(self._statusword[n]) for n in self.nodes_all if n in self._statusword}
        mode = int(x[X_MODE])
        if mode == ENABLING:
            self._supervise_enabling(cycle, x, states)
        elif mode == OPERATING:
            for n, s in states.items():
                if s is not DriveState.OPERATION_ENABLED:
                    code = 0
                    if s is DriveState.FAULT:
                        with self.ex.notifier_for_sdo():
                            code = int(self.nodes[n].sdo["Error code"].raw)
                    self._raise_fault(cycle, left_enabled_fault(n, s.value if s else "?", code), FAULT, x)
                    break
            self._supervise_ranges(cycle, x)

    def _supervise_enabling(self, cycle: int, x: np.ndarray, states: dict[int, DriveState | None]) -> None:
        if len(states) == len(self.nodes_all) and all(s is DriveState.OPERATION_ENABLED for s in states.values()):
            x[X_MODE] = OPERATING
            self._event(cycle, "info", "all drives OPERATION ENABLED")
            return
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
            fault = enable_timeout_fault(n, self._enable_since, s.value if s else "no statusword")
            self._raise_fault(cycle, fault, FAULT, x)

    def _supervise_ranges(self, cycle: int, x: np.ndarray) -> None:
        q, v = x[X_Q], x[X_V]
        for i, n in enumerate(self.arm_nodes):
            if int(x[X_MODE]) != OPERATING:
                break
            if q[i] < self.q_lo[i] - self.limits.position_margin or q[i] > self.q_hi[i] + self.limits.position_margin:
                self._raise_fault(cycle, position_fault(i, n, q[i], self.q_lo[i], self.q_hi[i]), HOLDING, x)
            elif abs(v[i]) > self.limits.velocity_factor * self.v_max[i]:
                fault = velocity_fault(i, n, v[i], self.limits.velocity_factor, self.v_max[i])
                self._raise_fault(cycle, fault, HOLDING, x)

    def _check_safe_state(self, cycle: int, got: dict[tuple[int, int], dict[str, int]]) -> None:
        """After a fault: the first cycle in which every drive's statusword, received after the fault, tells a
        non-enabled state."""
        sw_tpdo = self.ex.sw_tpdo
        late_sw = self.ex.late_sw
        for n in self.nodes_all:
            if (n, sw_tpdo) in got:
                late_sw[n] = (cycle, got[(n, sw_tpdo)]["Statusword"])
        if self._fault_cycle is None or self._safe_cycle is not None:
            return
        latest = {n: late_sw.get(n) for n in self.nodes_all}
        after = all(v is not None and v[0] > self._fault_cycle for v in latest.values())
        safe = after and all(state_of(v[1]) is not DriveState.OPERATION_ENABLED for v in latest.values() if v)
        if safe:
            states = {n: state_of(v[1]) for n, v in latest.items() if v}
            self._safe_cycle = cycle
            named = ", ".join(f"{n}: {s.value}" for n, s in states.items() if s is not None)
            self._event(cycle, "safe", "all drives report a safe state: " + named)

    # ------------------------------------------------------------------ the end
    def safe_stop(self) -> dict[int, str]:
        """Bring every drive to a non-enabled CiA 402 state by controlword, confirmed by statusword.

        Called by :meth:`close` at every ending (completion, fault, interruption, an exception), before NMT
        (see :mod:`kejia_arm.control.can.safe_end`); a drive that does not answer within
        ``enable_timeout_cycles`` per transition is reported unconfirmed. Returns {node: final state name}
        and logs a ``safe_stop`` event. Each cycle on the run's schedule, waiting for its answers as the run did.
        """
        result: dict[int, str] = {}
        if self.network is None or self.bus is None or not self.nodes:
            return result
        cycle = self.ex.cycle_now
        if self.bus.error is not None:
            result = {n: "unconfirmed (bus gone)" for n in self.nodes_all}
            self._event(cycle, "safe_stop", f"drives not confirmed disabled: {self.bus.error}")
            self.stop_states = result
            return result
        if not self._started:  # no PDOs yet: read each statusword by SDO, and disable by SDO what is enabled
            with self.ex.notifier_for_sdo():
                result = sdo_safe_stop(self.nodes, self._answered)
            read = ", ".join(f"{n}: {v}" for n, v in result.items())
            self._event(cycle, "safe_stop", "drives never started; read by SDO: " + read)
            self.stop_states = result
            return result
        wait = self.limits.lockstep_timeout_s if self.lockstep else self.limits.deadline_fraction * self.period
        plan = stop_plan(self.arm_nodes, self.drive_params, self.v_max, self.period)
        # the stop's cycles continue the run's schedule: the k-th one is due k periods after the last cycle
        self.schedule.mark_safe_end()
        result = pdo_stop_result(self, plan, wait, lambda k: self._pace(self._t_last + k * self.period))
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
            self._event(self.ex.cycle_now, "safe_stop", f"safe stop failed: {type(e).__name__}: {e}")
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


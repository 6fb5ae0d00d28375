"""Hardware-in-the-loop runs: the ``kejia-arm drives`` process behind the slcan emulator, the CAN station
under the project's inverse-dynamics controller, and the same task in pure simulation for comparison.

:class:`DrivesProcess` starts and stops the drives process (a child of this one: stopped by its
pid, never by name). :func:`run_reference` runs one reference trajectory through either station
and returns the tracking error, the loop statistics and any fault. :class:`CanPickStation` is the
CAN station the pick supervisor (:func:`~kejia_arm.control.pick_task.run_pick`) runs on with
``driver: can``: the same supervisor code as in simulation, judged on the object the drives moved.

Size: :func:`run_reference` stays one function of about 130 lines: the run's set-up, its stops and its
results all sit around the one ``try``/``finally`` that disables the drives at every ending.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.control import ports
from kejia_arm.control.can.bus_timing import sync_timing
from kejia_arm.control.can.canopen_drive import bus_load_of, eds_path, resolve_pdo_plan
from kejia_arm.control.can.realtime import RealtimeSetup
from kejia_arm.control.can.supervision import SupervisionLimits
from kejia_arm.control.can.sync_schedule import jitter_bound
from kejia_arm.control.can_station import CanRuntime, can_interface_of, make_can_station
from kejia_arm.control.controllers import make_controlled_arm
from kejia_arm.control.hil.fault_recovery import RunRecovery
from kejia_arm.control.hil.simulated_drives import SimulatedDrives
from kejia_arm.control.scenario import default_scenario
from kejia_arm.control.segment_preflight import hold_samples, segment_preflight_of
from kejia_arm.control.station import station_plant
from kejia_arm.errors import ArmError, InputError, RunInterrupted, TransportError
from kejia_arm.system.kinematics.dh import HOME_Q
from kejia_arm.system.model.drake_model import FINGER_JOINTS

#: The signals that end a HIL run as Ctrl-C does: what a terminal, ``timeout``, systemd and containers send.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def stop_signals_as_interrupt(hw: Any = None) -> Iterator[list[str]]:
    """Within the block SIGINT, SIGTERM and SIGHUP all raise ``KeyboardInterrupt`` in the main thread, once:
    the run's ``finally`` (disable the drives, NMT, flush the CAN log) then runs for each of them alike, and
    a second signal during that clean-up is ignored. Yields the list the signal's name is put in.

    ``hw`` (a :class:`CanHardwareInterface`): while its cycles run (``hw.cycling``) the signal is not raised
    where it lands (which could be between a frame's write and its log entry) but handed to the interface
    (``hw.stop_request``), which raises it at the start of its next cycle, before that cycle's I/O.
    """
    got: list[str] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    if hw is not None:
        hw.stop_request = got

    def handler(signum: int, _frame: Any) -> None:
        if got:
            return  # already stopping: let the clean-up finish
        got.append(signal.Signals(signum).name)
        if hw is not None and hw.cycling:
            return  # raised by the interface at its next cycle's start
        raise KeyboardInterrupt(got[0])

    old = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    try:
        yield got
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


#: Scheduling priority (nice value) of the real-time loop and the drives process, where permitted.
LOOP_NICE = -10


def _raise_priority() -> None:
    """Run at ``LOOP_NICE`` if allowed (root / CAP_SYS_NICE), else stay as is: a HIL loop is real-time work."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, LOOP_NICE)
    except (PermissionError, OSError):
        pass


class DrivesProcess:
    """``kejia-arm drives`` as a child process; ``tty`` is the slcan adapter's pseudo-terminal, ``channel`` the
    link the project's masters open."""

    def __init__(
        self,
        *,
        faults: list[str] | None = None,
        q0: NDArray[np.float64] | None = None,
        transport: str = "slcan",
        channel: str = "kejia0",
        ready_timeout: float = 60.0,
        extra: list[str] | None = None,
        priority: bool = True,
        lockstep: bool = False,
    ):
        cmd = [
            sys.executable,
            "-m",
            "kejia_arm.cli",
            "drives",
            "--json",
            "--transport",
            transport,
            "--channel",
            channel,
        ]
        for f in faults or []:
            cmd += ["--fault", f]
        if q0 is not None:
            cmd += ["--q0", *[repr(float(v)) for v in q0]]
        if lockstep:
            cmd += ["--lockstep"]
        cmd += extra or []
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            preexec_fn=_raise_priority if priority else None,
            # its own session: a Ctrl-C at the terminal reaches the master only, which then disables the
            # drives over the bus (real drives do not get the master's signals either)
            start_new_session=True,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.events: list[dict[str, Any]] = []
        self.summary: dict[str, Any] = {}
        self.stderr = ""
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.ready = self._wait_ready(ready_timeout)
        self.tty = str(self.ready.get("tty", ""))
        #: what the project's masters open: the adapter's ``kejialink://`` URL (the host's bytes by socket, the
        #: adapter's by the pty: ``kejia_arm.control.can.protocol_kejialink``), else the pty itself
        self.channel = str(self.ready.get("channel") or self.tty)

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line)

    def _wait_ready(self, timeout: float) -> dict[str, Any]:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                continue
            if obj.get("ready"):
                return obj
        exited = self.proc.poll()
        err = self.stop()
        if exited is not None:
            raise TransportError(
                f"the drives process exited (status {exited}) before it was ready: {err.strip()[-300:]}"
            )
        raise TransportError(f"the drives process did not come up within {timeout:g} s ({err.strip()[-300:]})")

    def stop(self, timeout: float = 15.0) -> str:
        """Close its stdin (it then exits), wait, and as a last resort kill it; returns its stderr."""
        if self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.terminate()
                try:
                    self.proc.wait(5)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait(5)
        self._reader.join(5)
        while True:
            try:
                line = self.lines.get_nowait()
            except queue.Empty:
                break
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                continue
            if "fault" in obj:
                self.events.append(obj)
            elif "syncs" in obj:
                self.summary = obj
        if self.proc.stderr is not None:
            try:
                self.stderr = self.proc.stderr.read()
            except (OSError, ValueError):
                pass
        return self.stderr

    def __enter__(self) -> DrivesProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def reference_trajectory(
    q0: NDArray[np.float64], amplitude: NDArray[np.float64] | None = None, duration: float = 1.2
) -> Any:
    """A smooth out-and-back joint move from ``q0`` (zero velocity at the ends and at the turn)."""
    from pydrake.trajectories import PiecewisePolynomial

    a = np.array([0.3, -0.3, -0.3, 0.3, -0.2, 0.2]) if amplitude is None else np.asarray(amplitude, dtype=float)
    q1 = q0 + a
    z = np.zeros(6)
    return PiecewisePolynomial.CubicHermite(
        [0.0, duration, 2 * duration], np.column_stack([q0, q1, q0]), np.column_stack([z, z, z])
    )


@dataclass
class RunResult:
    """One run of the reference through a station."""

    driver: str
    completed: bool
    t: NDArray[np.float64]
    error: NDArray[np.float64]  # (6, N) desired - measured joint positions (rad)
    fault: ArmError | None = None
    fault_cycle: int | None = None
    safe_cycle: int | None = None
    status: NDArray[np.float64] | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    bus_load: str = ""
    can_log: str = ""
    event_log: str = ""
    frames_logged: int = 0
    events: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0
    t_start: float = 0.0  # the station time at which the trajectory started (s)
    probes: list[list[float]] = field(default_factory=list)  # see run_reference's probe_body
    stop_states: dict[int, str] = field(default_factory=dict)  # node -> state the safe stop left it in
    preflight: Any = None  # the master's PreflightReport (None: none was run)
    #: with a recovery policy: each fault and what came of it (``fault_recovery.RecoveryRecord``), and why the
    #: run ended instead of recovering (None: it did not end on a fault)
    recoveries: list[Any] = field(default_factory=list)
    recovery_ended: str | None = None
    #: over CAN: every SYNC's due time (station s) in order, and the index of the safe end's first (sync_schedule.py)
    sync_due: NDArray[np.float64] | None = None
    safe_end_from: int | None = None

    @property
    def max_error(self) -> float:
        return float(np.max(np.abs(self.error))) if self.error.size else float("nan")

    @property
    def rms_error(self) -> float:
        return float(np.sqrt(np.mean(self.error**2))) if self.error.size else float("nan")

    def per_joint_max(self) -> NDArray[np.float64]:
        return np.max(np.abs(self.error), axis=1) if self.error.size else np.full(6, np.nan)


def hil_scenario(
    base: Any, *, cycle_hz: float, tty: str = "", transport: str = "slcan", channel: str = "", heartbeat_ms: int = 20
) -> Any:
    """A copy of ``base`` set up for the CAN station on ``tty``.

    The controller's torque hold samples at the CAN cycle; the interface's event comes 0.1 ms
    later, so the torque sent with SYNC k was computed from the state reported for cycle k and
    the desired state at t_k - the same sampled loop as :func:`pure_scenario`.
    """
    s = copy.deepcopy(base)
    s.driver = "can"
    s.can.interface = transport
    s.can.channel = tty or channel
    s.can.cycle_hz = float(cycle_hz)
    s.can.heartbeat_ms = int(heartbeat_ms)
    s.controller.control_period = 1.0 / float(cycle_hz)
    return s


def pure_scenario(base: Any, *, cycle_hz: float) -> Any:
    """A copy of ``base`` for the pure simulation of a CAN run: simulated station, torque held for one CAN cycle."""
    s = copy.deepcopy(base)
    s.driver = "simulated"
    s.controller.control_period = 1.0 / float(cycle_hz)
    return s


class CanLoop:
    """What a run over CAN holds while its cycles run, for both :func:`run_reference` and :class:`CanPickStation`.

    :meth:`enter`: the interpreter lock handed over within 0.5 ms, in real time SCHED_FIFO / memory locked /
    the collector out (lock-step: none of these), and SIGINT, SIGTERM and SIGHUP deferred to the interface's
    next cycle. :meth:`wait_enabled` cycles until the drives report OPERATION ENABLED. :meth:`exit` disables
    every drive first (``hw.close``: controlword, then NMT, the log flushed), then undoes the rest; every
    ending goes through it. :meth:`stats` gives the loop's figures after that.
    """

    def __init__(self, hw: Any, lockstep: bool) -> None:
        self.hw = hw
        self.lockstep = lockstep
        self.signal: list[str] = []  # the name of the stop signal that came, if one did
        self._stack = contextlib.ExitStack()
        self._rt: RealtimeSetup | None = None
        self._switch = sys.getswitchinterval()
        self._cpu0 = time.process_time()
        self._cpu = 0.0
        self._fifo = False
        self._latency_held = False
        self._notes: list[str] = []

    def enter(self) -> CanLoop:
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(0.0005)  # a second thread (the log writer, an SDO's reader) gets the lock soon
        if not self.lockstep:  # inherited by the threads started from here
            self._rt = RealtimeSetup().enter()
        self.signal = self._stack.enter_context(stop_signals_as_interrupt(self.hw))
        self._cpu0 = time.process_time()
        return self

    def start_cpu(self) -> None:
        """The loop's CPU time counts from here (the set-up, SDO and EDS parsing, excluded)."""
        self._cpu0 = time.process_time()

    def wait_enabled(self, sim: Any, ctx: Any, status_port: Any, timeout: float) -> None:
        """Cycle until the drives are enabled (status 0), a fault, or ``timeout`` s of cycles; the fault is left to
        the caller (``hw.first_fault``), a time-out is raised as :class:`TransportError`."""
        t_limit = ctx.get_time() + timeout
        while status_port.Eval(ctx)[0] != 0 and self.hw.first_fault is None and ctx.get_time() < t_limit:
            sim.AdvanceTo(ctx.get_time() + self.hw.period)
        if status_port.Eval(ctx)[0] != 0 and self.hw.first_fault is None:
            raise TransportError(f"the drives were not enabled within {timeout:g} s")

    def interrupted(self) -> RunInterrupted:
        name = self.signal[0] if self.signal else "SIGINT"
        return RunInterrupted(f"interrupted by {name}; the drives were disabled before NMT", signal=name)

    def exit(self) -> None:
        """``hw.close`` (the drives disabled), then the signal handlers, the real-time set-up, the switch interval."""
        self._cpu = time.process_time() - self._cpu0
        try:
            self.hw.close()
        finally:
            try:
                self._stack.close()
            finally:
                if self._rt is not None:
                    self._fifo, self._notes = self._rt.fifo_active, list(self._rt.notes)
                    self._latency_held = self._rt.cpu_latency_held
                    self._rt.exit()
                    self._rt = None
                sys.setswitchinterval(self._switch)

    def stats(self) -> dict[str, Any]:
        """The loop's statistics (after :meth:`exit`: the CAN log is closed, so its SYNC timing can be read)."""
        hw = self.hw
        st: dict[str, Any] = hw.stats.summary(hw.period)
        cycles = st.get("cycles", 0)
        st["cpu_ms_per_cycle"] = 1e3 * self._cpu / cycles if cycles else None
        st["sched_fifo"] = self._fifo
        st["cpu_latency_held"] = self._latency_held
        st["realtime_notes"] = self._notes
        st["lockstep"] = self.lockstep
        try:  # the SYNC period as the log's frame timestamps give it
            sched = hw.master.schedule
            bound = jitter_bound(hw.period, hw.master.limits.deadline_fraction)
            st.update(sync_timing(hw.can_log, hw.period, bound=bound, safe_end_from=sched.safe_end_from))
        except (OSError, ValueError) as e:
            st["sync_timing_error"] = str(e)
        return st


def run_reference(
    scenario: Any,
    traj: Any,
    q0: NDArray[np.float64],
    *,
    t_start: float = 0.1,
    settle: float = 0.3,
    realtime: bool = True,
    log_dir: str | Path = "out/can",
    limits: Any = None,
    gripper_opening: float = 0.035,
    gripper_force: float = 20.0,
    enable_timeout: float = 2.0,
    gripper_events: Sequence[tuple[float, float]] = (),
    scene: Any = None,
    probe_body: str | None = None,
    probe_times: Sequence[float] = (),
    lockstep: bool = False,
    paced: bool = False,
    preflight: bool = True,
    recovery: Any = None,
    trace: Any = None,
) -> RunResult:
    """Run ``traj`` (started at ``t_start``, or once the CAN drives are enabled) through ``scenario``'s station.

    For ``driver: can`` the interface paces the loop in real time, the interface's monitor is set; a fault ends
    the run early (``completed`` False, ``fault`` set). Pure simulation runs as fast as it can.
    ``gripper_events``: (time from the trajectory's start, opening m) at which the gripper command changes.
    ``scene``: the simulated station's scene instead of the scenario's (e.g. the pick's placement).
    ``probe_body`` / ``probe_times``: in pure simulation, that body's world position at those times (from
    the trajectory's start) and at its start go to ``RunResult.probes`` (the CAN drives log theirs).
    ``lockstep``: the CAN interface in lock-step (no wall clock; each cycle waits for its answers); the
    drives must run ``--lockstep`` too. ``paced`` (with ``lockstep``): the lock-step cycles start on the wall
    clock at the cycle rate, as in real time (each still waits for its answers, no deadline): the same cycles
    with the loop idle between them, to tell what idling costs apart from what the cycle's code costs.
    ``preflight``: over CAN, ``traj`` (its positions, velocities and inverse-dynamics torques) is checked
    against the limits the drives hold before any drive is started; a refusal is the run's fault.
    ``recovery`` (a :class:`~kejia_arm.control.can.recovery.RecoveryPolicy`, CAN only): a fault during the
    motion is reported, acknowledged, reset, and the rest of the motion re-planned from the measured position
    (:mod:`kejia_arm.control.hil.fault_recovery`), until the policy's window ends the run. ``trace``: a
    :class:`~kejia_arm.control.can.cycle_trace.CycleTrace` the master stamps every cycle into (CAN only).
    """

    is_can = scenario.driver == "can"
    if is_can:
        # the CAN station with this run's log directory, limits and mode, handed to the controlled arm as it is
        station = make_can_station(scenario, CanRuntime(log_dir=log_dir, limits=limits, lockstep=lockstep))
        arm = make_controlled_arm(scenario, q0=q0, station=station)
        hw = can_interface_of(arm.station)
        hw.realtime = (realtime and not lockstep) or (lockstep and paced)  # False: no wall-clock pacing
        if trace is not None:
            hw.master.stats.trace = trace
        if preflight:
            from kejia_arm.control.preflight_samples import preflight_samples

            hw.master.preflight = preflight_samples(traj, urdf=scenario.arm_urdf())
    else:
        arm = make_controlled_arm(scenario, q0=q0, scene=scene)
        hw = None
    sim = arm.simulator()
    ctx = sim.get_mutable_context()
    arm.diagram.GetInputPort(ports.GRIPPER_POSITION_COMMANDED).FixValue(ctx, [gripper_opening])
    arm.diagram.GetInputPort(ports.GRIPPER_FORCE_LIMIT).FixValue(ctx, [gripper_force])
    if not is_can:  # the simulated plant starts at q0 (make_controlled_arm); open the fingers
        plant = station_plant(arm.station)
        pctx = plant.GetMyMutableContextFromRoot(ctx)
        for name in FINGER_JOINTS:
            plant.GetJointByName(name).set_translation(pctx, float(gripper_opening))
    fault: ArmError | None = None
    completed = False
    rec: RunRecovery | None = None
    probes: list[list[float]] = []
    t0 = time.monotonic()
    # over CAN: SIGTERM and SIGHUP end the run as Ctrl-C does (the drives disabled, NMT, the log flushed)
    loop = CanLoop(hw, lockstep).enter() if hw is not None else None
    try:
        if hw is not None:
            sim.set_monitor(hw.monitor)
        sim.Initialize()
        if loop is not None:
            loop.start_cpu()
        sim.AdvanceTo(t_start)
        if loop is not None:  # the drives must be enabled before the move starts (brakes released)
            loop.wait_enabled(sim, ctx, arm.diagram.GetOutputPort(ports.ARM_STATUS), enable_timeout)
            t_start = ctx.get_time()
        if hw is None or hw.first_fault is None:
            t_end = arm.play(ctx, traj, t_start) + settle
            grip = arm.diagram.GetInputPort(ports.GRIPPER_POSITION_COMMANDED)
            body = probe = None
            if probe_body is not None and not is_can:
                plant = station_plant(arm.station)
                body, pctx = plant.GetBodyByName(probe_body), plant.GetMyMutableContextFromRoot(ctx)

                def probe() -> list[float]:
                    return plant.EvalBodyPoseInWorld(pctx, body).translation().tolist()

                probes.append(probe())
            stops = sorted([(t, "grip", w) for t, w in gripper_events] + [(t, "probe", 0.0) for t in probe_times])
            for t_rel, kind, width in stops:
                if hw is not None and hw.first_fault is not None:
                    break
                sim.AdvanceTo(max(ctx.get_time(), t_start + t_rel))
                if kind == "grip":
                    grip.FixValue(ctx, [width])
                elif probe is not None:
                    probes.append(probe())
            if hw is None or hw.first_fault is None:
                sim.AdvanceTo(t_end)
            if recovery is not None and hw is not None:
                rec = RunRecovery(recovery, arm=arm, sim=sim, ctx=ctx, loop=loop, hw=hw, traj=traj, t_start=t_start,
                                  scenario=scenario, settle=settle, enable_timeout=enable_timeout)
                t_end = _recover_and_finish(rec, hw, sim, t_end)
            completed = ctx.get_time() >= t_end - 1e-9 and (hw is None or hw.first_fault is None)
    except ArmError as e:
        fault = e
    except RuntimeError as e:  # a Drake failure inside an event, with our message in it
        fault = TransportError(f"simulation stopped: {str(e).splitlines()[0]}")
    except KeyboardInterrupt:
        if loop is None:
            raise
        fault = loop.interrupted()
    finally:
        wall = time.monotonic() - t0
        if loop is not None:
            loop.exit()  # disables every drive by controlword first (safe_stop), at every ending
    des = arm.loggers["desired"].FindLog(ctx)
    mq = arm.loggers["measured_q"].FindLog(ctx)
    n = min(des.num_samples(), mq.num_samples())
    t = mq.sample_times()[:n]
    mask = t >= t_start
    err = (des.data()[:6, :n] - mq.data()[:, :n])[:, mask]
    res = RunResult(scenario.driver, completed, t[mask], err, wall_s=wall)
    res.t_start = t_start
    res.probes = probes
    res.status = np.asarray(arm.diagram.GetOutputPort(ports.ARM_STATUS).Eval(ctx), dtype=float)
    if rec is not None:
        res.recoveries, res.recovery_ended = list(rec.records), rec.ended
    if hw is not None:
        res.fault = fault or hw.first_fault
        res.fault_cycle = hw.fault_cycle()
        res.safe_cycle = hw.safe_cycle()
        assert loop is not None
        res.stats = loop.stats()
        res.stats["paced"] = bool(lockstep and paced)
        res.sync_due = np.asarray(hw.master.schedule.due)
        res.safe_end_from = hw.master.schedule.safe_end_from
        res.bus_load = hw.bus_load.text()
        res.can_log = str(hw.can_log)
        res.event_log = str(hw.event_log)
        res.events = list(hw.events)
        res.stop_states = dict(hw.stop_states)
        res.preflight = hw.master.preflight_report
        res.frames_logged = (hw.bus.sent + hw.bus.received) if hw.bus is not None else 0
    else:
        res.fault = fault
    return res


def _recover_and_finish(rec: RunRecovery, hw: Any, sim: Any, t_end: float) -> float:
    """While the station stops on a fault: recover and play the rest (:meth:`RunRecovery.attempt`); returns
    the station time the run now ends at."""
    while hw.first_fault is not None:
        t_new = rec.attempt()
        if t_new is None:
            break
        t_end = t_new
        if hw.first_fault is None:
            sim.AdvanceTo(t_end)
    return t_end


class CanPickStation:
    """The CAN station for :func:`~kejia_arm.control.pick_task.run_pick` (``driver: can``): the same supervisor
    code as the simulated station, only the station and what the run is judged on differ.

    With ``can.interface: virtual`` (no adapter named) the simulated drives process is started behind the
    slcan emulator, simulating the pick's scene with contact (``drives --pick-scene``: the same seeded
    placement) and logging the objects' positions every cycle; with an adapter named, the real drives on it
    are used (and nothing reports the object). ``lockstep``: the interface and the drives process in
    lock-step. Every ending (fault, exception, signal) disables the drives by controlword (``close``).
    """

    def __init__(
        self,
        scenario: Any,
        q0: NDArray[np.float64],
        finger0: float,
        *,
        lockstep: bool = False,
        log_dir: str | Path = "out/can",
        faults: Sequence[str] = (),
        enable_timeout: float = 2.0,
        scene: Any = None,
        drives_scene: str = "pick",
    ) -> None:
        from kejia_arm.control.hil.drives_world import DrivesWorld

        self.world = DrivesWorld(scenario, scene, drives_scene)  # the camera beside the bus, the objects' poses
        self.scenario = scenario
        self.q0 = np.asarray(q0, dtype=float)
        self.finger0 = float(finger0)
        self.lockstep = lockstep
        self.log_dir = Path(log_dir)
        self.faults = list(faults)
        self.enable_timeout = enable_timeout
        self.drives: DrivesProcess | None = None
        self.hw: Any = None
        self.fault: ArmError | None = None
        self._stack = contextlib.ExitStack()  # the drives process and its scenario file
        self._loop: CanLoop | None = None
        self.stats: dict[str, Any] = {}
        self.segment_check: Any = None  # SegmentPreflight (control/segment_preflight.py), once started
        #: a recovering run's faults (fault_recovery.RecoveryRecord), kept by control/hil/pick_recovery.py
        self.recoveries: list[Any] = []

    def build(self, meshcat: Any = None) -> Any:
        """Start the drives process if there is no adapter, then the CAN station under the controller."""
        sc = copy.deepcopy(self.scenario)
        sc.controller.control_period = 1.0 / float(sc.can.cycle_hz)  # the controller samples at the bus cycle
        if sc.can.interface == "virtual":
            # the scenario the drives process simulates: a file of its own in a temporary folder, removed when the
            # run ends (not in the log folder, where it could meet a user's file)
            tmp = Path(tempfile.mkdtemp(prefix="kejia-pick-"))
            self._stack.callback(shutil.rmtree, tmp, True)
            path = tmp / "scenario.yaml"
            path.write_text(scenario_yaml(sc))
            extra = [self.world.drives_flag(), "--finger", repr(self.finger0), "--scenario", str(path)]
            self.drives = self.world.drives = self._stack.enter_context(
                DrivesProcess(q0=self.q0, faults=self.faults, extra=extra, lockstep=self.lockstep)
            )
            sc = hil_scenario(sc, cycle_hz=sc.can.cycle_hz, tty=self.drives.channel, heartbeat_ms=sc.can.heartbeat_ms)
        runtime = CanRuntime(log_dir=self.log_dir, lockstep=self.lockstep)
        arm = make_controlled_arm(sc, q0=self.q0, station=make_can_station(sc, runtime))
        self.hw = can_interface_of(arm.station)
        self.hw.realtime = not self.lockstep
        # the set-up reads the drives' limits (and checks the hold at q0 with them) before NMT start
        self.hw.master.preflight = hold_samples(self.q0, urdf=self.scenario.arm_urdf())
        return arm

    def start(self, sim: Any, ctx: Any, status_port: Any) -> None:
        """The interface as the simulator's monitor, the loop set up for real time, the drives enabled."""
        self._loop = CanLoop(self.hw, self.lockstep).enter()
        sim.set_monitor(self.hw.monitor)
        sim.Initialize()
        self._loop.start_cpu()
        self._loop.wait_enabled(sim, ctx, status_port, self.enable_timeout)
        self.world.t0 = ctx.get_time()  # the camera's clock starts with the run, as the simulated station's at 0
        if self.hw.first_fault is not None:
            raise self.hw.first_fault
        self.segment_check = segment_preflight_of(self.hw, self.scenario.arm_urdf())

    def preflight(self, trajectory: Any, name: str, payload_kg: float) -> None:
        """Each segment against the limits the drives held at the set-up (no SDO while the PDOs cycle)."""
        self.segment_check.check(trajectory, name, payload_kg)

    @property
    def loop(self) -> CanLoop | None:
        """The loop the station's cycles run in, once started (a recovery cycles it)."""
        return self._loop

    def interrupted(self) -> ArmError:
        return self._loop.interrupted() if self._loop is not None else CanLoop(self.hw, self.lockstep).interrupted()

    def camera_images(self, ctx: Any) -> Any:
        """The camera beside the bus: the drives' world rendered on the host (:class:`DrivesWorld`)."""
        return self.world.camera_images(ctx.get_time() - self.world.t0)

    def object_poses(self, ctx: Any) -> dict[str, NDArray[np.float64]]:
        """The objects' poses the drives process reports now (:class:`DrivesWorld`)."""
        return self.world.object_poses()

    def close(self) -> dict[str, Any] | None:
        """Disable the drives (controlword, then NMT), stop the drives process; returns the objects' log
        the drives reported (``{"t": [s], "p": {name: [[x, y, z], ...]}}``; None from real drives)."""
        try:
            if self._loop is not None:
                self._loop.exit()
            elif self.hw is not None:  # built, never started: nothing was enabled, the bus is closed all the same
                self.hw.close()
        finally:
            self._stack.close()  # the drives process (stdin closed, waited for), its scenario file
        if self.hw is not None:
            self.stats = self._loop.stats() if self._loop is not None else {}
            self.stats["can_log"] = str(self.hw.can_log)
            self.stats["event_log"] = str(self.hw.event_log)
            self.stats["bus_load"] = self.hw.bus_load.text()
            self.stats["drives_at_end"] = {str(n): v for n, v in self.hw.stop_states.items()}
            self.stats["frames_logged"] = (self.hw.bus.sent + self.hw.bus.received) if self.hw.bus is not None else 0
            self.stats["world_requests"] = self.world.requests  # the camera's and the judge's, between cycles
            if self.segment_check is not None:
                self.stats["preflight"] = self.segment_check.as_dict()
            if self.recoveries:
                self.stats["recoveries"] = [dict(r.__dict__) for r in self.recoveries]
            if self.fault is None:
                self.fault = self.hw.first_fault
        if self.drives is None:
            return None
        self.stats["drives"] = {k: v for k, v in self.drives.summary.items() if k != "objects"}
        died = self.drives.proc.returncode
        if died:
            self.stats["drives_exit_status"] = died
        log = self.drives.summary.get("objects")
        return dict(log) if log else None


def scenario_yaml(scenario: Any) -> str:
    """``scenario`` as scenario YAML (what :func:`~kejia_arm.control.scenario.load_scenario` reads back equal)."""
    import yaml
    from pydrake.common.yaml import yaml_dump_typed

    raw = yaml.safe_load(yaml_dump_typed(scenario))
    raw.pop("source", None)
    return str(yaml.safe_dump(raw))


def check_q0(q0: Any) -> NDArray[np.float64]:
    q = np.asarray(q0, dtype=float).reshape(-1)
    if q.size != 6 or not np.all(np.isfinite(q)):
        raise InputError(f"q0 needs 6 finite joint angles, got {q0!r}")
    return q


@dataclass
class ModeRow:
    """One run of :func:`compare_modes`."""

    rate_hz: float
    mode: str  # "cst" or "csp" (CSP + torque feed-forward)
    completed: bool
    fault: str | None
    max_error: float  # rad
    rms_error: float  # rad
    per_joint_max: list[float]
    bus_load: float  # worst case, fraction of the bit rate
    cycles: int
    wall_s: float
    can_log: str = ""


def compare_modes(
    rates: Sequence[float],
    *,
    base: Any = None,
    drive_rate_hz: float = 4000.0,
    duration: float = 1.2,
    log_dir: str | Path = "out/can",
) -> list[ModeRow]:
    """Tracking of the reference move in CST (torque from the inverse-dynamics controller) and in CSP with torque
    feed-forward (target position + torque offset, the drives closing the position loop), at each bus rate.

    Lock-step: the simulated drives in this process on python-can's virtual bus, no wall-clock pacing, each
    cycle waiting for its answers (up to 0.5 s), so the figures do not depend on the machine's load. The drives'
    plant (and in CSP their position loop) steps at ``drive_rate_hz``. CST's controller bandwidth follows the
    ``hil`` rule (the scenario's, at most rate / 12.5); in CSP the controller's gains are zero (pure feed-forward).
    """
    import can as pycan

    if not (np.isfinite(drive_rate_hz) and 200 <= drive_rate_hz <= 20000):
        raise InputError(f"drive rate must be within 200..20000 Hz, got {drive_rate_hz}")
    rows = []
    for rate in rates:
        if not (np.isfinite(rate) and 1 <= rate <= 1000):
            raise InputError(f"bus rate must be within 1..1000 Hz, got {rate}")
        if drive_rate_hz < 2 * rate:
            raise InputError(f"the drive rate {drive_rate_hz:g} Hz must be at least twice the bus rate {rate:g} Hz")
        for mode in ("cst", "csp"):
            s = copy.deepcopy(base if base is not None else default_scenario())
            s.controller.bandwidth_hz = min(s.controller.bandwidth_hz, rate / 12.5)
            s.plant.time_step = 1.0 / drive_rate_hz
            channel = f"modes-{os.getpid()}-{time.monotonic_ns()}"
            sc = hil_scenario(s, cycle_hz=rate, transport="virtual", channel=channel, heartbeat_ms=100)
            sc.can.mode = mode
            drives = SimulatedDrives(pycan.Bus(interface="virtual", channel=channel), sc, q0=HOME_Q)
            drives.start()
            try:
                res = run_reference(
                    sc,
                    reference_trajectory(HOME_Q, duration=duration),
                    HOME_Q,
                    realtime=False,
                    limits=SupervisionLimits(deadline_fraction=0.5 * rate),
                    log_dir=log_dir,
                )
            finally:
                drives.stop()
            load = bus_load_of(rate, sc.can.bitrate, plan=resolve_pdo_plan(sc.can, eds_path(sc.can)))
            rows.append(
                ModeRow(
                    rate,
                    mode,
                    res.completed,
                    str(res.fault) if res.fault else None,
                    res.max_error,
                    res.rms_error,
                    res.per_joint_max().tolist(),
                    load.load,
                    int(res.stats.get("cycles", 0)),
                    res.wall_s,
                    res.can_log,
                )
            )
    return rows

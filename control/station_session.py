"""One run of the closed-loop arm on a station, driven through the station's ports only.

:class:`PickStation` is what a task needs of a station: build the closed-loop diagram
(:func:`~kejia_arm.control.controllers.make_controlled_arm` on it), start it (over CAN: until the drives are
enabled), say what an interruption means, and close it, returning the log of what the simulation moved (the
objects' positions and the true joint angles) and keeping its first fault and its statistics; mid-run, a frame of
its camera (``camera_images``) and the objects' true poses (``object_poses``) for the task that looks again
between picks (over CAN: the drives' world, :mod:`kejia_arm.control.hil.drives_world`). Two stations
implement it: :class:`SimulatedPickStation` (the Drake station with contact) and
:class:`~kejia_arm.control.hil.hil_runner.CanPickStation` (the CAN station; with no adapter named it starts the
simulated drives process behind the slcan emulator). :func:`open_station` chooses by ``scenario.driver``.

:class:`StationSession` plays motions on one: used as a context manager around the run, it opens the station
(:meth:`~StationSession.open`), commands the gripper, plays timed trajectories (each checked by the station
first: over CAN, the pre-flight against the drives' limits) and waits, stops the run at the
first fault (the station leaving operation, a Drake failure inside an event, an interruption over CAN), closes
the station at every ending and keeps the fault; :meth:`~StationSession.finish` then stops the Meshcat recording.
:func:`tracking` measures how the run followed its trajectories (desired − measured joint angles as the
controller saw them, and against the true angles where the station logged them; torques).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from kejia_arm.control import ports
from kejia_arm.errors import ArmError

if TYPE_CHECKING:
    from pydrake.geometry import Meshcat

    from kejia_arm.control.controllers import ControlledArm
    from kejia_arm.control.scenario import Scenario
    from kejia_arm.planning.trajectory.timed_trajectory import TimedTrajectory
    from kejia_arm.planning.world.scene import Scene


class PickStation(Protocol):
    """A station a :class:`StationSession` runs on (see the module docstring)."""

    @property
    def fault(self) -> Exception | None:
        """The station's own account of a stop (over CAN: the interface's first fault), or None."""
        ...

    @property
    def stats(self) -> dict[str, Any]:
        """What the station measured of its run (over CAN: loop statistics, logs, the drives' summary)."""
        ...

    def build(self, meshcat: Meshcat | None) -> ControlledArm:
        """The closed-loop diagram on this station."""
        ...

    def start(self, sim: Any, ctx: Any, status_port: Any) -> None:
        """Initialize the simulator ``sim`` and bring the station into operation."""
        ...

    def interrupted(self) -> Exception:
        """The fault an interruption (Ctrl-C, a stop signal) ends the run with; raises where it ends the process."""
        ...

    def preflight(self, trajectory: Any, name: str, payload_kg: float) -> None:
        """Check a segment before it is played (over CAN: against the drives' limits); a refusal raises."""
        ...

    def close(self) -> dict[str, Any] | None:
        """End the run safely; the log of the simulated truth (``{"t", "p", "t_q", "q"}``) or None."""
        ...

    def camera_images(self, ctx: Any) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.float64]]:
        """One frame of the station's camera of the world as it is now (``ctx``: the running diagram's root
        context, not changed): (rgb (h, w, 3) uint8, depth (h, w) m, X_WC 4x4)."""
        ...

    def object_poses(self, ctx: Any) -> dict[str, NDArray[np.float64]]:
        """Every simulated object's pose X_WO (4x4) now, by name: the truth (the judge's, and injected faults')."""
        ...


class SimulatedPickStation:
    """The simulated station: the fingers start at ``finger0``, the truth is the log the station kept of its
    objects and true joint angles (:func:`~kejia_arm.control.station.truth_log`). An interruption ends the
    process (there is nothing to stop safely)."""

    def __init__(self, scenario: Scenario, scene: Scene, q0: NDArray[np.float64], finger0: float) -> None:
        self.scenario, self.scene, self.q0, self.finger0 = scenario, scene, q0, finger0
        self.arm: ControlledArm | None = None
        self.ctx: Any = None
        self.fault: Exception | None = None
        self.stats: dict[str, Any] = {}

    def build(self, meshcat: Meshcat | None) -> ControlledArm:
        from kejia_arm.control.controllers import make_controlled_arm

        self.arm = make_controlled_arm(self.scenario, meshcat, q0=self.q0, scene=self.scene, finger0=self.finger0)
        return self.arm

    def start(self, sim: Any, ctx: Any, status_port: Any) -> None:
        self.ctx = ctx
        sim.Initialize()

    def interrupted(self) -> Exception:
        raise KeyboardInterrupt

    def preflight(self, trajectory: Any, name: str, payload_kg: float) -> None:
        """No drives hold limits here: nothing to check (the timing kept the trajectory in the arm's limits)."""

    def close(self) -> dict[str, Any] | None:
        from kejia_arm.control.station import truth_log

        return truth_log(self.arm.station, self.ctx) if self.arm is not None and self.ctx is not None else None

    def camera_images(self, ctx: Any) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.float64]]:
        """The station's own camera ports, evaluated on a copy of ``ctx``."""
        from kejia_arm.control.perceive import camera_images

        assert self.arm is not None, "the station is not built"
        return camera_images(self.arm.diagram, ctx.Clone())

    def object_poses(self, ctx: Any) -> dict[str, NDArray[np.float64]]:
        """The poses of the station plant's free bodies in ``ctx`` (the scene's objects)."""
        from kejia_arm.control.station import station_plant

        assert self.arm is not None, "the station is not built"
        plant = station_plant(self.arm.station)
        assert plant is not None
        pc = plant.GetMyContextFromRoot(ctx)
        return {
            o.name: np.asarray(plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(o.name)).GetAsMatrix4())
            for o in self.scene.objects
        }


def open_station(
    scenario: Scenario,
    scene: Scene,
    q0: NDArray[np.float64],
    finger0: float,
    *,
    lockstep: bool = False,
    log_dir: str = "out/can",
    faults: Sequence[str] = (),
    progress: Callable[[str], None] | None = None,
    drives_scene: str = "pick",
) -> PickStation:
    """The station of ``scenario.driver`` with the arm at ``q0`` (rad) and the fingers at ``finger0`` (m):
    the simulated one on ``scene``, or the CAN station (``lockstep``, ``log_dir`` and ``faults``, the simulated
    drives' injected faults, apply to it; ``drives_scene``: the scene the drives process simulates, ``pick`` or
    ``task``, which must be ``scene``: :class:`~kejia_arm.control.hil.drives_world.DrivesWorld`)."""
    if scenario.driver != "can":
        return SimulatedPickStation(scenario, scene, q0, finger0)
    if drives_scene == "task" and scenario.can.interface != "virtual":
        from kejia_arm.errors import ScenarioError

        raise ScenarioError(
            f"{scenario.source}: field 'can.interface': the task over CAN needs the simulated drives (virtual): "
            "its camera and its judge see the world they simulate, and nothing reports what real drives move"
        )
    from kejia_arm.control.hil.hil_runner import CanPickStation

    station = CanPickStation(
        scenario, q0, finger0, lockstep=lockstep, log_dir=log_dir, faults=faults, scene=scene, drives_scene=drives_scene
    )
    if progress is not None:
        progress("starting the CAN station" + (" in lock-step" if lockstep else " in real time"))
    return station


class StationSession:
    """Motions played on one station, from :meth:`open` to the end of the ``with`` block (see the module
    docstring). ``times`` gets ``build`` (the diagram, s of wall time) and ``simulation`` (the rest)."""

    def __init__(self, station: PickStation, meshcat: Meshcat | None = None) -> None:
        self.station = station
        self.meshcat = meshcat
        self.arm: ControlledArm | None = None
        self.ctx: Any = None
        self.fault: Exception | None = None
        self.log: dict[str, Any] | None = None
        self.t_start = 0.0  # sim time at which the station was in operation
        self.times: dict[str, float] = {}
        self._sim: Any = None
        self._status: Any = None
        self._grip_cmd: Any = None
        self._t0 = time.perf_counter()
        #: over CAN with a recovery policy (control/hil/pick_recovery.py): called as ``recover(session, t_end)``
        #: when the station stops on a fault; returns the sim time to advance to now, or None (the fault ends it)
        self.recover: Callable[[StationSession, float], float | None] | None = None
        #: what the arm is playing: (trajectory, sim time of its time 0, segment name, payload kg); from
        #: :meth:`open` the start pose held (name "")
        self.motion: tuple[Any, float, str, float] | None = None

    # -------------------------------------------------------------- the run
    def open(self, q_start: NDArray[np.float64], finger_open: float, force_limit: float) -> None:
        """Build the diagram, hold the arm at ``q_start``, command the fingers to ``finger_open`` (m) with
        ``force_limit`` (N), start Meshcat's recording, and start the station."""
        arm = self.arm = self.station.build(self.meshcat)
        d = arm.diagram
        self._sim = arm.simulator()
        ctx = self.ctx = self._sim.get_mutable_context()
        self._grip_cmd = d.GetInputPort(ports.GRIPPER_POSITION_COMMANDED)
        self._grip_cmd.FixValue(ctx, [finger_open])
        d.GetInputPort(ports.GRIPPER_FORCE_LIMIT).FixValue(ctx, [force_limit])
        self._status = d.GetOutputPort(ports.ARM_STATUS)
        arm.hold(ctx, q_start)
        from pydrake.trajectories import PiecewisePolynomial

        q = np.asarray(q_start, dtype=float).reshape(6, 1)
        self.motion = (PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.hstack([q, q])), 0.0, "", 0.0)
        if self.meshcat is not None:
            self.meshcat.StartRecording(set_visualizations_while_recording=False)
        self.times["build"] = time.perf_counter() - self._t0
        self._t0 = time.perf_counter()
        self.station.start(self._sim, ctx, self._status)
        self.t_start = ctx.get_time()

    @property
    def simulator(self) -> Any:
        """The run's Drake simulator (after :meth:`open`)."""
        return self._sim

    @property
    def now(self) -> float:
        """The sim time (s)."""
        return float(self.ctx.get_time())

    def advance(self, t_end: float) -> None:
        """Simulate to ``t_end`` (s); a station that left operation raises RuntimeError (a fault of the run),
        unless :attr:`recover` brings it back (then the wait goes on to the time it gives)."""
        self._sim.AdvanceTo(t_end)
        st = self._status.Eval(self.ctx)
        while st[0] != ports.STATE_OPERATING and self.recover is not None:
            t_next = self.recover(self, t_end)
            if t_next is None:
                break
            t_end = t_next
            self._sim.AdvanceTo(t_end)
            st = self._status.Eval(self.ctx)
        if st[0] != ports.STATE_OPERATING:
            raise RuntimeError(f"the station left operation: arm_status [{st[0]:g}, {int(st[1]):#06x}]")

    def command_gripper(self, opening: float, dwell: float) -> None:
        """Command the fingers to ``opening`` (m) and wait ``dwell`` (s)."""
        self._grip_cmd.FixValue(self.ctx, [opening])
        self.advance(self.now + dwell)

    def play(self, trajectory: TimedTrajectory, settle: float, *, name: str = "", payload_kg: float = 0.0) -> None:
        """Play ``trajectory`` (segment ``name``, carrying ``payload_kg``) from now, then hold its end for
        ``settle`` (s); the station checks it first (over CAN: the pre-flight against the drives' limits)."""
        assert self.arm is not None, "StationSession.open first"
        pp = trajectory.to_piecewise_polynomial()
        self.station.preflight(pp, name, payload_kg)
        t_seg = self.now
        self.motion = (pp, t_seg - pp.start_time(), name, payload_kg)
        t_end = self.arm.play(self.ctx, pp, t_seg - pp.start_time())
        self.advance(t_end + settle)

    def gripper_measured(self) -> tuple[float, float]:
        """(grip force N, finger opening m) as the station measures them now."""
        assert self.arm is not None, "StationSession.open first"
        d = self.arm.diagram
        force = float(d.GetOutputPort(ports.GRIPPER_FORCE_MEASURED).Eval(self.ctx)[0])
        opening = float(d.GetOutputPort(ports.GRIPPER_POSITION_MEASURED).Eval(self.ctx)[0])
        return force, opening

    # -------------------------------------------------------------- endings
    def __enter__(self) -> StationSession:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> bool:
        """A fault of the run is kept (and the block's exception dropped); the station is closed at every ending."""
        try:
            if isinstance(exc, ArmError):
                self.fault = exc
            elif isinstance(exc, RuntimeError):  # a Drake failure inside an event (a CAN fault in the monitor)
                self.fault = RuntimeError(str(exc).splitlines()[0])
            elif isinstance(exc, KeyboardInterrupt):
                self.fault = self.station.interrupted()
            else:
                return False
            return True
        finally:
            self.log = self.station.close()  # over CAN: the drives disabled at every ending

    def finish(self) -> None:
        """After the ``with`` block: the station's own account of a stop first, the times, the recording."""
        self.fault = self.station.fault or self.fault
        self.times["simulation"] = time.perf_counter() - self._t0
        if self.meshcat is not None:
            self.meshcat.StopRecording()
            self.meshcat.PublishRecording()

    @property
    def started(self) -> bool:
        """Whether the diagram was built and has a context (else nothing of the run can be measured)."""
        return self.arm is not None and self.ctx is not None

    @property
    def sim_time(self) -> float:
        return self.now if self.ctx is not None else 0.0


@dataclass
class Tracking:
    """How a run followed its trajectories from the station's start: per joint, rad and N m."""

    rms: list[float] = field(default_factory=list)  # desired - measured, as the controller saw them
    max: list[float] = field(default_factory=list)
    true_max: list[float] = field(default_factory=list)  # desired - the true angle (where the station logged it)
    peak_torque: list[float] = field(default_factory=list)
    torque_limit: list[float] = field(default_factory=list)
    logs: dict[str, NDArray[np.float64]] = field(default_factory=dict, repr=False)


def tracking(session: StationSession) -> Tracking:
    """The tracking error and torques of a started session's run, from its loggers and the station's truth log."""
    from kejia_arm.system.model.drake_model import ARM_JOINTS

    arm, ctx, log, t_start = session.arm, session.ctx, session.log, session.t_start
    assert arm is not None and ctx is not None, "tracking of a session that did not start"
    des_log = arm.loggers["desired"].FindLog(ctx)
    q_log = arm.loggers["measured_q"].FindLog(ctx)
    tau_log = arm.loggers["torque"].FindLog(ctx)
    n = min(des_log.num_samples(), q_log.num_samples(), tau_log.num_samples())
    t_log = q_log.sample_times()[:n]
    mask = t_log >= t_start
    q_des = des_log.data()[:6, :n]
    e = (q_des - q_log.data()[:, :n])[:, mask]
    tau = tau_log.data()[:, :n][:, mask]
    e_true = None
    if log is not None and "q" in log and log["q"].shape[1]:
        tq = np.asarray(log["t_q"], dtype=float)
        keep = tq >= t_start
        q_des_at = np.array([np.interp(tq[keep], t_log, q_des[i]) for i in range(6)])
        e_true = q_des_at - log["q"][:, keep]
    return Tracking(
        rms=np.sqrt(np.mean(e**2, axis=1)).tolist() if e.size else [],
        max=np.abs(e).max(axis=1).tolist() if e.size else [],
        true_max=np.abs(e_true).max(axis=1).tolist() if e_true is not None and e_true.size else [],
        peak_torque=np.abs(tau).max(axis=1).tolist() if tau.size else [],
        torque_limit=[arm.control_plant.GetJointActuatorByName(f"{j}_actuator").effort_limit() for j in ARM_JOINTS],
        logs={
            "t": t_log[mask],
            "q_desired": q_des[:, mask],
            "q_measured": q_log.data()[:, :n][:, mask],
            "torque": tau,
            "t_true": np.asarray(log["t_q"]) if log and "t_q" in log else np.zeros(0),
            "q_true": log["q"] if log and "q" in log else np.zeros((6, 0)),
        },
    )

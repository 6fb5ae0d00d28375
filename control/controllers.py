"""The arm's controller, above the station: Drake's inverse dynamics on a model of the arm alone.

The control model (:func:`make_control_plant`) is the arm's URDF in a continuous
MultibodyPlant with the two finger joints replaced by welds (their actuators removed), so
its six degrees of freedom are exactly the arm joints the station reports. The URDF's
``drake:rotor_inertia`` and ``drake:gear_ratio`` make Drake add the reflected rotor
inertia ``J·N²`` to the mass matrix diagonal (set ``controller.reflected_inertia: false``
to drop it, e.g. to show what it is worth).

Gains, one rule (:func:`gains`): inverse dynamics turns the arm into six decoupled double
integrators; the error dynamics ``ë + kd·ė + kp·e + ki·∫e = 0`` are given a natural
frequency ``ω = 2π·bandwidth_hz`` and damping ratio ``ζ``: ``kp = ω²``, ``kd = 2ζω``,
``ki = integral_fraction·ω³``. The defaults (8 Hz, ζ = 1) are critically damped.

:func:`make_controlled_arm` builds the whole closed loop: station ← zero-order hold (the
control period) ← ``InverseDynamicsController`` ← :class:`JointTrajectoryPlayer`, whose
trajectory (a ``PiecewisePolynomial`` of the six joint angles, e.g. from
``TimedTrajectory.to_piecewise_polynomial()``) lives in the Context and is replaced by
the supervisor between motions (:meth:`ControlledArm.play`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, DiscreteValues, LeafSystem
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, VectorLogSink, ZeroOrderHold
from pydrake.trajectories import PiecewisePolynomial

from kejia_arm.control import ports
from kejia_arm.control.scenario import ControllerSettings, Scenario
from kejia_arm.control.station import make_station, station_plant
from kejia_arm.errors import InputError, ModelError, ScenarioError
from kejia_arm.planning.world.scene import Scene
from kejia_arm.system.kinematics.dh import HOME_Q
from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS, add_arm

_ZERO6 = np.zeros(6)


def gains(c: ControllerSettings) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(kp, ki, kd), each of 6, from the bandwidth rule (units 1/s², 1/s³, 1/s)."""
    w = 2 * np.pi * c.bandwidth_hz
    kp = np.full(6, w * w)
    kd = np.full(6, 2 * c.damping_ratio * w)
    ki = np.full(6, c.integral_fraction * w**3)
    return kp, ki, kd


def make_control_plant(scenario: Scenario, finger_opening: float | None = None) -> MultibodyPlant:
    """A finalized continuous MultibodyPlant of the arm alone, fingers welded at ``finger_opening``.

    ``finger_opening`` (m, default the scenario's open width) only moves the fingers' mass.
    """
    w = scenario.gripper.open_width if finger_opening is None else float(finger_opening)
    plant = MultibodyPlant(time_step=0.0)
    instance = add_arm(plant, scenario.arm_urdf())
    for name in FINGER_JOINTS:
        if not plant.HasJointNamed(name, instance):
            continue
        joint = plant.GetJointByName(name, instance)
        if plant.HasJointActuatorNamed(f"{name}_actuator", instance):
            plant.RemoveJointActuator(plant.GetJointActuatorByName(f"{name}_actuator", instance))
        axis = np.asarray(joint.translation_axis()) if hasattr(joint, "translation_axis") else np.array([0.0, 1.0, 0.0])
        X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
        parent, child = joint.parent_body(), joint.child_body()
        plant.RemoveJoint(joint)
        # parent -> F (joint frame on parent) -> translate w along the axis -> M -> child
        X_PC = X_PF.multiply(RigidTransform(axis * w)).multiply(X_CM.inverse())
        plant.WeldFrames(parent.body_frame(), child.body_frame(), X_PC)
    if not scenario.controller.reflected_inertia:
        for name in ARM_JOINTS:
            plant.get_mutable_joint_actuator(
                plant.GetJointActuatorByName(f"{name}_actuator", instance).index()
            ).set_default_rotor_inertia(0.0)
    try:
        plant.Finalize()
    except RuntimeError as e:
        raise ModelError(f"{scenario.arm_urdf()}: control model: {str(e).splitlines()[0]}") from None
    if plant.num_positions() != 6 or plant.num_actuators() != 6:
        raise ModelError(f"{scenario.arm_urdf()}: control model has {plant.num_positions()} positions, expected 6")
    return plant


class JointTrajectoryPlayer(LeafSystem):
    """Plays a joint trajectory q(t) (6 joints, rad) from a start time kept in the Context, sampled at the
    control period.

    At sim time t the trajectory is ``[q(τ), q̇(τ)]`` and ``q̈(τ)`` with τ = clamp(t − t0, start, end) —
    before the start and after the end it holds the end points with zero velocity and acceleration. It
    holds ``q0`` (6, rad) at first.

    The outputs ``desired_state`` (12) and ``desired_acceleration`` (6) are discrete state: a periodic
    update at each control tick t_k (k·period) sets them to the trajectory at the next tick t_{k+1}, and
    :meth:`set_trajectory` to the trajectory at the first tick not yet processed. So at every tick the
    outputs are exactly the trajectory at that tick, which is what the controller's torque hold and the
    loggers read there; between ticks they hold the next tick's values.

    The trajectory, its start and its ticks are abstract state (:class:`_TickSamples`). It is sampled
    block by block (:data:`_BLOCK` ticks at a time), when a tick's update first needs a tick of the next
    block: :meth:`set_trajectory` costs one block whatever the move's length, and so does the one update
    in :data:`_BLOCK` that samples the next. The block is a memo of a pure function of that state (the
    same numbers as sampling every tick at once), so a cloned Context that shares it sees the same values.
    """

    def __init__(self, q0: NDArray[np.float64], period: float) -> None:
        if not period > 0:
            raise InputError(f"trajectory player: the control period must be positive, got {period}")
        super().__init__()
        self._period = float(period)
        q0 = np.asarray(q0, dtype=float).reshape(6)
        self._traj_index = self.DeclareAbstractState(AbstractValue.Make(_TickSamples(0.0, _hold(q0), 0, self._period)))
        self._state_index = self.DeclareDiscreteState(np.concatenate([q0, _ZERO6]))
        self._accel_index = self.DeclareDiscreteState(_ZERO6.copy())
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareStateOutputPort("desired_state", self._state_index)
        self.DeclareStateOutputPort("desired_acceleration", self._accel_index)

    def _tick(self, t: float) -> int:
        """The index of the control tick at or just after ``t`` (s)."""
        return max(0, math.ceil(t / self._period - 1e-9))

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        s: _TickSamples = context.get_abstract_state(self._traj_index).get_value()
        # the event runs at a tick, k·period; the sample for the next one, k + 1
        state, accel = s.at(round(context.get_time() / self._period) + 1)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(state)
        discrete_state.get_mutable_vector(self._accel_index).SetFromVector(accel)

    def set_trajectory(self, context: Context, t0: float, traj: PiecewisePolynomial) -> None:
        """Play ``traj`` (rows = 6 joints) starting at sim time ``t0``."""
        if traj.rows() != 6 or traj.cols() != 1:
            raise InputError(f"trajectory must be 6x1-valued, got {traj.rows()}x{traj.cols()}")
        s = _TickSamples(float(t0), traj, self._tick(context.get_time()), self._period)
        context.get_mutable_abstract_state(self._traj_index).set_value(s)
        state, accel = s.at(s.k_first)
        context.get_mutable_discrete_state(self._state_index).SetFromVector(state)
        context.get_mutable_discrete_state(self._accel_index).SetFromVector(accel)

    def hold(self, context: Context, q: NDArray[np.float64]) -> None:
        """Hold the configuration ``q`` (6, rad)."""
        self.set_trajectory(context, 0.0, _hold(np.asarray(q, dtype=float).reshape(6)))


_BLOCK = 64
"""Control ticks sampled at a time by :class:`_TickSamples` (0.256 s at 250 Hz)."""


class _TickSamples:
    """A trajectory started at ``t0``, played from the control tick ``k_first`` to ``k_last``, the first
    tick a period or more past its end (held there: zero velocity and acceleration); a tick outside that
    range reads the nearest end's sample.

    :meth:`at` returns tick k's ``state`` (12: q, q̇) and ``accel`` (6: q̈) from the block of samples
    that holds k, sampling a new block from k when it does not.
    """

    __slots__ = ("_accel", "_block_k", "_d1", "_d2", "_state", "k_first", "k_last", "period", "t0", "traj")

    def __init__(self, t0: float, traj: PiecewisePolynomial, k_first: int, period: float) -> None:
        self.t0, self.traj, self.k_first, self.period = t0, traj, k_first, period
        self.k_last = max(k_first, math.ceil((t0 + traj.end_time()) / period)) + 1
        self._d1 = traj.derivative(1)
        self._d2 = traj.derivative(2)
        self._block_k = k_first
        self._state, self._accel = self._sample(k_first)

    def _sample(self, k0: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The samples at the ticks ``k0`` … (at most :data:`_BLOCK` of them, none past ``k_last``)."""
        start, end = self.traj.start_time(), self.traj.end_time()
        tau = np.arange(k0, min(k0 + _BLOCK, self.k_last + 1)) * self.period - self.t0
        clamped = np.minimum(np.maximum(tau, start), end)
        inside = (start < tau) & (tau < end)
        q = self.traj.vector_values(clamped)
        v = np.where(inside, self._d1.vector_values(clamped), 0.0)
        a = np.where(inside, self._d2.vector_values(clamped), 0.0)
        return np.ascontiguousarray(np.vstack([q, v]).T), np.ascontiguousarray(a.T)

    def at(self, k: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tick ``k``'s (state, accel) rows."""
        k = min(max(k, self.k_first), self.k_last)
        i = k - self._block_k
        if not 0 <= i < len(self._state):
            self._block_k, i = k, 0
            self._state, self._accel = self._sample(k)
        return self._state[i], self._accel[i]


def _hold(q: NDArray[np.float64]) -> PiecewisePolynomial:
    """The constant trajectory at ``q`` (6, rad)."""
    return PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.column_stack([q, q]))


def make_trajectory_player(period: float, q0: NDArray[np.float64]) -> JointTrajectoryPlayer:
    """A :class:`JointTrajectoryPlayer` sampling at the control ``period`` (s), holding ``q0`` at first."""
    return JointTrajectoryPlayer(q0, period)


@dataclass
class ControlledArm:
    """The closed-loop diagram and handles to its parts.

    ``diagram`` exports the inputs ``gripper_position_commanded`` and
    ``gripper_force_limit`` (passed through to the station) and, as outputs, every station
    output plus ``desired_state`` (12) and ``torque_commanded`` (6, before saturation).
    """

    diagram: Diagram
    station: Diagram
    player: JointTrajectoryPlayer
    controller: InverseDynamicsController
    control_plant: MultibodyPlant
    loggers: dict[str, VectorLogSink]
    control_period: float = 0.0

    def simulator(self) -> Simulator:
        """A Simulator of the loop, its one continuous state (the PID integral, 6) integrated by fixed-step
        explicit Euler at the control period. Between two ticks everything the integral's rate depends on
        is discrete state (the player's sample, the station's measurement), so its rate is constant over a
        step and one Euler step is exact; Drake's default (error-controlled RK3) would take several steps a
        cycle, each evaluating the diagram. Every other state of the loop is discrete.
        """
        sim = Simulator(self.diagram)
        if self.control_period > 0:
            ResetIntegratorFromFlags(sim, "explicit_euler", self.control_period)
        return sim

    def player_context(self, root_context: Context) -> Context:
        return self.player.GetMyMutableContextFromRoot(root_context)

    def play(self, root_context: Context, traj: PiecewisePolynomial, t0: float | None = None) -> float:
        """Start ``traj`` at ``t0`` (default: now); returns the sim time it ends."""
        t0 = root_context.get_time() if t0 is None else t0
        self.player.set_trajectory(self.player_context(root_context), t0, traj)
        return t0 + traj.end_time() - traj.start_time()

    def hold(self, root_context: Context, q: NDArray[np.float64]) -> None:
        self.player.hold(self.player_context(root_context), q)


def _start_plant_at(station: Diagram, q0: NDArray[np.float64]) -> None:
    """A simulated station's plant starts where the trajectory player holds the arm: the arm joints'
    default angles become ``q0``, so every new context (and ``SetDefaultContext``) starts there.
    A hardware station has no plant; its arm is wherever the drives report it."""
    plant = station_plant(station)
    if plant is None:
        return
    inst = plant.GetModelInstanceByName("kejia_arm")
    for name, v in zip(ARM_JOINTS, q0, strict=True):
        plant.GetJointByName(name, inst).set_default_angle(float(v))


def make_controlled_arm(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    *,
    q0: NDArray[np.float64] | None = None,
    log_period: float | None = None,
    scene: Scene | None = None,
    station: Diagram | None = None,
    finger0: float | None = None,
) -> ControlledArm:
    """Station + inverse-dynamics controller + trajectory player, with loggers.

    Loggers (``VectorLogSink`` at ``log_period``, default the control period):
    ``desired`` (12), ``measured_q`` (6), ``measured_v`` (6), ``torque`` (6, applied).
    ``scene``: a loaded scene replacing ``scenario.scene`` (simulated driver).
    ``station``: a station diagram already built for ``scenario`` (e.g. a CAN station with its own log
    directory and supervision limits) instead of ``make_station(scenario)``. ``finger0``: the simulated
    fingers' initial opening (m; see :func:`~kejia_arm.control.station.make_station`).
    """
    q0 = HOME_Q if q0 is None else np.asarray(q0, dtype=float).reshape(-1)
    if q0.shape != (6,) or not np.all(np.isfinite(q0)):
        raise InputError(f"q0 needs 6 finite joint angles, got {q0.tolist()!r}")
    c = scenario.controller
    builder = DiagramBuilder()
    if station is None:
        station = make_station(scenario, meshcat, scene=scene, finger0=finger0)
    station = builder.AddNamedSystem("station", station)
    _start_plant_at(station, q0)
    control_plant = make_control_plant(scenario)
    kp, ki, kd = gains(c)
    csp = scenario.driver == "can" and scenario.can.mode == "csp"
    if csp:  # the drives close the position loop: the controller's torque is pure feed-forward (inverse dynamics)
        kp, ki, kd = np.zeros(6), np.zeros(6), np.zeros(6)
    try:
        controller = builder.AddNamedSystem(
            "inverse_dynamics", InverseDynamicsController(control_plant, kp, ki, kd, has_reference_acceleration=True)
        )
    except RuntimeError as e:
        raise ScenarioError(f"{scenario.source}: field 'controller': {e}") from None
    player = builder.AddNamedSystem("trajectory_player", make_trajectory_player(c.control_period, q0))
    est = builder.AddNamedSystem("estimated_state", Multiplexer([6, 6]))
    zoh = builder.AddNamedSystem("torque_hold", ZeroOrderHold(c.control_period, 6))
    builder.Connect(station.GetOutputPort(ports.ARM_POSITION_MEASURED), est.get_input_port(0))
    builder.Connect(station.GetOutputPort(ports.ARM_VELOCITY_ESTIMATED), est.get_input_port(1))
    builder.Connect(est.get_output_port(), controller.get_input_port_estimated_state())
    builder.Connect(player.GetOutputPort("desired_state"), controller.get_input_port_desired_state())
    builder.Connect(player.GetOutputPort("desired_acceleration"), controller.get_input_port_desired_acceleration())
    builder.Connect(controller.get_output_port_control(), zoh.get_input_port())
    builder.Connect(zoh.get_output_port(), station.GetInputPort(ports.ARM_TORQUE_COMMANDED))
    if csp:  # CSP + torque feed-forward: the desired state goes to the drives as their position targets
        from pydrake.systems.primitives import Demultiplexer

        # held for the control period like the torque: the player's outputs move on to the next tick's sample
        # at each tick, and the CAN station reads its inputs just after the tick
        desired_hold = builder.AddNamedSystem("desired_hold", ZeroOrderHold(c.control_period, 12))
        split = builder.AddNamedSystem("desired_split", Demultiplexer([6, 6]))
        builder.Connect(player.GetOutputPort("desired_state"), desired_hold.get_input_port())
        builder.Connect(desired_hold.get_output_port(), split.get_input_port())
        builder.Connect(split.get_output_port(0), station.GetInputPort(ports.ARM_POSITION_DESIRED))
        builder.Connect(split.get_output_port(1), station.GetInputPort(ports.ARM_VELOCITY_DESIRED))
    builder.ExportInput(station.GetInputPort(ports.GRIPPER_POSITION_COMMANDED), ports.GRIPPER_POSITION_COMMANDED)
    builder.ExportInput(station.GetInputPort(ports.GRIPPER_FORCE_LIMIT), ports.GRIPPER_FORCE_LIMIT)
    for name in ports.OUTPUTS + ports.CAMERA_OUTPUTS:
        if station.HasOutputPort(name):
            builder.ExportOutput(station.GetOutputPort(name), name)
    builder.ExportOutput(player.GetOutputPort("desired_state"), "desired_state")
    builder.ExportOutput(zoh.get_output_port(), "torque_commanded")
    dt = log_period or c.control_period
    loggers = {
        "desired": LogVectorOutput(player.GetOutputPort("desired_state"), builder, dt),
        "measured_q": LogVectorOutput(station.GetOutputPort(ports.ARM_POSITION_MEASURED), builder, dt),
        "measured_v": LogVectorOutput(station.GetOutputPort(ports.ARM_VELOCITY_ESTIMATED), builder, dt),
        "torque": LogVectorOutput(station.GetOutputPort(ports.ARM_TORQUE_MEASURED), builder, dt),
    }
    for k, v in loggers.items():
        v.set_name(f"log_{k}")
    diagram = builder.Build()
    diagram.set_name("controlled_arm")
    return ControlledArm(diagram, station, player, controller, control_plant, loggers, c.control_period)

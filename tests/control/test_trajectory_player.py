"""The trajectory player samples a move block by block: its outputs at every control tick are bit for bit
those of the whole-move sampling it replaced (kept here as the reference, :class:`_WholeMovePlayer`).

Both players sit in one diagram, get the same ``set_trajectory`` / ``hold`` calls, and each of their
outputs is logged at every tick (a logger's publish at a tick reads the outputs before that tick's
update, i.e. the sample for that tick). Seeded cases: cubic, quintic-like and held trajectories with
start times other than 0, started before, at or after the call, the call on a tick or between two, the
moves ended or not before the next call, several control periods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder, DiscreteValues, LeafSystem
from pydrake.systems.primitives import LogVectorOutput
from pydrake.trajectories import PiecewisePolynomial

from kejia_arm.control.controllers import _BLOCK, JointTrajectoryPlayer

_ZERO6 = np.zeros(6)


@dataclass(frozen=True)
class _Samples:
    k_first: int
    state: NDArray[np.float64]
    accel: NDArray[np.float64]


def _hold(q: NDArray[np.float64]) -> PiecewisePolynomial:
    return PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.column_stack([q, q]))


class _WholeMovePlayer(LeafSystem):
    """The player as it was: every tick of the move sampled in ``set_trajectory``, one row copied a tick."""

    def __init__(self, q0: NDArray[np.float64], period: float) -> None:
        super().__init__()
        self._period = float(period)
        self._traj_index = self.DeclareAbstractState(AbstractValue.Make(self._samples(0.0, _hold(q0), 0)))
        self._state_index = self.DeclareDiscreteState(np.concatenate([q0, _ZERO6]))
        self._accel_index = self.DeclareDiscreteState(_ZERO6.copy())
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareStateOutputPort("desired_state", self._state_index)
        self.DeclareStateOutputPort("desired_acceleration", self._accel_index)

    def _samples(self, t0: float, traj: PiecewisePolynomial, k_first: int) -> _Samples:
        start, end = traj.start_time(), traj.end_time()
        k_last = max(k_first, math.ceil((t0 + end) / self._period)) + 1
        tau = np.arange(k_first, k_last + 1) * self._period - t0
        clamped = np.minimum(np.maximum(tau, start), end)
        inside = (start < tau) & (tau < end)
        q = traj.vector_values(clamped)
        v = np.where(inside, traj.derivative(1).vector_values(clamped), 0.0)
        a = np.where(inside, traj.derivative(2).vector_values(clamped), 0.0)
        return _Samples(k_first, np.ascontiguousarray(np.vstack([q, v]).T), np.ascontiguousarray(a.T))

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        s: _Samples = context.get_abstract_state(self._traj_index).get_value()
        i = min(max(round(context.get_time() / self._period) + 1 - s.k_first, 0), len(s.state) - 1)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(s.state[i])
        discrete_state.get_mutable_vector(self._accel_index).SetFromVector(s.accel[i])

    def set_trajectory(self, context: Context, t0: float, traj: PiecewisePolynomial) -> None:
        k_first = max(0, math.ceil(context.get_time() / self._period - 1e-9))
        s = self._samples(float(t0), traj, k_first)
        context.get_mutable_abstract_state(self._traj_index).set_value(s)
        context.get_mutable_discrete_state(self._state_index).SetFromVector(s.state[0])
        context.get_mutable_discrete_state(self._accel_index).SetFromVector(s.accel[0])

    def hold(self, context: Context, q: NDArray[np.float64]) -> None:
        self.set_trajectory(context, 0.0, _hold(np.asarray(q, dtype=float).reshape(6)))


def _random_trajectory(rng: np.random.Generator, duration: float) -> PiecewisePolynomial:
    """A 6-joint trajectory of ``duration`` s with a start time that is rarely 0, of a random kind."""
    start = float(rng.choice([0.0, rng.uniform(-1.0, 1.0)]))
    n = int(rng.integers(2, 7))
    breaks = start + np.concatenate([[0.0], np.sort(rng.uniform(0, duration, n - 2)), [duration]])
    breaks = np.unique(breaks)
    if len(breaks) < 2:
        breaks = np.array([start, start + duration])
    knots = rng.uniform(-2, 2, (6, len(breaks)))
    kind = rng.integers(0, 4)
    if kind == 0:
        return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(breaks, knots, _ZERO6, _ZERO6)
    if kind == 1:
        return PiecewisePolynomial.CubicShapePreserving(breaks, knots, zero_end_point_derivatives=True)
    if kind == 2:
        return PiecewisePolynomial.FirstOrderHold(breaks, knots)
    return PiecewisePolynomial.CubicHermite(breaks, knots, rng.uniform(-3, 3, (6, len(breaks))))


def _run_case_series(seed: int, period: float, n_calls: int, long_move: float = 0.0) -> int:
    """One simulator, ``n_calls`` calls on both players; asserts the logs equal; returns the ticks compared."""
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-1, 1, 6)
    builder = DiagramBuilder()
    new = builder.AddSystem(JointTrajectoryPlayer(q0, period))
    old = builder.AddSystem(_WholeMovePlayer(q0, period))
    logs = [
        LogVectorOutput(p.GetOutputPort(name), builder, period)
        for p in (new, old)
        for name in ("desired_state", "desired_acceleration")
    ]
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    ctx_new, ctx_old = new.GetMyMutableContextFromRoot(root), old.GetMyMutableContextFromRoot(root)
    sim.Initialize()
    t = 0.0
    for call in range(n_calls):
        # the call on a tick or between two
        t += period * (int(rng.integers(0, 5)) + (0.0 if rng.random() < 0.4 else float(rng.uniform(0.01, 0.99))))
        sim.AdvanceTo(t)
        if rng.random() < 0.15:
            q = rng.uniform(-1, 1, 6)
            new.hold(ctx_new, q)
            old.hold(ctx_old, q)
            span = period * int(rng.integers(1, 20))
        else:
            duration = long_move if long_move and call == 0 else float(rng.uniform(0.5, 2.5 * _BLOCK) * period)
            traj = _random_trajectory(rng, duration)
            # started before, at or after the call
            t0 = t + float(rng.choice([0.0, rng.uniform(-0.5, 0.3) * duration]))
            new.set_trajectory(ctx_new, t0, traj)
            old.set_trajectory(ctx_old, t0, traj)
            # the next call before the end, at it, or well after (held)
            span = float(rng.uniform(0.1, 1.4)) * duration + period * int(rng.integers(0, 8))
        t += span
    sim.AdvanceTo(t + 3 * period)
    ticks = 0
    for name_i in range(2):
        ln = logs[name_i].FindLog(root).data()
        lo = logs[2 + name_i].FindLog(root).data()
        assert ln.shape == lo.shape and ln.shape[1] > 0
        if not np.array_equal(ln, lo):
            bad = np.argwhere(ln != lo)[0]
            raise AssertionError(f"seed {seed}: first differing sample at log column {bad[1]} (row {bad[0]})")
        ticks = ln.shape[1]
    return ticks


def test_block_sampling_equals_whole_move_sampling_bit_for_bit() -> None:
    """2,000 calls over 40 seeded series, four periods (250, 50, 1000 Hz and odd ones)."""
    periods = [0.004, 0.02, 0.001, 0.0037, 0.0125]
    ticks = 0
    for seed in range(40):
        ticks += _run_case_series(seed, periods[seed % len(periods)], 50)
    assert ticks > 50_000


def test_a_long_move_crosses_many_blocks_bit_for_bit() -> None:
    """A 20 s move at 250 Hz (5,000 ticks, 78 blocks) played to its end, then more calls."""
    assert _run_case_series(1000, 0.004, 6, long_move=20.0) > 5000 + _BLOCK


def test_set_trajectory_samples_one_block_whatever_the_move_length() -> None:
    """The new trajectory's memo holds at most one block, for a 60 s move at 250 Hz too."""
    player = JointTrajectoryPlayer(np.zeros(6), 0.004)
    context = player.CreateDefaultContext()
    traj = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 30.0, 60.0], np.linspace(-1, 1, 18).reshape(6, 3), _ZERO6, _ZERO6
    )
    player.set_trajectory(context, 0.0, traj)
    s = context.get_abstract_state(0).get_value()
    assert s.k_last - s.k_first > 15_000
    assert len(s._state) == _BLOCK and len(s._accel) == _BLOCK

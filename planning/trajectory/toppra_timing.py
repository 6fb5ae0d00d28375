"""toppra backend: time-optimal parameterization of a given geometric joint path.

The path is the geometric curve of a :class:`TimedTrajectory` (normally the 4-3-4 through the
via points): the path parameter ``s`` is that trajectory's own time, so ``q(s)``, ``q'(s)``,
``q''(s)`` are its exact polynomials and toppra re-times *the same curve*. Constraints, all
given to toppra 0.6 (``solver_wrapper="seidel"``, interpolation discretization):

* ``JointVelocityConstraint``, ``JointAccelerationConstraint`` - the symmetric limits;
* ``JointTorqueConstraint`` - with the arm's inverse dynamics. toppra's torque model is
  ``a(s) sdd + b(s) sd² + c(s)``: it has no term linear in ``sd``, so the viscous damping
  ``B qd`` of our dynamics cannot be expressed. The damping is taken out of the callable and
  its largest possible value at the velocity limit, ``B_j v_j``, is taken off the torque limit
  (conservative). toppra evaluates the callable one grid point at a time; the subclass here
  makes the same three evaluations per grid point (``c = ID(p, 0, 0)``,
  ``a = ID(p, 0, p') - c``, ``b = ID(p, p', p'') - c``) in one batch call.

Output representation: toppra assumes constant path acceleration ``sdd`` between grid points,
so ``s(t)`` is quadratic on each grid interval and ``q(t) = q(s(t))`` is a polynomial of
degree 2 x 4 = 8 there (the 4-3-4 knots are added to the grid so no interval straddles one).
The :class:`TimedTrajectory` returned holds exactly these degree-8 pieces - the same
trajectory as toppra's ``ParametrizeConstAccel`` output, not a re-fit. Its acceleration jumps
at grid points (toppra bounds no jerk; ``info["acceleration_jump_max"]``).

Re-check: the result is checked with :func:`check_trajectory` against the *full* limits
(including damping). Between grid points toppra can exceed them; if it does, toppra is
re-run with the violated limits shrunk by the overshoot, up to ``max_retries`` times, and
the margins used are reported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import InputError
from kejia_arm.planning.trajectory.limits import LimitReport, check_trajectory
from kejia_arm.planning.trajectory.timed_trajectory import TimedTrajectory, TimingResult, TimingStatus
from kejia_arm.system.model.arm_limits import ArmLimits

#: Constraints toppra is asked to meet (jerk is not one of them).
TOPPRA_CONSTRAINTS = ("position", "velocity", "acceleration", "torque")


def _toppra():  # noqa: ANN202
    import logging

    from kejia_arm.planning.trajectory.toppra_import import import_toppra

    toppra = import_toppra()  # without its plotting and spline imports, which this timing never uses

    logging.getLogger("toppra").setLevel(logging.ERROR)
    return toppra


def trajectory_path(traj: TimedTrajectory):  # noqa: ANN201
    """A toppra geometric path (``AbstractGeometricPath``) from a :class:`TimedTrajectory`:
    the path parameter ``s`` is the trajectory's time, derivatives are its exact polynomials."""
    ta = _toppra()

    class TrajectoryPath(ta.interpolator.AbstractGeometricPath):
        def __call__(self, path_positions: Any, order: int = 0) -> NDArray[np.float64]:
            return traj.derivative(path_positions, order)

        @property
        def dof(self) -> int:
            return traj.n_joints

        @property
        def path_interval(self) -> NDArray[np.float64]:
            return np.array([traj.breaks[0], traj.breaks[-1]])

    return TrajectoryPath()


def batched_torque_constraint(inv_dyn_batch: Any, tau_lim: NDArray[np.float64]):  # noqa: ANN201
    """A toppra ``JointTorqueConstraint`` whose parameters come from one batched inverse-dynamics
    call per coefficient (``inv_dyn_batch(Q, V, A) -> (N, dof)``) instead of one call per grid
    point; the formulas are toppra's own (see its ``compute_constraint_params``)."""
    ta = _toppra()
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class BatchedJointTorqueConstraint(ta.constraint.JointTorqueConstraint):
        def compute_constraint_params(self, path, gridpoints):  # noqa: ANN001, ANN202
            dof = path.dof
            p, ps, pss = path.eval(gridpoints), path.evald(gridpoints), path.evaldd(gridpoints)
            z = np.zeros_like(p)
            n = p.shape[0]
            out = inv_dyn_batch(np.concatenate([p, p, p]), np.concatenate([z, z, ps]), np.concatenate([z, ps, pss]))
            c = out[:n]
            a = out[n : 2 * n] - c
            b = out[2 * n :] - c
            F = np.vstack([np.eye(dof), -np.eye(dof)])
            g = np.concatenate([self.tau_lim[:, 1], -self.tau_lim[:, 0]])
            if self.discretization_type == ta.constraint.DiscretizationType.Interpolation:
                return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints, identical=True)
            return a, b, c, F, g, None, None

    lim = np.column_stack([-tau_lim, tau_lim])
    return BatchedJointTorqueConstraint(
        lambda q, v, a: inv_dyn_batch(q[None], v[None], a[None])[0], lim, np.zeros(len(tau_lim))
    )


def undamped(dynamics: Any):  # noqa: ANN201
    """``(Q, V, A) -> torque`` of ``dynamics`` without its viscous damping ``B V`` (toppra's model)."""
    B = np.asarray(getattr(dynamics, "damping", np.zeros(6)), dtype=float)
    if getattr(dynamics, "include_damping", True) is False:
        B = np.zeros_like(B)

    def f(Q: NDArray[np.float64], V: NDArray[np.float64], A: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(dynamics.inverse_dynamics_batch(Q, V, A)) - V * B

    return f, B


def compose_const_accel(
    path: TimedTrajectory, s: NDArray[np.float64], sd: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Breaks (N+1,) and degree-8 coefficients (N, 9, n) of ``q(s(t))`` with constant ``sdd``
    on each interval ``[s_i, s_i+1]`` (each interval inside one piece of ``path``)."""
    ds = np.diff(s)
    x = sd * sd
    sdd = (x[1:] - x[:-1]) / (2 * ds)
    denom = sd[:-1] + sd[1:]
    if np.any(denom <= 0):
        raise InputError("toppra returned a zero path velocity on an interior interval")
    dt = 2 * ds / denom
    breaks = np.concatenate([[0.0], np.cumsum(dt)])
    mid = 0.5 * (s[:-1] + s[1:])
    piece = np.clip(np.searchsorted(path.breaks, mid, side="right") - 1, 0, path.n_pieces - 1)
    P = path.coeffs[piece]  # (N, d+1, n)
    sig0 = s[:-1] - path.breaks[piece]  # local path coordinate at the interval start
    sig = np.stack([sig0, sd[:-1], 0.5 * sdd], axis=1)  # sigma(tau) = sig0 + sd tau + sdd/2 tau²
    d = P.shape[1] - 1
    N, n = P.shape[0], P.shape[2]
    R = P[:, d : d + 1, :].copy()  # Horner: R <- R * sigma + c_p
    for p in range(d - 1, -1, -1):
        new = np.zeros((N, R.shape[1] + 2, n))
        for k in range(3):
            new[:, k : k + R.shape[1], :] += R * sig[:, k, None, None]
        new[:, 0, :] += P[:, p, :]
        R = new
    return breaks, R


def _normalized_path(path: TimedTrajectory, lim: ArmLimits) -> tuple[TimedTrajectory, float]:
    """``path`` dilated in its parameter, q~(s) = q(c s), so that the largest |dq~/ds| / v_max over the
    joints is 1; returns it and c (an original parameter is c times the new one). Same curve, exact:
    the local polynomial coefficients of power p are multiplied by c^p."""
    peak = float(np.max(path.peak_abs(1)[0] / lim.velocity))
    if not (np.isfinite(peak) and peak > 0):
        return path, 1.0
    c = 1.0 / peak
    powers = c ** np.arange(path.coeffs.shape[1])
    dilated = TimedTrajectory(
        path.breaks / c, path.coeffs * powers[None, :, None], path.method, path.notes, path.knot_times / c
    )
    return dilated, c


@dataclass
class _Problem:
    """What every toppra run on one path shares: the normalized path (and its parameter scale), the
    grid, toppra's geometric path, the limits and the undamped dynamics."""

    ta: Any
    path: TimedTrajectory
    s_scale: float
    grid: NDArray[np.float64]
    geo: Any
    lim: ArmLimits
    dynamics: Any
    f_nodamp: Any
    B: NDArray[np.float64]


def _constraints(pb: _Problem, factors: dict[str, float]) -> list[Any] | TimingResult:
    """toppra's constraints for the limits shrunk by ``factors``; the ``infeasible`` result when
    the damping torque at the velocity limit leaves no torque."""
    ta = pb.ta
    Interp = ta.constraint.DiscretizationType.Interpolation
    vl = pb.lim.velocity * factors["velocity"]
    al = pb.lim.acceleration * factors["acceleration"]
    cons = [
        ta.constraint.JointVelocityConstraint(np.column_stack([-vl, vl])),
        ta.constraint.JointAccelerationConstraint(np.column_stack([-al, al]), discretization_scheme=Interp),
    ]
    if pb.dynamics is not None:
        tl = pb.lim.torque * factors["torque"] - pb.B * pb.lim.velocity
        if np.any(tl <= 0):
            return TimingResult(
                TimingStatus.INFEASIBLE,
                "torque limit below the damping torque at the velocity limit",
                method="toppra",
            )
        tc = batched_torque_constraint(pb.f_nodamp, tl)
        tc.set_discretization_type(Interp)
        cons.append(tc)
    return cons


def _unsolved(pb: _Problem, code: Any, t_solve: float) -> TimingResult:
    """The result when toppra returns no parameterization: ``infeasible`` when it found the path not
    controllable or gravity alone exceeds a torque limit on the grid (named), else ``failed``."""
    ta, lim, grid = pb.ta, pb.lim, pb.grid
    status = (
        TimingStatus.INFEASIBLE
        if code == ta.algorithm.ParameterizationReturnCode.FailUncontrollable
        else TimingStatus.FAILED
    )
    msg = f"toppra: {getattr(code, 'value', code)}"  # the enum's text ("Error: Instance is not controllable")
    if pb.dynamics is not None:
        static = np.abs(pb.f_nodamp(pb.path.derivative(grid, 0), np.zeros((grid.size, 6)), np.zeros((grid.size, 6))))
        over = static > lim.torque[None, :]
        if np.any(over):
            i, j = np.unravel_index(np.argmax(static / lim.torque[None, :]), static.shape)
            msg += (
                f"; gravity alone needs {static[i, j]:.3f} N m at joint {j + 1} "
                f"(limit {lim.torque[j]:.3f}) at s = {grid[i] * pb.s_scale:.3f}"
            )
            status = TimingStatus.INFEASIBLE
    return TimingResult(status, msg, method="toppra", info={"solve_seconds": t_solve, "grid": int(grid.size)})


def _composed(pb: _Problem, sd: Any) -> TimedTrajectory:
    """The exact degree-8 trajectory of the path under toppra's path velocities ``sd`` on the grid."""
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    breaks, coeffs = compose_const_accel(pb.path, pb.grid, sd)
    knots = np.interp(pb.path.breaks, pb.grid, breaks)
    return TimedTrajectory(
        breaks,
        coeffs,
        "toppra",
        f"exact: toppra's constant-sdd output on {pb.grid.size} grid points, "
        "composed with the path polynomials (degree 8)",
        knots,
    )


def _shrink_limits(rep: LimitReport, factors: dict[str, float], first_overshoot: dict[str, float]) -> bool:
    """Shrink ``factors`` by the worst overshoot of each violated velocity, acceleration or torque
    limit in ``rep`` (recording the first pass's overshoots, %); ``False`` when none of those is
    violated (a re-run would not help)."""
    worst: dict[str, float] = {}
    for v in rep.violations:
        if v.constraint in factors:
            worst[v.constraint] = max(worst.get(v.constraint, 1.0), v.ratio)
    if not worst:
        return False
    if not first_overshoot:
        first_overshoot.update({k: 100 * (r - 1) for k, r in worst.items()})
    for k, r in worst.items():
        factors[k] /= r * 1.0005
    return True


def _final_result(
    pb: _Problem,
    traj: TimedTrajectory,
    rep: LimitReport,
    info: dict[str, Any],
    first_overshoot: dict[str, float],
) -> TimingResult:
    """``success`` when the last run meets every limit (with the margins the re-runs used), else ``failed``."""
    if not rep.ok:
        return TimingResult(
            TimingStatus.FAILED,
            "toppra output violates the limits after re-runs: " + rep.summary(),
            traj,
            rep,
            "toppra",
            info,
        )
    margin = (
        ""
        if not first_overshoot
        else (
            "; first pass exceeded "
            + ", ".join(f"{k} by {v:.2f} %" for k, v in first_overshoot.items())
            + ", re-run with shrunk limits"
        )
    )
    return TimingResult(
        TimingStatus.SUCCESS,
        f"toppra: {traj.duration:.4f} s on {pb.grid.size} grid points{margin}",
        traj,
        rep,
        "toppra",
        info,
    )


def toppra_time(
    path: TimedTrajectory,
    limits: ArmLimits | None = None,
    *,
    dynamics: Any = None,
    n_grid: int = 100,
    max_retries: int = 4,
    dt: float = 0.002,
) -> TimingResult:
    """Time-optimal re-timing of the geometric path of ``path`` under the velocity,
    acceleration and (with ``dynamics``) torque limits, re-checked against the full limits.

    ``n_grid``: number of uniform grid points (the path's knots are added). When the check
    finds a limit exceeded between grid points, toppra runs again with that limit shrunk
    (:func:`_shrink_limits`), at most ``max_retries`` times.
    """
    if not isinstance(n_grid, int) or n_grid < 2:
        return TimingResult(
            TimingStatus.INVALID_INPUT, f"n_grid must be an integer >= 2, got {n_grid!r}", method="toppra"
        )
    ta = _toppra()
    lim = limits or ArmLimits.default()
    # toppra sees the same geometric path with its parameter scaled to "time at the velocity limit"
    # (the fastest joint's |dq/ds| = its velocity limit at its peak): the 4-3-4's own time made toppra
    # report a slow path (durations 10, 10, 10 s) as not controllable, the same curve at 3, 3, 3 s not
    path, s_scale = _normalized_path(path, lim)
    grid = np.unique(np.concatenate([np.linspace(0.0, path.duration, n_grid), path.breaks]))
    f_nodamp, B = undamped(dynamics) if dynamics is not None else (None, np.zeros(6))
    pb = _Problem(ta, path, s_scale, grid, trajectory_path(path), lim, dynamics, f_nodamp, B)
    factors = {"velocity": 1.0, "acceleration": 1.0, "torque": 1.0}
    first_overshoot: dict[str, float] = {}
    t_solve = 0.0
    traj = None
    rep = None
    for attempt in range(max_retries + 1):  # noqa: B007 - attempt is reported after the loop
        cons = _constraints(pb, factors)
        if isinstance(cons, TimingResult):
            return cons
        t0 = time.perf_counter()
        algo = ta.algorithm.TOPPRA(cons, pb.geo, gridpoints=grid, solver_wrapper="seidel")
        try:
            _, sd, _ = algo.compute_parameterization(0.0, 0.0)
        except (ArithmeticError, ValueError) as e:  # its seidel solver can divide by zero on a degenerate row
            t_solve += time.perf_counter() - t0
            return TimingResult(
                TimingStatus.FAILED,
                f"toppra: its solver failed: {type(e).__name__}: {e}",
                method="toppra",
                info={"solve_seconds": t_solve, "grid": int(grid.size)},
            )
        t_solve += time.perf_counter() - t0
        code = algo.problem_data.return_code
        if sd is None or code != ta.algorithm.ParameterizationReturnCode.Ok or np.any(~np.isfinite(sd)):
            return _unsolved(pb, code, t_solve)
        traj = _composed(pb, sd)
        rep = check_trajectory(traj, lim, dynamics=dynamics, dt=dt, constraints=TOPPRA_CONSTRAINTS)
        if rep.ok or not _shrink_limits(rep, factors, first_overshoot):
            break
    assert traj is not None and rep is not None
    info = {
        "grid": int(grid.size),
        "solve_seconds": t_solve,
        "attempts": attempt + 1,
        "limit_factors": dict(factors),
        "first_pass_overshoot_percent": first_overshoot,
        "acceleration_jump_max": float(_acceleration_jumps(traj)),
        "jerk_peak_within_intervals": traj.peak_abs(3)[0].tolist(),
        "torque_model": "toppra: a sdd + b sd^2 + c without damping; torque limit reduced by B*v_max",
    }
    return _final_result(pb, traj, rep, info, first_overshoot)


def _acceleration_jumps(traj: TimedTrajectory) -> float:
    """Largest jump of any joint's acceleration at an interior break (rad/s²)."""
    if traj.n_pieces < 2:
        return 0.0
    c2 = traj._deriv[2]  # (m, e+1, n)
    h = np.diff(traj.breaks)
    left = np.zeros((traj.n_pieces - 1, traj.n_joints))
    for p in range(c2.shape[1] - 1, -1, -1):
        left = left * h[:-1, None] + c2[:-1, p, :]
    right = c2[1:, 0, :]
    return float(np.max(np.abs(left - right)))

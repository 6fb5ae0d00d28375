"""Differential inverse kinematics as a quadratic program, solved with OSQP.

One control step (period ``dt``, s) chooses the joint velocities ``v`` (rad/s) that the arm
holds until the next step, ``q_next = q + v dt``. The task is a desired tool twist
``V_d = [omega_d; v_d]`` of the tool frame T in the base frame B (rad/s, m/s; rows ordered
like :func:`kejia_arm.system.jacobian.geometric_jacobian`).

The program
-----------
Decision variables ``x = [v (6), alpha (1), s (6)]``::

    min   1/2 w_alpha (1 - alpha)^2  +  1/2 sum_i w_s,i s_i^2  +  1/2 eps |v|^2
    s.t.  J(q) v - alpha V_d - s = 0                      (task, with slack s)
          lo_j <= v_j <= hi_j                              (position, velocity, acceleration)
          0 <= alpha <= 1                                  (never faster than asked)
          a_k . v <= b_k,   k = 1..m                       (linearized collision distances)

Why this form (direction-preserving with slack):

* ``J v = alpha V_d`` keeps the tool's motion *parallel* to the requested twist: when a
  joint bound binds (near a singularity ``J^-1 V_d`` grows, so velocity limits bind) the
  program lowers ``alpha`` - the arm slows down on the line - instead of producing the
  least-squares velocity that best matches ``V_d`` but points elsewhere (that is what a
  clamped pseudo-inverse does, and it leaves the line).
* The penalty on ``alpha`` is quadratic, ``(1 - alpha)^2``, and the slack weight is many
  orders larger: giving up speed is cheap, leaving the direction is expensive. (With a
  linear reward ``-alpha`` against a quadratic slack penalty, the solver would always buy
  ``alpha = 1`` with slack, which defeats the purpose.)
* The slack ``s`` exists because the hard form can be infeasible: the acceleration box
  ``|v - v_prev| <= a_max dt`` does not contain ``v = 0`` while the arm moves, and near a
  singularity the direction ``J^-1 V_d`` turns faster than the box allows. With the slack the
  program is always feasible (collision rows aside) and the deviation it buys is
  ``~ w_alpha / (w_s |V_d|)`` per step, which the caller's pose feedback removes.
* ``eps |v|^2`` (small) makes the Hessian positive definite, so the answer is unique (the
  cross-check against an independent solver is meaningful) and, where the task leaves
  freedom (a singular J), picks the smallest joint motion.
* Near a singularity (smallest singular value of J below ``singular_sigma``) ``eps`` grows
  (variable damping, as in damped least squares). Unconstrained, the program then gives
  ``alpha = w_alpha / (w_alpha + eps |J^-1 V_d|^2)``: the tool slows down *gradually* as the
  joint speeds the line needs grow, before a velocity bound binds. Without it the arm runs at
  full speed until a bound binds and must then brake within one step, which the acceleration
  limits forbid; the slack absorbs the difference and the tool leaves the line. Measured when
  passing 1 deg from the wrist singularity at 0.05 m/s (10 cm line, limits off): 1.7 mm off
  the line without damping, 0.55 mm with the default (0.03, sigma 0.1; the passage takes 6 s
  instead of 2.1 s), 0.23 mm with 0.1 (14 s). Where ``sigma_min`` is above the threshold
  ``eps`` is the small constant; in between the slow-down is mild (the regular 10 cm line of
  the tests has sigma_min ~0.05 and alpha >= 0.996: 1.330 s against 1.326 s undamped).

Joint position limits enter as velocity bounds that can always stop at the limit: with
``d`` the distance to the bound, ``v`` is at most the largest speed from which braking by
``a dt`` per control step ends on the bound (:func:`braking_speed`; ``a`` =
``brake_fraction`` x the acceleration limit, so that braking starts early).
Obeyed at one step, that bound stays compatible with the acceleration box at the next, so
a joint decelerates into its limit and stops on it without overshoot.

The sparsity structure of ``P`` and ``A`` is built once in :class:`DifferentialIKQP`; each
step updates only ``A``'s values and the bounds (``osqp.OSQP.update``), and OSQP warm-starts
from the previous solution.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import osqp
import scipy.sparse as sp
from kejia_arm.system.dh import N_JOINTS, DHParameters
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError

#: Number of task rows (a spatial velocity [omega; v]).
N_TASK = 6
#: Index layout of the decision vector.
IV = slice(0, N_JOINTS)
IA = N_JOINTS
IS = slice(N_JOINTS + 1, N_JOINTS + 1 + N_TASK)
N_VARS = N_JOINTS + 1 + N_TASK
#: OSQP's infinity.
INF = 1e30


class DiffIKStatus(str, Enum):
    SOLVED = "solved"
    INACCURATE = "solved_inaccurate"
    INFEASIBLE = "infeasible"
    FAILED = "failed"


@dataclass(frozen=True)
class JointBoxLimits:
    """Position (rad), velocity (rad/s) and acceleration (rad/s^2) limits of the six joints.

    ``lower``/``upper`` may be ``-inf``/``inf`` (no position limit). ``margin`` (rad) keeps the
    controller that far inside each position bound, so open ends (Table 3.1's θ3 < -90°,
    θ4 > 90°) are never touched.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    margin: float = 1e-4
    #: fraction of the acceleration limit used to brake into a position limit; below 1 the
    #: joint starts braking earlier, which leaves the other joints (and the tool) room to slow
    #: down with it instead of leaving the path.
    brake_fraction: float = 0.25

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "velocity", "acceleration"):
            a = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if a.size != N_JOINTS or np.any(np.isnan(a)):
                raise InputError(f"joint {name} limits need {N_JOINTS} numbers, got {a.tolist()}")
            object.__setattr__(self, name, a)
        if np.any(self.velocity <= 0) or np.any(self.acceleration <= 0) or not np.all(np.isfinite(self.velocity)):
            raise InputError("joint velocity and acceleration limits must be positive and finite")
        if not (0 < self.brake_fraction <= 1):
            raise InputError(f"brake_fraction must be in (0, 1], got {self.brake_fraction}")
        if np.any(self.upper - self.lower < 2 * self.margin):
            raise InputError("each joint's position range must be wider than twice the margin")

    @staticmethod
    def from_params(
        params: DHParameters, drives: object | None = None, margin: float = 1e-4, brake_fraction: float = 0.25
    ) -> JointBoxLimits:
        """Positions from ``params.limits`` (none if disabled), velocity and acceleration from
        ``urdf/drives.yaml`` (or a given :class:`~kejia_arm.system.drive_parameters.DriveParameters`)."""
        if drives is None:
            from kejia_arm.system.drive_parameters import load_drive_parameters

            drives = load_drive_parameters()
        lim = params.limits
        lo = lim.lower.copy() if lim.enabled else np.full(N_JOINTS, -np.inf)
        hi = lim.upper.copy() if lim.enabled else np.full(N_JOINTS, np.inf)
        return JointBoxLimits(
            lo,
            hi,
            drives.velocity.copy(),
            drives.acceleration.copy(),
            margin,
            brake_fraction,  # type: ignore[attr-defined]
        )


@dataclass(frozen=True)
class DiffIKSettings:
    """Weights and solver settings (see the module docstring for the program)."""

    dt: float = 1e-3  #: control period (s)
    w_alpha: float = 1.0  #: weight on (1 - alpha)^2
    w_slack_translation: float = 1e7  #: weight on the translational slack, (s/m)^2
    w_slack_rotation: float = 1e5  #: weight on the rotational slack, (s/rad)^2
    regularization: float = 1e-6  #: eps on |v|^2, (s/rad)^2
    #: extra eps near a singularity: eps += singular_damping (1 - sigma_min / singular_sigma)^2 when the
    #: smallest singular value of J is below singular_sigma (0 switches it off); (s/rad)^2
    singular_damping: float = 0.03
    singular_sigma: float = 0.1  #: m/rad (J's rows mix rad/s and m/s; the translational rows dominate)
    max_collision_rows: int = 0  #: collision constraint rows reserved in the structure
    eps_abs: float = 1e-6
    eps_rel: float = 1e-6
    max_iter: int = 4000
    polish: bool = False

    def __post_init__(self) -> None:
        for name in (
            "dt",
            "w_alpha",
            "w_slack_translation",
            "w_slack_rotation",
            "regularization",
            "eps_abs",
            "eps_rel",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"DiffIKSettings.{name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.singular_damping) and self.singular_damping >= 0 and self.singular_sigma > 0):
            raise InputError("DiffIKSettings.singular_damping must be >= 0 and singular_sigma > 0")
        if not (isinstance(self.max_collision_rows, int) and self.max_collision_rows >= 0):
            raise InputError("DiffIKSettings.max_collision_rows must be a non-negative integer")


@dataclass(frozen=True)
class LinearVelocityConstraint:
    """One extra row ``a . v <= b`` on the joint velocities (rad/s); ``label`` names its source
    (e.g. ``"link5-table"`` for a linearized collision distance)."""

    a: NDArray[np.float64]
    b: float
    label: str = ""


@dataclass
class DiffIKStep:
    """Result of one QP step."""

    status: DiffIKStatus
    v: NDArray[np.float64]  #: joint velocities (rad/s), projected onto the joint box
    alpha: float  #: fraction of the desired twist achieved along its direction
    slack: NDArray[np.float64]  #: task slack (rad/s, m/s)
    lower: NDArray[np.float64]  #: the joint velocity box used (rad/s)
    upper: NDArray[np.float64]
    bound_kind_lower: NDArray[np.int64] | None = None  #: per joint: index into BOUND_KINDS
    bound_kind_upper: NDArray[np.int64] | None = None
    active_rows: list[str] = field(default_factory=list)  #: labels of binding extra rows
    iterations: int = 0
    solve_time: float = 0.0  #: seconds in OSQP update + solve

    regularization: float = 0.0  #: the eps on |v|^2 used at this step (s/rad)^2

    @property
    def ok(self) -> bool:
        return self.status in (DiffIKStatus.SOLVED, DiffIKStatus.INACCURATE)

    def binding_joint_limits(self, tol: float = 1e-9) -> list[str]:
        """Human-readable joint bounds that bind at this step, e.g. ``"joint 3 upper position limit"``."""
        out = []
        for j in range(N_JOINTS):
            if self.v[j] >= self.upper[j] - tol and self.bound_kind_upper is not None:
                out.append(f"joint {j + 1} {BOUND_KINDS[int(self.bound_kind_upper[j])]} (+)")
            elif self.v[j] <= self.lower[j] + tol and self.bound_kind_lower is not None:
                out.append(f"joint {j + 1} {BOUND_KINDS[int(self.bound_kind_lower[j])]} (-)")
        return out


def braking_speed(distance: NDArray[np.float64], accel: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Largest speed ``v`` (rad/s) from which a joint stops within ``distance`` (rad, >= 0) when
    each control step lowers its speed by at most ``accel dt``.

    Braking from ``v = (m + f) a dt`` (integer ``m >= 0``, ``0 < f <= 1``) holds the speeds
    ``v, v - a dt, ..., f a dt`` for one step each and travels ``D(v) = a dt^2 (m + 1)(f + m / 2)``;
    this inverts ``D``. Because ``D(v) - v dt = D(v - a dt)``, a joint at this bound is again at the
    bound one step later with ``a dt`` less speed, so the bound and the acceleration box never
    conflict, and ``D(v) >= v dt`` means the next position never passes the limit.
    Distances beyond 1e6 rad (no limit) are treated as 1e6 rad.
    """
    adt = accel * dt
    c = np.minimum(np.maximum(distance, 0.0), 1e6) / (adt * dt)
    m = np.maximum(np.ceil(0.5 * np.sqrt(1.0 + 8.0 * c) - 0.5) - 1.0, 0.0)
    f = np.minimum(np.maximum(c / (m + 1.0) - 0.5 * m, 0.0), 1.0)
    return (m + f) * adt


BOUND_KINDS = ("velocity limit", "acceleration limit", "position limit")


def _braking_scalar(d: float, adt: float, dt: float) -> float:
    """:func:`braking_speed` for one joint (``adt`` = braking acceleration x dt)."""
    if d <= 0.0:
        return 0.0
    c = min(d, 1e6) / (adt * dt)
    m = max(math.ceil(0.5 * math.sqrt(1.0 + 8.0 * c) - 0.5) - 1.0, 0.0)
    f = min(max(c / (m + 1.0) - 0.5 * m, 0.0), 1.0)
    return (m + f) * adt


def joint_velocity_box(
    q: NDArray[np.float64], v_prev: NDArray[np.float64], limits: JointBoxLimits, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """The box ``lo <= v <= hi`` (rad/s) from position, velocity and acceleration limits, and
    which of them set each bound (indices into :data:`BOUND_KINDS`). Position safety wins a
    conflict with the acceleration limit (possible only by round-off)."""
    a_brake = limits.acceleration * limits.brake_fraction
    dist = np.concatenate([limits.upper - limits.margin - q, q - limits.lower - limits.margin])
    b = braking_speed(dist, np.concatenate([a_brake, a_brake]), dt)
    up_pos, lo_pos = b[:N_JOINTS], -b[N_JOINTS:]
    adt = limits.acceleration * dt
    up_acc = v_prev + adt
    lo_acc = v_prev - adt
    vel = limits.velocity
    hi = np.minimum(np.minimum(vel, up_acc), up_pos)
    lo = np.maximum(np.maximum(-vel, lo_acc), lo_pos)
    kind_hi = np.where(hi == up_pos, 2, np.where(hi == up_acc, 1, 0))
    kind_lo = np.where(lo == lo_pos, 2, np.where(lo == lo_acc, 1, 0))
    if np.any(lo > hi):
        bad = lo > hi
        # Keep the position bound (and the velocity limit); give up the acceleration bound.
        hi_pv = np.minimum(vel, up_pos)
        lo_pv = np.maximum(-vel, lo_pos)
        lo = np.where(bad, np.minimum(np.maximum(lo, lo_pv), hi_pv), lo)
        hi = np.where(bad, np.maximum(np.minimum(hi, hi_pv), lo), hi)
        lo = np.minimum(lo, hi)
    return lo, hi, kind_lo, kind_hi


class DifferentialIKQP:
    """The differential-IK QP on OSQP, set up once and updated each control step.

    Usage::

        qp = DifferentialIKQP(JointBoxLimits.from_params(params), DiffIKSettings(dt=1e-3))
        step = qp.solve(q, v_prev, V_desired, geometric_jacobian(params, q))
        q = q + step.v * qp.settings.dt
    """

    def __init__(self, limits: JointBoxLimits, settings: DiffIKSettings | None = None) -> None:
        self.limits = limits
        self.settings = settings or DiffIKSettings()
        st = self.settings
        self.n_rows = N_TASK + N_JOINTS + 1 + st.max_collision_rows
        # Structural pattern of A (rows x vars).
        mask = np.zeros((self.n_rows, N_VARS), dtype=bool)
        mask[:N_TASK, IV] = True  # J
        mask[:N_TASK, IA] = True  # -V_d
        mask[np.arange(N_TASK), N_JOINTS + 1 + np.arange(N_TASK)] = True  # -I on slack
        r0 = N_TASK
        mask[r0 + np.arange(N_JOINTS), np.arange(N_JOINTS)] = True  # joint box
        mask[r0 + N_JOINTS, IA] = True  # alpha box
        rc = r0 + N_JOINTS + 1
        if st.max_collision_rows:
            mask[rc:, IV] = True
        self._mask_T = mask.T.copy()
        self._rc = rc
        self._A = np.zeros((self.n_rows, N_VARS))
        self._A[np.arange(N_TASK), N_JOINTS + 1 + np.arange(N_TASK)] = -1.0
        self._A[r0 + np.arange(N_JOINTS), np.arange(N_JOINTS)] = 1.0
        self._A[r0 + N_JOINTS, IA] = 1.0
        self._l = np.zeros(self.n_rows)
        self._u = np.zeros(self.n_rows)
        self._l[r0 + N_JOINTS], self._u[r0 + N_JOINTS] = 0.0, 1.0
        self._l[rc:], self._u[rc:] = -INF, INF
        pdiag = np.concatenate(
            [
                np.full(N_JOINTS, st.regularization),
                [st.w_alpha],
                np.full(3, st.w_slack_rotation),
                np.full(3, st.w_slack_translation),
            ]
        )
        self._P = sp.diags(pdiag).tocsc()
        self._pdiag = pdiag
        self._eps = st.regularization  # the eps in the current P
        self._q = np.zeros(N_VARS)
        self._q[IA] = -st.w_alpha
        self._osqp: osqp.OSQP | None = None
        self.last_x = np.zeros(N_VARS)
        # Per-joint constants of the velocity box as Python floats (the box is computed with
        # scalar math: for six joints that is faster than numpy's per-call overhead).
        lim = limits
        self._hi_q = (lim.upper - lim.margin).tolist()
        self._lo_q = (lim.lower + lim.margin).tolist()
        self._vel = lim.velocity.tolist()
        self._adt = (lim.acceleration * st.dt).tolist()
        self._bdt = (lim.acceleration * lim.brake_fraction * st.dt).tolist()

    def velocity_box(
        self, q: NDArray[np.float64], v_prev: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
        """:func:`joint_velocity_box` for this program's limits and period, in scalar math."""
        dt = self.settings.dt
        ql, vl = q.tolist(), v_prev.tolist()
        lo, hi, klo, khi = [0.0] * N_JOINTS, [0.0] * N_JOINTS, [0] * N_JOINTS, [0] * N_JOINTS
        for j in range(N_JOINTS):
            bdt = self._bdt[j]
            up = _braking_scalar(self._hi_q[j] - ql[j], bdt, dt)
            dn = -_braking_scalar(ql[j] - self._lo_q[j], bdt, dt)
            vel, adt = self._vel[j], self._adt[j]
            ua, la = vl[j] + adt, vl[j] - adt
            h = min(vel, ua, up)
            lw = max(-vel, la, dn)
            khi[j] = 2 if h == up else (1 if h == ua else 0)
            klo[j] = 2 if lw == dn else (1 if lw == la else 0)
            if lw > h:  # round-off only: keep the position bound and the velocity limit
                h_pv, l_pv = min(vel, up), max(-vel, dn)
                lw = min(max(lw, l_pv), h_pv)
                h = max(min(h, h_pv), lw)
                lw = min(lw, h)
            lo[j], hi[j] = lw, h
        return np.array(lo), np.array(hi), np.array(klo), np.array(khi)

    # ----------------------------------------------------------------- matrices
    def _csc(self) -> sp.csc_matrix:
        # Column-major values in the structural pattern (explicit zeros kept).
        n = N_VARS
        indptr = np.concatenate([[0], np.cumsum(self._mask_T.sum(axis=1))])
        indices = np.concatenate([np.flatnonzero(self._mask_T[j]) for j in range(n)])
        data = self._A.T[self._mask_T]
        return sp.csc_matrix((data, indices, indptr), shape=(self.n_rows, n))

    def _fill(
        self,
        q: ArrayLike,
        v_prev: ArrayLike,
        V_desired: ArrayLike,
        J: ArrayLike,
        extra: tuple[LinearVelocityConstraint, ...] | list[LinearVelocityConstraint],
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        q = np.asarray(q, dtype=float)
        v_prev = np.asarray(v_prev, dtype=float)
        V = np.asarray(V_desired, dtype=float)
        J = np.asarray(J, dtype=float)
        if (
            q.shape != (N_JOINTS,)
            or v_prev.shape != (N_JOINTS,)
            or V.shape != (N_TASK,)
            or J.shape != (N_TASK, N_JOINTS)
        ):
            raise InputError(
                "diff IK needs q (6,), v_prev (6,), V_desired (6,), J (6, 6); "
                f"got {q.shape}, {v_prev.shape}, {V.shape}, {J.shape}"
            )
        if not math.isfinite(float(q.sum() + v_prev.sum() + V.sum() + J.sum())):
            raise InputError("diff IK inputs must be finite")
        if len(extra) > self.settings.max_collision_rows:
            raise InputError(
                f"{len(extra)} extra velocity constraints but only {self.settings.max_collision_rows} rows "
                "were reserved "
                "(DiffIKSettings.max_collision_rows)"
            )
        A = self._A
        A[:N_TASK, IV] = J
        A[:N_TASK, IA] = -V
        st = self.settings
        eps = st.regularization
        if st.singular_damping > 0:
            sigma = float(np.linalg.svd(J, compute_uv=False)[-1])
            if sigma < st.singular_sigma:
                eps += st.singular_damping * (1.0 - sigma / st.singular_sigma) ** 2
        self._eps_next = eps
        self._pdiag[:N_JOINTS] = eps
        lo, hi, klo, khi = self.velocity_box(q, v_prev)
        r0 = N_TASK
        self._l[r0 : r0 + N_JOINTS] = lo
        self._u[r0 : r0 + N_JOINTS] = hi
        rc = self._rc
        A[rc:, IV] = 0.0
        self._u[rc:] = INF
        for k, row in enumerate(extra):
            a = np.asarray(row.a, dtype=float)
            if a.shape != (N_JOINTS,) or not np.all(np.isfinite(a)) or not math.isfinite(row.b):
                raise InputError(f"extra velocity constraint {row.label!r} must have a finite a (6,) and b")
            A[rc + k, IV] = a
            self._u[rc + k] = row.b
        self._box = (lo, hi)
        return klo, khi

    def problem(
        self,
        q: ArrayLike,
        v_prev: ArrayLike,
        V_desired: ArrayLike,
        J: ArrayLike,
        extra: tuple[LinearVelocityConstraint, ...] | list[LinearVelocityConstraint] = (),
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The step's program as dense arrays ``(P, q, A, l, u)``: ``min 1/2 x'Px + q'x, l <= Ax <= u``
        (``INF`` = 1e30 for no bound). For cross-checks with other solvers."""
        self._fill(q, v_prev, V_desired, J, extra)
        return np.diag(self._pdiag), self._q.copy(), self._A.copy(), self._l.copy(), self._u.copy()

    # ----------------------------------------------------------------- solve
    def solve(
        self,
        q: ArrayLike,
        v_prev: ArrayLike,
        V_desired: ArrayLike,
        J: ArrayLike,
        extra: tuple[LinearVelocityConstraint, ...] | list[LinearVelocityConstraint] = (),
    ) -> DiffIKStep:
        """One step: joint velocities for the desired tool twist ``V_desired`` = [omega; v] (B frame)
        at configuration ``q`` with Jacobian ``J`` (6x6, rows [omega; v]), after ``v_prev``."""
        klo, khi = self._fill(q, v_prev, V_desired, J, extra)
        st = self.settings
        t0 = time.perf_counter()
        if self._osqp is None:
            self._osqp = osqp.OSQP()
            self._P = sp.diags(self._pdiag).tocsc()
            self._eps = self._eps_next
            self._osqp.setup(
                self._P,
                self._q,
                self._csc(),
                self._l,
                self._u,
                eps_abs=st.eps_abs,
                eps_rel=st.eps_rel,
                max_iter=st.max_iter,
                polishing=st.polish,
                verbose=False,
                warm_starting=True,
            )
        else:
            # The extension's own update/solve: the same calls osqp.OSQP.update/solve make, without
            # the Python wrapper's per-call bookkeeping (derivative cache, result namespace).
            solver = self._osqp._solver
            solver.update_data_vec(q=None, l=self._l, u=self._u)
            if self._eps_next != self._eps:  # near a singularity: new damping on |v|^2
                self._eps = self._eps_next
                solver.update_data_mat(P_x=self._pdiag.copy(), P_i=None, A_x=self._A.T[self._mask_T], A_i=None)
            else:
                solver.update_data_mat(P_x=None, P_i=None, A_x=self._A.T[self._mask_T], A_i=None)
        solver = self._osqp._solver
        solver.solve()
        dt_solve = time.perf_counter() - t0
        info = solver.info
        status_val = info.status_val
        x_sol = solver.solution.x
        lo, hi = self._box
        SS = osqp.SolverStatus
        if status_val == SS.OSQP_SOLVED:
            status = DiffIKStatus.SOLVED
        elif status_val == SS.OSQP_SOLVED_INACCURATE:
            status = DiffIKStatus.INACCURATE
        elif status_val in (SS.OSQP_PRIMAL_INFEASIBLE, SS.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
            status = DiffIKStatus.INFEASIBLE
        elif status_val == SS.OSQP_MAX_ITER_REACHED and np.all(np.isfinite(x_sol)):
            # ADMM's last iterate: its velocities are projected onto the joint box below, so the
            # limits hold; only the task is met less exactly (the caller's feedback corrects it).
            status = DiffIKStatus.INACCURATE
        else:
            status = DiffIKStatus.FAILED
        if status in (DiffIKStatus.SOLVED, DiffIKStatus.INACCURATE):
            x = np.array(x_sol, dtype=float)
            v = np.clip(x[IV], lo, hi)
            alpha = float(min(max(x[IA], 0.0), 1.0))
            slack = x[IS].copy()
            self.last_x = x
        else:
            # No answer: brake as hard as the box allows toward zero velocity.
            v = np.clip(np.zeros(N_JOINTS), lo, hi)
            alpha, slack = 0.0, np.zeros(N_TASK)
        active = []
        for row in extra:
            if float(np.dot(row.a, v)) >= row.b - 1e-6 * max(1.0, abs(row.b)):
                active.append(row.label)
        return DiffIKStep(
            status, v, alpha, slack, lo.copy(), hi.copy(), klo, khi, active, int(info.iter), dt_solve, self._eps
        )

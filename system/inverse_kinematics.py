"""Closed-form inverse kinematics of the nominal arm by wrist decoupling (seed §3.2.5, re-derived).

Derivation (modified D-H, nominal structure: alpha = (0, -90, 0, -90, -90, -90) deg,
lengths d1, a2, d4; frames 4, 5, 6 share the wrist point W):

* Wrist point: ``X_06 = X_B0^-1 . X_BT . X_6T^-1``; W is the origin of frame 6.
* In frame 1 the wrist lies in the plane of joints 2 and 3. With ``u = a2 - d4 s3`` and
  ``v = d4 c3``, ``p_W = (c1 X, s1 X, d1 + Z)`` where ``X = c2 u - s2 v`` and
  ``Z = -(s2 u + c2 v)``.
* theta1: ``atan2(py, px)`` (X = +rho) or ``atan2(-py, -px)`` (X = -rho), rho = |p_W,xy|.
* theta3: ``u^2 + v^2 = a2^2 + d4^2 - 2 a2 d4 s3 = X^2 + Z^2`` gives s3 and two elbow
  branches ``c3 = +-sqrt(1 - s3^2)``. (The seed's eq. 3.9 lacks the factor L2 L3 and,
  with d4 = -L3, has the opposite sign of the cross term.)
* theta2: the 2x2 rotation ``[X, -Z] = [[u, -v], [v, u]] [c2, s2]`` solved directly.
* theta4..6 from ``R_36 = R_03^T R_06``, whose third column is ``(-s5 c4, -c5, s4 s5)``
  and second row ``(-s5 c6, s5 s6, -c5)``: two wrist branches ``s5 = +-sqrt(.)``.

Up to 2 x 2 x 2 = 8 solutions. Each candidate is wrapped into the joint limits and
re-checked by forward kinematics; only those reproducing the target are returned.

Singularities (flagged, never silently dropped):

* wrist - ``|s5| < SINGULAR_TOL``: only theta4 - theta6 (c5 = +1) or theta4 + theta6
  (c5 = -1) is determined; the family member nearest the reference is returned.
* shoulder - the wrist point on axis 1 (rho ~ 0): theta1 is free; the reference's
  theta1 is used.
* elbow - ``|c3| ~ 0`` (arm stretched or folded flat): the two elbow branches coincide.

Under the seed's limits theta5 is in [60, 120] deg, so the wrist singularity cannot
occur; it does with limits off (``params.without_limits()``), which is how the branch
logic is tested.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError, ModelError
from kejia_arm.system.dh import HOME_Q, N_JOINTS, DHParameters, fk

#: Below this |sin(theta5)|, |c3| or wrist distance from axis 1 (m), a configuration is
#: flagged singular.
SINGULAR_TOL = 1e-7
#: Below this the free joint of a singular family is set from the reference.
DEGENERATE_TOL = 1e-10
#: A candidate must reproduce the target within this (m and rad) to be returned.
VERIFY_TOL = 1e-9
#: Two solutions closer than this (rad, max-norm) are the same solution.
DEDUPE_TOL = 1e-9
#: A target whose wrist point is beyond reach by less than this (m) is clamped onto it.
REACH_TOL = 1e-9
#: Tolerance on the orthonormality of a target rotation.
ORTHO_TOL = 1e-6


class IKStatus(str, Enum):
    SUCCESS = "success"
    UNREACHABLE = "unreachable"
    OUT_OF_LIMITS = "out_of_limits"
    INVALID_INPUT = "invalid_input"


_STATUS_CODES = [IKStatus.SUCCESS, IKStatus.UNREACHABLE, IKStatus.OUT_OF_LIMITS, IKStatus.INVALID_INPUT]


@dataclass
class IKResult:
    """Result of one IK query. ``solutions`` has shape (k, 6), nearest to the reference first."""

    status: IKStatus
    reason: str
    solutions: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, N_JOINTS)))
    singular: bool = False
    singularities: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.status is IKStatus.SUCCESS

    @property
    def best(self) -> NDArray[np.float64]:
        if not self.ok:
            raise InputError(f"IK has no solution: {self.status.value}: {self.reason}")
        return self.solutions[0]

    def as_dict(self) -> dict[str, object]:
        return {
            "status": self.status.value,
            "reason": self.reason,
            "solutions": self.solutions.tolist(),
            "singular": self.singular,
            "singularities": list(self.singularities),
        }


@dataclass
class BatchIKResult:
    """Vectorized result: ``solutions`` (N, 8, 6) NaN-padded, sorted by distance to the reference."""

    solutions: NDArray[np.float64]
    count: NDArray[np.int64]
    status_code: NDArray[np.int64]
    singular: NDArray[np.bool_]
    singular_kind: NDArray[np.int64]  # bit 1 wrist, bit 2 shoulder, bit 4 elbow

    def __len__(self) -> int:
        return int(self.count.size)

    def status(self, i: int) -> IKStatus:
        return _STATUS_CODES[int(self.status_code[i])]

    def result(self, i: int) -> IKResult:
        code = _STATUS_CODES[int(self.status_code[i])]
        kinds = [n for b, n in ((1, "wrist"), (2, "shoulder"), (4, "elbow")) if self.singular_kind[i] & b]
        reason = {
            IKStatus.SUCCESS: f"{int(self.count[i])} solution(s) within limits",
            IKStatus.UNREACHABLE: "the wrist point is beyond the arm's reach",
            IKStatus.OUT_OF_LIMITS: "the pose is reachable but no solution lies within the joint limits",
            IKStatus.INVALID_INPUT: "target contains NaN or inf",
        }[code]
        return IKResult(code, reason, self.solutions[i, : self.count[i]].copy(), bool(self.singular[i]), kinds)


def check_pose(X: ArrayLike, name: str = "X_BT") -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Validate pose(s) of shape (..., 4, 4). Returns (poses, finite-mask).

    Wrong shapes or a non-orthonormal rotation raise :class:`InputError`; NaN/inf poses are
    reported through the mask (they become ``invalid_input`` results, not exceptions).
    """
    X = np.asarray(X, dtype=float)
    if X.shape[-2:] != (4, 4):
        raise InputError(f"{name} must have shape (4, 4) or (N, 4, 4), got {X.shape}")
    finite = np.all(np.isfinite(X), axis=(-2, -1))
    R = np.where(finite[..., None, None], X, np.eye(4))[..., :3, :3]
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    det = np.linalg.det(R)
    bad = (err > ORTHO_TOL) | (np.abs(det - 1.0) > ORTHO_TOL)
    if np.any(bad):
        idx = np.argwhere(np.atleast_1d(bad))[0]
        where = "" if X.ndim == 2 else f" (pose {idx.tolist()})"
        raise InputError(
            f"{name}{where}: rotation is not orthonormal with det +1 "
            f"(|R^T R - I| = {np.atleast_1d(err)[tuple(idx)]:.2e}, det = {np.atleast_1d(det)[tuple(idx)]:.6f})"
        )
    bottom = np.where(finite[..., None], X[..., 3, :], [0, 0, 0, 1.0])
    if np.any(np.abs(bottom - [0, 0, 0, 1.0]) > 1e-12):
        raise InputError(f"{name}: bottom row of a homogeneous transform must be [0, 0, 0, 1]")
    return X, finite


def _nearest_family_member(k: NDArray, r4: NDArray, r6: NDArray, sign: NDArray) -> tuple[NDArray, NDArray]:
    """Split theta4 (-/+) theta6 = k: the member nearest (r4, r6).

    ``sign = -1``: theta4 - theta6 = k;  ``sign = +1``: theta4 + theta6 = k.
    """
    target = r4 + sign * r6  # the combination at the reference
    kk = k + 2 * math.pi * np.round((target - k) / (2 * math.pi))
    # minimise (t4 - r4)^2 + (t6 - r6)^2 subject to t4 + sign t6 = kk
    t4 = r4 - (target - kk) / 2.0
    t6 = sign * (kk - t4)
    return t4, t6


def ik_batch(
    params: DHParameters,
    X_BT: ArrayLike,
    q_near: ArrayLike | None = None,
) -> BatchIKResult:
    """All closed-form solutions for N target tool poses (N, 4, 4) at once."""
    if not params.is_nominal_structure:
        raise ModelError(
            f"model {params.name!r} does not have the nominal spherical-wrist structure; "
            "use the numeric IK (kejia_arm.system.numeric_ik) for it"
        )
    X, finite = check_pose(X_BT)
    if X.ndim == 2:
        X = X[None]
        finite = finite[None]
    n = X.shape[0]
    if q_near is None:
        ref = np.broadcast_to(HOME_Q, (n, N_JOINTS))
    else:
        ref = np.asarray(q_near, dtype=float)
        if ref.shape[-1:] != (N_JOINTS,) or not np.all(np.isfinite(ref)):
            raise InputError(f"reference configuration must be finite with shape (6,) or (N, 6), got {ref.shape}")
        ref = np.broadcast_to(ref, (n, N_JOINTS))
    Xs = np.where(finite[:, None, None], X, np.eye(4))

    d1, a2, d4 = params.d[0], params.a[2], params.d[3]
    X06 = np.linalg.inv(params.base) @ Xs @ np.linalg.inv(params.tool)
    R06 = X06[:, :3, :3]
    px, py, pz = X06[:, 0, 3], X06[:, 1, 3], X06[:, 2, 3]
    rho = np.hypot(px, py)
    Zc = pz - d1

    # ---- theta1 (2 branches) -> shape (n, 2)
    shoulder_deg = rho < DEGENERATE_TOL
    t1a = np.where(shoulder_deg, ref[:, 0], np.arctan2(py, px))
    t1 = np.stack([t1a, t1a + math.pi], axis=1)
    Xr = np.stack([rho, -rho], axis=1)

    # ---- theta3 (2 branches)
    s3 = (a2 * a2 + d4 * d4 - rho * rho - Zc * Zc) / (2.0 * a2 * d4)
    reach_excess = np.abs(s3) - 1.0
    # convert the excess in s3 to metres of excess distance (approx.): d(r^2) = 2 a2 d4 ds3
    dist = np.sqrt(rho * rho + Zc * Zc)
    excess_m = np.where(dist > 0, np.abs(2 * a2 * d4) * np.maximum(reach_excess, 0) / (2 * np.maximum(dist, 1e-12)), 0)
    unreachable = (reach_excess > 0) & (excess_m > REACH_TOL)
    s3 = np.clip(s3, -1.0, 1.0)
    c3m = np.sqrt(np.maximum(0.0, 1.0 - s3 * s3))
    elbow_sing = c3m < SINGULAR_TOL
    c3 = np.stack([c3m, -c3m], axis=1)  # (n, 2)
    t3 = np.arctan2(s3[:, None], c3)

    # ---- theta2 for each (i1, i3): shape (n, 2, 2)
    u = a2 - d4 * s3[:, None]  # (n,1)
    v = d4 * c3  # (n,2)
    uu = (u * u + v * v)[:, None, :]  # (n,1,2)
    Xb = Xr[:, :, None]  # (n,2,1)
    Zb = Zc[:, None, None]
    ub = u[:, None, :]
    vb = v[:, None, :]
    c2 = (ub * Xb - vb * Zb) / np.where(uu > 0, uu, 1.0)
    s2 = (-ub * Zb - vb * Xb) / np.where(uu > 0, uu, 1.0)
    t2 = np.where(uu > DEGENERATE_TOL**2, np.arctan2(s2, c2), ref[:, 1, None, None])

    # ---- arm solutions (n, 4, 3), order b = 2*i1 + i3
    arm = np.empty((n, 2, 2, 3))
    arm[..., 0] = t1[:, :, None]
    arm[..., 1] = t2
    arm[..., 2] = t3[:, None, :]
    arm = arm.reshape(n, 4, 3)

    # R_03 for each arm solution: RotZ(t1) RotX(-90) RotZ(t2) RotZ(t3) = RotZ(t1) RotX(-90) RotZ(t2 + t3)
    c1, sn1 = np.cos(arm[..., 0]), np.sin(arm[..., 0])
    t23 = arm[..., 1] + arm[..., 2]
    c23, s23 = np.cos(t23), np.sin(t23)
    # RotX(-90) RotZ(t23) = [[c23, -s23, 0], [0, 0, 1], [-s23, -c23, 0]]
    R03 = np.empty((n, 4, 3, 3))
    R03[..., 0, 0] = c1 * c23
    R03[..., 0, 1] = -c1 * s23
    R03[..., 0, 2] = -sn1
    R03[..., 1, 0] = sn1 * c23
    R03[..., 1, 1] = -sn1 * s23
    R03[..., 1, 2] = c1
    R03[..., 2, 0] = -s23
    R03[..., 2, 1] = -c23
    R03[..., 2, 2] = 0.0
    R36 = np.swapaxes(R03, -1, -2) @ R06[:, None]  # (n,4,3,3)
    z1, z2, z3 = R36[..., 0, 2], R36[..., 1, 2], R36[..., 2, 2]
    x2, y2 = R36[..., 1, 0], R36[..., 1, 1]
    s5m = np.hypot(z1, z3)
    c5 = np.clip(-z2, -1.0, 1.0)
    wrist_sing = s5m < SINGULAR_TOL
    wrist_deg = s5m < DEGENERATE_TOL

    sol = np.empty((n, 4, 2, N_JOINTS))
    sol[..., :3] = arm[:, :, None, :]
    for k, sg in enumerate((1.0, -1.0)):
        s5 = sg * s5m
        safe = np.where(wrist_deg, 1.0, s5)
        t4 = np.arctan2(z3 / safe, -z1 / safe)
        t6 = np.arctan2(y2 / safe, -x2 / safe)
        t5 = np.arctan2(s5, c5)
        if np.any(wrist_deg):
            r4 = np.broadcast_to(ref[:, 3, None], t4.shape)
            r6 = np.broadcast_to(ref[:, 5, None], t4.shape)
            x0, x1 = R36[..., 0, 0], R36[..., 0, 1]
            # c5 = +1: theta4 - theta6 = atan2(R01, R00);  c5 = -1: theta4 + theta6 = atan2(R01, -R00)
            plus = c5 >= 0
            kk = np.where(plus, np.arctan2(x1, x0), np.arctan2(x1, -x0))
            f4, f6 = _nearest_family_member(kk, r4, r6, np.where(plus, -1.0, 1.0))
            t4 = np.where(wrist_deg, f4, t4)
            t6 = np.where(wrist_deg, f6, t6)
            t5 = np.where(wrist_deg, np.where(plus, 0.0, math.pi), t5)
        sol[:, :, k, 3] = t4
        sol[:, :, k, 4] = t5
        sol[:, :, k, 5] = t6
    sol = sol.reshape(n, 8, N_JOINTS)

    # ---- wrap into limits, verify by FK, dedupe, sort
    # (without limits: each angle within pi of the reference)
    wrapped, in_lim = params.limits.wrap(sol, near=ref[:, None])
    wrapped_free, _ = params.limits.without_limits().wrap(sol)
    X_chk = fk(params, wrapped_free.reshape(-1, N_JOINTS)).reshape(n, 8, 4, 4)
    err = np.abs(X_chk - Xs[:, None]).max(axis=(-2, -1))
    reproduces = (err < VERIFY_TOL) & finite[:, None] & ~unreachable[:, None]
    valid = reproduces & in_lim
    # dedupe: branches collapse at singularities
    for b in range(1, 8):
        same = np.zeros(n, dtype=bool)
        for c in range(b):
            close = np.abs(wrapped[:, b] - wrapped[:, c]).max(axis=-1) < DEDUPE_TOL
            same |= close & valid[:, c]
        valid[:, b] &= ~same
    dist2 = np.where(valid, ((wrapped - ref[:, None]) ** 2).sum(axis=-1), np.inf)
    order = np.argsort(dist2, axis=1, kind="stable")
    sorted_sol = np.take_along_axis(wrapped, order[..., None], axis=1)
    count = valid.sum(axis=1)
    sorted_sol[np.arange(8)[None, :] >= count[:, None]] = np.nan

    any_reproduce = reproduces.any(axis=1)
    status = np.where(
        ~finite,
        3,
        np.where(unreachable | ~any_reproduce, 1, np.where(count > 0, 0, 2)),
    ).astype(np.int64)
    # a singularity counts only for solutions that are returned
    wrist_any = (np.repeat(wrist_sing, 2, axis=1) & valid).any(axis=1)
    elbow_any = elbow_sing & (count > 0)
    shoulder_any = (rho < SINGULAR_TOL) & (count > 0)
    kind = wrist_any * 1 + shoulder_any * 2 + elbow_any * 4
    return BatchIKResult(sorted_sol, count.astype(np.int64), status, kind > 0, kind.astype(np.int64))


def ik(params: DHParameters, X_BT: ArrayLike, q_near: ArrayLike | None = None) -> IKResult:
    """All closed-form IK solutions of one target pose, nearest to ``q_near`` first.

    Never raises for an unreachable, out-of-limits or NaN target: those come back as
    a result with a status and reason. Raises :class:`InputError` for a malformed pose
    (wrong shape, non-orthonormal rotation).
    """
    X = np.asarray(X_BT, dtype=float)
    if X.shape != (4, 4):
        raise InputError(f"X_BT must be a 4x4 matrix, got shape {X.shape}")
    if q_near is not None:
        q_near = np.asarray(q_near, dtype=float)
        if q_near.shape != (N_JOINTS,):
            raise InputError(f"q_near must have 6 values, got shape {q_near.shape}")
    res = ik_batch(params, X[None], None if q_near is None else q_near[None]).result(0)
    if res.status is IKStatus.OUT_OF_LIMITS:
        free = ik_batch(params.without_limits(), X[None], None if q_near is None else q_near[None]).result(0)
        if free.ok:
            viol = params.limits.violations(free.solutions[0])
            res.reason += "; nearest unlimited solution: " + "; ".join(viol)
    return res

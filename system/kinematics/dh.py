"""Modified (Craig) Denavit-Hartenberg model of the arm, and vectorized forward kinematics.

Link transform (seed eq. 3.3/3.5, plus an optional Hayati tilt ``beta`` for chapter 4)::

    T(i-1 -> i) = RotX(alpha[i-1]) . TransX(a[i-1]) . RotY(beta[i]) . RotZ(theta[i]) . TransZ(d[i])
    theta[i]    = q[i] + theta_offset[i]

``X_BT = X_B0 . T01 . ... . T56 . X_6T``: ``base`` is the pose of D-H frame 0 in the
mount (base) frame B, ``tool`` the pose of the tool frame T in frame 6.

Parameter sets
--------------
* :func:`nominal` - the project's nominal arm (``../shared/MODEL.md``): a true spherical
  wrist; axes 4, 5, 6 meet at the wrist point and the tool point lies ``L4`` from it
  along axis 6, on the ``-z6`` side. The tool frame is ``X_6T = RotX(pi) . TransZ(L4)``,
  so its ``+z_T`` (the approach direction, out of the gripper) is ``-z6``.

  Why ``-z6``: under Table 3.1's ranges (theta5 in [60, 120] deg) and with the arm
  hanging below its mount (d1 = -L1), axis 6 points upward or sideways in every
  in-limit configuration (in 200,000 samples the z-component of z6 never went below
  -0.49). A gripper on ``+z6`` could then approach only from the side or from below;
  on ``-z6`` it approaches from the side, tilted down, and straight down (about 11 %
  of in-limit configurations point within 25 deg of vertical), which a table pick needs.
* :func:`seed_literal` - Table 3.1 row 6 exactly as printed (``a5 = -L4`` along ``x5``),
  with the tool frame at frame 6. Axis 6 then misses the wrist point by ``L4``; the arm
  has no decoupled closed-form IK and is solved numerically.
* :meth:`DHParameters.perturbed` - any parameter errors added (chapter 4).

Table 3.1's "initial angle" column (0, 90, -90, 180, 90, 0 deg) is read as the arm's
*home pose*, not as joint offsets: the ranges in the same table are ranges of the same
``theta`` that enters eq. 3.5's matrices, and every home value lies in (or, for theta3,
on the open end of) its range. So ``theta_offset`` is zero in the nominal model and
:data:`HOME_Q` is a named configuration. theta3 = -90 deg is the folded elbow, which the
seed's range excludes; the project's home uses -95 deg.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError, ModelError, shown
from kejia_arm.system.kinematics import _kinematics
from kejia_arm.system.kinematics.joint_limits import JointLimits

N_JOINTS = 6
DEG = math.pi / 180.0

#: Link lengths (m): L1 mount to joint 1, L2 joint 2 to joint 3, L3 joint 3 to the
#: wrist point, L4 wrist point to the tool point (MODEL.md's suggested defaults).
L1, L2, L3, L4 = 0.30, 0.25, 0.25, 0.10

#: Table 3.1 ranges; ``True`` marks an open end.
SEED_LOWER = np.array([-90.0, 0.0, -180.0, 90.0, 60.0, -30.0]) * DEG
SEED_UPPER = np.array([90.0, 90.0, -90.0, 270.0, 120.0, 30.0]) * DEG
SEED_LOWER_OPEN = (False, False, False, True, False, False)
SEED_UPPER_OPEN = (False, False, True, False, False, False)

#: Home pose (Table 3.1's "initial angle" column, theta3 moved off the open end).
HOME_Q = np.array([0.0, 90.0, -95.0, 180.0, 90.0, 0.0]) * DEG


def seed_limits() -> JointLimits:
    return JointLimits(SEED_LOWER.copy(), SEED_UPPER.copy(), SEED_LOWER_OPEN, SEED_UPPER_OPEN)


def _as6(name: str, v: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size != N_JOINTS:
        raise ModelError(f"D-H parameter '{name}' needs {N_JOINTS} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"D-H parameter '{name}' has non-finite values: {a.tolist()}")
    return a


def _as_pose(name: str, X: ArrayLike) -> NDArray[np.float64]:
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ModelError(f"'{name}' must be a finite 4x4 homogeneous transform")
    R = X[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or abs(np.linalg.det(R) - 1.0) > 1e-9:
        raise ModelError(f"'{name}' rotation is not orthonormal with det +1")
    if np.abs(X[3] - [0, 0, 0, 1]).max() > 0:
        raise ModelError(f"'{name}' bottom row must be [0, 0, 0, 1]")
    return X


def rot_x(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(b: float) -> NDArray[np.float64]:
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(t: float) -> NDArray[np.float64]:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


@dataclass(frozen=True)
class DHParameters:
    """A modified-D-H parameter set (angles in rad, lengths in m), index i-1 = joint i."""

    alpha: NDArray[np.float64]  # alpha[i-1]
    a: NDArray[np.float64]  # a[i-1]
    d: NDArray[np.float64]  # d[i]
    theta_offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(N_JOINTS))
    beta: NDArray[np.float64] = field(default_factory=lambda: np.zeros(N_JOINTS))
    base: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    tool: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    limits: JointLimits = field(default_factory=seed_limits)
    name: str = "custom"

    def __post_init__(self) -> None:
        for f in ("alpha", "a", "d", "theta_offset", "beta"):
            object.__setattr__(self, f, _as6(f, getattr(self, f)))
        object.__setattr__(self, "base", _as_pose("base", self.base))
        object.__setattr__(self, "tool", _as_pose("tool", self.tool))
        if self.limits.n != N_JOINTS:
            raise ModelError(f"joint limits must have {N_JOINTS} joints")
        # Constant part of each link transform: RotX(alpha) TransX(a) RotY(beta).
        C = np.empty((N_JOINTS, 4, 4))
        for i in range(N_JOINTS):
            C[i] = rot_x(self.alpha[i]) @ trans(x=self.a[i]) @ rot_y(self.beta[i])
        object.__setattr__(self, "_C", C)
        # The same constants packed for the compiled kinematics (system/kinematics/_kinematics.c): rows
        # 0..2 of the base, of each C[i] and of the tool, then d and theta_offset.
        pack = np.concatenate(
            [self.base[:3].ravel(), C[:, :3, :].ravel(), self.d, self.theta_offset, self.tool[:3].ravel()]
        )
        object.__setattr__(self, "_fk_pack", pack)

    # ------------------------------------------------------------------ variants
    def with_limits(self, limits: JointLimits) -> DHParameters:
        return replace(self, limits=limits)

    def without_limits(self) -> DHParameters:
        return replace(self, limits=self.limits.without_limits())

    def perturbed(
        self,
        *,
        d_alpha: ArrayLike = 0.0,
        d_a: ArrayLike = 0.0,
        d_d: ArrayLike = 0.0,
        d_theta: ArrayLike = 0.0,
        d_beta: ArrayLike = 0.0,
        name: str | None = None,
    ) -> DHParameters:
        """A copy with parameter errors added (each a scalar or 6 values)."""

        def add(base: NDArray[np.float64], delta: ArrayLike) -> NDArray[np.float64]:
            return base + np.broadcast_to(np.asarray(delta, dtype=float), (N_JOINTS,))

        return replace(
            self,
            alpha=add(self.alpha, d_alpha),
            a=add(self.a, d_a),
            d=add(self.d, d_d),
            theta_offset=add(self.theta_offset, d_theta),
            beta=add(self.beta, d_beta),
            name=name or f"{self.name}+perturbed",
        )

    def as_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "alpha": self.alpha.tolist(),
            "a": self.a.tolist(),
            "d": self.d.tolist(),
            "theta_offset": self.theta_offset.tolist(),
            "beta": self.beta.tolist(),
            "base": self.base.tolist(),
            "tool": self.tool.tolist(),
        }

    @staticmethod
    def from_dict(data: dict[str, object], limits: JointLimits | None = None) -> DHParameters:
        try:
            return DHParameters(
                alpha=data["alpha"],  # type: ignore[arg-type]
                a=data["a"],  # type: ignore[arg-type]
                d=data["d"],  # type: ignore[arg-type]
                theta_offset=data.get("theta_offset", np.zeros(N_JOINTS)),  # type: ignore[arg-type]
                beta=data.get("beta", np.zeros(N_JOINTS)),  # type: ignore[arg-type]
                base=data.get("base", np.eye(4)),  # type: ignore[arg-type]
                tool=data.get("tool", np.eye(4)),  # type: ignore[arg-type]
                limits=limits or seed_limits(),
                name=str(data.get("name", "custom")),
            )
        except KeyError as e:
            raise ModelError(f"D-H parameter set lacks field {e.args[0]!r}") from None

    @property
    def is_nominal_structure(self) -> bool:
        """True if the closed-form (wrist-decoupled) IK applies to this parameter set.

        That needs the nominal structure exactly: the alpha pattern (0, -90, 0, -90, -90, -90) deg,
        a = (0, 0, a2, 0, 0, 0), d = (d1, 0, 0, d4, 0, 0), no beta and no joint offsets.
        Any base and tool transform is allowed: with a spherical wrist the wrist point
        follows from the target pose whatever the tool offset is.
        """
        alpha_ok = np.array_equal(self.alpha, _NOMINAL_ALPHA)  # exactly (what allclose with no tolerance asked)
        a_ok = self.a[0] == 0 and self.a[1] == 0 and np.all(self.a[3:] == 0)
        d_ok = self.d[1] == 0 and self.d[2] == 0 and self.d[4] == 0 and self.d[5] == 0
        return bool(
            alpha_ok
            and a_ok
            and d_ok
            and self.a[2] != 0
            and self.d[3] != 0
            and not np.any(self.beta)
            and not np.any(self.theta_offset)
        )


_NOMINAL_ALPHA = np.array([0, -90, 0, -90, -90, -90]) * DEG


def nominal(limits: JointLimits | None = None) -> DHParameters:
    """The project's nominal arm: spherical wrist, tool point L4 along +z6."""
    return DHParameters(
        alpha=np.array([0.0, -90.0, 0.0, -90.0, -90.0, -90.0]) * DEG,
        a=np.array([0.0, 0.0, L2, 0.0, 0.0, 0.0]),
        d=np.array([-L1, 0.0, 0.0, -L3, 0.0, 0.0]),
        tool=rot_x(math.pi) @ trans(z=L4),
        limits=limits or seed_limits(),
        name="nominal",
    )


def seed_literal(limits: JointLimits | None = None) -> DHParameters:
    """Table 3.1 exactly as printed after eq. 3.5: ``a5 = -L4`` along x5, tool = frame 6."""
    return DHParameters(
        alpha=np.array([0.0, -90.0, 0.0, -90.0, -90.0, -90.0]) * DEG,
        a=np.array([0.0, 0.0, L2, 0.0, 0.0, -L4]),
        d=np.array([-L1, 0.0, 0.0, -L3, 0.0, 0.0]),
        limits=limits or seed_limits(),
        name="seed",
    )


MODELS = {"nominal": nominal, "seed": seed_literal}


def model_by_name(name: str) -> DHParameters:
    """A built-in model (``nominal``, ``seed``) or a parameter file (``*.json``/``*.yaml``/``*.yml``,
    e.g. a calibrated arm written by ``kejia-arm errors calibrate --out FILE``)."""
    if name in MODELS:
        return MODELS[name]()
    from kejia_arm.system.model.parameter_file import is_parameter_file_name, load_parameter_file

    if is_parameter_file_name(name):
        return load_parameter_file(name)
    raise InputError(f"unknown model {shown(name)}; choose one of {sorted(MODELS)} or a parameter file (.json/.yaml)")


# ---------------------------------------------------------------------- FK
def check_q(q: ArrayLike) -> NDArray[np.float64]:
    """Joint configuration(s) of shape (..., 6) as floats; InputError on a wrong shape, NaN or inf."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (N_JOINTS,):
        raise InputError(f"joint configuration must have shape (..., {N_JOINTS}), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError("joint configuration contains NaN or inf")
    return q


def _apply_joint(M: NDArray[np.float64], theta: NDArray[np.float64], d: float) -> NDArray[np.float64]:
    """M . RotZ(theta) . TransZ(d) for a batch M (N, 4, 4) and angles (N,)."""
    c = np.cos(theta)[:, None]
    s = np.sin(theta)[:, None]
    m0, m1, m2, m3 = M[:, :, 0], M[:, :, 1], M[:, :, 2], M[:, :, 3]
    out = np.empty_like(M)
    out[:, :, 0] = c * m0 + s * m1
    out[:, :, 1] = c * m1 - s * m0
    out[:, :, 2] = m2
    out[:, :, 3] = m3 + d * m2
    return out


def _check_shape(q: ArrayLike) -> NDArray[np.float64]:
    """q as a C-contiguous float64 array of shape (..., 6) (finiteness is checked by the caller)."""
    if type(q) is not np.ndarray or q.dtype != np.float64:  # a float64 array (the usual case) is not copied
        q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (N_JOINTS,):
        raise InputError(f"joint configuration must have shape (..., {N_JOINTS}), got {q.shape}")
    return q if q.flags.c_contiguous else np.ascontiguousarray(q)


_NOT_FINITE = "joint configuration contains NaN or inf"

#: Threads of the compiled batch FK (and of the batch IK); a batch is split only when each
#: thread gets at least a few thousand rows.
FK_THREADS = max(1, min(4, os.cpu_count() or 1))


def fk_frames(params: DHParameters, q: ArrayLike) -> NDArray[np.float64]:
    """Poses in the base frame B of D-H frames 1..6 and the tool frame.

    ``q`` has shape (..., 6); the result has shape (..., 7, 4, 4): index 0..5 are
    frames 1..6 (``X_B1`` ... ``X_B6``), index 6 is the tool frame ``X_BT``.
    Computed by the compiled kinematics (:mod:`kejia_arm.system.kinematics.fastkin`);
    :func:`fk_frames_numpy` is the numpy reference it is tested against.
    """
    q = _check_shape(q)
    out = np.empty(q.shape[:-1] + (N_JOINTS + 1, 4, 4))
    if _kinematics.fk_frames(params._fk_pack, q, out, FK_THREADS):  # type: ignore[attr-defined]
        raise InputError(_NOT_FINITE)
    return out


def fk(params: DHParameters, q: ArrayLike) -> NDArray[np.float64]:
    """Tool pose ``X_BT`` for q of shape (..., 6) -> (..., 4, 4).

    Compiled (GIL released, large batches split over :data:`FK_THREADS` threads);
    :func:`fk_numpy` is the numpy reference it is tested against.
    """
    q = _check_shape(q)
    out = np.empty(q.shape[:-1] + (4, 4))
    if _kinematics.fk(params._fk_pack, q, out, FK_THREADS):  # type: ignore[attr-defined]
        raise InputError(_NOT_FINITE)
    return out


# ---------------------------------------------------------------------- numpy reference
def fk_frames_numpy(params: DHParameters, q: ArrayLike) -> NDArray[np.float64]:
    """:func:`fk_frames` in numpy (the reference of the compiled path)."""
    q = check_q(q)
    lead = q.shape[:-1]
    qf = q.reshape(-1, N_JOINTS)
    n = qf.shape[0]
    theta = qf + params.theta_offset
    out = np.empty((n, N_JOINTS + 1, 4, 4))
    M = np.broadcast_to(params.base, (n, 4, 4))
    C = params._C  # type: ignore[attr-defined]
    for i in range(N_JOINTS):
        M = _apply_joint(M @ C[i], theta[:, i], params.d[i])
        out[:, i] = M
    out[:, N_JOINTS] = M @ params.tool
    return out.reshape(*lead, N_JOINTS + 1, 4, 4)


#: The numpy reference evaluates large FK batches in chunks of this many rows (cache-sized),
#: spread over up to FK_THREADS threads (numpy's inner loops release the GIL).
FK_CHUNK = 4096
_FK_POOL: ThreadPoolExecutor | None = None


def _fk_rows(params: DHParameters, qf: NDArray[np.float64]) -> NDArray[np.float64]:
    n = qf.shape[0]
    theta = qf + params.theta_offset
    M = np.broadcast_to(params.base, (n, 4, 4))
    C = params._C  # type: ignore[attr-defined]
    for i in range(N_JOINTS):
        # M . C[i] as one (4n x 4) . (4 x 4) product: faster than n stacked 4x4 products
        MC = np.ascontiguousarray(M).reshape(-1, 4) @ C[i]
        M = _apply_joint(MC.reshape(n, 4, 4), theta[:, i], params.d[i])
    return (M.reshape(-1, 4) @ params.tool).reshape(n, 4, 4)


def fk_numpy(params: DHParameters, q: ArrayLike) -> NDArray[np.float64]:
    """:func:`fk` in numpy (the reference of the compiled path)."""
    global _FK_POOL
    q = check_q(q)
    lead = q.shape[:-1]
    qf = q.reshape(-1, N_JOINTS)
    n = qf.shape[0]
    if n <= FK_CHUNK:
        return _fk_rows(params, qf).reshape(*lead, 4, 4)
    out = np.empty((n, 4, 4))

    def work(a: int) -> None:
        out[a : a + FK_CHUNK] = _fk_rows(params, qf[a : a + FK_CHUNK])

    if FK_THREADS > 1:
        if _FK_POOL is None:
            _FK_POOL = ThreadPoolExecutor(max_workers=FK_THREADS, thread_name_prefix="fk")
        list(_FK_POOL.map(work, range(0, n, FK_CHUNK)))
    else:
        for a in range(0, n, FK_CHUNK):
            work(a)
    return out.reshape(*lead, 4, 4)


def link_transform(params: DHParameters, i: int, q_i: float) -> NDArray[np.float64]:
    """The single link transform T(i-1 -> i) for joint index i (0-based)."""
    th = q_i + params.theta_offset[i]
    return params._C[i] @ rot_z(th) @ trans(z=params.d[i])  # type: ignore[attr-defined]

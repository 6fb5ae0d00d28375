"""Fast forward kinematics and tool Jacobian of one configuration (or a batch), compiled.

The same quantities as :func:`kejia_arm.system.dh.fk`, :func:`kejia_arm.system.dh.fk_frames`
and :func:`kejia_arm.system.jacobian.geometric_jacobian`, for any
:class:`~kejia_arm.system.dh.DHParameters` (modified D-H with the Hayati ``beta``, joint
offsets, base and tool transforms), computed by the C extension
:mod:`kejia_arm.system._kinematics` at a few microseconds per call instead of hundreds
through numpy. The parameter block the C code reads is packed once, when the (frozen)
parameter object is created (``params._fk_pack``).

Conventions (identical to the Python modules):

* ``fk_tool`` -> ``X_BT``, the tool pose in the base frame B, (4, 4);
* ``fk_frames`` -> (7, 4, 4): D-H frames 1..6 in B, then the tool frame;
* ``fk_jacobian`` -> ``(X_BT, J)`` with ``J`` (6, 6) the geometric Jacobian of the tool frame
  T in B, rows ``[omega; v]`` (v = velocity of T's origin), column j for joint j + 1.

Every function also takes a batch ``q`` of shape (..., 6) (results (..., 4, 4) etc.).
A wrong shape or a NaN/inf in ``q`` raises :class:`~kejia_arm.errors.InputError` (a
``ValueError``), as :func:`kejia_arm.system.dh.check_q` does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError
from kejia_arm.system import _kinematics
from kejia_arm.system.dh import FK_THREADS, N_JOINTS, DHParameters

_SHAPE1 = (N_JOINTS,)
_NOT_FINITE = "joint configuration contains NaN or inf"


def _q(q: ArrayLike) -> NDArray[np.float64]:
    if type(q) is not np.ndarray or q.dtype != np.float64:
        q = np.asarray(q, dtype=float)
    if q.shape[-1:] != _SHAPE1:
        raise InputError(f"joint configuration must have shape (..., {N_JOINTS}), got {q.shape}")
    return q if q.flags.c_contiguous else np.ascontiguousarray(q)


def fk_tool(params: DHParameters, q: ArrayLike) -> NDArray[np.float64]:
    """Tool pose ``X_BT`` (4, 4) of ``q`` (6,) (rad); (..., 4, 4) for q of shape (..., 6)."""
    q = _q(q)
    out = np.empty(q.shape[:-1] + (4, 4))
    if _kinematics.fk(params._fk_pack, q, out, FK_THREADS):  # type: ignore[attr-defined]
        raise InputError(_NOT_FINITE)
    return out


def fk_frames(params: DHParameters, q: ArrayLike) -> NDArray[np.float64]:
    """D-H frames 1..6 and the tool frame in B, (7, 4, 4) for q (6,); (..., 7, 4, 4) for a batch."""
    q = _q(q)
    out = np.empty(q.shape[:-1] + (N_JOINTS + 1, 4, 4))
    if _kinematics.fk_frames(params._fk_pack, q, out, FK_THREADS):  # type: ignore[attr-defined]
        raise InputError(_NOT_FINITE)
    return out


def fk_jacobian(params: DHParameters, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(X_BT (4, 4), J (6, 6))``: the tool pose and the tool-frame geometric Jacobian in B,
    rows ``[omega; v]`` (the convention of :func:`kejia_arm.system.jacobian.geometric_jacobian`).
    For q of shape (..., 6): ((..., 4, 4), (..., 6, 6))."""
    q = _q(q)
    lead = q.shape[:-1]
    X = np.empty(lead + (4, 4))
    J = np.empty(lead + (6, N_JOINTS))
    if _kinematics.fk_jacobian(params._fk_pack, q, X, J, FK_THREADS):  # type: ignore[attr-defined]
        raise InputError(_NOT_FINITE)
    return X, J


def jacobian(params: DHParameters, q: ArrayLike) -> NDArray[np.float64]:
    """The geometric Jacobian alone (see :func:`fk_jacobian`)."""
    return fk_jacobian(params, q)[1]


def compiled_module_path() -> str:
    """File of the compiled extension in use (the tests check it is a built extension)."""
    return str(_kinematics.__file__)

"""A joint trajectory sampled for the CAN master's pre-flight check (:mod:`kejia_arm.control.can.preflight`).

The master takes plain arrays; this turns a Drake trajectory (a ``PiecewisePolynomial`` or anything with
``value``, ``EvalDerivative``, ``start_time`` and ``end_time``) into them: positions and velocities every
``dt`` (and at the end), and the torques the inverse dynamics asks to follow it, M(q) a + C(q, v) v + g(q)
plus the joints' viscous friction, from the compiled Newton-Euler of the scenario's URDF (the model the
controller's feed-forward uses). The feedback that corrects tracking errors comes on top of these in a run
and is not predicted here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kejia_arm.control.can.preflight import TrajectorySamples
from kejia_arm.errors import InputError

#: the finest sampling asked for (s); a trajectory is never sampled coarser than the SYNC period it is sent at
DEFAULT_DT = 1e-3


def preflight_samples(
    traj: Any, *, urdf: Any = None, dt: float = DEFAULT_DT, torques: bool = True, payload_kg: float = 0.0
) -> TrajectorySamples:
    """``traj`` sampled every ``dt`` s from its start to its end (both included); with ``torques`` the
    inverse-dynamics torques of ``urdf`` (default the nominal arm's) at each sample."""
    if not (np.isfinite(dt) and 1e-5 <= dt <= 1.0):
        raise InputError(f"pre-flight sampling step must be in [1e-5, 1] s, got {dt}")
    t0, t1 = float(traj.start_time()), float(traj.end_time())
    n = max(2, int(np.ceil((t1 - t0) / dt)) + 1)
    t = np.linspace(t0, t1, n)
    q = np.array([np.asarray(traj.value(ti)).reshape(-1)[:6] for ti in t])
    v = np.array([np.asarray(traj.EvalDerivative(ti, 1)).reshape(-1)[:6] for ti in t])
    tau = None
    if torques:
        from kejia_arm.system.dynamics.drake_dynamics import packed_dynamics

        a = np.array([np.asarray(traj.EvalDerivative(ti, 2)).reshape(-1)[:6] for ti in t])
        kw = {} if urdf is None else {"urdf": urdf}
        dyn = packed_dynamics(payload_kg, **kw)
        tau = np.asarray(dyn.inverse_dynamics_batch(q, v, a), dtype=float)
    return TrajectorySamples.of(t - t0, q, v, tau)

"""Robust nonlinear least squares for several starts at once: soft-L1 Levenberg-Marquardt.

:func:`soft_l1_levenberg_marquardt` minimises, for each row ``x`` of a batch of starts, the
robust cost ``sum f^2 (sqrt(1 + (r_i(x) / f)^2) - 1)`` (the soft-L1 loss at scale ``f``: quadratic
for residuals much smaller than ``f``, linear beyond; the cost ``scipy.optimize.least_squares``
calls ``loss="soft_l1"``). The residual function is called on a whole batch of parameter
vectors, ``(S, k) -> (S, N)``, so every start, and every column of their forward-difference
Jacobians, is one vectorised call: the pose fit's starts are a dozen small problems, where a
solver run per start spends its time in per-call overhead.

Each iteration is a Gauss-Newton step on the iteratively reweighted problem (weights
``1 / sqrt(1 + (r / f)^2)``, the loss's derivative; the stationary points are the robust
cost's), damped Marquardt-style (``lambda * diag(J^T W J)``). A step that lowers a start's cost
is taken and its damping decreased; one that does not is refused and its damping raised. A start
stops when its step moves every parameter by at most ``xtol`` relatively (to max(|x|, ``x_scale``)),
or a taken step lowers its cost by at most ``ftol`` relatively (``scipy.optimize.least_squares``'s
defaults and meanings of the two tolerances).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

BatchResiduals = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def soft_l1_cost(r: NDArray[np.float64], f_scale: float) -> NDArray[np.float64]:
    """The robust cost of each row of residuals ``r`` (S, N)."""
    f2 = f_scale * f_scale
    return np.sum(f2 * (np.sqrt(1.0 + r * r / f2) - 1.0), axis=-1)


@dataclass
class BatchFit:
    """The result of :func:`soft_l1_levenberg_marquardt`: per start its parameters (S, k), robust
    cost (S), iterations taken (S) and whether it met a tolerance (S) rather than the iteration cap."""

    x: NDArray[np.float64]
    cost: NDArray[np.float64]
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]


def forward_jacobian(
    fun: BatchResiduals, x: NDArray[np.float64], r: NDArray[np.float64], step: float
) -> NDArray[np.float64]:
    """(S, N, k): the forward-difference Jacobians of ``fun`` at the rows of ``x`` (residuals ``r`` there),
    all columns of all starts in one call of ``fun``."""
    s, k = x.shape
    h = step * np.maximum(1.0, np.abs(x))  # (S, k)
    xp = np.repeat(x[:, None, :], k, axis=1)  # (S, k, k): start s, column j
    idx = np.arange(k)
    xp[:, idx, idx] += h
    rp = fun(xp.reshape(s * k, k)).reshape(s, k, -1)
    return np.transpose((rp - r[:, None, :]) / h[:, :, None], (0, 2, 1))


def soft_l1_levenberg_marquardt(
    fun: BatchResiduals,
    x0: NDArray[np.float64],
    f_scale: float,
    *,
    x_scale: float = 1.0,
    xtol: float = 1e-8,
    ftol: float = 1e-8,
    max_iterations: int = 100,
    fd_step: float = 1e-7,
) -> BatchFit:
    """Minimise the soft-L1 cost of ``fun`` from each row of ``x0`` (S, k); see the module docstring.

    ``fun`` maps parameters (M, k) to residuals (M, N) for any M. ``x_scale``: the parameters' typical
    size (the step tolerance is relative to it near zero); ``fd_step``: the forward-difference step (relative to
    max(1, |x|))."""
    x = np.array(x0, dtype=float, ndmin=2)
    s, k = x.shape
    r = fun(x)
    cost = soft_l1_cost(r, f_scale)
    lam = np.full(s, 1e-3)
    active = np.ones(s, dtype=bool)
    iterations = np.zeros(s, dtype=np.int64)
    converged = np.zeros(s, dtype=bool)
    eye = np.eye(k)
    f2 = f_scale * f_scale
    for _ in range(max_iterations):
        a = np.nonzero(active)[0]
        if len(a) == 0:
            break
        xa, ra = x[a], r[a]
        J = forward_jacobian(fun, xa, ra, fd_step)  # (A, N, k)
        w = 1.0 / np.sqrt(1.0 + ra * ra / f2)  # (A, N)
        Jw = J * w[:, :, None]
        H = np.einsum("snk,snl->skl", Jw, J)
        g = np.einsum("snk,sn->sk", Jw, ra)
        diag = np.einsum("skk->sk", H)
        diag = np.maximum(diag, 1e-12 * (1.0 + diag.max(axis=1, keepdims=True)))  # a parameter no residual moves
        step = -np.linalg.solve(H + lam[a][:, None, None] * diag[:, :, None] * eye, g[:, :, None])[:, :, 0]
        xn = xa + step
        rn = fun(xn)
        cn = soft_l1_cost(rn, f_scale)
        better = cn < cost[a]
        small_step = np.all(np.abs(step) <= xtol * np.maximum(np.abs(xa), x_scale), axis=1)
        small_drop = better & (cost[a] - cn <= ftol * np.maximum(cost[a], 1e-300))
        iterations[a] += 1
        take = a[better]
        x[take], r[take], cost[take] = xn[better], rn[better], cn[better]
        lam[a] = np.where(better, np.maximum(lam[a] * 0.3, 1e-9), lam[a] * 10.0)
        # damping this large: no step lowers the cost at the difference quotients' precision, a minimum
        done = small_step | small_drop | (lam[a] > 1e12)
        converged[a[done]] = True
        active[a[done]] = False
    return BatchFit(x, cost, iterations, converged)

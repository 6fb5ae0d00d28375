"""``kejia-arm bench cartesian``: time per differential-IK step, OSQP program vs Drake's
``DoDifferentialInverseKinematics``, on the same recorded steps.

The steps are recorded from QP executions of Cartesian moves (a regular 10 cm line, a line
past the wrist singularity with limits off, and a move into a joint limit): each step's
``(q, v_prev, V_desired, J)``. Both solvers then replay exactly those inputs in order (each
with its own warm start), ``--runs`` times; the figures are medians over runs of the
per-run median (and 99th percentile) time per step. Also reported: the kinematics a step
needs (``fk`` + ``geometric_jacobian``), and how far the two answers are apart (they solve
different programs: Drake's has no task slack and a linear reward on alpha).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import Progress
from kejia_arm.errors import InputError


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=5, help="replays of the recorded steps (default 5)")
    p.add_argument("--steps", type=int, default=1500, help="steps recorded per scenario (default 1500)")


def _record(steps: int) -> dict[str, tuple[Any, list[tuple[np.ndarray, ...]]]]:
    """The QP inputs of the first ``steps`` control steps of three Cartesian moves."""
    from kejia_arm.planning.cartesian_path import LinePath, follow_path_qp, make_timing
    from kejia_arm.system.dh import fk, nominal
    from kejia_arm.system.inverse_kinematics import ik
    from kejia_arm.system.jacobian import geometric_jacobian

    q_reg = np.radians([10, 40, -140, 170, 80, 5])
    p = nominal()
    pf = p.without_limits()
    q_mid = np.radians([10, 40, -140, 170, 1.0, 5])
    G = np.linalg.pinv(geometric_jacobian(pf, q_mid))[4, 3:]
    d = G / np.linalg.norm(G)
    X0 = fk(pf, q_mid)
    X0[:3, 3] -= 0.05 * d
    scen = {
        "regular 10 cm line": (p, q_reg, LinePath(fk(p, q_reg), [0, 0, -0.1])),
        "into the joint-6 limit": (p, q_reg, LinePath(fk(p, q_reg), [0, 0.1, 0])),
        "1 deg past the wrist singularity (limits off)": (pf, ik(pf, X0, q_mid).solutions[0], LinePath(X0, 0.1 * d)),
    }
    out = {}
    for name, (params, q0, path) in scen.items():
        log: list[tuple[np.ndarray, ...]] = []
        follow_path_qp(params, q0, path, make_timing(path.length, 0.1, 0.5), step_log=log)
        out[name] = (params, log[:steps])
    return out


def run(args: argparse.Namespace) -> CommandOutput:
    from pydrake.multibody.inverse_kinematics import (
        DifferentialInverseKinematicsParameters,
        DifferentialInverseKinematicsStatus,
        DoDifferentialInverseKinematics,
    )

    from kejia_arm.planning.diff_ik_qp import DifferentialIKQP, DiffIKSettings, JointBoxLimits
    from kejia_arm.system.dh import fk
    from kejia_arm.system.jacobian import geometric_jacobian

    if not (1 <= args.runs <= 100) or not (10 <= args.steps <= 100_000):
        raise InputError("--runs must be in [1, 100] and --steps in [10, 100000]")
    bar = Progress(None, "bench cartesian", quiet=getattr(args, "json", False))
    recorded = _record(args.steps)
    bar.update(1, "recorded steps")
    dt = 1e-3
    report: dict[str, Any] = {}
    for name, (params, steps) in recorded.items():
        limits = JointBoxLimits.from_params(params)
        dparams = DifferentialInverseKinematicsParameters(6, 6)
        dparams.set_time_step(dt)
        if params.limits.enabled:
            dparams.set_joint_position_limits((limits.lower + limits.margin, limits.upper - limits.margin))
        dparams.set_joint_velocity_limits((-limits.velocity, limits.velocity))
        dparams.set_joint_acceleration_limits((-limits.acceleration, limits.acceleration))
        med_ours, p99_ours, med_drake, p99_drake, med_kin = [], [], [], [], []
        dv: list[float] = []
        drake_status: dict[str, int] = {}
        for r in range(args.runs):
            qp = DifferentialIKQP(limits, DiffIKSettings(dt=dt))
            t_ours = []
            v_ours = []
            for q, v_prev, V, J in steps:
                t0 = time.perf_counter()
                st = qp.solve(q, v_prev, V, J)
                t_ours.append(time.perf_counter() - t0)
                v_ours.append(st.v)
            t_drake = []
            v_drake = []
            for q, v_prev, V, J in steps:
                t0 = time.perf_counter()
                res = DoDifferentialInverseKinematics(q, v_prev, V, J, dparams)
                t_drake.append(time.perf_counter() - t0)
                if r == 0:
                    key = str(res.status).split(".")[-1]
                    drake_status[key] = drake_status.get(key, 0) + 1
                ok = (
                    res.status == DifferentialInverseKinematicsStatus.kSolutionFound
                    and res.joint_velocities is not None
                )
                v_drake.append(np.asarray(res.joint_velocities).reshape(-1) if ok else np.full(6, np.nan))
            t_kin = []
            for q, *_ in steps[:: max(1, len(steps) // 300)]:
                t0 = time.perf_counter()
                fk(params, q)
                geometric_jacobian(params, q)
                t_kin.append(time.perf_counter() - t0)
            med_ours.append(float(np.median(t_ours)))
            p99_ours.append(float(np.quantile(t_ours, 0.99)))
            med_drake.append(float(np.median(t_drake)))
            p99_drake.append(float(np.quantile(t_drake, 0.99)))
            med_kin.append(float(np.median(t_kin)))
            if r == 0:
                d = np.abs(np.array(v_ours) - np.array(v_drake)).max(axis=1)
                dv = [float(np.nanmedian(d)), float(np.nanmax(d))]
            bar.update(1, f"{name} run {r + 1}")
        report[name] = {
            "steps": len(steps),
            "osqp_step_us": {"median": 1e6 * float(np.median(med_ours)), "p99": 1e6 * float(np.median(p99_ours))},
            "drake_step_us": {"median": 1e6 * float(np.median(med_drake)), "p99": 1e6 * float(np.median(p99_drake))},
            "kinematics_us": {"median": 1e6 * float(np.median(med_kin))},
            "speedup_median": float(np.median(med_drake) / np.median(med_ours)),
            "answer_difference_rad_s": {"median": dv[0], "max": dv[1]},
            "drake_status_counts": drake_status,
        }
    bar.close()
    import osqp
    import pydrake

    data = {
        "goal_us_per_qp_step": 100.0,
        "runs": args.runs,
        "osqp_version": osqp.__version__,
        "drake_version": getattr(pydrake, "__version__", "?"),
        "scenarios": report,
    }
    lines = [
        f"differential-IK step time, median over {args.runs} runs of the per-run median (p99 in brackets); "
        "goal <= 100 us per QP step"
    ]
    for name, r in report.items():
        lines.append(
            f"  {name} ({r['steps']} steps): OSQP program {r['osqp_step_us']['median']:.1f} us "
            f"({r['osqp_step_us']['p99']:.0f}), "
            f"Drake DoDifferentialInverseKinematics {r['drake_step_us']['median']:.1f} us "
            f"({r['drake_step_us']['p99']:.0f}), "
            f"x{r['speedup_median']:.2f}; fk + Jacobian {r['kinematics_us']['median']:.1f} us; "
            f"|v_ours - v_drake| median {r['answer_difference_rad_s']['median']:.2e} rad/s, "
            f"max {r['answer_difference_rad_s']['max']:.2e}; "
            f"Drake status {r['drake_status_counts']}"
        )
    return CommandOutput(data, "\n".join(lines))

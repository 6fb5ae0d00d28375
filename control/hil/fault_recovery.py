"""A HIL run that recovers from a fault without a restart (:func:`~kejia_arm.control.hil.hil_runner.run_reference`
with a :class:`~kejia_arm.control.can.recovery.RecoveryPolicy`).

When the station stops on a fault (the drives in their safe state, as always), :meth:`RunRecovery.attempt`:

1. ends the run when the fault cannot be recovered (the adapter gone) or repeats (the policy's window);
2. cycles until its cause has cleared (heartbeats back, every drive answering), at most ``wait_s``;
3. reads the fault report (state, 0x603F, 0x1001, 0x1003 of the drives concerned) and asks the policy's
   ``acknowledge``;
4. holds the trajectory player at the **measured** position, clears the controller's integral, closes the
   holding brakes (as the safe end does: the joints at rest, the drives still holding them) and has the
   master reset the fault (disable voltage, controlword 0x80 edge, the brake request cleared) and enable
   again, the set-points holding that position (CSP: target position = the measured one);
5. re-plans the rest of the motion from where the arm is: the remaining via points of the trajectory being
   played, timed by :func:`~kejia_arm.planning.trajectory.timing.time_path` (4-3-4 under the arm's limits),
   and no faster than the original would have taken for them; where the run had a pre-flight, the re-planned
   motion passes it too (the drives' limits read by SDO while they were disabled), else the run ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.control import ports
from kejia_arm.control.can.recovery import (
    FaultWindow,
    RecoveryPolicy,
    close_brakes,
    read_fault_report,
    release_brakes,
    unrecoverable,
    wait_for_cause_cleared,
)
from kejia_arm.control.can_station import station_limits
from kejia_arm.errors import ArmError

#: Via points closer than this (rad, max-norm) to the one before are dropped from the re-planned path.
SAME_POINT = 1e-6


@dataclass
class RecoveryRecord:
    """One fault of a recovering run and what came of it."""

    t_fault: float  # station time the fault was seen (s)
    fault: str
    node: int | None
    code: int | None
    outcome: str = ""  # "recovered", or why the run ended
    report: dict[str, Any] = field(default_factory=dict)
    t_enabled: float | None = None  # station time the drives were enabled again (s)
    q_enable: list[float] = field(default_factory=list)  # the measured position held while enabling (rad)
    q_resume: list[float] = field(default_factory=list)  # the measured position the re-plan started from (rad)
    first_setpoint_error: float | None = None  # |first new set-point - measured position|, max over joints (rad)
    replanned_s: float | None = None  # duration of the re-planned rest of the motion (s)
    preflight_ok: bool | None = None  # the re-planned motion against the drives' limits (None: not checked)
    #: what the task's own resume adds (the pick: the segment interrupted, how the arm got back onto its path)
    detail: dict[str, Any] = field(default_factory=dict)


def remaining_path(traj: Any, tau: float, q_now: NDArray[np.float64]) -> NDArray[np.float64]:
    """``q_now`` followed by the via points (segment ends) of ``traj`` after its time ``tau``; at least the end."""
    breaks = [float(b) for b in traj.get_segment_times()]
    rest = [np.asarray(traj.value(b), dtype=float).ravel() for b in breaks if b > tau + 1e-9]
    if not rest:
        rest = [np.asarray(traj.value(traj.end_time()), dtype=float).ravel()]
    out = [np.asarray(q_now, dtype=float).ravel()]
    for q in rest:
        if np.max(np.abs(q - out[-1])) > SAME_POINT:
            out.append(q)
    return np.array(out)


def replan_rest(traj: Any, tau: float, q_now: NDArray[np.float64], limits: Any) -> tuple[Any, str]:
    """The rest of ``traj`` (after its time ``tau``) from ``q_now``, timed by the 4-3-4 and slowed to the time the
    original had left for it if that is longer; returns (trajectory or None, message). None with "" means the
    arm is already at the end: nothing to move."""
    from pydrake.trajectories import PiecewisePolynomial

    from kejia_arm.planning.trajectory.timing import time_path

    path = remaining_path(traj, tau, q_now)
    if len(path) < 2:
        return None, ""
    res = time_path(path, "434", limits)
    if not res.ok or res.trajectory is None:
        return None, f"re-planning the rest of the motion failed: {res.status.value}: {res.message}"
    pp: PiecewisePolynomial = res.trajectory.to_piecewise_polynomial()
    left = float(traj.end_time()) - max(float(tau), float(traj.start_time()))
    duration = pp.end_time() - pp.start_time()
    if left > duration > 0:
        pp.ScaleTime(left / duration)
    return pp, ""


class RunRecovery:
    """The recovery of one run: ``arm`` (the controlled arm), its simulator and root context, the CAN loop
    (:class:`~kejia_arm.control.hil.hil_runner.CanLoop`), the interface ``hw``, the trajectory being played
    and the station time it started, the scenario (for the arm's limits), the settle time after a motion."""

    def __init__(
        self,
        policy: RecoveryPolicy,
        *,
        arm: Any,
        sim: Any,
        ctx: Any,
        loop: Any,
        hw: Any,
        traj: Any,
        t_start: float,
        scenario: Any,
        settle: float,
        enable_timeout: float,
    ) -> None:
        self.policy = policy
        self.arm, self.sim, self.ctx, self.loop, self.hw = arm, sim, ctx, loop, hw
        self.traj, self.t_play = traj, float(t_start)
        self.limits = station_limits(scenario)
        self.urdf = scenario.arm_urdf()
        self._drive_limits: list[Any] | None = None  # read by SDO at the first fault, where a pre-flight ran
        self.settle, self.enable_timeout = float(settle), float(enable_timeout)
        self.window = FaultWindow(policy.window_s, policy.max_faults)
        self.records: list[RecoveryRecord] = []
        self.ended: str | None = None  # why the run ended rather than recovered

    def _step(self) -> None:
        self.sim.AdvanceTo(self.ctx.get_time() + self.hw.period)

    def _measured(self) -> NDArray[np.float64]:
        return np.array(self.arm.diagram.GetOutputPort(ports.ARM_POSITION_MEASURED).Eval(self.ctx), dtype=float)

    def _end(self, rec: RecoveryRecord, why: str) -> None:
        rec.outcome = self.ended = why
        self.hw.master.awaiting_recovery = False  # the run ends as without recovery: the fault is its result
        self.hw.master._event(int(self.hw.master.ex.cycle_now), "recovery", f"not recovered: {why}")

    def _preflight(self, rec: RecoveryRecord, pp: Any) -> str:
        """The re-planned motion against the drives' limits; '' when it passes, else the refusal."""
        from kejia_arm.control.can.preflight import check_trajectory
        from kejia_arm.control.preflight_samples import preflight_samples

        m = self.hw.master
        assert self._drive_limits is not None
        rep = check_trajectory(
            preflight_samples(pp, urdf=self.urdf),
            self._drive_limits,
            sync_period_s=m.period,
            bus_load=m.bus_load.load,
            bus_load_bound=m.bus_load.bound,
        )
        rec.preflight_ok = rep.ok
        m._event(int(m.ex.cycle_now), "preflight", "re-planned motion: " + rep.text(), ok=rep.ok)
        return "" if rep.ok else f"the re-planned motion fails the pre-flight: {rep.refusal()}"

    def attempt(self) -> float | None:
        """After the station stopped on a fault: recover, re-plan and start the rest of the motion; returns the
        station time the run should now end (with the settle time), or None when the run ends (:attr:`ended`).
        A fault while enabling returns the current end: the caller attempts again (the window counts it)."""
        m = self.hw.master
        fault: ArmError = self.hw.first_fault
        fc = m.fault_cycle()
        t_now = self.ctx.get_time()
        t_fault = t_now - (int(m.ex.cycle_now) - fc) * m.period if fc is not None else t_now
        rec = RecoveryRecord(t_fault, str(fault), getattr(fault, "node", None), getattr(fault, "code", None))
        self.records.append(rec)
        why = unrecoverable(fault)
        if why is None and not self.window.admit(t_fault):
            why = self.window.reason()
        if why is not None:
            self._end(rec, why)
            return None
        if self.policy.acknowledge is None:  # nobody can be asked: report what the drives say, and end as ever
            rec.report = read_fault_report(m, fault, t_fault).as_dict()
            self._end(rec, self.policy.declined_reason)
            return None
        still = wait_for_cause_cleared(m, self._step, self.policy.wait_s)
        if still is not None:
            self._end(rec, f"the fault's cause did not clear within {self.policy.wait_s:g} s: {still}")
            return None
        report = read_fault_report(m, fault, t_fault)
        rec.report = report.as_dict()
        if m.preflight is not None and self._drive_limits is None:  # while the drives are disabled
            from kejia_arm.control.can.preflight import read_drive_limits

            with m.ex.notifier_for_sdo():
                self._drive_limits = [
                    read_drive_limits(m.nodes[n], j + 1, m.scaling[n].counts_per_unit, m.scaling[n].rated)
                    for j, n in enumerate(m.arm_nodes)
                ]
        ack = self.policy.acknowledge
        if ack is None or not ack(report):
            self._end(rec, self.policy.declined_reason)
            return None
        q = self._measured()
        rec.q_enable = q.tolist()
        self.arm.hold(self.ctx, q)
        ctrl = self.arm.controller.GetMyMutableContextFromRoot(self.ctx)
        ctrl.get_mutable_continuous_state_vector().SetZero()  # the PID integral wound up while stopped
        braked = close_brakes(m, self._step)  # the power goes only once the brakes hold, as at the safe end
        m.reset_after_fault()
        self._step()  # disable voltage sent and applied: unpowered, braked
        release_brakes(m, braked)
        self.loop.wait_enabled(
            self.sim, self.ctx, self.arm.diagram.GetOutputPort(ports.ARM_STATUS), self.enable_timeout
        )
        if self.hw.first_fault is not None:
            rec.outcome = "a new fault while enabling"
            return self.ctx.get_time()
        rec.t_enabled = self.ctx.get_time()
        return self._resume(rec)

    def _resume(self, rec: RecoveryRecord) -> float | None:
        """Re-plan the rest of the motion from the measured position and play it from now."""
        q = self._measured()
        rec.q_resume = q.tolist()
        tau = rec.t_fault - self.t_play
        pp, why = replan_rest(self.traj, tau, q, self.limits)
        now = self.ctx.get_time()
        if not why and pp is not None and self._drive_limits is not None:
            why = self._preflight(rec, pp)
        if why:
            self._end(rec, why)
            return None
        rec.outcome = "recovered"
        if pp is None:  # already where the motion ends
            rec.first_setpoint_error, rec.replanned_s = 0.0, 0.0
            return now + self.settle
        rec.first_setpoint_error = float(np.max(np.abs(np.asarray(pp.value(pp.start_time())).ravel() - q)))
        rec.replanned_s = float(pp.end_time() - pp.start_time())
        self.traj, self.t_play = pp, now
        m = self.hw.master
        m._event(
            int(m.ex.cycle_now), "recovery", f"resumed from the measured position: {rec.replanned_s:.3f} s re-planned"
        )
        return float(self.arm.play(self.ctx, pp, now)) + self.settle

"""The clear-the-table task over CAN recovering from a fault without a restart (``hil --task --auto-recover``).

The task plays its picks on the same station session as the single pick (:mod:`kejia_arm.control.station_session`),
so a fault is recovered as there (:class:`~kejia_arm.control.hil.pick_recovery.PickRecovery`): the drives reach
their safe state, the report is read and acknowledged, the fault is reset, the drives are enabled again holding the
measured position, and the interrupted segment's rest is re-planned from there, checked and played. What differs:
the task plans one pick per object, so each recovery takes the plan being played when the fault came (the task
run's ``plan``) and the world as the task knows it then (:meth:`~kejia_arm.control.clear_table.TaskRun.model`),
not one plan fixed at the start. After it the task goes on as if nothing had happened: the rest of that plan, then
the objects left. A fault that repeats within ``can.recovery_window_s`` ends the run safely, as in the pick: every
object not done is reported as stopped by it.

:func:`task_recovery_hooks` gives the hooks for ``run_task(..., hooks=...)``: after the first look (before the task
moves the arm; a fault while the station opens is not recovered) the session's ``recover`` is set.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from kejia_arm.control.can.recovery import RecoveryPolicy
from kejia_arm.control.hil.pick_recovery import PickRecovery


def task_recovery_hooks(policy: RecoveryPolicy, scenario: Any) -> dict[str, Callable[[Any, Any], None]]:
    """``run_task``'s hooks that make a fault of a CAN station recovered by ``policy`` (nothing on other stations)."""
    made: list[PickRecovery] = []

    def install(run: Any, _rec: Any) -> None:
        session = run.session
        if scenario.driver != "can" or session.recover is not None:
            return

        def recover(sess: Any, t_end: float) -> float | None:
            if run.plan is None:  # nothing planned yet: no path to go back onto (the run ends on the fault)
                return None
            if not made:
                made.append(PickRecovery(policy, station=session.station, session=sess, sim=sess.simulator,
                                         plan=run.plan, plan_scene=run.model(), scenario=scenario))
            rec = made[0]
            rec.plan, rec.plan_scene = run.plan, run.model()  # the pick being played now, the world as known now
            return rec(sess, t_end)

        session.recover = recover

    return {"look": install}

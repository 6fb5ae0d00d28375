"""When each SYNC is due: the master's cycle schedule, apart from the wall clock it is paced to.

A cycle's SYNC is due at its station time t (the CAN station's periodic event: k periods); the safe end's
cycles continue the schedule, the k-th due k periods after the run's last. :class:`SyncSchedule` records
every due time in order (:attr:`SyncSchedule.due`, station s; :attr:`SyncSchedule.safe_end_from`: the index
of the safe end's first) and, in real time, sleeps until the wall-clock moment ``wall0 + t``. A cycle that
starts more than a period late is an overrun: the schedule restarts from it (no burst of SYNCs to catch up).

So a SYNC interval on the bus is one period of the schedule plus the difference of two wake-ups' lateness.
The bound the intervals are held to, :func:`jitter_bound`, is the slack a cycle leaves after its answers'
window: (1 - deadline fraction) x period (0.8 ms at 250 Hz, 4 ms at 50 Hz with the default 0.8). A SYNC later
than that shortens the next interval below the answers' window. In lock-step there is no wall clock (the
drives' clock is the SYNC count, the log's stamps are when the host got round to each write): the schedule
is what a test can check there, against the SYNCs in the log, one by one.
"""

from __future__ import annotations

import time
from array import array


def jitter_bound(period: float, deadline_fraction: float) -> float:
    """The largest |SYNC interval - period| (s) the run is held to: the slack after the answers' window."""
    return (1.0 - deadline_fraction) * period


class SyncSchedule:
    """The due time of every SYNC of a master (``period`` s), and the pacing of the cycles to them."""

    def __init__(self, period: float) -> None:
        self.period = float(period)
        self.due = array("d")  # station s, one per paced cycle, in order
        self.safe_end_from: int | None = None  # index into ``due`` of the safe end's first cycle
        self._wall0: float | None = None

    def pace(self, t: float, realtime: bool) -> tuple[float, bool]:
        """Note the cycle due at station time ``t`` and, in real time, sleep until it is due on the wall clock.
        Returns the cycle's start (monotonic s) and whether it started more than a period late (an overrun)."""
        self.due.append(t)
        now = time.monotonic()
        if not realtime:
            return now, False
        if self._wall0 is None:
            self._wall0 = now - t
        target = self._wall0 + t
        if target > now:
            time.sleep(target - now)
            return time.monotonic(), False
        if now - target > self.period:
            self._wall0 += now - target  # the next cycle one period after this one
            return now, True
        return now, False

    def mark_safe_end(self) -> None:
        """The cycles paced from now on are the safe end's."""
        self.safe_end_from = len(self.due)

"""Every SYNC of a HIL run, the safe end included, is due one period after the one before it; and the bound the
real-time intervals are held to, counted from a log.

The run is lock-step (test_safe_end_rest's: a fault in the middle of the fastest motion, the joints ramped to rest,
braked, then their power removed). In lock-step the ``.asc`` stamps are the host's wall clock at each write, which
run as fast as the cycles' work allows: an interval there says how busy the test machine was, not how the master
paces. What does not depend on the scheduler is the master's schedule (``CanMaster.schedule``: the station time each
SYNC was due at, the times the real-time loop sleeps to) and the SYNCs in the log: the test reads both, one by one —
as many due times as SYNCs in the log, every due interval one period, the SYNC counters in sequence, and the safe
end's brake commands and disable voltage on SYNCs of that schedule. The real-time run's intervals against the bound
are in ``bench hil`` (a benchmark, with its load).
"""

from __future__ import annotations

import numpy as np
import pytest

from kejia_arm.control.can.bus_timing import SYNC_COB_ID, sync_timing
from kejia_arm.control.can.supervision import SupervisionLimits
from kejia_arm.control.can.sync_schedule import jitter_bound
from tests.control.can.test_safe_end_rest import ARM, DURATION, T, _decode, _ends, _file, _run

pytestmark = pytest.mark.timeout(240)


def test_every_sync_of_a_run_and_its_safe_end_is_due_one_period_after_the_last(tmp_path):
    p, _ = _file(tmp_path)
    res, drives = _run(tmp_path, p, fault_at=0.18 + DURATION / 3)
    assert res.fault is not None and res.fault.node == 7, res.fault
    d = _decode(res.can_log)
    syncs = d["syncs"]
    due = np.asarray(res.sync_due)
    # every SYNC in the log went out through the schedule (none sent outside it, none of it left unsent)
    assert len(due) == len(syncs) == drives.syncs
    assert all(b["counter"] == a["counter"] % 240 + 1 for a, b in zip(syncs, syncs[1:], strict=False))
    # one period apart, to the rounding of k x period (1e-9 s), from the first SYNC to the last of the safe end
    np.testing.assert_allclose(np.diff(due), T, rtol=0, atol=1e-9)
    assert float(np.max(np.abs(np.diff(due) - T))) <= jitter_bound(T, SupervisionLimits().deadline_fraction)
    # the safe end is on that schedule: its first SYNC follows the run's last, and every joint's brake command,
    # its answer and its disable voltage come on SYNCs of it, the watch after them too
    k0 = res.safe_end_from
    assert k0 is not None and 0 < k0 < len(due)
    k_f = next(k for k, n, _ in d["emcy"] if n == 7)
    assert k_f < k0
    for n in ARM:
        k_qs, k_off = _ends(syncs, n, k_f)
        assert k0 <= d["brake_cmd"][n] <= d["brake_ok"][n] < k_off < len(due) - 4, n
    assert len(due) - k0 >= 10  # the ramp, the brakes' delays and the watch: many cycles, not two quick frames


def test_sync_timing_counts_the_intervals_beyond_the_bound_and_those_of_the_safe_end(tmp_path):
    """Synthetic SYNC stamps with seeded lateness; the counts against a direct computation."""
    import can

    rng = np.random.default_rng(3)
    period, n, k0 = 0.004, 2000, 1700
    late = np.where(rng.random(n) < 0.05, rng.uniform(0, 3e-3, n), rng.uniform(0, 2e-4, n))
    t = 100.0 + np.arange(n) * period + late
    frames = [can.Message(timestamp=float(x), arbitration_id=SYNC_COB_ID, data=b"", is_rx=False) for x in t]
    frames += [can.Message(timestamp=float(x) + 1e-4, arbitration_id=0x181, data=b"\0" * 7, is_rx=True) for x in t]
    frames.sort(key=lambda m: m.timestamp)
    bound = jitter_bound(period, 0.8)
    out = sync_timing("unused.asc", period, frames, bound=bound, safe_end_from=k0)
    dev = np.abs(np.diff(t) - period)
    assert out["syncs_logged"] == n and out["sync_intervals"] == n - 1
    assert out["sync_outside_bound"] == int(np.count_nonzero(dev > bound)) > 0
    assert out["safe_end_intervals"] == n - k0
    assert out["safe_end_outside_bound"] == int(np.count_nonzero(dev[k0 - 1 :] > bound))
    assert out["safe_end_interval_max_ms"] == pytest.approx(1e3 * np.diff(t)[k0 - 1 :].max(), abs=1e-9)
    assert out["sync_bound_ms"] == pytest.approx(0.8)

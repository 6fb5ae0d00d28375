"""``bench hil --trace-misses`` (``control/can/cycle_trace.py``, ``kejia_arm/bench/miss_trace.py``).

The stamps themselves (what a collector run, an overflowing capacity and a save/load do to a trace), the breakdown
on synthetic traces whose phases are known (seeded random, compared exactly), and one short real-time run through
the CLI: the file it writes is well formed and its phases add up. No assertion depends on how long anything took:
the real-time run checks sums of stamps against other differences of the same stamps, within the 0.1 µs rounding
of each printed phase (tolerance 1 µs per sum).
"""

from __future__ import annotations

import gc
import json

import numpy as np
import pytest

from kejia_arm.bench import miss_trace as mt
from kejia_arm.cli import main
from kejia_arm.control.can.cycle_trace import MASTER_MARKS, NO_TRACE, CycleTrace, load_trace

SUM_TOL_MS = 1e-3


def test_a_trace_stamps_in_order_counts_the_collector_and_survives_a_save(tmp_path):
    tr = CycleTrace(MASTER_MARKS, 3).hook_gc()
    try:
        for _ in range(4):  # one more than its room: dropped, not written
            tr.next_cycle()
            for k in range(len(MASTER_MARKS)):
                tr.mark(k)
            tr.rusage(0)
            gc.collect(1)
            tr.rusage(1)
            tr.flag(1)
    finally:
        tr.unhook_gc()
    gc.collect()  # unhooked: not counted
    a = tr.arrays()
    assert a["t_ns"].shape == (3, 5) and a["dropped"] == 1
    assert (np.diff(a["t_ns"], axis=1) >= 0).all() and (np.diff(a["t_ns"][:, 0]) > 0).all()
    assert a["gc_runs"] == 4 and a["gc_generation"].tolist() == [1, 1, 1, 1]
    assert a["gc_cycle"].tolist() == [0, 1, 2, 3]
    assert (a["rusage"][:, 1] >= a["rusage"][:, 0]).all()  # counters never go back
    path = tmp_path / "t.npz"
    tr.save(str(path))
    b = load_trace(str(path))
    for key in ("t_ns", "cpu_ns", "rusage", "flags", "extra_ns", "gc_cycle", "gc_t_ns"):
        assert np.array_equal(a[key], b[key]), key
    assert b["marks"] == list(MASTER_MARKS) and b["gc_runs"] == 4 and b["wall_offset_ns"] == tr.wall_offset_ns
    with pytest.raises(ValueError):
        CycleTrace(MASTER_MARKS, 0)
    # the stand-in of an untraced run answers every stamping call the loops make
    stamping = ("next_cycle", "mark", "rusage", "flag", "extra", "begin", "stamp")
    assert all(name in type(NO_TRACE).__dict__ and callable(getattr(NO_TRACE, name)) for name in stamping)


def _synthetic(seed: int, n: int = 200, offset: int = 3) -> tuple[dict, dict, dict]:
    """A master and a drives trace with random phase lengths (ns), the drives ``offset`` SYNCs ahead (they saw
    SYNCs before the traced cycles), one SYNC read after the next cycle had started; and the phases drawn."""
    rng = np.random.default_rng(seed)
    ph = {p: rng.integers(10_000, 400_000, n) for p in ("between", "pace", "send", "wait", "absorb")}
    dph = {p: rng.integers(5_000, 200_000, n) for p in ("to_read", "to_handler", "pre_plant", "plant", "answer")}
    late = n // 2
    # the SYNC of cycle ``late`` read 3.3 ms after its write, after the next cycle's start (3.23 ms after it), before
    # the next SYNC's write (3.63 ms after it)
    dph["to_read"][late] = 3_300_000
    ph["wait"][late] = 3_200_000
    ph["absorb"][late] = ph["between"][late + 1] = ph["pace"][late + 1] = 10_000
    ph["send"][late + 1] = 400_000
    t = np.zeros((n, 5), np.int64)
    now = 10**12
    for i in range(n):
        now += ph["between"][i]
        t[i, 0] = now
        now += ph["pace"][i]
        t[i, 1] = now
        now += ph["send"][i]
        t[i, 2] = now
        now += ph["wait"][i]
        t[i, 3] = now
        now += ph["absorb"][i]
        t[i, 4] = now
    flags = np.zeros(n, np.int64)
    flags[late] = 1
    wall_off = 1_700_000_000 * 10**9
    nd = n + offset
    dt = np.zeros((nd, 4), np.int64)
    rx = np.zeros(nd, np.int64)
    for i in range(nd):
        k = i - offset
        base = t[k, 2] if k >= 0 else t[0, 0] - 10_000_000 + 1000 * i
        rx[i] = base + (dph["to_read"][k] if k >= 0 else 0)
        dt[i, 0] = rx[i] + (dph["to_handler"][k] if k >= 0 else 1)
        dt[i, 1] = dt[i, 0] + (dph["pre_plant"][k] if k >= 0 else 1)
        dt[i, 2] = dt[i, 1] + (dph["plant"][k] if k >= 0 else 1)
        dt[i, 3] = dt[i, 2] + (dph["answer"][k] if k >= 0 else 1)
    gc_t = np.array([t[7, 2] + 1], np.int64)

    def common(tn: np.ndarray, fl: np.ndarray, extra: np.ndarray, gc_cycle: list[int]) -> dict:
        return {"t_ns": tn, "cpu_ns": tn // 2, "rusage": np.zeros((len(tn), 2, 4), np.int64), "flags": fl,
                "extra_ns": extra, "gc_cycle": np.array(gc_cycle, np.int64),
                "gc_generation": np.array([0] * len(gc_cycle)),
                "gc_t_ns": gc_t[: len(gc_cycle)], "gc_runs": len(gc_cycle), "gc_enabled": False, "dropped": 0,
                "wall_offset_ns": 0}

    m = common(t, flags, np.zeros(n, np.int64), [7])
    d = common(dt, np.zeros(nd, np.int64), rx + wall_off, [])
    d["wall_offset_ns"] = wall_off
    return m, d, {**ph, **dph}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_breakdown_of_synthetic_traces_gives_back_their_phases(seed):
    m, d, ph = _synthetic(seed)
    n = len(m["t_ns"])
    assert mt.match_syncs(m, d).tolist() == [i + 3 for i in range(n)]  # the late read matched too
    a = mt.analyse(m, d, 0.004, 0.8)
    assert a["cycles"] == n and a["missed"] == 1 and a["matched_syncs"] == n
    (miss,) = a["misses"]
    i = miss["cycle"] - 1
    assert i == n // 2 and miss["why"] == "answers not all in by the deadline"
    for p in ("between", "pace", "send", "wait", "absorb"):
        assert miss["master_ms"][p] == pytest.approx(ph[p][i] * 1e-6, abs=1e-4), p
    for p in ("to_read", "to_handler", "pre_plant", "plant", "answer"):
        assert miss["drives_ms"][p] == pytest.approx(ph[p][i] * 1e-6, abs=1e-4), p
    assert miss["dominant"] == "drives.to_read"  # the 3.3 ms read is the largest excess over its median
    assert a["collector"]["master"]["runs_in_cycles"] == 1 and a["collector"]["master"]["cycles_with_a_run"] == [8]
    assert [r["master_gc_runs"] for r in a["slowest"] if r["cycle"] == 8] in ([], [1])
    assert len(a["slowest"]) == mt.SLOWEST and a["slowest"][0]["cycle"] == miss["cycle"]


def test_a_short_real_time_run_writes_a_well_formed_trace(tmp_path, capsys):
    out = tmp_path / "trace.json"
    code = main(["bench", "hil", "--rates", "50", "--duration", "1", "--no-host-probe", "--trace-misses", str(out),
                 "--json"])
    assert code == 0, capsys.readouterr().err
    doc = json.loads(out.read_text())
    (r,) = doc["rates"]
    # a 1 s run at 50 Hz: ~50 cycles, fewer where overruns restart the schedule on a very busy host
    assert r["rate_hz"] == 50.0 and r["cycles"] >= 10 and r["matched_syncs"] == r["cycles"]
    assert r["collector"]["drives"]["runs_in_cycles"] == 0  # the drives' collector is off while they cycle
    assert len(r["misses"]) == r["missed"] and len(r["slowest"]) == mt.SLOWEST
    for rec in r["misses"] + r["slowest"]:
        t = rec["master_t_ns"]
        assert t == sorted(t)
        # the five master phases add up to the time from the last cycle's end to this one's
        assert sum(rec["master_ms"].values()) == pytest.approx(rec["span_ms"], abs=SUM_TOL_MS)
        if rec["master_prev_done_ns"] is not None:
            assert rec["span_ms"] == pytest.approx((t[4] - rec["master_prev_done_ns"]) * 1e-6, abs=SUM_TOL_MS)
        # the drives' phases, stamped in the other process, add up to the master's wait for the answers
        assert sum(rec["drives_ms"].values()) == pytest.approx(rec["master_ms"]["wait"], abs=SUM_TOL_MS)
        # a thread's CPU time per phase: present and not negative. No upper bound by the phase's wall time: a mark
        # reads the wall clock, then the thread's CPU clock (a system call), and on this VM a phase's CPU figure
        # came out up to 51 us above its wall figure even on an idle host - a bound there is the scheduler's verdict
        for p, cpu in rec["drives_cpu_ms"].items():
            assert cpu == cpu and cpu >= 0, p
    again = main(["bench", "hil", "--rates", "50", "--duration", "1", "--no-host-probe", "--trace-misses", str(out)])
    assert again == 1 and "exists (not overwritten" in capsys.readouterr().err

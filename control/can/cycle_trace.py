"""Per-cycle time stamps of a real-time loop, kept to find where a missed deadline's time went.

A :class:`CycleTrace` holds, for up to ``capacity`` cycles, one ``time.perf_counter_ns`` stamp (CLOCK_MONOTONIC:
the same clock in every process of the machine, so two processes' traces line up) and one
``time.thread_time_ns`` stamp (the CPU the stamping thread got) per mark, plus ``getrusage`` counters (page faults
of the process, voluntary and involuntary context switches of the thread) at two of the marks. All of it lives in
``array.array`` buffers allocated when the trace is made: stamping a cycle writes into them and allocates nothing
that outlives the call. A ``gc.callbacks`` hook counts every run of the collector (automatic or explicit) and the
cycle it came in. :meth:`CycleTrace.arrays` gives the buffers as numpy arrays after the run; :data:`NO_TRACE`
stands in when nothing is traced (its marks do nothing).

The master marks ``enter`` (the cycle is called: the controller and Drake's step are done), ``start`` (the pacing
sleep is over), ``sent`` (the RPDOs and the SYNC written), ``collected`` (the answers in, or the deadline
passed) and ``done`` (absorbed and supervised); the drives mark ``begin`` (the SYNC's handler is entered),
``plant`` (the plant's step starts), ``stepped`` (it ended) and ``done`` (the answers packed and handed to the
adapter), and keep the time the adapter read the SYNC line from the pty.
"""

from __future__ import annotations

import array
import gc
import resource
import time
from typing import Any

import numpy as np

MASTER_MARKS = ("enter", "start", "sent", "collected", "done")
DRIVES_MARKS = ("begin", "plant", "stepped", "done")
#: the getrusage fields kept at a mark: faults of the process, context switches of the stamping thread
RUSAGE_FIELDS = ("minflt", "majflt", "nvcsw", "nivcsw")
MAX_GC_RUNS = 10_000
#: the arrays a saved trace holds
ARRAYS = ("t_ns", "cpu_ns", "rusage", "flags", "extra_ns", "gc_cycle", "gc_generation", "gc_t_ns")


class NoTrace:
    """The stand-in when nothing is traced."""

    def next_cycle(self) -> None:
        pass

    def mark(self, k: int) -> None:
        pass

    def rusage(self, slot: int) -> None:
        pass

    def flag(self, value: int) -> None:
        pass

    def extra(self, ns: int) -> None:
        pass

    def begin(self) -> None:
        """The next cycle, and its first mark."""
        self.next_cycle()
        self.mark(0)

    def stamp(self, k: int, slot: int) -> None:
        """Mark ``k`` and the ``getrusage`` counters into ``slot``."""
        self.mark(k)
        self.rusage(slot)


NO_TRACE = NoTrace()


class CycleTrace(NoTrace):
    """Stamps of ``len(marks)`` marks and ``getrusage`` at 2 slots, for up to ``capacity`` cycles (then no more)."""

    def __init__(self, marks: tuple[str, ...], capacity: int) -> None:
        if capacity < 1:
            raise ValueError("a trace needs room for at least one cycle")
        self.marks = marks
        self.capacity = int(capacity)
        k = len(marks)
        self._k = k
        self._t = array.array("q", bytes(8 * k * self.capacity))
        self._cpu = array.array("q", bytes(8 * k * self.capacity))
        self._ru = array.array("q", bytes(8 * 2 * 4 * self.capacity))
        self._flags = array.array("q", bytes(8 * self.capacity))
        self._extra = array.array("q", bytes(8 * self.capacity))  # one more stamp a cycle (the drives' pty read)
        self._gc_cycle = array.array("q", bytes(8 * MAX_GC_RUNS))
        self._gc_gen = array.array("q", bytes(8 * MAX_GC_RUNS))
        self._gc_t = array.array("q", bytes(8 * MAX_GC_RUNS))
        self.gc_runs = 0
        self.i = -1  # the cycle being stamped
        self.dropped = 0  # cycles past the capacity
        self._hooked = False
        #: time.time_ns() - time.perf_counter_ns() when the trace was made: a wall-clock stamp to the trace's clock
        self.wall_offset_ns = time.time_ns() - time.perf_counter_ns()

    # ------------------------------------------------------------------ the fast path
    def next_cycle(self) -> None:
        self.i += 1
        if self.i >= self.capacity:
            self.dropped += 1

    def mark(self, k: int) -> None:
        i = self.i
        if 0 <= i < self.capacity:
            j = i * self._k + k
            self._t[j] = time.perf_counter_ns()
            self._cpu[j] = time.thread_time_ns()

    def rusage(self, slot: int) -> None:
        i = self.i
        if 0 <= i < self.capacity:
            me = resource.getrusage(resource.RUSAGE_SELF)
            th = resource.getrusage(resource.RUSAGE_THREAD)
            j = (i * 2 + slot) * 4
            ru = self._ru
            ru[j], ru[j + 1], ru[j + 2], ru[j + 3] = me.ru_minflt, me.ru_majflt, th.ru_nvcsw, th.ru_nivcsw

    def flag(self, value: int) -> None:
        i = self.i
        if 0 <= i < self.capacity:
            self._flags[i] = value

    def extra(self, ns: int) -> None:
        i = self.i
        if 0 <= i < self.capacity:
            self._extra[i] = ns

    # ------------------------------------------------------------------ the collector
    def _on_gc(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            n = self.gc_runs
            if n < MAX_GC_RUNS:
                self._gc_cycle[n] = self.i
                self._gc_gen[n] = info.get("generation", -1)
                self._gc_t[n] = time.perf_counter_ns()
            self.gc_runs = n + 1

    def hook_gc(self) -> CycleTrace:
        if not self._hooked:
            gc.callbacks.append(self._on_gc)
            self._hooked = True
        return self

    def unhook_gc(self) -> None:
        if self._hooked:
            try:
                gc.callbacks.remove(self._on_gc)
            except ValueError:
                pass
            self._hooked = False

    # ------------------------------------------------------------------ after the run
    def arrays(self) -> dict[str, Any]:
        """The stamped cycles as numpy arrays: ``t_ns`` and ``cpu_ns`` (cycles x marks), ``rusage`` (cycles x 2 x 4),
        ``flags``, ``extra_ns``, and the collector's runs (``gc_cycle``, ``gc_generation``, ``gc_t_ns``: when)."""
        n = max(0, min(self.i + 1, self.capacity))
        k = self._k
        g = min(self.gc_runs, MAX_GC_RUNS)
        return {
            "marks": list(self.marks),
            "t_ns": np.frombuffer(self._t, dtype=np.int64)[: n * k].reshape(n, k).copy(),
            "cpu_ns": np.frombuffer(self._cpu, dtype=np.int64)[: n * k].reshape(n, k).copy(),
            "rusage": np.frombuffer(self._ru, dtype=np.int64)[: n * 8].reshape(n, 2, 4).copy(),
            "flags": np.frombuffer(self._flags, dtype=np.int64)[:n].copy(),
            "extra_ns": np.frombuffer(self._extra, dtype=np.int64)[:n].copy(),
            "gc_cycle": np.frombuffer(self._gc_cycle, dtype=np.int64)[:g].copy(),
            "gc_generation": np.frombuffer(self._gc_gen, dtype=np.int64)[:g].copy(),
            "gc_t_ns": np.frombuffer(self._gc_t, dtype=np.int64)[:g].copy(),
            "gc_runs": self.gc_runs,
            "gc_enabled": gc.isenabled(),
            "dropped": self.dropped,
            "wall_offset_ns": self.wall_offset_ns,
        }

    def save(self, path: str) -> None:
        """The arrays to an ``.npz`` file (the other process's side is read from it)."""
        a = self.arrays()
        np.savez(
            path,
            marks=np.array(a["marks"]),
            **{key: a[key] for key in ARRAYS},
            meta=np.array([a["gc_runs"], int(a["gc_enabled"]), a["dropped"], a["wall_offset_ns"]], dtype=np.int64),
        )


def load_trace(path: str) -> dict[str, Any]:
    """What :meth:`CycleTrace.save` wrote."""
    with np.load(path) as z:
        out: dict[str, Any] = {key: z[key] for key in z.files if key not in ("marks", "meta")}
        out["marks"] = [str(m) for m in z["marks"]]
        meta = z["meta"]
    out["gc_runs"], out["gc_enabled"], out["dropped"] = int(meta[0]), bool(meta[1]), int(meta[2])
    out["wall_offset_ns"] = int(meta[3])
    return out

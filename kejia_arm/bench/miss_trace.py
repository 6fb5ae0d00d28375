"""``bench hil --trace-misses FILE``: where the time of each missed deadline went, on both sides of the link.

The master's :class:`~kejia_arm.control.can.cycle_trace.CycleTrace` (marks ``enter``, ``start``, ``sent``,
``collected``, ``done``) and the drives process's (``drives --trace``: the adapter's read of the SYNC line,
``begin``, ``plant``, ``stepped``, ``done``) are stamped on the same clock (CLOCK_MONOTONIC); each master cycle is
matched with the drives' SYNC whose line was read between this cycle's start and the next one's.

Per cycle, in ms of wall time and of the stamping thread's CPU:

* master, before the cycle: ``between`` (the previous cycle's end to this one's call: the controller, Drake's
  step, the loggers) and ``pace`` (the pacing sleep, or nothing when the cycle is late);
* master, the cycle: ``send`` (supervision, the RPDOs packed, the write), ``wait`` (the SYNC's write to the
  answers in or the deadline), ``absorb`` (decode, supervise);
* drives: ``to_read`` (the SYNC's write returned in the master to the adapter's read; negative when the read came
  before the write call returned), ``to_handler`` (the read to the SYNC handler: the RPDO lines of the same read go
  first), ``pre_plant`` (the handler's lock, the drives' state machines and set-points), ``plant`` (the plant's
  step), ``answer`` (the TPDOs packed and handed to the adapter), and ``back`` (that to the master's
  ``collected`` stamp: the pty back and the master's read);
* the page faults (minor / major, the whole process) and the context switches (voluntary / involuntary, the loop
  thread) in the cycle and before it, and the collector's runs, on each side.

``dominant`` names the phase that took the most time beyond its median over the run (the pacing sleep left out: it
is idle by design), and ``off_cpu_ms`` how much of that phase's wall time its thread was not running. In a phase of
work (``send``, ``absorb``, ``between``, the drives' ``pre_plant``, ``plant``, ``answer``) time off the CPU with no
involuntary context switch and no major fault in it is time the guest did not run the thread at all: on a virtual
machine, the virtual CPU taken away by the host (steal). The waits (``wait``, ``to_read``, ``to_handler``,
``back``) are off the CPU by nature: there the other side's stamps say where the time went.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: the slowest cycles (by the time from the SYNC's write to the answers) kept beside the misses, for comparison
SLOWEST = 20
M_ENTER, M_START, M_SENT, M_COLLECTED, M_DONE = range(5)
D_BEGIN, D_PLANT, D_STEPPED, D_DONE = range(4)
MASTER_PHASES = ("between", "pace", "send", "wait", "absorb")
DRIVES_PHASES = ("to_read", "to_handler", "pre_plant", "plant", "answer", "back")


def _ms(ns: Any) -> Any:
    return np.round(np.asarray(ns, dtype=float) * 1e-6, 4)


def master_phases(m: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Wall and CPU ns per master phase, per cycle (``between`` of the first cycle is 0)."""
    out = {}
    for key in ("t_ns", "cpu_ns"):
        t = m[key]
        prev_done = np.concatenate([[t[0, M_ENTER]], t[:-1, M_DONE]]) if len(t) else np.zeros(0)
        out[key] = {
            "between": t[:, M_ENTER] - prev_done,
            "pace": t[:, M_START] - t[:, M_ENTER],
            "send": t[:, M_SENT] - t[:, M_START],
            "wait": t[:, M_COLLECTED] - t[:, M_SENT],
            "absorb": t[:, M_DONE] - t[:, M_COLLECTED],
        }
    return out["t_ns"], out["cpu_ns"]


def match_syncs(m: dict[str, Any], d: dict[str, Any]) -> np.ndarray:
    """For each master cycle, the index of the drives' SYNC that answered it (-1: none).

    The drives handle every SYNC in order, so the two sides are a constant count apart: the offset is the most
    common one among the cycles whose SYNC line was read between their start and the next cycle's (a SYNC read
    late, after the next cycle started, is still matched by it)."""
    start = m["t_ns"][:, M_START]
    rx = d["extra_ns"] - d["wall_offset_ns"]
    n = len(start)
    if not len(rx) or not n:
        return np.full(n, -1)
    j = np.searchsorted(rx, start, side="left")
    nxt = np.concatenate([start[1:], [np.iinfo(np.int64).max]])
    ok = (j < len(rx)) & (rx[np.minimum(j, len(rx) - 1)] < nxt)
    if not ok.any():
        return np.full(n, -1)
    offsets, counts = np.unique(j[ok] - np.flatnonzero(ok), return_counts=True)
    k = np.arange(n) + int(offsets[np.argmax(counts)])
    return np.where((k >= 0) & (k < len(rx)), k, -1)


def drives_phases(m: dict[str, Any], d: dict[str, Any], j: np.ndarray) -> tuple[dict[str, Any], dict[str, Any]]:
    """Wall and CPU ns of the drives' phases of each master cycle's SYNC (NaN where no SYNC matched)."""
    n = len(j)
    wall = {p: np.full(n, np.nan) for p in DRIVES_PHASES}
    cpu = {p: np.full(n, np.nan) for p in DRIVES_PHASES}
    ok = j >= 0
    if not ok.any():
        return wall, cpu
    jj = j[ok]
    t, c = d["t_ns"][jj], d["cpu_ns"][jj]
    rx = d["extra_ns"][jj] - d["wall_offset_ns"]
    mt = m["t_ns"][ok]
    wall["to_read"][ok] = rx - mt[:, M_SENT]
    wall["to_handler"][ok] = t[:, D_BEGIN] - rx
    wall["back"][ok] = mt[:, M_COLLECTED] - t[:, D_DONE]
    for key, a, b in (("pre_plant", D_BEGIN, D_PLANT), ("plant", D_PLANT, D_STEPPED), ("answer", D_STEPPED, D_DONE)):
        wall[key][ok] = t[:, b] - t[:, a]
        cpu[key][ok] = c[:, b] - c[:, a]
    return wall, cpu


def _rusage(r: np.ndarray, i: int) -> dict[str, list[int]]:
    """Page faults and context switches of cycle ``i``: in it (slot 1 - slot 0) and before it (since the last)."""
    inside = (r[i, 1] - r[i, 0]).tolist()
    before = (r[i, 0] - r[i - 1, 1]).tolist() if i > 0 else [0, 0, 0, 0]
    return {"in_cycle": inside, "before": before}


def analyse(m: dict[str, Any], d: dict[str, Any] | None, period_s: float, deadline_fraction: float) -> dict[str, Any]:
    """The per-miss breakdown (and the :data:`SLOWEST` cycles, missed or not) of one traced run."""
    n = len(m["t_ns"])
    mw, mc = master_phases(m)
    if d is not None and len(d["t_ns"]):
        j = match_syncs(m, d)
        dw, dc = drives_phases(m, d, j)
    else:
        j = np.full(n, -1)
        dw = {p: np.full(n, np.nan) for p in DRIVES_PHASES}
        dc = dict(dw)
    flags = m["flags"]
    missed = np.flatnonzero(flags > 0)
    slowest = np.argsort(-mw["wait"], kind="stable")[:SLOWEST]
    med = {p: float(np.median(mw[p])) if n else 0.0 for p in MASTER_PHASES}
    med.update({p: float(np.nanmedian(dw[p])) if np.isfinite(dw[p]).any() else 0.0 for p in DRIVES_PHASES})
    gc_m = _runs_per_cycle(m)
    gc_d = _runs_per_cycle(d) if d is not None else np.zeros(0, int)

    def record(i: int) -> dict[str, Any]:
        rec: dict[str, Any] = {
            "cycle": int(i) + 1,
            "missed": bool(flags[i] > 0),
            "why": {0: None, 1: "answers not all in by the deadline", 2: "started more than a period late"}.get(
                int(flags[i]), "started late and answers missing"
            ),
            "master_ms": {p: float(_ms(mw[p][i])) for p in MASTER_PHASES},
            "master_cpu_ms": {p: float(_ms(mc[p][i])) for p in MASTER_PHASES},
            "span_ms": float(_ms(m["t_ns"][i, M_DONE] - (m["t_ns"][i - 1, M_DONE] if i else m["t_ns"][i, M_ENTER]))),
            "master_t_ns": m["t_ns"][i].tolist(),
            "master_prev_done_ns": int(m["t_ns"][i - 1, M_DONE]) if i else None,
            "master_rusage": _rusage(m["rusage"], i),
            "master_gc_runs": int(gc_m[i]) if i < len(gc_m) else 0,
        }
        k = int(j[i])
        if k >= 0 and d is not None:
            rec["drives_sync"] = k + 1
            rec["drives_ms"] = {p: float(_ms(dw[p][i])) for p in DRIVES_PHASES}
            rec["drives_cpu_ms"] = {p: float(_ms(dc[p][i])) for p in DRIVES_PHASES if np.isfinite(dc[p][i])}
            rec["drives_rusage"] = _rusage(d["rusage"], k)
            rec["drives_gc_runs"] = int(gc_d[k]) if k < len(gc_d) else 0
            rec["drives_window_expired"] = bool(d["flags"][k] > 0)
        rec.update(_dominant(rec, med))
        return rec

    out: dict[str, Any] = {
        "cycles": int(n),
        "period_ms": 1e3 * period_s,
        "deadline_ms": 1e3 * deadline_fraction * period_s,
        "missed": int(len(missed)),
        "misses": [record(int(i)) for i in missed],
        "slowest": [record(int(i)) for i in slowest],
        "median_ms": {p: round(v * 1e-6, 4) for p, v in med.items()},
        "p99_ms": {
            **{p: round(float(np.percentile(mw[p], 99)) * 1e-6, 4) for p in MASTER_PHASES if n},
            **{
                p: round(float(np.nanpercentile(dw[p], 99)) * 1e-6, 4)
                for p in DRIVES_PHASES
                if np.isfinite(dw[p]).any()
            },
        },
        "collector": {"master": _collector(m, n), "drives": _collector(d, len(d["t_ns"])) if d is not None else None},
        "matched_syncs": int((j >= 0).sum()),
    }
    out["dominant_counts"] = {}
    for r in out["misses"]:
        out["dominant_counts"][r["dominant"]] = out["dominant_counts"].get(r["dominant"], 0) + 1
    return out


def _runs_per_cycle(t: dict[str, Any]) -> np.ndarray:
    """The collector's runs in each traced cycle (by its stamps: none before the first or after the last)."""
    n = len(t["t_ns"])
    if not n:
        return np.zeros(0, int)
    c, when = t["gc_cycle"], t["gc_t_ns"]
    inside = (c >= 0) & (c < n) & (when >= t["t_ns"][0, 0]) & (when <= t["t_ns"][-1, -1])
    return np.bincount(c[inside], minlength=n)


def _collector(t: dict[str, Any], n: int) -> dict[str, Any]:
    """The collector's runs: in all, while the traced cycles ran (between the first cycle's first stamp and the last
    one's last; by generation, and in which cycles), and whether it was on at the end."""
    c, g, when = t["gc_cycle"], t["gc_generation"], t["gc_t_ns"]
    inside = (when >= t["t_ns"][0, 0]) & (when <= t["t_ns"][-1, -1]) if n else np.zeros(len(c), bool)
    gens = {str(int(k)): int(v) for k, v in zip(*np.unique(g[inside], return_counts=True), strict=True)}
    return {
        "runs": int(t["gc_runs"]),
        "runs_in_cycles": int(inside.sum()),
        "by_generation_in_cycles": gens,
        "cycles_with_a_run": sorted({int(x) + 1 for x in c[inside]})[:50],
        "enabled_at_end": bool(t["gc_enabled"]),
    }


def _dominant(rec: dict[str, Any], med: dict[str, float]) -> dict[str, Any]:
    """The phase with the most time beyond its median; how much of it its thread spent off the CPU."""
    excess = {f"master.{p}": v - med[p] * 1e-6 for p, v in rec["master_ms"].items() if p != "pace"}
    excess.update({f"drives.{p}": v - med[p] * 1e-6 for p, v in rec.get("drives_ms", {}).items()})
    name = max(excess, key=lambda k: excess[k])
    side, phase = name.split(".")
    wall = rec[f"{side}_ms"][phase]
    cpu = rec.get(f"{side}_cpu_ms", {}).get(phase)
    return {
        "dominant": name,
        "dominant_excess_ms": round(excess[name], 4),
        "dominant_cpu_ms": cpu,
        "off_cpu_ms": round(wall - cpu, 4) if cpu is not None else None,
    }


def summary_lines(rate: float, a: dict[str, Any]) -> list[str]:
    """A few lines of text for the benchmark's output."""
    col = a["collector"]
    lines = [
        f"          trace: {a['missed']} missed of {a['cycles']} cycles; dominant phase of each miss: "
        + (", ".join(f"{k} {v}" for k, v in sorted(a["dominant_counts"].items())) or "none")
        + f"; collector runs during the cycles: master {col['master']['runs_in_cycles']}, drives "
        + (str(col["drives"]["runs_in_cycles"]) if col["drives"] else "?")
    ]
    for r in a["misses"][:5]:
        dm = r.get("drives_ms", {})
        lines.append(
            f"          cycle {r['cycle']}: {r['why']}; {r['dominant']} +{r['dominant_excess_ms']:.2f} ms "
            f"(off CPU {r['off_cpu_ms']} ms); master send/wait {r['master_ms']['send']:.2f}/"
            f"{r['master_ms']['wait']:.2f} ms, drives read/handler/plant/answer "
            + "/".join(f"{dm.get(p, float('nan')):.2f}" for p in ("to_read", "to_handler", "plant", "answer"))
            + " ms"
        )
    return lines

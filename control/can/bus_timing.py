"""Timing as the bus sees it, read back from the CAN log (``.asc``): the SYNC period and the answers.

The loop's own wake-up times say when the master's thread ran; what a drive sees is when the
SYNC frames went out. :func:`sync_timing` takes the transmitted SYNC frames (COB-ID 0x80) of
a log, and reports the interval between consecutive SYNCs against the nominal period: mean,
and the deviation |interval - period| as mean, 99th percentile and maximum. With the slcan
adapter the timestamp is the moment the write that carried the SYNC returned on the host.
:func:`answer_latency` is, per SYNC, the time to the last TPDO that echoes its counter.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

SYNC_COB_ID = 0x80


def _frames(log_path: str | Path) -> list[Any]:
    import can

    return list(can.ASCReader(str(log_path)))


def sync_timing(
    log_path: str | Path,
    period: float,
    frames: list[Any] | None = None,
    *,
    bound: float | None = None,
    safe_end_from: int | None = None,
) -> dict[str, float]:
    """SYNC period statistics from the log (ms): ``sync_period_mean_ms`` and the deviation from ``period``
    (``sync_jitter_mean_ms`` / ``_p99_ms`` / ``_max_ms``), over ``syncs_logged`` SYNC frames.

    ``bound`` (s): also how many intervals deviate by more (``sync_outside_bound``, of ``sync_intervals``).
    ``safe_end_from``: the index of the safe end's first SYNC (in log order): the same for the intervals
    that end on one of its SYNCs (``safe_end_*``)."""
    frames = _frames(log_path) if frames is None else frames
    t = np.array([m.timestamp for m in frames if m.arbitration_id == SYNC_COB_ID and not m.is_rx], dtype=float)
    out: dict[str, float] = {"syncs_logged": int(t.size)}
    if t.size < 3:
        return out
    d = np.diff(t)
    dev = np.abs(d - period)
    out.update(
        {
            "sync_period_mean_ms": 1e3 * float(d.mean()),
            "sync_jitter_mean_ms": 1e3 * float(dev.mean()),
            "sync_jitter_p99_ms": 1e3 * float(np.percentile(dev, 99)),
            "sync_jitter_max_ms": 1e3 * float(dev.max()),
        }
    )
    if bound is not None:
        out["sync_bound_ms"] = 1e3 * bound
        out["sync_intervals"] = int(d.size)
        out["sync_outside_bound"] = int((dev > bound).sum())
        if safe_end_from is not None and 1 <= safe_end_from < t.size:
            tail = dev[safe_end_from - 1 :]  # interval i ends on SYNC i + 1
            out.update(
                {
                    "safe_end_intervals": int(tail.size),
                    "safe_end_outside_bound": int((tail > bound).sum()),
                    "safe_end_interval_min_ms": 1e3 * float(d[safe_end_from - 1 :].min()),
                    "safe_end_interval_max_ms": 1e3 * float(d[safe_end_from - 1 :].max()),
                }
            )
    return out


def answer_latency(frames: list[Any], tpdo_echo_byte: int = 6) -> np.ndarray:
    """Per SYNC (in log order), seconds from the SYNC to the last received TPDO that echoes its counter.

    TPDOs are the received frames with COB-ID 0x181..0x2FF and ``tpdo_echo_byte`` + 1 bytes (the echo
    is their last byte); a SYNC none of whose answers is in the log is left out.
    """
    last: dict[int, float] = {}
    sync_at: list[tuple[int, float]] = []
    open_syncs: dict[int, int] = {}
    for m in frames:
        if m.arbitration_id == SYNC_COB_ID and not m.is_rx and len(m.data) == 1:
            open_syncs[m.data[0]] = len(sync_at)
            sync_at.append((m.data[0], m.timestamp))
        elif m.is_rx and 0x181 <= m.arbitration_id <= 0x2FF and len(m.data) == tpdo_echo_byte + 1:
            k = open_syncs.get(m.data[tpdo_echo_byte])
            if k is not None:
                last[k] = m.timestamp
    return np.array([last[k] - sync_at[k][1] for k in sorted(last)], dtype=float)

"""The pre-flight check of every segment of a task over CAN, against limits read once before the drives start.

A pick (or the clear-the-table task) plays several trajectories, some planned while it runs. The drives' limits
are read by SDO once, during the master's set-up before NMT start (:func:`~kejia_arm.control.can.preflight.
master_preflight`, which checks the hold at the start pose with them: :func:`hold_samples`); SDO is not wanted
while the PDOs cycle. :class:`SegmentPreflight` then checks each segment's samples (positions, velocities and
the inverse-dynamics torques with the segment's payload, :func:`~kejia_arm.control.preflight_samples.
preflight_samples`) against those limits, the SYNC period and the bus load before the segment is played; a
refusal is a :class:`~kejia_arm.errors.SafetyFault` (code 0x8612) naming the segment and the binding item in one
line, and the station's usual ending disables every drive.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from kejia_arm.control.can.preflight import (
    CODE_PREFLIGHT,
    DriveLimits,
    PreflightReport,
    TrajectorySamples,
    check_trajectory,
)
from kejia_arm.control.preflight_samples import DEFAULT_DT, preflight_samples
from kejia_arm.errors import InputError, SafetyFault

#: the hold at the start pose is checked over this long (s; the samples are all the same)
HOLD_S = 0.1


def hold_samples(q0: ArrayLike, *, urdf: Any = None) -> TrajectorySamples:
    """The arm held still at ``q0`` (rad): its positions and the torque that holds it against gravity, what
    the station asks of the drives from the moment they are enabled until the first segment."""
    from pydrake.trajectories import PiecewisePolynomial

    q = np.asarray(q0, dtype=float).reshape(-1)
    if q.size != 6 or not np.all(np.isfinite(q)):
        raise InputError(f"pre-flight: the start pose needs 6 finite joint angles, got {q0!r}")
    hold = PiecewisePolynomial.FirstOrderHold([0.0, HOLD_S], np.column_stack([q, q]))
    return preflight_samples(hold, urdf=urdf, dt=HOLD_S / 2)


@dataclass(frozen=True)
class SegmentCheck:
    """One segment's pre-flight: its name, payload (kg), samples, outcome and the one-line summary."""

    name: str
    payload_kg: float
    samples: int
    ok: bool
    summary: str


@dataclass
class SegmentPreflight:
    """Each segment checked before it is played (see the module doc); ``checked`` holds every check made, in
    order, the refused one last. ``log`` (text, ok) gets each report, e.g. for the master's event log."""

    limits: Sequence[DriveLimits]
    sync_period_s: float
    bus_load: float | None = None
    bus_load_bound: float | None = None
    urdf: Any = None
    dt: float = DEFAULT_DT
    log: Callable[[str, bool], None] | None = None
    checked: list[SegmentCheck] = field(default_factory=list)
    refusal: str | None = None

    def check(self, trajectory: Any, name: str = "", payload_kg: float = 0.0) -> PreflightReport:
        """Check ``trajectory`` (a Drake ``PiecewisePolynomial`` or alike) carrying ``payload_kg``; a refusal
        raises :class:`SafetyFault` with the binding item (nothing of the segment is to be played)."""
        if not self.limits:
            raise InputError("pre-flight: no drive limits were read at the set-up")
        dt = min(self.dt, self.sync_period_s)  # never coarser than the cycle it is sent at
        samples = preflight_samples(trajectory, urdf=self.urdf, dt=dt, payload_kg=payload_kg)
        rep = check_trajectory(
            samples,
            self.limits,
            sync_period_s=self.sync_period_s,
            bus_load=self.bus_load,
            bus_load_bound=self.bus_load_bound,
        )
        what = f" segment {name}" if name else ""
        line = rep.refusal(what) if not rep.ok else rep.summary().replace("pre-flight ok", f"pre-flight ok{what}", 1)
        self.checked.append(SegmentCheck(name, float(payload_kg), rep.samples, rep.ok, line))
        if self.log is not None:
            self.log(f"{line}\n{rep.text()}", rep.ok)
        if rep.ok:
            return rep
        self.refusal = line + "; not played"
        b = rep.binding
        raise SafetyFault(self.refusal, node=b.node if b else None, code=CODE_PREFLIGHT)

    def as_dict(self) -> dict[str, Any]:
        return {
            "segments_checked": len(self.checked),
            "refused": self.refusal,
            "segments": [asdict(c) for c in self.checked],
        }

    def text(self) -> str:
        """One line: how many segments were checked, and the refusal or that none was refused."""
        return segments_line(self.as_dict())


def segments_line(checked: dict[str, Any]) -> str:
    """The one line of :meth:`SegmentPreflight.text` from its :meth:`~SegmentPreflight.as_dict`."""
    n = checked["segments_checked"]
    if checked["refused"]:
        return f"pre-flight: {n} segment(s) checked; {checked['refused']}"
    return f"pre-flight: {n} segment(s) checked against the drives' limits, none refused"


def segment_preflight_of(hw: Any, urdf: Any = None) -> SegmentPreflight:
    """The segment check of a started CAN interface ``hw``: the limits its master read at the set-up (its
    ``preflight_report``), its SYNC period and bus load, ``urdf`` for the torques; each report goes to the
    master's event log at the cycle it was made."""
    from kejia_arm.control.can.master import X_CYCLE

    master = hw.master
    rep = master.preflight_report
    limits = list(rep.limits) if rep is not None else []

    def log(text: str, ok: bool) -> None:
        master._event(int(master.x[X_CYCLE]), "preflight", text, ok=ok)

    return SegmentPreflight(
        limits,
        master.period,
        bus_load=master.bus_load.load,
        bus_load_bound=master.bus_load.bound,
        urdf=urdf,
        log=log,
    )

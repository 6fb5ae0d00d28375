"""A simulated joint drive's quick stop (CiA 402 0x605A / 0x6085) and its spring-applied holding brake.

:class:`DriveStop` is one joint drive's share of the SYNC cycle of
:class:`~kejia_arm.control.hil.simulated_drives.SimulatedDrives`:

* **quick-stop ramp**: on entering QUICK STOP ACTIVE the drive takes the joint's measured position and velocity
  and brings a reference to rest at the quick-stop deceleration 0x6085 (increments/s^2), tracked by the drive's
  position loop (the CSP loop's gains), whatever the operating mode was. Option code 0x605A 5 / 6: the drive stays
  in QUICK STOP ACTIVE at rest, holding; 1 / 2: once the ramp is done it goes to SWITCH ON DISABLED by itself
  (these drives have one ramp, so 1 / 5 ramp on 0x6085 as 2 / 6 do). Other codes are refused by SDO.
* **brake**: a spring-applied brake is held open by its coil, which is powered while the power stage is
  (OPERATION ENABLED, QUICK STOP ACTIVE) and 0x60FE sub 1 bit 0 ("set brake", where sub 2 bit 0 hands it to the
  master) is clear. Once the coil loses power the brake closes after its engage delay (the drive parameter
  file's ``brake.engage_delay_ms``) and then locks the joint; a joint with no brake declared is free whenever its
  power stage is off: it moves under gravity and its friction alone. At power-up the coil has never been
  powered: a braked joint is held from the start.

Times are drive time (SYNCs x period), so lock-step runs see the same stops as real-time ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: the quick-stop option codes the simulated drives have (0x605A); the others are refused by SDO abort
STOP_OPTIONS = (1, 2, 5, 6)
#: option codes after whose ramp the drive leaves QUICK STOP ACTIVE for SWITCH ON DISABLED by itself
OPTIONS_TO_DISABLED = (1, 2)
#: 0x60FE digital outputs: bit 0 of sub 1 ("set brake"), acting where bit 0 of sub 2 (the mask) is set
SET_BRAKE = 0x1


@dataclass
class DriveStop:
    """One joint drive's quick-stop ramp and brake (``brake_delay`` s; None: the joint has no brake)."""

    brake_delay: float | None
    #: the ramp's reference position (rad) and velocity (rad/s); None while no quick stop runs
    ref: float | None = None
    vel: float = 0.0
    #: the ramp reached rest (the drive then holds, or leaves QUICK STOP ACTIVE by itself: option 1 / 2)
    at_rest: bool = False
    #: drive time the brake coil lost power (s); None while powered; -inf: never powered since power-up
    coil_off_since: float | None = -math.inf
    outputs: int = 0  # 0x60FE sub 1
    mask: int = 0  # 0x60FE sub 2

    def set_brake_requested(self) -> bool:
        """0x60FE asks the brake closed (bit 0 set and handed to the master by the mask)."""
        return bool(self.outputs & self.mask & SET_BRAKE)

    def update_coil(self, powered: bool, t: float) -> None:
        """The power stage's state at drive time ``t``: the coil is powered while it is on and no set-brake asks."""
        if powered and not self.set_brake_requested():
            self.coil_off_since = None
        elif self.coil_off_since is None:
            self.coil_off_since = t

    def brake_closed(self, t: float) -> bool:
        """At drive time ``t`` the brake holds the joint (its engage delay over since the coil lost power)."""
        if self.brake_delay is None or self.coil_off_since is None:
            return False
        return t - self.coil_off_since >= self.brake_delay - 1e-9

    def end_ramp(self) -> None:
        """Out of QUICK STOP ACTIVE: a later quick stop starts afresh from the measured state."""
        self.ref, self.vel, self.at_rest = None, 0.0, False

    def ramp(self, dt: float, decel: float, q: float, v: float) -> tuple[float, float]:
        """One cycle of the quick-stop ramp at ``decel`` (rad/s^2), started from (``q``, ``v``) on the first call:
        (the reference at the cycle's start, its mean rate over the cycle); the reference comes to rest once."""
        if self.ref is None:
            self.ref, self.vel, self.at_rest = q, v, False
        start = self.ref
        a = abs(decel)
        if a <= 0.0 or abs(self.vel) <= a * dt:  # at rest within this cycle (at once without a deceleration)
            t_stop = abs(self.vel) / a if a > 0.0 else 0.0
            self.ref = start + 0.5 * self.vel * t_stop
            self.vel, self.at_rest = 0.0, True
        else:
            sign = 1.0 if self.vel > 0 else -1.0
            self.ref = start + self.vel * dt - sign * 0.5 * a * dt * dt
            self.vel -= sign * a * dt
        return start, (self.ref - start) / dt

"""PDO maps from the scenario, checked at load against the drive's EDS and the bus-load bound; and a full run
with a drive that has only CiA 301 / 402 standard objects (``urdf/cia402_standard_drive.eds``: no SYNC echo
0x2010), where a TPDO's freshness comes from timing.

The maps the master wrote are read back from the CAN log (SDO downloads to 0x1600 / 0x1A00) and the
TPDOs' lengths on the wire are checked there too.
"""

from __future__ import annotations

import copy

import can
import pytest

from kejia_arm.control.can.canopen_drive import eds_path, resolve_pdo_plan
from kejia_arm.control.hil.hil_runner import hil_scenario, reference_trajectory, run_reference
from kejia_arm.control.scenario import default_scenario, load_scenario
from kejia_arm.errors import ScenarioError
from kejia_arm.system.kinematics.dh import HOME_Q

pytestmark = pytest.mark.timeout(180)
STANDARD = "cia402_standard_drive.eds"


def _load(extra: str, eds: str = "") -> None:
    load_scenario(text=f"driver: can\ncan:\n  eds: '{eds}'\n{extra}")


@pytest.mark.parametrize(
    "extra, eds, words",
    [
        ("  tpdo1: [Statusword, Colour]\n", "", "'Colour' is not an object of the EDS"),
        ("  tpdo1: [Statusword, '0x1000']\n", "", "is not PDO-mappable"),
        ("  rpdo_cst: [Controlword, Target torque, Statusword]\n", "", "cannot be written by PDO"),
        ("  tpdo1: [Statusword, Position actual value, Velocity actual value]\n", "", "10 bytes mapped"),
        ("  rpdo_cst: [Controlword]\n", "", "must map Target torque"),
        ("  tpdo2: [Velocity actual value]\n", "", "must map Torque actual value"),
        ("  freshness: echo\n", STANDARD, "has no 0x2010"),
        ("  freshness: sometimes\n", "", "must be one of auto, echo, timing"),
        ("  tpdo1: [Statusword, Statusword]\n", "", "mapped twice"),
        ("  cycle_hz: 300\n", STANDARD, "worst-case bus load"),
    ],
)
def test_pdo_maps_are_checked_at_load(extra, eds, words):
    with pytest.raises(ScenarioError) as e:
        _load(extra, eds)
    msg = str(e.value)
    assert words in msg and "\n" not in msg, msg


def test_maps_by_name_and_index_and_the_default_for_a_standard_drive():
    s = load_scenario(text="driver: can\ncan:\n  tpdo1: ['0x6041', '0x6064', SYNC counter echo]\n")
    plan = resolve_pdo_plan(s.can, eds_path(s.can))
    assert plan.tpdo[1] == (("Statusword", 16), ("Position actual value", 32), ("SYNC counter echo", 8))
    assert plan.echo  # the default tpdo2 has the echo as well
    s.can.tpdo2 = ["Velocity actual value", "Torque actual value"]
    assert not resolve_pdo_plan(s.can, eds_path(s.can)).echo  # auto: by timing unless both TPDOs carry it
    s = load_scenario(text=f"driver: can\ncan:\n  eds: {STANDARD}\n")
    plan = resolve_pdo_plan(s.can, eds_path(s.can))
    assert not plan.echo and all("SYNC counter echo" not in dict(m) for m in plan.tpdo.values())
    assert [sum(b for _, b in m) // 8 for m in plan.tpdo.values()] == [6, 6]


def _mapping_writes(log) -> dict[tuple[int, int, int], int]:
    """(node, mapping index, sub) -> value of the SDO downloads to 0x1600..0x17FF / 0x1A00..0x1BFF in the log."""
    out = {}
    for m in can.ASCReader(str(log)):
        d = bytes(m.data)
        if 0x601 <= m.arbitration_id <= 0x67F and not m.is_rx and len(d) == 8 and d[0] & 0xE3 == 0x23:
            idx = int.from_bytes(d[1:3], "little")
            if 0x1600 <= idx <= 0x17FF or 0x1A00 <= idx <= 0x1BFF:
                out[(m.arbitration_id - 0x600, idx, d[3])] = int.from_bytes(d[4:8], "little")
    return out


def test_a_full_run_with_a_standard_objects_only_drive(tmp_path):
    """Master and drives both on the standard EDS: the reference move through the controller, the CAN station
    and the simulated drives completes, in lock-step (each cycle waits for its answers, no wall-clock pacing)."""
    import time

    from kejia_arm.control.can.supervision import SupervisionLimits
    from kejia_arm.control.hil.simulated_drives import SimulatedDrives

    base = copy.deepcopy(default_scenario())
    base.controller.bandwidth_hz = 4.0
    base.can.eds = STANDARD
    base.can.require_homed = False  # a standard drive has no homed flag (0x2011): the run cannot tell, and is told
    channel = f"standard-{time.monotonic_ns()}"
    sc = hil_scenario(base, cycle_hz=50.0, transport="virtual", channel=channel, heartbeat_ms=100)
    drives = SimulatedDrives(can.Bus(interface="virtual", channel=channel), sc, q0=HOME_Q)
    assert 0x2010 not in drives.drives[1].node.object_dictionary  # the drives are what the EDS describes
    drives.start()
    try:
        res = run_reference(
            sc,
            reference_trajectory(HOME_Q, duration=1.0),
            HOME_Q,
            realtime=False,
            limits=SupervisionLimits(deadline_fraction=25.0),
            log_dir=tmp_path,
        )
    finally:
        drives.stop()
    assert res.fault is None and res.completed, (res.fault, res.stats)
    assert res.max_error < 2e-3  # the 0.3 rad move tracked (about 0.6 mrad with the echo as well)
    writes = _mapping_writes(res.can_log)
    for n in range(1, 8):
        # TPDO1 = statusword (0x6041, 16 bits) + position actual value (0x6064, 32); TPDO2 = 0x606C + 0x6077
        assert writes[(n, 0x1A00, 1)] == 0x60410010 and writes[(n, 0x1A00, 2)] == 0x60640020
        assert writes[(n, 0x1A01, 1)] == 0x606C0020 and writes[(n, 0x1A01, 2)] == 0x60770010
        assert writes[(n, 0x1A00, 0)] == 2 and writes[(n, 0x1A01, 0)] == 2
    assert not [v for v in writes.values() if v >> 16 == 0x2010]  # the manufacturer object is mapped nowhere
    tpdo_lengths = {len(m.data) for m in can.ASCReader(res.can_log) if m.is_rx and 0x181 <= m.arbitration_id <= 0x287}
    assert tpdo_lengths == {6}

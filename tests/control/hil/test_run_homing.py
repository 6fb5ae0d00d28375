"""Homing before a run, and a run that refuses joints whose drives do not report homed.

The real ``kejia-arm drives`` process in lock-step, started ``--unhomed`` (its joints power up without a home
position, 0x2011 = 0, as drives with incremental encoders do). What the master did is read from the ``.asc``
log with the SDO expedited-download layout written out here (command byte 0x23/0x27/0x2B/0x2F, index,
sub-index, value): the homing's 0x6060 = 6 and the bit 4 edge (0x6040 = 0x1F), the NMT start, the
controlwords of the run.
"""

from __future__ import annotations

import copy
from pathlib import Path

import can
import numpy as np
import pytest
import yaml

from kejia_arm.control.hil.hil_runner import DrivesProcess, hil_scenario, reference_trajectory, run_reference
from kejia_arm.control.scenario import default_scenario
from kejia_arm.errors import SafetyFault
from kejia_arm.paths import URDF_DIR
from kejia_arm.system.kinematics.dh import HOME_Q

pytestmark = pytest.mark.timeout(180)
RATE = 50.0


def _scenario(tmp_path: Path, **can_fields):
    s = copy.deepcopy(default_scenario())
    s.controller.bandwidth_hz = 4.0
    for k, v in can_fields.items():
        setattr(s.can, k, v)
    return s


def _run(s, tmp_path: Path):
    with DrivesProcess(q0=HOME_Q, lockstep=True, extra=["--unhomed"]) as dp:
        sc = hil_scenario(s, cycle_hz=RATE, tty=dp.tty, heartbeat_ms=50)
        return run_reference(sc, reference_trajectory(HOME_Q, duration=0.5), HOME_Q, log_dir=tmp_path, lockstep=True)


def _log(path: str) -> dict:
    out: dict = {"sdo": [], "nmt_start": None, "rpdo_cw": {n: [] for n in range(1, 8)}, "first_pos": [None] * 6}
    for i, m in enumerate(can.ASCReader(path)):
        d, cid = bytes(m.data), m.arbitration_id
        if m.is_rx:  # the first position each joint reports in a TPDO1 (statusword u16, position i32, ...)
            if 0x181 <= cid <= 0x186 and out["first_pos"][cid - 0x181] is None and len(d) >= 6:
                out["first_pos"][cid - 0x181] = int.from_bytes(d[2:6], "little", signed=True)
            continue
        if 0x601 <= cid <= 0x67F and len(d) == 8 and d[0] & 0xE3 == 0x23:
            size = 4 - (d[0] >> 2 & 3)
            out["sdo"].append((i, cid - 0x600, int.from_bytes(d[1:3], "little"), d[3],
                               int.from_bytes(d[4 : 4 + size], "little", signed=size == 4)))
        elif cid == 0 and d[:1] == b"\x01" and out["nmt_start"] is None:
            out["nmt_start"] = i
        elif 0x201 <= cid <= 0x207 or cid == 0x307:
            n = cid - 0x200 if cid < 0x300 else 7
            out["rpdo_cw"][n].append(int.from_bytes(d[:2], "little"))
    return out


def cpr_of(data: dict) -> np.ndarray:
    return np.array([j["encoder_counts"] for j in data["joints"]], dtype=float) / (2 * np.pi)


def _writes(log: dict, node: int, index: int) -> list[tuple[int, int]]:
    return [(i, v) for i, n, idx, _sub, v in log["sdo"] if n == node and idx == index]


def test_a_run_refuses_unhomed_joints_and_enables_nothing(tmp_path):
    res = _run(_scenario(tmp_path), tmp_path)
    assert isinstance(res.fault, SafetyFault) and not res.completed
    msg = str(res.fault)
    assert "\n" not in msg and "not homed" in msg and "not enabling any drive" in msg
    for j in range(1, 7):
        assert f"{j} (drive {j}: 0x2011 = 0)" in msg
    log = _log(res.can_log)
    assert log["nmt_start"] is None and not any(log["rpdo_cw"].values())  # never started, no PDO at all
    assert not any(v & 0x0F == 0x0F for _i, _n, idx, _s, v in log["sdo"] if idx == 0x6040)  # never enabled


def test_homing_only_some_joints_refuses_the_others_by_name(tmp_path):
    res = _run(_scenario(tmp_path, home_before_run=True, home_joints=[2, 3]), tmp_path)
    assert isinstance(res.fault, SafetyFault)
    msg = str(res.fault)
    assert "joints 1 (drive 1: 0x2011 = 0), 4 (drive 4" in msg and "2 (drive 2" not in msg and "3 (drive 3" not in msg
    log = _log(res.can_log)
    homed = {n for n in range(1, 7) if (n, 6) in {(nn, v) for _i, nn, idx, _s, v in log["sdo"] if idx == 0x6060}}
    assert homed == {2, 3}
    for n in (2, 3):
        cw = [v for _i, v in _writes(log, n, 0x6040)]
        assert 0x1F in cw and cw[cw.index(0x1F) - 1] == 0x0F and cw[-1] == 0x00  # bit 4 edge, disabled at the end
    assert log["nmt_start"] is None


def test_homing_before_the_run_then_the_run(tmp_path):
    """Method 37 (the current position is the home) with home_offset = -q0 in the drive parameter file: after the
    homing 0x6064 reads q0 again (CiA 402: the position at home is -0x607C), so the run starts where the arm is."""
    data = yaml.safe_load((URDF_DIR / "drives.yaml").read_text())
    for j, q in zip(data["joints"], HOME_Q, strict=True):
        j["homing_method"], j["home_offset"] = 37, float(-q)
    path = tmp_path / "drives_home37.yaml"
    path.write_text(yaml.safe_dump(data))
    s = _scenario(tmp_path, home_before_run=True)
    s.drive_parameters = str(path)
    res = _run(s, tmp_path)
    assert res.fault is None and res.completed, res.fault
    log = _log(res.can_log)
    # the homed reading is q0 to within 1 mrad (the drives hold the joints in their position loop while homing and
    # they give a little under gravity); a wrong 0x607C would be off by radians
    assert np.max(np.abs(np.array(log["first_pos"]) / cpr_of(data) - HOME_Q)) <= 1e-3
    cpr = cpr_of(data)
    for n in range(1, 7):
        modes = _writes(log, n, 0x6060)
        assert modes[0][1] == 6 and modes[-1][1] == 10 and modes[-1][0] < log["nmt_start"]  # homing, then CST
        cw = [v for _i, v in _writes(log, n, 0x6040)]
        assert 0x1F in cw and cw[cw.index(0x1F) - 1] == 0x0F
        (off,) = {v for _i, v in _writes(log, n, 0x607C)}  # one value, from the file, in counts
        assert off == round(-HOME_Q[n - 1] * cpr[n - 1])
        assert 0x0F in log["rpdo_cw"][n]  # enabled for the run


def test_require_homed_false_runs_unhomed_joints(tmp_path):
    res = _run(_scenario(tmp_path, require_homed=False), tmp_path)
    assert res.fault is None and res.completed


def test_drives_that_cannot_report_homed_are_refused_unless_allowed(tmp_path):
    """Drives with only CiA 301 / 402 objects (no 0x2011) cannot say they are homed: refused, naming it."""
    import time

    from kejia_arm.control.can.supervision import SupervisionLimits
    from kejia_arm.control.hil.simulated_drives import SimulatedDrives

    base = _scenario(tmp_path)
    base.can.eds = "cia402_standard_drive.eds"
    channel = f"unhomed-standard-{time.monotonic_ns()}"
    sc = hil_scenario(base, cycle_hz=RATE, transport="virtual", channel=channel, heartbeat_ms=100)
    drives = SimulatedDrives(can.Bus(interface="virtual", channel=channel), sc, q0=HOME_Q)
    drives.start()
    try:
        res = run_reference(sc, reference_trajectory(HOME_Q, duration=0.5), HOME_Q, realtime=False,
                            limits=SupervisionLimits(deadline_fraction=25.0), log_dir=tmp_path)
    finally:
        drives.stop()
    assert isinstance(res.fault, SafetyFault) and "1 (drive 1: no 0x2011)" in str(res.fault)
    log = _log(res.can_log)
    assert log["nmt_start"] is None and not any(log["rpdo_cw"].values())

"""Start-up of a real arm: the position read before enabling, the home offset 0x607C from the drive parameter
file (rad there, written in counts; the scenario's old ``can.home_offset`` in counts is refused), the
software position limits 0x607D from the URDF, and no drive enabled while a joint is outside its limits.

What the master wrote is read from the CAN log (SDO expedited downloads), the expected values computed
here from the URDF's XML and ``urdf/drives.yaml`` directly.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
import time

import can
import numpy as np
import pytest
import yaml

from kejia_arm.control import ports
from kejia_arm.control.can_station import CanRuntime, can_interface_of, make_can_station
from kejia_arm.control.hil.simulated_drives import SimulatedDrives
from kejia_arm.control.scenario import default_scenario
from kejia_arm.errors import SafetyFault
from kejia_arm.paths import URDF_DIR
from kejia_arm.system.kinematics.dh import HOME_Q

pytestmark = pytest.mark.timeout(120)
_chan = itertools.count()


def _cpr() -> np.ndarray:
    data = yaml.safe_load((URDF_DIR / "drives.yaml").read_text())
    return np.array([j["encoder_counts"] for j in data["joints"]], dtype=float) / (2 * math.pi)


def _urdf_limits(path) -> np.ndarray:
    text = open(path).read()
    out = []
    for i in range(1, 7):
        m = re.search(rf'<joint name="joint{i}".*?<limit lower="([^"]+)" upper="([^"]+)"', text, re.S)
        out.append((float(m.group(1)), float(m.group(2))))
    return np.array(out)


def _sdo_writes(log) -> list[tuple[int, int, int, int, int]]:
    """(frame index, node, index, subindex, value) of every expedited SDO download in the log."""
    out = []
    for k, m in enumerate(can.ASCReader(str(log))):
        d = bytes(m.data)
        if 0x601 <= m.arbitration_id <= 0x67F and not m.is_rx and len(d) == 8 and d[0] & 0xE3 == 0x23:
            size = 4 - (d[0] >> 2 & 3)
            value = int.from_bytes(d[4 : 4 + size], "little", signed=size == 4)
            out.append((k, m.arbitration_id - 0x600, int.from_bytes(d[1:3], "little"), d[3], value))
    return out


def _station(tmp_path, encoder_offset, home_offset):
    from pydrake.systems.analysis import Simulator

    s = copy.deepcopy(default_scenario())
    s.driver = "can"
    s.can.interface = "virtual"
    s.can.channel = f"start{next(_chan)}-{time.monotonic_ns()}"
    s.can.cycle_hz = 10.0
    if home_offset:  # the one source of 0x607C: the drive parameter file's home_offset, in rad
        data = yaml.safe_load((URDF_DIR / "drives.yaml").read_text())
        for j, c, cpr in zip(data["joints"], home_offset, _cpr(), strict=True):
            j["home_offset"] = float(float(c) / cpr)
        path = tmp_path / "drives_offset.yaml"
        path.write_text(yaml.safe_dump(data))
        s.drive_parameters = str(path)
    s.validate()
    drives = SimulatedDrives(
        can.Bus(interface="virtual", channel=s.can.channel), s, q0=HOME_Q, encoder_offset=encoder_offset
    )
    drives.start()
    st = make_can_station(s, CanRuntime(log_dir=tmp_path))
    hw = can_interface_of(st)
    hw.realtime = False
    sim = Simulator(st)
    for name in ports.INPUTS:
        st.GetInputPort(name).FixValue(sim.get_mutable_context(), np.zeros(st.GetInputPort(name).size()))
    return s, drives, st, hw, sim


def test_home_offset_and_software_limits_are_written_before_the_start(tmp_path):
    offset = [1000, -2000, 300000, 0, 5, -7]
    s, drives, st, hw, sim = _station(tmp_path, offset, offset)
    try:
        sim.Initialize()
        q = st.GetOutputPort(ports.ARM_POSITION_MEASURED).Eval(sim.get_context())
    finally:
        hw.close()
        drives.stop()
    cpr = _cpr()
    assert np.all(np.abs(q - HOME_Q) <= 0.5 / cpr + 1e-12)  # read through the offset, to half a count
    lim = _urdf_limits(s.arm_urdf())
    writes = _sdo_writes(hw.can_log)
    frames = list(can.ASCReader(str(hw.can_log)))
    nmt_start = next(k for k, m in enumerate(frames) if m.arbitration_id == 0 and bytes(m.data) == b"\x01\x00")
    for i in range(6):
        n = i + 1
        w = {(idx, sub): (k, v) for k, node, idx, sub, v in writes if node == n}
        assert w[(0x607C, 0)][1] == offset[i]
        assert w[(0x607D, 1)][1] == math.floor(lim[i, 0] * cpr[i])
        assert w[(0x607D, 2)][1] == math.ceil(lim[i, 1] * cpr[i])
        assert max(k for k, _ in w.values()) < nmt_start


def test_the_scenarios_old_home_offset_in_counts_is_refused_naming_the_one_source():
    from kejia_arm.errors import ScenarioError

    s = copy.deepcopy(default_scenario())
    s.can.home_offset = [0, 0, 0, 0, 0, 1]
    with pytest.raises(ScenarioError) as e:
        s.validate()
    msg = str(e.value)
    assert "can.home_offset" in msg and "home_offset (rad)" in msg and "drives.yaml" in msg and "\n" not in msg


def test_no_drive_is_enabled_with_a_joint_outside_its_limits(tmp_path):
    """The encoder of joint 3 reads 0.2 rad more than it should (no home offset set): -1.458 rad, above the
    URDF's -pi/2 upper limit. Nothing is started; the drives stay switch-on-disabled."""
    cpr = _cpr()
    offset = [0, 0, int(round(0.2 * cpr[2])), 0, 0, 0]
    _s, drives, _st, hw, sim = _station(tmp_path, offset, [])
    try:
        with pytest.raises(SafetyFault) as e:
            sim.Initialize()
    finally:
        hw.close()
        drives.stop()
    msg = str(e.value)
    assert e.value.node == 3 and "joint 3" in msg and "outside its limits" in msg and "not enabling" in msg
    assert "\n" not in msg
    frames = list(can.ASCReader(str(hw.can_log)))
    assert not [m for m in frames if m.arbitration_id == 0 and bytes(m.data)[:1] == b"\x01"]  # no NMT start
    assert not [m for m in frames if 0x201 <= m.arbitration_id <= 0x37F]  # no RPDO: no controlword at all
    assert all(v == "SWITCH ON DISABLED" for v in hw.stop_states.values()), hw.stop_states


def test_every_node_answers_after_the_start_before_the_first_sync(tmp_path):
    """After the NMT start and before the first SYNC, each node is asked for its error register (0x1001) by SDO and
    answers: a drive handles its frames in order, so the cycles begin once every drive has acted on the start."""
    from kejia_arm.control.can.canopen_drive import ALL_NODES

    s, drives, st, hw, sim = _station(tmp_path, None, None)
    try:
        sim.Initialize()
        sim.AdvanceTo(0.35)  # a few cycles
    finally:
        hw.close()
        drives.stop()
    frames = list(can.ASCReader(str(hw.can_log)))
    nmt_start = next(k for k, m in enumerate(frames) if m.arbitration_id == 0 and bytes(m.data) == b"\x01\x00")
    first_sync = next(k for k, m in enumerate(frames) if m.arbitration_id == 0x80)
    assert nmt_start < first_sync
    between = frames[nmt_start + 1 : first_sync]
    for n in ALL_NODES:
        ask = [k for k, m in enumerate(between)
               if m.arbitration_id == 0x600 + n and bytes(m.data)[:4] == b"\x40\x01\x10\x00"]
        told = [k for k, m in enumerate(between)
                if m.arbitration_id == 0x580 + n and bytes(m.data)[0] & 0xE0 == 0x40
                and bytes(m.data)[1:4] == b"\x01\x10\x00"]
        assert len(ask) == 1 and len(told) == 1 and ask[0] < told[0], (n, ask, told)
        assert bytes(between[told[0]].data)[4] == 0  # no error registered on a healthy drive

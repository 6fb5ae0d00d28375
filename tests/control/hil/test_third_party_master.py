"""python-canopen's own CiA 402 node (``canopen.profiles.p402.BaseNode402``) as the master of the simulated
drives, over the slcan pseudo-terminal exactly as ``kejia-arm drives`` offers it: set-up from the drives' own
PDO maps (``setup_402_state_machine``), the power states by controlword in an RPDO, the operation mode by SDO
and its display 0x6061, and ``homing()`` in mode 6 with current-position, home-switch and index-pulse methods.

Lock-step: the drives run in this process in lock-step, and the SYNC comes from :class:`_SyncPump`, which
sends the RPDOs the library writes its controlword into and a SYNC, then waits until every operational drive
has answered with its TPDOs before the next. Nothing waits for a wall-clock period; the library's own time-outs
are raised to tens of seconds, safety nets only. Every test ends with every drive in SWITCH ON DISABLED.
"""

from __future__ import annotations

import threading

import can
import canopen
import numpy as np
import pytest
from canopen.profiles.p402 import BaseNode402

from kejia_arm.control.can.canopen_drive import ALL_NODES, ARM_NODES, EDS_PATH
from kejia_arm.control.hil.simulated_drives import SimulatedDrives
from kejia_arm.control.hil.simulated_homing import SW_HOMING_ATTAINED, SW_HOMING_ERROR, SW_TARGET_REACHED
from kejia_arm.control.hil.slcan_emulator import SlcanAdapterBus

pytestmark = pytest.mark.timeout(600)
SAFETY_NET_S = 60.0  # the longest any one wait may take before the test calls it a hang
CPR = 1e6 / (2 * np.pi)  # counts per rad of the packaged joints (urdf/drives.yaml)


class _SyncPump(can.Listener):
    """One cycle after the other: the chosen RPDOs as the library holds them, a SYNC, then wait for the TPDOs of
    every operational drive. The next cycle starts when the last one is answered, not on a clock."""

    def __init__(self, network: canopen.Network, expected_tpdos: int) -> None:
        self.network = network
        self.expected = expected_tpdos
        self.rpdos: list = []
        self.cycles = 0
        self.error = ""
        self._answers = 0
        self._cond = threading.Condition()
        self._stop = threading.Event()
        network.notifier.add_listener(self)
        self._thread = threading.Thread(target=self._run, daemon=True)

    # can.Listener's interface (the notifier calls these)
    def on_message_received(self, msg: can.Message) -> None:
        if 0x181 <= msg.arbitration_id <= 0x2FF and not msg.is_remote_frame:
            with self._cond:
                self._answers += 1
                self._cond.notify_all()

    def on_error(self, exc: Exception) -> None:
        self.error = str(exc)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(SAFETY_NET_S)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._cond:
                self._answers = 0
            for pdo in self.rpdos:
                pdo.transmit()
            self.network.sync.transmit()
            with self._cond:
                if not self._cond.wait_for(lambda: self._answers >= self.expected, SAFETY_NET_S):
                    self.error = f"SYNC {self.cycles + 1}: {self._answers} of {self.expected} TPDOs"
                    return
            self.cycles += 1


@pytest.fixture
def rig():
    """In-process lock-step drives behind the slcan emulator; python-canopen on python-can's slcan interface."""
    from kejia_arm.control.scenario import default_scenario
    from kejia_arm.system.kinematics.dh import HOME_Q

    adapter = SlcanAdapterBus()
    # unhomed at power-up (incremental encoders): the homing test sees 0x2011 go from 0 to 1
    drives = SimulatedDrives(adapter, default_scenario(), q0=HOME_Q, adapter=adapter, lockstep=True, homed=False)
    drives.start()
    bus = can.Bus(interface="slcan", channel=adapter.tty_path, bitrate=1_000_000)
    network = canopen.Network(bus)
    network.connect()
    nodes = {}
    for n in ALL_NODES:
        node = BaseNode402(n, str(EDS_PATH))
        node.sdo.RESPONSE_TIMEOUT = 5.0
        for name in ("TIMEOUT_SWITCH_STATE_SINGLE", "TIMEOUT_SWITCH_STATE_FINAL", "TIMEOUT_CHECK_TPDO"):
            setattr(node, name, SAFETY_NET_S)
        node.TIMEOUT_SWITCH_OP_MODE = SAFETY_NET_S
        network.add_node(node)
        node.nmt.state = "PRE-OPERATIONAL"  # the drives are; canopen's record of it (their boot-up went unheard)
        nodes[n] = node
    pump = _SyncPump(network, 2 * len(ALL_NODES))
    try:
        yield drives, network, nodes, pump
    finally:
        try:
            for node in nodes.values():  # whatever happened: every drive disabled, by SDO (no SYNC needed)
                node.sdo[0x6040].raw = 0
        finally:
            pump.stop()
            network.disconnect()
            drives.stop()
            adapter.shutdown()
    assert all(drives.drives[n].sm.state.value == "SWITCH ON DISABLED" for n in ALL_NODES)


def _start(network, nodes, pump, *, period_ms: int = 5) -> None:
    for node in nodes.values():
        node.sdo[0x60C2][1].raw = period_ms  # the drives' cycle, ms (0x60C2 sub 2 is -3)
    for node in nodes.values():
        node.nmt.state = "OPERATIONAL"
    pump.start()


@pytest.mark.parametrize("controlword_pdo", ["rpdo1", "rpdo2-only", "rpdo1-event"])
def test_basenode402_enables_and_disables_every_drive(rig, controlword_pdo):
    """Every drive enabled and disabled by BaseNode402, in the mode it is in (CST for the joints, CSP for the
    gripper), with the controlword in RPDO1; or, RPDO1 disabled, in RPDO2 (0x300 + node, the CSP set): a drive
    applies every enabled RPDO it receives; or in RPDO1 made event-driven (transmission type 255: the library
    sends it as it writes it, the drive applies it on reception, the SYNC only brings the statusword back).
    0x6061 shows the mode 0x6060 holds."""
    drives, network, nodes, pump = rig
    for n, node in nodes.items():
        if controlword_pdo == "rpdo2-only":
            node.sdo[0x1400][1].raw = 0x80000000 | (0x200 + n)  # RPDO1 not valid
        if controlword_pdo == "rpdo1-event":
            node.sdo[0x1400][2].raw = 255
        node.setup_402_state_machine()
        pdo = node.rpdo_pointers[0x6040].pdo_parent
        assert pdo.cob_id == (0x300 if controlword_pdo == "rpdo2-only" else 0x200) + n
        if controlword_pdo == "rpdo2-only":  # the CSP set's other objects: hold where the joint is, full torque
            pdo["Target position"].raw = node.sdo[0x6064].raw
            pdo["Max torque"].raw = 1000
        if controlword_pdo == "rpdo1-event":
            assert not pdo.is_periodic
        else:
            pump.rpdos.append(pdo)
        mode = node.sdo[0x6060].raw
        assert node.sdo[0x6061].raw == mode == (8 if n not in ARM_NODES else 10)
    _start(network, nodes, pump)
    for n, node in nodes.items():
        node.state = "OPERATION ENABLED"
        assert node.state == "OPERATION ENABLED" and drives.drives[n].sm.state.value == "OPERATION ENABLED"
        node.state = "SWITCH ON DISABLED"
        assert node.state == "SWITCH ON DISABLED"
    assert pump.error == ""
    assert drives.syncs == pump.cycles or drives.syncs == pump.cycles + 1  # the one in flight when read


#: joint -> homing method: current position (37, 35), positive home switch (20: home on its active side, 19: on
#: its inactive side), index pulse (34 positive, 33 negative)
METHODS = {1: 37, 2: 35, 3: 20, 4: 34, 5: 19, 6: 33}


def test_basenode402_homes_every_joint(rig):
    """BaseNode402.homing() on each joint with the method of :data:`METHODS` set by SDO (0x6098), then the
    drive disabled. The home position each drive latched is the signal's exact encoder count (the switch edge
    of urdf/drives.yaml, a multiple of the 10 000-count index pitch in the search direction, the position where
    it started), 0x2011 reports it homed, 0x6064 reads from it, and the statusword says completed (bits 12, 10)."""
    drives, network, nodes, pump = rig
    params = drives.params
    for node in nodes.values():
        node.setup_402_state_machine()
        pump.rpdos.append(node.rpdo_pointers[0x6040].pdo_parent)
    _start(network, nodes, pump, period_ms=10)
    for n, method in METHODS.items():
        node, d = nodes[n], drives.drives[n]
        assert d.homing is not None and not d.homing.homed and node.sdo[0x2011].raw == 0
        node.sdo[0x6098].raw = method
        q_start = float(drives.sim.positions()[0][n - 1])
        assert node.homing(timeout=SAFETY_NET_S), f"joint {n}: method {method} did not complete"
        while node.check_statusword() & SW_TARGET_REACHED == 0:  # attained; the axis still stopping (0x609A)
            assert node.statusword & SW_HOMING_ATTAINED
        sw = node.statusword
        assert sw & (SW_HOMING_ATTAINED | SW_TARGET_REACHED | SW_HOMING_ERROR) == SW_HOMING_ATTAINED | SW_TARGET_REACHED
        assert node.sdo[0x2011].raw == 1 and node.op_mode == "HOMING"
        home = d.homing.home_count
        if method in (35, 37):  # where the joint was at the start edge: held by the position loop under gravity
            assert abs(home - q_start * CPR) <= 200
        elif method in (19, 20):
            assert home == round(params.home_switch[n - 1] * CPR)
        else:
            assert home % 10_000 == 0 and (home > q_start * CPR if method == 34 else home < q_start * CPR)
            assert abs(home - q_start * CPR) <= 10_000
        node.state = "SWITCH ON DISABLED"
        # the SYNCs go on in real time and a disabled joint may still move (the brake closes after its delay):
        # 0x6064 is the position of the last SYNC before the SDO answer, between the plant's before and after it
        q0 = round(float(drives.sim.positions()[0][n - 1]) * CPR) - home
        reported = node.sdo[0x6064].raw
        q1 = round(float(drives.sim.positions()[0][n - 1]) * CPR) - home
        assert min(q0, q1) - 2 <= reported <= max(q0, q1) + 2, (q0, reported, q1)
    assert pump.error == ""


def test_a_homing_that_cannot_find_its_switch_reports_an_error(rig):
    """The software limits 0x607D (as a master writes them) end the search before the switch: BaseNode402's
    homing() fails, the statusword says homing error with the axis at rest (bits 13 and 10), the drive is not
    homed."""
    drives, network, nodes, pump = rig
    n = 5  # method 19 searches upwards from 1.571 rad for the switch at 1.7 rad
    node = nodes[n]
    here = node.sdo[0x6064].raw
    node.sdo[0x607D][1].raw = here - 1000
    node.sdo[0x607D][2].raw = here + int(0.05 * CPR)
    for m in nodes.values():
        m.setup_402_state_machine()
        pump.rpdos.append(m.rpdo_pointers[0x6040].pdo_parent)
    _start(network, nodes, pump, period_ms=10)
    node.sdo[0x6098].raw = 19
    assert not node.homing(timeout=SAFETY_NET_S)
    node.check_statusword()
    while node.statusword & SW_TARGET_REACHED == 0:  # stopping with 0x609A, then at rest
        node.check_statusword()
    assert node.statusword & (SW_HOMING_ATTAINED | SW_HOMING_ERROR) == SW_HOMING_ERROR
    assert node.sdo[0x2011].raw == 0 and not drives.drives[n].homing.homed
    node.state = "SWITCH ON DISABLED"

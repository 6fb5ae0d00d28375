"""Any python-can adapter by python-can's names, options and configuration file, checked when the scenario
loads; and drive parameters from a file the user names, range-checked at load.

Where this machine has no such adapter, python-can's own backend class lookup
(``can.interface._get_class_for_interface``) is intercepted: everything above it (scenario, station,
``can.Bus``) is the real code, and the class it returns records the arguments it was built with.
"""

from __future__ import annotations

import copy
import itertools
import textwrap
import time

import can
import numpy as np
import pytest
import yaml

from kejia_arm.control.can.can_transport import (
    INTERFACES,
    BusConfig,
    bus_config_of,
    open_bus,
    socketcan_bitrate,
)
from kejia_arm.control.scenario import default_scenario, load_scenario
from kejia_arm.errors import ModelError, ScenarioError, TransportError
from kejia_arm.system.model.drive_parameters import DRIVES_FILE, load_drive_parameters

pytestmark = pytest.mark.timeout(120)
_chan = itertools.count()


def _scenario_text(interface: str, channel: str, extra: str = "") -> str:
    return f"driver: can\ncan:\n  interface: {interface!r}\n  channel: {channel!r}\n{extra}"


def test_every_python_can_interface_is_accepted_or_refused_in_one_line_at_load():
    assert set(INTERFACES) == set(can.interfaces.VALID_INTERFACES)
    channel_for = {"udp_multicast": "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173", "socketcand": "can0"}
    accepted, refused = [], []
    for name in INTERFACES:
        text = _scenario_text(name, channel_for.get(name, "kejia-test-channel"))
        try:
            s = load_scenario(text=text)
        except ScenarioError as e:
            msg = str(e)
            assert "\n" not in msg and "field 'can.interface'" in msg and repr(name) in msg, msg
            refused.append(name)
        else:
            assert s.can.interface == name
            accepted.append(name)
    # the in-process and network ones need nothing local; pcan / kvaser have no library or device here
    assert {"virtual", "udp_multicast"} <= set(accepted)
    assert {"pcan", "kvaser", "socketcan", "slcan"} <= set(refused)
    with pytest.raises(ScenarioError, match=r"unknown CAN interface 'pcan-usb'; python-can knows .*pcan"):
        load_scenario(text=_scenario_text("pcan-usb", "x"))
    # a simulated run does not need the adapter; the name is still checked
    assert load_scenario(text="can:\n  interface: pcan\n").can.interface == "pcan"
    with pytest.raises(ScenarioError, match="unknown CAN interface"):
        load_scenario(text="can:\n  interface: pcan-usb\n")


class _RecordingBackend(can.BusABC):
    """Stands in for a vendor backend class: records its arguments, then fails as a missing device does."""

    built: list[tuple[tuple, dict]] = []

    def __init__(self, *args, **kwargs):
        type(self).built.append((args, kwargs))
        raise can.CanInitializationError("PCAN_USBBUS1: device not found (recorded)")

    def send(self, msg, timeout=None):  # never reached: the constructor fails first
        raise AssertionError("send on a bus that was never built")

    @staticmethod
    def _detect_available_configs():
        return [{"interface": "pcan", "channel": "PCAN_USBBUS1"}]


def test_pcan_construction_reaches_python_can_with_the_scenario_arguments(monkeypatch, tmp_path):
    import can.interface as ci
    from pydrake.systems.analysis import Simulator

    from kejia_arm.control import ports
    from kejia_arm.control.can_station import CanRuntime, can_interface_of, make_can_station

    looked_up: list[str] = []
    real_lookup = ci._get_class_for_interface

    def lookup(name):
        looked_up.append(name)
        return _RecordingBackend if name == "pcan" else real_lookup(name)

    _RecordingBackend.built = []
    text = _scenario_text(
        "pcan", "PCAN_USBBUS1", "  bitrate: 500000\n  cycle_hz: 100\n  options: {auto_reset: true, fd: false}\n"
    )
    with pytest.raises(ScenarioError, match="python-can finds no adapter"):
        load_scenario(text=text)  # the real lookup: no PCAN-Basic library here
    monkeypatch.setattr(ci, "_get_class_for_interface", lookup)
    s = load_scenario(text=text)  # the intercepted backend's detection lists the channel
    st = make_can_station(s, CanRuntime(log_dir=tmp_path))
    sim = Simulator(st)
    for name in ports.INPUTS:
        st.GetInputPort(name).FixValue(sim.get_mutable_context(), np.zeros(st.GetInputPort(name).size()))
    with pytest.raises(TransportError) as e:
        sim.Initialize()
    can_interface_of(st).close()
    assert looked_up.count("pcan") >= 2, looked_up  # at load (detection) and in can.Bus
    assert _RecordingBackend.built == [
        (("PCAN_USBBUS1",), {"bitrate": 500000, "auto_reset": True, "fd": False})
    ]
    msg = str(e.value)
    assert "\n" not in msg and "pcan" in msg and "PCAN_USBBUS1" in msg and "device not found" in msg


def test_reserved_and_unknown_options_are_refused_at_load():
    with pytest.raises(ScenarioError, match=r"'bitrate' has its own field \(can.bitrate\)"):
        load_scenario(text="can:\n  options: {bitrate: '500000'}\n")
    with pytest.raises(ScenarioError, match="expected a mapping"):
        load_scenario(text="can:\n  options: [fd]\n")


def test_python_can_configuration_file_and_section(tmp_path):
    chan = f"cfg{next(_chan)}-{time.monotonic_ns()}"
    conf = tmp_path / "can.conf"
    conf.write_text(
        textwrap.dedent(
            f"""\
            [default]
            interface = pcan
            channel = PCAN_USBBUS1
            [arm]
            interface = virtual
            channel = {chan}
            bitrate = 500000
            receive_own_messages = False
            """
        )
    )
    head = f"driver: can\ncan:\n  interface: ''\n  channel: ''\n  config_file: {conf}\n"
    s = load_scenario(text=head + "  config_context: arm\n")
    cfg = bus_config_of(s.can)
    assert (cfg.transport, cfg.channel, cfg.bitrate) == ("virtual", chan, 500000)
    assert dict(cfg.options) == {"receive_own_messages": False}
    bus = open_bus(cfg)
    peer = can.Bus(interface="virtual", channel=chan)
    try:
        bus.send(can.Message(arbitration_id=0x80, data=b"", is_extended_id=False))
        got = peer.recv(2.0)
    finally:
        bus.shutdown()
        peer.shutdown()
    assert got is not None and got.arbitration_id == 0x80 and got.dlc == 0
    # the default section names pcan: refused at load in one line
    with pytest.raises(ScenarioError) as e:
        load_scenario(text=f"driver: can\ncan:\n  interface: ''\n  channel: ''\n  config_file: {conf}\n")
    assert "\n" not in str(e.value) and "field 'can.config_file'" in str(e.value) and "'pcan'" in str(e.value)
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(text=f"can:\n  interface: ''\n  config_file: {tmp_path / 'none.conf'}\n")
    empty = tmp_path / "empty.conf"
    empty.write_text("[default]\n")
    with pytest.raises(ScenarioError, match="names no interface"):
        load_scenario(text=f"can:\n  interface: ''\n  config_file: {empty}\n")


def test_socketcan_bitrate_is_read_from_the_link():
    # the shape of `ip -details -json link show dev can0` for a CAN link (iproute2 6.x)
    out = (
        '[{"ifindex":5,"ifname":"can0","link_type":"can","linkinfo":{"info_kind":"can","info_data":'
        '{"state":"ERROR-ACTIVE","bittiming":{"bitrate":500000,"sample_point":"0.875"}}}}]'
    )
    assert socketcan_bitrate(out, "can0") == 500000
    assert socketcan_bitrate(out, "can1") is None and socketcan_bitrate("not json", "can0") is None
    assert BusConfig("socketcan", "can0", 500_000).bus_kwargs() == {"interface": "socketcan", "channel": "can0"}


# ---------------------------------------------------------------- drive parameters from a named file
def _drives_file(tmp_path, edit=None, name="drives.yaml"):
    data = yaml.safe_load(DRIVES_FILE.read_text())
    if edit is not None:
        edit(data)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_drive_parameter_file_is_range_checked(tmp_path):
    cases = {
        "effort in mN m": lambda d: d["joints"][1].update(effort=28000.0),
        "negative inertia": lambda d: d["joints"][0].update(rotor_inertia=-1e-5),
        "nan velocity": lambda d: d["joints"][2].update(velocity=float("nan")),
        "fractional counts": lambda d: d["joints"][3].update(encoder_counts=1000.5),
        "string ratio": lambda d: d["joints"][4].update(gear_ratio="100"),
        "bool jerk": lambda d: d["joints"][5].update(jerk=True),
        "unknown field": lambda d: d["joints"][0].update(gear=100),
        "unknown top": lambda d: d.update(motors=[]),
        "gripper stroke": lambda d: d["gripper"].update(stroke=2.0),
        "gripper missing": lambda d: d["gripper"].pop("velocity"),
    }
    for what, edit in cases.items():
        p = _drives_file(tmp_path, edit, f"{what.replace(' ', '_')}.yaml")
        with pytest.raises(ModelError) as e:
            load_drive_parameters(p)
        assert "\n" not in str(e.value) and str(p) in str(e.value), what
        with pytest.raises(ScenarioError, match="field 'drive_parameters'"):
            load_scenario(text=f"drive_parameters: {p}\n")
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"joints: [\xe9]\n")
    with pytest.raises(ModelError, match="not UTF-8"):
        load_drive_parameters(bad)


def test_drive_parameters_from_a_file_reach_the_plant_and_the_drives(tmp_path):
    """Gear ratio 120, 2^20 counts per joint turn and 20 N m on joint 2: the plant's URDF carries the
    effort, and the master's scaling, read by SDO from the simulated drives' 0x608F / 0x6091, gives
    the counts per radian the file says."""
    from pydrake.systems.analysis import Simulator

    from kejia_arm.control import ports
    from kejia_arm.control.can_station import CanRuntime, can_interface_of, make_can_station
    from kejia_arm.control.hil.simulated_drives import SimulatedDrives
    from kejia_arm.system.kinematics.dh import HOME_Q
    from kejia_arm.system.model.drake_model import load_arm_plant

    def edit(d):
        for j in d["joints"]:
            j["gear_ratio"], j["encoder_counts"] = 120, 2**20
        d["joints"][1]["effort"] = 20.0

    p = _drives_file(tmp_path, edit)
    s = copy.deepcopy(default_scenario())
    s.drive_parameters = str(p)
    s.validate()
    arm = load_arm_plant(s.arm_urdf())
    effort = [arm.plant.get_joint_actuator(a).effort_limit() for a in arm.plant.GetJointActuatorIndices()][:6]
    assert effort[1] == 20.0 and effort[0] == 28.0
    s.driver = "can"
    s.can.channel = f"params{next(_chan)}-{time.monotonic_ns()}"
    s.can.cycle_hz = 50.0
    drives = SimulatedDrives(can.Bus(interface="virtual", channel=s.can.channel), s, q0=HOME_Q)
    drives.start()
    st = make_can_station(s, CanRuntime(log_dir=tmp_path))
    hw = can_interface_of(st)
    sim = Simulator(st)
    for name in ports.INPUTS:
        st.GetInputPort(name).FixValue(sim.get_mutable_context(), np.zeros(st.GetInputPort(name).size()))
    try:
        sim.Initialize()
        q = st.GetOutputPort(ports.ARM_POSITION_MEASURED).Eval(sim.get_context())
    finally:
        hw.close()
        drives.stop()
    for n in hw.master.arm_nodes:
        assert hw.master.scaling[n].counts_per_unit == pytest.approx(2**20 / (2 * np.pi), rel=1e-12)
    assert hw.master.effort[1] == 20.0
    # the initial position read by SDO, quantized to 2^20 counts per turn
    assert np.max(np.abs(q - HOME_Q)) <= np.pi / 2**20 + 1e-12

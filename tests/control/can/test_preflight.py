"""The pre-flight check: every sample of a trajectory against the limits the drives hold.

The check (``control/can/preflight.py``, vectorised over the samples) is compared with a scalar
computation written here from the definitions (CiA 402 units: counts, counts/s, rpm, per mille), on seeded
random trajectories and limits placed so that about half of them exceed something. Then the master's
pre-flight over CAN: the simulated drives in this process on python-can's virtual bus, one drive given a
tighter limit by SDO than the planner's; the run is refused naming it, and the CAN log shows that nothing
was started and every drive reports SWITCH ON DISABLED. A normal run passes.
"""

from __future__ import annotations

import copy
import itertools
import math
import os
import time

import can
import numpy as np
import pytest

from kejia_arm.control.can.preflight import (
    CODE_PREFLIGHT,
    DriveLimits,
    TrajectorySamples,
    check_trajectory,
)
from kejia_arm.errors import InputError, SafetyFault

pytestmark = pytest.mark.timeout(300)
_chan = itertools.count()
PERIOD = 0.02


def _random_case(rng: np.random.Generator) -> tuple[TrajectorySamples, list[DriveLimits], float]:
    n = int(rng.integers(1, 30))
    cpr = rng.uniform(1e3, 1e6, 6)
    gear = rng.choice([1.0, 50.0, 100.0, 160.0], 6)
    rated = rng.uniform(1e3, 5e4, 6)  # mN m
    q_lim = rng.uniform(0.5, 3.0, (6, 2)) * np.array([-1.0, 1.0])
    v_lim = rng.uniform(0.5, 3.0, 6)
    rpm_lim = v_lim * gear * 60 / (2 * math.pi) * rng.uniform(0.9, 1.3, 6)
    tau_lim = rng.uniform(0.3, 1.0, 6) * rated / 1e3  # N m
    # samples well inside (90 % of each limit), then in most cases one sample of one joint pushed to within
    # 1 % of one of its limits, on either side of it
    u = rng.uniform(-0.9, 0.9, (n, 6))
    q = np.where(u < 0, -u * q_lim[:, 0], u * q_lim[:, 1])
    v_max = np.minimum(v_lim, rpm_lim * 2 * math.pi / (60 * gear))
    v = rng.uniform(-0.9, 0.9, (n, 6)) * v_max
    tau = rng.uniform(-0.9, 0.9, (n, 6)) * tau_lim
    if rng.random() < 0.7:
        k, i, f = int(rng.integers(n)), int(rng.integers(6)), rng.uniform(0.99, 1.01)
        what = rng.integers(5)
        if what == 0:
            q[k, i] = q_lim[i, 0] * f
        elif what == 1:
            q[k, i] = q_lim[i, 1] * f
        elif what == 2:
            v[k, i] = v_lim[i] * f * rng.choice([-1, 1])
        elif what == 3:
            v[k, i] = rpm_lim[i] * 2 * math.pi / (60 * gear[i]) * f * rng.choice([-1, 1])
        else:
            tau[k, i] = tau_lim[i] * f * rng.choice([-1, 1])
    drives = []
    for i in range(6):
        period = PERIOD if rng.random() > 0.02 else PERIOD * 2
        drives.append(
            DriveLimits(
                i + 1,
                i + 1,
                float(cpr[i]),
                float(gear[i]),
                float(rated[i]),
                math.floor(q_lim[i, 0] * cpr[i]),
                math.ceil(q_lim[i, 1] * cpr[i]),
                int(v_lim[i] * cpr[i]),
                int(rpm_lim[i]),
                int(tau_lim[i] * 1e6 / rated[i]),
                period,
            )
        )
    return TrajectorySamples.of(np.arange(n) * 1e-3, q, v, tau), drives, PERIOD


def _violations(s: TrajectorySamples, drives: list[DriveLimits], period: float) -> dict[tuple[int, str], float]:
    """(joint, object) -> the largest excess as a share of the limit, from the definitions, sample by sample."""
    out: dict[tuple[int, str], float] = {}

    def note(key: tuple[int, str], value: float, limit: float) -> None:
        share = abs(value - limit) / max(abs(limit), 1.0)
        out[key] = max(out.get(key, 0.0), share)

    for d in drives:
        i = d.joint - 1
        for k in range(s.t.size):
            counts = round(float(s.q[k, i]) * d.counts_per_rad)
            if counts < d.position_min:
                note((d.joint, "0x607D.1"), counts, d.position_min)
            if counts > d.position_max:
                note((d.joint, "0x607D.2"), counts, d.position_max)
            speed_counts = abs(float(s.v[k, i])) * d.counts_per_rad
            if speed_counts > d.max_profile_velocity:
                note((d.joint, "0x607F"), speed_counts, d.max_profile_velocity)
            rpm = abs(float(s.v[k, i])) * d.gear_ratio * 60.0 / (2.0 * math.pi)
            if rpm > d.max_motor_speed:
                note((d.joint, "0x6080"), rpm, d.max_motor_speed)
            permille = abs(float(s.tau[k, i])) * 1e6 / d.rated_mNm
            if permille > d.max_torque:
                note((d.joint, "0x6072"), permille, d.max_torque)
        if abs(d.interpolation_period_s - period) > 1e-9:
            note((d.joint, "0x60C2"), d.interpolation_period_s, period)
    return out


def test_the_check_refuses_exactly_when_a_sample_exceeds_a_limit():
    """5000 seeded random cases (1 to 29 samples each): refused iff the scalar computation finds an excess,
    the same set of (joint, object) refused, and the binding item is the largest excess (to 1e-9 relative)."""
    rng = np.random.default_rng(20261224)
    refused = 0
    for _ in range(5000):
        s, drives, period = _random_case(rng)
        rep = check_trajectory(s, drives, sync_period_s=period)
        want = _violations(s, drives, period)
        assert rep.ok == (not want)
        assert {(i.joint, i.object) for i in rep.failed} == set(want)
        if want:
            refused += 1
            b = rep.binding
            assert b is not None and want[(b.joint, b.object)] == pytest.approx(max(want.values()), rel=1e-9)
            line = rep.refusal()
            assert f"joint {b.joint}" in line and b.object in line and "\n" not in line
    assert 1500 < refused < 3500  # both outcomes are well represented


def _inside() -> tuple[TrajectorySamples, list[DriveLimits]]:
    t = np.linspace(0, 1, 101)
    q = 0.5 * np.sin(np.outer(t, np.ones(6)))
    v = 0.5 * np.cos(np.outer(t, np.ones(6)))
    tau = np.full((101, 6), 5.0)
    cpr = 1e6 / (2 * math.pi)
    drives = [
        DriveLimits(j, j, cpr, 100.0, 28000.0, int(-1.0 * cpr), int(1.0 * cpr), int(2.0 * cpr), 3000, 1000, PERIOD)
        for j in range(1, 7)
    ]
    return TrajectorySamples.of(t, q, v, tau), drives


@pytest.mark.parametrize(
    "obj, change",
    [
        ("0x607D.1", {"position_min": 0}),  # q goes from 0 up: 0 counts is within; -1 below is not
        ("0x607D.2", {"position_max": 50_000}),  # q reaches 0.42 rad = 66 925 counts
        ("0x607F", {"max_profile_velocity": 50_000}),
        ("0x6080", {"max_motor_speed": 300}),
        ("0x6072", {"max_torque": 150}),
        ("0x60C2", {"interpolation_period_s": 0.01}),
    ],
)
def test_a_refusal_for_each_checked_object_names_joint_object_value_and_limit(obj, change):
    s, drives = _inside()
    assert check_trajectory(s, drives, sync_period_s=PERIOD).ok
    if obj == "0x607D.1":
        s = TrajectorySamples.of(s.t, s.q - 1e-5, s.v, s.tau)  # 2 counts below 0 at the start
    d = drives[2]
    drives[2] = DriveLimits(**{**d.__dict__, **change})
    rep = check_trajectory(s, drives, sync_period_s=PERIOD)
    assert not rep.ok and [(i.joint, i.object) for i in rep.failed] == [(3, obj)]
    line = rep.refusal()
    b = rep.binding
    assert line.startswith(f"pre-flight refused: joint 3 (drive 3): {obj} ")
    ((key, limit),) = change.items()
    if obj == "0x60C2":
        assert (b.value, b.limit) == (0.01, PERIOD) and "0.01 s differs from the SYNC period 0.02 s" in line
    else:
        assert b.limit == limit and f"the limit {limit} " in line


def test_the_bus_load_item_and_objects_the_drive_lacks():
    s, drives = _inside()
    rep = check_trajectory(s, drives, sync_period_s=PERIOD, bus_load=0.8, bus_load_bound=0.7)
    assert (
        not rep.ok
        and rep.binding.object == "bus"
        and "bus: load 80.0 % worst case is beyond the bound 70 %" in rep.refusal()
    )
    d = drives[0]
    drives[0] = DriveLimits(d.joint, d.node, d.counts_per_rad, d.gear_ratio, d.rated_mNm)  # none of the objects
    rep = check_trajectory(s, drives, sync_period_s=PERIOD)
    assert rep.ok
    assert sum(not i.checked for i in rep.items if i.joint == 1) == 6
    no_tau = TrajectorySamples.of(s.t, s.q, s.v, None)
    rep = check_trajectory(no_tau, drives, sync_period_s=PERIOD)
    assert not rep.torques_checked and all(not i.checked for i in rep.items if i.object == "0x6072")


@pytest.mark.parametrize(
    "q, v, what",
    [
        (np.zeros((3, 5)), np.zeros((3, 6)), "q must be (3, 6)"),
        (np.full((3, 6), np.nan), np.zeros((3, 6)), "non-finite"),
    ],
)
def test_bad_samples_are_one_line_input_errors(q, v, what):
    with pytest.raises(InputError, match=what.replace("(", r"\(").replace(")", r"\)")):
        TrajectorySamples.of(np.arange(3), q, v)


# ---------------------------------------------------------------------------------------------- over CAN


def _scenario():
    from kejia_arm.control.hil.hil_runner import hil_scenario
    from kejia_arm.control.scenario import default_scenario

    s = copy.deepcopy(default_scenario())
    s.controller.bandwidth_hz = 4.0
    channel = f"preflight-{os.getpid()}-{next(_chan)}-{time.monotonic_ns()}"
    return hil_scenario(s, cycle_hz=1 / PERIOD, transport="virtual", channel=channel, heartbeat_ms=100)


def _run(tmp_path, sdo_writes=()):
    """The reference move through the in-process drives; ``sdo_writes`` (node, index, sub or None, value) are
    written by a separate canopen master before the run, as a commissioning tool would."""
    import canopen

    from kejia_arm.control.can.canopen_drive import load_object_dictionary
    from kejia_arm.control.can.supervision import SupervisionLimits
    from kejia_arm.control.hil.hil_runner import reference_trajectory, run_reference
    from kejia_arm.control.hil.simulated_drives import SimulatedDrives
    from kejia_arm.system.kinematics.dh import HOME_Q

    sc = _scenario()
    drives = SimulatedDrives(can.Bus(interface="virtual", channel=sc.can.channel), sc, q0=HOME_Q)
    drives.start()
    try:
        if sdo_writes:
            net = canopen.Network()
            net.connect(interface="virtual", channel=sc.can.channel)
            try:
                nodes = {}
                for n, index, sub, value in sdo_writes:
                    if n not in nodes:
                        nodes[n] = net.add_node(n, load_object_dictionary(n))
                    entry = nodes[n].sdo[index] if sub is None else nodes[n].sdo[index][sub]
                    entry.raw = value
                    assert int(entry.raw) == value
            finally:
                net.disconnect()
        return run_reference(
            sc,
            reference_trajectory(HOME_Q, duration=0.6),
            HOME_Q,
            realtime=False,
            limits=SupervisionLimits(deadline_fraction=25.0),
            log_dir=tmp_path,
        )
    finally:
        drives.stop()


def _log_states(log) -> tuple[list[can.Message], dict[int, int]]:
    """The frames of the log and, per node, the statusword of its last SDO upload answer of 0x6041."""
    frames = list(can.ASCReader(str(log)))
    last: dict[int, int] = {}
    for m in frames:
        d = bytes(m.data)
        if 0x581 <= m.arbitration_id <= 0x5FF and len(d) == 8 and d[0] & 0xE0 == 0x40 and d[1:4] == b"\x41\x60\x00":
            last[m.arbitration_id - 0x580] = int.from_bytes(d[4:6], "little")
    return frames, last


def _sdo_downloads(frames) -> dict[tuple[int, int, int], list[int]]:
    """(node, index, sub) -> the values of the expedited SDO downloads the log shows requested of it
    (CiA 301: command byte 001x nnes, n unused bytes of the 4; signed 32-bit for 0x607D)."""
    out: dict[tuple[int, int, int], list[int]] = {}
    for m in frames:
        d = bytes(m.data)
        if not (0x601 <= m.arbitration_id <= 0x67F and len(d) == 8 and d[0] & 0xE3 == 0x23):
            continue
        index, sub, size = int.from_bytes(d[1:3], "little"), d[3], 4 - ((d[0] >> 2) & 3)
        value = int.from_bytes(d[4 : 4 + size], "little", signed=index == 0x607D)
        out.setdefault((m.arbitration_id - 0x600, index, sub), []).append(value)
    return out


# the 0.6 s reference move asks up to 0.75 rad/s of joints 1-4 (119 366 counts/s, 716 rpm at the motor), up to
# 134 per mille of drive 3's 0x6076 (7 at its start), and takes joint 1 from 0 to 47 746 counts
@pytest.mark.parametrize(
    "node, index, sub, value",
    [(2, 0x607F, None, 40_000), (4, 0x6080, None, 200), (3, 0x6072, None, 80), (1, 0x607D, 2, 30_000)],
)
def test_a_drive_with_a_tighter_limit_refuses_the_run_and_stays_disabled(tmp_path, node, index, sub, value):
    """Drive 2 given 0x607F = 40 000 counts/s, drive 4 0x6080 = 200 rpm, drive 3 0x6072 = 80 per mille or
    drive 1 0x607D.2 = 30 000 counts by a commissioning tool: the master's set-up keeps the drive's value (the
    log shows no download of that object to it), the pre-flight refuses naming it, nothing is started."""
    res = _run(tmp_path, [(node, index, sub, value)])
    obj = f"0x{index:04X}" + (f".{sub}" if sub else "")
    assert not res.completed
    assert isinstance(res.fault, SafetyFault) and res.fault.code == CODE_PREFLIGHT and res.fault.node == node
    msg = str(res.fault)
    assert msg.startswith(f"pre-flight refused: joint {node} (drive {node}): {obj} ")
    assert f"the limit {value} " in msg and "\n" not in msg
    b = res.preflight.binding
    assert (b.joint, b.object, b.limit) == (node, obj, value) and b.value > value
    frames, last = _log_states(res.can_log)
    assert (node, index, sub or 0) not in _sdo_downloads(frames)  # the set-up did not overwrite it
    assert not [m for m in frames if m.arbitration_id == 0 and bytes(m.data)[:1] == b"\x01"]  # no NMT start
    assert not [m for m in frames if 0x201 <= m.arbitration_id <= 0x37F]  # no RPDO: no controlword sent
    assert sorted(last) == [1, 2, 3, 4, 5, 6, 7]
    for n, sw in last.items():  # CiA 402: SWITCH ON DISABLED is xxxx xxxx x1xx 0000
        assert sw & 0x4F == 0x40, (n, hex(sw))


def test_a_normal_run_passes_the_preflight(tmp_path):
    res = _run(tmp_path)
    assert res.fault is None and res.completed
    rep = res.preflight
    assert rep is not None and rep.ok and rep.torques_checked
    assert sum(i.checked for i in rep.items) == 37  # 6 joints x 6 objects + the bus load
    frames, _ = _log_states(res.can_log)
    nmt_start = next(k for k, m in enumerate(frames) if m.arbitration_id == 0 and bytes(m.data)[:1] == b"\x01")
    reads = [  # the limits were read (SDO upload requests) before NMT start
        k
        for k, m in enumerate(frames)
        if 0x601 <= m.arbitration_id <= 0x67F and bytes(m.data)[0] == 0x40 and bytes(m.data)[1:3] == b"\x7f\x60"
    ]
    assert len(reads) == 6 and max(reads) < nmt_start


def test_the_setup_never_loosens_a_drive_limit(tmp_path):
    """Drives commissioned with limits tighter than the planner's (but looser than the reference move needs):
    drive 2 0x6072 = 900 per mille, drive 6 0x607D = -20 000 .. 40 000 counts; drive 5 ships 0x607D = 0 / 0 (no
    limits). The set-up writes nothing to drives 2 and 6's objects, writes the URDF's limits (floor / ceil of
    the limit x counts per rad) to drive 5 and to the fresh drives, and the pre-flight reads what they hold."""
    from kejia_arm.control.can_station import station_limits

    writes = [(2, 0x6072, None, 900), (6, 0x607D, 1, -20_000), (6, 0x607D, 2, 40_000)]
    writes += [(5, 0x607D, 1, 0), (5, 0x607D, 2, 0)]
    res = _run(tmp_path, writes)
    assert res.fault is None and res.completed, res.fault
    frames, _ = _log_states(res.can_log)
    down = _sdo_downloads(frames)
    lim = station_limits(_scenario())
    cpr = 1e6 / (2 * math.pi)  # urdf/drives.yaml: 10^6 counts per joint revolution
    for j in range(1, 7):
        lo, hi = math.floor(lim.lower[j - 1] * cpr), math.ceil(lim.upper[j - 1] * cpr)
        if j == 6:
            assert (6, 0x607D, 1) not in down and (6, 0x607D, 2) not in down
        else:
            assert down[(j, 0x607D, 1)] == [lo] and down[(j, 0x607D, 2)] == [hi], j
        # the planner's 0x6072 is 1000 per mille (the effort is 0x6076): the same as a fresh drive holds
        assert (j, 0x6072, 0) not in down, j
    held = {d.joint: d for d in res.preflight.limits}
    assert held[2].max_torque == 900 and (held[6].position_min, held[6].position_max) == (-20_000, 40_000)
    assert held[5].position_min == math.floor(lim.lower[4] * cpr) and held[1].max_torque == 1000
    kept = [e["message"] for e in res.events if e["kind"] == "info" and e["message"].startswith("node 6 configured")]
    assert kept and "0x607D.1 -20000 kept" in kept[0] and "0x607D.2 40000 kept" in kept[0]

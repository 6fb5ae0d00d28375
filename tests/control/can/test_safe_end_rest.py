"""The safe end lets the arm come to rest: a fault in the middle of the arm's fastest motion, and the joints ramp
to rest on their quick-stop deceleration (0x6085), their brakes close (0x60FE), and only then is their power removed;
the brakes then hold. Without a brake declared, a gravity-loaded joint falls once its power goes.

Everything is read back from the ``.asc`` CAN log by a decoder written here (python-can's ``ASCReader``, the
project's PDO layouts written out by hand: TPDO1 = statusword, position, echo; TPDO2 = velocity, torque, echo;
RPDO1 = controlword, target torque; CiA 402's statusword masks as in ``test_safe_end``), and from the simulated
drives' plant. The run is lock-step at 50 Hz (no wall clock: each SYNC is one period of the drives' time, so the
pacing is the SYNC count), the drives in this process on python-can's virtual bus.
"""

from __future__ import annotations

import copy
import itertools
import math
import time

import can
import numpy as np
import pytest
import yaml

from kejia_arm.control.hil.hil_runner import hil_scenario, reference_trajectory, run_reference
from kejia_arm.control.hil.simulated_drives import FaultSpec, SimulatedDrives
from kejia_arm.control.scenario import default_scenario
from kejia_arm.system.kinematics.dh import HOME_Q
from kejia_arm.system.model.drive_parameters import DRIVES_FILE
from tests.control.can.test_safe_end import assert_left_disabled, sw_state

pytestmark = pytest.mark.timeout(240)
_chan = itertools.count()
RATE = 50.0
T = 1.0 / RATE
ARM = (1, 2, 3, 4, 5, 6)
CPR = 1e6 / (2 * math.pi)  # counts per rad (urdf/drives.yaml: 1,000,000 counts per joint turn)
#: out and back at each joint's velocity limit in the middle (cubic Hermite: peak 1.5 a / D):
#: 2, 2, 2, 3, 1.1, 1.1 rad/s against limits of 2 (joints 1-3) and 3 (4-6)
AMPLITUDE = np.array([0.8, -0.8, -0.8, 1.2, 0.45, 0.45])
DURATION = 0.6


def _file(tmp_path, edit=None):
    data = yaml.safe_load(DRIVES_FILE.read_text())
    if edit is not None:
        edit(data)
    p = tmp_path / "drives.yaml"
    p.write_text(yaml.safe_dump(data))
    return p, data


def _run(tmp_path, drives_file, fault_at):
    base = copy.deepcopy(default_scenario())
    base.drive_parameters = str(drives_file)
    base.controller.bandwidth_hz = RATE / 12.5  # a controller sampled at the CAN rate (as `kejia-arm hil` sets it)
    chan = f"rest{next(_chan)}-{time.monotonic_ns()}"
    sc = hil_scenario(base, cycle_hz=RATE, transport="virtual", channel=chan, heartbeat_ms=100)
    drives = SimulatedDrives(
        can.Bus(interface="virtual", channel=chan),
        sc,
        q0=HOME_Q,
        faults=[FaultSpec("emcy", node=7, at=fault_at, value=0x5000)],
        lockstep=True,
    )
    drives.start()
    try:
        traj = reference_trajectory(HOME_Q, AMPLITUDE, DURATION)
        res = run_reference(sc, traj, HOME_Q, lockstep=True, log_dir=tmp_path / "log", settle=0.3)
    finally:
        drives.stop()
    return res, drives


def _decode(log):
    """Per SYNC k (in log order): the positions (rad) and velocities (rad/s) each joint answered it with (the TPDOs
    echoing its counter), its statusword, and the controlword each node was sent before it; the EMCYs, the SDO brake
    commands and their answers (by the SYNC they came after)."""
    frames = list(can.ASCReader(str(log)))
    syncs: list[dict] = []
    out = {"syncs": syncs, "emcy": [], "brake_cmd": {}, "brake_ok": {}, "frames": frames, "nmt_pre": None}
    pending_cw: dict[int, int] = {}
    for i, m in enumerate(frames):
        cid, d = m.arbitration_id, bytes(m.data)
        if cid == 0x80 and not m.is_rx:
            syncs.append({"i": i, "counter": d[0] if d else None, "cw": dict(pending_cw), "q": {}, "v": {}, "sw": {}})
            pending_cw.clear()
        elif cid == 0 and not m.is_rx and d[:1] == b"\x80":
            out["nmt_pre"] = i
        elif 0x201 <= cid <= 0x206 and not m.is_rx or cid == 0x307 and not m.is_rx:
            pending_cw[cid & 0x7F] = int.from_bytes(d[:2], "little")
        elif 0x81 <= cid <= 0x87 and m.is_rx:
            out["emcy"].append((len(syncs) - 1, cid - 0x80, int.from_bytes(d[:2], "little")))
        elif 0x601 <= cid <= 0x606 and not m.is_rx and d[:4] == b"\x23\xfe\x60\x01" and d[4] & 1:
            out["brake_cmd"].setdefault(cid - 0x600, len(syncs) - 1)
        elif 0x581 <= cid <= 0x586 and m.is_rx and d[:4] == b"\x60\xfe\x60\x01" and cid - 0x580 in out["brake_cmd"]:
            out["brake_ok"].setdefault(cid - 0x580, len(syncs) - 1)  # the answer to the brake command
        elif m.is_rx and (0x181 <= cid <= 0x187 or 0x281 <= cid <= 0x286) and len(d) == 7:
            # an answer counts for the SYNC whose counter it echoes (its last byte), wherever it lands in the log
            k = next((k for k in range(len(syncs) - 1, -1, -1) if syncs[k]["counter"] == d[6]), None)
            if k is None:
                continue
            n = cid & 0x7F
            if cid < 0x200:
                syncs[k]["sw"][n] = int.from_bytes(d[:2], "little")
                if n in ARM:
                    syncs[k]["q"][n] = int.from_bytes(d[2:6], "little", signed=True) / CPR
            else:
                syncs[k]["v"][n] = int.from_bytes(d[:4], "little", signed=True) / CPR
    return out


def _first(syncs, n, pred, start=0):
    return next(k for k in range(start, len(syncs)) if n in syncs[k]["cw"] and pred(syncs[k]["cw"][n]))


#: the stated bounds: at rest = |velocity| below 0.01 rad/s (the safe end's REST_VELOCITY, restated); the stop
#: distance at most the reaction (v0 until the quick stop is applied) plus the ramp v0^2 / (2 a), plus STOP_SLACK
#: for the drive's position loop lagging its ramp; after the power went, no joint moves more than one count
REST = 0.01
STOP_SLACK = 0.02
ONE_COUNT = 1.0 / CPR


def _ends(syncs, n, k_f):
    """SYNC indices of node n's first quick stop after ``k_f`` and of its first disable voltage after that."""
    k_qs = _first(syncs, n, lambda c: c & 0x87 == 0x02, k_f)  # quick stop: bit 1 set, bit 2 clear
    k_off = _first(syncs, n, lambda c: c & 0x82 == 0, k_qs)  # disable voltage: bit 1 clear
    return k_qs, k_off


def test_a_fault_mid_motion_ramps_every_joint_to_rest_then_brakes_then_removes_power(tmp_path):
    p, data = _file(tmp_path)
    decel = {n: data["joints"][n - 1]["quick_stop_deceleration"] for n in ARM}
    delay = {n: data["joints"][n - 1]["brake"]["engage_delay_ms"] * 1e-3 for n in ARM}
    # the move starts once the drives are enabled (drive time ~0.18 s): the fastest part comes D / 3 later
    res, drives = _run(tmp_path, p, fault_at=0.18 + DURATION / 3)
    assert res.fault is not None and res.fault.node == 7, res.fault
    d = _decode(res.can_log)
    syncs = d["syncs"]
    assert_left_disabled(res.can_log)
    # 0x605A and 0x6085 written from the parameter file, by SDO, and read back
    frames = d["frames"]
    for n in ARM:
        wr = {
            bytes(m.data[1:4]): int.from_bytes(bytes(m.data[4:8]), "little", signed=True)
            for m in frames
            if m.arbitration_id == 0x600 + n and not m.is_rx and m.data[0] & 0xE0 == 0x20
        }
        assert wr[b"\x5a\x60\x00"] == data["joints"][n - 1]["quick_stop_option"] == 6
        assert wr[b"\x85\x60\x00"] == round(decel[n] * CPR)
        ups = [bytes(m.data[1:4]) for m in frames if m.arbitration_id == 0x600 + n and m.data[0] == 0x40]
        assert b"\x5a\x60\x00" in ups and b"\x85\x60\x00" in ups
    k_f = next(k for k, n, _ in d["emcy"] if n == 7)  # the SYNC whose answers the EMCY came with
    limit = {n: 2.0 if n <= 3 else 3.0 for n in ARM}
    v0 = {n: syncs[k_f]["v"][n] for n in ARM}
    # the middle of the fastest motion: joints 1-4 at >= 90 % of their velocity limits when the fault came
    assert all(abs(v0[n]) >= 0.9 * limit[n] for n in (1, 2, 3, 4)), v0
    last = len(syncs) - 1
    for n in ARM:
        k_qs, k_off = _ends(syncs, n, k_f)
        q_f, q_rest = syncs[k_f]["q"][n], syncs[k_off - 1]["q"][n]
        ramp = v0[n] ** 2 / (2 * decel[n])
        reaction = abs(v0[n]) * (k_qs - k_f) * T  # until the quick stop reaches the drive with SYNC k_qs
        dist = abs(q_rest - q_f)
        assert dist <= reaction + ramp + STOP_SLACK, (n, dist, reaction, ramp)
        assert dist >= 0.5 * ramp, (n, dist, ramp)  # a ramp, not a hard stop
        # at rest before the power went: the velocities answered in the cycles before disable voltage
        assert all(abs(syncs[k]["v"][n]) < REST for k in range(k_off - 3, k_off))
        # the brake told to close while the drive still held (quick stop active), answered, and its delay waited
        # on the SYNC count before disable voltage
        k_cmd, k_ok = d["brake_cmd"][n], d["brake_ok"][n]
        assert k_qs < k_cmd <= k_ok < k_off
        assert all(sw_state(syncs[k]["sw"][n]) == "quick stop active" for k in range(k_cmd, k_off))
        assert (k_off - k_ok) * T >= delay[n], (n, k_off - k_ok, delay[n])
        # after the power went (switch on disabled), the joint did not move: every position answered to the end
        k_dis = next(k for k in range(k_off, last + 1) if sw_state(syncs[k]["sw"][n]) == "switch on disabled")
        q_off = syncs[k_dis]["q"][n]
        assert all(abs(syncs[k]["q"][n] - q_off) <= ONE_COUNT for k in range(k_dis, last + 1))
        assert last - k_dis >= 4  # watched for at least 0.1 s
    # the safe end's pacing is the SYNC count: one controlword per node between two SYNCs, counters in sequence
    tail = syncs[k_f:]
    assert all(set(s["cw"]) == set(range(1, 8)) for s in tail[1:])
    assert all(b["counter"] == a["counter"] % 240 + 1 for a, b in zip(tail, tail[1:], strict=False))
    assert drives.syncs == len(syncs)  # each SYNC one period of the drives' time: the brake delays counted on it
    # the plant: held by the brakes, it does not move however long it is left unpowered
    q_end = drives.sim.positions()[0][:6].copy()
    drives.sim.advance(1.0)
    np.testing.assert_allclose(drives.sim.positions()[0][:6], q_end, atol=1e-9)
    np.testing.assert_allclose(q_end, [syncs[last]["q"][n] for n in ARM], atol=ONE_COUNT)


def test_without_a_brake_a_gravity_loaded_joint_falls_once_its_power_goes(tmp_path):
    """The contrast: joint 2 (the shoulder) without a brake declared comes to rest on its ramp as before, but its
    power goes with no brake to hold it, and it falls under gravity; the safe end says so."""
    p, _ = _file(tmp_path, lambda data: data["joints"][1].pop("brake"))
    res, drives = _run(tmp_path, p, fault_at=0.18 + DURATION / 3)
    d = _decode(res.can_log)
    syncs = d["syncs"]
    assert_left_disabled(res.can_log)
    assert 2 not in d["brake_cmd"] and set(d["brake_cmd"]) == {1, 3, 4, 5, 6}
    k_f = next(k for k, n, _ in d["emcy"] if n == 7)
    k_qs, k_off = _ends(syncs, 2, k_f)
    assert all(abs(syncs[k]["v"][2]) < REST for k in range(k_off - 3, k_off))  # at rest when its power went
    last = len(syncs) - 1
    k_dis = next(k for k in range(k_off, last + 1) if sw_state(syncs[k]["sw"][2]) == "switch on disabled")
    fall = abs(syncs[last]["q"][2] - syncs[k_dis]["q"][2])
    assert fall > 10 * ONE_COUNT, fall  # moving in the cycles after (the others held by their brakes)
    for n in (1, 3, 4, 5, 6):
        assert abs(syncs[last]["q"][n] - syncs[_ends(syncs, n, k_f)[1]]["q"][n]) <= ONE_COUNT
    moved = [e for e in res.events if e["kind"] == "stop" and "the joint moved" in e["message"]]
    assert [e["node"] for e in moved] == [2], moved
    # the plant: left unpowered, the shoulder keeps falling (gravity loads it), the braked joints stay
    q_end = drives.sim.positions()[0][:6].copy()
    drives.sim.advance(0.5)
    q_later = drives.sim.positions()[0][:6]
    assert abs(q_later[1] - q_end[1]) > 0.01
    np.testing.assert_allclose(np.delete(q_later, 1), np.delete(q_end, 1), atol=1e-9)


def test_option_code_2_leaves_quick_stop_active_by_itself_and_the_safe_end_takes_that_as_the_end_of_the_ramp(tmp_path):
    """0x605A = 2 on joint 1 (turning about the vertical: no gravity load): after its ramp the drive goes to SWITCH ON
    DISABLED by itself, while still told quick stop; the safe end sends it no brake command (its power is already
    gone) and disable voltage only after; option 6 on the others: they hold in QUICK STOP ACTIVE until told."""
    p, _ = _file(tmp_path, lambda data: data["joints"][0].update(quick_stop_option=2))
    res, _drives = _run(tmp_path, p, fault_at=0.18 + DURATION / 3)
    d = _decode(res.can_log)
    syncs = d["syncs"]
    assert_left_disabled(res.can_log)
    k_f = next(k for k, n, _ in d["emcy"] if n == 7)
    k_qs, k_off = _ends(syncs, 1, k_f)
    k_left = next(k for k in range(k_qs, len(syncs)) if sw_state(syncs[k]["sw"][1]) == "switch on disabled")
    assert k_left < k_off  # left quick stop active before any disable voltage was sent to it
    assert all(syncs[k]["cw"][1] & 0x87 == 0x02 for k in range(k_qs, k_left + 1))
    assert all(abs(syncs[k]["v"][1]) < REST for k in range(k_left, k_off))  # at rest when it left
    assert 1 not in d["brake_cmd"] and set(d["brake_cmd"]) == {2, 3, 4, 5, 6}
    for n in (2, 3, 4, 5, 6):  # option 6: quick stop active until the safe end's disable voltage
        _, k_off_n = _ends(syncs, n, k_f)
        assert sw_state(syncs[k_off_n - 1]["sw"][n]) == "quick stop active"

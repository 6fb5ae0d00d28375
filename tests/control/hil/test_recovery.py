"""Recovery from a fault without a restart, judged from the ``.asc`` CAN log.

The real ``kejia-arm drives`` process behind the slcan emulator, in lock-step (nothing here depends on the
wall clock or the scheduler): the reference move (out and back, 2 s) with one fault injected at drive time
0.8 s, of each kind the station recovers from: an EMCY, a following error, a heartbeat that stops for 300 ms
and comes back, and a bus error (the adapter's error report, nothing from the drives for 100 ms).

The log is decoded here with the CiA 402 controlword values and the PDO layouts written out by hand (CSP:
RPDO1 = controlword u16, target position i32, torque offset i16; TPDO1 = statusword u16, position i32, SYNC
echo u8), not with the project's codecs. Stated bounds: the targets sent while enabling equal the position
the drive last reported to within 1 count; the first target of the resumed motion (one period ahead of the
arm at rest) is within 1 mrad of the reported position, while the original reference at that moment is
more than 10 mrad away; the final position is within 2 mrad of the goal (the move's end).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
import yaml

from kejia_arm.control.can.recovery import FaultWindow, RecoveryPolicy, auto_acknowledge, policy_of
from kejia_arm.control.hil.hil_runner import DrivesProcess, hil_scenario, reference_trajectory, run_reference
from kejia_arm.control.scenario import default_scenario
from kejia_arm.errors import InputError, SafetyFault
from kejia_arm.paths import URDF_DIR
from kejia_arm.system.kinematics.dh import HOME_Q
from tests.control.can.test_safe_end import assert_left_disabled

pytestmark = pytest.mark.timeout(180)
RATE, HEARTBEAT_MS, T_FAULT = 50.0, 50, 0.8
JOINTS = (1, 2, 3, 4, 5, 6)
CW_DISABLE, CW_QUICK_STOP, CW_RESET, CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE = 0x00, 0x02, 0x80, 0x06, 0x07, 0x0F
ENABLE_COUNT_TOL = 1  # counts
RESUME_TOL = 1e-3  # rad
GOAL_TOL = 2e-3  # rad


def _cpr() -> np.ndarray:
    data = yaml.safe_load((URDF_DIR / "drives.yaml").read_text())
    return np.array([j["encoder_counts"] for j in data["joints"]], dtype=float) / (2 * math.pi)


def _run(tmp_path: Path, faults: list[str], *, mode: str = "csp", policy=None, **can_fields):
    s = default_scenario()
    s.controller.bandwidth_hz = 4.0
    s.can.mode = mode
    for k, v in can_fields.items():
        setattr(s.can, k, v)
    with DrivesProcess(q0=HOME_Q, faults=faults, lockstep=True) as dp:
        sc = hil_scenario(s, cycle_hz=RATE, tty=dp.tty, heartbeat_ms=HEARTBEAT_MS)
        res = run_reference(
            sc, reference_trajectory(HOME_Q, duration=1.0), HOME_Q, log_dir=tmp_path, lockstep=True,
            recovery=policy if policy is not None else policy_of(s.can, auto_acknowledge),
        )
    return res, dp


def _decode(log: str, csp: bool) -> dict:
    """Per joint: the controlwords (and CSP targets) sent, the positions reported, in log order."""
    out: dict = {"sent": {n: [] for n in JOINTS}, "pos": {n: [] for n in JOINTS}, "emcy": [], "error_frames": [],
                 "heartbeat": {n: [] for n in JOINTS}, "sync": []}
    for i, m in enumerate(can.ASCReader(log)):
        d = bytes(m.data)
        if m.is_error_frame:
            out["error_frames"].append(i)
            continue
        cid = m.arbitration_id
        if not m.is_rx and 0x201 <= cid <= 0x206:
            target = int.from_bytes(d[2:6], "little", signed=True) if csp else None
            out["sent"][cid - 0x200].append((i, int.from_bytes(d[:2], "little"), target))
        elif m.is_rx and 0x181 <= cid <= 0x186 and len(d) >= 6:
            out["pos"][cid - 0x180].append((i, int.from_bytes(d[2:6], "little", signed=True)))
        elif m.is_rx and 0x081 <= cid <= 0x087 and len(d) == 8 and int.from_bytes(d[:2], "little"):
            out["emcy"].append((i, cid - 0x80, int.from_bytes(d[:2], "little")))
        elif m.is_rx and 0x701 <= cid <= 0x706:
            out["heartbeat"][cid - 0x700].append(i)
        elif cid == 0x080 and not m.is_rx:
            out["sync"].append(i)
    return out


def _collapsed(seq: list[tuple]) -> list[tuple]:
    """(index, controlword, target) with runs of the same controlword merged (the first of each run kept)."""
    out: list[tuple] = []
    for e in seq:
        if not out or out[-1][1] != e[1]:
            out.append(e)
    return out


def _check_recovery(res, csp: bool, fault_index, *, old_far: bool = True) -> dict:
    """fault -> disable (quick stop first for a holding fault) -> 0x80 edge -> 0x06, 0x07, 0x0F with the target
    at the reported position -> the motion resumed from there -> the goal; every drive disabled at the end."""
    assert res.fault is None and res.completed, (res.fault, res.recovery_ended, [r.outcome for r in res.recoveries])
    assert [r.outcome for r in res.recoveries] == ["recovered"]
    assert res.recoveries[0].preflight_ok is True  # the re-planned motion passed the drives' own limits
    d = _decode(res.can_log, csp)
    cpr = _cpr()
    for n in JOINTS:
        runs = _collapsed(d["sent"][n])
        cws = [cw for _, cw, _ in runs]
        first_enable = cws.index(CW_ENABLE)
        react = first_enable + 1  # the master's reaction to the fault: the first controlword after enabling
        assert runs[react][0] > fault_index, (n, runs[react], fault_index)
        k = cws.index(CW_RESET, react)
        assert cws[react:k] in ([CW_DISABLE], [CW_QUICK_STOP, CW_DISABLE]), (n, cws)
        assert cws[k : k + 4] == [CW_RESET, CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE], (n, cws)  # a rising edge of bit 7
        assert cws[k + 4 :] == [CW_QUICK_STOP, CW_DISABLE], (n, cws)  # then only the safe end
        if not csp:
            continue
        i_reset, i_enable = runs[k][0], runs[k + 3][0]
        for i, cw, target in d["sent"][n]:
            if i_reset < i <= i_enable and cw in (CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE):
                reported = max((p for p in d["pos"][n] if p[0] < i), key=lambda p: p[0])[1]
                assert abs(target - reported) <= ENABLE_COUNT_TOL, (n, cw, target, reported)
        # the motion resumes: the first target that is not the reported position is within the bound of it
        for i, cw, target in d["sent"][n]:
            if i <= i_enable or cw != CW_ENABLE:
                continue
            reported = max((p for p in d["pos"][n] if p[0] < i), key=lambda p: p[0])[1]
            if abs(target - reported) > ENABLE_COUNT_TOL:
                assert abs(target - reported) / cpr[n - 1] <= RESUME_TOL, (n, target, reported)
                break
        else:
            raise AssertionError(f"joint {n}: the motion did not resume")
        final = d["pos"][n][-1][1] / cpr[n - 1]
        assert abs(final - HOME_Q[n - 1]) <= GOAL_TOL, (n, final, HOME_Q[n - 1])
    assert_left_disabled(res.can_log)
    # the old set-point (where the original reference was when the drives were enabled again) is far from
    # where the arm stopped: resuming there would have been a jump the bound above tells apart
    rec = res.recoveries[0]
    if not old_far:  # (the heartbeat's fault is seen near the move's turn, where the reference hardly moved)
        return d
    old = np.asarray(reference_trajectory(HOME_Q, duration=1.0).value(rec.t_enabled - res.t_start)).ravel()
    assert np.max(np.abs(old - np.array(rec.q_enable))) > 10 * RESUME_TOL
    return d


def _first_sent_after_enable(d) -> int:
    return min(_collapsed(d["sent"][n])[[cw for _, cw, _ in _collapsed(d["sent"][n])].index(CW_ENABLE) + 1][0]
               for n in JOINTS)


@pytest.mark.parametrize("kind, spec", [
    ("emcy", "emcy:node=5,code=0x4310"),
    ("following_error", "following_error:node=3"),
])
def test_a_drive_fault_is_reset_and_the_motion_resumes_from_the_measured_position(tmp_path, kind, spec):
    res, dp = _run(tmp_path, [f"{spec},at={T_FAULT}"])
    node = int(spec.split("node=")[1].split(",")[0])
    d = _decode(res.can_log, True)
    emcy = [e for e in d["emcy"] if e[1] == node]
    assert emcy, d["emcy"]
    _check_recovery(res, True, emcy[0][0])
    report = res.recoveries[0].report
    (drive,) = [r for r in report["drives"] if r["node"] == node]
    code = 0x4310 if kind == "emcy" else 0x8611
    assert drive["state"] == "FAULT" and drive["error_code"] == code and drive["error_register"] & 0x01
    assert drive["history"] and drive["history"][0].startswith(f"0x{code:04X}")


def test_a_lost_heartbeat_that_comes_back_is_recovered(tmp_path):
    res, dp = _run(tmp_path, [f"heartbeat_stop:node=4,at={T_FAULT},ms=300"])
    assert [e["fault"] for e in dp.events] == ["heartbeat_stop", "heartbeat_resumed"]
    d = _decode(res.can_log, True)
    beats = d["heartbeat"][4]
    syncs = np.array(d["sync"])
    # lock-step: a heartbeat every 50 ms of drive time = every 2.5 SYNCs; a silence is more than 5 SYNCs
    gaps = [(a, b) for a, b in zip(beats, beats[1:], strict=False) if np.count_nonzero((syncs > a) & (syncs < b)) > 5]
    assert len(gaps) == 1, gaps  # one long silence, then heartbeats again
    _check_recovery(res, True, gaps[0][0], old_far=False)
    assert res.recoveries[0].fault.startswith("drive 4: heartbeat lost")
    # the reset waited for the heartbeat: the first 0x80 comes after it is heard again
    first_reset = min(i for n in JOINTS for i, cw, _ in d["sent"][n] if cw == CW_RESET)
    assert first_reset > gaps[0][1]


def test_a_bus_error_is_recovered_once_the_drives_answer_again(tmp_path):
    res, dp = _run(tmp_path, [f"bus_error:at={T_FAULT},ms=100"])
    d = _decode(res.can_log, True)
    assert len(d["error_frames"]) == 1  # the adapter's report, logged as an error frame
    _check_recovery(res, True, d["error_frames"][0])
    assert "bus error" in res.recoveries[0].fault
    assert _first_sent_after_enable(d) > d["error_frames"][0]


def test_recovery_in_cst_reaches_the_goal(tmp_path):
    """The default mode: torque set-points, so the log has no target position; the controller's first new
    set-point is the measured position (the record), and the controlwords and the goal are read from the log."""
    res, _dp = _run(tmp_path, [f"emcy:node=2,code=0x4310,at={T_FAULT}"], mode="cst")
    d = _decode(res.can_log, False)
    _check_recovery(res, False, [e for e in d["emcy"] if e[1] == 2][0][0])
    rec = res.recoveries[0]
    assert rec.first_setpoint_error is not None and rec.first_setpoint_error <= 1e-12
    assert np.max(np.abs(np.array(rec.q_resume) - np.array(rec.q_enable))) < 1e-3  # at rest while enabling
    cpr = _cpr()
    for n in JOINTS:
        assert abs(d["pos"][n][-1][1] / cpr[n - 1] - HOME_Q[n - 1]) <= GOAL_TOL


@pytest.mark.parametrize("window_s, recovered", [(30.0, 1), (0.5, 2)])
def test_a_fault_repeating_within_the_window_ends_the_run_with_every_drive_disabled(tmp_path, window_s, recovered):
    """Two EMCYs 0.8 s of drive time apart: within a 30 s window the second ends the run (drives disabled, read
    from the log); with a 0.5 s window both are recovered and the run completes."""
    faults = [f"emcy:node=5,code=0x4310,at={T_FAULT}", "emcy:node=5,code=0x4310,at=1.6"]
    res, _dp = _run(tmp_path, faults, mode="cst", recovery_window_s=window_s)
    outcomes = [r.outcome for r in res.recoveries]
    assert outcomes.count("recovered") == recovered, outcomes
    d = _decode(res.can_log, False)
    for n in JOINTS:
        assert [cw for _, cw, _ in _collapsed(d["sent"][n])].count(CW_RESET) == recovered
    if recovered == 1:
        assert isinstance(res.fault, SafetyFault) and not res.completed
        assert res.recovery_ended and "2 faults within 30 s" in res.recovery_ended
        assert_left_disabled(res.can_log)
    else:
        assert res.fault is None and res.completed


def test_declined_recovery_ends_as_without_it(tmp_path):
    asked = []

    def no(report) -> bool:
        asked.append(report)
        return False

    res, _dp = _run(tmp_path, [f"emcy:node=5,code=0x4310,at={T_FAULT}"], mode="cst",
                    policy=RecoveryPolicy(no, declined_reason="declined"))
    assert len(asked) == 1 and asked[0].node == 5 and "drive 5: FAULT; 0x603F 0x4310" in asked[0].text()
    assert isinstance(res.fault, SafetyFault) and res.recovery_ended == "declined" and not res.completed
    assert_left_disabled(res.can_log)


def test_hil_without_auto_recover_on_a_non_tty_ends_safely_with_a_one_line_reason(tmp_path):
    cmd = [sys.executable, "-m", "kejia_arm.cli", "hil", "--lockstep", "--no-sim", "--json", "--log-dir", str(tmp_path),
           "--fault", f"emcy:node=5,code=0x4310,at={T_FAULT}"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=170, env=env)
    assert p.returncode == 1, p.stderr[-2000:]
    err = [ln for ln in p.stderr.splitlines() if "error:" in ln]
    assert len(err) == 1 and "not recovered: stdin is not a terminal" in err[0] and "EMCY 0x4310" in err[0]
    data = json.loads(p.stdout)
    assert data["ok"] is False and data["recoveries"][0]["report"]["drives"][0]["error_code"] == 0x4310
    assert_left_disabled(data["can_log"])
    p2 = subprocess.run(cmd + ["--auto-recover"], stdin=subprocess.DEVNULL, capture_output=True, text=True,
                        timeout=170, env=env)
    assert p2.returncode == 0, p2.stderr[-2000:]
    data2 = json.loads(p2.stdout)
    assert data2["ok"] is True and [r["outcome"] for r in data2["recoveries"]] == ["recovered"]
    assert_left_disabled(data2["can_log"])


def test_fault_window_counts_faults_within_its_span():
    w = FaultWindow(30.0, 2)
    assert w.admit(1.0) and w.admit(40.0) and not w.admit(60.0)  # 40 and 60 are 20 s apart
    w3 = FaultWindow(10.0, 3)
    assert w3.admit(0.0) and w3.admit(5.0) and not w3.admit(9.0) and w3.admit(30.0)
    for bad in ({"window_s": 0.0}, {"max_faults": 0}, {"wait_s": float("nan")}):
        with pytest.raises(InputError):
            RecoveryPolicy(**bad)


@pytest.mark.parametrize("answer, ok", [(b"y\n", True), (b"n\n", False)])
def test_hil_on_a_terminal_asks_and_follows_the_answer(tmp_path, answer, ok):
    """stdin and stderr on a pseudo-terminal: the report and the question appear there, and the answer decides
    (no wall-clock wait: the test reads the terminal until the question is there, then answers)."""
    import pty
    import select

    master_fd, slave_fd = pty.openpty()
    cmd = [sys.executable, "-m", "kejia_arm.cli", "hil", "--lockstep", "--no-sim", "--json", "--log-dir", str(tmp_path),
           "--fault", f"emcy:node=5,code=0x4310,at={T_FAULT}"]
    p = subprocess.Popen(cmd, stdin=slave_fd, stderr=slave_fd, stdout=subprocess.PIPE, text=True,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    os.close(slave_fd)
    seen = b""
    try:
        while b"[y/N]" not in seen:
            ready, _, _ = select.select([master_fd], [], [], 120)
            assert ready, seen[-2000:]
            seen += os.read(master_fd, 4096)
        os.write(master_fd, answer)
        out, _ = p.communicate(timeout=150)
    finally:
        if p.poll() is None:
            p.kill()
        os.close(master_fd)
    text = seen.decode(errors="replace")
    assert "drive 5: FAULT; 0x603F 0x4310" in text and "error history 0x1003 1: 0x4310" in text
    data = json.loads(out)
    assert data["ok"] is ok and p.returncode == (0 if ok else 1)
    assert [r["outcome"] for r in data["recoveries"]] == (
        ["recovered"] if ok else ["the fault was not acknowledged at the prompt"]
    )
    assert_left_disabled(data["can_log"])

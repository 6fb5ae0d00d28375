"""The clear-the-table task over CAN recovering from a fault (``kejia-arm hil --task --lockstep --auto-recover``).

Seed 3, 3 objects, 25 Hz lock-step (nothing depends on the wall clock), each run in a fresh interpreter (every
seeded plan re-seeds OMPL for itself: the same plans, so the same schedule). Drive 5 sends an EMCY at drive time
:data:`T_TRANSPORT`, half-way through the first object's transport in that schedule (its segment's pre-flight and
the next's were logged at cycles 133 and 175 of a fault-free run: 5.3-7.0 s); the run's own record says which
segment the fault interrupted, and the test asserts it. Since the objects rest on contact spheres
(control/station.py) the schedule has moved: at 6.0 s the fault came at 0.91 of the transport, at 5.4 s at 0.47
(the transport about 4.7-6.1 s); since the plans are seeded per plan, at 5.4 s it came at 0.23 and at 5.8 s at
0.51 (the transport about 5.1-6.5 s). The recovery is read from the ``.asc`` with the decoder of
``test_recovery`` (controlwords and positions written out by hand): after the EMCY, quick stop and / or disable,
one 0x80 edge, 0x06, 0x07, 0x0F, then the task's cycles, and at the end only the safe end's quick stop and disable
voltage; the drives report SWITCH ON DISABLED at the end. A second EMCY within ``can.recovery_window_s`` ends the
task safely.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.control.can.test_safe_end import assert_left_disabled
from tests.control.hil.test_recovery import (
    CW_DISABLE,
    CW_ENABLE,
    CW_QUICK_STOP,
    CW_RESET,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    JOINTS,
    _collapsed,
    _cpr,
    _decode,
)

pytestmark = pytest.mark.timeout(400)
SEED, OBJECTS = 3, 3
#: s of drive time: half-way through the first object's transport (see the module doc)
T_TRANSPORT = 5.8
EMCY = "emcy:node=5,code=0x4310,at={}"


def _hil_task(tmp_path, *faults: float, auto: bool = True) -> tuple[int, dict, str]:
    cmd = [sys.executable, "-m", "kejia_arm.cli", "hil", "--task", "--lockstep", "--json", "--seed", str(SEED),
           "--set", f"task.clear.objects={OBJECTS}", "--log-dir", str(tmp_path)]
    for at in faults:
        cmd += ["--fault", EMCY.format(at)]
    if auto:
        cmd.append("--auto-recover")
    p = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=360)
    assert p.stdout.strip(), p.stderr[-1500:]
    return p.returncode, json.loads(p.stdout), p.stderr


def _resets(d: dict) -> dict[int, list[int]]:
    """Per joint: the collapsed controlword sequence."""
    return {n: [cw for _, cw, _ in _collapsed(d["sent"][n])] for n in JOINTS}


def test_a_fault_in_a_transport_is_recovered_and_the_task_places_every_object(tmp_path):
    rc, out, err = _hil_task(tmp_path, T_TRANSPORT)
    assert rc == 0 and out["ok"] and out["fault"] == "", (out["fault"], err[-800:])
    assert [o["status"] for o in out["objects"]] == ["placed"] * OBJECTS, out["objects"]
    (rec,) = out["recoveries"]
    assert rec["outcome"] == "recovered" and rec["preflight_ok"] is True, rec
    det = rec["detail"]
    assert det["segment"] == "transport" and det["object_held"] and 0.25 < det["fraction"] < 0.75, det
    log = out["can_log"]
    d = _decode(log, False)
    emcy = [e for e in d["emcy"] if e[1] == 5]
    assert len(emcy) == 1, d["emcy"]
    spans: dict[int, tuple[int, int]] = {}
    for n, cws in _resets(d).items():
        react = cws.index(CW_ENABLE) + 1  # the first controlword after the first enabling
        assert _collapsed(d["sent"][n])[react][0] > emcy[0][0], n
        k = cws.index(CW_RESET, react)
        assert cws[react:k] in ([CW_DISABLE], [CW_QUICK_STOP, CW_DISABLE]), (n, cws)
        assert cws[k:] == [CW_RESET, CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE, CW_QUICK_STOP, CW_DISABLE], (n, cws)
        # the task went on after the re-enabling: the other objects' picks, many cycles of operation enabled
        runs = _collapsed(d["sent"][n])
        i_enable, i_stop = runs[k + 3][0], runs[k + 4][0]
        assert sum(1 for i, cw, _ in d["sent"][n] if i_enable <= i < i_stop and cw == CW_ENABLE) > 300, n
        spans[n] = (i_enable, i_stop)
    # and the arm moved in them: the two other objects' picks (the largest joint travel, rad)
    cpr = _cpr()
    travel = [
        (max(p) - min(p)) / cpr[n - 1]
        for n in JOINTS
        if (p := [q for i, q in d["pos"][n] if spans[n][0] <= i < spans[n][1]])
    ]
    assert len(travel) == len(JOINTS) and max(travel) > 0.3, travel
    assert all(v == "SWITCH ON DISABLED" for v in out["drives_at_end"].values()), out["drives_at_end"]
    assert_left_disabled(log)


def test_a_fault_repeating_within_the_window_ends_the_task_safely(tmp_path):
    rc, out, err = _hil_task(tmp_path, T_TRANSPORT, T_TRANSPORT + 3.0)
    assert rc == 1 and not out["ok"], out["fault"]
    assert "not recovered: 2 faults within 30 s" in out["fault"], out["fault"]
    last = err.strip().splitlines()[-1]
    assert last.startswith("kejia-arm hil: error: task over CAN not complete") and "2 faults within" in last, last
    # the stop's reason said once, naming every object it left not placed
    left = [o for o in out["objects"] if o["status"] != "placed"]
    assert left and all(o["name"] in last for o in left), (left, last)
    assert last.count("2 faults within 30 s") == 1, last
    outcomes = [r["outcome"] for r in out["recoveries"]]
    assert outcomes[0] == "recovered" and outcomes[1].startswith("2 faults within 30 s"), outcomes
    assert any("the station stopped" in o["reason"] for o in out["objects"]), out["objects"]
    d = _decode(out["can_log"], False)
    for n, cws in _resets(d).items():
        assert cws.count(CW_RESET) == 1, (n, cws)
        assert cws[-2:] == [CW_QUICK_STOP, CW_DISABLE] or cws[-1] == CW_DISABLE, (n, cws)
    end = dict(out["drives_at_end"])
    assert end.pop("5") in ("FAULT", "SWITCH ON DISABLED") and all(v == "SWITCH ON DISABLED" for v in end.values()), (
        out["drives_at_end"]
    )
    assert_left_disabled(out["can_log"])

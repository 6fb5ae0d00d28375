"""The pre-flight check of every segment of the pick over CAN (lock-step, 25 Hz, the drives process behind the
slcan emulator).

The drives' limits are read by SDO once, before NMT start (with the hold at the start pose checked against
them); each segment is then checked against them before it is played. The default pick passes every segment.
A drive commissioned with a max torque 0x6072 (from the drive parameter file's ``max_torque``) that only the
transport asks more of - chosen here from the plan: the joint whose transport torque peak stands furthest above
every other segment's and the hold's, the limit between the two - refuses the pick before the transport, naming
that drive and object; the CAN log shows the arm never started the transport and every drive disabled.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import can
import numpy as np
import pytest
import yaml

from kejia_arm.control.pick_task import PickStatus, prepare_pick, run_pick
from kejia_arm.control.preflight_samples import preflight_samples
from kejia_arm.control.scenario import apply_overrides, default_scenario
from kejia_arm.control.segment_preflight import hold_samples
from kejia_arm.system.model.drive_parameters import DRIVES_FILE
from tests.conftest import PICK_25

pytestmark = pytest.mark.timeout(300)
LIMIT_OBJECTS = {0x607D, 0x607F, 0x6080, 0x6072, 0x60C2, 0x608F, 0x6091, 0x6076}


def _frames(log: str) -> list[can.Message]:
    return list(can.ASCReader(log))


def _nmt_start(frames: list[can.Message]) -> int:
    return next(k for k, m in enumerate(frames) if m.arbitration_id == 0 and bytes(m.data)[:1] == b"\x01")


def _limit_reads(frames: list[can.Message]) -> list[int]:
    """Indices of the SDO upload requests (command 0x40) of the limit objects and the scaling."""
    return [
        k
        for k, m in enumerate(frames)
        if 0x601 <= m.arbitration_id <= 0x67F
        and len(m.data) == 8
        and bytes(m.data)[0] == 0x40
        and int.from_bytes(bytes(m.data)[1:3], "little") in LIMIT_OBJECTS
    ]


def _last_tpdo1(frames: list[can.Message]) -> dict[int, tuple[int, int]]:
    """Per node, (statusword, position actual counts) of its last TPDO1 in the log."""
    last: dict[int, tuple[int, int]] = {}
    for m in frames:
        d = bytes(m.data)
        if 0x181 <= m.arbitration_id <= 0x187 and len(d) >= 6:
            last[m.arbitration_id - 0x180] = (
                int.from_bytes(d[0:2], "little"),
                int.from_bytes(d[2:6], "little", signed=True),
            )
    return last


def _preflight_events(path: str) -> list[dict]:
    return [e for e in map(json.loads, Path(path).read_text().splitlines()) if e["kind"] == "preflight"]


def _scenario():
    return apply_overrides(default_scenario(), list(PICK_25))


def test_the_default_pick_passes_its_preflight_for_every_segment(tmp_path):
    sc = _scenario()
    prep = prepare_pick(sc)
    assert prep.status is None, prep.message
    res = run_pick(sc, lockstep=True, log_dir=str(tmp_path), prepared=prep)
    assert res.success, res.message
    pf = res.station["preflight"]
    names = [s.name for s in prep.plan.segments]
    assert pf["refused"] is None
    assert pf["segments_checked"] == len(names) == len(res.segments)
    assert [c["name"] for c in pf["segments"]] == names and all(c["ok"] for c in pf["segments"])
    assert [c["payload_kg"] for c in pf["segments"]] == [s.payload_kg for s in prep.plan.segments]
    # one report for the hold at the start pose (at the set-up) and one per segment, in the event log
    events = _preflight_events(res.station["event_log"])
    assert len(events) == len(names) + 1 and all(e["ok"] for e in events)
    assert events[0]["cycle"] == 0 and all(e["cycle"] > 0 for e in events[1:])
    frames = _frames(res.station["can_log"])
    reads, start = _limit_reads(frames), _nmt_start(frames)
    assert reads and max(reads) < start  # the limits were read before NMT start, never while the PDOs cycled
    last = _last_tpdo1(frames)
    assert sorted(last) == list(range(1, 8)) and all(sw & 0x4F == 0x40 for sw, _ in last.values()), last


def _torque_permille(sc, segments, q_start) -> tuple[list[str], np.ndarray]:
    """Per segment (and the hold at the start first), each joint's peak |torque| in per mille of its effort."""
    effort = sc.drive_params().effort
    rows = [np.abs(hold_samples(q_start, urdf=sc.arm_urdf()).tau).max(axis=0)]
    for s in segments:
        samples = preflight_samples(s.timed().to_piecewise_polynomial(), urdf=sc.arm_urdf(), payload_kg=s.payload_kg)
        rows.append(np.abs(samples.tau).max(axis=0))
    return ["hold"] + [s.name for s in segments], 1000 * np.array(rows) / effort


def test_a_drive_limit_only_the_transport_exceeds_refuses_the_pick_before_it(tmp_path):
    sc = _scenario()
    prep = prepare_pick(sc)
    assert prep.status is None, prep.message
    segs = prep.plan.segments
    names, peak = _torque_permille(sc, segs, prep.q_start)
    k = names.index("transport")
    others = np.delete(peak, k, axis=0).max(axis=0)
    ratio = peak[k] / np.maximum(others, 1e-9)
    j = int(np.argmax(ratio))  # joint index
    assert ratio[j] > 1.2, (names, peak)  # a limit fits between with a margin on both sides
    limit = int(round(math.sqrt(peak[k, j] * others[j])))
    assert others[j] * 1.05 < limit < peak[k, j] / 1.05
    # the drive parameter file with that joint's drive commissioned to give at most ``limit`` per mille
    params = yaml.safe_load(Path(DRIVES_FILE).read_text())
    joint = params["joints"][j]
    joint["max_torque"] = limit * joint["effort"] / 1000
    path = tmp_path / "drives.yaml"
    path.write_text(yaml.safe_dump(params))
    sc2 = copy.deepcopy(sc)
    sc2.drive_parameters = str(path)
    res = run_pick(sc2, lockstep=True, log_dir=str(tmp_path), prepared=prep)
    assert res.status is PickStatus.STATION_FAULT, res.message
    node = j + 1
    want = f"pre-flight refused segment transport: joint {node} (drive {node}): 0x6072 max torque: "
    assert want in res.message and f"the limit {limit} per mille" in res.message and "\n" not in res.message
    pf = res.station["preflight"]
    assert [c["name"] for c in pf["segments"]] == names[1 : k + 1]
    assert [c["ok"] for c in pf["segments"]] == [True] * (k - 1) + [False]
    assert pf["refused"] and pf["refused"].startswith(want)
    assert [s["name"] for s in res.segments] == names[1:k]  # played: everything before the transport
    frames = _frames(res.station["can_log"])
    last = _last_tpdo1(frames)
    assert sorted(last) == list(range(1, 8)) and all(sw & 0x4F == 0x40 for sw, _ in last.values()), last
    # the arm ended where the transport starts: it was never sent (1e6 counts per joint revolution)
    q_end = np.array([last[n][1] for n in range(1, 7)]) * 2 * math.pi / 1e6
    q_transport = segs[k - 1].path[0]
    assert np.abs(q_end - q_transport).max() < 0.02, (q_end, q_transport)
    assert max(_limit_reads(frames)) < _nmt_start(frames)

"""The pick over CAN recovering from a fault without a restart, judged from the ``.asc`` CAN log and on the object
the simulated drives moved.

``run_pick`` on the CAN station (the ``kejia-arm drives`` process behind the slcan emulator simulating the scene
with contact, lock-step, 25 Hz: nothing depends on the wall clock or the scheduler) with an EMCY injected by the
drives at a drive time inside a chosen segment. The drive time of the fault is the segment's middle in the plan's
schedule (gripper waits, segment durations and settle times, from where the station starts: :data:`T_ENABLED`,
the station time the drives are enabled in lock-step at 25 Hz); the run's own record then says which segment the
fault interrupted and how far into it, and the test asserts that.

The log is decoded with the controlword values and PDO layouts written out by hand (``test_recovery._decode``).
Stated bounds: while enabling, every target equals the position the drive last reported to within 1 count (CSP);
the first target of the resumed motion is within :data:`RESUME_TOL` of the reported position, while the old
set-point (where the interrupted segment's trajectory was when the drives were enabled again) is more than ten
times that away; the object ends within the pick's 1 cm of its target, judged on the drives' simulated object.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from kejia_arm.control.can.recovery import auto_acknowledge, policy_of
from kejia_arm.control.pick_task import PLACE_AGAIN, PLACE_TOLERANCE, PickStatus, prepare_pick, run_pick
from kejia_arm.control.scenario import apply_overrides, default_scenario
from tests.conftest import PICK_25
from tests.control.can.test_safe_end import assert_left_disabled
from tests.control.hil.test_recovery import (
    CW_DISABLE,
    CW_ENABLE,
    CW_QUICK_STOP,
    CW_RESET,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    ENABLE_COUNT_TOL,
    JOINTS,
    _collapsed,
    _cpr,
    _decode,
)

pytestmark = pytest.mark.timeout(300)
#: the station time (s) the drives are enabled at in lock-step at 25 Hz: the pick's schedule starts there
T_ENABLED = 0.2
#: rad: one 40 ms cycle of a motion that starts from rest (the 4-3-4 starts with zero velocity and acceleration);
#: a jump to the old set-point would be more than ten times this
RESUME_TOL = 2e-3
#: m: the camera's offset of the placed object from its target against the drives' object's (after the retreat);
#: measured within 3.1 mm over 12 plans, and 4.8 mm on seed 5's plan since plans are seeded per plan (the box set
#: down 26.8 mm off and turned in the fingers, seen 22.0 mm off: either way far over PLACE_AGAIN, which decides)
SEEN_TOL = 6e-3
GRIPPER_RPDO = 0x307  # the gripper's RPDO2 (node 7, CSP): controlword, target position, max torque


def _scenario(*sets: str):
    return apply_overrides(default_scenario(), [*PICK_25, *sets])


def _schedule(sc, prep) -> dict[str, tuple[float, float]]:
    """Each segment's (start, end) in station time, as the pick supervisor plays them without a fault."""
    t, out = T_ENABLED, {}
    for s in prep.plan.segments:
        t += {"close": sc.task.grasp_time, "open": 0.5 * sc.task.grasp_time}.get(s.gripper_before, 0.0)
        d = s.timed().duration
        out[s.name] = (t, t + d)
        t += d + sc.task.settle_time
    return out


def _middle(sched, name: str) -> float:
    a, b = sched[name]
    return round(0.5 * (a + b), 2)


def _run(tmp_path, faults, *sets: str):
    sc = _scenario(*sets)
    prep = prepare_pick(sc)
    assert prep.status is None, prep.message
    sched = _schedule(sc, prep)
    at = {k: _middle(sched, k) for k in sched} | {f"{k}_start": round(a, 2) for k, (a, _b) in sched.items()}
    res = run_pick(sc, lockstep=True, log_dir=str(tmp_path), prepared=prep,
                   drive_faults=[f.format(**at) for f in faults],
                   recovery=policy_of(sc.can, auto_acknowledge))
    return res, prep


def _gripper_targets(log: str) -> list[tuple[int, int, int]]:
    """(log index, controlword, target position counts) of every gripper RPDO sent."""
    import can

    out = []
    for i, m in enumerate(can.ASCReader(log)):
        d = bytes(m.data)
        if not m.is_rx and m.arbitration_id == GRIPPER_RPDO and len(d) >= 6:
            out.append((i, int.from_bytes(d[:2], "little"), int.from_bytes(d[2:6], "little", signed=True)))
    return out


def _check_controlwords(d, fault_index: int) -> dict[int, tuple[int, int]]:
    """Per joint: after the fault, quick stop and/or disable, the 0x80 edge, 0x06, 0x07, 0x0F, and after that
    only the safe end; returns (log index of the 0x80, of the 0x0F) per joint."""
    at = {}
    for n in JOINTS:
        runs = _collapsed(d["sent"][n])
        cws = [cw for _, cw, _ in runs]
        react = cws.index(CW_ENABLE) + 1
        assert runs[react][0] > fault_index, (n, runs[react], fault_index)
        k = cws.index(CW_RESET, react)
        assert cws[react:k] in ([CW_DISABLE], [CW_QUICK_STOP, CW_DISABLE]), (n, cws)
        assert cws[k : k + 4] == [CW_RESET, CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE], (n, cws)
        assert cws[k + 4 :] == [CW_QUICK_STOP, CW_DISABLE], (n, cws)
        at[n] = (runs[k][0], runs[k + 3][0])
    return at


def test_an_emcy_half_way_through_the_transport_is_recovered_and_the_object_still_placed(tmp_path):
    """CSP (the targets are in the log): drive 5's EMCY half-way through the transport, the object in the
    fingers; the pick resumes from the measured position and places the object within 1 cm."""
    res, prep = _run(tmp_path, ["emcy:node=5,code=0x4310,at={transport}"], "can.mode=csp")
    assert res.success, res.message
    assert res.place_error <= PLACE_TOLERANCE and res.lift_height >= 0.05
    (rec,) = res.station["recoveries"]
    assert rec["outcome"] == "recovered" and rec["preflight_ok"] is True
    # the box was held at the stop: the camera looked at the place after the retreat, saw it within PLACE_AGAIN
    # (as the drives' box is) and left it
    looked = res.station["placed_again"]
    p_after = next(s for s in res.segments if s["name"] == "retreat")["p_WO_after"]
    off_true = float(np.linalg.norm(np.array(p_after) - np.array(res.p_WO_target)))
    assert abs(looked["seen_off_target"] - off_true) <= SEEN_TOL, (looked, off_true)
    assert looked["placed_again"] is False and looked["seen_off_target"] <= PLACE_AGAIN, looked
    det = rec["detail"]
    assert det["segment"] == "transport" and det["object_held"] and 0.25 < det["fraction"] < 0.75, det
    log = res.station["can_log"]
    d = _decode(log, True)
    emcy = [e for e in d["emcy"] if e[1] == 5]
    assert emcy, d["emcy"]
    at = _check_controlwords(d, emcy[0][0])
    cpr = _cpr()
    for n in JOINTS:
        i_reset, i_enable = at[n]
        for i, cw, target in d["sent"][n]:  # enabling: the target is the position the drive reported
            if i_reset < i <= i_enable and cw in (CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE):
                reported = max((p for p in d["pos"][n] if p[0] < i), key=lambda p: p[0])[1]
                assert abs(target - reported) <= ENABLE_COUNT_TOL, (n, cw, target, reported)
        moved = [(i, t) for i, cw, t in d["sent"][n] if i > i_enable and cw == CW_ENABLE]
        for i, target in moved:  # the first target of the resumed motion that leaves the reported position
            reported = max((p for p in d["pos"][n] if p[0] < i), key=lambda p: p[0])[1]
            if abs(target - reported) > ENABLE_COUNT_TOL:
                assert abs(target - reported) / cpr[n - 1] <= RESUME_TOL, (n, target, reported)
                break
        else:
            raise AssertionError(f"joint {n}: the motion did not resume")
    # the old set-point: the transport's trajectory where it would have been when the drives were enabled again
    seg = {s.name: s for s in prep.plan.segments}["transport"]
    pp = seg.timed().to_piecewise_polynomial()
    t_seg = _schedule(_scenario("can.mode=csp"), prep)["transport"][0]
    old = np.asarray(pp.value(min(rec["t_enabled"] - t_seg, pp.end_time()))).ravel()
    assert np.max(np.abs(old - np.array(rec["q_enable"]))) > 10 * RESUME_TOL
    # the gripper's command held through the recovery: every target sent from the fault to the end of the
    # re-enabling is the one sent just before the fault (the closed fingers' command)
    grip = _gripper_targets(log)
    before = [t for i, _cw, t in grip if i < emcy[0][0]][-1]
    last_enable = max(e for _r, e in at.values())
    assert {t for i, _cw, t in grip if emcy[0][0] <= i <= last_enable} == {before}
    assert_left_disabled(log)


def test_an_emcy_during_the_approach_is_recovered_before_the_grasp(tmp_path):
    """CST (the default): drive 5's EMCY half-way through the approach, the fingers open beside the object."""
    res, _prep = _run(tmp_path, ["emcy:node=5,code=0x4310,at={approach}"])
    assert res.success, res.message
    (rec,) = res.station["recoveries"]
    det = rec["detail"]
    assert rec["outcome"] == "recovered" and det["segment"] == "approach" and not det["object_held"], rec
    assert 0.25 < det["fraction"] < 0.75, det
    assert rec["first_setpoint_error"] is not None and rec["first_setpoint_error"] <= 1e-12
    d = _decode(res.station["can_log"], False)
    _check_controlwords(d, [e for e in d["emcy"] if e[1] == 5][0][0])
    assert_left_disabled(res.station["can_log"])


def test_an_emcy_as_the_lift_starts_recovers_with_the_object_still_on_the_table(tmp_path):
    """CSP: the EMCY as the lift starts (the object, attached in the carried model, still touching the table): the
    way back keeps to that contact only, and the pick goes on to place the object."""
    res, _prep = _run(tmp_path, ["emcy:node=5,code=0x4310,at={lift_start}"], "can.mode=csp")
    assert res.success, res.message
    (rec,) = res.station["recoveries"]
    det = rec["detail"]
    assert rec["outcome"] == "recovered" and det["segment"] == "lift" and det["fraction"] < 0.25, rec
    assert "no contact but the one it was in" in det["way_back"], det
    assert_left_disabled(res.station["can_log"])


def test_a_fault_repeating_within_the_window_ends_the_pick_with_every_drive_disabled(tmp_path):
    """A second EMCY 1 s after the first, within the 30 s window: one fault reset in the log, the pick ends as a
    station fault saying why it was not recovered, every drive disabled (read from the log)."""
    res, prep = _run(tmp_path, ["emcy:node=5,code=0x4310,at={transport}", "emcy:node=5,code=0x4310,at={set_down}"])
    assert res.status is PickStatus.STATION_FAULT, res.message
    assert "not recovered: 2 faults within 30 s" in res.message and "\n" not in res.message
    outcomes = [r["outcome"] for r in res.station["recoveries"]]
    assert outcomes[0] == "recovered" and outcomes[1].startswith("2 faults within 30 s"), outcomes
    d = _decode(res.station["can_log"], False)
    for n in JOINTS:
        assert [cw for _, cw, _ in _collapsed(d["sent"][n])].count(CW_RESET) == 1, n
    assert math.isnan(res.place_error)
    assert_left_disabled(res.station["can_log"])


def test_hil_pick_auto_recover_reports_the_recovery(tmp_path):
    """``kejia-arm hil --pick --lockstep --no-sim --auto-recover`` with an EMCY during the transport: exit 0, the
    recovery in ``--json``; without ``--auto-recover`` (stdin not a terminal) the same fault ends it in one line."""
    sc = _scenario()
    prep = prepare_pick(sc)
    at = _middle(_schedule(sc, prep), "transport")
    cmd = [sys.executable, "-m", "kejia_arm.cli", "hil", "--pick", "--lockstep", "--no-sim", "--json", "--log-dir",
           str(tmp_path), "--fault", f"emcy:node=5,code=0x4310,at={at}"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.run(cmd + ["--auto-recover"], stdin=subprocess.DEVNULL, capture_output=True, text=True,
                       timeout=280, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    data = json.loads(p.stdout)
    assert data["ok"] is True and data["pick"]["hil"]["success"]
    assert [r["outcome"] for r in data["recoveries"]] == ["recovered"]
    assert data["recoveries"][0]["detail"]["segment"] == "transport"
    assert_left_disabled(data["can_log"])
    p2 = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=280, env=env)
    assert p2.returncode == 1, p2.stderr[-2000:]
    err = [ln for ln in p2.stderr.splitlines() if "error:" in ln]
    assert len(err) == 1 and "not recovered: stdin is not a terminal" in err[0], p2.stderr[-2000:]
    assert_left_disabled(json.loads(p2.stdout)["can_log"])


# ---------------------------------------------------------------- the place after a stop with the object held
#: plans of the recovered pick (the scenario's seed: OMPL's and, with the placement drawn, the object's start) with
#: an EMCY at a segment's middle (CST), each run in a fresh interpreter: OMPL takes one seed per process, so a plan
#: made after other tests' draws would be another. Without the look after the place (measured 2026-12-24): the
#: default plan with the shoulder's EMCY 11.7 mm off (the box turned 9 degrees in the fingers), seed 5's drawn
#: placement 27.0 mm (18 degrees), the default plan in CSP 10.5 mm (its second pick's first plan, with no return to
#: the start, stopped the drives' plant: the next grasp's is played)
#: (seed, sets, segment, EMCY node, placed again): the last says which way the test goes after the look, so that
#: a change of the plans that no longer gives the bad cases shows (a look that leaves the place as it is: drive 5's
#: EMCY in the first test)
PLANS = [
    (0, (), "transport", 2, True),
    (0, ("can.mode=csp",), "transport", 2, True),
    (5, ("task.placement.randomize=true",), "transport", 2, True),
]


def _recovered_pick(seed: int, sets: list[str], segment: str, node: int, log_dir: str) -> dict:
    """In the child interpreter: plan, then run the pick over CAN with drive ``node``'s EMCY at ``segment``'s middle."""
    sc = _scenario(f"seed={seed}", *sets)
    prep = prepare_pick(sc)
    assert prep.status is None, prep.message
    at = _middle(_schedule(sc, prep), segment)
    res = run_pick(sc, lockstep=True, log_dir=log_dir, prepared=prep,
                   drive_faults=[f"emcy:node={node},code=0x4310,at={at}"], recovery=policy_of(sc.can, auto_acknowledge))
    return {"status": res.status.value, "message": res.message, "place_error": res.place_error,
            "lift_height": res.lift_height, "target": res.p_WO_target, "segments": res.segments,
            "recoveries": res.station.get("recoveries", []), "placed_again": res.station.get("placed_again", {}),
            "can_log": res.station.get("can_log")}


@pytest.mark.parametrize(("seed", "sets", "segment", "node", "expect_again"), PLANS)
def test_the_recovered_pick_places_within_1_cm_whatever_the_plan(tmp_path, seed, sets, segment, node, expect_again):
    """The shoulder's EMCY while the box is carried (its brake locks the falling joint: the box turns in the fingers):
    after the retreat the camera looks at the placed box (its estimate within SEEN_TOL of the drives' box); where it
    is more than PLACE_AGAIN off, it is picked again from there and placed; either way it ends within 1 cm of its
    target, judged on the drives' object; the log shows the one fault reset and every drive disabled at the end."""
    code = ("import json, sys; from tests.control.hil.test_pick_recovery import _recovered_pick; "
            "print('RESULT ' + json.dumps(_recovered_pick(*json.loads(sys.argv[1])), default=str))")
    args = json.dumps([seed, list(sets), segment, node, str(tmp_path)])
    p = subprocess.run([sys.executable, "-c", code, args], capture_output=True, text=True, timeout=280,
                       cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))))
    assert p.returncode == 0, p.stderr[-2000:]
    r = json.loads(next(ln for ln in p.stdout.splitlines() if ln.startswith("RESULT "))[7:])
    assert r["status"] == "success" and r["place_error"] <= PLACE_TOLERANCE and r["lift_height"] >= 0.05, r["message"]
    first = r["recoveries"][0]
    assert [x["outcome"] for x in r["recoveries"]] == ["recovered"], r["recoveries"]
    assert first["detail"]["segment"] == segment and first["detail"]["object_held"], first["detail"]
    again = r["placed_again"]
    p_after = np.array(next(s for s in r["segments"] if s["name"] == "retreat")["p_WO_after"])
    off_true = float(np.linalg.norm(p_after - np.array(r["target"])))
    assert abs(again["seen_off_target"] - off_true) <= SEEN_TOL, (again, off_true)
    assert again["placed_again"] is (again["seen_off_target"] > PLACE_AGAIN) is expect_again, again
    if again["placed_again"]:  # the second pick was played to its set-down and retreat, after the plan's return
        names = [s["name"] for s in r["segments"]]
        assert names.index("return") < names.index("again_set_down") < names.index("again_retreat"), names
    log = r["can_log"]
    d = _decode(log, "can.mode=csp" in sets)
    emcy = [e for e in d["emcy"] if e[1] == node]
    assert emcy, d["emcy"]
    _check_controlwords(d, emcy[0][0])
    assert_left_disabled(log)


# ---------------------------------------------------------------- the way back onto the path, without the drives
@pytest.fixture(scope="module")
def planned():
    sc = _scenario()
    prep = prepare_pick(sc)
    assert prep.status is None, prep.message
    return sc, prep


def _dense_free(cm, path: np.ndarray, step: float = 0.002) -> bool:
    """Every point at most ``step`` rad apart (per joint) along ``path`` free in ``cm`` (a finer check than the
    planner's own 0.5 degrees)."""
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(math.ceil(np.abs(b - a).max() / step)))
        pts.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return not bool(np.any(cm.in_collision_batch(np.concatenate(pts))))


def test_the_way_back_is_the_line_where_free_else_planned_around(planned):
    from kejia_arm.control.hil.pick_recovery import segment_model, way_back

    sc, prep = planned
    settings = sc.pick_plan_settings()
    segs = {s.name: s for s in prep.plan.segments}
    # the transport (object attached): the line from a point off the path back onto it is free
    cm = segment_model(prep.plan, prep.plan_scene, "transport", settings.params)
    a, b = segs["transport"].path[0], segs["transport"].path[-1]
    off = 0.5 * (a + b) + np.array([0.02, -0.02, 0.02, 0.0, 0.02, 0.0])
    path, how = way_back(cm, off, 0.5 * (a + b), settings)
    assert how.startswith("straight joint line (FCL") and path is not None and len(path) == 2
    assert _dense_free(cm, path)
    # the return's two ends: the straight line between them hits the placed object (the planner needed OMPL),
    # so the way back is OMPL's, free on a denser check and from q to the target exactly
    cm = segment_model(prep.plan, prep.plan_scene, "return", settings.params)
    a, b = segs["return"].path[0], segs["return"].path[-1]
    assert not _dense_free(cm, np.array([a, b]))
    path, how = way_back(cm, a, b, settings)
    assert path is not None and "OMPL" in how, how
    assert np.allclose(path[0], a) and np.allclose(path[-1], b) and _dense_free(cm, path)


def test_the_lift_s_first_steps_in_contact_keep_the_planned_leg(planned):
    """At the lift's start the attached object stands on the table: in the carried model it is in contact there, or
    just above (the plan's pose of the box is the camera's estimate). From the first pose down the lift's first leg
    where the box touches the table: the line up the leg only leaves that contact, and is kept; a line that stays
    in it over more than CONTACT_LINE is not (it goes to the planner, which cannot start in collision); one within
    CONTACT_LINE is kept."""
    from kejia_arm.control.hil.pick_recovery import CONTACT_LINE, segment_model, way_back

    sc, prep = planned
    settings = sc.pick_plan_settings()
    lift = {s.name: s for s in prep.plan.segments}["lift"].path
    cm = segment_model(prep.plan, prep.plan_scene, "lift", settings.params)
    leg = (lift[1] - lift[0]) / np.abs(lift[1] - lift[0]).max()  # the lift's first leg, 1 rad on its largest joint
    depth = next(d for d in np.arange(0.0, 0.02, 0.0005) if cm.in_collision(lift[0] - d * leg))
    q = lift[0] - depth * leg
    pairs = cm.check(q).pairs
    assert pairs and all(prep.object_name in p for p in pairs), pairs  # the box on the table, nothing else
    target = lift[0] + 0.3 * (lift[1] - lift[0])
    assert not cm.in_collision(target)
    path, how = way_back(cm, q, target, settings)
    assert path is not None and len(path) == 2 and "no contact but the one it was in" in how, how
    down = q - 0.02 * leg  # 20 mrad the other way: pressing the object into the table
    assert cm.in_collision(down)
    path, how = way_back(cm, q, down, settings)
    assert path is None and how, how
    nudge = q - 0.5 * CONTACT_LINE * leg  # within CONTACT_LINE, the same contact only: kept
    path, how = way_back(cm, q, nudge, settings)
    assert path is not None and "no contact but the one it was in" in how, how


def test_the_rejoin_point_is_the_nearest_on_the_path_from_the_fault_s_leg(rng):
    """Seeded random polylines: the rejoin point lies on a leg at or after the one the fault was on, and no point of
    those legs (sampled every 1/2000 of a leg) is nearer the measured position than it by more than 1e-9 rad."""
    from kejia_arm.control.hil.pick_recovery import rejoin_point

    for _ in range(200):
        n = int(rng.integers(2, 7))
        knots = rng.uniform(-1, 1, size=(n, 6))
        times = np.cumsum(rng.uniform(0.1, 1.0, size=n)) - 0.1
        tau = float(rng.uniform(times[0], times[-1]))
        q = rng.uniform(-1, 1, size=6)
        p, k = rejoin_point(knots, times, tau, q)
        first = max(int(np.searchsorted(times, tau, side="right")), 1)
        s = np.linspace(0, 1, 2001)[:, None]
        legs = [knots[j - 1] + s * (knots[j] - knots[j - 1]) for j in range(first, n)]
        dist = min(float(np.min(np.linalg.norm(L - q, axis=1))) for L in legs)
        assert np.linalg.norm(p - q) <= dist + 1e-9
        assert first <= k < n + 1
        a, b = knots[k - 1], knots[k]
        lam = np.dot(p - a, b - a) / np.dot(b - a, b - a)
        assert -1e-12 <= lam <= 1 + 1e-12 and np.allclose(a + lam * (b - a), p, atol=1e-12)

"""The pick uses what the camera sees: a clear failure when the object is hidden, a perception error
carried into the placement, the perception drawn in Meshcat, and the shelf scene's pick."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kejia_arm.control.pick_task import PickStatus, run_pick
from kejia_arm.control.scenario import apply_overrides, default_scenario
from kejia_arm.paths import SCENES_DIR

ROOT = Path(__file__).resolve().parents[2]

#: m; the placement error's change may differ from the injected offset by this much
#: (the grip, the set-down and the estimate's own noise)
FOLLOW_TOL = 0.0025


def _with_plate(tmp_path: Path, size: str, xyz: str) -> Path:
    """table_pick with a thin plate hung over the table (an occluder the arm does not reach for)."""
    text = (SCENES_DIR / "table_pick.yaml").read_text()
    text = text.replace(
        "objects:",
        f"obstacles:\n  - {{name: plate, kind: box, size: {size}, X_W: {{xyz: {xyz}}}}}\nobjects:",
        1,
    )
    scene = tmp_path / "occluded.yaml"
    scene.write_text(text)
    return scene


#: a plate between the head camera and the box: it hides the box from the head camera only
HEAD_ONLY = ("[0.20, 0.20, 0.01]", "[0.12, 0.10, 0.60]")


def test_an_occluded_object_fails_clearly_before_planning(tmp_path: Path) -> None:
    """A plate between the head camera and the box, one view (look_again_from: []): not_seen, one line,
    no plan, no simulation."""
    sc = apply_overrides(default_scenario(), [f"scene={_with_plate(tmp_path, *HEAD_ONLY)}"])
    sc.camera.look_again_from = []
    r = run_pick(sc)
    assert r.status == PickStatus.NOT_SEEN
    assert r.message.startswith("perception: not_seen:") and "occluded" in r.message and "\n" not in r.message
    assert r.sim_time == 0.0 and "planning" not in r.time_per_subsystem
    assert r.perception["status"] == "not_seen" and r.perception["X_WO_estimated"] is None
    assert len(r.perception["views"]) == 1


def test_hidden_from_the_head_camera_it_looks_again_from_elsewhere(tmp_path: Path) -> None:
    """The same plate with the default camera positions: the first view sees nothing of the box, the next
    one estimates it (within 5 mm of the simulator's pose), and the pick plans with that estimate."""
    from kejia_arm.control.pick_task import prepare_pick

    sc = apply_overrides(default_scenario(), [f"scene={_with_plate(tmp_path, *HEAD_ONLY)}"])
    assert sc.camera.look_again_from
    p = prepare_pick(sc)
    pe = p.perception
    assert pe["views"][0]["status"] == "not_seen" and pe["views"][0]["points"] < 40
    assert pe["status"] == "ok" and pe["view"] >= 1 and pe["views"][-1]["view"] == pe["view"]
    assert pe["position_error_mm"] < 5.0
    assert p.status in (None, PickStatus.NO_GRASP, PickStatus.TIMING_FAILED), p.message  # planned, not not_seen


def test_hidden_from_every_camera_position_it_is_not_seen(tmp_path: Path) -> None:
    """A plate over the whole table hides the box from every position: not_seen, saying so, each view tried."""
    scene = _with_plate(tmp_path, "[0.6, 0.9, 0.01]", "[0.30, 0.0, 0.55]")
    sc = apply_overrides(default_scenario(), [f"scene={scene}"])
    r = run_pick(sc)
    n = 1 + len(sc.camera.look_again_from)
    assert r.status == PickStatus.NOT_SEEN and "\n" not in r.message
    assert r.message.startswith("perception: not_seen:") and f"from every one of {n} camera positions" in r.message
    assert [v["status"] for v in r.perception["views"]] == ["not_seen"] * n


def test_behind_the_blue_can_the_box_is_seen_from_the_second_position() -> None:
    """cluttered_table seed 32: from the head camera red_box hides behind blue_can (20 red points, 40 needed:
    not_seen in the 50-seed benchmark); the pick now takes its estimate from another position."""
    from kejia_arm.control.perceive import look_around
    from kejia_arm.control.pick_task import pick_scene

    sc = apply_overrides(default_scenario(), ["scene=cluttered_table"])
    sc.seed, sc.task.placement.randomize = 32, True
    scene, name = pick_scene(sc)
    s = look_around(sc, scene, name, scene.q_start)
    assert s.views[0]["status"] == "not_seen"
    assert s.estimate.ok and s.view >= 1 and s.position_error < 0.005


def test_a_perturbed_estimate_moves_the_placement_by_the_offset() -> None:
    """The same seeded view twice: as estimated, and with the estimate moved 6 mm horizontally,
    square to the fingers' closing axis (along it the closing fingers would centre the object).
    The object is grasped off-centre by that offset and set down off the target by as much:
    the final positions of the two runs differ by 6 mm (to 2.5 mm). Meshcat gets the
    perception's drawings on the way.

    Run in a fresh interpreter: OMPL's random generator is process-wide and takes the scenario's
    seed only before its first number, so inside the suite the plans (and with them how the box
    sits in the hand) would depend on every test that planned before this one."""
    code = "from tests.control.test_pick_perception import _perturbed_pick_pair; _perturbed_pick_pair()"
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]


def _perturbed_pick_pair() -> None:
    from kejia_arm.control.recording import start_meshcat

    sc = default_scenario()
    a = run_pick(sc)
    assert a.success, a.message
    y = np.asarray(a.grasp["closing_axis_W"])
    z = np.asarray(a.grasp["approach_axis_W"])
    d = np.array([z[0], z[1], 0.0]) - (np.array([z[0], z[1], 0.0]) @ y) * y
    d = -0.006 * d / np.linalg.norm(d)  # toward the robot: a shallower grasp, no pushing
    assert abs(d @ y) < 1e-9 and abs(d[2]) < 1e-12
    meshcat = start_meshcat()
    b = run_pick(default_scenario(), estimate_offset=d, meshcat=meshcat)
    for path in ("/perception/object_points", "/perception/camera_cloud", "/perception/estimate"):
        assert meshcat.HasPath(path), path
    assert b.status in (PickStatus.SUCCESS, PickStatus.PLACE_MISSED), b.message
    yb = np.asarray(b.grasp["closing_axis_W"])
    assert abs(yb @ y) > math.cos(math.radians(10)), "the perturbed run chose another grasp"
    moved = np.subtract(b.p_WO_final, a.p_WO_final)[:2]
    assert abs(np.linalg.norm(moved) - 0.006) < FOLLOW_TOL, moved
    # and the estimate it planned with was the camera's, offset by d
    est_a = np.asarray(a.perception["X_WO_estimated"])[:3, 3]
    est_b = np.asarray(b.perception["X_WO_estimated"])[:3, 3]
    np.testing.assert_allclose(est_b, est_a, atol=1e-9)  # the same images give the same estimate


def test_the_return_keeps_clear_of_a_box_placed_off_its_estimate() -> None:
    """table_pick seed 1 with the estimate moved 4 mm along the approach (the box nearer the palm than
    planned; about the estimate's p95 error, inside the 6 mm the return keeps from the placed box): the box is
    set down about 4 mm off the target, and the retreat and the return leave it where it was set down (a return
    planned against the box's exact planned pose pushes it: 3.1 mm with PLACED_MARGIN 0 on this plan, 8.5 mm
    further on an earlier one). An offset of the whole margin (6 mm) leaves the return no room: with the per-plan
    seed its path pushed the box 6.5 mm. Fresh interpreter, so that nothing another test planned can reach it."""
    code = "from tests.control.test_pick_perception import _offset_along_approach; _offset_along_approach()"
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]


def _offset_along_approach() -> None:
    from kejia_arm.control.pick_task import prepare_pick

    def scenario():  # noqa: ANN202
        sc = default_scenario()
        sc.seed, sc.task.placement.randomize = 1, True
        return sc

    z = np.asarray(prepare_pick(scenario()).plan.candidate.X_WT)[:3, 2]
    h = np.array([z[0], z[1], 0.0]) / math.hypot(z[0], z[1])
    r = run_pick(scenario(), estimate_offset=0.004 * h)
    assert abs(np.asarray(r.grasp["approach_axis_W"]) @ z) > math.cos(math.radians(10)), "another grasp"
    after = {s["name"]: np.asarray(s["p_WO_after"]) for s in r.segments}
    assert {"set_down", "retreat", "return"} <= set(after), list(after)
    moved = np.linalg.norm((after["return"] - after["set_down"])[:2])  # (it drops the 3 mm of PLACE_CLEARANCE)
    # the release itself (the fingers opening beside a box nearer the palm than planned, and its 3 mm drop)
    # shifts it by up to about 2 mm, depending on the plan (0.3 mm with the seeded plan of seed 1); the fault
    # this test guards against, a return planned against the box's exact pose, pushed it 3.1 mm on this plan
    assert moved < 0.0025, f"retreat and return moved the placed box {moved * 1000:.1f} mm"
    assert r.status == PickStatus.SUCCESS, r.message
    # the set-down (before the release) follows the estimate: 4 mm off the target, as the estimate was
    set_down_off = np.linalg.norm((after["set_down"] - np.asarray(r.p_WO_target))[:2])
    assert abs(set_down_off - 0.004) < FOLLOW_TOL, set_down_off


def test_shelf_pick_places_inside_the_compartment_and_retreats() -> None:
    """`kejia-arm pick --set scene=shelf_pick` (no_grasp before: 'retreat line blocked: link2 - shelf_right')."""
    r = run_pick(apply_overrides(default_scenario(), ["scene=shelf_pick"]))
    assert r.status == PickStatus.SUCCESS, r.message
    assert [s["name"] for s in r.segments][-2:] == ["retreat", "return"]
    assert r.perception["position_error_mm"] < 6.0


def test_estimate_offset_is_range_checked() -> None:
    with pytest.raises(Exception, match="estimate_offset"):
        run_pick(default_scenario(), estimate_offset=[0.5, 0.0, 0.0])


def test_a_view_with_few_of_the_objects_points_is_looked_at_again_from_the_other_positions() -> None:
    """40 seeded placements (table_pick, cluttered_table; seeds 1-20): the views are tried in order until one
    estimates the object from LOOK_AGAIN_POINTS points or more, the estimate kept is the one from the most points
    among the views tried, and it lies within 5 mm and 5 deg of the simulator's pose (the box's symmetry). About a
    third of these placements show the box's top face only from the first position (96-297 points)."""
    from kejia_arm.control.perceive import LOOK_AGAIN_POINTS, look_around
    from kejia_arm.control.pick_task import pick_scene

    looked_again = 0
    for scene_name in ("table_pick", "cluttered_table"):
        for seed in range(1, 21):
            sc = apply_overrides(default_scenario(), [f"scene={scene_name}"])
            sc.seed, sc.task.placement.randomize = seed, True
            scene, name = pick_scene(sc)
            s = look_around(sc, scene, name, scene.q_start)
            pts = [v["points"] if v["status"] == "ok" else -1 for v in s.views]
            assert all(p < LOOK_AGAIN_POINTS for p in pts[:-1]), (scene_name, seed, pts)
            assert len(pts) == 1 + len(sc.camera.look_again_from) or pts[-1] >= LOOK_AGAIN_POINTS
            assert s.estimate.ok and s.view == int(np.argmax(pts)) and s.estimate.n_points == max(pts)
            assert s.position_error < 0.005 and math.degrees(s.yaw_error) < 5.0, (scene_name, seed)
            looked_again += len(pts) > 1
    assert looked_again >= 8

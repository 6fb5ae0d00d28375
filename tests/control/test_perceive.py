"""Object pose from the station's camera (a real Drake RgbdSensor), checked against the simulator's pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kejia_arm.control.perceive import look
from kejia_arm.control.pick_task import pick_scene
from kejia_arm.control.scenario import apply_overrides, default_scenario
from kejia_arm.planning.perception.object_pose import PerceptionStatus, wrap_yaw, yaw_error
from kejia_arm.planning.world.scene import BUILTIN_SCENES
from tests.conftest import sized

#: stated tolerances per placement with the camera's noise (the docs' table has the statistics)
NOISY_POSITION_TOL = 0.006  # m
NOISY_YAW_TOL = math.radians(5.0)
#: without noise the fit recovers the pose to (the renderer's depth is exact to ~1e-6 m)
EXACT_POSITION_TOL = 5e-4
EXACT_YAW_TOL = math.radians(0.2)


def _sight(scene_name: str, seed: int, *sets: str):
    sc = apply_overrides(
        default_scenario(), [f"scene={scene_name}", "task.placement.randomize=true", f"seed={seed}", *sets]
    )
    scene, name = pick_scene(sc)
    return look(sc, scene, name, scene.q_start), scene.object(name)


@pytest.mark.parametrize("scene_name", BUILTIN_SCENES)
def test_estimates_with_noise_are_within_tolerance(scene_name: str) -> None:
    """Seeded placements (3 in CI, 20 with KEJIA_TEST_SIZE=full) of each built-in scene's object."""
    for seed in range(1, sized(20, 3) + 1):
        s, obj = _sight(scene_name, seed)
        assert s.estimate.status == PerceptionStatus.OK, (seed, s.estimate.message)
        assert s.position_error < NOISY_POSITION_TOL, (seed, s.position_error)
        if math.isfinite(s.yaw_error):
            assert s.yaw_error < NOISY_YAW_TOL, (seed, math.degrees(s.yaw_error))


@pytest.mark.parametrize("scene_name", BUILTIN_SCENES)
def test_without_noise_the_fit_recovers_the_pose_and_the_partial_view_does_not_bias_it(scene_name: str) -> None:
    """The camera sees at most three faces: the centroid of the object's visible points lies
    more than 5 mm from its centre (horizontally), the surface fit within 0.5 mm."""
    s, obj = _sight(scene_name, 2, "camera.noise_scale=0")
    e = s.estimate
    assert e.ok, e.message
    centroid_off = float(np.linalg.norm(e.object_points[:, :2].mean(axis=0) - obj.X_WO[:2, 3]))
    assert centroid_off > 0.005, centroid_off
    assert s.position_error < EXACT_POSITION_TOL, s.position_error
    if math.isfinite(s.yaw_error):
        assert s.yaw_error < EXACT_YAW_TOL, math.degrees(s.yaw_error)


def test_a_square_box_turned_by_90_deg_gives_the_same_estimate_modulo_its_symmetry() -> None:
    """red_box has a square cross-section: yaw is estimated in (-45, 45] deg and the error is taken
    modulo 90 deg; turning the box by exactly 90 deg changes nothing."""
    sc = apply_overrides(default_scenario(), ["camera.noise_scale=0"])
    scene, name = pick_scene(sc)
    X = scene.object(name).X_WO.copy()
    c, s_ = math.cos(math.pi / 2), math.sin(math.pi / 2)
    X[:3, :3] = X[:3, :3] @ np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    a = look(sc, scene, name, scene.q_start)
    b = look(sc, scene.with_object_pose(name, X), name, scene.q_start)
    assert a.estimate.ok and b.estimate.ok
    ya = math.atan2(a.estimate.X_WO[1, 0], a.estimate.X_WO[0, 0])
    yb = math.atan2(b.estimate.X_WO[1, 0], b.estimate.X_WO[0, 0])
    for y in (ya, yb):
        assert -math.pi / 4 < y <= math.pi / 4
    assert yaw_error(ya, yb, math.pi / 2) < math.radians(0.2)
    assert b.yaw_error < math.radians(0.2) and b.position_error < EXACT_POSITION_TOL


def test_yaw_wrap_and_error_modulo_the_period() -> None:
    rng = np.random.default_rng(3)
    for period in (math.pi / 2, math.pi, 2 * math.pi):
        for y in rng.uniform(-10, 10, 20):
            w = wrap_yaw(float(y), period)
            assert -period / 2 < w <= period / 2 + 1e-12
            k = (y - w) / period
            assert abs(k - round(k)) < 1e-9
            assert yaw_error(float(y), float(y) + period * 3, period) < 1e-9
    assert yaw_error(0.0, math.radians(100), math.pi / 2) == pytest.approx(math.radians(10))


def test_an_object_outside_the_view_is_not_seen() -> None:
    """The camera turned away from the table (target 1 m to the side): a one-line not_seen."""
    sc = default_scenario()
    sc.camera.target = [0.2, -1.5, -0.64]
    scene, name = pick_scene(sc)
    s = look(sc, scene, name, scene.q_start)
    assert s.estimate.status == PerceptionStatus.NOT_SEEN
    assert "occluded, outside the view" in s.estimate.message and "\n" not in s.estimate.message
    assert math.isnan(s.position_error)


def test_a_cylinder_has_no_yaw_error_and_its_summary_is_plain_json() -> None:
    """blue_can: the yaw of a cylinder is undefined (None in the pick's JSON, which holds no NaN)."""
    import json

    s, obj = _sight("table_pick", 1, "task.object=blue_can")
    assert s.estimate.ok, s.estimate.message
    assert s.position_error < NOISY_POSITION_TOL
    summary = s.summary()
    assert summary["yaw_error_deg"] is None and summary["position_error_mm"] < NOISY_POSITION_TOL * 1000
    json.dumps(summary, allow_nan=False)


@pytest.mark.parametrize("sets", [[], ["camera.frames=3"], ["camera.mount=wrist"]], ids=["head", "frames3", "wrist"])
def test_look_sees_what_the_stations_camera_ports_give(sets: list[str]) -> None:
    """:func:`look` renders with one re-posed render copy instead of building a station: its images, its
    fused cloud and its estimate are those of :func:`perceive` on the station's camera ports (the arm at
    seeded angles, the fingers open), pixel for pixel and to the last bit; a wrist camera's pose is the
    station's ``camera_pose`` to 1e-12."""
    from kejia_arm.control.perceive import perceive
    from kejia_arm.control.station import make_station, station_plant
    from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS

    sc = apply_overrides(default_scenario(), sets)
    scene, name = pick_scene(sc)
    q = np.asarray(scene.q_start) + np.random.default_rng(len(sets) + 2).uniform(-0.15, 0.15, 6)
    st = make_station(sc, scene=scene)
    ctx = st.CreateDefaultContext()
    plant = station_plant(st)
    pc = plant.GetMyMutableContextFromRoot(ctx)
    inst = plant.GetModelInstanceByName("kejia_arm")
    for j, v in zip(ARM_JOINTS, q, strict=True):
        plant.GetJointByName(j, inst).set_angle(pc, float(v))
    for j in FINGER_JOINTS:
        plant.GetJointByName(j, inst).set_translation(pc, float(sc.gripper.open_width))
    est, cloud, images = perceive(st, ctx, sc, scene.object(name))
    s = look(sc, scene, name, q)
    np.testing.assert_allclose(s.images["X_WC"], images["X_WC"], rtol=0, atol=1e-12)
    assert np.array_equal(s.images["rgb"], images["rgb"]) and np.array_equal(s.images["depth"], images["depth"])
    assert np.mean(images["depth"] > 0) > 0.01  # the camera sees something (the wrist camera: 3 % in reach)
    assert np.array_equal(s.cloud.points, cloud.points)
    assert s.estimate.status == est.status
    if est.X_WO is not None:
        assert np.array_equal(s.estimate.X_WO, est.X_WO)

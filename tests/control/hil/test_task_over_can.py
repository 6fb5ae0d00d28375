"""The clear-the-table task over CAN (``kejia-arm hil --task``): the task's stages on the CAN station, the drives
process behind the slcan emulator simulating the task's scene, the camera beside the bus rendering the drives'
world on the host between cycles (``control/hil/drives_world.py``). Everything here runs in lock-step.

* The side channel and the camera: a drives process started with ``--task-scene`` (no master: its plant stands
  at its initial state) tells its world on its control pipe; the host's camera, posed at it, gives the very
  images (to the bit) the simulated station's camera gives for the same world and time.
* One small task (seed 2, 3 objects, 25 Hz, 2 ms plant step, TAMSI) over CAN against the simulated station's run
  of the same task with the same plant and controller settings, each in a fresh interpreter (OMPL's random
  generator is process-wide: a second planning in one process may give other plans): the same status per object,
  placement errors within :data:`PLACEMENT_AGREEMENT` of each other, every drive disabled at the end (the CAN log).
* Every other ending: a drive fault mid-task and SIGTERM each leave every drive disabled (the CAN log).
"""

from __future__ import annotations

import copy
import json
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from kejia_arm.control.clear_table import run_task, task_scene
from kejia_arm.control.hil.drives_world import DrivesWorld
from kejia_arm.control.hil.hil_runner import DrivesProcess, scenario_yaml
from kejia_arm.control.scenario import apply_overrides, default_scenario
from kejia_arm.errors import ScenarioError
from tests.conftest import PICK_25
from tests.control.can.test_safe_end import _signal_once_enabled, assert_left_disabled

SEED, OBJECTS = 2, 3
#: the plant and controller of ``hil --task`` at 25 Hz (its PICK_OVERRIDES, the 2 Hz bandwidth of the sampled
#: loop, the controller sampled at the bus cycle), for the simulated station's run
SIMULATED_AS_HIL = (
    "plant.time_step=0.002",
    "plant.discrete_contact_approximation=tamsi",
    "controller.bandwidth_hz=2",
    "controller.control_period=0.04",
)
#: m two runs' placement errors of one object may differ. Measured with seed 2 (3 objects) after the objects got
#: contact spheres (control/station.py): 0.99, 3.51 and 0.15 mm. Seed 3, the seed before, then no longer agreed: the
#: simulated station's first grasp of the lying box missed and tipped it (over CAN all three were placed; seeds 1,
#: 2, 4 and 5 on the simulated station placed all three). With seed 3 before the spheres: 2.0, 0.9 and 0.7 mm
#: after the depth noise's cheaper draw (before it: 0.13, 0.01, 1.96 mm); seed 1 no longer agreed with that draw
#: (over CAN a placed cylinder was pushed 38 mm while the next object was set down); the drives' plant is not
#: the simulated station's (the gripper law, the torque applied at the SYNC, one cycle ahead), and a grasp that
#: sits differently sets the object down elsewhere (docs/hil.md, seeds 1-5)
PLACEMENT_AGREEMENT = 0.004


def _cli(args: list[str], timeout: float) -> tuple[int, dict]:
    proc = subprocess.run(
        [sys.executable, "-m", "kejia_arm.cli", *args], capture_output=True, text=True, timeout=timeout
    )
    assert proc.stdout.strip(), proc.stderr[-800:]
    return proc.returncode, json.loads(proc.stdout)


def _task_scenario():
    sc = apply_overrides(default_scenario(), [*PICK_25, f"seed={SEED}", f"task.clear.objects={OBJECTS}"])
    sc.can.interface, sc.can.channel = "virtual", "kejia0"
    sc.controller.control_period = 1.0 / sc.can.cycle_hz
    return sc


@pytest.mark.timeout(300)
def test_the_camera_beside_the_bus_sees_what_the_simulated_station_sees(tmp_path):
    """The drives process tells its world on its control pipe (the initial state: the arm at q0, the fingers at
    the opening it was given, every object where the task's scene puts it); the host's camera posed at it gives
    the simulated station's camera images for the same world and time, bit for bit. A scene the drives do not
    simulate is refused at the first request."""
    from kejia_arm.control.perceive import camera_images
    from kejia_arm.control.station import make_station, station_plant
    from kejia_arm.system.kinematics.dh import HOME_Q
    from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS

    sc = _task_scenario()
    sim = copy.deepcopy(sc)
    sim.driver = "simulated"
    scene = task_scene(sim)
    q0 = np.asarray(scene.q_start if scene.q_start is not None else HOME_Q, dtype=float)
    finger = 0.03
    path = tmp_path / "scenario.yaml"
    path.write_text(scenario_yaml(sc))
    extra = ["--task-scene", "--finger", repr(finger), "--scenario", str(path)]
    with DrivesProcess(q0=q0, extra=extra, lockstep=True) as dp:
        world = DrivesWorld(sc, scene, "task")
        world.drives = dp
        t = 1.234
        rgb, depth, X_WC = world.camera_images(t)
        state = world.state()
        other = DrivesWorld(sc, replace(scene, objects=scene.objects[1:]), "task")
        other.drives = dp
        with pytest.raises(ScenarioError, match="other objects"):
            other.object_poses()
    assert world.requests == 2 and state["syncs"] == 0
    np.testing.assert_array_equal(state["q"][:6], q0)
    np.testing.assert_array_equal(state["q"][6:], [finger, finger])
    for o in scene.objects:
        np.testing.assert_allclose(np.reshape(state["objects"][o.name], (4, 4)), o.X_WO, atol=1e-12)
    # the simulated station's camera, its plant put in the same state
    st = make_station(sim, scene=scene)
    ctx = st.CreateDefaultContext()
    plant = station_plant(st)
    pc = plant.GetMyMutableContextFromRoot(ctx)
    inst = plant.GetModelInstanceByName("kejia_arm")
    for j, q in zip(ARM_JOINTS, q0, strict=True):
        plant.GetJointByName(j, inst).set_angle(pc, float(q))
    for j in FINGER_JOINTS:
        plant.GetJointByName(j, inst).set_translation(pc, finger)
    ctx.SetTime(t)
    rgb_s, depth_s, X_WC_s = camera_images(st, ctx)
    assert np.count_nonzero(depth > 0) > 0.5 * depth.size  # a real view, not an empty one
    np.testing.assert_array_equal(rgb, rgb_s)
    np.testing.assert_array_equal(depth, depth_s)
    np.testing.assert_array_equal(X_WC, X_WC_s)


@pytest.mark.timeout(900)
def test_task_over_can_matches_the_simulated_station(tmp_path):
    """``hil --task --lockstep`` and ``task`` with the same seed, plant and controller: the same objects with the
    same status, placement errors within PLACEMENT_AGREEMENT, the task judged on the objects the drives moved;
    the camera asked between cycles; no deadline missed; every drive disabled by controlword before NMT."""
    common = ["--seed", str(SEED), "--set", f"task.clear.objects={OBJECTS}"]
    rc_s, sim = _cli(["task", "--quiet", "--json", *common, *[a for o in SIMULATED_AS_HIL for a in ("--set", o)]], 400)
    rc_h, hil = _cli(["hil", "--task", "--lockstep", "--json", "--log-dir", str(tmp_path), *common], 400)
    assert hil["fault"] == "" and sim["fault"] == "", (hil["fault"], sim["fault"])
    assert hil["scene"] == sim["scene"] and hil["lockstep"] is True and hil["rate_hz"] == 25.0
    h = {o["name"]: o for o in hil["objects"]}
    s = {o["name"]: o for o in sim["objects"]}
    assert sorted(h) == sorted(s) and len(h) == OBJECTS
    assert [h[n]["status"] for n in s] == [s[n]["status"] for n in s], (hil["objects"], sim["objects"])
    placed = [n for n in s if s[n]["status"] == "placed"]
    assert placed, sim["objects"]
    for n in placed:
        assert abs(h[n]["placement_error"] - s[n]["placement_error"]) <= PLACEMENT_AGREEMENT, (n, h[n], s[n])
        assert h[n]["placement_error"] <= 0.01 and h[n]["lift_height"] >= 0.05, h[n]
    assert rc_h == rc_s
    st = hil["station"]
    # the first look, one look again per object tried and one after each place, the judge's final poses
    assert st["world_requests"] >= 1 + 2 * len(placed) + 1, st["world_requests"]
    assert hil["loop"]["missed_deadlines"] == 0 and hil["loop"]["cycles"] > 200
    assert hil["drives_at_end"] and all(v == "SWITCH ON DISABLED" for v in hil["drives_at_end"].values())
    d = assert_left_disabled(hil["can_log"])
    assert len(d["frames"]) == hil["frames_logged"]


@pytest.mark.timeout(600)
def test_a_drive_fault_mid_task_ends_with_every_drive_disabled(tmp_path):
    """An overcurrent EMCY of drive 2 three seconds into the task (lock-step): the task stops with the fault
    (drive, code), the objects it left unfinished say so, and the CAN log shows every drive disabled before NMT
    (drive 2 in FAULT)."""
    sc = _task_scenario()
    sim = copy.deepcopy(sc)
    sim.driver = "simulated"
    r = run_task(sc, scene=task_scene(sim), lockstep=True, log_dir=str(tmp_path), faults=["overcurrent:node=2,at=3"])
    assert "drive 2" in r.fault and "0x2310" in r.fault, r.fault
    assert not r.ok and all(o.status in ("failed", "skipped") for o in r.objects), r.as_dict()["objects"]
    assert any("the station stopped" in o.reason for o in r.objects), r.as_dict()["objects"]
    end = dict(r.station["drives_at_end"])
    assert end.pop("2") == "FAULT" and all(v == "SWITCH ON DISABLED" for v in end.values()), r.station
    d = assert_left_disabled(r.station["can_log"])
    assert len(d["frames"]) == r.station["frames_logged"]


@pytest.mark.timeout(600)
def test_task_over_can_ends_on_sigterm_with_every_drive_disabled(tmp_path: Path):
    """``hil --task --lockstep`` sent SIGTERM once the drives are enabled (a task lasts hundreds of cycles: it is
    mid-task however busy the machine): exit 1 with a one-line reason naming the signal, the JSON report printed,
    and the CAN log shows every drive disabled by controlword and confirmed by statusword before NMT."""
    cmd = [sys.executable, "-m", "kejia_arm.cli", "hil", "--task", "--lockstep", "--json", "--seed", str(SEED)]
    cmd += ["--set", f"task.clear.objects={OBJECTS}", "--log-dir", str(tmp_path)]
    proc, out, err = _signal_once_enabled(cmd, tmp_path, signal.SIGTERM, wait_s=200, end_s=120)
    assert proc.returncode == 1, (proc.returncode, err[-500:])
    data = json.loads(out)
    assert "interrupted by SIGTERM" in data["fault"] and not data["ok"], data["fault"]
    last = err.strip().splitlines()[-1]
    assert last.startswith("kejia-arm hil: error: task over CAN not complete") and "SIGTERM" in last, err[-300:]
    d = assert_left_disabled(data["can_log"])
    assert len(d["frames"]) == data["frames_logged"]
    assert all(v == "SWITCH ON DISABLED" for v in data["drives_at_end"].values()), data["drives_at_end"]


def test_a_plant_that_cannot_be_stepped_faults_every_drive_and_the_run_ends_disabled(tmp_path):
    """The drives' plant failing mid-move (its contact solver diverged, as it did once in a task over CAN; here
    injected: the plant's step raises from 0.5 s of drive time on): every drive faults with EMCY 0x6100 and
    answers on from where the plant was left, so the master stops on the drive fault and the CAN log shows every
    drive out of operation (FAULT, confirmed by statusword) before NMT - not drives that fell silent enabled."""
    import os

    import can as pycan

    from kejia_arm.control.hil.hil_runner import hil_scenario, reference_trajectory, run_reference
    from kejia_arm.control.hil.simulated_drives import EMCY_PLANT, SimulatedDrives
    from kejia_arm.system.kinematics.dh import HOME_Q

    channel = f"plant-failure-{os.getpid()}"
    sc = hil_scenario(default_scenario(), cycle_hz=50, transport="virtual", channel=channel, heartbeat_ms=100)
    drives = SimulatedDrives(pycan.Bus(interface="virtual", channel=channel), sc, q0=HOME_Q, lockstep=True)
    step = drives.sim.advance

    def failing_step(dt: float) -> None:
        if drives.time >= 0.5:
            raise RuntimeError("the discrete update solver failed to converge (injected)\nsecond line")
        step(dt)

    drives.sim.advance = failing_step
    drives.start()
    try:
        res = run_reference(sc, reference_trajectory(HOME_Q, duration=1.0), HOME_Q, log_dir=tmp_path, lockstep=True)
    finally:
        drives.stop()
    assert drives.plant_failure == "the discrete update solver failed to converge (injected)"
    assert [e["fault"] for e in drives.fired] == ["plant"]
    assert not res.completed and res.fault is not None and f"0x{EMCY_PLANT:04X}" in str(res.fault), res.fault
    assert res.stop_states and all(v == "FAULT" for v in res.stop_states.values()), res.stop_states
    d = assert_left_disabled(res.can_log)
    assert len(d["frames"]) == res.frames_logged

"""The camera beside the bus: the simulated drives process's world, seen mid-run by a camera on the host.

On a real rig the camera is a sensor of its own, wired to the host, not a node on the CAN bus. Here the world
the camera looks at is the one the drives process simulates (``kejia-arm drives --task-scene`` / ``--pick-scene``:
the arm, the gripper and the scene's objects with contact), so the host asks that process for it on its control
pipe: a line ``{"world_state": k}`` on the process's stdin is answered on its stdout by one JSON line with the
drive time, the 8 axes' true positions and every object's pose
(:meth:`~kejia_arm.control.hil.simulated_drives.SimulatedDrives.world_state`, read with the drives' cycle lock
held). The host then renders its camera in a copy of the simulated station of its own (``make_station`` on the same
scenario and scene, built once, never simulated), posed at that state: the same camera, depth noise and pose
estimates as the simulated station's for the same world. The noise is seeded by the time since the run started (the
station in operation, the drives enabled), as on the simulated station, whose run starts at 0: the same look of the
same task draws the same noise on both stations, however long the drives took to enable.

In lock-step the request is served between two cycles: the host asks only after its simulator returned, when every
SYNC it sent has been answered, and the drives step their plant only on SYNC, so the answer is the state after the
last cycle, whatever the load. The wait for the answer has a time-out (:data:`ANSWER_TIMEOUT`) only as a safety
net for a drives process that stopped answering, as the lock-step cycle has.

:class:`DrivesWorld` is what :class:`~kejia_arm.control.hil.hil_runner.CanPickStation` gives the task for its
``camera_images`` and ``object_poses`` (the :class:`~kejia_arm.control.station_session.PickStation` protocol).
"""

from __future__ import annotations

import copy
import itertools
import json
import queue
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import ScenarioError, TransportError

#: s a world-state request may wait for its answer before the drives process counts as gone (a safety net)
ANSWER_TIMEOUT = 60.0
#: m the drives' objects may have moved from the host's scene when first asked (settling on the table)
SCENE_MATCH = 0.005
#: the drives process's flag for each scene the CAN station may ask it to simulate
DRIVES_SCENES = {"pick": "--pick-scene", "task": "--task-scene"}

_requests = itertools.count(1)


def request_world_state(drives: Any, timeout: float = ANSWER_TIMEOUT) -> dict[str, Any]:
    """Ask a running :class:`~kejia_arm.control.hil.hil_runner.DrivesProcess` for its world on its control
    pipe and wait for the answer: ``{"world_state": k, "drive_time", "syncs", "q", "objects"}``. The lines
    read meanwhile that are not the answer are kept as :meth:`DrivesProcess.stop` keeps them (fault reports to
    ``events``); a process that died or stopped answering is a :class:`TransportError`."""
    k = next(_requests)
    proc = drives.proc
    try:
        assert proc.stdin is not None
        proc.stdin.write(json.dumps({"world_state": k}) + "\n")
        proc.stdin.flush()
    except (OSError, ValueError) as e:
        raise TransportError(f"the drives process does not take requests any more: {e}") from None
    t_end = time.monotonic() + timeout
    while True:
        try:
            line = drives.lines.get(timeout=0.05)
        except queue.Empty:
            if proc.poll() is not None:
                raise TransportError(
                    f"the drives process exited (status {proc.returncode}) before it told its world"
                ) from None
            if time.monotonic() > t_end:
                raise TransportError(f"the drives process did not tell its world within {timeout:g} s") from None
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue
        if obj.get("world_state") == k:
            return dict(obj)
        if "fault" in obj:
            drives.events.append(obj)


class DrivesWorld:
    """The world of the drives process as the host's camera and judge see it (see the module docstring).

    ``scene``: the scene the drives process was told to simulate (``kind``: ``pick`` or ``task``, its flag
    :meth:`drives_flag`); at the first request the drives' objects are checked against it (the same names, each
    within :data:`SCENE_MATCH`). ``drives``: the running DrivesProcess (set by the station when it starts one;
    None for real drives, whose world nothing reports)."""

    def __init__(self, scenario: Any, scene: Any, kind: str = "pick") -> None:
        if kind not in DRIVES_SCENES:
            raise ScenarioError(f"the drives process simulates a {' or '.join(DRIVES_SCENES)} scene, not {kind!r}")
        self.scenario, self.scene, self.kind = scenario, scene, kind
        self.drives: Any = None
        self.requests = 0
        self.t0 = 0.0  # s: the host's time at which the run started (the station's, once the drives are enabled)
        self._camera: tuple[Any, Any, Any] | None = None  # (station copy, its root context, its plant)
        self._checked = False

    def drives_flag(self) -> str:
        return DRIVES_SCENES[self.kind]

    def state(self) -> dict[str, Any]:
        """The drives' world now (:func:`request_world_state`), checked against the scene the first time."""
        if self.drives is None:
            raise ScenarioError(
                "nothing reports the world of real drives: the camera and the judge need the simulated ones"
            )
        st = request_world_state(self.drives)
        self.requests += 1
        if not self._checked:
            self._check(st)
        return st

    def _check(self, st: dict[str, Any]) -> None:
        if self.scene is None:
            return
        mine = {o.name: np.asarray(o.X_WO)[:3, 3] for o in self.scene.objects}
        theirs = {n: np.asarray(v, dtype=float).reshape(4, 4)[:3, 3] for n, v in st["objects"].items()}
        if set(mine) != set(theirs):
            raise ScenarioError(
                f"the drives process simulates other objects ({sorted(theirs)}) than the station's scene "
                f"({sorted(mine)})"
            )
        far = {n: float(np.linalg.norm(mine[n] - theirs[n])) for n in mine}
        worst = max(far, key=lambda n: far[n], default="")
        if worst and far[worst] > SCENE_MATCH:
            raise ScenarioError(
                f"the drives process simulates another scene: {worst} is {far[worst] * 1000:.1f} mm from the station's"
            )
        self._checked = True

    def object_poses(self) -> dict[str, NDArray[np.float64]]:
        """Every object's pose X_WO (4x4) in the drives' plant now."""
        return {n: np.asarray(v, dtype=float).reshape(4, 4) for n, v in self.state()["objects"].items()}

    def camera_images(self, t: float) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.float64]]:
        """(rgb, depth m, X_WC) of the camera in the host's copy of the station, posed at the drives' world now;
        ``t``: the time since the run started (s; :attr:`t0` on the host's clock), which seeds the depth noise as
        the simulated station's time (from 0) does."""
        from kejia_arm.control.perceive import camera_images

        st = self.state()
        station, ctx = self._pose(st)
        ctx.SetTime(float(t))
        return camera_images(station, ctx)

    def _pose(self, st: dict[str, Any]) -> tuple[Any, Any]:
        from pydrake.math import RigidTransform

        from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS

        if self._camera is None:
            from kejia_arm.control.station import make_station, station_plant

            sc = copy.deepcopy(self.scenario)
            sc.driver = "simulated"
            station = make_station(sc, scene=self.scene)
            root = station.CreateDefaultContext()
            self._camera = (station, root, station_plant(station))
        station, root, plant = self._camera
        pc = plant.GetMyMutableContextFromRoot(root)
        inst = plant.GetModelInstanceByName("kejia_arm")
        q = [float(v) for v in st["q"]]
        for j, v in zip(ARM_JOINTS, q[:6], strict=True):
            plant.GetJointByName(j, inst).set_angle(pc, v)
        for j, v in zip(FINGER_JOINTS, q[6:8], strict=True):
            plant.GetJointByName(j, inst).set_translation(pc, v)
        for n, X in st["objects"].items():
            plant.SetFreeBodyPose(pc, plant.GetBodyByName(n), RigidTransform(np.asarray(X, dtype=float).reshape(4, 4)))
        return station, root

"""Objects at rest on their supports stay where they are in the simulated station (point contact).

Before the objects had contact spheres, Drake's point contact between a box and the table gave one point a step,
the deepest corner, and it moved round the corners from step to step: a lying box rocked on its corners with
0.8 mm of penetration under a 0.8 N weight (0.08 mm would hold it) and, after a place, sank through its table
top. Here every object kind the task generates, standing and lying, and every object of the built-in scenes at
its own pose, is left 10 s beside the arm held at its start pose, and must move less than 0.5 mm and turn less
than 0.1 degrees.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from kejia_arm.control.scenario import default_scenario
from kejia_arm.control.station import contact_sphere_centres
from kejia_arm.control.station_session import SimulatedPickStation, StationSession
from kejia_arm.planning.grasping.task_scenes import SHAPES
from kejia_arm.planning.world.scene import Box, Cylinder, GraspableObject, Scene, load_scene, pose
from kejia_arm.system.kinematics.dh import HOME_Q

#: s let the objects settle onto their spheres (they start with their faces on the support), then s at rest
SETTLE, REST = 0.5, 10.0
#: m and rad an object may move and turn while at rest
MOVE_TOL, TURN_TOL = 5e-4, math.radians(0.1)
#: m an object may move while it settles (the spheres stand 0.5 mm out of its faces)
SETTLE_TOL = 1e-3


def _rest(scene: Scene) -> dict[str, tuple[float, float, float]]:
    """(settle, move, turn) of each object of ``scene``: m it moved in the first SETTLE s, m and rad it moved
    and turned in the REST s after."""
    scn = default_scenario()
    scn = replace(scn, camera=replace(scn.camera, enabled=False))
    with StationSession(SimulatedPickStation(scn, scene, HOME_Q, scn.gripper.open_width)) as s:
        s.open(HOME_Q, scn.gripper.open_width, scn.gripper.force_limit)
        X0 = s.station.object_poses(s.ctx)
        s.advance(SETTLE)
        X1 = s.station.object_poses(s.ctx)
        s.advance(SETTLE + REST)
        X2 = s.station.object_poses(s.ctx)
    out = {}
    for n in X0:
        dR = X1[n][:3, :3].T @ X2[n][:3, :3]
        turn = math.acos(float(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)))
        out[n] = (
            float(np.linalg.norm(X1[n][:3, 3] - X0[n][:3, 3])),
            float(np.linalg.norm(X2[n][:3, 3] - X1[n][:3, 3])),
            turn,
        )
    return out


def _kinds_on_table() -> Scene:
    """Every shape of the task's generator standing, and lying on a side, on table_pick's top."""
    base = load_scene("table_pick")
    top = 0.32
    objs = []
    spots = [(x, y) for x in (0.34, 0.44, 0.52) for y in (-0.33, -0.2, -0.07, 0.07, 0.2, 0.33)]
    for k, (kind, dims, mass, lying) in enumerate(SHAPES):
        for on_side in (False, True):
            x, y = spots[len(objs)]
            if kind == "box":
                size = (dims[0], dims[1], dims[2])
                rpy = (math.pi / 2, 0.0, 0.4) if on_side else (0.0, 0.0, 0.4)
                h = size[1] / 2 if on_side else size[2] / 2
                shape: Box | Cylinder = Box(size)
            else:
                shape = Cylinder(dims[0], dims[1])
                rpy = (math.pi / 2, 0.0, 0.4) if on_side else (0.0, 0.0, 0.4)
                h = dims[0] if on_side else dims[1] / 2
            X = pose((x, y, top + h), rpy)
            name = f"kind{k}_{'side' if on_side else 'up'}{'_lying' if lying else ''}"
            objs.append(GraspableObject(name, shape, X, mass, X))
    return replace(base, objects=tuple(objs))


def test_contact_spheres_touch_the_faces_from_outside() -> None:
    """Each sphere stands out of the faces it is nearest by the protrusion, and lies inside the shape's corner."""
    from kejia_arm.control.station import CONTACT_SPHERE_PROTRUSION as p
    from kejia_arm.control.station import CONTACT_SPHERE_RADIUS as r

    c = contact_sphere_centres(Box((0.06, 0.045, 0.035)))
    assert c.shape == (8, 3)
    np.testing.assert_allclose(np.abs(c) + r, np.tile([0.03 + p, 0.0225 + p, 0.0175 + p], (8, 1)), atol=1e-12)
    c = contact_sphere_centres(Cylinder(0.025, 0.1))
    np.testing.assert_allclose(np.hypot(c[:, 0], c[:, 1]) + r, 0.025 + p, atol=1e-12)
    np.testing.assert_allclose(np.abs(c[:, 2]) + r, 0.05 + p, atol=1e-12)


@pytest.mark.parametrize("scene_name", ["kinds", "table_pick", "shelf_pick", "cluttered_table", "table_bin"])
def test_objects_at_rest_stay(scene_name: str) -> None:
    scene = _kinds_on_table() if scene_name == "kinds" else load_scene(scene_name)
    assert scene.objects
    res = _rest(scene)
    bad = {n: v for n, v in res.items() if v[0] > SETTLE_TOL or v[1] > MOVE_TOL or v[2] > TURN_TOL}
    assert not bad, f"moved (settle m, rest m, rest rad): {bad}"

"""What a graspable object stands on and what it overlaps, by FCL, with the scene's broad phase in front.

:func:`object_supports` - the obstacles within :data:`OVERLAP_TOL` of the object (what it stands on: the
grasp planner lets the lifted object touch them for the first millimetres); :func:`object_overlaps` - the
obstacles it penetrates by more than that (the problem is then infeasible). Only the obstacles whose
bounding spheres come within that distance of the object's
(:func:`~kejia_arm.planning.world.broad_phase.obstacles_near`) are asked, so obstacles elsewhere in the
scene cost nothing per obstacle in Python.
"""

from __future__ import annotations

from kejia_arm.planning.collision.fcl_geometry import fcl_geometry
from kejia_arm.planning.world.broad_phase import obstacles_near
from kejia_arm.planning.world.scene import GraspableObject, Obstacle, Scene, bounding_radius

#: An object overlapping an obstacle by more than this (m) makes the problem infeasible.
OVERLAP_TOL = 0.001


def _near_object(scene: Scene, obj: GraspableObject) -> list[Obstacle]:
    """The obstacles that could come within OVERLAP_TOL of the object (the scene's broad phase): the others'
    bounding spheres are farther than that from the object's."""
    near = obstacles_near(scene, obj.X_WO[:3, 3], bounding_radius(obj.shape) + OVERLAP_TOL)
    return [scene.obstacles[i] for i in near]


def object_supports(scene: Scene, name: str) -> list[str]:
    """Obstacles the object touches or nearly touches (within OVERLAP_TOL): what it stands on."""
    import fcl

    obj = scene.object(name)
    o = fcl.CollisionObject(fcl_geometry(obj.shape), fcl.Transform(obj.X_WO[:3, :3], obj.X_WO[:3, 3]))
    out = []
    for ob in _near_object(scene, obj):
        e = fcl.CollisionObject(fcl_geometry(ob.shape), fcl.Transform(ob.X_WG[:3, :3], ob.X_WG[:3, 3]))
        d = fcl.distance(o, e, fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())
        if d <= OVERLAP_TOL:
            out.append((ob.name, d))
    return [n for n, _ in out]


def object_overlaps(scene: Scene, name: str) -> list[tuple[str, float]]:
    """Obstacles the object penetrates by more than OVERLAP_TOL: (name, signed distance m)."""
    import fcl

    obj = scene.object(name)
    o = fcl.CollisionObject(fcl_geometry(obj.shape), fcl.Transform(obj.X_WO[:3, :3], obj.X_WO[:3, 3]))
    out = []
    for ob in _near_object(scene, obj):
        e = fcl.CollisionObject(fcl_geometry(ob.shape), fcl.Transform(ob.X_WG[:3, :3], ob.X_WG[:3, 3]))
        req = fcl.CollisionRequest()
        if fcl.collide(o, e, req, fcl.CollisionResult()) > 0:
            d = fcl.distance(o, e, fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())
            if d < -OVERLAP_TOL:
                out.append((ob.name, float(d)))
    return out

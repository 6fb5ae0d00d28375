"""Perception as a step of the pick: the station's camera -> the object's estimated pose.

:func:`perceive` reads ``camera_rgb_image``, ``camera_depth_image`` and ``camera_pose``
from a diagram that exports them (the station, or a diagram around it); :func:`perceive_rendered`
takes the same images from a :class:`~kejia_arm.control.camera.ViewRenderer` (the pick's
:func:`look`: no station is built to take a picture). Either back-projects the
depth into the world and runs
:func:`~kejia_arm.planning.perception.object_pose.estimate_object_pose` against the object's
model (its shape, size and colour from the scene file; not its pose). :func:`pose_error`
compares an estimate with a true pose (the simulator's), with the box's symmetry."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.control import ports
from kejia_arm.control.camera import intrinsics
from kejia_arm.control.scenario import Scenario
from kejia_arm.planning.perception.object_pose import PoseEstimate, estimate_object_pose, yaw_error
from kejia_arm.planning.perception.point_cloud import PointCloud, depth_to_cloud

#: s between the depth frames fused by :func:`perceive` (a Kinect v1 streams at 30 Hz)
FRAME_PERIOD = 1.0 / 30.0


def camera_images(diagram: Any, context: Any) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.float64]]:
    """(rgb (h, w, 3) uint8, depth (h, w) m, X_WC 4x4) from the diagram's camera ports."""
    rgb = np.array(diagram.GetOutputPort(ports.CAMERA_RGB_IMAGE).Eval(context).data)[:, :, :3]
    depth = np.array(diagram.GetOutputPort(ports.CAMERA_DEPTH_IMAGE).Eval(context).data)[:, :, 0]
    X_WC = diagram.GetOutputPort(ports.CAMERA_POSE).Eval(context).GetAsMatrix4()
    return rgb, depth, X_WC


def perceive(
    diagram: Any, context: Any, scenario: Scenario, obj: Any, *, frames: int | None = None
) -> tuple[PoseEstimate, PointCloud, dict[str, Any]]:
    """Estimate ``obj``'s pose (a scene GraspableObject: its shape and colour are used) from the camera.

    ``frames`` (default ``camera.frames``) depth images, ``FRAME_PERIOD`` apart from the
    context's time (evaluated on a copy of the context; ``context`` is not changed), are
    back-projected and fused into one cloud: the noise of a Kinect-class camera is
    independent from frame to frame in the model, so the fit sees it averaged.
    Returns (estimate, the fused cloud, the first frame's images: ``rgb``, ``depth``, ``X_WC``)."""
    if not diagram.HasOutputPort(ports.CAMERA_DEPTH_IMAGE):
        raise ValueError("the station has no camera (scenario camera.enabled: false)")
    ctx = context.Clone()
    t0 = context.get_time()

    def frame(k: int) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.float64]]:
        ctx.SetTime(t0 + k * FRAME_PERIOD)
        return camera_images(diagram, ctx)

    return _fused_estimate(frame, scenario, obj, frames)


def perceive_rendered(
    renderer: Any, scenario: Scenario, obj: Any, X_WB: Any, *, t0: float = 0.0, frames: int | None = None
) -> tuple[PoseEstimate, PointCloud, dict[str, Any]]:
    """:func:`perceive` with a :class:`~kejia_arm.control.camera.ViewRenderer` (its arm posed) in place of a
    station: the camera of ``scenario.camera`` (its pose from ``X_WB``, the arm mount's pose) gives the colour
    image once and the noisy depth at ``t0 + k FRAME_PERIOD`` - the images the station's camera ports give for
    that state at that time, without building a station to take them."""
    X_WC = renderer.camera_pose(scenario.camera, X_WB)
    rgb = renderer.color(X_WC)

    def frame(k: int) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.float64]]:
        return rgb, renderer.depth(X_WC, t0 + k * FRAME_PERIOD), X_WC

    return _fused_estimate(frame, scenario, obj, frames)


def _fused_estimate(
    frame: Any, scenario: Scenario, obj: Any, frames: int | None
) -> tuple[PoseEstimate, PointCloud, dict[str, Any]]:
    """The estimate from ``frames`` (default ``camera.frames``) views ``frame(k)`` = (rgb, depth, X_WC)
    back-projected and fused into one cloud; returns it, the cloud and the first frame's images."""
    n = scenario.camera.frames if frames is None else int(frames)
    K = intrinsics(scenario.camera)
    clouds = []
    first: dict[str, Any] = {}
    for k in range(n):
        rgb, depth, X_WC = frame(k)
        if k == 0:
            first = {"rgb": rgb, "depth": depth, "X_WC": X_WC}
        clouds.append(depth_to_cloud(depth, K, X_WC, rgb))
    cloud = PointCloud(
        np.concatenate([c.points for c in clouds]),
        np.concatenate([c.colors for c in clouds]),
        np.concatenate([c.pixels for c in clouds]),
    )
    est = estimate_object_pose(cloud, obj.shape, obj.color, first["X_WC"][:3, 3], seed=scenario.seed)
    return est, cloud, first


def pose_error(est: PoseEstimate, X_WO_true: NDArray[np.float64]) -> tuple[float, float]:
    """(position error m, yaw error rad modulo the shape's symmetry; nan for a cylinder)."""
    if est.X_WO is None:
        return math.nan, math.nan
    X = np.asarray(X_WO_true, dtype=float)
    e_p = float(np.linalg.norm(est.X_WO[:3, 3] - X[:3, 3]))
    if est.yaw_period >= 2 * math.pi - 1e-9:
        return e_p, math.nan
    yaw_t = math.atan2(X[1, 0], X[0, 0])
    yaw_e = math.atan2(est.X_WO[1, 0], est.X_WO[0, 0])
    return e_p, yaw_error(yaw_e, yaw_t, est.yaw_period)


@dataclass
class Sighting:
    """What the pick's perception step saw: the estimate, its error against the simulator's truth,
    the first frame's images and the fused cloud (world frame)."""

    estimate: PoseEstimate
    position_error: float  # m (nan if nothing was estimated)
    yaw_error: float  # rad, modulo the shape's symmetry (nan for a cylinder or no estimate)
    images: dict[str, Any] = field(repr=False)
    cloud: PointCloud = field(repr=False)
    wall_time: float = 0.0
    #: the pose the planner is given (the estimate, offset where a test asks)
    planned_X_WO: NDArray[np.float64] | None = None
    #: which camera position this view was taken from (:func:`look_around`; 0 = ``camera.position``)
    view: int = 0
    #: every view :func:`look_around` took (view, position_B, status, points)
    views: list[dict[str, Any]] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        e = self.estimate
        return {
            "status": e.status.value,
            "message": e.message,
            "X_WO_estimated": None if e.X_WO is None else np.round(e.X_WO, 6).tolist(),
            # None where there is no estimate, or no yaw (a cylinder): JSON has no NaN
            "position_error_mm": self.position_error * 1000 if math.isfinite(self.position_error) else None,
            "yaw_error_deg": math.degrees(self.yaw_error) if math.isfinite(self.yaw_error) else None,
            "points": e.n_points,
            "wall_time": self.wall_time,
            "view": self.view,
            "views": self.views,
        }


def scene_renderer(scenario: Scenario, scene: Any) -> Any:
    """A :class:`~kejia_arm.control.camera.ViewRenderer` of the simulated ``scene`` (the station's plant and
    scene graph, as the station's camera renders them)."""
    from kejia_arm.control.camera import ViewRenderer
    from kejia_arm.control.station import build_plant

    return ViewRenderer(lambda b: build_plant(b, scenario, scene)[:2], scenario.camera, scenario.seed)


def look(scenario: Scenario, scene: Any, name: str, q_start: Any, *, renderer: Any = None) -> Sighting:
    """Put the arm of ``scene`` (the simulator's truth) at ``q_start`` with the fingers open, and estimate
    object ``name``'s pose from the camera at time 0: :func:`perceive_rendered`, on ``renderer`` (a
    :func:`scene_renderer` of ``scene``; made here if not given) - the images the station's camera gives in
    that state.

    The scene's pose of the object is used only by the simulator (where it stands) and to
    state the estimate's error; the estimator gets the images, the camera pose and the
    object's shape and colour."""
    import time

    from kejia_arm.control.station import arm_mount

    t0 = time.perf_counter()
    r = scene_renderer(scenario, scene) if renderer is None else renderer
    r.set_arm(q_start, float(scenario.gripper.open_width))
    obj = scene.object(name)
    est, cloud, images = perceive_rendered(r, scenario, obj, arm_mount(scene))
    e_p, e_y = pose_error(est, obj.X_WO)
    return Sighting(est, e_p, e_y, images, cloud, time.perf_counter() - t0)


#: An estimate from fewer of the object's points than this is looked at again from the head camera's other
#: positions. A 4 x 4 cm box seen from above shows only its top face at ~120 points, whose edges (a few pixels
#: each) leave the yaw loose: on cluttered_table seed 16 (its obstacles as ``bench pick --obstacles 3-8`` draws
#: them) the first view's 122 points gave a yaw 29 deg off, the other two positions' 747 and 605 points 0 deg.
LOOK_AGAIN_POINTS = 300


def look_around(scenario: Scenario, scene: Any, name: str, q_start: Any) -> Sighting:
    """:func:`look` from the camera's position, then from each of ``camera.look_again_from`` in turn
    (the head camera moved there, looking at ``camera.target``) while no view has given an estimate from
    :data:`LOOK_AGAIN_POINTS` of the object's points or more.

    Returns the first view's sighting that has such an estimate, else the one whose estimate has the most
    points, else the first view's (its status stays ``not_seen`` and its message names how many views saw
    too little). ``view`` says which view it is (0 = the camera's own position), ``views`` what each tried
    view found; ``wall_time`` is that of all of them."""
    import copy
    import time

    t0 = time.perf_counter()
    renderer = scene_renderer(scenario, scene)  # one render copy for every view: only the camera moves
    first = look(scenario, scene, name, q_start, renderer=renderer)
    tried = [_view_note(0, scenario.camera.position, first)]
    if (first.estimate.ok and first.estimate.n_points >= LOOK_AGAIN_POINTS) or scenario.camera.mount != "head":
        first.views = tried
        return first
    best = first if first.estimate.ok else None
    for k, pos in enumerate(scenario.camera.look_again_from, start=1):
        sc = copy.deepcopy(scenario)
        sc.camera.position = [float(x) for x in pos]
        s = look(sc, scene, name, q_start, renderer=renderer)
        s.view = k
        tried.append(_view_note(k, pos, s))
        if s.estimate.ok and (best is None or s.estimate.n_points > best.estimate.n_points):
            best = s
        if s.estimate.ok and s.estimate.n_points >= LOOK_AGAIN_POINTS:
            break
    if best is not None:
        best.views, best.wall_time = tried, time.perf_counter() - t0
        return best
    first.views, first.wall_time = tried, time.perf_counter() - t0
    if len(tried) > 1:
        first.estimate.message = f"{first.estimate.message}; so from every one of {len(tried)} camera positions"
    return first


def _view_note(k: int, pos: Any, s: Sighting) -> dict[str, Any]:
    return {"view": k, "position_B": [float(x) for x in pos], "status": s.estimate.status.value,
            "points": s.estimate.n_points}


def show_in_meshcat(meshcat: Any, sight: Sighting, obj: Any, prefix: str = "/perception") -> None:
    """Draw what the camera saw in Meshcat: its coloured cloud (the camera image, back-projected;
    every 4th point), the segmented object points (magenta), the fitted model (translucent
    green) and the camera frame (a triad)."""
    from pydrake.geometry import Box as DrakeBox
    from pydrake.geometry import Cylinder as DrakeCylinder
    from pydrake.geometry import Rgba
    from pydrake.math import RigidTransform
    from pydrake.perception import BaseField, Fields
    from pydrake.perception import PointCloud as DrakeCloud

    from kejia_arm.planning.world.scene import Box

    def cloud(points: NDArray[np.float64], colors: NDArray[np.float64] | None) -> Any:
        fields = Fields(BaseField.kXYZs | (BaseField.kRGBs if colors is not None else BaseField.kNone))
        pc = DrakeCloud(len(points), fields)
        pc.mutable_xyzs()[:] = points.T
        if colors is not None:
            pc.mutable_rgbs()[:] = np.clip(colors * 255, 0, 255).astype(np.uint8).T
        return pc

    c = sight.cloud
    step = slice(None, None, 4)
    colors = None if c.colors is None else c.colors[step]
    meshcat.SetObject(f"{prefix}/camera_cloud", cloud(c.points[step], colors), point_size=0.003)
    e = sight.estimate
    if len(e.object_points):
        meshcat.SetObject(
            f"{prefix}/object_points", cloud(e.object_points, None), point_size=0.004, rgba=Rgba(1, 0, 1, 1)
        )
    if e.X_WO is not None:
        shp = obj.shape
        geom = DrakeBox(*shp.size) if isinstance(shp, Box) else DrakeCylinder(shp.radius, shp.length)
        meshcat.SetObject(f"{prefix}/estimate", geom, Rgba(0.1, 0.9, 0.2, 0.35))
        meshcat.SetTransform(f"{prefix}/estimate", RigidTransform(e.X_WO))
    X_WC = RigidTransform(sight.images["X_WC"])
    for k, (axis, rgba) in enumerate(((0, Rgba(1, 0, 0, 1)), (1, Rgba(0, 1, 0, 1)), (2, Rgba(0, 0, 1, 1)))):
        size = [0.005, 0.005, 0.005]
        size[axis] = 0.08
        off = np.zeros(3)
        off[axis] = 0.04
        meshcat.SetObject(f"{prefix}/camera/axis{k}", DrakeBox(*size), rgba)
        meshcat.SetTransform(f"{prefix}/camera/axis{k}", X_WC @ RigidTransform(off))

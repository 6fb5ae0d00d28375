"""The station's simulated RGB-D camera: Drake's ``RgbdSensor`` with a Kinect-class depth-noise model.

:func:`add_camera` adds to a station under construction a ``camera`` system (:class:`OnDemandCamera`)
and a :class:`DepthNoise` system between the camera's depth image and the station's
``camera_depth_image`` port. The camera renders with a ``RenderEngineVtk`` renderer (headless
here: no display, no GPU; ``RenderEngineGl`` needs an X display) and an ``RgbdSensor`` (colour,
depth, labels) at the scenario's camera pose, both in a diagram of their own: a second copy of
the station's plant and scene graph, which takes the station plant's state whenever an image is
asked for. The simulation's scene graph therefore has no renderer, whose poses it would
otherwise update at every time step; the camera costs nothing until its ports are evaluated.

Depth-noise model (per pixel, applied to the rendered, noise-free depth ``z`` in m):

* **Axial** (along the ray): Gaussian with standard deviation
  ``sigma_z = 0.0012 + 0.0019 (z - 0.4)^2`` m for incidence angles ``theta`` up to 60 deg,
  plus ``0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2`` above 60 deg
  (Nguyen, Izadi & Lovell, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction
  and Tracking", 3DIMPVT 2012, their fit for Kinect v1). The quadratic growth with range
  is what Khoshelham & Elberink ("Accuracy and Resolution of Kinect Depth Data for Indoor
  Mapping Applications", Sensors 2012) derived and measured: a few mm at 1 m, ~4 cm at 5 m.
* **Lateral** (across the image): each pixel reads the depth of a neighbour displaced by
  a Gaussian of ``sigma_L = 0.8 + 0.035 theta / (pi/2 - theta)`` pixels (Nguyen et al.'s
  lateral fit), rounded to whole pixels: edges jitter by about a pixel.
* **Dropouts**: no reading (depth 0, the Kinect's "no data" value) where the surface is
  seen at more than ``dropout_angle_deg`` (default 78 deg) from its normal - the
  structured-light pattern is not matched at grazing incidence; the threshold is this
  project's choice (Nguyen et al. measured up to about 70-80 deg), not a published figure.
  Pixels nearer than ``depth_min`` or beyond ``depth_max`` read 0 as well.

``theta`` is computed from the rendered depth itself: the normal of each pixel from the
cross product of its neighbours' back-projected points. The noise is a pure function of the
context (its random generator is seeded with the scenario's seed and the time in ms), so
evaluating the port twice at the same time gives the same image.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.control.scenario import CameraSettings
from kejia_arm.planning.perception.point_cloud import Intrinsics

RENDERER = "kejia_vtk"
#: the last link of the arm, to which a wrist camera is fixed
WRIST_BODY = "link6"


def intrinsics(cam: CameraSettings) -> Intrinsics:
    """The camera's pinhole model from its settings (square pixels, centred principal point)."""
    return Intrinsics.centred(cam.width, cam.height, cam.focal_px)


def look_at(position: Any, target: Any) -> NDArray[np.float64]:
    """X (4x4) of a camera frame (z to ``target``, x right, y down in the image) at ``position``.

    "Right" is horizontal (world z up); a camera looking straight up or down is refused."""
    p = np.asarray(position, dtype=float)
    z = np.asarray(target, dtype=float) - p
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-6:
        raise ValueError("the camera looks straight up or down; move its target sideways")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, y, z])
    X[:3, 3] = p
    return X


# ------------------------------------------------------------------ the noise model
def axial_sigma(z: NDArray[np.float64], theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Nguyen et al. 2012's axial standard deviation (m) at range z (m) and incidence theta (rad)."""
    z, theta = np.broadcast_arrays(np.asarray(z, dtype=float), np.asarray(theta, dtype=float))
    s = np.array(0.0012 + 0.0019 * (z - 0.4) ** 2)
    big = theta > math.radians(60)  # the incidence term, only where it applies (a few pixels of an image)
    if big.any():
        th = np.minimum(theta[big], math.radians(89.0))
        s[big] += 0.0001 / np.sqrt(np.maximum(z[big], 1e-3)) * th**2 / (math.pi / 2 - th) ** 2
    return s


def lateral_sigma_px(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Nguyen et al. 2012's lateral standard deviation (pixels) at incidence theta (rad)."""
    th = np.minimum(theta, math.radians(89.0))
    return 0.8 + 0.035 * th / (math.pi / 2 - th)


def incidence_angles(depth: NDArray[np.float64], K: Intrinsics) -> NDArray[np.float64]:
    """Angle (rad) between each pixel's ray and its surface normal (pi/2 where undefined: the image's border, a
    pixel without a reading or with a neighbour without one).

    The normal is the cross product of the central differences, along the image's rows and columns, of the
    back-projected points ``p = z (a, b, 1)`` (``a = (u + 1/2 - cx) / fx``, ``b = (v + 1/2 - cy) / fy``). Written
    out with ``S_u = (z[u+1] + z[u-1]) / fx``, ``S_v = (z[v+1] + z[v-1]) / fy`` and the depth differences
    ``dz_u = z[u+1] - z[u-1]``, ``dz_v = z[v+1] - z[v-1]``, that normal is ``n = (-dz_u S_v, -dz_v S_u,
    a dz_u S_v + b dz_v S_u + S_u S_v)`` and ``n . (a, b, 1) = S_u S_v``, so the cosine is
    ``S_u S_v / (|n| |(a, b, 1)|)``: a dozen whole-image operations instead of the products' differences."""
    h, w = depth.shape
    theta = np.full((h, w), math.pi / 2)
    if h < 3 or w < 3:
        return theta
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    left, right, up, down = z[1:-1, :-2], z[1:-1, 2:], z[:-2, 1:-1], z[2:, 1:-1]
    s_u = (right + left) * (1.0 / K.fx)
    s_v = (down + up) * (1.0 / K.fy)
    p = (right - left) * s_v
    q = (down - up) * s_u
    r = s_u * s_v
    a = ((np.arange(1, w - 1) + 0.5 - K.cx) / K.fx)[None, :]
    b = ((np.arange(1, h - 1) + 0.5 - K.cy) / K.fy)[:, None]
    nz = a * p + b * q + r
    ray = np.sqrt(a * a + (b * b + 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.abs(r) / (np.sqrt(p * p + q * q + nz * nz) * ray)
    inner = np.arccos(np.minimum(c, 1.0))  # nan where a neighbour has no reading, or the normal is 0
    inner[np.isnan(inner) | np.isnan(z[1:-1, 1:-1])] = math.pi / 2
    theta[1:-1, 1:-1] = inner
    return theta


#: bits of the uniform integers :func:`standard_normals` draws
QUANTILE_BITS = 16


@functools.cache
def normal_quantiles() -> NDArray[np.float32]:
    """The standard normal's quantiles at the centres of 2^16 equal-probability bins (float32, made once): a
    uniform 16-bit integer k gives the normal deviate ``normal_quantiles()[k]``, whose distribution function is
    Phi's to within 2^-16 (the tails end at +-4.32 sigma)."""
    from statistics import NormalDist

    n = 1 << QUANTILE_BITS
    inv = NormalDist().inv_cdf
    upper = np.array([inv((k + 0.5) / n) for k in range(n // 2, n)])
    return np.concatenate([-upper[::-1], upper]).astype(np.float32)


def standard_normals(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.float32]:
    """Independent standard normal deviates of ``shape``: uniform 16-bit integers of ``rng`` looked up in
    :func:`normal_quantiles` (a sixth of the time of drawing normal floats)."""
    return normal_quantiles()[rng.integers(0, 1 << QUANTILE_BITS, size=shape, dtype=np.uint16)]


def noisy_depth(
    depth: NDArray[np.float64],
    K: Intrinsics,
    rng: np.random.Generator,
    *,
    scale: float = 1.0,
    dropout_angle: float = math.radians(78.0),
    depth_range: tuple[float, float] = (0.5, 4.5),
) -> NDArray[np.float32]:
    """The depth image (m; 0 = no reading) the modelled sensor returns for the noise-free ``depth``.

    The deviates are :func:`standard_normals` (the lateral offsets of rows and columns, then the axial noise);
    a pixel reads its displaced neighbour through one flat index (``take``)."""
    depth = np.asarray(depth, dtype=float)
    h, w = depth.shape
    theta = incidence_angles(depth, K)
    valid = (depth >= depth_range[0]) & (depth <= depth_range[1]) & (theta <= dropout_angle)  # False for nan
    if scale > 0:
        g = standard_normals(rng, (3, h, w))
        s_l = scale * lateral_sigma_px(theta)
        rows = np.clip(np.arange(h)[:, None] + np.rint(g[1] * s_l).astype(np.intp), 0, h - 1)
        cols = np.clip(np.arange(w)[None, :] + np.rint(g[0] * s_l).astype(np.intp), 0, w - 1)
        idx = rows * w + cols
        z = depth.take(idx)
        valid = valid.take(idx) & valid
        zv = np.where(valid, z, 1.0)  # no arithmetic on the pixels without a reading (inf, nan)
        z = zv + scale * axial_sigma(zv, theta.take(idx)) * g[2]
    else:
        z = depth
    return np.where(valid, z, 0.0).astype(np.float32)


# ------------------------------------------------------------------ Drake systems
def _depth_noise_system(K: Intrinsics, cam: CameraSettings, seed: int) -> Any:
    from pydrake.systems.framework import LeafSystem
    from pydrake.systems.sensors import ImageDepth32F

    class DepthNoise(LeafSystem):
        """Depth image in -> the noise model's depth image out (pure: seeded by seed and time)."""

        def __init__(self) -> None:
            super().__init__()
            blank = ImageDepth32F(K.width, K.height)
            self.depth_in = self.DeclareAbstractInputPort("depth_clean", _abstract(blank))
            self.DeclareAbstractOutputPort("depth", lambda: _abstract(blank), self._calc)

        def _calc(self, context: Any, out: Any) -> None:
            img = self.depth_in.Eval(context)
            clean = np.array(img.data, dtype=float).reshape(K.height, K.width)
            rng = np.random.default_rng([seed & 0xFFFFFFFF, int(round(context.get_time() * 1000))])
            z = noisy_depth(
                clean,
                K,
                rng,
                scale=cam.noise_scale if cam.depth_noise else 0.0,
                dropout_angle=math.radians(cam.dropout_angle_deg),
                depth_range=(cam.depth_min, cam.depth_max),
            )
            res = ImageDepth32F(K.width, K.height)
            res.mutable_data[:, :, 0] = z
            out.set_value(res)

    return DepthNoise()


def _abstract(v: Any) -> Any:
    from pydrake.common.value import AbstractValue

    return AbstractValue.Make(v)


@dataclass
class CameraPorts:
    """Output ports of the camera systems, for the station to export."""

    rgb: Any
    depth: Any
    label: Any
    pose: Any


def _camera_pose(cam: CameraSettings, X_WB: Any) -> Any:
    """The camera's pose in its parent frame (the world for a head camera, :data:`WRIST_BODY` for a wrist
    camera); ``X_WB`` the arm mount's pose, in which a head camera's position and target are given."""
    from pydrake.math import RigidTransform, RollPitchYaw

    if cam.mount == "head":
        return X_WB @ RigidTransform(look_at(cam.position, cam.target))
    return RigidTransform(RollPitchYaw(np.radians(cam.wrist_rpy_deg)), np.asarray(cam.wrist_xyz, dtype=float))


def _render_diagram(
    build_plant: Callable[[Any], tuple[Any, Any]], cam: CameraSettings, X_PC: Any
) -> tuple[Any, Any, Any]:
    """(diagram, its plant, its RgbdSensor): a copy of the station's plant and scene graph made by
    ``build_plant`` (given a DiagramBuilder), the renderer and the sensor at ``X_PC`` in its parent frame."""
    from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.sensors import RgbdSensor

    builder = DiagramBuilder()
    plant, scene_graph = build_plant(builder)
    scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    color_cam, depth_cam = _render_cameras(cam)
    if cam.mount == "head":
        parent = scene_graph.world_frame_id()
    else:
        parent = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(WRIST_BODY).index())
    sensor = builder.AddNamedSystem("sensor", RgbdSensor(parent, X_PC, color_cam, depth_cam))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return builder.Build(), plant, sensor


def _render_cameras(cam: CameraSettings) -> tuple[Any, Any]:
    """(ColorRenderCamera, DepthRenderCamera) of the settings, as the station's RgbdSensor renders them: the
    true depth over a wider range than the sensor's (the noise model applies the range)."""
    from pydrake.geometry import ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera, RenderCameraCore
    from pydrake.math import RigidTransform
    from pydrake.systems.sensors import CameraInfo

    K = intrinsics(cam)
    info = CameraInfo(K.width, K.height, K.fx, K.fy, K.cx, K.cy)
    near = min(0.05, cam.depth_min * 0.5)
    core = RenderCameraCore(RENDERER, info, ClippingRange(near, cam.depth_max * 1.5), RigidTransform())
    return ColorRenderCamera(core), DepthRenderCamera(core, DepthRange(near * 1.01, cam.depth_max * 1.4))


class ViewRenderer:
    """One renderer for depth views at any joint angles and camera pose: a copy of the station's plant and
    scene graph with a VTK renderer, built once (by ``build_plant``, as :func:`add_camera` takes it) and
    re-posed for every view. :meth:`depth` is what the station's camera and depth-noise systems give for the
    same state, pose and time (the same renderer settings, the same noise seeded by ``seed`` and the time)."""

    def __init__(self, build_plant: Callable[[Any], tuple[Any, Any]], cam: CameraSettings, seed: int) -> None:
        from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams
        from pydrake.systems.framework import DiagramBuilder

        builder = DiagramBuilder()
        self.plant, self.scene_graph = build_plant(builder)
        self.scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
        self.diagram = builder.Build()
        self.root = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.root)
        self.sg_context = self.scene_graph.GetMyContextFromRoot(self.root)
        self.color_camera, self.camera = _render_cameras(cam)
        self.cam = cam
        self.seed = seed
        self.K = intrinsics(cam)
        self.renders = 0

    def set_arm(self, q: Any, finger: float) -> None:
        """Pose the render copy's arm at joint angles ``q`` (6, rad), each finger at ``finger`` (m)."""
        from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS

        inst = self.plant.GetModelInstanceByName("kejia_arm")
        for j, v in zip(ARM_JOINTS, np.asarray(q, dtype=float).reshape(-1), strict=True):
            self.plant.GetJointByName(j, inst).set_angle(self.plant_context, float(v))
        for j in FINGER_JOINTS:
            self.plant.GetJointByName(j, inst).set_translation(self.plant_context, float(finger))

    def set_positions(self, q_all: Any) -> None:
        """Pose the whole render copy (arm, fingers and free objects) at a plant's generalized positions: the
        simulated station's, whose plant is built by the same function."""
        self.plant.SetPositions(self.plant_context, np.asarray(q_all, dtype=float))

    def clean_depth(self, X_WC: NDArray[np.float64]) -> NDArray[np.float64]:
        """The noise-free depth image (h, w) m rendered from ``X_WC`` (camera frame: z optical axis, x right,
        y down) with the render copy as it is posed."""
        from pydrake.math import RigidTransform

        query = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        img = query.RenderDepthImage(self.camera, self.scene_graph.world_frame_id(), RigidTransform(np.asarray(X_WC)))
        self.renders += 1
        return np.array(img.data, dtype=float).reshape(self.K.height, self.K.width)

    def color(self, X_WC: NDArray[np.float64]) -> NDArray[np.uint8]:
        """The colour image (h, w, 3) rendered from ``X_WC`` with the render copy as it is posed."""
        from pydrake.math import RigidTransform

        query = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        cam = self.color_camera
        img = query.RenderColorImage(cam, self.scene_graph.world_frame_id(), RigidTransform(np.asarray(X_WC)))
        self.renders += 1
        return np.array(img.data)[:, :, :3]

    def camera_pose(self, cam: CameraSettings, X_WB: Any) -> NDArray[np.float64]:
        """``X_WC`` (4x4) of a camera of settings ``cam`` with the render copy as it is posed: a head camera's
        from its position and target in the mount frame (``X_WB``, 4x4 or RigidTransform), a wrist camera's
        from the pose of :data:`WRIST_BODY` - the station camera's ``body_pose_in_world``."""
        from pydrake.math import RigidTransform

        X_PC = _camera_pose(cam, RigidTransform(X_WB))
        if cam.mount == "head":
            return np.asarray(X_PC.GetAsMatrix4())
        body = self.plant.GetBodyByName(WRIST_BODY)
        return np.asarray((self.plant.EvalBodyPoseInWorld(self.plant_context, body) @ X_PC).GetAsMatrix4())

    def depth(self, X_WC: NDArray[np.float64], t: float = 0.0) -> NDArray[np.float32]:
        """The depth image (h, w) m the station's camera gives from ``X_WC`` at time ``t`` (s): the clean
        render with the noise model, seeded as :class:`DepthNoise` seeds it."""
        cam = self.cam
        rng = np.random.default_rng([self.seed & 0xFFFFFFFF, int(round(t * 1000))])
        return noisy_depth(
            self.clean_depth(X_WC),
            self.K,
            rng,
            scale=cam.noise_scale if cam.depth_noise else 0.0,
            dropout_angle=math.radians(cam.dropout_angle_deg),
            depth_range=(cam.depth_min, cam.depth_max),
        )


def _on_demand_camera(plant: Any, build_plant: Callable[[Any], tuple[Any, Any]], cam: CameraSettings, X_WB: Any) -> Any:
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import LeafSystem
    from pydrake.systems.sensors import ImageDepth32F, ImageLabel16I, ImageRgba8U

    K = intrinsics(cam)
    X_PC = _camera_pose(cam, X_WB)  # a pose that cannot be made is refused here, when the station is built

    class OnDemandCamera(LeafSystem):
        """The RgbdSensor of a private render diagram, posed from the ``plant_state`` input (the station
        plant's state) when one of its outputs is evaluated: ``color_image``, ``depth_image_32f``,
        ``label_image`` and ``body_pose_in_world``, as the sensor's ports of the same names. The render
        diagram is built at the first evaluation (a station that never looks pays nothing for it)."""

        def __init__(self) -> None:
            super().__init__()
            self._render: tuple[Any, Any, Any, Any] | None = None
            self.state_in = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
            models = {
                "color_image": ImageRgba8U(K.width, K.height),
                "depth_image_32f": ImageDepth32F(K.width, K.height),
                "label_image": ImageLabel16I(K.width, K.height),
                "body_pose_in_world": RigidTransform(),
            }
            for name, model in models.items():
                self.DeclareAbstractOutputPort(
                    name,
                    lambda model=model: AbstractValue.Make(model),
                    self._calc_from(name),
                    prerequisites_of_calc={self.input_port_ticket(self.state_in.get_index())},
                )

        def _posed(self, context: Any) -> tuple[Any, Any]:
            """(the sensor, its context) with the render copy in the station plant's state."""
            if self._render is None:
                diagram, render_plant, sensor = _render_diagram(build_plant, cam, X_PC)
                root = diagram.CreateDefaultContext()
                self._render = (render_plant, sensor, render_plant.GetMyMutableContextFromRoot(root), root)
            render_plant, sensor, plant_context, root = self._render
            render_plant.SetPositionsAndVelocities(plant_context, self.state_in.Eval(context))
            return sensor, sensor.GetMyContextFromRoot(root)

        def _calc_from(self, name: str) -> Callable[[Any, Any], None]:
            def calc(context: Any, out: Any) -> None:
                sensor, sensor_context = self._posed(context)
                out.SetFrom(sensor.GetOutputPort(name).EvalAbstract(sensor_context))

            return calc

    return OnDemandCamera()


def add_camera(
    builder: Any,
    plant: Any,
    build_plant: Callable[[Any], tuple[Any, Any]],
    cam: CameraSettings,
    X_WB: Any,
    seed: int,
) -> CameraPorts:
    """Add the ``camera`` (:class:`OnDemandCamera`, its input the state of ``plant``) and the ``depth_noise``
    system; return their ports.

    ``build_plant``: adds to a DiagramBuilder a copy of the station's plant (finalized, with the same
    geometry and the same state layout as ``plant``) and its scene graph, returning both; the camera
    renders in that copy. ``X_WB``: the arm mount's pose (RigidTransform), in which a head camera's
    position and target are given."""
    K = intrinsics(cam)
    camera = builder.AddNamedSystem("camera", _on_demand_camera(plant, build_plant, cam, X_WB))
    builder.Connect(plant.get_state_output_port(), camera.get_input_port(0))
    noise = builder.AddNamedSystem("depth_noise", _depth_noise_system(K, cam, seed))
    builder.Connect(camera.GetOutputPort("depth_image_32f"), noise.get_input_port(0))
    return CameraPorts(
        camera.GetOutputPort("color_image"),
        noise.get_output_port(0),
        camera.GetOutputPort("label_image"),
        camera.GetOutputPort("body_pose_in_world"),
    )

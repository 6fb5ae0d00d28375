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
    s = 0.0012 + 0.0019 * (z - 0.4) ** 2
    big = theta > math.radians(60)
    th = np.minimum(theta, math.radians(89.0))
    extra = 0.0001 / np.sqrt(np.maximum(z, 1e-3)) * th**2 / (math.pi / 2 - th) ** 2
    return np.where(big, s + extra, s)


def lateral_sigma_px(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Nguyen et al. 2012's lateral standard deviation (pixels) at incidence theta (rad)."""
    th = np.minimum(theta, math.radians(89.0))
    return 0.8 + 0.035 * th / (math.pi / 2 - th)


def incidence_angles(depth: NDArray[np.float64], K: Intrinsics) -> NDArray[np.float64]:
    """Angle (rad) between each pixel's ray and its surface normal (pi/2 where undefined).

    The normal is the cross product of the central differences of the back-projected points along
    the image's rows and columns, computed per coordinate (whole images, no (h, w, 3) stacks)."""
    h, w = depth.shape
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    x = ((np.arange(w) + 0.5 - K.cx) / K.fx)[None, :] * z
    y = ((np.arange(h) + 0.5 - K.cy) / K.fy)[:, None] * z

    def across_columns(a: NDArray[np.float64]) -> NDArray[np.float64]:
        d = np.full_like(a, np.nan)
        d[:, 1:-1] = a[:, 2:] - a[:, :-2]
        return d

    def across_rows(a: NDArray[np.float64]) -> NDArray[np.float64]:
        d = np.full_like(a, np.nan)
        d[1:-1] = a[2:] - a[:-2]
        return d

    ax, ay, az = across_columns(x), across_columns(y), across_columns(z)
    bx, by, bz = across_rows(x), across_rows(y), across_rows(z)
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    norm_n = np.sqrt((nx * nx + ny * ny) + nz * nz)
    norm_p = np.sqrt((x * x + y * y) + z * z)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.abs((nx * x + ny * y) + nz * z) / (norm_n * norm_p)
    theta = np.arccos(np.clip(c, 0.0, 1.0))
    return np.where(np.isfinite(theta), theta, math.pi / 2)


def noisy_depth(
    depth: NDArray[np.float64],
    K: Intrinsics,
    rng: np.random.Generator,
    *,
    scale: float = 1.0,
    dropout_angle: float = math.radians(78.0),
    depth_range: tuple[float, float] = (0.5, 4.5),
) -> NDArray[np.float32]:
    """The depth image (m; 0 = no reading) the modelled sensor returns for the noise-free ``depth``."""
    depth = np.asarray(depth, dtype=float)
    h, w = depth.shape
    theta = incidence_angles(depth, K)
    valid = np.isfinite(depth) & (depth >= depth_range[0]) & (depth <= depth_range[1]) & (theta <= dropout_angle)
    if scale > 0:
        s_l = scale * lateral_sigma_px(theta)
        du = np.rint(rng.standard_normal((h, w)) * s_l).astype(int)
        dv = np.rint(rng.standard_normal((h, w)) * s_l).astype(int)
        vs, us = np.clip(np.arange(h)[:, None] + dv, 0, h - 1), np.clip(np.arange(w)[None, :] + du, 0, w - 1)
        z = depth[vs, us]
        valid = valid & valid[vs, us]
        th = theta[vs, us]
        n = rng.standard_normal((h, w))
        zv = np.where(valid, z, 1.0)  # no arithmetic on the pixels without a reading (inf, nan)
        z = zv + scale * axial_sigma(zv, th) * n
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
    from pydrake.geometry import (
        ClippingRange,
        ColorRenderCamera,
        DepthRange,
        DepthRenderCamera,
        MakeRenderEngineVtk,
        RenderCameraCore,
        RenderEngineVtkParams,
    )
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.sensors import CameraInfo, RgbdSensor

    builder = DiagramBuilder()
    plant, scene_graph = build_plant(builder)
    K = intrinsics(cam)
    scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    info = CameraInfo(K.width, K.height, K.fx, K.fy, K.cx, K.cy)
    near = min(0.05, cam.depth_min * 0.5)
    core = RenderCameraCore(RENDERER, info, ClippingRange(near, cam.depth_max * 1.5), RigidTransform())
    # the sensor renders the true depth over a wider range; the noise system applies the range
    depth_cam = DepthRenderCamera(core, DepthRange(near * 1.01, cam.depth_max * 1.4))
    if cam.mount == "head":
        parent = scene_graph.world_frame_id()
    else:
        parent = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(WRIST_BODY).index())
    sensor = builder.AddNamedSystem("sensor", RgbdSensor(parent, X_PC, ColorRenderCamera(core), depth_cam))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return builder.Build(), plant, sensor


def _depth_camera(cam: CameraSettings) -> Any:
    """The DepthRenderCamera of the settings: the true depth over a wider range than the sensor's (the noise
    model applies the range), as the station's RgbdSensor renders it."""
    from pydrake.geometry import ClippingRange, DepthRange, DepthRenderCamera, RenderCameraCore
    from pydrake.math import RigidTransform
    from pydrake.systems.sensors import CameraInfo

    K = intrinsics(cam)
    info = CameraInfo(K.width, K.height, K.fx, K.fy, K.cx, K.cy)
    near = min(0.05, cam.depth_min * 0.5)
    core = RenderCameraCore(RENDERER, info, ClippingRange(near, cam.depth_max * 1.5), RigidTransform())
    return DepthRenderCamera(core, DepthRange(near * 1.01, cam.depth_max * 1.4))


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
        self.camera = _depth_camera(cam)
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

    def clean_depth(self, X_WC: NDArray[np.float64]) -> NDArray[np.float64]:
        """The noise-free depth image (h, w) m rendered from ``X_WC`` (camera frame: z optical axis, x right,
        y down) with the render copy as it is posed."""
        from pydrake.math import RigidTransform

        query = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        img = query.RenderDepthImage(self.camera, self.scene_graph.world_frame_id(), RigidTransform(np.asarray(X_WC)))
        self.renders += 1
        return np.array(img.data, dtype=float).reshape(self.K.height, self.K.width)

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

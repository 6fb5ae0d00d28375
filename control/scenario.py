"""The typed scenario: what the station, the controller and the pick task are built from.

A scenario is a YAML file loaded with Drake's typed loader
(:func:`pydrake.common.yaml.yaml_load_typed`) into the :class:`Scenario` dataclass. Every
field has a default, so a scenario file names only what it changes; the default scenario
is ``urdf/scenario_default.yaml``.

Before Drake's loader runs, :func:`load_scenario` walks the YAML against the schema so that
an unknown field or a value of the wrong type fails with the *path* of the field
(``controller.bandwidth_hz``) and the file name; after loading, :meth:`Scenario.validate`
checks values (positive periods, a known driver, ...) the same way. Both raise
:class:`~kejia_arm.errors.ScenarioError`.

Units: SI throughout (m, rad, s, N, N m); angles in the YAML are radians unless the field
name ends in ``_deg``.
"""

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from kejia_arm.control.can_settings import CanSettings
from kejia_arm.control.task_settings import ClearTableSettings
from kejia_arm.errors import ArmError, ScenarioError
from kejia_arm.paths import ARM_URDF, URDF_DIR
from kejia_arm.system import input_files

if TYPE_CHECKING:
    from kejia_arm.planning.grasping.pick_plan import PickPlanSettings

DEFAULT_SCENARIO_FILE = URDF_DIR / "scenario_default.yaml"
DRIVERS = ("simulated", "can")
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar", "tamsi")
TIMING_METHODS = ("434", "toppra", "ruckig")
CAMERA_MOUNTS = ("head", "wrist")
#: what the pick's planner checks its motions against (see :class:`PerceivedSettings`)
WORLDS = ("modelled", "perceived", "both")

#: field -> (lowest, highest, unit): the plausible range of each scalar setting, checked by
#: :meth:`Scenario.validate` after the type and sign checks (a value outside is a typo or a
#: unit mix-up, never a configuration to run)
PLAUSIBLE_RANGES: dict[str, tuple[float, float, str]] = {
    "seed": (0, 2**32 - 1, ""),
    "controller.bandwidth_hz": (0, 500, "Hz"),
    "controller.damping_ratio": (0, 10, ""),
    "controller.integral_fraction": (0, 10, ""),
    "controller.control_period": (1e-5, 0.1, "s"),
    "gripper.kp": (0, 1e6, "N/m"),
    "gripper.kd": (0, 1e4, "N s/m"),
    "plant.friction": (0, 10, ""),
    "plant.penetration_allowance": (0, 0.05, "m"),
    "joint_errors.backlash_traverse_time": (0, 1, "s"),
    "can.bitrate": (10_000, 1_000_000, "bit/s"),
    "can.cycle_hz": (1, 2000, "Hz"),
    "can.heartbeat_ms": (1, 0xFFFF, "ms (object 0x1017 holds 16 bits)"),
    "can.timeout_s": (0.001, 60, "s"),
    "task.lift_height": (0.05, 1.0, "m"),
    "unmodelled_obstacles": (0, 12, ""),
    "unmodelled_room": (0, 0.05, "m"),
    "perceived.voxel": (0.005, 0.05, "m"),
    "perceived.fine_voxel": (0, 0.05, "m"),
    "perceived.robot_margin": (0, 0.1, "m"),
    "perceived.replace_margin": (0, 0.1, "m"),
    "perceived.target_margin": (0, 0.1, "m"),
    "perceived.depth_tol": (0, 0.1, "m"),
    "perceived.fine_depth_tol": (0, 0.1, "m"),
    "perceived.unseen_split": (1, 4, "sub-cells an edge"),
    "perceived.reach": (0.2, 1.5, "m"),
    "perceived.height": (0.1, 1.5, "m"),
    "task.planning_timeout": (0.001, 600, "s"),
    "task.settle_time": (0, 60, "s"),
    "task.grasp_time": (0, 60, "s"),
    "task.placement.clearance": (0, 1, "m"),
    "task.clear.objects": (0, 6, "objects"),
    "task.clear.lift_height": (0.05, 0.2, "m"),
    "task.clear.attempts": (1, 10, "attempts"),
    "task.clear.grasp_opening_tolerance": (0.001, 0.03, "m"),
}


@dataclass
class ControllerSettings:
    """Gains of the inverse-dynamics controller, by one rule.

    The joint-space error dynamics under inverse dynamics are ``ë + kd ė + kp e = 0``
    (per joint, in acceleration units). With ``ω = 2π·bandwidth_hz`` and damping ratio
    ``ζ``: ``kp = ω²``, ``kd = 2ζω``, ``ki = integral_fraction·ω³`` (0 = no integral
    term). ``control_period`` (s) is the period at which the torque command is
    sampled and held (a zero-order hold between the controller and the station).
    """

    bandwidth_hz: float = 8.0
    damping_ratio: float = 1.0
    integral_fraction: float = 0.0
    control_period: float = 0.001
    #: include the reflected rotor inertia J·N² of the drives in the control model
    reflected_inertia: bool = True


@dataclass
class GripperSettings:
    """Finger position control: a PD law per finger, clipped at a force limit.

    ``kp`` (N/m), ``kd`` (N s/m), ``force_limit`` (N per finger, at most the drive's
    ``urdf/drives.yaml`` gripper.force_limit), ``open_width`` / ``closed_width`` the
    commanded finger distance from the gripper centre (m) when open / when closing on an
    object (closing below the object's half-width makes the fingers press with the
    force limit).
    """

    kp: float = 2000.0
    kd: float = 15.0
    force_limit: float = 20.0
    open_width: float = 0.035
    closed_width: float = 0.0


@dataclass
class PlantSettings:
    """The simulated plant: discrete time step (s), contact model and friction."""

    time_step: float = 0.001
    contact_model: str = "point"
    discrete_contact_approximation: str = "similar"
    #: Coulomb friction coefficient of the fingers' pads and of the objects (static = dynamic)
    friction: float = 0.9
    #: penetration allowance (m) of the point contact model
    penetration_allowance: float = 0.001


@dataclass
class JointErrorSettings:
    """Chapter-4 joint errors injected into the simulated station's measurements.

    ``encoder_quantization``: round the joint angles to the encoder's counts per joint
    revolution (``encoder_counts``; empty = the values in ``urdf/drives.yaml``).
    ``backlash``: the dead band (rad, full width) of each joint's transmission as a
    motor-side encoder sees it (empty = no backlash); see :mod:`kejia_arm.control.joint_sensor`.
    ``backlash_traverse_time``: time (s) the motor takes to cross the dead band when the
    transmitted torque changes sign.
    """

    enabled: bool = False
    encoder_quantization: bool = True
    encoder_counts: list[float] = field(default_factory=list)
    backlash: list[float] = field(default_factory=list)
    backlash_traverse_time: float = 0.005


@dataclass
class CameraSettings:
    """The simulated RGB-D camera of the station (:mod:`kejia_arm.control.camera`).

    ``mount``: ``head`` (fixed to the world: ``position`` and the point it looks at,
    ``target``, both in the arm's mount frame B, m; default above and behind the mount,
    looking down at the scenes' support surfaces) or ``wrist`` (fixed to the arm's last link:
    ``wrist_xyz`` (m) and ``wrist_rpy_deg`` (deg), the camera frame in the link frame;
    camera frame: z along the optical axis, x right, y down in the image).
    Intrinsics: ``width`` x ``height`` pixels, focal length ``focal_px`` (pixels, the same
    on both axes, principal point at the image centre), depth measured in
    [``depth_min``, ``depth_max``] (m). Defaults: a Kinect v1 depth camera (640 x 480,
    ~580 px, i.e. 57 x 45 deg, 0.5-4.5 m).
    ``depth_noise``: the Kinect-class noise model of :mod:`kejia_arm.control.camera`
    (axial and lateral noise growing with range and incidence angle, no reading beyond
    ``dropout_angle_deg`` incidence), seeded by the scenario's ``seed``; ``noise_scale``
    multiplies both standard deviations (1 = the published model, 0 = none).
    ``frames``: how many depth frames (30 Hz apart) the pick's perception fuses.
    ``enabled: false`` builds the station without a camera (and the pick uses the scene
    file's object pose).
    ``look_again_from``: head-camera positions (m, frame B, each looking at ``target``) the pick
    looks from, in turn, when the view before did not give an estimate (the object hidden behind
    a neighbour, say): the head camera moved there, or another camera there. ``[]`` = one view;
    a wrist camera (``mount: wrist``) looks once.
    The defaults are in front of the table, to the arm's left, and above its left edge.
    """

    enabled: bool = True
    mount: str = "head"
    position: list[float] = field(default_factory=lambda: [-0.15, 0.30, 0.45])
    target: list[float] = field(default_factory=lambda: [0.20, 0.0, -0.64])
    wrist_xyz: list[float] = field(default_factory=lambda: [0.0, -0.06, 0.0])
    wrist_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    width: int = 640
    height: int = 480
    focal_px: float = 580.0
    depth_min: float = 0.5
    depth_max: float = 4.5
    depth_noise: bool = True
    noise_scale: float = 1.0
    dropout_angle_deg: float = 78.0
    frames: int = 1
    look_again_from: list[list[float]] = field(default_factory=lambda: [[0.45, 0.35, 0.30], [0.20, 0.50, 0.40]])


@dataclass
class ObjectPlacement:
    """Random placement of the object to pick, drawn with ``kejia_arm.planning.world.scene.sample_placement``.

    ``randomize``: draw the object's pose from the scene's placement region ``region``
    ("" = any region of the scene) with the scenario's ``seed``; placements that overlap
    another object or the place target (bounding circles plus ``clearance``, m) are redrawn.
    """

    randomize: bool = False
    region: str = ""
    clearance: float = 0.01


@dataclass
class TaskSettings:
    """The pick task: which object, where to put it, how to time the motions.

    ``object`` is the name of a graspable object of the scene ("" = the scene's default
    object); it is put at the scene's place target for it (``place`` in the scene file).
    ``lift_height`` (m) is how far the object is lifted before transport.
    ``timing`` chooses the time parameterization (``434``, ``toppra`` or ``ruckig``).
    ``settle_time`` (s) is waited after each motion, ``grasp_time`` (s) for the fingers.
    ``velocity_scale`` / ``acceleration_scale`` scale the drives' limits for timing.
    """

    object: str = ""
    lift_height: float = 0.06
    timing: str = "434"
    planner: str = "RRTConnect"
    planning_timeout: float = 2.0
    settle_time: float = 0.3
    grasp_time: float = 0.6
    velocity_scale: float = 0.6
    acceleration_scale: float = 0.5
    placement: ObjectPlacement = field(default_factory=ObjectPlacement)
    clear: ClearTableSettings = field(default_factory=ClearTableSettings)


@dataclass
class PerceivedSettings:
    """The collision world from the camera's depth (:mod:`kejia_arm.planning.world.perceived`) of ``world: perceived``.

    ``voxel`` (m): the grid's edge (``fine_voxel``, 0 = none: the finer grids' round the object and its target).
    The grid spans ``reach`` (m) round the arm's mount in x and y, from 5 cm below the support to ``height`` (m)
    above it. Points within ``robot_margin`` (m) of the arm's collision geometry (measured joint angles), within
    ``replace_margin`` of the support's and ``target_margin`` of the target's estimated shape are removed (the
    planner gets those as shapes). ``depth_tol`` (m): how far beyond a voxel a reading must lie for the ray to have
    passed it. ``unseen_occupied``: unseen space blocks. ``unseen_split``: the finer grids' unseen voxels are parted in
    that many sub-cells an edge and carved again with ``fine_depth_tol`` (m) in place of ``depth_tol`` (1 = off;
    :func:`~kejia_arm.planning.world.perceived.refine_unseen`). ``look_after_place``, ``survey_walk``: docs/pick.md.
    ``fit_planes``: large flat surfaces besides the support (a shelf's boards and walls) are each modelled as one
    thin box and replaced as the support is (:mod:`kejia_arm.planning.world.planes`); false: they stay voxels."""

    voxel: float = 0.02
    fine_voxel: float = 0.01
    robot_margin: float = 0.02
    replace_margin: float = 0.015
    target_margin: float = 0.012
    depth_tol: float = 0.01
    fine_depth_tol: float = 0.004
    unseen_split: int = 2
    reach: float = 0.9
    height: float = 0.3
    unseen_occupied: bool = True
    look_after_place: bool = True
    survey_walk: bool = True
    fit_planes: bool = True


@dataclass
class Scenario:
    """Everything the station, the controller and the pick task are built from.

    ``scene``: a built-in scene name of :mod:`kejia_arm.planning.world.scene` or a scene YAML
    file. ``arm_model``: the URDF ("" = ``urdf/kejia_arm.urdf``). ``arm_parameters``: a D-H
    parameter file (e.g. a calibrated arm from ``kejia-arm errors calibrate --out FILE``; "" =
    the nominal arm): planning and IK use it, and when ``arm_model`` is empty the plant and the
    controller use a URDF generated from it. ``driver``:
    ``simulated`` (a Drake MultibodyPlant) or ``can`` (the CiA 402 hardware interface).
    ``seed``: the random seed of everything random in the run (object placement).
    ``drive_parameters``: the drive parameter file (gear ratios, encoder resolution, limits, rated
    torque, rotor inertia; "" = ``urdf/drives.yaml``); with it and no ``arm_model`` the plant's URDF
    is generated from it, and the CAN station and the simulated drives take their numbers from it.
    ``world``: what the pick's planner checks against - ``modelled`` (the scene file's obstacles),
    ``perceived`` (the collision world the camera saw, :class:`PerceivedSettings`) or ``both``.
    ``unmodelled_obstacles``: that many seeded obstacles
    (:func:`~kejia_arm.planning.world.unmodelled.unmodelled_obstacles`) stand in the simulated scene
    but not in the scene the planner is given; the pick reports the contacts with them.
    ``unmodelled_room`` (m): the room a set of them must leave; the set is kept only if the pick planned with
    every drawn obstacle grown by it (:func:`~kejia_arm.planning.world.unmodelled.grown`) plays cleanly among the
    true ones (:func:`~kejia_arm.control.pick_task.with_unmodelled`); 0 = the true obstacles only.
    """

    name: str = "default"
    scene: str = "table_pick"
    arm_model: str = ""
    arm_parameters: str = ""
    drive_parameters: str = ""
    driver: str = "simulated"
    seed: int = 0
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    gripper: GripperSettings = field(default_factory=GripperSettings)
    plant: PlantSettings = field(default_factory=PlantSettings)
    joint_errors: JointErrorSettings = field(default_factory=JointErrorSettings)
    can: CanSettings = field(default_factory=CanSettings)
    task: TaskSettings = field(default_factory=TaskSettings)
    camera: CameraSettings = field(default_factory=CameraSettings)
    world: str = "modelled"
    unmodelled_obstacles: int = 0
    unmodelled_room: float = 0.01
    perceived: PerceivedSettings = field(default_factory=PerceivedSettings)
    #: where the scenario came from (set by the loader; not a YAML field)
    source: str = "<defaults>"

    def arm_params(self) -> Any:  # DHParameters
        """The arm's D-H parameters: ``arm_parameters`` if given, else the nominal arm."""
        from kejia_arm.system.kinematics.dh import model_by_name, nominal

        return model_by_name(self.arm_parameters) if self.arm_parameters else nominal()

    def pick_plan_settings(self) -> "PickPlanSettings":
        """What the pick's planning and timing take from the scenario: the arm, ``task``'s lift, planner and
        timing, and ``seed`` (OMPL's)."""
        from kejia_arm.planning.grasping.pick_plan import PickPlanSettings

        t = self.task
        return PickPlanSettings(
            params=self.arm_params(),
            lift_height=t.lift_height,
            planner=t.planner,
            planning_timeout=t.planning_timeout,
            seed=self.seed,
            timing=t.timing,
            velocity_scale=t.velocity_scale,
            acceleration_scale=t.acceleration_scale,
        )

    def drive_params(self) -> Any:  # DriveParameters
        """The drive parameters: ``drive_parameters`` if given, else ``urdf/drives.yaml`` (range-checked)."""
        from kejia_arm.system.model.drive_parameters import DRIVES_FILE, load_drive_parameters

        if not self.drive_parameters:
            return load_drive_parameters()
        p = Path(self.drive_parameters)
        if not p.is_absolute() and not p.exists() and (URDF_DIR / p).exists():
            p = URDF_DIR / p
        return load_drive_parameters(p if str(p) else DRIVES_FILE)

    def arm_urdf(self) -> Path:
        """The arm's URDF as a path (relative names are looked up in ``urdf/``).

        With ``arm_parameters`` or ``drive_parameters`` and no ``arm_model``: a URDF generated from
        them, in this user's private cache (see :mod:`kejia_arm.system.model.urdf_cache`)."""
        if not self.arm_model and (self.arm_parameters or self.drive_parameters):
            from kejia_arm.system.model.urdf_cache import cached_urdf
            from kejia_arm.system.model.urdf_model import build_urdf

            return cached_urdf(build_urdf(self.arm_params(), self.drive_params()))
        if not self.arm_model:
            return ARM_URDF
        p = Path(self.arm_model)
        if not p.is_absolute() and not p.exists():
            p = URDF_DIR / p
        return p

    def _check_can_adapter(self, bad: Any) -> None:
        """The CAN adapter: a python-can name and options, resolved from python-can's configuration where
        ``can.interface`` is empty, and (``driver: can``) present on this machine. Nothing is opened."""
        c = self.can
        default = (c.interface, c.config_file, c.config_context, c.options) == ("virtual", "", "", {})
        if self.driver != "can" and default:
            return  # the default adapter, unused by a simulated station: python-can is not even imported
        from kejia_arm.control.can.can_transport import bus_config_of, check_adapter
        from kejia_arm.errors import InputError, TransportError

        field_name = "can.interface" if self.can.interface else "can.config_file"
        try:
            config = bus_config_of(self.can)
        except InputError as e:
            bad(field_name, str(e))
        if self.driver == "can":
            try:
                check_adapter(config, detect=self.can.detect)
            except TransportError as e:
                bad(field_name, str(e))

    def _check_can_pdo(self, bad: Any) -> None:
        """The PDO maps against the drive's EDS, and the cycle's worst-case bus load against its bound."""
        from kejia_arm.control.can.bus_load import require_within_bound
        from kejia_arm.control.can.canopen_drive import bus_load_of, eds_path, resolve_pdo_plan

        eds = eds_path(self.can)
        if not eds.is_file():
            bad("can.eds", f"EDS file not found: {eds}")
        try:
            plan = resolve_pdo_plan(self.can, eds)
        except ArmError as e:
            msg = str(e)
            bad(msg.split(":")[0] if msg.startswith("can.") else "can.eds", msg)
        try:
            require_within_bound(bus_load_of(self.can.cycle_hz, self.can.bitrate, plan=plan))
        except ArmError as e:
            bad("can.cycle_hz", str(e))

    def validate(self) -> "Scenario":
        """Check values; raise :class:`ScenarioError` naming the source and the field."""

        def bad(path: str, what: str) -> None:
            raise ScenarioError(f"{self.source}: field '{path}': {what}")

        def positive(path: str, v: float) -> None:
            if not (math.isfinite(v) and v > 0):
                bad(path, f"must be a positive finite number, got {v!r}")

        drives = self._validate_models(bad)
        self._validate_controller(bad, positive, drives)
        self._validate_plant(bad, positive)
        self._validate_can(bad, positive)
        self._validate_task(bad, positive)
        if self.world not in WORLDS:
            bad("world", f"must be one of {', '.join(WORLDS)}, got {input_files.describe(self.world)}")
        if self.world != "modelled" and not self.camera.enabled:
            bad("world", f"{self.world} needs the camera (camera.enabled: true)")
        n = self.unmodelled_obstacles
        if not isinstance(n, int) or isinstance(n, bool):
            bad("unmodelled_obstacles", f"must be a whole number, got {input_files.describe(n)}")
        self._validate_ranges(bad)
        self._validate_camera(bad)
        return self

    def _validate_models(self, bad: Any) -> Any:
        """The driver, the arm's parameter file and URDF, the drive parameters (returned)."""
        if self.driver not in DRIVERS:
            bad("driver", f"must be one of {', '.join(DRIVERS)}, got {input_files.describe(self.driver)}")
        if self.arm_parameters:
            try:
                self.arm_params()
            except ArmError as e:
                bad("arm_parameters", str(e))
        try:
            drives = self.drive_params()
        except ArmError as e:
            bad("drive_parameters", str(e))
        if not self.arm_urdf().is_file():
            bad("arm_model", f"URDF file not found: {self.arm_urdf()}")
        if self.arm_model:
            from kejia_arm.system.model.urdf_checks import check_arm_urdf

            try:
                check_arm_urdf(self.arm_urdf())
            except ArmError as e:
                bad("arm_model", str(e))
        return drives

    def _validate_controller(self, bad: Any, positive: Any, drives: Any) -> None:
        """The controller, and the gripper within its drive's force."""
        c = self.controller
        positive("controller.bandwidth_hz", c.bandwidth_hz)
        positive("controller.damping_ratio", c.damping_ratio)
        positive("controller.control_period", c.control_period)
        if not (math.isfinite(c.integral_fraction) and c.integral_fraction >= 0):
            bad("controller.integral_fraction", f"must be >= 0, got {input_files.describe(c.integral_fraction)}")
        if c.bandwidth_hz * c.control_period > 0.1:
            bad(
                "controller.bandwidth_hz",
                f"{c.bandwidth_hz} Hz is too high for a control period of "
                f"{c.control_period} s (need bandwidth * period <= 0.1)",
            )
        g = self.gripper
        for n in ("kp", "kd", "force_limit"):
            positive(f"gripper.{n}", getattr(g, n))
        f_max = float(drives.gripper.force_limit)
        if g.force_limit > f_max:
            bad(
                "gripper.force_limit",
                f"{g.force_limit} N is above the gripper drive's {f_max:g} N "
                f"({self.drive_parameters or 'urdf/drives.yaml'})",
            )
        if not (0 <= g.closed_width < g.open_width <= 0.04):
            bad(
                "gripper.open_width",
                f"need 0 <= closed_width < open_width <= 0.04 m, got {g.closed_width}, {g.open_width}",
            )

    def _validate_plant(self, bad: Any, positive: Any) -> None:
        """The simulated plant and the joint-error model."""
        p = self.plant
        positive("plant.time_step", p.time_step)
        if p.time_step > 0.005:
            bad("plant.time_step", f"{p.time_step} s is too coarse for contact (at most 0.005 s)")
        if p.contact_model not in CONTACT_MODELS:
            bad(
                "plant.contact_model",
                f"must be one of {', '.join(CONTACT_MODELS)}, got {input_files.describe(p.contact_model)}",
            )  # noqa: E501
        if p.discrete_contact_approximation not in CONTACT_APPROXIMATIONS:
            bad(
                "plant.discrete_contact_approximation",
                f"must be one of {', '.join(CONTACT_APPROXIMATIONS)}, got {input_files.describe(p.discrete_contact_approximation)}",  # noqa: E501
            )
        positive("plant.friction", p.friction)
        positive("plant.penetration_allowance", p.penetration_allowance)
        e = self.joint_errors
        for name, seq in (("encoder_counts", e.encoder_counts), ("backlash", e.backlash)):
            if seq and len(seq) != 6:
                bad(f"joint_errors.{name}", f"needs 6 values (one per joint) or none, got {len(seq)}")
        if any(not (math.isfinite(v) and v > 0) for v in e.encoder_counts):
            bad("joint_errors.encoder_counts", "counts must be positive")
        if any(not (math.isfinite(v) and 0 <= v < 0.1) for v in e.backlash):
            bad("joint_errors.backlash", "dead bands must be in [0, 0.1) rad")
        positive("joint_errors.backlash_traverse_time", e.backlash_traverse_time)

    def _validate_can(self, bad: Any, positive: Any) -> None:
        """The CAN settings: the drive EDS, the cycle, the adapter, the PDOs, the node ids."""
        cs = self.can
        if cs.eds:  # parsed now, so a broken file is refused where it is named, before any bus is opened
            from kejia_arm.control.can.canopen_drive import eds_path, load_object_dictionary

            try:
                load_object_dictionary(1, eds_path(cs))
            except ArmError as e:
                bad("can.eds", str(e))
        positive("can.cycle_hz", cs.cycle_hz)
        positive("can.bitrate", float(cs.bitrate))
        self._check_can_adapter(bad)
        if self.driver == "can":
            self._check_can_pdo(bad)
        if cs.home_offset:
            bad("can.home_offset", "is no longer read: the home offset 0x607C is home_offset (rad) per joint in the "
                "drive parameter file (drive_parameters, default urdf/drives.yaml)")
        if any(j not in range(1, 7) for j in cs.home_joints) or len(set(cs.home_joints)) != len(cs.home_joints):
            bad("can.home_joints", f"needs distinct joints 1..6 (empty = the unhomed ones), got {cs.home_joints}")
        for name, hi in (("recovery_window_s", 86_400), ("recovery_max_faults", 100), ("recovery_wait_s", 600)):
            if not (math.isfinite(v := getattr(cs, name)) and 0 < v <= hi):
                bad(f"can.{name}", f"must be in (0, {hi}], got {v}")
        if len(cs.node_ids) != 6 or any(not 1 <= n <= 127 for n in cs.node_ids):
            bad("can.node_ids", f"needs 6 CANopen node ids in 1..127, got {cs.node_ids}")
        if cs.mode not in ("cst", "csp"):
            bad("can.mode", f"must be cst or csp, got {input_files.describe(cs.mode)}")

    def _validate_task(self, bad: Any, positive: Any) -> None:
        """The pick task's settings."""
        t = self.task
        positive("task.lift_height", t.lift_height)
        if t.lift_height < 0.05:
            bad("task.lift_height", "must be at least 0.05 m (the success criterion)")
        if t.timing not in TIMING_METHODS:
            bad("task.timing", f"must be one of {', '.join(TIMING_METHODS)}, got {input_files.describe(t.timing)}")
        for n in ("planning_timeout", "settle_time", "grasp_time"):
            positive(f"task.{n}", getattr(t, n))
        for n in ("velocity_scale", "acceleration_scale"):
            v = getattr(t, n)
            if not (0 < v <= 1):
                bad(f"task.{n}", f"must be in (0, 1], got {input_files.describe(v)}")
        t.clear.check(bad)
        pl = t.placement
        if not (math.isfinite(pl.clearance) and pl.clearance >= 0):
            bad("task.placement.clearance", f"must be >= 0, got {input_files.describe(pl.clearance)}")

    def _validate_ranges(self, bad: Any) -> None:
        """Every field of :data:`PLAUSIBLE_RANGES` within its range."""
        for name, (lo, hi, unit) in PLAUSIBLE_RANGES.items():
            v: Any = self
            for part in name.split("."):
                v = getattr(v, part)
            if not lo <= v <= hi:  # NaN fails too
                bad(name, f"must be in [{lo:g}, {hi:g}]{' ' + unit if unit else ''}, got {input_files.describe(v)}")
        if any(not v <= 2**32 for v in self.joint_errors.encoder_counts):
            bad("joint_errors.encoder_counts", "counts must be at most 2^32 per revolution")

    def _validate_camera(self, bad: Any) -> None:
        cam = self.camera
        if cam.mount not in CAMERA_MOUNTS:
            bad("camera.mount", f"must be one of {', '.join(CAMERA_MOUNTS)}, got {input_files.describe(cam.mount)}")
        for name, n in (("position", 3), ("target", 3), ("wrist_xyz", 3), ("wrist_rpy_deg", 3)):
            v = getattr(cam, name)
            if len(v) != n or not all(math.isfinite(x) for x in v):
                bad(f"camera.{name}", f"needs {n} finite numbers, got {input_files.describe(v)}")
        for name in ("position", "target", "wrist_xyz"):
            if max(abs(x) for x in getattr(cam, name)) > 3.0:
                bad(
                    f"camera.{name}",
                    f"more than 3 m from the frame's origin: {input_files.describe(getattr(cam, name))}",
                )
        d = math.dist(cam.position, cam.target)
        if not d >= 0.1:
            bad("camera.target", f"must be at least 0.1 m from camera.position (is {d:.3g} m)")
        if len(cam.look_again_from) > 8:
            bad("camera.look_again_from", f"at most 8 positions, got {len(cam.look_again_from)}")
        for i, p in enumerate(cam.look_again_from):
            where = f"camera.look_again_from[{i}]"
            if len(p) != 3 or not all(math.isfinite(x) for x in p):
                bad(where, f"needs 3 finite numbers, got {input_files.describe(p)}")
            elif max(abs(x) for x in p) > 3.0:
                bad(where, f"more than 3 m from the frame's origin: {input_files.describe(p)}")
            elif not math.dist(p, cam.target) >= 0.1:
                bad(where, f"must be at least 0.1 m from camera.target (is {math.dist(p, cam.target):.3g} m)")
        if not (16 <= cam.width <= 4096 and 16 <= cam.height <= 4096):
            bad(
                "camera.width",
                f"image size must be 16..4096 pixels a side, got {input_files.describe(cam.width)}"
                f" x {input_files.describe(cam.height)}",
            )
        if not (math.isfinite(cam.focal_px) and 0.2 * cam.width <= cam.focal_px <= 20 * cam.width):
            bad(
                "camera.focal_px",
                f"must be 0.2..20 x the width ({cam.width} px), got {input_files.describe(cam.focal_px)}",
            )
        if not (
            math.isfinite(cam.depth_min)
            and math.isfinite(cam.depth_max)
            and 0.05 <= cam.depth_min < cam.depth_max <= 20
        ):
            bad(
                "camera.depth_min",
                f"need 0.05 <= depth_min < depth_max <= 20 m, got {input_files.describe(cam.depth_min)},"
                f" {input_files.describe(cam.depth_max)}",
            )
        if not (math.isfinite(cam.noise_scale) and 0 <= cam.noise_scale <= 10):
            bad("camera.noise_scale", f"must be in [0, 10], got {input_files.describe(cam.noise_scale)}")
        if not 1 <= cam.frames <= 30:
            bad("camera.frames", f"must be 1..30 depth frames, got {input_files.describe(cam.frames)}")
        if not (math.isfinite(cam.dropout_angle_deg) and 45 <= cam.dropout_angle_deg <= 90):
            bad(
                "camera.dropout_angle_deg",
                f"must be in [45, 90] deg, got {input_files.describe(cam.dropout_angle_deg)}",
            )


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _check_against(schema: type, data: Any, path: str, source: str) -> None:
    """Walk YAML data against a dataclass schema; raise ScenarioError at the first bad field."""

    def bad(p: str, what: str) -> None:
        raise ScenarioError(f"{source}: field '{p}': {what}")

    if data is None:
        return
    if not isinstance(data, dict):
        bad(path or "<top>", f"expected a mapping of fields, got {type(data).__name__}")
    hints = typing.get_type_hints(schema)
    fields = {f.name for f in dataclasses.fields(schema) if f.name != "source"}
    for key, value in data.items():
        p = f"{path}.{input_files.field_name(key)}" if path else input_files.field_name(key)
        if key not in fields:
            bad(p, f"unknown field (known: {', '.join(sorted(fields))})")
        _check_value(hints[key], value, p, source)


def _check_value(tp: Any, value: Any, p: str, source: str) -> None:
    def bad(what: str) -> None:
        raise ScenarioError(f"{source}: field '{p}': {what}")

    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        _check_against(tp, value, p, source)
    elif origin is dict:
        key_tp, val_tp = typing.get_args(tp)
        if not isinstance(value, dict):
            bad(f"expected a mapping, got {value!r}")
        for k, v in value.items():
            if not isinstance(k, str):
                bad(f"keys must be strings, got {k!r}")
            if val_tp is str and (isinstance(v, (dict, list)) or v is None):
                bad(f"'{k}' must be a scalar, got {v!r}")
    elif origin is list:
        (item,) = typing.get_args(tp)
        if not isinstance(value, list):
            bad(f"expected a list of {_type_name(item)}, got {input_files.describe(value)}")
        for i, v in enumerate(value):
            _check_value(item, v, f"{p}[{i}]", source)
    elif tp is bool:
        if not isinstance(value, bool):
            bad(f"expected true or false, got {input_files.describe(value)}")
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            bad(f"expected an integer, got {input_files.describe(value)}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            bad(f"expected a number, got {input_files.describe(value)}")
    elif tp is str:
        if not isinstance(value, str):
            bad(f"expected a string, got {input_files.describe(value)}")


def load_scenario(path: str | Path | None = None, *, text: str | None = None) -> Scenario:
    """Load and validate a scenario from a YAML file (default: the default scenario) or text."""
    from pydrake.common.yaml import yaml_load_typed

    if text is None:
        p = Path(path) if path is not None else DEFAULT_SCENARIO_FILE
        text = input_files.read_text(p, "scenario file", error=ScenarioError)
        source = str(p)
    else:
        source = str(path) if path is not None else "<scenario text>"
    raw = input_files.parse_yaml(text, source, "scenario", error=ScenarioError)
    _check_against(Scenario, raw, "", source)
    options = (raw.get("can") or {}).get("options") if isinstance(raw, dict) else None
    if options and any(not isinstance(v, str) for v in options.values()):
        # python-can options are strings as in its configuration file; YAML's 1000 / false become "1000" / "false"
        raw["can"]["options"] = {k: str(v).lower() if isinstance(v, bool) else str(v) for k, v in options.items()}
        text = yaml.safe_dump(raw)
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text) if raw else Scenario()
    except (RuntimeError, ValueError, TypeError) as e:  # the pre-check should have caught it
        raise ScenarioError(f"{source}: {e}") from None
    scenario.source = source
    return scenario.validate()


def apply_overrides(scenario: Scenario, assignments: list[str] | tuple[str, ...]) -> Scenario:
    """Set scalar fields from ``FIELD=VALUE`` strings (``plant.time_step=0.002``, ``seed=3``), then validate.

    The field must exist and hold a scalar (number, string, bool); the value is read as YAML and must
    have the field's type (an integer is accepted for a float). Raises :class:`ScenarioError` naming
    the assignment. Returns ``scenario`` (changed in place).
    """
    for a in assignments:
        key, sep, text = a.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {a!r}: expected FIELD=VALUE, e.g. plant.time_step=0.002")
        *parents, leaf = key.split(".")
        obj: Any = scenario
        for part in parents:
            if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
                raise ScenarioError(f"--set {a!r}: no scenario field {key!r}")
            obj = getattr(obj, part)
        names = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
        if leaf not in names or leaf == "source":
            raise ScenarioError(f"--set {a!r}: no scenario field {key!r}")
        old = getattr(obj, leaf)
        if not isinstance(old, (bool, int, float, str)):
            raise ScenarioError(f"--set {a!r}: field {key!r} is not a scalar; set its own fields")
        try:
            value = input_files.parse_yaml(text, "--set", "value", error=ScenarioError) if text.strip() else ""
        except ScenarioError:  # not YAML (or nested absurdly): taken as text, so only a string field takes it
            value = text
        if isinstance(old, bool):
            ok = isinstance(value, bool)
        elif isinstance(old, float):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            value = float(value) if ok else value
        elif isinstance(old, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            value, ok = text, True
        if not ok:
            kind = {bool: "a bool (true/false)", int: "an int", float: "a float"}.get(type(old), "a string")
            raise ScenarioError(f"--set {a!r}: field {key!r} needs {kind}, got {text!r}")
        setattr(obj, leaf, value)
    return scenario.validate()


def default_scenario() -> Scenario:
    """The default scenario (``urdf/scenario_default.yaml``)."""
    return load_scenario(DEFAULT_SCENARIO_FILE)

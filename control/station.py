"""The station: the arm as a Drake diagram with the ports of :mod:`kejia_arm.control.ports`.

:func:`make_station` builds, from a :class:`~kejia_arm.control.scenario.Scenario`, a
Diagram that exports exactly :data:`~kejia_arm.control.ports.INPUTS` and
:data:`~kejia_arm.control.ports.OUTPUTS`:

* ``driver: simulated`` — a discrete MultibodyPlant (time step ``plant.time_step``, contact
  with SAP, point or hydroelastic contact, Coulomb friction ``plant.friction``) with a
  SceneGraph: the arm and its gripper (``kejia_arm.system.model.drake_model.add_arm``) mounted
  where the scene says, the scene's fixed geometry and its free objects
  (``kejia_arm.planning.world.drake_scene.add_scene_to_plant``). The joint torque command is
  saturated at the URDF's effort limits (``arm_torque_measured`` reports what was
  applied); the fingers are driven by :mod:`kejia_arm.control.gripper` (position control
  with a force limit). With ``joint_errors.enabled`` the joint measurements go through
  :class:`~kejia_arm.control.joint_sensor` (encoder quantization, backlash).
  With ``camera.enabled`` (the default) an RGB-D camera (:mod:`kejia_arm.control.camera`)
  exports :data:`~kejia_arm.control.ports.CAMERA_OUTPUTS` as well.
* ``driver: can`` — delegated to ``kejia_arm.control.can_station.make_can_station``
  (the CiA 402 drives on CAN), which exports the same ports.

Nothing above the station (the inverse-dynamics controller, the pick supervisor) can tell
the two apart. The simulated station's internal systems are named ``plant``,
``scene_graph``, ``gripper_controller``, ``torque_saturation``; :func:`station_plant`
finds the plant for code that inspects the simulation (recordings).

What the simulation knows and a controller must not see - the free objects' world positions and the
true joint angles - the simulated station logs inside itself (``object_log``, ``true_arm_q``, every
control period) for judging a run afterwards; :func:`truth_log` reads them in the same form the
simulated drives process reports its objects (``kejia-arm drives --pick-scene``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import (
    AddRigidHydroelasticProperties,
    CollisionFilterDeclaration,
    GeometrySet,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    Role,
    RoleAssign,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ContactModel,
    CoulombFriction,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    MatrixGain,
    Multiplexer,
    Saturation,
    VectorLogSink,
)

from kejia_arm.control import ports
from kejia_arm.control.gripper import make_gripper_controller
from kejia_arm.control.joint_sensor import make_joint_sensor
from kejia_arm.control.scenario import Scenario
from kejia_arm.errors import ScenarioError
from kejia_arm.planning.world.drake_scene import add_scene_to_plant, proximity_properties
from kejia_arm.planning.world.scene import Box, Cylinder, Scene, load_scene
from kejia_arm.planning.world.unmodelled import NAME_PREFIX as UNMODELLED_PREFIX
from kejia_arm.system.model.drake_model import ARM_JOINTS, FINGER_JOINTS, add_arm
from kejia_arm.system.model.frames import FINGER_LINKS

if TYPE_CHECKING:  # the CAN stack (python-can, canopen) is imported only when a CAN station is made
    from kejia_arm.control.can_station import CanRuntime

#: point-contact stiffness (N/m) and Hunt-Crossley dissipation (s/m) of the arm's own
#: collision geometry (finger pads): a stiff rubber-on-aluminium pad, 1e5 N/m, so a 20 N
#: grip indents it by 0.2 mm.
FINGER_STIFFNESS = 1.0e5
FINGER_DISSIPATION = 20.0
#: with hydroelastic contact the finger pads are rigid hydroelastic boxes (the objects are
#: compliant, see ``planning/world/drake_scene.py``); resolution hint (m, unused by boxes)
FINGER_HYDRO_RESOLUTION = 0.01


@dataclass
class SceneInfo:
    """What the station knows about the scene it built: the arm's mount and the free objects."""

    scene: Any
    X_WB: Any
    object_names: list[str] = field(default_factory=list)


def load_scene_for(scenario: Scenario) -> Scene:
    """The scene named by ``scenario.scene`` (a built-in name or a YAML file)."""
    try:
        return load_scene(scenario.scene)
    except ScenarioError:
        raise
    except (OSError, ValueError, KeyError) as e:
        raise ScenarioError(f"{scenario.source}: field 'scene': cannot load scene {scenario.scene!r}: {e}") from None


def arm_mount(scene: Any) -> RigidTransform:
    """The pose X_WB of the arm's base in the world, from the scene (identity if it names none)."""
    for name in ("X_WB", "mount"):
        X = getattr(scene, name, None)
        if X is None:
            continue
        if isinstance(X, RigidTransform):
            return X
        if hasattr(X, "to_rigid_transform"):
            return X.to_rigid_transform()
        if hasattr(X, "X_WB"):
            return arm_mount(X)
        return RigidTransform(np.asarray(X, dtype=float).reshape(4, 4))
    return RigidTransform()


def _set_contact(plant: MultibodyPlant, scenario: Scenario) -> None:
    p = scenario.plant
    plant.set_contact_model(
        ContactModel.kPoint if p.contact_model == "point" else ContactModel.kHydroelasticWithFallback
    )
    plant.set_discrete_contact_approximation(
        {
            "sap": DiscreteContactApproximation.kSap,
            "lagged": DiscreteContactApproximation.kLagged,
            "similar": DiscreteContactApproximation.kSimilar,
            "tamsi": DiscreteContactApproximation.kTamsi,
        }[p.discrete_contact_approximation]
    )
    plant.set_penetration_allowance(p.penetration_allowance)


def _set_friction(plant: MultibodyPlant, scene_graph: SceneGraph, mu: float, *, hydroelastic: bool = False) -> None:
    """Give every collision geometry Coulomb friction ``mu`` (static = dynamic).

    Geometry without contact stiffness of its own (the arm's and the fingers', from the
    URDF) gets :data:`FINGER_STIFFNESS` and :data:`FINGER_DISSIPATION` and, with
    ``hydroelastic``, the finger pads become rigid hydroelastic geometry;
    the scene's geometry keeps what ``add_scene_to_plant`` gave it.
    """
    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        props = inspector.GetProximityProperties(gid)
        new = ProximityProperties(props) if props is not None else ProximityProperties()
        friction = CoulombFriction(mu, mu)
        if not new.HasProperty("material", "point_contact_stiffness"):
            new.AddProperty("material", "point_contact_stiffness", FINGER_STIFFNESS)
        if not new.HasProperty("material", "hunt_crossley_dissipation"):
            new.AddProperty("material", "hunt_crossley_dissipation", FINGER_DISSIPATION)
        if hydroelastic and not new.HasGroup("hydroelastic") and "finger" in inspector.GetName(gid):
            AddRigidHydroelasticProperties(FINGER_HYDRO_RESOLUTION, new)
        if new.HasProperty("material", "coulomb_friction"):
            new.UpdateProperty("material", "coulomb_friction", friction)
        else:
            new.AddProperty("material", "coulomb_friction", friction)
        scene_graph.AssignRole(source, gid, new, _replace_mode())


#: finger pad contact spheres (point contact): radius (m), how far they stand out of the
#: finger's inner face (m), and their centres in the finger frame along x and z (m)
PAD_RADIUS = 0.004
PAD_PROTRUSION = 0.0015
PAD_X = (-0.006, 0.006)
PAD_Z = (0.016, 0.044)


def _add_finger_pads(plant: MultibodyPlant, instance: ModelInstanceIndex) -> None:
    """Four small contact spheres on each finger's inner face (point contact only).

    With point contact a box-on-box pair touches at one point, about which a squeezed
    object is free to turn; four pads per finger hold it like a real gripper's rubber pads.
    """
    for name, sign in zip(FINGER_LINKS, (1.0, -1.0), strict=True):
        body = plant.GetBodyByName(name, instance)
        y = sign * (PAD_RADIUS - PAD_PROTRUSION)
        for i, x in enumerate(PAD_X):
            for k, z in enumerate(PAD_Z):
                plant.RegisterCollisionGeometry(
                    body, RigidTransform([x, y, z]), Sphere(PAD_RADIUS), f"{name}_pad{i}{k}", CoulombFriction(0.9, 0.9)
                )


#: contact spheres of the free objects (point contact): radius (m), how far each stands out of the object's faces
#: (m), and how many sit on each rim of a cylinder
CONTACT_SPHERE_RADIUS = 0.002
CONTACT_SPHERE_PROTRUSION = 0.0005
RIM_SPHERES = 8


def contact_sphere_centres(shape: Box | Cylinder) -> NDArray[np.float64]:
    """The centres (rows, m, in the object's frame) of the small spheres an object rests on (point contact).

    Drake's point contact between two boxes (or a cylinder's flat end and a box) gives one point, the deepest
    vertex, and it moves from corner to corner from step to step: a box resting on a face rocks on one corner a
    step, while the other corners sink unopposed (a lying box sank into its 3 cm table top and fell through it).
    A sphere at every corner of a box, and :data:`RIM_SPHERES` round each rim of a cylinder, each standing
    :data:`CONTACT_SPHERE_PROTRUSION` out of the faces, give a resting face three or more contact points at once.
    """
    r, p = CONTACT_SPHERE_RADIUS, CONTACT_SPHERE_PROTRUSION
    if isinstance(shape, Box):
        h = np.asarray(shape.size, dtype=float) / 2 - (r - p)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return signs * h
    a = np.linspace(0.0, 2 * np.pi, RIM_SPHERES, endpoint=False)
    rho, z = shape.radius - (r - p), shape.length / 2 - (r - p)
    ring = np.column_stack([rho * np.cos(a), rho * np.sin(a)])
    return np.vstack([np.column_stack([ring, np.full(len(a), s * z)]) for s in (-1.0, 1.0)])


def _add_object_contact_spheres(plant: MultibodyPlant, scene: Scene) -> list[Any]:
    """The spheres of :func:`contact_sphere_centres` on every free object (point contact), with the object's
    contact material; returns their geometry ids (the arm is kept from touching them: it grasps the faces)."""
    ids = []
    for obj in getattr(scene, "objects", None) or []:
        if not plant.HasBodyNamed(obj.name) or not isinstance(obj.shape, Box | Cylinder):
            continue
        body = plant.GetBodyByName(obj.name)
        props = proximity_properties(obj.friction, hydroelastic=False, rigid=False)
        for k, c in enumerate(contact_sphere_centres(obj.shape)):
            ids.append(
                plant.RegisterCollisionGeometry(
                    body, RigidTransform(c), Sphere(CONTACT_SPHERE_RADIUS), f"{obj.name}::contact{k}", props
                )
            )
    return ids


def _filter_arm_self_collision(
    plant: MultibodyPlant, scene_graph: SceneGraph, instance: ModelInstanceIndex, object_spheres: list[Any]
) -> None:
    """No contact between the arm's own links (the planner keeps paths free of self-collision), nor between
    the arm and the objects' contact spheres.

    The URDF's primitive collision shapes of neighbouring links overlap in folded poses
    (e.g. link2/link4 at the home pose); contact between them would fight the controller.
    The fingers still touch the scene and the objects' own shapes.
    """
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    ids = [g for b in bodies for g in plant.GetCollisionGeometriesForBody(b)]
    declaration = CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids))
    if object_spheres:
        declaration.ExcludeBetween(GeometrySet(ids), GeometrySet(object_spheres))
    scene_graph.collision_filter_manager().Apply(declaration)


def _replace_mode() -> RoleAssign:
    return RoleAssign.kReplace


#: the room's floor (z_W = 0, m): seen by the camera (no proximity role: nothing touches it in the simulation)
FLOOR_SIZE = (6.0, 6.0, 0.02)


def _add_floor(plant: MultibodyPlant) -> None:
    """A floor under the scene, for the camera only: a ray past a table's edge ends on it, as it does in a
    room, instead of reading nothing."""
    from pydrake.geometry import Box as DrakeBox

    X = RigidTransform([0.0, 0.0, -FLOOR_SIZE[2] / 2])
    plant.RegisterVisualGeometry(plant.world_body(), X, DrakeBox(*FLOOR_SIZE), "floor::visual",
                                 np.array([0.55, 0.55, 0.5, 1.0]))


def build_plant(
    builder: DiagramBuilder, scenario: Scenario, scene: Scene | None = None
) -> tuple[MultibodyPlant, SceneGraph, ModelInstanceIndex, SceneInfo]:
    """Add the discrete plant + scene graph with arm, gripper, scene and objects; finalize.

    The plant's output ports are live (computed from its state and inputs when evaluated), so at a control
    tick the controller and the loggers see the state the plant is in at that time.

    ``scene``: a loaded scene to use instead of ``scenario.scene`` (e.g. with an object
    moved to a random placement). Returns (plant, scene_graph, arm_instance, SceneInfo).
    """
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=scenario.plant.time_step)
    _set_contact(plant, scenario)
    scene = load_scene_for(scenario) if scene is None else scene
    X_WB = arm_mount(scene)
    instance = add_arm(plant, scenario.arm_urdf(), weld_to_world=True, X_WB=X_WB)
    if scenario.plant.contact_model == "point":
        _add_finger_pads(plant, instance)
    hydro = scenario.plant.contact_model != "point"
    added = add_scene_to_plant(plant, scene, hydroelastic=hydro)
    spheres = [] if hydro else _add_object_contact_spheres(plant, scene)
    _add_floor(plant)
    names = _object_names(plant, scene, added)
    # live output ports: the plant steps in a discrete update, at the same time as the controller's torque hold
    # and the gripper; sampled ports would step it in an unrestricted update, which the simulator runs first,
    # so that every control tick would read the state one step ahead of the trajectory sample it is paired with
    plant.SetUseSampledOutputPorts(False)
    plant.Finalize()
    _set_friction(plant, scene_graph, scenario.plant.friction, hydroelastic=hydro)
    _filter_arm_self_collision(plant, scene_graph, instance, spheres)
    return plant, scene_graph, instance, SceneInfo(scene, X_WB, names)


def _object_names(plant: MultibodyPlant, scene: Scene, added: object) -> list[str]:
    """Names of the scene's free (graspable) objects, as bodies of the plant."""
    names: list[str] = []
    objs = getattr(scene, "objects", None) or []
    for o in objs:
        n = getattr(o, "name", None)
        if n and plant.HasBodyNamed(n):
            names.append(n)
    if not names and isinstance(added, dict):
        names = [str(k) for k in added if plant.HasBodyNamed(str(k))]
    return names


def _selection(rows: list[int], n: int) -> NDArray[np.float64]:
    S = np.zeros((len(rows), n))
    S[np.arange(len(rows)), rows] = 1.0
    return S


def make_station(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    *,
    scene: Scene | None = None,
    can_runtime: CanRuntime | None = None,
    finger0: float | None = None,
) -> Diagram:
    """The station Diagram for ``scenario`` (see the module docstring for what is inside).

    ``meshcat``: a ``pydrake.geometry.Meshcat`` to draw the simulation in (simulated driver
    only; the CAN station has no geometry of its own). ``scene``: a loaded scene that
    replaces ``scenario.scene`` (simulated driver). ``can_runtime``: the CAN station's
    ``CanRuntime`` (log directory, supervision limits, lock-step; ``driver: can`` only).
    ``finger0``: the simulated fingers' initial opening (m; default ``gripper.open_width``); the CAN
    drives' fingers are wherever the drives report them.
    """
    if scenario.driver == "can":
        from kejia_arm.control.can_station import make_can_station

        station: Diagram = make_can_station(scenario, can_runtime)
        return station
    if scenario.driver != "simulated":
        raise ScenarioError(f"{scenario.source}: field 'driver': unknown driver {scenario.driver!r}")
    return _make_simulated_station(scenario, meshcat, scene, finger0)


def _object_position_rows(plant: MultibodyPlant, names: list[str]) -> list[int]:
    """The rows of the plant's state holding the free objects' world positions (3 per object, in
    ``names`` order): a free body's floating joint sits between the world frame and the body frame, so
    the translation among its positions (after the quaternion) is the body's position in the world."""
    rows: list[int] = []
    for n in names:
        body = plant.GetBodyByName(n)
        if not body.is_floating_base_body() or not body.has_quaternion_dofs():
            raise ScenarioError(f"object {n!r} is not a free body of the simulated plant")
        start = body.floating_positions_start() + 4
        rows += [start, start + 1, start + 2]
    return rows


def _logged_object_names(plant: MultibodyPlant, selector: MatrixGain) -> list[str]:
    """The names of the objects whose positions ``selector`` (of :func:`_object_position_rows`) picks."""
    D = selector.D()
    by_row = {
        b.floating_positions_start() + 4: b.name()
        for b in (plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies()))
        if b.is_floating_base_body()
    }
    return [by_row[int(np.argmax(D[k]))] for k in range(0, D.shape[0], 3)]


def _add_truth_logs(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    info: SceneInfo,
    arm_state: OutputPort,
    period: float,
) -> None:
    """The simulation's truth, logged every ``period`` s for judging a run afterwards and exported to no
    controller: the arm's true joint angles (``true_arm_q``, from ``arm_state``, the arm's [q, v]) and,
    with graspable objects in the scene, their world positions picked from the plant's state
    (``object_log``); with an unmodelled obstacle in the scene, a contact monitor on it."""
    true_q = builder.AddNamedSystem("true_arm_position", MatrixGain(_selection(list(range(6)), 12)))
    builder.Connect(arm_state, true_q.get_input_port())
    LogVectorOutput(true_q.get_output_port(), builder, period).set_name("true_arm_q")
    if info.object_names:
        rows = _object_position_rows(plant, list(info.object_names))
        n_state = plant.num_positions() + plant.num_velocities()
        objs = builder.AddNamedSystem("object_positions", MatrixGain(_selection(rows, n_state)))
        builder.Connect(plant.get_state_output_port(), objs.get_input_port())
        LogVectorOutput(objs.get_output_port(), builder, period).set_name("object_log")

    if any(o.name.startswith(UNMODELLED_PREFIX) for o in info.scene.obstacles):
        from kejia_arm.control.contact_monitor import add_contact_monitor

        add_contact_monitor(builder, plant, scene_graph, (f"scene::{UNMODELLED_PREFIX}",))


def _make_simulated_station(
    scenario: Scenario, meshcat: Meshcat | None, scene: Scene | None = None, finger0: float | None = None
) -> Diagram:
    drives = scenario.drive_params()
    builder = DiagramBuilder()
    plant, scene_graph, instance, info = build_plant(builder, scenario, scene)
    plant.set_name("plant")
    w0 = scenario.gripper.open_width if finger0 is None else float(finger0)
    if finger0 is not None:
        for j in FINGER_JOINTS:
            plant.GetJointByName(j, instance).set_default_translation(w0)
    scene_graph.set_name("scene_graph")
    nq, nv = plant.num_positions(), plant.num_velocities()
    arm_q = [plant.GetJointByName(j, instance).position_start() for j in ARM_JOINTS]
    arm_v = [plant.GetJointByName(j, instance).velocity_start() for j in ARM_JOINTS]
    fin_q = [plant.GetJointByName(j, instance).position_start() for j in FINGER_JOINTS]
    fin_v = [plant.GetJointByName(j, instance).velocity_start() for j in FINGER_JOINTS]

    # --- joint torques: saturate at the URDF effort limits
    effort = np.array([plant.GetJointActuatorByName(f"{j}_actuator", instance).effort_limit() for j in ARM_JOINTS])
    if not np.all(np.isfinite(effort)):
        raise ScenarioError(f"{scenario.source}: field 'arm_model': the URDF lacks effort limits on some arm joints")
    sat = builder.AddNamedSystem("torque_saturation", Saturation(-effort, effort))

    # --- full state -> [arm q, arm v] and [finger q, finger v]
    S_arm = builder.AddNamedSystem(
        "arm_state_selector", MatrixGain(_selection(arm_q + [nq + i for i in arm_v], nq + nv))
    )
    S_fin = builder.AddNamedSystem(
        "finger_state_selector", MatrixGain(_selection(fin_q + [nq + i for i in fin_v], nq + nv))
    )
    builder.Connect(plant.get_state_output_port(), S_arm.get_input_port())
    builder.Connect(plant.get_state_output_port(), S_fin.get_input_port())

    # --- gripper: PD with a force limit
    g = scenario.gripper
    gripper = builder.AddNamedSystem(
        "gripper_controller",
        make_gripper_controller(
            g.kp,
            g.kd,
            min(g.force_limit, drives.gripper.force_limit) if g.force_limit else drives.gripper.force_limit,
            drives.gripper.velocity,
            scenario.controller.control_period,
            w0,
        ),
    )
    builder.Connect(S_fin.get_output_port(), gripper.GetInputPort("finger_state"))

    # --- actuation: [tau_arm (6), f_fingers (2)] -> the plant's actuation vector
    mux = builder.AddNamedSystem("actuation_mux", Multiplexer([6, 2]))
    builder.Connect(sat.get_output_port(), mux.get_input_port(0))
    builder.Connect(gripper.GetOutputPort("finger_force"), mux.get_input_port(1))
    order = list(ARM_JOINTS) + list(FINGER_JOINTS)
    B = np.zeros((plant.num_actuators(), 8))
    for k, j in enumerate(order):
        B[int(plant.GetJointActuatorByName(f"{j}_actuator", instance).input_start()), k] = 1.0
    act = builder.AddNamedSystem("actuation_map", MatrixGain(B))
    builder.Connect(mux.get_output_port(), act.get_input_port())
    builder.Connect(act.get_output_port(), plant.get_actuation_input_port())

    # --- joint measurements
    e = scenario.joint_errors
    if e.enabled:
        counts = (e.encoder_counts or drives.encoder_counts) if e.encoder_quantization else None
        sensor = builder.AddNamedSystem(
            "joint_sensor",
            make_joint_sensor(scenario.controller.control_period, counts, e.backlash or None, e.backlash_traverse_time),
        )
        builder.Connect(S_arm.get_output_port(), sensor.state_in)
        builder.Connect(sat.get_output_port(), sensor.torque_in)
        q_port, v_port = sensor.GetOutputPort("position"), sensor.GetOutputPort("velocity")
    else:
        sq = builder.AddNamedSystem("arm_position", MatrixGain(_selection(list(range(6)), 12)))
        sv = builder.AddNamedSystem("arm_velocity", MatrixGain(_selection(list(range(6, 12)), 12)))
        builder.Connect(S_arm.get_output_port(), sq.get_input_port())
        builder.Connect(S_arm.get_output_port(), sv.get_input_port())
        q_port, v_port = sq.get_output_port(), sv.get_output_port()

    status = builder.AddNamedSystem("arm_status", ConstantVectorSource(np.array([float(ports.STATE_OPERATING), 0.0])))

    builder.ExportInput(sat.get_input_port(), ports.ARM_TORQUE_COMMANDED)
    builder.ExportInput(gripper.GetInputPort("position_commanded"), ports.GRIPPER_POSITION_COMMANDED)
    builder.ExportInput(gripper.GetInputPort("force_limit"), ports.GRIPPER_FORCE_LIMIT)
    builder.ExportOutput(q_port, ports.ARM_POSITION_MEASURED)
    builder.ExportOutput(v_port, ports.ARM_VELOCITY_ESTIMATED)
    builder.ExportOutput(sat.get_output_port(), ports.ARM_TORQUE_MEASURED)
    builder.ExportOutput(gripper.GetOutputPort("opening"), ports.GRIPPER_POSITION_MEASURED)
    builder.ExportOutput(gripper.GetOutputPort("grip_force"), ports.GRIPPER_FORCE_MEASURED)
    builder.ExportOutput(status.get_output_port(), ports.ARM_STATUS)

    if scenario.camera.enabled:
        from kejia_arm.control.camera import add_camera

        def render_copy(b: DiagramBuilder) -> tuple[MultibodyPlant, SceneGraph]:
            return build_plant(b, scenario, info.scene)[:2]

        cam = add_camera(builder, plant, render_copy, scenario.camera, info.X_WB, scenario.seed)
        builder.ExportOutput(cam.rgb, ports.CAMERA_RGB_IMAGE)
        builder.ExportOutput(cam.depth, ports.CAMERA_DEPTH_IMAGE)
        builder.ExportOutput(cam.label, ports.CAMERA_LABEL_IMAGE)
        builder.ExportOutput(cam.pose, ports.CAMERA_POSE)

    _add_truth_logs(builder, plant, scene_graph, info, S_arm.get_output_port(), scenario.controller.control_period)

    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration))

    diagram = builder.Build()
    diagram.set_name("station")
    return diagram


def station_plant(station: Diagram) -> MultibodyPlant | None:
    """The MultibodyPlant inside a simulated station (None for a hardware station)."""
    try:
        return station.GetSubsystemByName("plant")
    except RuntimeError:
        return None


def truth_log(station: Diagram, root_context: Context) -> dict[str, Any] | None:
    """What a simulated station logged of its truth in ``root_context``'s run (None for a hardware station):
    ``{"t": [s], "p": {object: [[x, y, z] m, ...]}, "t_q": (N,) s, "q": (6, N) true joint angles rad}``,
    the objects in the form the simulated drives report theirs; with unmodelled obstacles in the scene also
    ``"contacts"``, the contact monitor's summary (``robot_contacts``: the pairs with the arm's links and
    fingers)."""
    try:
        q_sink = station.GetSubsystemByName("true_arm_q")
    except RuntimeError:
        return None
    assert isinstance(q_sink, VectorLogSink)
    q_log = q_sink.FindLog(root_context)
    out: dict[str, Any] = {"t": [], "p": {}, "t_q": q_log.sample_times(), "q": q_log.data()}
    try:
        mon = station.GetSubsystemByName("contact_monitor")
    except RuntimeError:
        mon = None
    if mon is not None:
        plant = station_plant(station)
        assert plant is not None
        robot = {plant.get_body(b).name() for b in plant.GetBodyIndices(plant.GetModelInstanceByName("kejia_arm"))}
        out["contacts"] = mon.tally(mon.GetMyContextFromRoot(root_context)).summary(frozenset(robot))
    try:
        o_sink = station.GetSubsystemByName("object_log")
    except RuntimeError:
        return out
    assert isinstance(o_sink, VectorLogSink)
    o_log = o_sink.FindLog(root_context)
    selector = station.GetSubsystemByName("object_positions")
    plant = station_plant(station)
    assert isinstance(selector, MatrixGain) and plant is not None
    names = _logged_object_names(plant, selector)
    data = o_log.data()
    out["t"] = o_log.sample_times().tolist()
    out["p"] = {n: data[3 * k : 3 * k + 3].T.tolist() for k, n in enumerate(names)}
    return out


def check_station_ports(station: Diagram) -> None:
    """Raise :class:`ScenarioError` unless ``station`` exports exactly the contract's ports
    (the camera's outputs, :data:`~kejia_arm.control.ports.CAMERA_OUTPUTS`, all or none)."""
    ins = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    outs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    if ins != set(ports.INPUTS) or outs not in (set(ports.OUTPUTS), set(ports.OUTPUTS) | set(ports.CAMERA_OUTPUTS)):
        raise ScenarioError(f"station ports differ from control/ports.py: inputs {sorted(ins)}, outputs {sorted(outs)}")

"""Typed scenes: the robot's mount, static obstacles and the objects that can be grasped.

A scene is a YAML file (the built-in ones are in ``urdf/scenes/``)::

    name: table_pick
    description: free text
    robot:
      X_WB: {xyz: [0, 0, 1.0], rpy_deg: [0, 0, 0]}   # pose of the arm's mount frame B in the world W
      q_start_deg: [0, 60, -150, 180, 110, 0]        # optional start configuration (default READY_Q)
    tables:                                          # composite: a top box and four legs to the floor
      - {name: table, top_center: [0.25, 0, 0.34], size: [0.5, 0.8], thickness: 0.03}
    shelves:                                         # composite: boards and walls, open toward -x of its frame
      - {name: shelf, X_W: {xyz: [...]}, inner_size: [depth, width, height], thickness: 0.02, levels: [0.12]}
    obstacles:                                       # primitives (and convex meshes)
      - {name: block, kind: box, size: [x, y, z], X_W: {xyz: [...], rpy_deg: [...]}}
      - {name: post, kind: cylinder, radius: r, length: h, X_W: {...}}
      - {name: ball, kind: sphere, radius: r, X_W: {...}}
      - {name: thing, kind: mesh, file: meshes/thing.obj, scale: 1.0, X_W: {...}}
    objects:                                         # graspable: boxes and cylinders, free bodies
      - name: red_box
        kind: box                                    # or cylinder (radius, length; axis = z of the object)
        size: [0.04, 0.04, 0.06]
        mass: 0.10                                   # kg
        X_W: {xyz: [...], rpy_deg: [...]}            # the object's centre and axes in W
        place: {xyz: [...], rpy_deg: [...]}          # where the pick task must put it (centre pose in W)
    placement_regions:                               # optional: where random placements may be drawn
      - {name: front, center: [x, y, z], size: [sx, sy], yaw_deg: [-180, 180]}
    default_object: red_box

Units: metres, kilograms, degrees in ``rpy_deg`` (``rpy`` in radians is accepted too;
URDF convention R = Rz(yaw) Ry(pitch) Rx(roll)). Frames: W world (z up, floor at z = 0),
B the arm's mount frame, O an object's frame at its centre. Poses are 4x4 numpy arrays
(``X_WB``, ``X_WO``). Every object's ``z = 0`` face or end is at ``-size_z/2``.

Mesh obstacles are treated as their **convex hull** by both the FCL collision model and
Drake's SceneGraph (which uses the convex hull of a mesh for proximity queries), so the
two agree; the OBJ's ``v``/``f`` lines are all that is read.

A malformed file raises :class:`~kejia_arm.errors.ScenarioError` whose message is
``<file>: <field>: <what is wrong>``, e.g. ``table.yaml: objects[1].size: expected 3
positive numbers, got [0.04, -0.02, 0.06]``.

Where the built-in scenes sit (the arm hangs below its mount; joint 1 at z_B = -0.30):
a reachability survey of the nominal arm with closed-form IK (200,000 random in-limit
configurations, IK on grids of grasp poses, and the collision model) found collision-free
grasp + pre-grasp + approach + lift mostly for tilted-down approaches (30-45 deg below the
horizontal) with the object's centre near z_B = -0.64, 0.13-0.27 m from axis 1 (60-100 %
of random placements feasible with the table top at z_B -0.64 .. -0.70, none at -0.60).
The tables' tops and the shelf board are therefore at z_B = -0.68 (z_W = 0.32 with the mount
at z_W = 1.0), and the place targets are positions some pick grasp can also reach.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import ScenarioError, shown
from kejia_arm.paths import SCENES_DIR
from kejia_arm.system import input_files
from kejia_arm.system.kinematics.spatial import rpy_to_rotation

if TYPE_CHECKING:
    from kejia_arm.planning.world.obstacle_blocks import Obstacles

#: The "ready" start configuration of the built-in scenes (rad): Table 3.1's folded home pose
#: (``dh.HOME_Q``) puts the wrist onto the shoulder - its collision geometry overlaps - so the
#: scenes start from this collision-free pose with the gripper behind and below the mount.
READY_Q = np.radians([0.0, 60.0, -150.0, 180.0, 110.0, 0.0])
#: The pick task's default scene.
DEFAULT_SCENE = "table_pick"
#: Built-in scene names (files ``urdf/scenes/<name>.yaml``).
BUILTIN_SCENES = ("table_pick", "shelf_pick", "cluttered_table")
#: Largest object the gripper can take across its fingers (m): 2 x 0.04 m stroke, minus clearance.
MAX_GRASP_WIDTH = 0.07


# ------------------------------------------------------------------ shapes
@dataclass(frozen=True, slots=True)
class Box:
    """A box centred on its frame; ``size`` = full extents along x, y, z (m). With slots: a perceived world's
    thousands of boxes are an object each, without an instance dict for the garbage collector to track."""

    size: tuple[float, float, float]
    kind: str = "box"


@dataclass(frozen=True)
class Cylinder:
    """A cylinder centred on its frame, axis along z; ``length`` is the full height (m)."""

    radius: float
    length: float
    kind: str = "cylinder"


@dataclass(frozen=True)
class Sphere:
    radius: float
    kind: str = "sphere"


@dataclass(frozen=True)
class Mesh:
    """A mesh (OBJ), used as its convex hull; ``vertices`` (k, 3) in the geometry frame, scaled."""

    file: Path
    scale: float
    vertices: NDArray[np.float64] = field(repr=False, compare=False)
    kind: str = "mesh"


Shape = Box | Cylinder | Sphere | Mesh


def grown_shape(shape: Box | Cylinder, margin: float) -> Box | Cylinder:
    """A box's size grown by twice ``margin`` (m), a cylinder's radius by ``margin`` and its length by twice: the
    shape holds every point within ``margin`` of the old one (its faces ``margin`` off, corners and rims farther)."""
    if isinstance(shape, Box):
        return replace(shape, size=tuple(float(x) + 2 * margin for x in shape.size))  # type: ignore[arg-type]
    return replace(shape, radius=shape.radius + margin, length=shape.length + 2 * margin)


def shape_half_height(shape: Shape) -> float:
    """Half the extent along the shape's own z axis (m)."""
    if isinstance(shape, Box):
        return shape.size[2] / 2
    if isinstance(shape, Cylinder):
        return shape.length / 2
    if isinstance(shape, Sphere):
        return shape.radius
    return float(np.abs(shape.vertices[:, 2]).max())


def bounding_radius(shape: Shape) -> float:
    """Radius of a sphere about the frame origin that contains the shape (m)."""
    if isinstance(shape, Box):
        return float(np.linalg.norm(shape.size) / 2)
    if isinstance(shape, Cylinder):
        return math.hypot(shape.radius, shape.length / 2)
    if isinstance(shape, Sphere):
        return shape.radius
    return float(np.linalg.norm(shape.vertices, axis=1).max())


# ------------------------------------------------------------------ scene elements
@dataclass(frozen=True, slots=True)
class Obstacle:
    """Static geometry welded to the world: ``X_WG`` is the geometry frame's pose in W (slots, as :class:`Box`)."""

    name: str
    shape: Shape
    X_WG: NDArray[np.float64]
    color: tuple[float, float, float, float] = (0.6, 0.5, 0.4, 1.0)
    #: the frame origin in W and the radius about it of a sphere containing the shape (m): the broad phase's
    #: bound, made with the obstacle, so that a scene of many obstacles is not walked through in geometry
    #: at every plan (:func:`~kejia_arm.planning.world.broad_phase.obstacle_spheres`)
    bound: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        X, shape = self.X_WG, self.shape
        r = math.hypot(*shape.size) / 2 if type(shape) is Box else bounding_radius(shape)
        object.__setattr__(self, "bound", (float(X[0][3]), float(X[1][3]), float(X[2][3]), float(r)))


@contextmanager
def collector_paused() -> Iterator[None]:
    """The cyclic garbage collector held off while thousands of small objects without reference cycles are made (a
    perceived world's box obstacles, the collision model's entries for them), and given back as it was (on, or off if
    the caller had it off), whatever happens inside. Left on, it runs a young collection every 700 new objects and
    walks the ones just made again and again while they are still being made (and moves them up a generation each
    time); held off, the first collection after looks at each of them once. Nothing is freed later than it would be:
    objects without cycles go when their last reference does, the collector or not."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def axis_aligned_boxes(
    prefix: str, lo: NDArray[np.float64], hi: NDArray[np.float64], color: tuple[float, float, float, float]
) -> tuple[Obstacle, ...]:
    """Axis-aligned box obstacles ``{prefix}_0``, ... from their corners in W (lo, hi (n, 3)): :func:`boxes_at` of
    the centres ``(lo + hi) / 2`` and sizes ``hi - lo``."""
    return boxes_at(prefix, (lo + hi) / 2, hi - lo, color)


def translations(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """The poses (n, 4, 4) that translate by each of ``p`` (n, 3): an axis-aligned box's pose at its centre (the
    obstacles' and the collision model's entries', the same numbers)."""
    X = np.tile(np.eye(4), (p.shape[0], 1, 1))
    X[:, :3, 3] = p
    return X


def boxes_at(
    prefix: str, centres: NDArray[np.float64], sizes: NDArray[np.float64], color: tuple[float, float, float, float],
    first: int = 0,
) -> tuple[Obstacle, ...]:
    """Axis-aligned box obstacles ``{prefix}_{first}``, ... from their centres in W and sizes (n, 3): the obstacles
    ``Obstacle(name, Box(size), X_WG, color)`` makes (``X_WG`` the translation to the centre, the same bound), made
    for thousands of boxes (a perceived world's) with their poses in one array and each object filled in directly,
    without the frozen classes' field-by-field construction."""
    X = translations(centres)
    n = X.shape[0]
    sizes, centres, poses = np.asarray(sizes).tolist(), X[:, :3, 3].tolist(), list(X)
    # the slots' own setters (a frozen class refuses setattr)
    box, ob_slots = vars(Box), vars(Obstacle)
    size_, kind_ = box["size"].__set__, box["kind"].__set__
    name_, shape_, pose_ = ob_slots["name"].__set__, ob_slots["shape"].__set__, ob_slots["X_WG"].__set__
    color_, bound_ = ob_slots["color"].__set__, ob_slots["bound"].__set__
    new, hypot, out = object.__new__, math.hypot, []
    with collector_paused():  # thousands of objects without cycles: see collector_paused
        for k in range(n):
            a, b, c = sizes[k]
            shape = new(Box)
            size_(shape, (a, b, c))
            kind_(shape, "box")
            x, y, z = centres[k]
            ob = new(Obstacle)
            name_(ob, f"{prefix}_{first + k}")
            shape_(ob, shape)
            pose_(ob, poses[k])
            color_(ob, color)
            bound_(ob, (x, y, z, hypot(a, b, c) / 2))
            out.append(ob)
    return tuple(out)


@dataclass(frozen=True)
class GraspableObject:
    """A free rigid body that can be picked: a box or an upright-or-not cylinder.

    ``X_WO`` is its current pose (centre, axes), ``X_WO_place`` where it is to be put.
    """

    name: str
    shape: Box | Cylinder
    X_WO: NDArray[np.float64]
    mass: float
    X_WO_place: NDArray[np.float64]
    color: tuple[float, float, float, float] = (0.8, 0.2, 0.2, 1.0)
    friction: float = 0.8

    @property
    def width(self) -> float:
        """The narrowest width the gripper could close across (m)."""
        if isinstance(self.shape, Box):
            return float(min(self.shape.size[0], self.shape.size[1]))
        return 2.0 * self.shape.radius


@dataclass(frozen=True)
class PlacementRegion:
    """A horizontal rectangle (centre in W, ``size`` along W's x and y) where objects may be placed.

    ``center[2]`` is the height of the supporting surface; an object placed there stands
    on it with its z axis up and a yaw drawn from ``yaw_deg``.
    """

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float]
    yaw_deg: tuple[float, float] = (-180.0, 180.0)


@dataclass(frozen=True)
class Scene:
    """A typed scene; every pose is a 4x4 array in the world frame W."""

    name: str
    source: str
    X_WB: NDArray[np.float64]
    #: a tuple, or an :class:`~kejia_arm.planning.world.obstacle_blocks.Obstacles` sequence that keeps thousands of
    #: axis-aligned boxes (a perceived world's) as arrays
    obstacles: tuple[Obstacle, ...] | Obstacles
    objects: tuple[GraspableObject, ...]
    regions: tuple[PlacementRegion, ...] = ()
    q_start: NDArray[np.float64] | None = None
    default_object: str | None = None
    description: str = ""

    def object(self, name: str) -> GraspableObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise ScenarioError(
            f"{self.source}: objects: no object named {shown(name)} (have {[o.name for o in self.objects]})"
        )

    def obstacle(self, name: str) -> Obstacle:
        for o in self.obstacles:
            if o.name == name:
                return o
        raise ScenarioError(f"{self.source}: obstacles: no obstacle named {shown(name)}")

    def with_object_pose(self, name: str, X_WO: ArrayLike) -> Scene:
        """A copy with one object moved (e.g. a random placement)."""
        obj = self.object(name)
        X = np.asarray(X_WO, dtype=float)
        objects = tuple(replace(o, X_WO=X.copy()) if o is obj else o for o in self.objects)
        return replace(self, objects=objects)

    def without_objects(self, keep: tuple[str, ...] = ()) -> Scene:
        return replace(self, objects=tuple(o for o in self.objects if o.name in keep))

    @property
    def X_BW(self) -> NDArray[np.float64]:
        return invert(self.X_WB)

    def in_base(self, X_W: ArrayLike) -> NDArray[np.float64]:
        """A pose given in W expressed in the arm's base frame B: ``X_BW @ X_W``."""
        return self.X_BW @ np.asarray(X_W, dtype=float)

    def summary(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "source": self.source,
            "X_WB": self.X_WB.tolist(),
            "obstacles": [{"name": o.name, "kind": o.shape.kind} for o in self.obstacles],
            "objects": [
                {"name": o.name, "kind": o.shape.kind, "p_WO": o.X_WO[:3, 3].tolist(), "mass": o.mass}
                for o in self.objects
            ],
            "default_object": self.default_object,
        }


# ------------------------------------------------------------------ pose helpers


def pose(xyz: ArrayLike = (0, 0, 0), rpy: ArrayLike = (0, 0, 0)) -> NDArray[np.float64]:
    """4x4 pose from a position (m) and roll-pitch-yaw (rad)."""
    X = np.eye(4)
    X[:3, :3] = rpy_to_rotation(rpy)
    X[:3, 3] = np.asarray(xyz, dtype=float)
    return X


def invert(X: ArrayLike) -> NDArray[np.float64]:
    X = np.asarray(X, dtype=float)
    out = np.eye(4)
    R = X[:3, :3]
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ X[:3, 3]
    return out


# ------------------------------------------------------------------ parsing
class _Ctx:
    """Carries the file name for error messages."""

    def __init__(self, source: str, base_dir: Path | None):
        self.source = source
        self.base_dir = base_dir

    def fail(self, fld: str, what: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {fld}: {what}")


def _as_map(ctx: _Ctx, v: Any, fld: str, allowed: set[str], required: set[str] = frozenset()) -> dict[str, Any]:
    if not isinstance(v, dict):
        got = f"a {type(v).__name__}" if fld == "(top level)" else input_files.describe(v)  # never quote a whole file
        raise ctx.fail(fld, f"expected a mapping, got {got}")
    unknown = set(map(str, v)) - allowed
    if unknown:
        name = input_files.field_name(sorted(unknown)[0])
        raise ctx.fail(f"{fld}.{name}", f"unknown field (allowed: {', '.join(sorted(allowed))})")
    missing = required - set(v)
    if missing:
        raise ctx.fail(f"{fld}.{sorted(missing)[0]}", "required field is missing")
    return v


#: no scene number (metres, degrees, kilograms) is plausible beyond this magnitude
MAX_SCENE_NUMBER = 1e3
#: heaviest object a scene may hand the gripper (kg): far beyond what it lifts, so a failed lift is the answer
MAX_OBJECT_MASS = 50.0
#: most obstacles (after tables and shelves are split into their boards and legs) a scene may hold
MAX_OBSTACLES = 1000
#: a scene file of MAX_OBSTACLES obstacles is about 100 kB
MAX_SCENE_BYTES = 1024 * 1024


def _numbers(ctx: _Ctx, v: Any, fld: str, n: int, *, positive: bool = False) -> tuple[float, ...]:
    ok = isinstance(v, (list, tuple)) and len(v) == n
    if ok:
        try:
            vals = tuple(float(x) for x in v)
            ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v) and all(
                abs(x) <= MAX_SCENE_NUMBER for x in vals
            )
        except (TypeError, ValueError, OverflowError):
            ok = False
    if ok and positive:
        ok = all(x > 0 for x in vals)
    if not ok:
        kind = "positive " if positive else "finite "
        raise ctx.fail(fld, f"expected {n} {kind}numbers within +-{MAX_SCENE_NUMBER:g}, got {input_files.describe(v)}")
    return vals


def _number(
    ctx: _Ctx,
    v: Any,
    fld: str,
    *,
    positive: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    unit: str = "",
) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not abs(v) <= MAX_SCENE_NUMBER:
        raise ctx.fail(fld, f"expected a finite number within +-{MAX_SCENE_NUMBER:g}, got {input_files.describe(v)}")
    x = float(v)
    if positive and x <= 0:
        raise ctx.fail(fld, f"must be positive, got {x}")
    if minimum is not None and x < minimum:
        raise ctx.fail(fld, f"must be >= {minimum}, got {x}")
    if maximum is not None and x > maximum:
        raise ctx.fail(fld, f"must be at most {maximum:g}{' ' + unit if unit else ''}, got {x:g}")
    return x


def _name(ctx: _Ctx, v: Any, fld: str) -> str:
    if not isinstance(v, str) or not v.strip() or any(c in v for c in " /\\:"):
        raise ctx.fail(fld, f"expected a non-empty name without spaces, '/', '\\' or ':', got {input_files.describe(v)}")  # noqa: E501
    return v


def _pose(ctx: _Ctx, v: Any, fld: str) -> NDArray[np.float64]:
    m = _as_map(ctx, v, fld, {"xyz", "rpy_deg", "rpy"})
    xyz = _numbers(ctx, m.get("xyz", [0, 0, 0]), f"{fld}.xyz", 3)
    if "rpy_deg" in m and "rpy" in m:
        raise ctx.fail(f"{fld}.rpy", "give either rpy_deg (degrees) or rpy (radians), not both")
    if "rpy" in m:
        rpy = _numbers(ctx, m["rpy"], f"{fld}.rpy", 3)
    else:
        rpy = tuple(math.radians(a) for a in _numbers(ctx, m.get("rpy_deg", [0, 0, 0]), f"{fld}.rpy_deg", 3))
    return pose(xyz, rpy)


def _color(ctx: _Ctx, v: Any, fld: str, default: tuple[float, ...]) -> tuple[float, float, float, float]:
    if v is None:
        return default  # type: ignore[return-value]
    c = _numbers(ctx, v, fld, 4)
    if not all(0.0 <= x <= 1.0 for x in c):
        raise ctx.fail(fld, f"rgba values must lie in [0, 1], got {list(c)}")
    return c  # type: ignore[return-value]


#: an OBJ obstacle is used through its convex hull: a cap on what one may cost to read
MAX_MESH_BYTES = 32 * 1024 * 1024
MAX_MESH_VERTICES = 200_000


def _check_face(ctx: _Ctx, fld: str, name: str, k: int, line: str) -> None:
    """An OBJ face line: at least 3 corners, each 'v', 'v/vt', 'v//vn' or 'v/vt/vn' with non-zero integer indices."""
    corners = line.split()[1:]
    ok = len(corners) >= 3
    for c in corners if ok else ():
        parts = c.split("/")
        try:
            ok = len(parts) <= 3 and int(parts[0]) != 0 and all(int(x) != 0 for x in parts[1:] if x)
        except ValueError:
            ok = False
        if not ok:
            break
    if not ok:
        raise ctx.fail(fld, f"{name}: line {k}: a face needs 3 or more vertex indices (non-zero integers)")


def _load_obj_vertices(ctx: _Ctx, file: Any, fld: str, scale: float) -> tuple[Path, NDArray[np.float64]]:
    if not isinstance(file, str) or not file:
        raise ctx.fail(fld, f"expected a file name, got {input_files.describe(file)}")
    p = Path(file)
    if not p.is_absolute():
        p = (ctx.base_dir or SCENES_DIR) / p
    if not p.is_file():
        raise ctx.fail(fld, f"mesh file {str(p)!r} not found")
    if p.suffix.lower() != ".obj":
        raise ctx.fail(fld, f"only .obj meshes are supported, got {p.name!r}")
    verts = []
    text = input_files.read_text(p, "mesh file", error=ScenarioError, max_bytes=MAX_MESH_BYTES)
    for k, line in enumerate(text.splitlines(), start=1):
        if line.startswith("v "):
            fields = line.split()[1:]
            # 'v x y z [w]' or 'v x y z r g b' (vertex colours): anything else is malformed
            if len(fields) not in (3, 4, 6, 7):
                raise ctx.fail(fld, f"{p.name}: line {k}: a vertex needs 3 coordinates, got {len(fields)} fields")
            try:
                v = [float(t) for t in fields]
            except ValueError:
                raise ctx.fail(fld, f"{p.name}: line {k}: a vertex line holds something that is not a number") from None
            if not all(math.isfinite(x) for x in v):
                raise ctx.fail(fld, f"{p.name}: line {k}: a vertex coordinate is NaN or infinite")
            verts.append(v[:3])
        elif line.startswith("f "):
            _check_face(ctx, fld, p.name, k, line)
        if len(verts) > MAX_MESH_VERTICES:
            raise ctx.fail(fld, f"{p.name}: more than {MAX_MESH_VERTICES:,} vertices")
    V = np.asarray(verts, dtype=float).reshape(-1, 3) * scale
    if V.shape[0] < 4:
        raise ctx.fail(fld, f"{p.name}: a mesh needs at least 4 vertices, got {V.shape[0]}")
    if not np.all(np.isfinite(V)):
        raise ctx.fail(fld, f"{p.name}: the scaled vertices are not finite (scale {scale:g})")
    try:
        from scipy.spatial import ConvexHull

        ConvexHull(V)
    except Exception:
        raise ctx.fail(fld, f"{p.name}: the vertices span no volume (degenerate convex hull)") from None
    return p, V


def load_mesh(file: str | Path, scale: float = 1.0) -> Mesh:
    """A mesh shape from an OBJ file (relative names are looked up in ``urdf/``), checked as a
    scene's mesh obstacle is; :class:`ScenarioError` in one line if it is not a usable convex mesh."""
    if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0):
        raise ScenarioError(f"mesh scale must be a positive number, got {scale!r}")
    p = Path(file)
    ctx = _Ctx(str(p), None if p.is_absolute() else SCENES_DIR.parent)
    path, V = _load_obj_vertices(ctx, str(p), "file", float(scale))
    return Mesh(path, float(scale), V)


def _shape(ctx: _Ctx, m: dict[str, Any], fld: str, kinds: tuple[str, ...]) -> Shape:
    kind = m.get("kind")
    if kind not in kinds:
        raise ctx.fail(f"{fld}.kind", f"expected one of {list(kinds)}, got {input_files.describe(kind)}")
    if kind == "box":
        if "size" not in m:
            raise ctx.fail(f"{fld}.size", "required field is missing (box needs size: [x, y, z])")
        return Box(_numbers(ctx, m["size"], f"{fld}.size", 3, positive=True))  # type: ignore[arg-type]
    if kind == "cylinder":
        for k in ("radius", "length"):
            if k not in m:
                raise ctx.fail(f"{fld}.{k}", "required field is missing (cylinder needs radius and length)")
        return Cylinder(
            _number(ctx, m["radius"], f"{fld}.radius", positive=True),
            _number(ctx, m["length"], f"{fld}.length", positive=True),
        )
    if kind == "sphere":
        if "radius" not in m:
            raise ctx.fail(f"{fld}.radius", "required field is missing")
        return Sphere(_number(ctx, m["radius"], f"{fld}.radius", positive=True))
    scale = _number(ctx, m.get("scale", 1.0), f"{fld}.scale", positive=True)
    path, V = _load_obj_vertices(ctx, m.get("file"), f"{fld}.file", scale)
    return Mesh(path, scale, V)


_OBSTACLE_FIELDS = {"name", "kind", "size", "radius", "length", "file", "scale", "X_W", "color"}
_OBJECT_FIELDS = {"name", "kind", "size", "radius", "length", "mass", "X_W", "place", "color", "friction"}


def _table(ctx: _Ctx, v: Any, fld: str) -> list[Obstacle]:
    m = _as_map(
        ctx, v, fld, {"name", "top_center", "size", "thickness", "leg_size", "color"}, {"name", "top_center", "size"}
    )
    name = _name(ctx, m["name"], f"{fld}.name")
    cx, cy, cz = _numbers(ctx, m["top_center"], f"{fld}.top_center", 3)
    sx, sy = _numbers(ctx, m["size"], f"{fld}.size", 2, positive=True)
    t = _number(ctx, m.get("thickness", 0.03), f"{fld}.thickness", positive=True)
    leg = _number(ctx, m.get("leg_size", 0.04), f"{fld}.leg_size", positive=True)
    if cz - t <= 0:
        raise ctx.fail(
            f"{fld}.top_center", f"the top (z = {cz}) must lie above the floor by more than its thickness {t}"
        )
    if 2 * leg >= min(sx, sy):
        raise ctx.fail(f"{fld}.leg_size", f"legs of {leg} m do not fit under a {sx} x {sy} m top")
    color = _color(ctx, m.get("color"), f"{fld}.color", (0.55, 0.42, 0.30, 1.0))
    out = [Obstacle(f"{name}_top", Box((sx, sy, t)), pose((cx, cy, cz - t / 2)), color)]
    h = cz - t
    for k, (ix, iy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        px = cx + ix * (sx / 2 - leg / 2)
        py = cy + iy * (sy / 2 - leg / 2)
        out.append(Obstacle(f"{name}_leg{k}", Box((leg, leg, h)), pose((px, py, h / 2)), color))
    return out


def _shelf(ctx: _Ctx, v: Any, fld: str) -> list[Obstacle]:
    """A shelf open toward -x of its frame S; S's origin at the middle of the bottom board's top, front edge."""
    m = _as_map(
        ctx, v, fld, {"name", "X_W", "inner_size", "thickness", "levels", "color"}, {"name", "X_W", "inner_size"}
    )
    name = _name(ctx, m["name"], f"{fld}.name")
    X_WS = _pose(ctx, m["X_W"], f"{fld}.X_W")
    depth, width, height = _numbers(ctx, m["inner_size"], f"{fld}.inner_size", 3, positive=True)
    t = _number(ctx, m.get("thickness", 0.02), f"{fld}.thickness", positive=True)
    levels = m.get("levels", [])
    if not isinstance(levels, list):
        raise ctx.fail(
            f"{fld}.levels",
            f"expected a list of board heights above the bottom board, got {input_files.describe(levels)}",
        )
    color = _color(ctx, m.get("color"), f"{fld}.color", (0.45, 0.35, 0.25, 1.0))
    boxes: list[tuple[str, tuple[float, float, float], tuple[float, float, float]]] = [
        ("bottom", (depth, width + 2 * t, t), (depth / 2, 0.0, -t / 2)),
        ("top", (depth, width + 2 * t, t), (depth / 2, 0.0, height + t / 2)),
        ("back", (t, width + 2 * t, height + 2 * t), (depth + t / 2, 0.0, height / 2)),
        ("left", (depth, t, height), (depth / 2, width / 2 + t / 2, height / 2)),
        ("right", (depth, t, height), (depth / 2, -width / 2 - t / 2, height / 2)),
    ]
    for k, z in enumerate(levels):
        zz = _number(ctx, z, f"{fld}.levels[{k}]", positive=True)
        if zz >= height:
            raise ctx.fail(f"{fld}.levels[{k}]", f"board height {zz} must be below the inner height {height}")
        boxes.append((f"level{k}", (depth, width, t), (depth / 2, 0.0, zz + t / 2)))
    return [Obstacle(f"{name}_{part}", Box(size), X_WS @ pose(c), color) for part, size, c in boxes]


def _unique(ctx: _Ctx, names: list[tuple[str, str]]) -> None:
    seen: dict[str, str] = {}
    for fld, n in names:
        if n in seen:
            raise ctx.fail(fld, f"name {n!r} is used twice (also at {seen[n]})")
        seen[n] = fld


def parse_scene(data: Any, source: str = "<scene>", base_dir: Path | None = None) -> Scene:
    """Build a :class:`Scene` from already-loaded YAML data; errors name ``source``."""
    ctx = _Ctx(source, base_dir)
    top = _as_map(
        ctx,
        data,
        "(top level)",
        {
            "name",
            "description",
            "robot",
            "tables",
            "shelves",
            "obstacles",
            "objects",
            "placement_regions",
            "default_object",
        },
        {"name", "robot", "objects"},
    )
    name = _name(ctx, top["name"], "name")
    desc = top.get("description", "")
    if not isinstance(desc, str):
        raise ctx.fail("description", f"expected text, got {input_files.describe(desc)}")
    robot = _as_map(ctx, top["robot"], "robot", {"X_WB", "q_start_deg"}, {"X_WB"})
    X_WB = _pose(ctx, robot["X_WB"], "robot.X_WB")
    q_start = None
    if "q_start_deg" in robot:
        q_start = np.radians(_numbers(ctx, robot["q_start_deg"], "robot.q_start_deg", 6))
    else:
        q_start = READY_Q.copy()

    obstacles: list[Obstacle] = []
    names: list[tuple[str, str]] = []
    for key, fn in (("tables", _table), ("shelves", _shelf)):
        items = top.get(key, [])
        if not isinstance(items, list):
            raise ctx.fail(key, f"expected a list, got {type(items).__name__}")
        for i, it in enumerate(items):
            parts = fn(ctx, it, f"{key}[{i}]")
            obstacles += parts
            if len(obstacles) > MAX_OBSTACLES:
                raise ctx.fail(key, f"more than {MAX_OBSTACLES} obstacles (boards and legs count one each)")
            names += [(f"{key}[{i}].name", p.name) for p in parts]
    items = top.get("obstacles", [])
    if not isinstance(items, list):
        raise ctx.fail("obstacles", f"expected a list, got {type(items).__name__}")
    if len(obstacles) + len(items) > MAX_OBSTACLES:
        raise ctx.fail(
            "obstacles", f"{len(obstacles) + len(items)} obstacles; a scene may hold at most {MAX_OBSTACLES}"
        )
    for i, it in enumerate(items):
        fld = f"obstacles[{i}]"
        m = _as_map(ctx, it, fld, _OBSTACLE_FIELDS, {"name", "kind", "X_W"})
        nm = _name(ctx, m["name"], f"{fld}.name")
        shape = _shape(ctx, m, fld, ("box", "cylinder", "sphere", "mesh"))
        X = _pose(ctx, m["X_W"], f"{fld}.X_W")
        obstacles.append(Obstacle(nm, shape, X, _color(ctx, m.get("color"), f"{fld}.color", (0.6, 0.5, 0.4, 1.0))))
        names.append((f"{fld}.name", nm))

    items = top["objects"]
    if not isinstance(items, list) or not items:
        raise ctx.fail("objects", f"expected a non-empty list of graspable objects, got {input_files.describe(items)}")
    objects: list[GraspableObject] = []
    for i, it in enumerate(items):
        fld = f"objects[{i}]"
        m = _as_map(ctx, it, fld, _OBJECT_FIELDS, {"name", "kind", "mass", "X_W", "place"})
        nm = _name(ctx, m["name"], f"{fld}.name")
        shape = _shape(ctx, m, fld, ("box", "cylinder"))
        mass = _number(ctx, m["mass"], f"{fld}.mass", positive=True, maximum=MAX_OBJECT_MASS, unit="kg")
        X = _pose(ctx, m["X_W"], f"{fld}.X_W")
        Xp = _pose(ctx, m["place"], f"{fld}.place")
        mu = _number(ctx, m.get("friction", 0.8), f"{fld}.friction", positive=True, maximum=10.0)
        obj = GraspableObject(
            nm, shape, X, mass, Xp, _color(ctx, m.get("color"), f"{fld}.color", (0.8, 0.2, 0.2, 1.0)), mu
        )
        if obj.width > MAX_GRASP_WIDTH:
            raise ctx.fail(
                f"{fld}.size" if isinstance(shape, Box) else f"{fld}.radius",
                f"narrowest width {obj.width:.3f} m exceeds the gripper's {MAX_GRASP_WIDTH} m",
            )
        objects.append(obj)
        names.append((f"{fld}.name", nm))
    _unique(ctx, names)

    regions: list[PlacementRegion] = []
    items = top.get("placement_regions", [])
    if not isinstance(items, list):
        raise ctx.fail("placement_regions", f"expected a list, got {type(items).__name__}")
    for i, it in enumerate(items):
        fld = f"placement_regions[{i}]"
        m = _as_map(ctx, it, fld, {"name", "center", "size", "yaw_deg"}, {"name", "center", "size"})
        yaw = _numbers(ctx, m.get("yaw_deg", [-180, 180]), f"{fld}.yaw_deg", 2)
        if yaw[1] < yaw[0]:
            raise ctx.fail(f"{fld}.yaw_deg", f"range must be [low, high] with low <= high, got {list(yaw)}")
        regions.append(
            PlacementRegion(
                _name(ctx, m["name"], f"{fld}.name"),
                _numbers(ctx, m["center"], f"{fld}.center", 3),  # type: ignore[arg-type]
                _numbers(ctx, m["size"], f"{fld}.size", 2, positive=True),  # type: ignore[arg-type]
                yaw,  # type: ignore[arg-type]
            )
        )
    default = top.get("default_object", objects[0].name)
    if default not in [o.name for o in objects]:
        raise ctx.fail(
            "default_object", f"{input_files.describe(default)} is not one of the objects {[o.name for o in objects]}"
        )
    return Scene(name, source, X_WB, tuple(obstacles), tuple(objects), tuple(regions), q_start, default, desc)


def scene_path(name_or_path: str | Path) -> Path:
    """The file of a built-in scene name, or the given path."""
    s = str(name_or_path)
    if s in BUILTIN_SCENES or (not s.endswith((".yaml", ".yml")) and (SCENES_DIR / f"{s}.yaml").is_file()):
        return SCENES_DIR / f"{s}.yaml"
    return Path(s)


def load_scene(name_or_path: str | Path = DEFAULT_SCENE) -> Scene:
    """Load a built-in scene by name (``table_pick``, ``shelf_pick``, ``cluttered_table``) or a YAML file."""
    try:
        p = scene_path(name_or_path)
        found = p.is_file()
    except OSError:  # e.g. a name too long for a file name
        found = False
    if not found:
        raise ScenarioError(
            f"{shown(str(name_or_path))}: (file): no such scene file and not a built-in scene "
            f"(built-in: {', '.join(BUILTIN_SCENES)})"
        )
    data = input_files.load_yaml_file(p, "scene file", error=ScenarioError, max_bytes=MAX_SCENE_BYTES)
    return parse_scene(data, str(p), p.parent)


def load_scene_text(text: str, source: str = "<string>") -> Scene:
    """Parse a scene from YAML text (for tests and inline scenarios)."""
    data = input_files.parse_yaml(text, source, "scene", error=ScenarioError)
    return parse_scene(data, source, None)


def sample_placement(
    scene: Scene, object_name: str, rng: np.random.Generator, region: str | None = None
) -> NDArray[np.float64]:
    """A random upright pose ``X_WO`` of an object standing in one of the scene's placement regions."""
    obj = scene.object(object_name)
    regs = [r for r in scene.regions if region is None or r.name == region]
    if not regs:
        raise ScenarioError(
            f"{scene.source}: placement_regions: none named {region!r}"
            if region
            else f"{scene.source}: placement_regions: the scene has none"
        )
    r = regs[int(rng.integers(len(regs)))]
    x = r.center[0] + (rng.random() - 0.5) * r.size[0]
    y = r.center[1] + (rng.random() - 0.5) * r.size[1]
    yaw = math.radians(r.yaw_deg[0] + rng.random() * (r.yaw_deg[1] - r.yaw_deg[0]))
    return pose((x, y, r.center[2] + shape_half_height(obj.shape)), (0.0, 0.0, yaw))

"""Scenes of the clear-the-table task: the bin, its place targets, and seeded scenes of several objects.

* :func:`find_bin` reads a scene's bin: an open box of obstacles, ``bin_floor`` (a box, its top the bin's
  floor, its footprint the inner area) and walls ``bin_wall_*`` standing around it (``urdf/scenes/table_bin.yaml``).
* :func:`in_bin` says whether an object's pose lies in the bin: its footprint inside the inner walls and its
  bottom on the floor (upright, within :data:`ON_FLOOR`).
* :func:`bin_targets` are the place poses tried for an object: a grid over the inner area, the object's
  footprint kept :data:`BIN_WALL_GAP` off the walls, clear of what is already in the bin, the emptiest first.
* :func:`generate_scene` puts ``n`` objects (boxes and cylinders of several sizes, some boxes lying on a long
  side) on a scene's supports (table tops ``*_top``, shelf boards ``*_bottom``) in reach of the arm, each apart
  from the obstacles and from the others, and each with :data:`MIN_FREE_GRASPS` grasps free among all of them at
  the start (:func:`free_grasps`, the test of :func:`~kejia_arm.planning.grasping.placement.some_grasp_free`
  counted: graspable alone was not enough, two objects 7 cm apart blocked each other's every grasp). Without
  a bin each object also gets a place target drawn the same way, free of every start and every other target.

A box "lying on its side" (``lying``, on by default: the first object) is the 4.5 x 3.5 x 6 cm box of the standing
ones laid flat on its 6 x 4.5 cm face (3.5 cm high): the pose estimator fits shapes that stand on their support (x,
y and yaw on the plane), and a box lying on a face is, to it and to the grasp planner, a box whose size is given in
that lying frame (z_O up). The fingers close across either of its sides with 1 cm to spare on the approach. Tried
and dropped: a 9 x 5 x 5 cm box (clamped across its 5 cm only) had no free grasp in 80 % of 30 random poses alone on
table_bin (this one: 37 %); the 5 x 4 x 7 cm box on a 7 x 4 side (5 cm high) was tipped onto its 4 cm face by the
arm's moves near it; on its 7 x 5 face it was clamped across 7 cm with 5 mm to spare and pushed away by the opened
fingers. A lying cylinder is not generated: the estimator has no model of a cylinder with a horizontal axis.

Frames: W world, O object. Lengths m, angles rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import InputError
from kejia_arm.planning.grasping.grasps import grasp_candidates
from kejia_arm.planning.grasping.placement import footprint_radius, some_grasp_free
from kejia_arm.planning.world.scene import (
    Box,
    Cylinder,
    GraspableObject,
    Obstacle,
    Scene,
    Shape,
    Sphere,
    invert,
    pose,
    shape_half_height,
)
from kejia_arm.system.kinematics.dh import DHParameters

#: m an object's bottom may stand off the bin's floor and still be on it
ON_FLOOR = 0.005
#: m kept between an object's footprint circle and the bin's inner walls for a place target
BIN_WALL_GAP = 0.012
#: m kept between the footprint circles of two objects in the bin (the opened fingers need room)
BIN_OBJECT_GAP = 0.01
#: m from axis 1 (in xy) where :func:`bin_targets` puts targets: where the set-downs reach
PLACE_REACH = (0.12, 0.28)
#: m at least between the spots :func:`bin_targets` returns
BIN_TARGET_SPREAD = 0.03
#: m between the grid points of :func:`bin_targets` (filled one after another with six objects drawn as the
#: generator draws them, a 2 cm grid held all six in 68 % of 200 sets, a 1 cm grid in 96 %)
BIN_GRID = 0.01
#: the radial band (m from joint 1's axis, in the mount's xy) where objects are drawn; each must still have
#: MIN_FREE_GRASPS there, so the band only has to hold the scenes' reach (with 0.13-0.27 m six objects found no
#: scene beside the bin for seeds 2-7 of table_bin; with this band seeds 3, 7 and 11 each found one)
REACH_BAND = (0.10, 0.32)
#: directions (rad about z_W from x_W, at the mount) objects are drawn in: where the head camera sees the
#: supports past the arm at its start pose (objects drawn further to the right, y < 0, were not seen)
VIEW_ANGLES = (math.radians(-40.0), math.radians(70.0))
#: m between generated objects' footprint circles, and between them and obstacles
GAP = 0.01
#: random draws per generated object before a try of :func:`generate_scene` gives up
DRAWS = 300
#: scenes :func:`generate_scene` draws at most, each from the start
SCENE_TRIES = 10
#: free grasps each generated object needs among the others (and at its target): with one or two, an estimate a
#: few mm or degrees off left none (out of reach, or blocked by a neighbour)
MIN_FREE_GRASPS = 4
#: fewest and most objects :func:`generate_scene` makes
COUNT_RANGE = (1, 6)
#: colours of generated objects (each far enough in chromaticity from the others and from the tables)
COLORS: tuple[tuple[float, float, float, float], ...] = (
    (0.85, 0.15, 0.15, 1.0),
    (0.15, 0.30, 0.85, 1.0),
    (0.15, 0.70, 0.20, 1.0),
    (0.90, 0.80, 0.10, 1.0),
    (0.80, 0.15, 0.75, 1.0),
    (0.10, 0.75, 0.80, 1.0),
)
COLOR_NAMES = ("red", "blue", "green", "yellow", "magenta", "cyan")
#: shapes drawn from: (kind, size or (radius, length), mass kg, lying)
SHAPES: tuple[tuple[str, tuple[float, ...], float, bool], ...] = (
    ("box", (0.04, 0.04, 0.08), 0.10, False),
    ("box", (0.045, 0.035, 0.06), 0.08, False),
    ("box", (0.05, 0.04, 0.07), 0.12, False),
    ("box", (0.06, 0.045, 0.035), 0.08, True),  # the 4.5 x 3.5 x 6 cm box lying on its 6 x 4.5 face
    ("cylinder", (0.025, 0.10), 0.15, False),
    ("cylinder", (0.02, 0.08), 0.10, False),
    ("cylinder", (0.03, 0.07), 0.14, False),
)


@dataclass(frozen=True)
class Bin:
    """A scene's bin: the inner area's pose ``X_WF`` (at the floor's top, z up), half sizes (m), wall height."""

    X_WF: NDArray[np.float64]
    half: tuple[float, float]
    wall_height: float

    @property
    def floor_z(self) -> float:
        return float(self.X_WF[2, 3])


def find_bin(scene: Scene) -> Bin | None:
    """The scene's bin (obstacles ``bin_floor`` and ``bin_wall_*``), or None."""
    floors = [o for o in scene.obstacles if o.name == "bin_floor"]
    shp = floors[0].shape if floors else None
    if not isinstance(shp, Box):
        return None
    f = floors[0]
    sx, sy, sz = shp.size
    X = np.asarray(f.X_WG, dtype=float).copy()
    X[:3, 3] = X[:3, 3] + X[:3, 2] * (sz / 2)
    walls = [o for o in scene.obstacles if o.name.startswith("bin_wall")]
    top = max((float(w.X_WG[2, 3]) + shape_half_height(w.shape) for w in walls), default=X[2, 3])
    return Bin(X, (sx / 2, sy / 2), top - float(X[2, 3]))


def _footprint_corners(obj: GraspableObject, X_WO: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points (k, 2) of the object's footprint outline in W (a box's corners, a cylinder's circle)."""
    if isinstance(obj.shape, Box):
        hx, hy = obj.shape.size[0] / 2, obj.shape.size[1] / 2
        c = np.array([[hx, hy], [hx, -hy], [-hx, hy], [-hx, -hy]])
    else:
        a = np.linspace(0, 2 * math.pi, 16, endpoint=False)
        c = obj.shape.radius * np.column_stack([np.cos(a), np.sin(a)])
    return c @ X_WO[:2, :2].T + X_WO[:2, 3]


def upright(X_WO: NDArray[np.float64], tol: float = math.radians(10.0)) -> bool:
    """Whether the object's z axis is within ``tol`` of the vertical."""
    return float(np.asarray(X_WO)[2, 2]) >= math.cos(tol)


def in_bin(b: Bin, obj: GraspableObject, X_WO: NDArray[np.float64]) -> tuple[bool, str]:
    """(whether ``obj`` at ``X_WO`` is in the bin, why not or where): upright, footprint inside the inner walls,
    bottom within :data:`ON_FLOOR` of the floor."""
    X = np.asarray(X_WO, dtype=float)
    if not upright(X):
        return False, f"not upright (tilted {math.degrees(math.acos(min(1.0, X[2, 2]))):.0f} deg)"
    F_inv = invert(b.X_WF)
    pts = _footprint_corners(obj, X)
    local = np.column_stack([pts, np.full(len(pts), b.floor_z), np.ones(len(pts))]) @ F_inv.T
    out = float(np.max(np.abs(local[:, :2]) - np.asarray(b.half)))
    bottom = float(X[2, 3]) - shape_half_height(obj.shape)
    if out > 0:
        return False, f"footprint {out * 1000:.1f} mm beyond the bin's inner walls"
    if abs(bottom - b.floor_z) > ON_FLOOR:
        return False, f"bottom {(bottom - b.floor_z) * 1000:.1f} mm off the bin's floor"
    return True, f"in the bin, {-out * 1000:.1f} mm inside the walls, bottom {(bottom - b.floor_z) * 1000:.1f} mm"


def bin_targets(
    b: Bin,
    obj: GraspableObject,
    occupied: list[tuple[NDArray[np.float64], float]],
    limit: int = 4,
    p_axis: NDArray[np.float64] | None = None,
) -> list[NDArray[np.float64]]:
    """Up to ``limit`` place poses (upright, the bin's yaw) of ``obj`` in the bin: grid points whose footprint circle
    keeps :data:`BIN_WALL_GAP` off the walls and :data:`BIN_OBJECT_GAP` off ``occupied`` (xy, radius), and, where
    ``p_axis`` (the arm's axis 1 in W, xy) is given, within :data:`PLACE_REACH` of it. The bin is filled from one
    end (its -y end in its own frame, then -x): the spots nearest that end first, so that what is left stays in
    one piece for the larger objects; the spots returned are :data:`BIN_TARGET_SPREAD` apart."""
    r = footprint_radius(obj.shape)
    ax, ay = b.half[0] - r - BIN_WALL_GAP, b.half[1] - r - BIN_WALL_GAP
    if ax < 0 or ay < 0:
        return []
    xs = np.arange(-ax, ax + 1e-9, BIN_GRID) if ax > 0 else np.zeros(1)
    ys = np.arange(-ay, ay + 1e-9, BIN_GRID) if ay > 0 else np.zeros(1)
    scored = []
    for x in xs:
        for y in ys:
            p = b.X_WF @ np.array([x, y, 0.0, 1.0])
            if p_axis is not None and not PLACE_REACH[0] <= float(np.linalg.norm(p[:2] - p_axis)) <= PLACE_REACH[1]:
                continue
            gaps = [float(np.linalg.norm(p[:2] - q)) - rq - r for q, rq in occupied]
            if gaps and min(gaps) < BIN_OBJECT_GAP:
                continue
            scored.append((float(y), float(x), p))
    scored.sort(key=lambda s: (round(s[0], 6), round(s[1], 6)))
    chosen: list[NDArray[np.float64]] = []
    for _y, _x, p in scored:  # spread over the bin: a spot whose set-down fails is not retried 2 cm away
        if len(chosen) < limit and all(float(np.linalg.norm(p[:2] - q[:2])) >= BIN_TARGET_SPREAD for q in chosen):
            chosen.append(p)
    out = []
    for p in chosen:
        X = b.X_WF.copy()
        X[:3, 3] = p[:3]
        X[2, 3] = b.floor_z + shape_half_height(obj.shape)
        out.append(X)
    return out


# ------------------------------------------------------------------ the generator
def _supports(scene: Scene) -> list[Obstacle]:
    """The scene's supports: table tops (``<table>_top`` beside ``<table>_leg0``) and shelf bottom boards
    (``<shelf>_bottom``), boxes all."""
    names = {o.name for o in scene.obstacles}
    return [
        o
        for o in scene.obstacles
        if isinstance(o.shape, Box)
        and ((o.name.endswith("_top") and f"{o.name[: -len('_top')]}_leg0" in names) or o.name.endswith("_bottom"))
    ]


def _clear_of_obstacle(xy: NDArray[np.float64], r: float, z_lo: float, z_hi: float, ob: Obstacle) -> bool:
    """Whether a footprint circle (``xy``, radius ``r`` + :data:`GAP`) between heights ``z_lo``..``z_hi`` misses
    the obstacle (a box by its oriented footprint, other shapes by their bounding circle)."""
    X = np.asarray(ob.X_WG, dtype=float)
    h = shape_half_height(ob.shape) if not isinstance(ob.shape, Sphere) else ob.shape.radius
    if X[2, 3] + h <= z_lo + 1e-4 or X[2, 3] - h >= z_hi:
        return True
    d = xy - X[:2, 3]
    if isinstance(ob.shape, Box):
        local = X[:2, :2].T @ d
        q = np.abs(local) - np.asarray(ob.shape.size[:2]) / 2
        dist = float(np.linalg.norm(np.maximum(q, 0.0))) + min(float(q.max()), 0.0)
    elif isinstance(ob.shape, Cylinder | Sphere):
        dist = float(np.linalg.norm(d)) - ob.shape.radius
    else:
        dist = float(np.linalg.norm(d)) - float(np.max(np.linalg.norm(ob.shape.vertices[:, :2], axis=1)))
    return dist > r + GAP


def _make_object(k: int, rng: np.random.Generator, lying_first: bool) -> GraspableObject:
    """Object ``k``'s shape, mass and colour (its pose is set by the draw)."""
    kinds = [s for s in SHAPES if s[3] == lying_first]  # the lying box only where asked for
    kind, dims, mass, lying = kinds[int(rng.integers(len(kinds)))]
    shape: Box | Cylinder = Box(dims) if kind == "box" else Cylinder(dims[0], dims[1])  # type: ignore[arg-type]
    suffix = "_lying" if lying else ""
    return GraspableObject(f"{COLOR_NAMES[k]}_{kind}{suffix}", shape, np.eye(4), mass, np.eye(4), COLORS[k], 0.8)


def _draw_pose(
    scene: Scene,
    shape: Shape,
    supports: list[Obstacle],
    taken: list[tuple[NDArray[np.float64], float]],
    rng: np.random.Generator,
    avoid: list[Obstacle],
) -> NDArray[np.float64] | None:
    """One random upright pose of ``shape`` on a support, in :data:`REACH_BAND`, clear of ``avoid`` and ``taken``."""
    r = footprint_radius(shape)
    half_h = shape_half_height(shape)
    p_B0 = np.asarray(scene.X_WB, dtype=float)[:2, 3]
    ob = supports[int(rng.integers(len(supports)))]
    X_S = np.asarray(ob.X_WG, dtype=float)
    sx, sy, sz = ob.shape.size  # type: ignore[union-attr]
    rho = math.sqrt(rng.uniform(REACH_BAND[0] ** 2, REACH_BAND[1] ** 2))  # uniform over the band's area
    phi = rng.uniform(*VIEW_ANGLES)
    xy = p_B0 + rho * np.array([math.cos(phi), math.sin(phi)])
    local = X_S[:2, :2].T @ (xy - X_S[:2, 3])
    if np.any(np.abs(local) > np.array([sx / 2, sy / 2]) - r):
        return None
    z0 = float(X_S[2, 3]) + sz / 2
    if any(float(np.linalg.norm(xy - q)) < r + rq + GAP for q, rq in taken):
        return None
    if not all(_clear_of_obstacle(xy, r, z0, z0 + 2 * half_h, o) for o in avoid if o is not ob):
        return None
    yaw = rng.uniform(-math.pi, math.pi)
    return pose((float(xy[0]), float(xy[1]), z0 + half_h), (0.0, 0.0, yaw))


def graspable_alone(scene: Scene, obj: GraspableObject, params: DHParameters) -> bool:
    """Whether ``obj`` alone in ``scene`` (its obstacles, no other object) has a grasp whose grasp and pre-grasp
    configurations are in limits and free of collision."""
    return graspable_among(scene, obj, (), params)


def graspable_among(
    scene: Scene,
    obj: GraspableObject,
    others: tuple[GraspableObject, ...],
    params: DHParameters,
    at_least: int = 1,
) -> bool:
    """Whether ``obj`` in ``scene``'s obstacles among ``others`` has ``at_least`` grasps whose grasp and pre-grasp
    configurations are in limits and free of collision."""
    among = replace(scene, objects=(*others, obj))
    cands = grasp_candidates(among, obj.name, params=params, q_ref=among.q_start)[0]
    if at_least <= 1:
        return bool(cands) and some_grasp_free(among, params, cands)
    return free_grasps(among, params, cands, at_least) >= at_least


def free_grasps(scene: Scene, params: DHParameters, cands: list[Any], stop_at: int) -> int:
    """How many of ``cands`` have their grasp and pre-grasp configurations free of collision (fingers open; at the
    grasp the fingers may touch the object), counted up to ``stop_at``."""
    from kejia_arm.planning.collision.collision_model import CollisionModel

    models: dict[float, CollisionModel] = {}
    n = 0
    for c in cands:
        cm = models.get(c.finger_open)
        if cm is None:
            cm = models[c.finger_open] = CollisionModel(scene, params, finger_position=c.finger_open)
        cm.allow_touch(None)
        if cm.in_collision(c.q_pre):
            continue
        cm.allow_touch(c.object_name)
        if not cm.in_collision(c.q_grasp):
            n += 1
            if n >= stop_at:
                break
    return n


def _draw_objects(
    scene: Scene,
    n: int,
    rng: np.random.Generator,
    params: DHParameters,
    supports: list[Obstacle],
    avoid: list[Obstacle],
    lying: bool,
    with_targets: bool,
) -> list[GraspableObject] | None:
    """One try of :func:`generate_scene`: the ``n`` objects, or None where one found no pose in :data:`DRAWS`."""
    taken: list[tuple[NDArray[np.float64], float]] = []
    objects: list[GraspableObject] = []
    for k in range(n):
        for _ in range(DRAWS):
            obj = _make_object(k, rng, lying and k == 0)
            X = _draw_pose(scene, obj.shape, supports, taken, rng, avoid)
            if X is None:
                continue
            obj = replace(obj, X_WO=X, X_WO_place=X)
            if not graspable_among(scene, obj, tuple(objects), params, MIN_FREE_GRASPS):
                continue
            if not all(  # none drawn before is blocked by it
                graspable_among(scene, o, tuple(p for p in (*objects, obj) if p is not o), params, MIN_FREE_GRASPS)
                for o in objects
            ):
                continue
            if with_targets:
                Xp = _draw_pose(
                    scene, obj.shape, supports, taken + [(X[:2, 3], footprint_radius(obj.shape))], rng, avoid
                )
                if Xp is None or not graspable_among(scene, replace(obj, X_WO=Xp), (), params, MIN_FREE_GRASPS):
                    continue
                obj = replace(obj, X_WO_place=Xp)
                taken.append((Xp[:2, 3], footprint_radius(obj.shape)))
            taken.append((X[:2, 3], footprint_radius(obj.shape)))
            objects.append(obj)
            break
        else:
            return None
    return objects


def order_exists(scene: Scene, params: DHParameters) -> bool:
    """Whether the objects of ``scene`` can be moved to their targets (``X_WO_place``) one at a time in some order,
    each, when its turn comes, with a free grasp at its start and one at its target among the others (those moved
    at their targets, the rest at their starts). A search over the sets of objects moved (at most 2^6)."""
    objs = list(scene.objects)
    dead: set[frozenset[int]] = set()

    def placed(moved: frozenset[int]) -> tuple[GraspableObject, ...]:
        return tuple(replace(o, X_WO=o.X_WO_place) if i in moved else o for i, o in enumerate(objs))

    def search(moved: frozenset[int]) -> bool:
        if len(moved) == len(objs):
            return True
        if moved in dead:
            return False
        now = placed(moved)
        for i in range(len(objs)):
            if i in moved:
                continue
            then = placed(moved | {i})
            if (
                graspable_among(scene, now[i], now[:i] + now[i + 1 :], params)
                and graspable_among(scene, then[i], then[:i] + then[i + 1 :], params)
                and search(moved | {i})
            ):
                return True
        dead.add(moved)
        return False

    return search(frozenset())


def generate_scene(
    scene: Scene, n: int, seed: int, params: DHParameters, *, lying: bool = True, targets: bool | None = None
) -> Scene:
    """``scene`` with its objects replaced by ``n`` generated ones (see the module docstring), drawn with ``seed``.

    ``targets``: give each object a place target on the supports (default: where the scene has no bin; in a bin
    scene the targets are the bin's, :func:`bin_targets`). ``lying``: the first object is a box lying on its side.
    Raises :class:`~kejia_arm.errors.InputError` where no try of :data:`SCENE_TRIES` fits them all."""
    if not COUNT_RANGE[0] <= n <= COUNT_RANGE[1]:
        raise InputError(f"the task's scenes hold {COUNT_RANGE[0]}..{COUNT_RANGE[1]} objects, got {n}")
    b = find_bin(scene)
    with_targets = b is None if targets is None else targets
    rng = np.random.default_rng(seed)
    supports = _supports(scene)
    if not supports:
        raise InputError(f"{scene.source}: the scene has no table top or shelf board to put objects on")
    avoid = list(scene.obstacles)
    objects: list[GraspableObject] | None = None
    for _ in range(SCENE_TRIES):  # a scene whose k-th object found no room is drawn again from the start
        objects = _draw_objects(scene, n, rng, params, supports, avoid, lying, with_targets)
        if objects is not None and (not with_targets or order_exists(replace(scene, objects=tuple(objects)), params)):
            break
        objects = None
    if objects is None:
        raise InputError(
            f"{scene.source}: no {n} objects fit in reach, clear of each other and graspable among each other "
            f"({SCENE_TRIES} scenes of {DRAWS} draws per object)"
        )
    return replace(
        scene,
        name=f"{scene.name}_seed{seed}",
        objects=tuple(objects),
        default_object=objects[0].name,
        description=f"{scene.name} with {n} generated objects (seed {seed})",
    )

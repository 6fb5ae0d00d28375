"""Obstacles the planner is not told about: a seeded generator of boxes, cylinders and a convex mesh
standing where they matter for a pick.

:func:`unmodelled_obstacles` draws ``count`` obstacles on the surface the object stands on, near the
object, near its place target, or near the straight line between the two (the transport passes over
it), each standing upright at a random yaw. A draw is refused and drawn again when an obstacle would
stand off the surface, closer than ``gap`` to the object's or the place target's footprint (room for
the fingers), or closer than ``spacing`` to a modelled obstacle or another drawn one (axis-aligned
bounds in the surface's plane for the object and its target, in 3-D for the rest: a shelf's board
above leaves room under it). A caller that can plan screens the set too: ``accept(obstacles)``
returning False (the pick is infeasible with them modelled) draws the whole set again. Every draw
comes from ``numpy.random.default_rng(seed)``: the same seed gives the same obstacles. :func:`grown` makes an
obstacle larger by a stated room on every side (a screen that asks the all-knowing plan to keep that room).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import InputError, ScenarioError
from kejia_arm.planning.world.scene import (
    Box,
    Cylinder,
    Mesh,
    Obstacle,
    Scene,
    Shape,
    grown_shape,
    load_mesh,
    pose,
    shape_half_height,
)

#: The mesh every set of three or more includes (a wedge shipped in ``urdf/meshes/``).
MESH_FILE = "meshes/wedge.obj"
#: The name of every drawn obstacle starts with this (then its index).
NAME_PREFIX = "unmodelled_"
#: Colour of the unmodelled obstacles in pictures and recordings.
COLOR = (0.35, 0.55, 0.35, 1.0)
#: Largest count drawn at once.
MAX_COUNT = 12


@dataclass(frozen=True)
class Surface:
    """The top face of a box obstacle: its centre and frame in W, and its half-extents (m)."""

    name: str
    X_WS: NDArray[np.float64]
    half: tuple[float, float]

    def contains(self, p_W: NDArray[np.float64], inset: float) -> bool:
        p = (p_W - self.X_WS[:3, 3]) @ self.X_WS[:3, :3]
        return abs(p[0]) <= self.half[0] - inset and abs(p[1]) <= self.half[1] - inset


def support_of(scene: Scene, object_name: str, tol: float = 0.005) -> Surface:
    """The level box-obstacle top the object stands on (its bottom within ``tol`` of the top, its
    centre over the top)."""
    obj = scene.object(object_name)
    bottom = float(obj.X_WO[2, 3]) - _half_height_in_w(obj.shape, obj.X_WO)
    for ob in scene.obstacles:
        if not isinstance(ob.shape, Box) or abs(ob.X_WG[2, 2]) < 1 - 1e-9:
            continue
        half = np.asarray(ob.shape.size) / 2
        X_WS = ob.X_WG @ pose([0.0, 0.0, half[2] if ob.X_WG[2, 2] > 0 else -half[2]])
        s = Surface(ob.name, X_WS, (float(half[0]), float(half[1])))
        if abs(float(X_WS[2, 3]) - bottom) <= tol and s.contains(obj.X_WO[:3, 3], 0.0):
            return s
    raise ScenarioError(f"{scene.source}: {object_name} stands on no level box obstacle: nowhere to put clutter")


def _half_height_in_w(shape: Shape, X: NDArray[np.float64]) -> float:
    """Half the shape's vertical extent in W for a pose X (exact for a box, a cylinder and a mesh)."""
    R = X[:3, :3]
    if isinstance(shape, Box):
        return float(np.abs(R[2]) @ (np.asarray(shape.size) / 2))
    if isinstance(shape, Cylinder):
        axis_z = abs(float(R[2, 2]))
        return axis_z * shape.length / 2 + math.sqrt(max(0.0, 1 - axis_z**2)) * shape.radius
    if isinstance(shape, Mesh):
        z = shape.vertices @ R[2]
        return float((z.max() - z.min()) / 2)
    return shape_half_height(shape)


Bounds = tuple[NDArray[np.float64], NDArray[np.float64]]


def _bounds(shape: Shape, X_WG: NDArray[np.float64], dims: int = 3) -> Bounds:
    """(lo, hi) of the shape's axis-aligned bounds in W (the first ``dims`` axes)."""
    R, t = X_WG[:dims, :3], X_WG[:dims, 3]
    if isinstance(shape, Box):
        ext = np.abs(R) @ (np.asarray(shape.size) / 2)
    elif isinstance(shape, Cylinder):
        # the axis's extent plus the end discs' (radius times the sine of the axis to each W axis)
        ext = np.abs(R[:, 2]) * shape.length / 2 + np.sqrt(np.maximum(0.0, 1 - R[:, 2] ** 2)) * shape.radius
    elif isinstance(shape, Mesh):
        p = shape.vertices @ R.T
        return t + p.min(axis=0), t + p.max(axis=0)
    else:
        ext = np.full(dims, shape.radius)
    return t - ext, t + ext


def _gap(a: Bounds, b: Bounds) -> float:
    """Distance between two axis-aligned boxes or rectangles (0 if they overlap)."""
    d = np.maximum(0.0, np.maximum(a[0] - b[1], b[0] - a[1]))
    return float(np.linalg.norm(d))


def _draw_shape(kind: str, rng: np.random.Generator, mesh: Mesh) -> Shape:
    if kind == "box":
        return Box((float(rng.uniform(0.03, 0.08)), float(rng.uniform(0.03, 0.08)), float(rng.uniform(0.05, 0.18))))
    if kind == "cylinder":
        return Cylinder(float(rng.uniform(0.02, 0.04)), float(rng.uniform(0.06, 0.18)))
    return mesh


def _anchors(scene: Scene, object_name: str) -> list[NDArray[np.float64]]:
    obj = scene.object(object_name)
    a, b = obj.X_WO[:2, 3], obj.X_WO_place[:2, 3]
    return [a, b, (a + b) / 2, a + 0.25 * (b - a), a + 0.75 * (b - a)]


def unmodelled_obstacles(
    scene: Scene,
    object_name: str,
    count: int,
    seed: int,
    *,
    gap: float = 0.03,
    spacing: float = 0.015,
    ring: tuple[float, float] = (0.04, 0.25),
    accept: Callable[[tuple[Obstacle, ...]], bool] | None = None,
    max_sets: int = 20,
    max_tries: int = 400,
) -> tuple[Obstacle, ...]:
    """``count`` obstacles (named ``unmodelled_0``, ...) for a pick of ``object_name`` in ``scene``
    (see the module docstring). ``ring``: the distance range (m) from an anchor (the object, the place
    target, or a point between them) at which an obstacle's centre is drawn. :class:`ScenarioError`
    when no set is found within ``max_sets`` sets of ``max_tries`` draws each."""
    if not (isinstance(count, int) and 0 <= count <= MAX_COUNT):
        raise InputError(f"unmodelled obstacle count must be an integer in [0, {MAX_COUNT}], got {count!r}")
    for name, v in (("gap", gap), ("spacing", spacing)):
        if not (math.isfinite(v) and 0.0 <= v <= 0.2):
            raise InputError(f"{name} {v!r} m is outside [0, 0.2]")
    if not (0.0 <= ring[0] < ring[1] <= 1.0):
        raise InputError(f"ring {ring!r} must be 0 <= inner < outer <= 1 m")
    if count == 0:
        return ()
    surface = support_of(scene, object_name)
    obj = scene.object(object_name)
    # the object and its place target: kept clear in the surface's plane, at any height (the gripper
    # comes down to them); modelled obstacles and drawn ones: in 3-D (a shelf's board above the
    # surface leaves room under it)
    keep_clear = [_bounds(obj.shape, obj.X_WO, 2), _bounds(obj.shape, obj.X_WO_place, 2)]
    modelled = [_bounds(o.shape, o.X_WG) for o in scene.obstacles if o.name != surface.name]
    modelled += [_bounds(o.shape, o.X_WO) for o in scene.objects if o.name != object_name]
    anchors = _anchors(scene, object_name)
    mesh = load_mesh(MESH_FILE)
    kinds = ["box", "cylinder", "mesh"]
    rng = np.random.default_rng(seed)
    for _ in range(max_sets):
        placed: list[Obstacle] = []
        rects: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
        for k in range(count):
            kind = kinds[k % 3] if count >= 3 else kinds[int(rng.integers(3))]
            avoid = modelled + rects
            ob = _draw_one(k, kind, rng, mesh, surface, anchors, ring, (gap, spacing), keep_clear, avoid, max_tries)
            if ob is None:
                break
            placed.append(ob)
            rects.append(_bounds(ob.shape, ob.X_WG))
        else:
            out = tuple(placed)
            if accept is None or accept(out):
                return out
    raise ScenarioError(
        f"{scene.source}: found no set of {count} unmodelled obstacles around {object_name} "
        f"within {max_sets} sets (seed {seed})"
    )


def _draw_one(
    k: int,
    kind: str,
    rng: np.random.Generator,
    mesh: Mesh,
    surface: Surface,
    anchors: Sequence[NDArray[np.float64]],
    ring: tuple[float, float],
    gaps: tuple[float, float],
    keep_clear: Sequence[Bounds],
    avoid: Sequence[Bounds],
    max_tries: int,
) -> Obstacle | None:
    for _ in range(max_tries):
        shape = _draw_shape(kind, rng, mesh)
        anchor = anchors[int(rng.integers(len(anchors)))]
        r = rng.uniform(*ring)
        a = rng.uniform(-math.pi, math.pi)
        yaw = rng.uniform(-math.pi, math.pi)
        z_top = float(surface.X_WS[2, 3])
        xy = anchor + r * np.array([math.cos(a), math.sin(a)])
        X = pose([xy[0], xy[1], 0.0], [0.0, 0.0, yaw])
        X[2, 3] = z_top + _half_height_in_w(shape, X)
        if isinstance(shape, Mesh):  # its frame's origin need not be its vertical centre
            z = shape.vertices @ X[2, :3]
            X[2, 3] = z_top - float(z.min())
        box = _bounds(shape, X)
        corners = [np.array([x, y, z_top]) for x in (box[0][0], box[1][0]) for y in (box[0][1], box[1][1])]
        if not all(surface.contains(c, 0.005) for c in corners):
            continue
        flat = (box[0][:2], box[1][:2])
        if any(_gap(flat, o) < gaps[0] for o in keep_clear) or any(_gap(box, o) < gaps[1] for o in avoid):
            continue
        return Obstacle(f"{NAME_PREFIX}{k}", shape, X, COLOR)
    return None


def grown(obstacle: Obstacle, room: float) -> Obstacle:
    """``obstacle`` grown by ``room`` (m) on every side, for a screen asking a plan to keep that room: a box's
    size and a cylinder's length by twice ``room`` and its radius by ``room`` (the grown shape holds every point
    within ``room`` of the old one; its faces stand ``room`` off, its corners and rims a little farther), a mesh
    replaced by the box of its vertices in its own frame grown by ``room`` (holds the mesh's offset, with more
    besides). ``room`` in [0, 0.05]; 0 returns the obstacle."""
    if not (math.isfinite(room) and 0.0 <= room <= 0.05):
        raise InputError(f"room {room!r} m is outside [0, 0.05]")
    if room == 0.0:
        return obstacle
    shape = obstacle.shape
    X = obstacle.X_WG
    if isinstance(shape, (Box, Cylinder)):
        new: Shape = grown_shape(shape, room)
    elif isinstance(shape, Mesh):
        lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
        new = Box(tuple(float(v) for v in (hi - lo + 2 * room)))  # type: ignore[arg-type]
        X = X @ pose(((lo + hi) / 2).tolist())
    else:
        raise InputError(f"{obstacle.name}: cannot grow a {type(shape).__name__}")
    return Obstacle(obstacle.name, new, X, obstacle.color)

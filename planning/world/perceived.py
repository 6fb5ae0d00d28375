"""A collision world built from depth images: for the obstacles that no scene file names.

:func:`build_perceived_world` turns the camera's depth views into a voxel grid over a workspace box
and a distance field over it, which the planner checks the arm's spheres against:

1. **Points**: each view's valid pixels back-projected into the world (``X_WC``: z optical axis,
   x right, y down; a pixel's centre at ``col + 0.5, row + 0.5`` as Drake renders it).
2. **Filters**: points within ``robot_margin`` of the robot's own collision geometry at the
   measured joint angles are removed (the self-filter), and so are the points within
   ``replace_margin`` of each *replaced* shape (the target's estimated shape, or a support plane
   the caller models exactly); those shapes go to the planner as modelled geometry instead.
   Every other point is kept, the support surface included unless it is replaced.
3. **Occupancy**: a voxel holding a kept point is *occupied*. A voxel is *seen free* when, in some
   view, its centre projects onto a pixel whose depth lies beyond it by more than ``depth_tol``
   plus the voxel's half-diagonal (the ray passed through it). Voxels inside the robot's or a
   replaced shape's geometry are free: that space is accounted for (with the margins, plus the
   voxel's half-diagonal); and a ray that ends on such a shape clears every voxel centre in front of
   the reading, with no tolerance (what lies behind it is the shape's). Every other voxel is
   *unseen*; with ``unseen_occupied`` (the default) it blocks like an occupied one. :func:`refine_unseen`
   parts the unseen voxels in sub-cells carved again (the box obstacles then block only those left unseen).
4. **Distance field**: the Euclidean distance of each voxel centre to the nearest blocking voxel
   centre (:func:`scipy.ndimage.distance_transform_edt`).

The query is conservative: the distance function to the blocking voxels' cubes is 1-Lipschitz, so
for a point ``c`` in the voxel of centre ``v``, ``dist(c) >= field(v) - |c - v| - h`` with ``h`` the
voxel's half-diagonal; a sphere is clear when that bound is at least its radius. A point outside the
grid is clear: the perceived world says nothing there (the modelled scene still may).

The depth readings (:class:`~kejia_arm.planning.world.depth_readings._Readings`, :func:`smooth_depth`) and the
unseen voxels' refinement (:func:`~kejia_arm.planning.world.unseen_refine.refine_unseen`) have modules of their own;
the names are imported here too.

Size: past the layout's 800 lines (about 850) by the exact column-wise distances and the accounted-space test's
blocks of voxels (the self-filter's point test is compiled, in ``_perceived.c``); the grid, its
filters, the carving, the distance field and the box decomposition work on the same arrays in one pass. The next
part to move out is the box decomposition (``obstacles``, ``_merge_runs``) into a module of its own.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError
from kejia_arm.planning.world import _perceived
from kejia_arm.planning.world.depth_readings import SMOOTH_GATE as SMOOTH_GATE
from kejia_arm.planning.world.depth_readings import _Readings
from kejia_arm.planning.world.depth_readings import smooth_depth as smooth_depth
from kejia_arm.planning.world.obstacle_blocks import BoxBlock, Obstacles, map_obstacles
from kejia_arm.planning.world.scene import (
    Box,
    Cylinder,
    Mesh,
    Obstacle,
    Scene,
    Shape,
    Sphere,
    grown_shape,
)
from kejia_arm.planning.world.unseen_refine import REFINE_MAX_RADIUS as REFINE_MAX_RADIUS
from kejia_arm.planning.world.unseen_refine import _carve_footprint as _carve_footprint
from kejia_arm.planning.world.unseen_refine import refine_unseen as refine_unseen

#: Largest grid built (voxels): 1.6 m x 1.6 m x 1.2 m at 1 cm.
MAX_VOXELS = 3_200_000
#: What a box cut to its points adds to the pixel spacing (m): :meth:`PerceivedWorld.obstacles`.
POINT_MARGIN_EXTRA = 0.001
#: The edge (in voxels) of the pieces an occupied block is cut in before their boxes are cut to their points
#: (:meth:`PerceivedWorld.obstacles`).
PIECE_SHARE = 0.5
#: Grids of voxels this size or smaller (m) are read at a quarter of a voxel's spacing (:func:`_stride`).
FINE_STRIDE_VOXEL = 0.01
#: Colour of the perceived obstacles in pictures and recordings.
PERCEIVED_COLOR = (0.9, 0.6, 0.1, 0.5)


def _all3(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``np.all(mask, axis=-1)`` of a mask whose last axis has 3 entries, as two ``&`` (numpy's reduction over so
    short an axis costs several times more)."""
    return mask[..., 0] & mask[..., 1] & mask[..., 2]


class PinholeCamera(Protocol):
    """What a view needs of its camera (``kejia_arm.planning.perception.point_cloud.Intrinsics``): the image
    size (px), the focal lengths and the principal point (px)."""

    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def fx(self) -> float: ...
    @property
    def fy(self) -> float: ...
    @property
    def cx(self) -> float: ...
    @property
    def cy(self) -> float: ...


@dataclass(frozen=True)
class DepthView:
    """One depth image (m along the optical axis; 0 or non-finite = no reading), its camera and ``X_WC``."""

    depth: NDArray[np.float64]
    camera: PinholeCamera
    X_WC: NDArray[np.float64]
    #: the robot's collision shapes and their poses in W when the view was taken ("" = the build's ``robot``)
    robot: tuple[tuple[Shape, NDArray[np.float64]], ...] = ()

    def __post_init__(self) -> None:
        z = np.asarray(self.depth, dtype=float)
        if z.ndim == 3:
            z = z[:, :, 0]
        if z.shape != (self.camera.height, self.camera.width):
            raise InputError(
                f"depth image is {z.shape[1]} x {z.shape[0]}, its camera {self.camera.width} x {self.camera.height}"
            )
        X = np.asarray(self.X_WC, dtype=float)
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise InputError("X_WC must be a finite 4x4 pose")
        object.__setattr__(self, "depth", z)
        object.__setattr__(self, "X_WC", X)

    def points(self, stride: int = 1) -> NDArray[np.float64]:
        """The valid pixels as points (n, 3) in the world; every ``stride``-th row and column."""
        z = self.depth[::stride, ::stride]
        rows, cols = np.nonzero(np.isfinite(z) & (z > 0))
        return self.pixel_points(rows * stride, cols * stride)

    def pixel_points(self, rows: NDArray[np.int64], cols: NDArray[np.int64]) -> NDArray[np.float64]:
        """The readings of pixels (rows, cols), which must be valid, as points (n, 3) in the world."""
        K = self.camera
        zz = self.depth[rows, cols]
        p_C = np.column_stack([(cols + 0.5 - K.cx) / K.fx * zz, (rows + 0.5 - K.cy) / K.fy * zz, zz])
        return p_C @ self.X_WC[:3, :3].T + self.X_WC[:3, 3]


@dataclass(frozen=True)
class GridSpec:
    """The workspace box (``lo``, ``hi``: corners in the world, m) and the voxel edge (m)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    voxel: float = 0.01

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lo, dtype=float), np.asarray(self.hi, dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise InputError("the grid's lo and hi must be finite 3-vectors (m)")
        if not (math.isfinite(self.voxel) and 0.002 <= self.voxel <= 0.2):
            raise InputError(f"voxel size {self.voxel!r} m is outside [0.002, 0.2]")
        if np.any(hi - lo < self.voxel):
            raise InputError("the grid's box must be at least one voxel along each axis")
        if int(np.prod(self.shape)) > MAX_VOXELS:
            raise InputError(f"the grid would have {int(np.prod(self.shape))} voxels (at most {MAX_VOXELS})")

    @functools.cached_property
    def shape(self) -> tuple[int, int, int]:
        n = np.ceil((np.asarray(self.hi) - np.asarray(self.lo)) / self.voxel - 1e-9).astype(int)
        return (int(n[0]), int(n[1]), int(n[2]))

    def aligned(self, lo: ArrayLike, hi: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The box ``lo``-``hi`` (W, m) grown to whole voxels of this grid and cut to it; None if nothing is left."""
        g0, v, n = np.asarray(self.lo, dtype=float), self.voxel, np.asarray(self.shape)
        a = np.clip(np.floor((np.asarray(lo, dtype=float) - g0) / v), 0, n)
        b = np.clip(np.ceil((np.asarray(hi, dtype=float) - g0) / v), 0, n)
        if np.any(b <= a):
            return None
        return g0 + a * v, g0 + b * v

    def centres(self) -> NDArray[np.float64]:
        """Every voxel centre (nx, ny, nz, 3) in the world."""
        axes = [self.lo[i] + self.voxel * (np.arange(n) + 0.5) for i, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def index(self, p: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """The voxel index (..., 3) of points p (..., 3), and whether it lies in the grid."""
        ijk = np.floor((p - np.asarray(self.lo)) / self.voxel).astype(np.int64)
        inside = _all3((ijk >= 0) & (ijk < np.asarray(self.shape)))
        return ijk, inside


def shape_distance(points: NDArray[np.float64], shape: Shape, X_WG: ArrayLike) -> NDArray[np.float64]:
    """Signed distance (m; negative inside) of points (n, 3) in W to a shape at pose ``X_WG``.

    Exact for a box, a cylinder and a sphere; a mesh by its vertices' bounding box (which contains
    its convex hull, so a point near the hull is never reported farther than it is)."""
    X = np.asarray(X_WG, dtype=float)
    p = (points - X[:3, 3]) @ X[:3, :3]
    # the norms and the largest component by columns: the same operations in the same order as
    # ``np.linalg.norm(., axis=1)`` and ``.max(axis=1)`` (x*x + y*y, then + z*z; tested bit for bit), several times
    # faster than numpy's reductions over an axis of two or three entries
    if isinstance(shape, Sphere):
        return np.sqrt(p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1] + p[:, 2] * p[:, 2]) - shape.radius
    if isinstance(shape, Cylinder):
        radial = np.sqrt(p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1]) - shape.radius
        axial = np.abs(p[:, 2]) - shape.length / 2
        outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
        return outside + np.minimum(np.maximum(radial, axial), 0.0)
    if isinstance(shape, Mesh):
        lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
        p = p - (lo + hi) / 2
        half = (hi - lo) / 2
    elif isinstance(shape, Box):
        half = np.asarray(shape.size, dtype=float) / 2
    else:
        raise InputError(f"unsupported shape {shape!r}")
    q = np.abs(p, out=p)  # in place: fewer large temporaries, the same numbers
    q -= half
    o = np.maximum(q, 0.0)
    o *= o
    d = o[:, 0] + o[:, 1]
    d += o[:, 2]
    np.sqrt(d, out=d)
    inner = np.maximum(q[:, 0], q[:, 1])
    np.maximum(inner, q[:, 2], out=inner)
    np.minimum(inner, 0.0, out=inner)
    d += inner
    return d


def _shape_rows(shapes: Sequence[Sequence[Any]], margin: float) -> NDArray[np.float64]:
    """The shapes - ``(shape, X_WG)``, or ``(shape, X_WG, own_margin)`` - as the compiled test's rows (see
    ``_perceived.near_any``): kind, R row major, t, dimensions, box centre offset, margin, reach."""
    rows = np.zeros((len(shapes), 21))
    for j, entry in enumerate(shapes):
        shape, X = entry[0], np.asarray(entry[1], dtype=float)
        m = float(entry[2]) if len(entry) > 2 else margin
        rows[j, 1:10] = X[:3, :3].ravel()
        rows[j, 10:13] = X[:3, 3]
        if isinstance(shape, Sphere):
            rows[j, 0], rows[j, 13], reach = 2, shape.radius, shape.radius
        elif isinstance(shape, Cylinder):
            rows[j, 0], rows[j, 13], rows[j, 14] = 1, shape.radius, shape.length / 2
            reach = math.hypot(shape.radius, shape.length / 2)
        elif isinstance(shape, Mesh):  # shape_distance takes a mesh by its vertices' box
            lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
            rows[j, 13:16], rows[j, 16:19] = (hi - lo) / 2, (lo + hi) / 2
            reach = float(np.linalg.norm((lo + hi) / 2) + np.linalg.norm((hi - lo) / 2))
        elif isinstance(shape, Box):
            rows[j, 13:16] = np.asarray(shape.size, dtype=float) / 2
            reach = float(np.linalg.norm(rows[j, 13:16]))
        else:
            raise InputError(f"unsupported shape {shape!r}")
        rows[j, 19] = m
        # the reach sphere only culls: widened so that no rounding culls a point within the margin
        rows[j, 20] = (reach + m) * (1.0 + 1e-9) + 1e-9
    return rows


def _near_any(points: NDArray[np.float64], shapes: Sequence[Sequence[Any]], margin: float) -> NDArray[np.bool_]:
    """Which points lie within ``margin`` of any of the shapes - ``(shape, X_WG)``, or ``(shape, X_WG,
    own_margin)`` for a shape with a margin of its own: :func:`shape_distance` at most the margin, compiled
    (``_perceived.near_any``: each point against each shape's reach sphere, then the exact distance)."""
    near = np.zeros(points.shape[0], dtype=bool)
    if not len(shapes) or not points.shape[0]:
        return near
    _perceived.near_any(np.ascontiguousarray(points, dtype=np.float64), _shape_rows(shapes, margin), near)
    return near


def _half_extent(shape: Shape, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The centre in W and the half extents along W's axes of a box holding every point at which
    :func:`shape_distance` is at most 0 (the shape; a mesh's vertex bounding box): grown by a margin m, the box
    grown by m holds every point within m."""
    R = X[:3, :3]
    if isinstance(shape, Sphere):
        return X[:3, 3], np.full(3, float(shape.radius))
    if isinstance(shape, Cylinder):
        a = R[:, 2]
        return X[:3, 3], np.abs(a) * (shape.length / 2) + shape.radius * np.sqrt(np.maximum(1.0 - a * a, 0.0))
    if isinstance(shape, Mesh):
        lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
        return X[:3, 3] + R @ ((lo + hi) / 2), np.abs(R) @ ((hi - lo) / 2)
    if isinstance(shape, Box):
        return X[:3, 3], np.abs(R) @ (np.asarray(shape.size, dtype=float) / 2)
    raise InputError(f"unsupported shape {shape!r}")


def _near_centres(
    grid: GridSpec, centres: NDArray[np.float64], shapes: Sequence[Sequence[Any]], margin: float
) -> NDArray[np.bool_]:
    """:func:`_near_any` of the grid's voxel centres (``centres``: :meth:`GridSpec.centres`, (nx, ny, nz, 3)), flat
    in their order: each shape tested (by :func:`_near_any`) only on the centres in the block of voxels round the
    box along W's axes that holds the shape grown by its margin (:func:`_half_extent`; one voxel more each way, so
    no rounding leaves a centre out), where a slab of x takes every y and z. The same test of the same centres: the
    same mask."""
    n = np.asarray(grid.shape)
    g0, v = np.asarray(grid.lo, dtype=float), grid.voxel
    near = np.zeros(grid.shape, dtype=bool)
    for entry in shapes:
        shape, X = entry[0], np.asarray(entry[1], dtype=float)
        m = float(entry[2]) if len(entry) > 2 else margin
        c, e = _half_extent(shape, X)
        e = e + m + 1e-9 * (1.0 + np.abs(c))
        a = np.clip(np.floor((c - e - g0) / v - 0.5).astype(np.int64) - 1, 0, n)
        b = np.clip(np.ceil((c + e - g0) / v - 0.5).astype(np.int64) + 2, 0, n)
        if np.any(b <= a):
            continue
        sl = (slice(a[0], b[0]), slice(a[1], b[1]), slice(a[2], b[2]))
        block = centres[sl]
        near[sl] |= _near_any(block.reshape(-1, 3), [(shape, X, m)], 0.0).reshape(block.shape[:3])
    return near.reshape(-1)


def _grown(shapes: Sequence[Sequence[Any]], default: float, extra: float) -> list[tuple[Any, Any, float]]:
    """The shapes with their margins (their own or ``default``) grown by ``extra``."""
    return [(e[0], e[1], (float(e[2]) if len(e) > 2 else default) + extra) for e in shapes]


@dataclass
class PerceivedWorld:
    """The grid, what each voxel is, the kept points, and the distance field (see the module docstring)."""

    grid: GridSpec
    occupied: NDArray[np.bool_]
    seen_free: NDArray[np.bool_]
    accounted: NDArray[np.bool_]
    unseen_occupied: bool
    points: NDArray[np.float64]
    removed_robot: int
    removed_replaced: int
    #: the index (into the build's views) of the view each kept point came from, (n,); None if not known
    point_view: NDArray[np.int64] | None = None
    #: finer worlds over boxes of this grid that were handed over to them (:meth:`hand_over`)
    fine: list[PerceivedWorld] = dc_field(default_factory=list)
    #: the spacing (m) of the pixels read round each kept point (stride x its depth / focal length), (n,); None = 0
    point_spacing: NDArray[np.float64] | None = None
    #: the unseen voxels parted in sub-cells (:func:`refine_unseen`): (split, which sub-cells stay unseen, a mask
    #: of the grid's shape times split); None = whole voxels
    unseen_cells: tuple[int, NDArray[np.bool_]] | None = None

    @property
    def field(self) -> NDArray[np.float64]:
        """The distance (m) of each voxel centre to the nearest blocking voxel centre (made at the first use)."""
        cached = self.__dict__.get("_field")
        if cached is None:
            from scipy.ndimage import distance_transform_edt

            blocked = self.blocked
            if not blocked.any():
                cached = np.full(self.grid.shape, np.inf)
            else:
                cached = distance_transform_edt(~blocked, sampling=self.grid.voxel)
            self.__dict__["_field"] = cached
        return cached

    @property
    def unseen(self) -> NDArray[np.bool_]:
        return ~(self.occupied | self.seen_free | self.accounted)

    @property
    def blocked(self) -> NDArray[np.bool_]:
        """The voxels a sphere must stay clear of: occupied ones, and unseen ones if they count as occupied."""
        return self.occupied | self.unseen if self.unseen_occupied else self.occupied.copy()

    @property
    def half_diagonal(self) -> float:
        return self.grid.voxel * math.sqrt(3.0) / 2.0

    def clearance(self, p: ArrayLike) -> NDArray[np.float64]:
        """A lower bound (m) on the distance of points p (..., 3) in W to the blocking voxels' cubes
        (``inf`` outside the grid; negative inside a blocking voxel)."""
        c = np.asarray(p, dtype=float)
        f, lo, top = self._lookup()
        u = (c - lo) / self.grid.voxel
        ijk = np.floor(u)
        inside = _all3((ijk >= 0) & (ijk <= top))
        i = np.minimum(np.maximum(ijk, 0), top).astype(np.int64)
        off = np.linalg.norm(u - ijk - 0.5, axis=-1) * self.grid.voxel
        d = f[i[..., 0], i[..., 1], i[..., 2]]
        return np.where(inside, np.where(d >= 0, d - off, d), np.inf)

    def spheres_clear(self, centres: ArrayLike, radii: ArrayLike) -> NDArray[np.bool_]:
        """For centres (N, S, 3) in W and radii (S,): True where every sphere of a row is clear."""
        C = np.asarray(centres, dtype=float)
        r = np.asarray(radii, dtype=float)
        return np.all(self.clearance(C) >= r, axis=-1)

    def _lookup(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
        """The field less the voxel's half-diagonal (-1 in a blocking voxel), the grid's corner and
        its shape less one, made once for the queries."""
        cached = self.__dict__.get("_lookup_cache")
        if cached is None:
            f = np.where(self.field > 0, self.field - self.half_diagonal, -1.0)
            cached = (f, np.asarray(self.grid.lo, dtype=float), np.asarray(self.grid.shape, dtype=np.int64) - 1)
            self.__dict__["_lookup_cache"] = cached
        return cached

    def hand_over(self, lo: ArrayLike, hi: ArrayLike) -> int:
        """Leave the voxels whose centres lie in the box ``lo``-``hi`` (W, m) to a finer world built over it: they
        become accounted here (neither occupied nor unseen). The box should be whole voxels of this grid
        (:meth:`GridSpec.aligned`), so that no voxel reaches out of it. Returns how many voxels were handed over."""
        c = self.grid.centres()
        inside = _all3((c >= np.asarray(lo, dtype=float)) & (c <= np.asarray(hi, dtype=float)))
        self.occupied &= ~inside
        self.seen_free &= ~inside
        self.accounted |= inside
        for key in ("_field", "_lookup_cache"):
            self.__dict__.pop(key, None)
        return int(inside.sum())

    def blocked_centres(self) -> NDArray[np.float64]:
        """The centres (n, 3) of the blocking voxels, for drawing."""
        i = np.argwhere(self.blocked)
        return np.asarray(self.grid.lo) + self.grid.voxel * (i + 0.5)

    def unseen_centres(self) -> NDArray[np.float64]:
        """The centres (n, 3) of the unseen voxels, the finer worlds' included."""
        i = np.argwhere(self.unseen)
        own = np.asarray(self.grid.lo) + self.grid.voxel * (i + 0.5)
        return np.concatenate([own, *[f.unseen_centres() for f in self.fine]])

    def unseen_at(self, p: ArrayLike) -> NDArray[np.bool_]:
        """Whether points p (..., 3) in W fall in an unseen voxel (of this grid, or of a finer one where it has one)."""
        c = np.asarray(p, dtype=float)
        ijk, inside = self.grid.index(c)
        ijk = np.minimum(np.maximum(ijk, 0), np.asarray(self.grid.shape) - 1)
        out = inside & self.unseen[ijk[..., 0], ijk[..., 1], ijk[..., 2]]
        for f in self.fine:
            out |= f.unseen_at(c)
        return out

    def occupied_at(self, p: ArrayLike) -> NDArray[np.bool_]:
        """Whether points p (..., 3) in W fall in an occupied voxel, of this grid or of a finer one."""
        c = np.asarray(p, dtype=float)
        ijk, inside = self.grid.index(c)
        ijk = np.minimum(np.maximum(ijk, 0), np.asarray(self.grid.shape) - 1)
        out = inside & self.occupied[ijk[..., 0], ijk[..., 1], ijk[..., 2]]
        for f in self.fine:
            out |= f.occupied_at(c)
        return out

    def boxes(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The blocking voxels as disjoint axis-aligned boxes of whole voxels: (lo, hi) index corners
        (n, 3) each, ``hi`` exclusive. Their union is exactly the blocking voxels (see :func:`voxel_boxes`)."""
        return voxel_boxes(self.blocked)

    def obstacles(
        self, prefix: str = "perceived", *, whole_cells: bool = False, point_margin: float | None = None,
        piece_share: float = PIECE_SHARE,
    ) -> Obstacles:
        """The blocking voxels as box obstacles of a scene (``{prefix}_0``, ...), for a planner that knows boxes.

        With ``whole_cells``, each box is a block of whole blocking voxels (:meth:`boxes`). Otherwise (the
        default) the occupied and the unseen voxels are decomposed apart (:func:`voxel_boxes`): an unseen block
        stays whole, and an occupied block is cut to the bounding box of the kept points it holds, grown by
        a margin and clipped to the block, so an obstacle's face is blocked from its outermost reading plus the
        margin, not from the voxel's far side. The margin (m) is ``point_margin`` if given, else the largest
        spacing of the pixels read round the block's points (:attr:`point_spacing`: a surface's edge may lie up
        to that beyond its last reading) plus :data:`POINT_MARGIN_EXTRA`; the readings' own noise scatters them
        to both sides of the surface, so their bounding box already holds the surface they sampled. With
        ``piece_share`` > 0 a block is cut in cubes ``piece_share`` voxels wide first (:meth:`_cut_to_points`;
        0: one box a block). Every kept point that lies in an occupied voxel is inside one of its block's boxes,
        with the margin round it (within the block)."""
        if whole_cells:
            lo, hi = self.boxes()
            return self._box_obstacles(prefix, *self._metric(lo, hi))
        if point_margin is not None and not (math.isfinite(point_margin) and 0.0 < point_margin <= 0.05):
            raise InputError(f"point_margin {point_margin!r} m is outside (0, 0.05]")
        olo, ohi = voxel_boxes(self.occupied)
        if not (math.isfinite(piece_share) and 0.0 <= piece_share <= 1.0):
            raise InputError(f"piece_share {piece_share!r} is outside [0, 1]")
        piece = piece_share * self.grid.voxel if piece_share > 0 else None
        out = Obstacles()
        if olo.shape[0]:
            out = self._box_obstacles(prefix, *self._cut_to_points(olo, ohi, point_margin, piece))
        if self.unseen_occupied:
            if self.unseen_cells is None:
                out += self._box_obstacles(f"{prefix}_unseen", *self._metric(*voxel_boxes(self.unseen)))
            else:
                split, sub = self.unseen_cells
                sub = sub & np.repeat(np.repeat(np.repeat(self.unseen, split, 0), split, 1), split, 2)
                ulo, uhi = voxel_boxes(sub)
                g0, v = np.asarray(self.grid.lo, dtype=float), self.grid.voxel / split
                out += self._box_obstacles(f"{prefix}_unseen", g0 + ulo * v, g0 + uhi * v)
        return out


    def _point_index(self) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """``grid.index`` of the kept points (made once; the build hands over the one it made)."""
        got = self.__dict__.get("_point_index_cache")
        if got is None or got[0] is not self.points:
            got = (self.points, *self.grid.index(self.points))
            self.__dict__["_point_index_cache"] = got
        return got[1], got[2]

    def _metric(self, lo: NDArray[np.int64], hi: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Index corners -> corners in W (m)."""
        g0 = np.asarray(self.grid.lo, dtype=float)
        return g0 + lo * self.grid.voxel, g0 + hi * self.grid.voxel

    def _cut_to_points(
        self, lo: NDArray[np.int64], hi: NDArray[np.int64], margin: float | None, piece: float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Occupied blocks (index corners) cut to the points they hold, grown by ``margin`` (None: each box's
        own, see :meth:`obstacles`) and clipped to the block; corners in W (m).

        With ``piece`` (m), a block's points are first parted into cubes of edge ``piece`` (on a lattice from the
        grid's corner), each cut to its own points and clipped to its cube grown by the margin (and to the block):
        a curved, turned or sloping face then gets a staircase of boxes that follows it, where one box over the
        block would stand out of it by up to the block's width at its corners. The pieces are merged again up each
        column, then along x the runs of equal height, wherever the merged box is no more than
        :data:`PIECE_MERGE` times the volume of the boxes it replaces."""
        label = np.full(self.grid.shape, -1, dtype=np.int64)
        for j, (a, b) in enumerate(zip(lo, hi, strict=True)):
            label[a[0] : b[0], a[1] : b[1], a[2] : b[2]] = j
        ijk, inside = self._point_index()
        i = ijk[inside]
        k = label[i[:, 0], i[:, 1], i[:, 2]]
        held = k >= 0
        pts, k = self.points[inside][held], k[held]
        spacing = self.point_spacing[inside][held] if self.point_spacing is not None else np.zeros(k.size)
        b_lo, b_hi = self._metric(lo, hi)
        # an occupied block holds at least one point (it is occupied because one fell in it)
        assert np.all(np.bincount(k, minlength=lo.shape[0]) > 0)
        if piece is None:
            key, col = k, np.zeros((k.size, 3), dtype=np.int64)
        else:
            col = np.floor((pts - np.asarray(self.grid.lo)) / piece).astype(np.int64)
            span = int(np.max(np.asarray(self.grid.shape)) * self.grid.voxel / piece) + 2
            key = ((k * span + col[:, 1]) * span + col[:, 0]) * span + col[:, 2]
        # the points sorted by key (stably: each key's first point first), then each key's run reduced at once
        order = np.argsort(key, kind="stable")
        ks = key[order]
        starts = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
        first = order[starts]
        n = starts.size
        p_lo = np.minimum.reduceat(pts[order], starts, axis=0)
        p_hi = np.maximum.reduceat(pts[order], starts, axis=0)
        if margin is None:
            m = np.maximum(np.maximum.reduceat(spacing[order], starts), 0.0)
            grow = (m + POINT_MARGIN_EXTRA)[:, None]
        else:
            grow = np.full((n, 1), margin)
        blk = k[first]
        c_lo, c_hi = b_lo[blk].copy(), b_hi[blk].copy()
        if piece is not None:
            g0 = np.asarray(self.grid.lo, dtype=float)
            cc = col[first]
            c_lo = np.maximum(c_lo, g0 + cc * piece - grow)
            c_hi = np.minimum(c_hi, g0 + (cc + 1) * piece + grow)
        out_lo, out_hi = np.maximum(p_lo - grow, c_lo), np.minimum(p_hi + grow, c_hi)
        if piece is None or n < 2:
            return out_lo, out_hi
        # sorted by block, column y, x, z: merge up each column, then along x the runs of equal z-extent
        cc = col[first]
        lo1, hi1, head, tail = _merge_runs(out_lo, out_hi, np.column_stack([blk, cc[:, 1], cc[:, 0]]), cc[:, 2])
        z0, z1 = cc[head, 2], cc[tail, 2]
        order = np.lexsort((cc[head, 0], z1, z0, cc[head, 1], blk[head]))
        groups = np.column_stack([blk[head], cc[head, 1], z0, z1])[order]
        lo2, hi2, _, _ = _merge_runs(lo1[order], hi1[order], groups, cc[head, 0][order])
        return lo2, hi2

    @staticmethod
    def _box_obstacles(prefix: str, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> Obstacles:
        return Obstacles(BoxBlock.from_corners(prefix, lo, hi, PERCEIVED_COLOR))

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = {
            "voxel": self.grid.voxel,
            "shape": list(self.grid.shape),
            "points": int(self.points.shape[0]),
            "occupied": int(self.occupied.sum()),
            "seen_free": int(self.seen_free.sum()),
            "unseen": int(self.unseen.sum()),
            "unseen_occupied": self.unseen_occupied,
            "removed_robot_points": self.removed_robot,
            "removed_replaced_points": self.removed_replaced,
        }
        if self.fine:
            out["fine"] = [{k: f.summary()[k] for k in ("voxel", "shape", "occupied", "unseen")} for f in self.fine]
        return out


def grown_perceived(scene: Scene, margin: float) -> Scene:
    """``scene`` with each perceived box obstacle (``perceived_*``, the support box ``perceived_support`` left as
    it is: the target stands on it) grown by ``margin`` (m) on every side: a plan free there keeps at least
    ``margin`` from everything the camera saw (and did not see)."""
    if not (math.isfinite(margin) and 0.0 <= margin <= 0.05):
        raise InputError(f"margin {margin!r} m is outside [0, 0.05]")

    def grow(o: Obstacle) -> Obstacle:
        if not o.name.startswith("perceived_") or o.name == "perceived_support" or not isinstance(o.shape, Box):
            return o
        return dataclasses.replace(o, shape=grown_shape(o.shape, margin))

    def grow_block(b: BoxBlock) -> BoxBlock:  # its boxes are named {prefix}_{k}, never the support's
        return b.grown(margin) if f"{b.prefix}_".startswith("perceived_") else b

    if isinstance(scene.obstacles, Obstacles):
        return dataclasses.replace(scene, obstacles=map_obstacles(scene.obstacles, grow, grow_block))
    return dataclasses.replace(scene, obstacles=tuple(grow(o) for o in scene.obstacles))


#: neighbouring piece boxes of a block (:meth:`PerceivedWorld._cut_to_points`) are merged where their merged box's
#: volume is at most this many times the volume of the boxes it replaces
PIECE_MERGE = 1.15


def _merge_runs(
    lo: NDArray[np.float64], hi: NDArray[np.float64], group: NDArray[np.int64], step: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Boxes (lo, hi (n, 3)) sorted by ``group`` (n, g) and then ``step`` (n,): each run of consecutive boxes of one
    group whose steps follow one another merged while the merged box is at most :data:`PIECE_MERGE` times the
    volume of the boxes it replaces. Returns the merged boxes and, for each, the index of its first and last box.

    The walk along a chain of boxes that follow one another is sequential (whether a box joins depends on what
    joined before it): compiled (``_perceived.merge_runs``), a volume ``(x1 - x0) * (y1 - y0) * (z1 - z0)``, the
    running sum of the parts' volumes added in the chain's order."""
    n = lo.shape[0]
    follows = np.zeros(n, dtype=bool)
    if n > 1:
        follows[1:] = (step[1:] == step[:-1] + 1) & np.all(group[1:] == group[:-1], axis=1)
    out_lo, out_hi = np.empty((n, 3)), np.empty((n, 3))
    head, tail = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    m = _perceived.merge_runs(np.ascontiguousarray(lo, dtype=np.float64), np.ascontiguousarray(hi, dtype=np.float64),
                              follows, float(PIECE_MERGE), out_lo, out_hi, head, tail)
    return out_lo[:m], out_hi[:m], head[:m], tail[:m]


def _runs(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Maximal runs of True along the last axis of a 2-D mask: (row, start, stop) each (n,)."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    d = np.diff(padded, axis=1)
    r0, c0 = np.nonzero(d == 1)
    r1, c1 = np.nonzero(d == -1)
    # both in row-major order: the k-th start and the k-th stop belong to the same run
    assert np.array_equal(r0, r1)
    return r0, c0, c1


def voxel_boxes(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """A decomposition of a 3-D boolean grid's True voxels into disjoint boxes: runs along x, then runs
    of equal x-runs merged along y, then equal xy-rectangles merged along z. Returns (lo, hi) index
    corners (n, 3), ``hi`` exclusive; the boxes cover exactly the True voxels."""
    nx, ny, nz = mask.shape
    # 1. runs along x for every (y, z) line
    lines = np.ascontiguousarray(mask.transpose(1, 2, 0)).reshape(ny * nz, nx)
    row, x0, x1 = _runs(lines)
    y, z = row // nz, row % nz
    # 2. merge along y: the same (z, x0, x1) on consecutive y. The runs sorted by (z, x0, x1, y), as one integer
    # key (each run has its own: a run is its y, z and x0), which one argsort orders as a lexsort of the four would
    order = np.argsort(((z * (nx + 1) + x0) * (nx + 1) + x1) * ny + y)
    y, z, x0, x1 = y[order], z[order], x0[order], x1[order]
    new = np.ones(y.size, dtype=bool)
    if y.size > 1:
        same = (z[1:] == z[:-1]) & (x0[1:] == x0[:-1]) & (x1[1:] == x1[:-1]) & (y[1:] == y[:-1] + 1)
        new[1:] = ~same
    gid = np.cumsum(new) - 1
    y0 = y[new]
    y1 = np.zeros(y0.size, dtype=np.int64)
    np.maximum.at(y1, gid, y + 1)
    z, x0, x1 = z[new], x0[new], x1[new]
    # 3. merge along z: the same (x0, x1, y0, y1) on consecutive z; sorted by (x0, x1, y0, y1, z) as one key (a
    # rectangle is its own: one z holds disjoint ones)
    order = np.argsort((((x0 * (nx + 1) + x1) * (ny + 1) + y0) * (ny + 1) + y1) * nz + z)
    z, x0, x1, y0, y1 = z[order], x0[order], x1[order], y0[order], y1[order]
    new = np.ones(z.size, dtype=bool)
    if z.size > 1:
        same = (x0[1:] == x0[:-1]) & (x1[1:] == x1[:-1]) & (y0[1:] == y0[:-1]) & (y1[1:] == y1[:-1])
        new[1:] = ~(same & (z[1:] == z[:-1] + 1))
    gid = np.cumsum(new) - 1
    z0 = z[new]
    z1 = np.zeros(z0.size, dtype=np.int64)
    np.maximum.at(z1, gid, z + 1)
    lo = np.column_stack([x0[new], y0[new], z0]).astype(np.int64)
    hi = np.column_stack([x1[new], y1[new], z1]).astype(np.int64)
    return lo, hi


def _window(view: DepthView, grid: GridSpec) -> tuple[tuple[int, int, int, int], float, float] | None:
    """Where a reading inside the grid's box can lie in ``view``: the pixel window (first row, last row, first
    column, last column) holding the box's image and the range of depths (m) of its corners, each widened (two
    pixels, 1 mm plus a millionth); None where a corner is not in front of the camera (the image of the box is then
    not the hull of its corners'). The box is the voxels' (``lo`` + shape x voxel, which may reach past ``hi``). A
    point inside the box projects inside the hull of the corners' images and lies between the nearest and the
    farthest corner's depth, so a pixel outside the window, or whose reading is outside that range, gives no point
    inside the grid."""
    K = view.camera
    lo = np.asarray(grid.lo, dtype=float)
    top = np.maximum(np.asarray(grid.hi, dtype=float), lo + np.asarray(grid.shape) * grid.voxel)
    corners = np.array(np.meshgrid(*zip(lo, top, strict=True), indexing="ij")).reshape(3, -1).T
    p = (corners - view.X_WC[:3, 3]) @ view.X_WC[:3, :3]
    z = p[:, 2]
    if np.any(z <= 1e-3):
        return None
    u, v = K.fx * p[:, 0] / z + K.cx, K.fy * p[:, 1] / z + K.cy
    c0, c1 = max(0, math.floor(u.min()) - 2), min(K.width - 1, math.ceil(u.max()) + 2)
    r0, r1 = max(0, math.floor(v.min()) - 2), min(K.height - 1, math.ceil(v.max()) + 2)
    if c1 < c0 or r1 < r0:
        return (0, -1, 0, -1), 0.0, 0.0
    slack = 1e-3 + 1e-6 * float(z.max())
    return (r0, r1, c0, c1), float(z.min()) - slack, float(z.max()) + slack


def _carve(
    view: DepthView, centres: NDArray[np.float64], tol: float, known: Sequence[Sequence[Any]] = (),
    readings: _Readings | None = None,
) -> NDArray[np.bool_]:
    """The voxel centres (m, 3) that ``view`` sees through: each projects onto a valid pixel whose depth
    is beyond it by more than ``tol``; or, where the pixel's reading lies on one of the ``known`` shapes
    (within its margin: the robot's or a replaced one's), beyond the centre at all (what lies behind is
    that shape's). The readings are tested against the shapes only for the centres within ``tol`` in front
    of them, the only ones the answer depends on. ``readings``: the view's depth as the build reads it
    (default: the view's own)."""
    rd = readings if readings is not None else _Readings(view, 0.0)
    K = view.camera
    R, t = view.X_WC[:3, :3], view.X_WC[:3, 3]
    p = (centres - t) @ R
    z = p[:, 2]
    free = np.zeros(centres.shape[0], dtype=bool)
    front = np.flatnonzero(z > 1e-6)
    zf = z[front]
    u = np.floor(K.fx * p[front, 0] / zf + K.cx).astype(np.int64)
    v = np.floor(K.fy * p[front, 1] / zf + K.cy).astype(np.int64)
    ok = (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)
    idx, u, v = front[ok], u[ok], v[ok]
    d = rd.depth_at(v, u)
    gap = np.where(rd.valid[v, u], d - z[idx], -np.inf)
    free[idx] = gap > tol
    close = np.flatnonzero((gap > 0) & (gap <= tol))
    if known and close.size:
        pix, inverse = np.unique(v[close] * K.width + u[close], return_inverse=True)
        on_known = _near_any(rd.pixel_points(pix // K.width, pix % K.width), known, 0.0)
        free[idx[close[on_known[inverse]]]] = True
    return free


def _stride(view: DepthView, grid: GridSpec, readings: _Readings | None = None) -> int:
    """Every how many pixels a view is read: the pixel spacing at the farthest reading inside the grid's
    reach (no farther than the grid's farthest corner) stays within half a voxel, so every obstacle a voxel
    wide still leaves points in its voxels; within a quarter of a voxel for the fine grids (at most
    :data:`FINE_STRIDE_VOXEL`), whose boxes are cut to their points with the spacing as margin. ``readings``:
    the view's depth as the build reads it (default: the view's own)."""
    corners = np.array(np.meshgrid(*zip(grid.lo, grid.hi, strict=True), indexing="ij")).reshape(3, -1).T
    reach = float(np.linalg.norm(corners - view.X_WC[:3, 3], axis=1).max())
    far = (readings if readings is not None else _Readings(view, 0.0)).farthest(reach)
    if far is None:
        return 1
    spacing = far / min(view.camera.fx, view.camera.fy)
    share = 0.25 if grid.voxel <= FINE_STRIDE_VOXEL else 0.5
    return max(1, int(share * grid.voxel / spacing))


def build_perceived_world(
    views: Sequence[DepthView],
    grid: GridSpec,
    *,
    robot: Sequence[tuple[Shape, ArrayLike]] = (),
    robot_margin: float = 0.02,
    replace: Sequence[tuple[Shape, ArrayLike] | tuple[Shape, ArrayLike, float]] = (),
    replace_margin: float = 0.01,
    depth_tol: float = 0.01,
    unseen_occupied: bool = True,
    smooth_gate: float = SMOOTH_GATE,
    outside_points: bool = True,
) -> PerceivedWorld:
    """The collision world that ``views`` show (see the module docstring for each step).

    ``robot``: the robot's collision shapes and their poses in W at the joint angles measured with
    the views; ``replace``: shapes (and poses, and optionally a margin of their own instead of
    ``replace_margin``) whose points are removed because the planner models them itself. Margins and
    ``depth_tol`` in m. ``smooth_gate`` (m; 0 = off): each view's depth is first smoothed
    (:func:`smooth_depth`) with that gate (only where it is read). ``outside_points``: keep the points that fall
    outside the grid too (they make no voxel); False keeps, filters and counts only those inside it, which leaves
    the voxels, and so the obstacles, as they are, and spares the readings outside the grid's image."""
    for name, v, hi in (("robot_margin", robot_margin, 0.2), ("replace_margin", replace_margin, 0.2)):
        if not (math.isfinite(v) and 0.0 <= v <= hi):
            raise InputError(f"{name} {v!r} m is outside [0, {hi}]")
    if not (math.isfinite(depth_tol) and 0.0 <= depth_tol <= 0.2):
        raise InputError(f"depth_tol {depth_tol!r} m is outside [0, 0.2]")
    if not views:
        raise InputError("a perceived world needs at least one depth view")
    if not (math.isfinite(smooth_gate) and 0.0 <= smooth_gate <= 0.05):
        raise InputError(f"smooth_gate {smooth_gate!r} m is outside [0, 0.05]")
    centres4 = grid.centres()
    centres = centres4.reshape(-1, 3)
    h = grid.voxel * math.sqrt(3.0) / 2.0
    seen = np.zeros(centres.shape[0], dtype=bool)
    kept, n_self, n_rep = [], 0, 0
    spacing: list[NDArray[np.float64]] = []
    poses: dict[int, Sequence[Any]] = {}
    for view in views:
        rd = _Readings.of(view, smooth_gate)
        robot_v: Sequence[Any] = view.robot or robot
        poses.setdefault(id(robot_v), robot_v)
        stride = _stride(view, grid, rd)
        window = None if outside_points else _window(view, grid)
        rows, cols, zz = rd.lattice(stride, None if window is None else window[0])
        if window is not None:
            near = (zz >= window[1]) & (zz <= window[2])
            rows, cols, zz = rows[near], cols[near], zz[near]
        pts = rd.pixel_points(rows, cols, zz)
        if not outside_points:
            pts = pts[grid.index(pts)[1]]
        # a point's depth along the optical axis, times the stride over the focal length: the spacing round it
        step = ((pts - view.X_WC[:3, 3]) @ view.X_WC[:3, 2]) * (stride / min(view.camera.fx, view.camera.fy))
        self_near = _near_any(pts, robot_v, robot_margin)
        pts, step = pts[~self_near], step[~self_near]
        rep_near = _near_any(pts, replace, replace_margin)
        kept.append(pts[~rep_near])
        spacing.append(step[~rep_near])
        n_self, n_rep = n_self + int(self_near.sum()), n_rep + int(rep_near.sum())
        known = [*_grown(robot_v, robot_margin, 0.0), *_grown(replace, replace_margin, 0.0)]
        seen |= _carve(view, centres, depth_tol + h, known, rd)
    pts = np.concatenate(kept)
    shape3 = grid.shape
    occupied = np.zeros(shape3, dtype=bool)
    ijk, inside = grid.index(pts)
    index = (pts, ijk, inside)
    i = ijk[inside]
    occupied[i[:, 0], i[:, 1], i[:, 2]] = True
    # the voxels at the robot's (at every view's pose: it stood there, so nothing else does) and the replaced
    # shapes' surfaces, which their own readings cannot clear
    accounted = _near_centres(grid, centres4, _grown(replace, replace_margin, h), 0.0)
    for robot_v in poses.values():
        accounted |= _near_centres(grid, centres4, _grown(robot_v, robot_margin, h), 0.0)
    world = PerceivedWorld(
        grid,
        occupied,
        seen.reshape(shape3) & ~occupied,
        accounted.reshape(shape3) & ~occupied,
        unseen_occupied,
        pts,
        n_self,
        n_rep,
        np.concatenate([np.full(len(k), i, dtype=np.int64) for i, k in enumerate(kept)]),
        point_spacing=np.concatenate(spacing),
    )
    world.__dict__["_point_index_cache"] = index
    return world

"""The pose of a known object from one RGB-D view: support plane, segmentation, shape fit.

:func:`estimate_object_pose` takes the world-frame cloud of one camera
(:func:`~kejia_arm.planning.perception.point_cloud.depth_to_cloud`) and the object's model
(its shape - a box or a cylinder of known size - and its colour) and returns a
:class:`PoseEstimate`:

1. **Recognition by colour.** Points whose chromaticity ``rgb / (r + g + b)`` lies within
   ``COLOR_TOLERANCE`` of the model colour's are candidates; the largest Euclidean cluster
   of them (neighbours within ``CLUSTER_RADIUS``) seeds the search. None, or fewer than
   ``min_points``: ``NOT_SEEN`` (occluded, outside the view, or out of the depth range).
2. **Support plane.** Among the cloud's points around the seed and between one object
   height below its lowest point and just above it, a RANSAC fit of near-horizontal planes
   (normal within ``PLANE_MAX_TILT`` of world z; inliers within ``PLANE_THRESHOLD``; the
   hypotheses scored on an evenly strided subset of the points), refined by a least-squares
   (SVD) fit to its inliers among all. None: ``NO_SUPPORT``.
3. **Segmentation.** The points above the plane (by more than ``PLANE_THRESHOLD``) near the
   seed are clustered (neighbours within ``CLUSTER_RADIUS``, connected components of the
   neighbour graph); the cluster that holds most of the colour-matched points is the object;
   its colour-matched points are the object's cloud (a touching obstacle is cut off).
4. **Shape fit.** The object stands on the plane (its z axis along the plane normal, its
   base on the plane, as every scene and random placement has it): the unknowns are its
   position on the plane and, for a box, its yaw. They minimise the robust (soft-L1,
   scale 2 mm) sum of the points' signed distances to the model's *surface*, from several
   starts (yaws over one symmetry period; the centre a half-width behind the visible points'
   centroid, seen from the camera), all solved at once by a batched Levenberg-Marquardt
   (:mod:`~kejia_arm.planning.perception.robust_fit`): the starts on a subset of 300 points
   and 600 rays, the best two refined on all.
   A second set of residuals keeps the model out of the space the camera saw through: for
   every point seen within ``FREE_SPACE_MARGIN`` of the object (the support around it, the
   object itself, anything else), the length of its camera ray that runs inside the model
   before reaching it. Fitting the surface, not the points' centroid, keeps a partial view
   (one, two or three faces) from pulling the centre toward the camera; the free-space
   term pins the faces the camera cannot see, as far as the view allows (the silhouette).
   A box's yaw is returned in its symmetry period (180 deg; 90 deg for a square cross-section);
   a cylinder's yaw is undefined and returned as 0.
   A fit whose inlier fraction (points within 5 mm of the surface) is below 70 %: ``FIT_FAILED``.

The colour image must be registered to the depth image (the simulated camera renders both
from one camera core; a Kinect's driver registers them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.planning.perception.point_cloud import PointCloud, radius_clusters
from kejia_arm.planning.perception.robust_fit import soft_l1_levenberg_marquardt
from kejia_arm.planning.world.scene import Box, Cylinder

COLOR_TOLERANCE = 0.08  # chromaticity distance
CLUSTER_RADIUS = 0.008  # m
PLANE_THRESHOLD = 0.006  # m
PLANE_MAX_TILT = math.radians(10.0)
RANSAC_ITERATIONS = 200
RANSAC_SCORE_POINTS = 3000  # points a plane hypothesis is scored on
FIT_SCALE = 0.002  # m, soft-L1 scale of the surface fit
INLIER_DISTANCE = 0.005  # m
MIN_INLIER_FRACTION = 0.7
SEARCH_MARGIN = 0.15  # m around the object's bounding circle where the plane is fitted
FREE_SPACE_MARGIN = 0.05  # m around it whose camera rays the model must not block
#: m of a ray that may run inside the model before its point: a noisy point on a visible face
#: lies behind it half the time, and a one-sided penalty would push the model away from the camera
FREE_SPACE_TOLERANCE = 0.008
MAX_FREE_SPACE_POINTS = 4000
REFINED_STARTS = 2  # the best starts on the coarse subsets refined on all points


class PerceptionStatus(StrEnum):
    OK = "ok"
    NOT_SEEN = "not_seen"  # no (or too few) points of the object's colour
    NO_SUPPORT = "no_support"  # no horizontal support plane under the object
    FIT_FAILED = "fit_failed"  # the shape does not fit the segmented points


@dataclass
class PoseEstimate:
    """The result of :func:`estimate_object_pose`. Lengths in m, angles in rad."""

    status: PerceptionStatus
    message: str
    X_WO: NDArray[np.float64] | None = None
    n_points: int = 0
    inlier_fraction: float = math.nan
    residual_rms: float = math.nan
    plane: NDArray[np.float64] | None = None  # (a, b, c, d): a x + b y + c z + d = 0, unit normal up
    yaw_period: float = 2 * math.pi
    object_points: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    plane_points: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    object_pixels: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64), repr=False)

    @property
    def ok(self) -> bool:
        return self.status == PerceptionStatus.OK


# ------------------------------------------------------------------ geometry helpers
def chromaticity(rgb: ArrayLike) -> NDArray[np.float64]:
    c = np.asarray(rgb, dtype=float)[..., :3]
    return c / np.maximum(c.sum(axis=-1, keepdims=True), 1e-9)


def clusters(points: NDArray[np.float64], radius: float) -> NDArray[np.int64]:
    """Connected components of the graph joining points closer than ``radius``: a label per point
    (:func:`~kejia_arm.planning.perception.point_cloud.radius_clusters`)."""
    return radius_clusters(points, radius)


def fit_plane_lsq(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Least-squares plane (a, b, c, d) through ``points`` (SVD of the centred points), normal with c >= 0."""
    c = points.mean(axis=0)
    n = np.linalg.svd(points - c, full_matrices=False)[2][-1]
    if n[2] < 0:
        n = -n
    return np.r_[n, -n @ c]


def ransac_horizontal_plane(
    points: NDArray[np.float64], rng: np.random.Generator, threshold: float, max_tilt: float, iterations: int
) -> tuple[NDArray[np.float64] | None, NDArray[np.bool_]]:
    """RANSAC of planes whose normal is within ``max_tilt`` of world z; (plane, inliers) of the best, refined."""
    n = len(points)
    best, best_in = None, np.zeros(n, dtype=bool)
    if n < 3:
        return None, best_in
    cos_max = math.cos(max_tilt)
    # the samples drawn one by one (the random stream of a sample-at-a-time RANSAC), scored all at once
    tri = points[np.array([rng.choice(n, 3, replace=False) for _ in range(iterations)])]  # (iterations, 3, 3)
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(nrm, axis=1)
    ok = ln >= 1e-12
    nrm[ok] /= ln[ok, None]
    ok &= np.abs(nrm[:, 2]) >= cos_max
    # the hypotheses are scored on an evenly strided subset (at most RANSAC_SCORE_POINTS): the count of a
    # plane's inliers among them estimates its count among all to ~2 % (binomial); the best is refit on all
    sub = points[:: max(1, -(-n // RANSAC_SCORE_POINTS))]
    counts = np.full(iterations, -1)
    for k in range(0, iterations, 50):  # (len(sub), 50) distances at a time
        sl = slice(k, k + 50)
        dist = sub @ nrm[sl].T - np.einsum("ij,ij->i", tri[sl, 0], nrm[sl])
        counts[sl] = np.where(ok[sl], np.count_nonzero(np.abs(dist) < threshold, axis=0), -1)
    if counts.max() > 0:  # the first of the best, as a loop keeping strict improvements finds it
        k = int(np.argmax(counts))
        best = nrm[k]
        best_in = np.abs((points - tri[k, 0]) @ best) < threshold
    if best is None or best_in.sum() < 3:
        return None, best_in
    plane = fit_plane_lsq(points[best_in])
    inl = np.abs(points @ plane[:3] + plane[3]) < threshold
    return fit_plane_lsq(points[inl]), inl


def box_signed_distance(p_O: NDArray[np.float64], half: NDArray[np.float64]) -> NDArray[np.float64]:
    """Signed distance (m, negative inside) of points in the box frame to the box surface."""
    q = np.abs(p_O) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def cylinder_signed_distance(p_O: NDArray[np.float64], radius: float, half_length: float) -> NDArray[np.float64]:
    """Signed distance (m, negative inside) of points in the cylinder frame (axis z) to its surface."""
    q = np.column_stack([np.hypot(p_O[:, 0], p_O[:, 1]) - radius, np.abs(p_O[:, 2]) - half_length])
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _clip_slab(o: NDArray[np.float64], d: NDArray[np.float64], lo: float, hi: float) -> tuple[Any, Any]:
    """Parameter interval (t0, t1) of the rays o + t d inside lo <= coordinate <= hi."""
    d = np.where(np.abs(d) < 1e-12, 1e-12, d)
    ta, tb = (lo - o) / d, (hi - o) / d
    return np.minimum(ta, tb), np.maximum(ta, tb)


def box_ray_penetration(
    o: NDArray[np.float64], d: NDArray[np.float64], half: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Length (m) of each segment o -> o + d (box frame) that lies inside the box.

    A camera ray that reached an observed point after passing through the model means
    the model stands where the camera saw free space."""
    t0 = np.zeros(len(o))
    t1 = np.ones(len(o))
    for k in range(3):
        a, b = _clip_slab(o[:, k], d[:, k], -half[k], half[k])
        t0, t1 = np.maximum(t0, a), np.minimum(t1, b)
    return np.maximum(t1 - t0, 0.0) * np.linalg.norm(d, axis=1)


def cylinder_ray_penetration(
    o: NDArray[np.float64], d: NDArray[np.float64], radius: float, half_length: float
) -> NDArray[np.float64]:
    """Length (m) of each segment o -> o + d (cylinder frame, axis z) inside the cylinder."""
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - radius**2
    disc = b**2 - 4 * a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    a = np.maximum(a, 1e-18)
    r0, r1 = (-b - root) / (2 * a), (-b + root) / (2 * a)
    z0, z1 = _clip_slab(o[:, 2], d[:, 2], -half_length, half_length)
    t0 = np.maximum(np.maximum(r0, z0), 0.0)
    t1 = np.minimum(np.minimum(r1, z1), 1.0)
    return np.where(disc > 0, np.maximum(t1 - t0, 0.0), 0.0) * np.linalg.norm(d, axis=1)


def _plane_frame(plane: NDArray[np.float64]) -> NDArray[np.float64]:
    """A frame P on the plane: z the normal, x world x projected on the plane, origin under world (0, 0)."""
    n = plane[:3] / np.linalg.norm(plane[:3])
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, y, n])
    X[:3, 3] = [0.0, 0.0, -plane[3] / n[2]]
    return X


def _pose_on_plane(X_WP: NDArray[np.float64], x: float, y: float, yaw: float, half_h: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    X_PO = np.eye(4)
    X_PO[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    X_PO[:3, 3] = [x, y, half_h]
    return X_WP @ X_PO


def yaw_period(shape: Box | Cylinder) -> float:
    """The period (rad) of the shape's symmetry about its z axis (2 pi = none used)."""
    if isinstance(shape, Cylinder):
        return 2 * math.pi
    sx, sy = shape.size[0], shape.size[1]
    return math.pi / 2 if abs(sx - sy) < 1e-9 else math.pi


def wrap_yaw(yaw: float, period: float) -> float:
    """``yaw`` in (-period/2, period/2]."""
    return float(-((-yaw + period / 2) % period) + period / 2)


def yaw_error(yaw_a: float, yaw_b: float, period: float) -> float:
    """|yaw_a - yaw_b| (rad) modulo the symmetry period."""
    return abs(wrap_yaw(yaw_a - yaw_b, period))


# ------------------------------------------------------------------ the estimator's steps
@dataclass(frozen=True)
class _Seed:
    """The largest patch of the object's colour: its point indices, horizontal centre, lowest z."""

    idx: NDArray[np.int64]
    c_xy: NDArray[np.float64]
    z_low: float


def _find_seed(P: NDArray[np.float64], match: NDArray[np.bool_], min_points: int) -> _Seed | PoseEstimate:
    """Step 1: the largest cluster of colour-matched points, or ``NOT_SEEN``."""
    idx = np.nonzero(match)[0]
    if len(idx) < min_points:
        return PoseEstimate(
            PerceptionStatus.NOT_SEEN,
            f"{len(idx)} points of the object's colour in view (needs {min_points}): occluded, outside the view "
            "or out of the depth range",
            n_points=len(idx),
        )
    lab = clusters(P[idx], CLUSTER_RADIUS)
    seed_idx = idx[lab == np.bincount(lab).argmax()]
    if len(seed_idx) < min_points:
        return PoseEstimate(
            PerceptionStatus.NOT_SEEN,
            f"the largest patch of the object's colour has {len(seed_idx)} points (needs {min_points}): "
            "occluded or cut by the image border",
            n_points=len(seed_idx),
        )
    return _Seed(seed_idx, P[seed_idx, :2].mean(axis=0), float(P[seed_idx, 2].min()))


def _find_support(
    P: NDArray[np.float64],
    match: NDArray[np.bool_],
    near: NDArray[np.bool_],
    seed: _Seed,
    height: float,
    rng: np.random.Generator,
    min_points: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | PoseEstimate:
    """Step 2: (plane, its inlier points) fitted to the points in the height band under the
    seed, or ``NO_SUPPORT``."""
    band = near & (P[:, 2] > seed.z_low - height - 0.02) & (P[:, 2] < seed.z_low + 0.01) & ~match
    cand = np.nonzero(band)[0]
    plane, inl = ransac_horizontal_plane(P[cand], rng, PLANE_THRESHOLD, PLANE_MAX_TILT, RANSAC_ITERATIONS)
    if plane is None or inl.sum() < min_points:
        return PoseEstimate(
            PerceptionStatus.NO_SUPPORT,
            f"no horizontal support plane seen under the object ({int(inl.sum())} plane points near it)",
            n_points=len(seed.idx),
        )
    return plane, P[cand[inl]]


def _segment(
    P: NDArray[np.float64],
    match: NDArray[np.bool_],
    near: NDArray[np.bool_],
    plane: NDArray[np.float64],
    height: float,
    min_points: int,
) -> NDArray[np.int64] | PoseEstimate:
    """Step 3: the indices of the object's points (the colour-matched points of the cluster above
    the plane that holds most of them), or ``NOT_SEEN``."""
    dist = P @ plane[:3] + plane[3]
    above = np.nonzero(near & (dist > PLANE_THRESHOLD) & (dist < height + 0.05))[0]
    lab = clusters(P[above], CLUSTER_RADIUS)
    counts = np.bincount(lab, weights=match[above].astype(float))
    obj_idx: NDArray[np.int64] = above[(lab == counts.argmax()) & match[above]]
    if len(obj_idx) < min_points:
        return PoseEstimate(
            PerceptionStatus.NOT_SEEN,
            f"{len(obj_idx)} points of the object above its support (needs {min_points}): occluded",
            n_points=len(obj_idx),
            plane=plane,
        )
    return obj_idx


class _ShapeFit:
    """Step 4's problem in the plane frame P: a shape standing on the plane at (x, y) (and yaw,
    for a box), the object's points ``p_all`` and the camera rays ``d_all`` (from ``cam_P``) to the
    points seen around the object. The residuals use ``p`` and ``d``: all of them, or the subsets
    ``coarse`` (point rows, ray rows) on which the starts are compared. Every function of the
    parameters takes a batch of them, (S, k), and returns a row per parameter vector."""

    back: float  #: how far behind the visible points' centroid the starts put the centre (m)
    yaws: list[float]  #: the starts' yaws

    def __init__(
        self,
        half_h: float,
        cam_P: NDArray[np.float64],
        p_all: NDArray[np.float64],
        d_all: NDArray[np.float64],
        coarse: tuple[NDArray[np.int64], NDArray[np.int64]],
    ) -> None:
        self.half_h, self.cam_P, self.p_all, self.d_all, self.coarse = half_h, cam_P, p_all, d_all, coarse
        self.use_all()

    def use_coarse(self) -> None:
        self.p, self.d = self.p_all[self.coarse[0]], self.d_all[self.coarse[1]]
        self.d_len = np.linalg.norm(self.d, axis=1)  # a turn of the model's frame keeps the rays' lengths

    def use_all(self) -> None:
        self.p, self.d = self.p_all, self.d_all
        self.d_len = np.linalg.norm(self.d, axis=1)

    def start(self, xy: NDArray[np.float64], yaw0: float) -> NDArray[np.float64]:
        """The parameters of a start with the centre at ``xy`` (and yaw ``yaw0``, for a box)."""
        raise NotImplementedError

    def sd(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        """(S, n): signed distances of the points to the model's surface."""
        raise NotImplementedError

    def blocked(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        """(S, m): length of each camera ray inside the model."""
        raise NotImplementedError

    def residuals(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.concatenate([self.sd(params), np.maximum(self.blocked(params) - FREE_SPACE_TOLERANCE, 0.0)], axis=1)


def _slab(o: Any, d: Any, half: float) -> tuple[Any, Any]:
    """(t_in, t_out) of the rays o + t d (arrays of one coordinate, broadcast) inside |coordinate| <= half."""
    d = np.where(np.abs(d) < 1e-12, 1e-12, d)
    ta, tb = (-half - o) / d, (half - o) / d
    return np.minimum(ta, tb), np.maximum(ta, tb)


class _BoxFit(_ShapeFit):
    """Parameters (x, y, yaw). The batched functions work coordinate by coordinate ((S, n) arrays):
    reductions over a last axis of 3 cost numpy more than the arithmetic."""

    def __init__(
        self,
        shape: Box,
        period: float,
        half_h: float,
        cam_P: NDArray[np.float64],
        p_all: NDArray[np.float64],
        d_all: NDArray[np.float64],
        coarse: tuple[NDArray[np.int64], NDArray[np.int64]],
    ) -> None:
        super().__init__(half_h, cam_P, p_all, d_all, coarse)
        self.half = np.asarray(shape.size, dtype=float) / 2
        self.back = float(min(self.half[0], self.half[1]))
        self.yaws = [period * k / 6 for k in range(6)]

    def start(self, xy: NDArray[np.float64], yaw0: float) -> NDArray[np.float64]:
        return np.r_[xy, [yaw0]]

    def sd(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        x, y, yaw = params[:, 0:1], params[:, 1:2], params[:, 2:3]
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = self.p[None, :, 0] - x, self.p[None, :, 1] - y
        hx, hy, hz = self.half
        qx = np.abs(c * dx + s * dy) - hx
        qy = np.abs(-s * dx + c * dy) - hy
        qz = np.broadcast_to(np.abs(self.p[None, :, 2] - self.half_h) - hz, qx.shape)
        px, py, pz = np.maximum(qx, 0.0), np.maximum(qy, 0.0), np.maximum(qz, 0.0)
        return np.sqrt(px * px + py * py + pz * pz) + np.minimum(np.maximum(np.maximum(qx, qy), qz), 0.0)

    def blocked(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        x, y, yaw = params[:, 0:1], params[:, 1:2], params[:, 2:3]
        c, s = np.cos(yaw), np.sin(yaw)
        ox, oy = self.cam_P[0] - x, self.cam_P[1] - y  # (S, 1)
        dx, dy = self.d[None, :, 0], self.d[None, :, 1]
        hx, hy, hz = self.half
        ax, bx = _slab(c * ox + s * oy, c * dx + s * dy, hx)
        ay, by = _slab(-s * ox + c * oy, -s * dx + c * dy, hy)
        az, bz = self._z_slab
        t0 = np.maximum(np.maximum(np.maximum(ax, ay), az), 0.0)
        t1 = np.minimum(np.minimum(np.minimum(bx, by), bz), 1.0)
        return np.maximum(t1 - t0, 0.0) * self.d_len

    @property
    def _z_slab(self) -> tuple[Any, Any]:
        """The rays' interval inside the box's height: the model only moves on the plane."""
        return _slab(self.cam_P[2] - self.half_h, self.d[:, 2], float(self.half[2]))


class _CylinderFit(_ShapeFit):
    """Parameters (x, y)."""

    def __init__(
        self,
        shape: Cylinder,
        half_h: float,
        cam_P: NDArray[np.float64],
        p_all: NDArray[np.float64],
        d_all: NDArray[np.float64],
        coarse: tuple[NDArray[np.int64], NDArray[np.int64]],
    ) -> None:
        super().__init__(half_h, cam_P, p_all, d_all, coarse)
        self.radius = shape.radius
        self.back = shape.radius
        self.yaws = [0.0]

    def start(self, xy: NDArray[np.float64], yaw0: float) -> NDArray[np.float64]:
        return np.r_[xy, []]

    def sd(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        dx = self.p[None, :, 0] - params[:, 0:1]
        dy = self.p[None, :, 1] - params[:, 1:2]
        qr = np.sqrt(dx * dx + dy * dy) - self.radius
        qz = np.broadcast_to(np.abs(self.p[None, :, 2] - self.half_h) - self.half_h, qr.shape)
        outside = np.sqrt(np.maximum(qr, 0.0) ** 2 + np.maximum(qz, 0.0) ** 2)
        return outside + np.minimum(np.maximum(qr, qz), 0.0)

    def blocked(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        ox = (self.cam_P[0] - params[:, 0:1])  # (S, 1)
        oy = (self.cam_P[1] - params[:, 1:2])
        dx, dy, dz = self.d[None, :, 0], self.d[None, :, 1], self.d[:, 2]
        a = np.maximum(dx * dx + dy * dy, 1e-18)
        b = 2 * (ox * dx + oy * dy)
        c = ox * ox + oy * oy - self.radius**2
        disc = b * b - 4 * a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        r0, r1 = (-b - root) / (2 * a), (-b + root) / (2 * a)
        z0, z1 = _clip_slab(np.full(len(dz), self.cam_P[2] - self.half_h), dz, -self.half_h, self.half_h)
        t0 = np.maximum(np.maximum(r0, z0), 0.0)
        t1 = np.minimum(np.minimum(r1, z1), 1.0)
        return np.where(disc > 0, np.maximum(t1 - t0, 0.0), 0.0) * self.d_len


def _shape_fit(
    P: NDArray[np.float64],
    pts: NDArray[np.float64],
    X_WP: NDArray[np.float64],
    shape: Box | Cylinder,
    period: float,
    height: float,
    p_WC: ArrayLike,
    seed: _Seed,
    r_xy: float,
    rng: np.random.Generator,
) -> _ShapeFit:
    """Step 4's problem: the object's points and the rays to every point seen around the object
    (the model must not block any of them) in the plane frame, with the coarse subsets drawn."""
    X_PW = np.linalg.inv(X_WP)
    p_P = pts @ X_PW[:3, :3].T + X_PW[:3, 3]
    cam_P = X_PW[:3, :3] @ np.asarray(p_WC, dtype=float) + X_PW[:3, 3]
    ctx_idx = np.nonzero(np.linalg.norm(P[:, :2] - seed.c_xy, axis=1) < r_xy + FREE_SPACE_MARGIN)[0]
    if len(ctx_idx) > MAX_FREE_SPACE_POINTS:
        ctx_idx = rng.choice(ctx_idx, MAX_FREE_SPACE_POINTS, replace=False)
    q_P = P[ctx_idx] @ X_PW[:3, :3].T + X_PW[:3, 3]
    ray_d = q_P - cam_P
    # the starts are compared on a subset of the points; the best two are refined on all
    coarse = (
        rng.choice(len(p_P), min(len(p_P), 300), replace=False),
        rng.choice(len(ray_d), min(len(ray_d), 600), replace=False),
    )
    if isinstance(shape, Box):
        return _BoxFit(shape, period, height / 2, cam_P, p_P, ray_d, coarse)
    return _CylinderFit(shape, height / 2, cam_P, p_P, ray_d, coarse)


def _best_fit(fit: _ShapeFit) -> NDArray[np.float64]:
    """The parameters of the best of the multi-start robust fits: every start on the coarse
    subsets, the best two refined on all points and rays (each stage one batched
    Levenberg-Marquardt run, :func:`~kejia_arm.planning.perception.robust_fit.soft_l1_levenberg_marquardt`)."""
    centroid = fit.p_all[:, :2].mean(axis=0)
    away = centroid - fit.cam_P[:2]
    away = away / max(float(np.linalg.norm(away)), 1e-9)
    shifts = (0.5 * fit.back, fit.back)
    starts = np.array([fit.start(centroid + shift * away, yaw0) for shift in shifts for yaw0 in fit.yaws])
    fit.use_coarse()
    # the starts only need ranking: to 1e-4 of the position (20 um), at most 40 iterations
    coarse = soft_l1_levenberg_marquardt(
        fit.residuals, starts, FIT_SCALE, x_scale=0.01, xtol=1e-4, ftol=1e-6, max_iterations=40
    )
    fit.use_all()
    best = coarse.x[np.argsort(coarse.cost, kind="stable")[:REFINED_STARTS]]
    refined = soft_l1_levenberg_marquardt(fit.residuals, best, FIT_SCALE, x_scale=0.01)
    x: NDArray[np.float64] = refined.x[int(np.argmin(refined.cost))]
    return x


# ------------------------------------------------------------------ the estimator
def estimate_object_pose(
    cloud: PointCloud,
    shape: Box | Cylinder,
    color: ArrayLike,
    p_WC: ArrayLike,
    *,
    seed: int = 0,
    min_points: int = 40,
) -> PoseEstimate:
    """The object's pose from ``cloud`` (world frame, with colours); ``p_WC`` the camera's position.

    See the module docstring for the steps, statuses and assumptions."""
    if cloud.colors is None:
        raise ValueError("the cloud has no colours (pass the registered colour image to depth_to_cloud)")
    if not isinstance(shape, (Box, Cylinder)):
        raise ValueError(f"only boxes and cylinders are modelled, got {type(shape).__name__}")
    rng = np.random.default_rng(seed)
    P = cloud.points
    height = shape.size[2] if isinstance(shape, Box) else shape.length
    r_xy = 0.5 * math.hypot(shape.size[0], shape.size[1]) if isinstance(shape, Box) else shape.radius
    # 1. recognition by colour
    match = np.linalg.norm(chromaticity(cloud.colors) - chromaticity(color), axis=1) < COLOR_TOLERANCE
    found = _find_seed(P, match, min_points)
    if isinstance(found, PoseEstimate):
        return found
    # 2. the support plane under it
    near = np.linalg.norm(P[:, :2] - found.c_xy, axis=1) < r_xy + SEARCH_MARGIN
    support = _find_support(P, match, near, found, height, rng, min_points)
    if isinstance(support, PoseEstimate):
        return support
    plane, plane_pts = support
    # 3. segmentation: points above the plane near the seed, clustered
    obj_idx = _segment(P, match, near, plane, height, min_points)
    if isinstance(obj_idx, PoseEstimate):
        return obj_idx
    pts = P[obj_idx]
    # 4. shape fit on the plane
    X_WP = _plane_frame(plane)
    period = yaw_period(shape)
    fit = _shape_fit(P, pts, X_WP, shape, period, height, p_WC, found, r_xy, rng)
    x = _best_fit(fit)
    r = fit.sd(x[None, :])[0]
    frac = float(np.mean(np.abs(r) < INLIER_DISTANCE))
    rms = float(np.sqrt(np.mean(r**2)))
    yaw = wrap_yaw(float(x[2]), period) if isinstance(shape, Box) else 0.0
    X_WO = _pose_on_plane(X_WP, float(x[0]), float(x[1]), yaw, fit.half_h)
    out = PoseEstimate(
        PerceptionStatus.OK,
        f"{len(pts)} points, {frac * 100:.0f} % within {INLIER_DISTANCE * 1000:.0f} mm of the fitted surface "
        f"(rms {rms * 1000:.1f} mm)",
        X_WO,
        len(pts),
        frac,
        rms,
        plane,
        period,
        pts,
        plane_pts,
        cloud.pixels[obj_idx],
    )
    if frac < MIN_INLIER_FRACTION:
        out.status = PerceptionStatus.FIT_FAILED
        out.message = f"the {shape.kind} model fits badly: {out.message} (needs {MIN_INLIER_FRACTION * 100:.0f} %)"
    return out

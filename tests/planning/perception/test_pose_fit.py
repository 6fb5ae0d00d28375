"""The pose fit's parts against independent implementations, and the whole estimate against the true pose of
synthetic views (ray-cast here, without Drake's renderer).

References: scipy's k-d tree and connected components for the point clusters, scipy's
``least_squares(loss="soft_l1")`` for the robust solver, the per-point signed distance and ray functions of
``object_pose`` for the batched residuals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from kejia_arm.planning.perception import object_pose as op
from kejia_arm.planning.perception.point_cloud import PointCloud, radius_clusters
from kejia_arm.planning.perception.robust_fit import soft_l1_cost, soft_l1_levenberg_marquardt
from kejia_arm.planning.world.scene import Box, Cylinder

#: the synthetic views' depth noise (m, along the ray) and the stated tolerances of the estimate there
NOISE = 0.001
POSITION_TOL = 0.003  # m
YAW_TOL = math.radians(3.0)


def _scipy_labels(points: np.ndarray, radius: float) -> np.ndarray:
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    n = len(points)
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(g, directed=False)[1]


def test_radius_clusters_equal_scipys_components_label_for_label(rng: np.random.Generator) -> None:
    """Seeded clouds of clumps, chains and lone points (ties at the radius included): the same label per point
    as the k-d tree's radius graph and scipy's connected components, numbered in the same order."""
    for trial in range(20):
        centres = rng.uniform(-0.1, 0.1, (int(rng.integers(1, 8)), 3))
        clumps = [c + rng.normal(0, rng.uniform(0.002, 0.01), (int(rng.integers(1, 300)), 3)) for c in centres]
        chain = np.outer(np.arange(30) * 0.008, [1.0, 0.0, 0.0]) + [0.2, 0.0, 0.0]  # exactly the radius apart
        P = np.concatenate([*clumps, chain, rng.uniform(-0.3, 0.3, (20, 3))])
        P = P[rng.permutation(len(P))]
        mine = radius_clusters(P, 0.008)
        np.testing.assert_array_equal(mine, _scipy_labels(P, 0.008), err_msg=f"trial {trial}")
    assert len(radius_clusters(np.zeros((0, 3)), 0.008)) == 0
    assert radius_clusters(np.zeros((1, 3)), 0.008).tolist() == [0]


def _circle_residuals(xy: np.ndarray, pts: np.ndarray, radius: float) -> np.ndarray:
    """(S, n): distances of the points to circles of ``radius`` centred at the rows of ``xy``."""
    return np.hypot(pts[None, :, 0] - xy[:, 0:1], pts[None, :, 1] - xy[:, 1:2]) - radius


def test_the_batched_solver_finds_scipys_soft_l1_minimum(rng: np.random.Generator) -> None:
    """A circle of known radius fitted to noisy points with 20 % outliers, from several starts at once: each
    start ends where scipy's least_squares(loss="soft_l1") ends from it, to 1e-7 m, with the same cost."""
    for _ in range(5):
        centre = rng.uniform(-0.5, 0.5, 2)
        ang = rng.uniform(0, math.pi, 200)  # half a circle seen
        pts = centre + 0.05 * np.column_stack([np.cos(ang), np.sin(ang)]) + rng.normal(0, 0.001, (200, 2))
        pts[:40] += rng.uniform(-0.03, 0.03, (40, 2))
        starts = centre + rng.uniform(-0.02, 0.02, (4, 2))
        mine = soft_l1_levenberg_marquardt(
            lambda x, pts=pts: _circle_residuals(x, pts, 0.05), starts, 0.002, x_scale=0.01
        )
        assert mine.converged.all()
        for k, x0 in enumerate(starts):
            ref = least_squares(
                lambda x, pts=pts: _circle_residuals(x[None, :], pts, 0.05)[0],
                x0,
                loss="soft_l1",
                f_scale=0.002,
                x_scale=0.01,
            )
            np.testing.assert_allclose(mine.x[k], ref.x, atol=1e-7)
            assert mine.cost[k] == pytest.approx(ref.cost, rel=1e-8)  # scipy: 0.5 sum f^2 rho((r/f)^2), the same


def _problem(shape: Box | Cylinder, rng: np.random.Generator) -> op._ShapeFit:
    p = rng.uniform(-0.05, 0.05, (50, 3))
    cam = np.array([-0.5, 0.2, 0.8])
    d = rng.uniform(-0.05, 0.05, (40, 3)) - cam
    coarse = (np.arange(10), np.arange(10))
    if isinstance(shape, Box):
        return op._BoxFit(shape, math.pi, shape.size[2] / 2, cam, p, d, coarse)
    return op._CylinderFit(shape, shape.length / 2, cam, p, d, coarse)


@pytest.mark.parametrize("shape", [Box((0.04, 0.06, 0.08)), Cylinder(0.03, 0.1)])
def test_batched_residuals_equal_the_per_point_functions(shape: Box | Cylinder, rng: np.random.Generator) -> None:
    """Signed distances and ray lengths inside the model, for a batch of poses, equal the module's per-point
    functions applied to the points moved into each pose's frame, to 1e-12 m."""
    fit = _problem(shape, rng)
    k = 3 if isinstance(shape, Box) else 2
    params = rng.uniform(-0.03, 0.03, (7, k))
    sd, blocked = fit.sd(params), fit.blocked(params)
    for row, x in enumerate(params):
        yaw = x[2] if k == 3 else 0.0
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # object in the plane frame
        centre = np.array([x[0], x[1], fit.half_h])
        p_O = (fit.p - centre) @ R
        o_O = np.repeat(((fit.cam_P - centre) @ R)[None, :], len(fit.d), axis=0)
        d_O = fit.d @ R
        if isinstance(shape, Box):
            half = np.asarray(shape.size) / 2
            ref_sd, ref_bl = op.box_signed_distance(p_O, half), op.box_ray_penetration(o_O, d_O, half)
        else:
            ref_sd = op.cylinder_signed_distance(p_O, shape.radius, shape.length / 2)
            ref_bl = op.cylinder_ray_penetration(o_O, d_O, shape.radius, shape.length / 2)
        np.testing.assert_allclose(sd[row], ref_sd, atol=1e-12)
        np.testing.assert_allclose(blocked[row], ref_bl, atol=1e-12)
    assert (blocked > 0).any() and (sd < 0).any() and (sd > 0).any()  # the cases are not all alike


def _entry(o: np.ndarray, d: np.ndarray, shape: Box | Cylinder) -> np.ndarray:
    """Ray parameter where o + t d (object frame, unit-free t) enters the shape; inf where it misses."""
    if isinstance(shape, Box):
        half = np.asarray(shape.size) / 2
        t0, t1 = np.full(len(o), -np.inf), np.full(len(o), np.inf)
        for k in range(3):
            a, b = op._clip_slab(o[:, k], d[:, k], -half[k], half[k])
            t0, t1 = np.maximum(t0, a), np.minimum(t1, b)
    else:
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
        c = o[:, 0] ** 2 + o[:, 1] ** 2 - shape.radius**2
        disc = b * b - 4 * a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        z0, z1 = op._clip_slab(o[:, 2], d[:, 2], -shape.length / 2, shape.length / 2)
        t0 = np.maximum((-b - root) / (2 * a), z0)
        t1 = np.where(disc > 0, np.minimum((-b + root) / (2 * a), z1), -np.inf)
    return np.where((t0 < t1) & (t0 > 0), t0, np.inf)


def _view(shape: Box | Cylinder, X_WO: np.ndarray, p_WC: np.ndarray, rng: np.random.Generator) -> PointCloud:
    """A depth camera at ``p_WC`` looking at the object on the table z = 0: rays through a 2 mm grid of the
    table around the object; each ray's first hit, the table (grey) or the object (red), moved along the
    ray by Gaussian noise."""
    g = np.arange(-0.15, 0.15, 0.002)
    gx, gy = np.meshgrid(g + X_WO[0, 3], g + X_WO[1, 3])
    targets = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    d = targets - p_WC
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t_table = -p_WC[2] / d[:, 2]
    R, p = X_WO[:3, :3], X_WO[:3, 3]
    t_obj = _entry(np.repeat(((p_WC - p) @ R)[None, :], len(d), axis=0), d @ R, shape)
    hit = t_obj < t_table
    t = np.minimum(t_obj, t_table) + rng.normal(0, NOISE, len(d))
    colors = np.where(hit[:, None], [0.8, 0.1, 0.1], [0.5, 0.5, 0.5])
    pixels = np.column_stack(np.unravel_index(np.arange(len(d)), gx.shape))
    return PointCloud(p_WC + t[:, None] * d, colors, pixels)


@pytest.mark.parametrize("shape", [Box((0.04, 0.06, 0.08)), Box((0.05, 0.05, 0.1)), Cylinder(0.03, 0.1)])
def test_estimates_of_synthetic_views_are_within_tolerance_and_no_worse_than_scipys(
    shape: Box | Cylinder, rng: np.random.Generator
) -> None:
    """Seeded poses on a table seen from a camera 0.8-1.2 m away (1 mm depth noise): the estimate is within
    POSITION_TOL and YAW_TOL of the true pose, and its robust cost is no higher (to 1e-6 relative) than that of
    the same starts solved one by one with scipy's least_squares (the solver it replaces)."""
    height = shape.size[2] if isinstance(shape, Box) else shape.length
    period = op.yaw_period(shape)
    for case in range(4):
        yaw = rng.uniform(-math.pi, math.pi)
        X_WO = np.eye(4)
        X_WO[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
        X_WO[:3, 3] = [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), height / 2]
        az, dist = rng.uniform(-math.pi, math.pi), rng.uniform(0.8, 1.2)
        p_WC = X_WO[:3, 3] + dist * np.array([0.7 * math.cos(az), 0.7 * math.sin(az), 0.714])
        cloud = _view(shape, X_WO, p_WC, rng)
        est = _no_worse_than_scipy(cloud, shape, p_WC, case)
        assert est.ok, (case, est.message)
        assert np.linalg.norm(est.X_WO[:3, 3] - X_WO[:3, 3]) < POSITION_TOL, case
        if period < 2 * math.pi:
            yaw_est = math.atan2(est.X_WO[1, 0], est.X_WO[0, 0])
            assert op.yaw_error(yaw_est, yaw, period) < YAW_TOL, case


def _no_worse_than_scipy(cloud: PointCloud, shape: Box | Cylinder, p_WC: np.ndarray, case: int) -> op.PoseEstimate:
    """The estimate, with its shape-fit problem and solution captured: their cost is compared with that of
    scipy's least_squares from the same starts (the coarse subsets, then the best two on all points)."""
    captured: list[tuple[op._ShapeFit, np.ndarray]] = []
    real = op._best_fit

    def spy(fit: op._ShapeFit) -> np.ndarray:
        x = real(fit)
        captured.append((fit, x))
        return x

    op._best_fit = spy
    try:
        est = op.estimate_object_pose(cloud, shape, [0.8, 0.1, 0.1], p_WC, seed=case)
    finally:
        op._best_fit = real
    fit, x = captured[0]
    cost_mine = float(soft_l1_cost(fit.residuals(x[None, :]), op.FIT_SCALE)[0])

    def one(v: np.ndarray) -> np.ndarray:
        return fit.residuals(v[None, :])[0]

    centroid = fit.p_all[:, :2].mean(axis=0)
    away = (centroid - fit.cam_P[:2]) / np.linalg.norm(centroid - fit.cam_P[:2])

    def solve(x0: np.ndarray):  # noqa: ANN202
        return least_squares(one, x0, loss="soft_l1", f_scale=op.FIT_SCALE, x_scale=0.01)

    fit.use_coarse()
    starts = [fit.start(centroid + shift * away, y0) for shift in (0.5 * fit.back, fit.back) for y0 in fit.yaws]
    coarse = sorted((solve(x0) for x0 in starts), key=lambda r: r.cost)
    fit.use_all()
    ref = min((solve(r.x) for r in coarse[:2]), key=lambda r: r.cost)
    assert cost_mine <= ref.cost * (1 + 1e-6), (case, cost_mine, ref.cost)
    return est

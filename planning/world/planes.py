"""Large flat surfaces in a point cloud, each modelled as one thin box: a shelf's boards and walls.

A perceived world made of voxels puts a board's face up to a cell in front of where it is (a voxel holding a
point of the face blocks whole). :func:`find_boards` finds the points of flat, large, well-filled patches and
gives each patch a :class:`~kejia_arm.planning.world.scene.Box` whose *face* lies on the fitted plane, moved
toward the cameras that saw it by the fit's spread, and which reaches :data:`BOARD_THICKNESS` behind it (less
where the patch's other face was seen too, see below). The caller hands such boxes to the planner as modelled
geometry and removes their points from the voxel world, as it does with the support surface.

Steps (numpy and scipy only; the caller passes strided points, a few thousand to a few tens of thousands):

1. **Hypotheses** (RANSAC, on the points thinned to one a :data:`THIN_CELL` cube, at most
   :data:`MAX_POINTS` of them): a seed point and two drawn within :data:`SAMPLE_RADIUS` of it give a plane;
   the one whose points within :data:`INLIER_TOL` score most (each ``1 - (r / tol)^2``, r its distance) wins,
   and is refitted to those points by least squares (the smallest singular vector of the centred points) and its
   inliers taken again (twice).
2. **Patch**: the inliers in the plane's coordinates (axes: their principal directions) are binned in cells of
   :data:`CELL`; the largest 8-connected set of occupied cells is the patch, refitted and taken again once. It is
   kept when both sides of its points' smallest bounding rectangle are at least ``min_extent`` and its points
   fill (by :data:`CELL` cells) at least ``min_fill`` of that rectangle. Kept or not,
   its points leave the pool, and the next plane is sought among the rest, up to ``max_planes`` patches kept
   (and ``2 max_planes + 4`` tried).
3. **Front**: the patch's normal is turned toward the cameras that saw its points (the majority of the points'
   ``eyes``: a face is only seen from its front side).
4. **Box**: in the plane, the patch's points' bounding rectangle; the face at the fitted plane moved forward by
   the patch's residual spread (RMS, at least :data:`MIN_OFFSET`): with zero-mean depth noise the real face lies
   behind the box's face. Behind it the box reaches :data:`BOARD_THICKNESS`, except where another kept patch
   faces the opposite way, overlaps it in the plane and lies within that thickness behind it (a board seen from
   both sides): the box then reaches that patch's face, so the two boxes together fill the board and neither
   sticks out of the other side.

:func:`accounted_shape` gives the shape to pass to the perceived world's ``replace``: the space the build counts as
accounted for (the shape grown by the margin and a voxel's half-diagonal) stays within the box's rectangle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError, cKDTree

from kejia_arm.errors import InputError
from kejia_arm.planning.world.scene import Box

#: distance (m) from a plane hypothesis within which a point is its inlier (the camera's depth noise at 1-1.5 m
#: is 2-4 mm, one sigma)
INLIER_TOL = 0.008
#: radius (m) round a hypothesis' seed point the other two points are drawn within
SAMPLE_RADIUS = 0.08
#: hypotheses drawn for each plane sought
HYPOTHESES = 48
#: edge (m) of the cubes the points are thinned to one in before the search (:func:`thin_points`)
THIN_CELL = 0.02
#: most points searched (more: a seeded draw of that many)
MAX_POINTS = 8_000
#: edge (m) of the cells a patch's inliers are binned in for its connected set and fill
CELL = 0.04
#: least in-plane extent (m), both ways, of a patch kept as a board: more than either side of any face of the
#: unmodelled obstacles' generator (at most 8 x 18 cm) and of the table scenes' objects (a 14 x 10 cm book stack),
#: so that clutter stays voxels (at 12 cm cluttered_table seed 3 made one box of the book stack's top and the air
#: beside it); a shelf's boards and walls are 26-44 cm each way
MIN_EXTENT = 0.18
#: least share of its bounding rectangle a patch's cells fill
MIN_FILL = 0.6
#: most patches kept
MAX_PLANES = 8
#: least points of a patch (fewer: the search stops)
MIN_POINTS = 60
#: how far (m) behind its face a board's box reaches when its other side is not seen (a shelf board's usual
#: thickness; the caller keeps it at least the margin within which the face's readings are removed)
BOARD_THICKNESS = 0.02
#: least forward move (m) of a box's face from its fitted plane
MIN_OFFSET = 0.001
#: most angle (deg) between a patch's normal and the opposite of another's for the two to be one board's faces
PAIR_ANGLE_DEG = 5.0


@dataclass(frozen=True)
class Board:
    """One kept patch: its box and pose (box frame: x, y in the plane, z the front normal; the face at local
    ``z = +size[2] / 2``), the fitted plane (``normal``, unit, toward the front, and ``offset``: a point ``p`` of
    the plane has ``normal @ p + offset == 0``), the residuals' RMS ``spread`` (m), the in-plane ``extent``
    (m, 2), the ``fill`` and the ``points`` it holds."""

    box: Box
    X: NDArray[np.float64]
    normal: NDArray[np.float64]
    offset: float
    spread: float
    extent: tuple[float, float]
    fill: float
    points: int


def _axes(p: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.float64]:
    """Two unit axes (2, 3) in the plane of normal ``n``, the second ``n x`` the first: the sides of the smallest
    rectangle holding ``p`` projected on the plane (one side lies along an edge of their convex hull)."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    ab = p @ np.column_stack([e1, e2])
    try:
        hull = ab[ConvexHull(ab).vertices]
    except QhullError:  # all on a line
        hull = ab
    edges = np.roll(hull, -1, axis=0) - hull
    ang = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    c, s = np.cos(ang), np.sin(ang)
    u = hull @ np.vstack([c, s])  # (hull, angles): along each candidate side
    v = hull @ np.vstack([-s, c])
    area = (u.max(axis=0) - u.min(axis=0)) * (v.max(axis=0) - v.min(axis=0))
    k = int(np.argmin(area))
    x = c[k] * e1 + s[k] * e2
    return np.vstack([x, np.cross(n, x)])


def _principal_axes(p: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.float64]:
    """Two unit axes (2, 3) in the plane of normal ``n``: the principal directions of ``p`` in it (cheaper than
    :func:`_axes`; for binning a patch)."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    ab = p @ np.column_stack([e1, e2])
    _, vec = np.linalg.eigh(np.cov(ab.T) if len(ab) > 2 else np.eye(2))
    x = vec[0, 1] * e1 + vec[1, 1] * e2
    return np.vstack([x, np.cross(n, x)])


def _cells(ab: NDArray[np.float64]) -> NDArray[np.int64]:
    """The :data:`CELL` cell (row, column) of each in-plane point (n, 2), counted from the points' lowest corner."""
    return np.floor((ab - ab.min(axis=0)) / CELL).astype(np.int64)


def _patch(p: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.int64]:
    """The indices of the points of ``p`` (inliers of the plane of normal ``n``) in the largest 8-connected set of
    the :data:`CELL` cells they fall in, binned along their principal directions in the plane."""
    cell = _cells(p @ _principal_axes(p, n).T)
    dims = cell.max(axis=0) + 1
    occ = np.zeros((int(dims[0]), int(dims[1])), dtype=bool)
    occ[cell[:, 0], cell[:, 1]] = True
    lab, k = ndimage.label(occ, structure=np.ones((3, 3), dtype=bool))
    if k == 0:
        return np.zeros(0, dtype=np.int64)
    best = int(np.argmax(np.bincount(lab.ravel())[1:])) + 1
    return np.flatnonzero(lab[cell[:, 0], cell[:, 1]] == best)


def _fill(ab: NDArray[np.float64]) -> float:
    """The share of the :data:`CELL` cells of the points' (n, 2; along the sides of their smallest rectangle)
    bounding rectangle that hold a point."""
    cell = _cells(ab)
    dims = cell.max(axis=0) + 1
    return float(len(np.unique(cell[:, 0] * dims[1] + cell[:, 1]))) / float(dims[0] * dims[1])


def thin_points(points: NDArray[np.float64], cell: float) -> NDArray[np.int64]:
    """The indices (ascending) of the first of ``points`` (n, 3) in each cube of edge ``cell`` (m) of a grid at the
    origin: one point a cell, whatever the views' overlap."""
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    ijk = np.floor(np.asarray(points) / cell).astype(np.int64)
    ijk -= ijk.min(axis=0)
    dims = ijk.max(axis=0) + 1
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]  # one integer a cell (sorts faster than rows)
    _, first = np.unique(key, return_index=True)
    return np.sort(first)


def _fit(p: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """The least-squares plane of ``p``: unit normal and offset (``n @ x + d == 0``)."""
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    n = vt[2]
    return n, -float(n @ c)


def find_boards(
    points: NDArray[np.float64],
    eyes: NDArray[np.float64],
    *,
    min_extent: float = MIN_EXTENT,
    min_fill: float = MIN_FILL,
    max_planes: int = MAX_PLANES,
    thickness: float = BOARD_THICKNESS,
    seed: int = 0,
) -> list[Board]:
    """The large flat patches of ``points`` (n, 3; m, W) as boxes (see the module docstring); ``eyes`` (n, 3) is
    the position of the camera each point was seen from (one row for all points is also accepted). ``seed``
    seeds the hypotheses' draws (the answer is repeatable)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    e = np.asarray(eyes, dtype=float).reshape(-1, 3)
    if len(e) == 1:
        e = np.broadcast_to(e, p.shape)
    if e.shape != p.shape:
        raise InputError(f"find_boards needs one eye a point: {len(e)} eyes for {len(p)} points")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(e))):
        raise InputError("find_boards needs finite points and eyes")
    for name, v, lo, hi in (("min_extent", min_extent, 0.01, 5.0), ("min_fill", min_fill, 0.0, 1.0),
                            ("thickness", thickness, 0.001, 0.5)):
        if not (math.isfinite(v) and lo <= v <= hi):
            raise InputError(f"{name} {v!r} is outside [{lo}, {hi}]")
    rng = np.random.default_rng(seed)
    first = thin_points(p, THIN_CELL)
    p, e = p[first], e[first]
    if len(p) > MAX_POINTS:
        keep = np.sort(rng.choice(len(p), MAX_POINTS, replace=False))
        p, e = p[keep], e[keep]
    found: list[tuple[NDArray[np.float64], float, float, NDArray[np.float64], NDArray[np.float64], float, int]] = []
    alive = np.ones(len(p), dtype=bool)
    tree = cKDTree(p) if len(p) >= MIN_POINTS else None
    tries = 0
    while tree is not None and len(found) < max_planes and tries < 2 * max_planes + 4:
        tries += 1
        pool = np.flatnonzero(alive)
        if len(pool) < MIN_POINTS:
            break
        q = p[pool]
        seeds = pool[rng.integers(0, len(pool), HYPOTHESES)]
        # per seed, two points drawn among those still in the pool within SAMPLE_RADIUS of it
        trip = []
        for s_, ball in zip(seeds, tree.query_ball_point(p[seeds], SAMPLE_RADIUS), strict=True):
            cand = np.asarray(ball, dtype=np.int64)
            cand = cand[alive[cand]]
            if len(cand) >= 3:
                trip.append((s_, *rng.choice(cand, 2, replace=False)))
        if not trip:
            break
        t3 = np.array(trip)
        nv = np.cross(p[t3[:, 1]] - p[t3[:, 0]], p[t3[:, 2]] - p[t3[:, 0]])
        norm = np.linalg.norm(nv, axis=1)
        good = norm > 1e-9
        seeds = t3[:, 0]
        best_n, best_d, best_count = None, 0.0, 0
        if good.any():
            nv = nv[good] / norm[good, None]
            dv = -np.einsum("ij,ij->i", nv, p[seeds[good]])
            # each point within the tolerance scores 1 - (r / tol)^2: a plane through a face's points scores more
            # than one that cuts across two faces (its inliers spread over the whole band)
            r2 = np.square((q @ nv.T + dv) / INLIER_TOL)
            score = np.sum(np.maximum(0.0, 1.0 - r2), axis=0)
            k = int(np.argmax(score))
            best_n, best_d, best_count = nv[k], float(dv[k]), int(np.count_nonzero(r2[:, k] <= 1.0))
        if best_n is None or best_count < MIN_POINTS:
            break
        n, d = best_n, best_d
        for _ in range(2):  # refit to the inliers, take them again
            inl = np.flatnonzero(np.abs(q @ n + d) <= INLIER_TOL)
            n, d = _fit(q[inl])
        inl = np.flatnonzero(np.abs(q @ n + d) <= INLIER_TOL)
        mine = _patch(q[inl], n)
        bounds, fill = np.zeros((2, 2)), 0.0
        idx = inl[mine]
        if len(idx) < 3:
            alive[pool[inl]] = False
            continue
        n, d = _fit(q[idx])  # the patch's own plane, and its inliers and patch again
        inl = np.flatnonzero(np.abs(q @ n + d) <= INLIER_TOL)
        idx = inl[_patch(q[inl], n)]
        n, d = _fit(q[idx])
        # its front: the side most of its points' cameras are on
        if np.count_nonzero(np.einsum("ij,j->i", e[pool[idx]] - q[idx], n) > 0) * 2 < len(idx):
            n, d = -n, -d
        ab = q[idx] @ _principal_axes(q[idx], n).T
        if len(idx) >= MIN_POINTS and (ab.max(axis=0) - ab.min(axis=0)).min() >= min_extent:
            axes = _axes(q[idx], n)
            ab = q[idx] @ axes.T
            bounds = np.array([ab.min(axis=0), ab.max(axis=0)])
            fill = _fill(ab)
        if len(idx) >= MIN_POINTS and (bounds[1] - bounds[0]).min() >= min_extent and fill >= min_fill:
            r = q[idx] @ n + d
            spread = float(np.sqrt(np.mean(r * r)))
            found.append((n, d, spread, axes, bounds, fill, len(idx)))
        alive[pool[idx]] = False
    return _boxes(found, thickness)


def _boxes(
    found: list[tuple[NDArray[np.float64], float, float, NDArray[np.float64], NDArray[np.float64], float, int]],
    thickness: float,
) -> list[Board]:
    """Each kept patch's box: its depth behind the face :data:`BOARD_THICKNESS` (``thickness``), or the distance
    to an opposite face that overlaps it in the plane, if nearer."""
    cos_pair = math.cos(math.radians(PAIR_ANGLE_DEG))
    out = []
    for i, (n, d, spread, axes, bounds, fill, count) in enumerate(found):
        off = max(spread, MIN_OFFSET)
        depth = thickness + 2 * off  # the back moved back by the spread too: a board that thick lies inside
        centre_i = (bounds[0] + bounds[1]) / 2 @ axes - d * n  # the rectangle's centre on the plane
        for j, (n2, d2, spread2, axes2, bounds2, _, _) in enumerate(found):
            if j == i or float(n @ n2) > -cos_pair:
                continue
            # the distance behind face i to the plane of face j, along -n, at i's rectangle centre
            behind = -(float(n2 @ centre_i) + d2) / float(n2 @ -n)
            if not (0.0 < behind < thickness):
                continue
            # overlap in i's plane: j's rectangle corners projected onto i's axes
            corners = np.array([[bounds2[a][0], bounds2[b][1]] for a in (0, 1) for b in (0, 1)]) @ axes2
            uv = corners @ axes.T
            if (uv[:, 0].max() < bounds[0][0] or uv[:, 0].min() > bounds[1][0]
                    or uv[:, 1].max() < bounds[0][1] or uv[:, 1].min() > bounds[1][1]):
                continue
            depth = min(depth, behind + off + max(spread2, MIN_OFFSET))
        size = bounds[1] - bounds[0]
        X = np.eye(4)
        X[:3, :3] = np.column_stack([axes[0], axes[1], n])  # axes[1] is n x axes[0]: a right-handed frame
        X[:3, 3] = centre_i + (off - depth / 2) * n
        out.append(Board(Box((float(size[0]), float(size[1]), float(depth))), X, n.copy(), float(d), spread,
                         (float(size[0]), float(size[1])), fill, count))
    return out


def accounted_shape(board: Board, margin: float, half_diagonal: float) -> tuple[Box, NDArray[np.float64]]:
    """The shape (and pose) to pass to the perceived world's ``replace`` for ``board`` with ``margin``: the box with
    the same face, shrunk by ``margin + 2 half_diagonal`` at its four edges and by ``margin + half_diagonal`` at its
    back (to at least 1 mm). The voxels the build counts as accounted for (their centres within ``margin`` and a
    voxel's ``half_diagonal`` of that shape) then stay, cubes and all, within the board's rectangle, and their
    centres behind the face reach the box's back or ``margin + half_diagonal``, if deeper. The band between is left
    out of the box on purpose: the box reaches at least ``margin`` behind the face (the readings removed with the
    board lie in it), so a surface in the band that any view saw keeps its readings (occupied voxels), and one
    nobody saw can be reached only through the box or the unseen space round the band (the band lies within the
    rectangle), which blocks. The face stays where it is: the readings of the face
    within ``margin`` of it are removed."""
    g = margin + half_diagonal
    side = g + half_diagonal  # an accounted voxel's centre within g of the shape, its cube half a diagonal more
    sx, sy, sz = board.box.size
    nx, ny, nz = max(sx - 2 * side, 0.001), max(sy - 2 * side, 0.001), max(sz - g, 0.001)
    X = board.X.copy()
    X[:3, 3] = board.X[:3, 3] + ((sz - nz) / 2) * board.X[:3, 2]
    return Box((nx, ny, nz)), X

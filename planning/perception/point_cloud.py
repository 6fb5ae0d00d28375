"""Depth image -> points in the world frame, and the camera model they need."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: image size (px), focal lengths and principal point (px).

    Drake's convention (``pydrake.systems.sensors.CameraInfo``): pixel (row, col) covers
    [col, col + 1) x [row, row + 1), so its centre is at (col + 0.5, row + 0.5); a centred
    principal point is (width / 2, height / 2). (With (width - 1) / 2 the back-projected
    points came out shifted by half a pixel, 1.7 mm at 1.3 m.)"""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def centred(cls, width: int, height: int, focal_px: float) -> Intrinsics:
        """Square pixels, principal point at the image centre."""
        return cls(width, height, focal_px, focal_px, width / 2, height / 2)

    def matrix(self) -> NDArray[np.float64]:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass
class PointCloud:
    """Points (n, 3) in the world, their colours (n, 3) in [0, 1] (or None) and pixels (n, 2) as (row, col)."""

    points: NDArray[np.float64]
    colors: NDArray[np.float64] | None
    pixels: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def subset(self, mask: NDArray[np.bool_] | NDArray[np.int64]) -> PointCloud:
        return PointCloud(self.points[mask], None if self.colors is None else self.colors[mask], self.pixels[mask])


def depth_to_cloud(depth: ArrayLike, K: Intrinsics, X_WC: ArrayLike, rgb: ArrayLike | None = None) -> PointCloud:
    """The valid pixels of ``depth`` (m along the optical axis; 0, negative or non-finite = no reading)
    as points in the world, with ``X_WC`` the camera frame (z optical axis, x right, y down).

    ``rgb``: an (h, w, 3 or 4) image registered to the depth image (uint8 or [0, 1] floats)."""
    z = np.asarray(depth, dtype=float)
    if z.ndim == 3:
        z = z[:, :, 0]
    if z.shape != (K.height, K.width):
        raise ValueError(f"depth image is {z.shape[1]} x {z.shape[0]}, the intrinsics say {K.width} x {K.height}")
    X = np.asarray(X_WC, dtype=float)
    rows, cols = np.nonzero(np.isfinite(z) & (z > 0))
    zz = z[rows, cols]
    x, y = (cols + 0.5 - K.cx) / K.fx * zz, (rows + 0.5 - K.cy) / K.fy * zz
    # the rotation written out, coordinate by coordinate: a BLAS product of (n, 3) by (3, 3) starts
    # OpenBLAS's threads, whose spinning cost several times the product on a busy machine
    p_W = np.empty((len(zz), 3))
    for i in range(3):
        p_W[:, i] = X[i, 0] * x + X[i, 1] * y + X[i, 2] * zz + X[i, 3]
    colors = None
    if rgb is not None:
        img = np.asarray(rgb)
        c = img[rows, cols, :3].astype(float)
        colors = c / 255.0 if img.dtype == np.uint8 else c
    return PointCloud(p_W, colors, np.column_stack([rows, cols]))


def radius_clusters(points: ArrayLike, radius: float) -> NDArray[np.int64]:
    """Connected components of the graph joining points (n, 3) at most ``radius`` apart: a label per
    point, the components numbered in the order of their lowest point index.

    The points are binned into cubes of side ``radius``; a point's neighbours lie in its own cube
    and the 26 around it, so each cube is paired with itself and 13 of its neighbours (one of each
    opposite pair), and the point pairs of those cube pairs are checked. The components are then
    found by hooking each pair's larger label onto the smaller and pointer jumping, until no pair
    joins two labels."""
    P = np.asarray(points, dtype=float)
    n = len(P)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    i, j = _close_pairs(P, float(radius))
    lab = np.arange(n)
    while len(i):
        li, lj = lab[i], lab[j]
        if np.array_equal(li, lj):
            break
        lo = np.minimum(li, lj)
        np.minimum.at(lab, li, lo)
        np.minimum.at(lab, lj, lo)
        while True:  # every label points at its root
            nxt = lab[lab]
            if np.array_equal(nxt, lab):
                break
            lab = nxt
    return np.unique(lab, return_inverse=True)[1].astype(np.int64)


#: one of each opposite pair of the 26 neighbouring cubes, and the cube itself
_HALF_NEIGHBOURHOOD = np.array(
    [(0, 0, 0)] + [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) > (0, 0, 0)]
)


def _close_pairs(P: NDArray[np.float64], radius: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Index pairs (i, j), i != j, each unordered pair once, of the points at most ``radius`` apart."""
    cell = np.floor((P - P.min(axis=0)) / radius).astype(np.int64) + 1  # >= 1: a neighbour's index is >= 0
    dims = cell.max(axis=0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    cells, first, count = np.unique(skey, return_index=True, return_counts=True)
    own = np.searchsorted(cells, key)  # each point's cube
    I, J = [], []
    for off in _HALF_NEIGHBOURHOOD:
        nkey = cells + (off[0] * dims[1] + off[1]) * dims[2] + off[2]
        pos = np.minimum(np.searchsorted(cells, nkey), len(cells) - 1)
        hit = cells[pos] == nkey  # cube c has this neighbour, cube pos[c]
        nb = np.where(hit, pos, -1)[own]  # per point: its cube's neighbour cube, or -1
        pts = np.nonzero(nb >= 0)[0]
        if len(pts) == 0:
            continue
        c = nb[pts]
        m = count[c]
        a = np.repeat(pts, m)  # each point against every point of the neighbour cube
        start = np.repeat(first[c] - np.cumsum(m) + m, m)
        b = order[start + np.arange(len(a))]
        keep = (a < b) if not off.any() else np.ones(len(a), dtype=bool)
        a, b = a[keep], b[keep]
        d = P[a] - P[b]
        close = np.einsum("ij,ij->i", d, d) <= radius * radius
        I.append(a[close])
        J.append(b[close])
    if not I:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(I), np.concatenate(J)

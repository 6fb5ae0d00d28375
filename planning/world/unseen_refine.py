"""The perceived world's unseen voxels parted in sub-cells and carved again (:func:`refine_unseen`): a voxel that
the readings end just behind is then blocked only in its part near them (:mod:`kejia_arm.planning.world.perceived`'s
unseen box obstacles are the sub-cells left unseen)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import InputError
from kejia_arm.planning.world import _perceived
from kejia_arm.planning.world.depth_readings import SMOOTH_GATE, _Readings

if TYPE_CHECKING:
    from kejia_arm.planning.world.perceived import DepthView, PerceivedWorld

#: most pixels (each side) of the neighbourhood :func:`refine_unseen` reads round a sub-cell's pixel
REFINE_MAX_RADIUS = 12


def _carve_footprint(
    view: DepthView, centres: NDArray[np.float64], half: float, tol: float, readings: _Readings | None = None
) -> NDArray[np.bool_]:
    """Which ``centres`` (n, 3) of cells with bounding spheres of radius ``half`` (m) ``view`` sees through: every
    pixel whose centre lies within the sphere's image (a disk round the centre's projection, one pixel wider for the
    rounding to pixels) holds a reading beyond the centre by more than ``tol`` plus ``half`` (a pixel without a
    reading counts as none beyond). Unlike a voxel's test by its centre's pixel alone, a cell at the silhouette of a
    surface that its centre's pixel ray just misses is not seen through. Cells whose image is wider than
    :data:`REFINE_MAX_RADIUS` pixels are not tested (not seen through). ``readings``: the view's depth as the build
    reads it (default: the view's own). Only the part of the image the tested disks cover is read (smoothed, and
    filtered): a disk inside the image meets no pixel outside that part, so each minimum is the whole image's."""
    rd = readings if readings is not None else _Readings(view, 0.0)

    K = view.camera
    R, t = view.X_WC[:3, :3], view.X_WC[:3, 3]
    p = (centres - t) @ R
    z = p[:, 2]
    out = np.zeros(centres.shape[0], dtype=bool)
    front = np.flatnonzero(z > 2 * half)
    if front.size == 0:
        return out
    zf = z[front]
    u = K.fx * p[front, 0] / zf + K.cx
    v = K.fy * p[front, 1] / zf + K.cy
    radius = np.ceil(half * max(K.fx, K.fy) / (zf - half)).astype(np.int64) + 1
    iu, iv = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    ok = (radius <= REFINE_MAX_RADIUS) & (iu - radius >= 0) & (iu + radius < K.width) & (iv - radius >= 0)
    ok &= iv + radius < K.height
    if not ok.any():
        return out
    # the window of the image every tested disk lies in (first row, last row, first column, last column)
    r0, r1 = int((iv - radius)[ok].min()), int((iv + radius)[ok].max())
    c0, c1 = int((iu - radius)[ok].min()), int((iu + radius)[ok].max())
    rd.smooth_lattice(1, (r0, r1, c0, c1))
    part = (slice(r0, r1 + 1), slice(c0, c1 + 1))
    d = np.ascontiguousarray(np.where(rd.valid[part], rd._out[part] if rd.gate > 0 else rd._z[part], 0.0))
    sel = np.flatnonzero(ok)
    clear = np.zeros(sel.size, dtype=bool)
    # each disk's pixels against its centre's depth, compiled (stopping at the first that is not beyond)
    _perceived.disk_clear(d, d.shape[0], d.shape[1], np.ascontiguousarray(iv[sel] - r0),
                          np.ascontiguousarray(iu[sel] - c0), np.ascontiguousarray(radius[sel]),
                          np.ascontiguousarray(zf[sel]), float(tol + half), clear)
    out[front[sel]] = clear
    return out


def refine_unseen(
    world: PerceivedWorld, views: Sequence[DepthView], depth_tol: float, split: int = 2,
    smooth_gate: float = SMOOTH_GATE,
) -> int:
    """Part each unseen voxel of ``world`` in ``split`` x ``split`` x ``split`` sub-cells and carve them with the
    views (:func:`_carve_footprint`: a sub-cell is seen through when, in some view, every reading round its image
    lies beyond it by more than ``depth_tol`` - the readings smoothed with ``smooth_gate`` as the build smooths
    them). The world's unseen box obstacles (:meth:`PerceivedWorld.obstacles`) are then the sub-cells left unseen:
    a voxel that the readings end just behind is blocked only in its part near them, not whole. The voxels
    themselves stay unseen (the distance field, the view planning). Returns how many sub-cells were carved."""
    if not (math.isfinite(depth_tol) and 0.0 <= depth_tol <= 0.2):
        raise InputError(f"depth_tol {depth_tol!r} m is outside [0, 0.2]")
    if split < 2 or not world.unseen.any():
        return 0
    cells = np.argwhere(world.unseen)
    v = world.grid.voxel / split
    offs = (np.stack(np.meshgrid(*[np.arange(split)] * 3, indexing="ij"), axis=-1).reshape(-1, 3) + 0.5) * v
    flat = (np.asarray(world.grid.lo) + cells[:, None, :] * world.grid.voxel + offs[None, :, :]).reshape(-1, 3)
    seen = np.zeros(flat.shape[0], dtype=bool)
    h = v * math.sqrt(3.0) / 2.0
    for view in views:
        left = np.flatnonzero(~seen)
        if left.size == 0:
            break
        seen[left] = _carve_footprint(view, flat[left], h, depth_tol, _Readings.of(view, smooth_gate))
    mask = np.zeros(tuple(np.asarray(world.grid.shape) * split), dtype=bool)
    idx = (cells[:, None, :] * split + np.floor(offs / v).astype(np.int64)[None, :, :]).reshape(-1, 3)
    keep = ~seen
    mask[idx[keep, 0], idx[keep, 1], idx[keep, 2]] = True
    world.unseen_cells = (split, mask)
    return int(seen.sum())

"""Where to look next: camera positions chosen to see the unseen space the pick needs (next-best views).

The first views (the head camera at ``camera.position`` and at each of ``camera.look_again_from``) leave space
unseen: behind unmodelled obstacles, under a shelf's top board, beside the arm. With unseen space blocking (the
default), a pre-grasp or a set-down that reaches into it has no plan. :func:`next_views` chooses, greedily, up
to :data:`NBV_VIEWS` further camera positions from a fixed family around the object and its place target
(:func:`candidate_eyes`), each the one that sees the most of the still unseen voxels of the pick's region
(:func:`pick_region`), judged in the world built so far: a voxel counts as seen from an eye when it lies in the
camera's frustum and range and the straight ray to it crosses no occupied voxel, none of the arm's bounding
spheres and at most :data:`NBV_UNSEEN_DEPTH` of unseen space (a little unseen space on the way is taken as
passable: optimistic, the rendering then tells; much of it is likely solid). Nothing here
reads the simulated scene: the choice is made from the perceived world, the arm's model and the camera's
intrinsics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.planning.world.perceived import PerceivedWorld

#: distance (m) of the candidate camera positions from the point they look at (the object or its place target)
NBV_RANGE = 0.75
#: elevations (deg above the horizontal) of the candidate camera positions
NBV_ELEVATIONS_DEG = (12.0, 35.0, 60.0)
#: azimuth step (deg) of the candidate camera positions round the vertical
NBV_AZIMUTH_STEP_DEG = 30.0
#: most further views a look takes
NBV_VIEWS = 3
#: a further view is taken only where it would see at least this many unseen voxels of the pick's region (of given
#: targets: this many, or all of them where they are fewer)
NBV_MIN_GAIN = 6
#: a ray that crosses more unseen space than this (m) before its voxel is taken as blocked (a wall nobody saw the
#: face of, the inside of a table)
NBV_UNSEEN_DEPTH = 0.08
#: at most this many of the unseen voxels (every k-th) judge the candidate views; a gain counts k voxels for each
NBV_POINTS = 2000
#: the pick's region: voxels within this horizontal distance (m) of the lines base-object, object-target, base-target
NBV_REGION = 0.2


def _segment_distance(p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance of points p (n, 2) to the segment a-b (2,)."""
    ab = b - a
    L2 = float(ab @ ab)
    t = np.zeros(p.shape[0]) if L2 < 1e-12 else np.clip((p - a) @ ab / L2, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def pick_region(world: PerceivedWorld, p_base: Any, p_object: Any, p_target: Any) -> NDArray[np.bool_]:
    """The voxels (grid-shaped mask) the pick's motions pass near: within :data:`NBV_REGION` (horizontally) of
    the lines between the arm's base, the object and its place target."""
    c = world.grid.centres()[..., :2].reshape(-1, 2)
    pts = [np.asarray(x, dtype=float)[:2] for x in (p_base, p_object, p_target)]
    d = np.minimum.reduce([_segment_distance(c, pts[i], pts[j]) for i, j in ((0, 1), (1, 2), (0, 2))])
    return (d <= NBV_REGION).reshape(world.grid.shape)


def candidate_eyes(
    looks: list[NDArray[np.float64]], floor_z: float, elevations_deg: tuple[float, ...] = NBV_ELEVATIONS_DEG,
    ranges: tuple[float, ...] = (NBV_RANGE,),
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """(camera position, the point it looks at) in W: round each of ``looks`` at each of ``ranges`` (m; default
    :data:`NBV_RANGE`), at every :data:`NBV_AZIMUTH_STEP_DEG` and each of ``elevations_deg`` (default
    :data:`NBV_ELEVATIONS_DEG`; negative: below the point, looking up), above ``floor_z`` (m)."""
    out = []
    for look in looks:
        for r in ranges:
            for el in elevations_deg:
                for az in np.arange(0.0, 360.0, NBV_AZIMUTH_STEP_DEG):
                    e, a = math.radians(el), math.radians(float(az))
                    eye = look + r * np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
                    if eye[2] > floor_z:
                        out.append((eye, np.asarray(look, dtype=float)))
    return out


def visible_from(
    world: PerceivedWorld, eye: NDArray[np.float64], look: NDArray[np.float64], points: NDArray[np.float64],
    camera: Any, depth_range: tuple[float, float], spheres: tuple[NDArray[np.float64], NDArray[np.float64]],
) -> NDArray[np.bool_]:
    """Which of ``points`` (n, 3) a camera at ``eye`` looking at ``look`` would see: in its frustum
    (``camera``: width, height, fx, fy) and ``depth_range`` (m), the ray to the point free of occupied voxels
    (sampled every half voxel up to one voxel short of the point) and of the spheres (centres (s, 3), radii (s,))."""
    from kejia_arm.control.camera import look_at

    X = look_at(eye, look)
    p_C = (points - eye) @ X[:3, :3]
    z = p_C[:, 2]
    ok = (z >= depth_range[0]) & (z <= depth_range[1])
    zz = np.maximum(z, 1e-6)
    ok &= np.abs(p_C[:, 0] / zz) * camera.fx <= camera.width / 2
    ok &= np.abs(p_C[:, 1] / zz) * camera.fy <= camera.height / 2
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return ok
    d = points[idx] - eye
    length = np.linalg.norm(d, axis=1)
    u = d / length[:, None]
    # the arm's spheres
    centres, radii = spheres
    if centres.size:
        oc = centres - eye
        t = u @ oc.T
        perp2 = np.einsum("ij,ij->i", oc, oc)[None, :] - t * t
        ok[idx[np.any((t > 0) & (t < length[:, None]) & (perp2 < radii[None, :] ** 2), axis=1)]] = False
    grids = [world, *world.fine]
    step = min(g.grid.voxel for g in grids) / 2
    ts = np.arange(step, float(length.max()), step)
    # only the samples where a grid is say anything (outside every grid a sample is neither occupied nor unseen):
    # the stretch of the rays inside the coarse grid's box, which holds the finer grids
    lo = np.asarray(world.grid.lo, dtype=float)
    hi = lo + world.grid.voxel * np.asarray(world.grid.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - eye) / u, (hi - eye) / u
    t_in = np.nanmax(np.minimum(ta, tb), axis=1)
    t_out = np.nanmin(np.maximum(ta, tb), axis=1)
    inside_any = np.flatnonzero((ts >= float(t_in.min()) - step) & (ts <= float(t_out.max()) + step))
    # each grid's occupied and unseen voxels, read once for all the samples
    masks = [(g.grid, g.occupied, g.unseen) for g in grids]
    unseen_run = np.zeros(idx.size)
    first, last = (int(inside_any[0]) // 16 * 16, int(inside_any[-1]) + 1) if inside_any.size else (0, 0)
    for k0 in range(first, last, 16):  # the same chunks of 16 samples as from the first one
        tt = ts[k0 : k0 + 16]
        smp = eye + u[:, None, :] * tt[None, :, None]  # (m, k, 3)
        before = tt[None, :] < (length[:, None] - 2 * step)
        occ = np.zeros(before.shape, dtype=bool)
        uns = np.zeros(before.shape, dtype=bool)
        for grid, occupied, unseen in masks:
            ijk, inside = grid.index(smp)
            i, j, k = (np.clip(ijk[..., a], 0, grid.shape[a] - 1) for a in range(3))
            occ |= inside & occupied[i, j, k]
            uns |= inside & unseen[i, j, k]
        ok[idx[(before & occ).any(axis=1)]] = False
        unseen_run += (before & uns).sum(axis=1) * step
    ok[idx[unseen_run > NBV_UNSEEN_DEPTH]] = False
    return ok


def next_views(
    world: PerceivedWorld, region: NDArray[np.bool_], looks: list[NDArray[np.float64]], camera: Any,
    depth_range: tuple[float, float], spheres: tuple[NDArray[np.float64], NDArray[np.float64]], floor_z: float,
    n: int = NBV_VIEWS, targets: NDArray[np.float64] | None = None,
    eyes: list[tuple[NDArray[np.float64], NDArray[np.float64]]] | None = None,
    min_gain: int = NBV_MIN_GAIN,
) -> tuple[list[tuple[NDArray[np.float64], NDArray[np.float64]]], dict[str, Any]]:
    """Up to ``n`` camera positions (and the points they look at) that see the most of the unseen voxels in
    ``region`` and in the world's finer grids (``PerceivedWorld.fine``), or of the points ``targets`` (n, 3)
    where given, chosen greedily (each for the voxels the ones before it leave); see the module docstring.
    The positions are ``eyes`` where given, else :func:`candidate_eyes` round ``looks`` above ``floor_z``.
    Positions inside a blocking voxel are skipped; a view is taken only where it sees at least ``min_gain`` of
    them (of given ``targets``: ``min_gain`` or all of them, the fewer). Returns the views and what was chosen
    from what."""
    if targets is None:
        target = np.argwhere(world.unseen & region)
        pts = np.concatenate([np.asarray(world.grid.lo) + world.grid.voxel * (target + 0.5),
                              *[f.unseen_centres() for f in world.fine]])
    else:
        pts = np.asarray(targets, dtype=float).reshape(-1, 3)
    info: dict[str, Any] = {"unseen_in_region": int(pts.shape[0]), "gains": []}
    if pts.shape[0] == 0:
        return [], info
    # given targets (the cells a refusal or the approach corridor met) count however few: one unseen voxel in the
    # gripper's way refuses a grasp as well as a hundred do
    if targets is not None:
        min_gain = min(min_gain, int(pts.shape[0]))
    stride = max(1, -(-pts.shape[0] // NBV_POINTS))  # every stride-th voxel judges the views; gains scaled back
    pts = pts[::stride]
    cands = []
    for eye, look in candidate_eyes(looks, floor_z) if eyes is None else eyes:
        ijk, inside = world.grid.index(eye[None, :])
        if inside[0] and world.blocked[tuple(ijk[0])]:
            continue
        cands.append((eye, look, visible_from(world, eye, look, pts, camera, depth_range, spheres)))
    info["candidates"] = len(cands)
    left = np.ones(pts.shape[0], dtype=bool)
    chosen = []
    for _ in range(n):
        if not cands:
            break
        gains = [stride * int((v & left).sum()) for _, _, v in cands]
        k = int(np.argmax(gains))
        if gains[k] < min_gain:
            break
        eye, look, v = cands.pop(k)
        chosen.append((eye, look))
        info["gains"].append(gains[k])
        left &= ~v
    info["eyes"] = [np.round(e, 3).tolist() for e, _ in chosen]
    return chosen, info


class RayBundle:
    """The segments from each of ``eyes`` (k, 3) to each of ``points`` (n, 3), made once to be tested against many
    sets of spheres (:meth:`blocked`)."""

    def __init__(self, points: NDArray[np.float64], eyes: NDArray[np.float64]):
        d = np.asarray(points, dtype=float)[None, :, :] - np.asarray(eyes, dtype=float)[:, None, :]  # (k, n, 3)
        self.eyes = np.asarray(eyes, dtype=float)
        self.length = np.linalg.norm(d, axis=2)
        self.u = d / np.maximum(self.length, 1e-12)[:, :, None]

    def blocked(self, spheres: tuple[NDArray[np.float64], NDArray[np.float64]]) -> int:
        """How many of the segments meet one of the ``spheres`` (centres (s, 3), radii (s,))."""
        centres, radii = spheres
        if centres.size == 0 or self.length.size == 0:
            return 0
        oc = np.asarray(centres, dtype=float)[None, :, :] - self.eyes[:, None, :]  # (k, s, 3)
        proj = np.einsum("knj,ksj->kns", self.u, oc)
        t = np.clip(proj, 0.0, self.length[:, :, None])  # the segment's point nearest each centre
        d2 = np.einsum("ksj,ksj->ks", oc, oc)[:, None, :] - 2.0 * t * proj + t * t
        return int(np.any(d2 < np.asarray(radii, dtype=float)[None, None, :] ** 2, axis=2).sum())


def rays_through_spheres(
    spheres: tuple[NDArray[np.float64], NDArray[np.float64]], points: NDArray[np.float64], eyes: NDArray[np.float64]
) -> int:
    """How many of the segments from each of ``eyes`` (k, 3) to each of ``points`` (n, 3) meet one of the
    ``spheres`` (centres (s, 3), radii (s,)): how much the arm they bound stands in the way of those views."""
    return RayBundle(points, eyes).blocked(spheres)

"""What the planner was given, drawn: the perceived world (its kept points, its occupied and its unseen
blocking cells) and the planned path of the tool, in Meshcat and as the data of the ``--plot-dir`` pictures.

* :func:`cell_mesh`: the True cells of a voxel mask as one triangle mesh in the world (the faces of the
  disjoint boxes of :func:`~kejia_arm.planning.world.perceived.voxel_boxes`, which cover exactly those cells);
* :func:`tool_paths`: the tool frame's origin in the world along each segment of a plan (the joint path's
  waypoints joined by joint lines, each sampled every :data:`PATH_STEP` rad at most);
* :func:`show_perceived_in_meshcat`: the kept points (coloured by the view they came from, :data:`VIEW_COLORS`),
  the occupied cells and, where unseen space blocks, the unseen cells, under :data:`WORLD_PATH`;
* :func:`show_plan_in_meshcat`: the tool's path, one line per segment, under :data:`PLAN_PATH`.

Objects set before the recording starts stay in the scene tree, so the pick's ``--record`` file holds them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.planning.world.perceived import PerceivedWorld, voxel_boxes
from kejia_arm.system.kinematics.dh import DHParameters, fk

#: the Meshcat folder of the perceived world: ``cloud``, ``occupied``, ``unseen``
WORLD_PATH = "/perceived_world"
#: the Meshcat folder of the planned tool path: one line per segment, named as the segment
PLAN_PATH = "/planned_path"
#: largest joint step (rad) between two samples of a drawn joint line
PATH_STEP = 0.02
#: colour (RGB, 0..1) of the points of view k: ``VIEW_COLORS[k % len(VIEW_COLORS)]``
VIEW_COLORS = (
    (0.12, 0.47, 0.71), (1.0, 0.50, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.50, 0.50, 0.50), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81),
)
#: RGBA of the occupied cells and of the unseen cells that block
OCCUPIED_RGBA = (0.9, 0.35, 0.05, 0.55)
UNSEEN_RGBA = (0.45, 0.45, 0.55, 0.25)
#: RGB of the planned path's segments, in turn
PATH_COLORS = ((0.85, 0.1, 0.1), (0.1, 0.6, 0.1), (0.1, 0.2, 0.85), (0.8, 0.6, 0.0), (0.6, 0.0, 0.6))

# the 8 corners of a unit box (bit 0: x, bit 1: y, bit 2: z) and its 12 triangles, outward
_CORNERS = np.array([[(k >> 0) & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)], dtype=float)
_TRIANGLES = np.array(
    [[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
     [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]],
    dtype=np.int32,
)


def cell_mesh(world: PerceivedWorld, mask: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """The True cells of ``mask`` (the world's grid shape) as a triangle mesh: vertices (n, 3) m in W and
    faces (m, 3), 8 vertices and 12 triangles per box of :func:`voxel_boxes`."""
    lo, hi = voxel_boxes(np.asarray(mask, dtype=bool))
    g0, v = np.asarray(world.grid.lo, dtype=float), world.grid.voxel
    a, b = g0 + lo * v, g0 + hi * v  # (k, 3) box corners in W
    verts = a[:, None, :] + _CORNERS[None, :, :] * (b - a)[:, None, :]
    faces = _TRIANGLES[None, :, :] + 8 * np.arange(lo.shape[0], dtype=np.int32)[:, None, None]
    return verts.reshape(-1, 3), faces.reshape(-1, 3)


def unseen_blocking(world: PerceivedWorld) -> NDArray[np.bool_]:
    """The unseen cells that block (none where ``unseen_occupied`` is off)."""
    return world.unseen if world.unseen_occupied else np.zeros(world.grid.shape, dtype=bool)


def point_colors(world: PerceivedWorld) -> NDArray[np.float64]:
    """RGB (n, 3) in 0..1 of each kept point: its view's colour (the first colour where views are not known)."""
    view = world.point_view if world.point_view is not None else np.zeros(world.points.shape[0], dtype=np.int64)
    palette = np.asarray(VIEW_COLORS, dtype=float)
    return palette[np.asarray(view, dtype=np.int64) % len(palette)]


def joint_line_samples(path: ArrayLike, step: float = PATH_STEP) -> NDArray[np.float64]:
    """The waypoints (k, 6) joined by joint lines, each sampled so that no joint moves more than ``step`` rad."""
    P = np.asarray(path, dtype=float).reshape(-1, 6)
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:], strict=True):
        m = max(1, int(np.ceil(np.abs(b - a).max() / step)))
        out.append(a + (b - a) * (np.arange(1, m + 1)[:, None] / m))
    return np.concatenate(out)


def tool_paths(
    segments: Sequence[Any], params: DHParameters, X_WB: ArrayLike
) -> list[tuple[str, NDArray[np.float64]]]:
    """(segment name, the tool frame's origin (n, 3) m in W along it) for each segment (``.name``, ``.path``)."""
    X = np.asarray(X_WB, dtype=float)
    out = []
    for s in segments:
        Q = joint_line_samples(s.path)
        p_B = fk(params, Q)[:, :3, 3]
        out.append((str(s.name), p_B @ X[:3, :3].T + X[:3, 3]))
    return out


def _cloud(points: NDArray[np.float64], colors: NDArray[np.float64]) -> Any:
    from pydrake.perception import BaseField, Fields
    from pydrake.perception import PointCloud as DrakeCloud

    pc = DrakeCloud(len(points), Fields(BaseField.kXYZs | BaseField.kRGBs))
    pc.mutable_xyzs()[:] = points.T
    pc.mutable_rgbs()[:] = np.clip(colors * 255, 0, 255).astype(np.uint8).T
    return pc


def show_perceived_in_meshcat(meshcat: Any, world: PerceivedWorld, prefix: str = WORLD_PATH) -> list[str]:
    """Draw the perceived world: ``prefix/cloud`` (the kept points, coloured by view), ``prefix/occupied`` and
    ``prefix/unseen`` (the unseen cells that block; only where there are some), and each finer world's under
    ``prefix/fineK``. Returns the paths set."""
    from pydrake.geometry import Rgba

    set_paths = []
    if world.points.shape[0]:
        meshcat.SetObject(f"{prefix}/cloud", _cloud(world.points, point_colors(world)), point_size=0.004)
        set_paths.append(f"{prefix}/cloud")
    layers = (("occupied", world.occupied, OCCUPIED_RGBA), ("unseen", unseen_blocking(world), UNSEEN_RGBA))
    for name, mask, rgba in layers:
        if not mask.any():
            continue
        verts, faces = cell_mesh(world, mask)
        meshcat.SetTriangleMesh(
            f"{prefix}/{name}", np.asfortranarray(verts.T), np.asfortranarray(faces.T), Rgba(*rgba)
        )
        set_paths.append(f"{prefix}/{name}")
    for k, fine in enumerate(world.fine):  # the finer grids round the object and its target, each on its own
        set_paths += show_perceived_in_meshcat(meshcat, fine, f"{prefix}/fine{k}")
    return set_paths


def show_plan_in_meshcat(
    meshcat: Any, segments: Sequence[Any], params: DHParameters, X_WB: ArrayLike, prefix: str = PLAN_PATH
) -> list[str]:
    """Draw the tool's planned path, ``prefix/<segment name>`` a line each. Returns the paths set."""
    from pydrake.geometry import Rgba

    set_paths = []
    for k, (name, p) in enumerate(tool_paths(segments, params, X_WB)):
        path = f"{prefix}/{k:02d}_{name}"
        meshcat.SetLine(path, np.asfortranarray(p.T), 3.0, Rgba(*PATH_COLORS[k % len(PATH_COLORS)], 1.0))
        set_paths.append(path)
    return set_paths

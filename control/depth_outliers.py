"""Readings of one depth view that the other views saw through (issue #24).

The simulated sensor's axial noise grows steeply towards grazing incidence (``control.camera``: about 5 mm of
standard deviation at 78 deg), where most pixels read nothing; a lone reading there can stand 1-2 cm in front
of the surface it sampled. The perceived world takes every kept reading as occupied space, so one such
reading 12 mm over a box's top edge made a box obstacle in the way of every lift of cluttered_table seed 16.

:func:`drop_seen_through` removes a reading only where both hold: it is *isolated* in its own image (none of
its eight neighbours holds a reading within :data:`ISOLATED_GATE` of it), and another view's rays passed
through the point it stands for - every pixel of the 3 x 3 window that point projects to in that view reads
farther than the point by more than the carving tolerance, the rule by which the world's build counts space
as seen free. A removed reading becomes "no reading": its ray carves nothing, so no space is declared free by
the removal itself; the point's cell is free only where the other view's rays made it so. All views must show
the same scene (the arm apart, whose readings the build removes with its margin): a view taken after the
object moved would see through where it stood before.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from kejia_arm.planning.world.depth_readings import neighbour_readings
from kejia_arm.planning.world.perceived import DepthView

#: m within which a neighbouring pixel's reading supports a reading (about three times the sensor's axial
#: noise at 0.75 m at normal incidence, the smoothing's gate)
ISOLATED_GATE = 0.005


def isolated_readings(depth: NDArray[np.float64], gate: float = ISOLATED_GATE) -> NDArray[np.bool_]:
    """The valid readings (finite, > 0) none of whose eight neighbours holds a valid reading within ``gate`` (m)."""
    z, ok, window = neighbour_readings(depth, gate)
    support = np.zeros(z.shape, dtype=bool)
    for dr, dc, _, use in window:
        if (dr, dc) != (1, 1):
            support |= use
    return ok & ~support


def seen_through(view: DepthView, points: NDArray[np.float64], tol: float) -> NDArray[np.bool_]:
    """Whether ``view``'s rays passed through each of ``points`` (n, 3, W): the point projects inside the image,
    in front of the camera, and all nine pixels of the 3 x 3 window round its pixel hold readings farther than
    the point (along the optical axis) by more than ``tol`` (m)."""
    K = view.camera
    X = np.asarray(view.X_WC, dtype=float)
    p_C = (np.asarray(points, dtype=float) - X[:3, 3]) @ X[:3, :3]
    z = p_C[:, 2]
    out = np.zeros(len(z), dtype=bool)
    front = z > 1e-6
    if not front.any():
        return out
    zf = np.where(front, z, 1.0)
    col = np.rint(p_C[:, 0] / zf * K.fx + K.cx - 0.5).astype(np.int64)
    row = np.rint(p_C[:, 1] / zf * K.fy + K.cy - 0.5).astype(np.int64)
    h, w = view.depth.shape
    inside = front & (row >= 1) & (row <= h - 2) & (col >= 1) & (col <= w - 2)
    k = np.nonzero(inside)[0]
    ok = np.ones(len(k), dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            d = view.depth[row[k] + dr, col[k] + dc]
            ok &= np.isfinite(d) & (d > z[k] + tol)
    out[k] = ok
    return out


def drop_seen_through(views: list[DepthView], tol: float, gate: float = ISOLATED_GATE) -> tuple[list[DepthView], int]:
    """``views`` with each isolated reading (:func:`isolated_readings`) that another view saw through
    (:func:`seen_through` with ``tol``, m) made "no reading" (0), and how many were; views with none are
    returned as they are (the same objects); a single view has no other to be seen through by, so it is returned
    without its isolated readings being looked for.

    What is found is kept with each view (its isolated readings, the verdict of every other view on them, the
    filtered view itself), so a later build from more views only looks at the new pairs and gets back the same
    filtered view, whose readings the build keeps with it."""
    if len(views) < 2:
        return list(views), 0
    out: list[DepthView] = []
    n_drop = 0
    for i, v in enumerate(views):
        memo = v.__dict__.get("_seen_through")
        if memo is None or memo["key"] != (tol, gate):
            rows, cols = np.nonzero(isolated_readings(v.depth, gate))
            memo = v.__dict__["_seen_through"] = {"key": (tol, gate), "rows": rows, "cols": cols,
                                                  "points": v.pixel_points(rows, cols), "by": {}, "out": None}
        rows, cols = memo["rows"], memo["cols"]
        drop = np.zeros(rows.size, dtype=bool)
        if rows.size:
            for j, u in enumerate(views):
                if j == i:
                    continue
                got = memo["by"].get(id(u))
                if got is None or got[0] is not u:
                    got = memo["by"][id(u)] = (u, seen_through(u, memo["points"], tol))  # u kept: its id stays its
                drop |= got[1]
        if not drop.any():
            out.append(v)
            continue
        last = memo["out"]
        if last is None or not np.array_equal(last[0], drop):
            depth = np.array(v.depth, dtype=float)
            depth[rows[drop], cols[drop]] = 0.0
            last = memo["out"] = (drop, dataclasses.replace(v, depth=depth))
        out.append(last[1])
        n_drop += int(drop.sum())
    return out, n_drop

"""The isolated readings another view saw through (control/depth_outliers.py), on analytic depth images of a plane
(each pixel's ray intersected with the plane in closed form), checked against the plane's geometry."""

from __future__ import annotations

import numpy as np
import pytest

from kejia_arm.control.camera import look_at
from kejia_arm.control.depth_outliers import drop_seen_through, isolated_readings, seen_through
from kejia_arm.planning.perception.point_cloud import Intrinsics
from kejia_arm.planning.world.perceived import DepthView

K = Intrinsics(width=320, height=240, fx=280.0, fy=280.0, cx=160.0, cy=120.0)
#: m by which the readings of the 3 x 3 window round a point's pixel in the other view (rounded to whole pixels)
#: differ at most from its ray's own depth in these views (measured below 4 mm)
PIXEL = 0.006
TOL = 0.01


def _plane_view(eye, target, n, d0) -> DepthView:
    """The noise-free depth (along the optical axis) of the plane n.x + d0 = 0 from a camera at ``eye``."""
    X = look_at(np.asarray(eye, float), np.asarray(target, float))
    r, c = np.mgrid[0 : K.height, 0 : K.width]
    d_C = np.stack([(c + 0.5 - K.cx) / K.fx, (r + 0.5 - K.cy) / K.fy, np.ones_like(r, dtype=float)], axis=-1)
    d_W = d_C @ X[:3, :3].T
    t = -(n @ X[:3, 3] + d0) / (d_W @ n)
    return DepthView(np.where(t > 0, t, 0.0), K, X)


def _brute_isolated(z: np.ndarray, gate: float) -> np.ndarray:
    h, w = z.shape
    out = np.zeros_like(z, dtype=bool)
    for i in range(h):
        for j in range(w):
            if not z[i, j] > 0:
                continue
            near = [z[a, b] for a in range(max(0, i - 1), min(h, i + 2)) for b in range(max(0, j - 1), min(w, j + 2))
                    if (a, b) != (i, j) and z[a, b] > 0 and abs(z[a, b] - z[i, j]) <= gate]
            out[i, j] = not near
    return out


def test_isolated_readings_match_a_loop_over_the_neighbours() -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        z = np.where(rng.random((17, 23)) < 0.35, rng.uniform(0.7, 0.73, (17, 23)), 0.0)
        assert np.array_equal(isolated_readings(z, 0.005), _brute_isolated(z, 0.005))


def _two_views():
    n = np.array([0.0, 0.0, 1.0])  # the table z = 0
    a = _plane_view([0.5, 0.0, 0.7], [0.0, 0.0, 0.0], n, 0.0)
    b = _plane_view([0.0, 0.5, 0.7], [0.0, 0.0, 0.0], n, 0.0)
    return n, a, b


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_only_isolated_readings_in_front_of_what_the_other_view_saw_are_dropped(seed: int) -> None:
    """Seeded lone readings moved along their rays by -3..+3 cm (off the plane, in front or behind), the pixels
    round each made "no reading": those the other view saw through by more than the tolerance are removed,
    those behind the plane (which no ray can have crossed) or within the tolerance in front are kept, and so
    is every reading of the plane itself."""
    n, a, b = _two_views()
    rng = np.random.default_rng(seed)
    za = a.depth.copy()
    picks = []
    for _ in range(60):
        r, c = int(rng.integers(3, K.height - 3)), int(rng.integers(3, K.width - 3))
        if any(abs(r - r0) < 4 and abs(c - c0) < 4 for r0, c0, _ in picks):
            continue
        za[r - 1 : r + 2, c - 1 : c + 2] = 0.0
        shift = float(rng.uniform(-0.03, 0.03))
        za[r, c] = a.depth[r, c] * (1.0 + shift / np.linalg.norm(a.pixel_points(np.array([r]), np.array([c]))[0]
                                                               - a.X_WC[:3, 3]))
        picks.append((r, c, shift))
    va = DepthView(za, K, a.X_WC)
    out, dropped = drop_seen_through([va, b], TOL)
    assert out[1] is b  # the plane's own readings in b are not isolated
    removed = (va.depth > 0) & ~(out[0].depth > 0)
    assert dropped == int(removed.sum())
    kept_plane = (za > 0) & np.isclose(za, a.depth)
    assert not (removed & kept_plane).any()
    tally = {"removed": 0, "kept": 0}
    for r, c, _shift in picks:
        p = va.pixel_points(np.array([r]), np.array([c]))[0]
        height = float(p @ n)  # in front of the table for b's rays where above it
        # b's ray through p meets the table farther on by height / cos(b's ray to the normal) along the ray
        ray = p - b.X_WC[:3, 3]
        ahead_axial = height / abs(ray @ n / np.linalg.norm(ray)) * (ray @ b.X_WC[:3, 2]) / np.linalg.norm(ray)
        visible = bool(seen_through(b, p[None], -1.0)[0])  # in b's image with a reading round it
        if not visible:
            assert not removed[r, c]
        elif ahead_axial > TOL + PIXEL:
            assert removed[r, c], (r, c, height, ahead_axial)
            tally["removed"] += 1
        elif ahead_axial < TOL - PIXEL:  # behind the table too (ahead < 0)
            assert not removed[r, c], (r, c, height, ahead_axial)
            tally["kept"] += 1
    assert tally["removed"] >= 5 and tally["kept"] >= 5, tally  # both verdicts are exercised


def test_a_cluster_of_readings_is_kept_and_one_view_alone_changes_nothing() -> None:
    _, a, b = _two_views()
    za = a.depth.copy()
    za[20:23, 30:33] -= 0.05  # a 3 x 3 patch 5 cm nearer: a small thing, not a lone reading
    va = DepthView(za, K, a.X_WC)
    out, dropped = drop_seen_through([va, b], TOL)
    assert dropped == 0 and out[0] is va
    za[40, 50] -= 0.05
    za[39:42, 49:52] = np.where(np.arange(9).reshape(3, 3) == 4, za[39:42, 49:52], 0.0)
    lone = DepthView(za, K, a.X_WC)
    assert drop_seen_through([lone], TOL) == ([lone], 0)
    out, dropped = drop_seen_through([lone, b], TOL)
    assert dropped == 1 and out[0].depth[40, 50] == 0.0


def test_a_second_call_gives_back_the_same_filtered_views() -> None:
    """The build keeps its readings with a view: the filter gives the same filtered view object while what it
    drops is the same, a new one when a further view drops more."""
    n, a, b = _two_views()
    za = a.depth.copy()
    za[39:42, 49:52] = 0.0
    za[40, 50] = a.depth[40, 50] - 0.05
    za[69:72, 79:82] = 0.0
    za[70, 80] = a.depth[70, 80] - 0.05
    lone = DepthView(za, K, a.X_WC)
    first, n1 = drop_seen_through([lone, b], TOL)
    again, n2 = drop_seen_through([lone, b], TOL)
    assert n1 == n2 >= 1 and again[0] is first[0] and again[1] is b
    c = _plane_view([-0.5, 0.0, 0.7], [0.0, 0.0, 0.0], n, 0.0)
    more, n3 = drop_seen_through([lone, b, c], TOL)
    assert n3 >= n1 and (more[0] is first[0]) == (n3 == n1)

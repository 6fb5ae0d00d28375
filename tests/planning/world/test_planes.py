"""The large flat surfaces of a point cloud as thin boxes (planning/world/planes.py), on seeded synthetic clouds:
plates in random poses with depth noise like the camera's (along the line of sight, 2 mm sigma) among small
clutter. Tolerances: the normal within 2 deg; the true face never more than 1 mm in front of the box's face nor
more than 3 sigma + 1 mm behind it; every true face point inside the box grown by 1 mm across the plane and
THIN_CELL in it (the search reads one point a THIN_CELL cube, so a rim up to that wide may stay to the voxels); the
extents within 2 THIN_CELL of the truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kejia_arm.errors import InputError
from kejia_arm.planning.world import planes
from kejia_arm.planning.world.planes import accounted_shape, find_boards

SIGMA = 0.002


def _frame(rng: np.random.Generator) -> np.ndarray:
    """A random rotation."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _plate(rng, size, R, c, eye, spacing=0.006):
    """Noise-free points of a plate's face (its normal R[:, 2], toward ``eye``) and the same seen with noise along
    the line of sight from ``eye``."""
    a = np.arange(-size[0] / 2, size[0] / 2 + 1e-9, spacing)
    b = np.arange(-size[1] / 2, size[1] / 2 + 1e-9, spacing)
    A, B = np.meshgrid(a, b, indexing="ij")
    true = c + A.reshape(-1, 1) * R[:, 0] + B.reshape(-1, 1) * R[:, 1]
    ray = true - eye
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    return true, true + rng.normal(0.0, SIGMA, (len(true), 1)) * ray


def _clutter(rng, centre, n_objects):
    """Points of small cubes (edges 2-8 cm) round ``centre``, with noise."""
    out = []
    for _ in range(n_objects):
        e = rng.uniform(0.02, 0.08)
        c = centre + rng.uniform(-0.3, 0.3, 3)
        p = rng.uniform(-e / 2, e / 2, (300, 3))
        ax = rng.integers(0, 3, 300)
        p[np.arange(300), ax] = np.sign(rng.normal(size=300)) * e / 2  # on the cube's faces
        out.append(c + p @ _frame(rng).T + rng.normal(0.0, SIGMA, (300, 3)))
    return np.concatenate(out) if out else np.zeros((0, 3))


def _local(board, p):
    return (p - board.X[:3, 3]) @ board.X[:3, :3]


@pytest.mark.parametrize("seed", range(100))
def test_a_plate_is_found_where_it_is_and_its_box_holds_its_face(seed: int) -> None:
    rng = np.random.default_rng([seed, 13])
    R = _frame(rng)
    size = rng.uniform(planes.MIN_EXTENT + 0.03, 0.5, 2)
    c = rng.uniform(-0.3, 0.3, 3)
    eye = c + R[:, 2] * rng.uniform(0.6, 1.2) + R[:, 0] * rng.uniform(-0.3, 0.3)
    true, seen = _plate(rng, size, R, c, eye)
    clutter = _clutter(rng, c + 0.25 * R[:, 2], int(rng.integers(0, 6)))
    # the clutter stands in front of the plate, never on it
    clutter = clutter[(clutter - c) @ R[:, 2] > 0.03]
    pts = np.concatenate([seen, clutter])
    boards = find_boards(pts, eye[None, :])
    assert len(boards) == 1, [b.box.size for b in boards]
    b = boards[0]
    angle = np.degrees(np.arccos(min(1.0, float(b.normal @ R[:, 2]))))
    assert angle < 2.0  # and toward the eye
    loc = _local(b, true)
    half = np.asarray(b.box.size) / 2
    face = loc[:, 2] - half[2]  # > 0: the true face in front of the box's
    assert face.max() <= 0.001 and face.min() >= -(3 * SIGMA + 0.001), (face.min(), face.max())
    assert np.all(np.abs(loc[:, :2]) <= half[:2] + planes.THIN_CELL)
    np.testing.assert_allclose(sorted(b.extent), sorted(size), atol=2 * planes.THIN_CELL)
    assert b.box.size[2] == pytest.approx(planes.BOARD_THICKNESS + 2 * max(b.spread, planes.MIN_OFFSET))


@pytest.mark.parametrize("seed", range(100))
def test_a_board_seen_from_both_sides_is_two_boxes_that_meet_inside_it(seed: int) -> None:
    """A 2 cm board seen from either side: two boxes, each from its face to the other's; together they hold the
    board (every point of it, sampled through its thickness, within 1 mm of one of them), neither reaches more than
    1 mm + 3 sigma past the other face."""
    rng = np.random.default_rng([seed, 14])
    R = _frame(rng)
    size = rng.uniform(0.2, 0.45, 2)
    c = rng.uniform(-0.3, 0.3, 3)
    t = 0.02
    front_eye, back_eye = c + 0.8 * R[:, 2], c - 0.8 * R[:, 2]
    top_true, top = _plate(rng, size, R, c + (t / 2) * R[:, 2], front_eye)
    Rb = R @ np.diag([1.0, -1.0, -1.0])
    _, bottom = _plate(rng, size, Rb, c - (t / 2) * R[:, 2], back_eye)
    pts = np.concatenate([top, bottom])
    eyes = np.concatenate([np.tile(front_eye, (len(top), 1)), np.tile(back_eye, (len(bottom), 1))])
    boards = find_boards(pts, eyes)
    # one box a face; on about 1 in 30 draws a face's cells part in two patches, each its own box on that face's
    # plane (the bounds below hold for every box)
    assert len(boards) >= 2
    for b in boards:
        assert abs(float(np.asarray(b.X)[:3, 2] @ R[:, 2])) > math.cos(math.radians(3.0))
    inside = np.zeros(len(top_true), dtype=bool)
    for z in np.linspace(-t / 2, t / 2, 5):
        q = top_true - (t / 2 - z) * R[:, 2]
        inside[:] = False
        for b in boards:
            loc = _local(b, q)
            half = np.asarray(b.box.size) / 2
            inside |= np.all(np.abs(loc) <= half + [planes.THIN_CELL, planes.THIN_CELL, 0.001], axis=1)
        assert inside.all(), z
    for b in boards:
        assert b.box.size[2] <= t + 2 * (3 * SIGMA + 0.001)


@pytest.mark.parametrize("seed", range(12))
def test_small_objects_make_no_board(seed: int) -> None:
    rng = np.random.default_rng([seed, 15])
    pts = _clutter(rng, np.zeros(3), int(rng.integers(3, 12)))
    assert find_boards(pts, np.array([[0.0, 0.0, 1.5]])) == []


@pytest.mark.parametrize("seed", range(8))
def test_a_narrow_strip_or_a_sparse_patch_is_no_board(seed: int) -> None:
    """A strip narrower than the least extent, and a plate whose points fill only scattered spots of it (no
    connected patch as large), make no board."""
    rng = np.random.default_rng([seed, 16])
    R = _frame(rng)
    c = np.zeros(3)
    eye = c + R[:, 2]
    _, strip = _plate(rng, (0.4, planes.MIN_EXTENT * 0.6), R, c, eye)
    assert find_boards(strip, eye[None, :]) == []
    _, plate = _plate(rng, (0.4, 0.4), R, c, eye)
    cells = np.floor((plate - c) @ R[:, :2] / 0.05).astype(int)
    spots = plate[(cells[:, 0] % 3 == 0) & (cells[:, 1] % 3 == 0)]  # 5 cm spots 10 cm apart
    assert find_boards(spots, eye[None, :]) == []


@pytest.mark.parametrize("seed", range(6))
def test_the_accounted_space_of_the_replaced_shape_stays_within_the_boards_rectangle(seed: int) -> None:
    """Seeded points within margin + half-diagonal of the shape :func:`accounted_shape` gives (the voxel centres the
    perceived world counts as accounted for) that lie behind the board's face lie within its rectangle shrunk by a
    half-diagonal (1e-9) and no deeper behind the face than the box or margin + half-diagonal + 1 mm: the space the
    box leaves out is a band behind it that only blocked (unseen) space or kept readings reach
    (planes.accounted_shape)."""
    from kejia_arm.planning.world.perceived import shape_distance

    rng = np.random.default_rng([seed, 17])
    R = _frame(rng)
    c = rng.uniform(-0.3, 0.3, 3)
    eye = c + R[:, 2]
    _, pts = _plate(rng, rng.uniform(0.2, 0.4, 2), R, c, eye)
    (b,) = find_boards(pts, eye[None, :])
    margin, h = 0.015, 0.01 * np.sqrt(3)
    shape, X = accounted_shape(b, margin, h)
    half = np.asarray(b.box.size) / 2
    q = b.X[:3, 3] + (rng.uniform(-1.5, 1.5, (20000, 3)) * (half + [0, 0, 0.05])) @ b.X[:3, :3].T
    near = shape_distance(q, shape, X) <= margin + h
    loc = _local(b, q[near])
    behind = loc[:, 2] <= half[2]  # the grown shape also reaches in front of the face: that space is seen
    assert behind.sum() > 100
    # a voxel with its centre there has its whole cube (half a diagonal round it) within the rectangle
    assert np.all(np.abs(loc[behind, :2]) <= half[:2] - h + 1e-9)
    depth = half[2] - loc[behind, 2]
    assert depth.max() <= max(b.box.size[2], margin + h + 0.001) + 1e-9


def test_bad_input_is_one_error() -> None:
    with pytest.raises(InputError, match="one eye a point"):
        find_boards(np.zeros((10, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="finite"):
        find_boards(np.full((10, 3), np.nan), np.zeros((1, 3)))
    with pytest.raises(InputError, match="min_fill"):
        find_boards(np.zeros((10, 3)), np.zeros((1, 3)), min_fill=1.5)
    assert find_boards(np.zeros((0, 3)), np.zeros((1, 3))) == []

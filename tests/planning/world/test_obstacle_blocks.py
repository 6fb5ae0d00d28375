"""``Obstacles`` and ``BoxBlock``: a sequence of single obstacles and box blocks reads as the tuple of obstacles it
stands for (length, every index, negative ones, slices, iteration, ``+`` with tuples on either side, pickling), a
block's obstacles are the ones ``axis_aligned_boxes`` makes of its corners, its bounds are theirs within an ulp, it
is grown as ``grown_shape`` grows each box, nothing is made until asked for, and bad input is refused in one line."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from kejia_arm.errors import InputError
from kejia_arm.planning.world.broad_phase import SLACK, obstacle_spheres, obstacles_near
from kejia_arm.planning.world.obstacle_blocks import BoxBlock, Obstacles, map_obstacles, obstacle_parts
from kejia_arm.planning.world.perceived import grown_perceived
from kejia_arm.planning.world.scene import Box, Cylinder, Obstacle, axis_aligned_boxes, grown_shape, load_scene, pose

COLOR = (0.2, 0.4, 0.6, 0.8)


def _same(a: Obstacle, b: Obstacle) -> bool:
    return (a.name, a.shape, a.color, a.bound) == (b.name, b.shape, b.color, b.bound) and np.array_equal(a.X_WG, b.X_WG)


def _random_parts(rng: np.random.Generator) -> tuple[list[object], list[Obstacle]]:
    """Seeded parts (single obstacles, tuples of them, blocks, empty blocks, nested sequences) and the plain list of
    obstacles they stand for."""
    parts: list[object] = []
    plain: list[Obstacle] = []
    for k in range(int(rng.integers(1, 7))):
        u = rng.integers(4)
        if u == 0:
            o = Obstacle(f"s{k}", Cylinder(0.01, 0.1), pose(rng.uniform(-1, 1, 3)))
            parts.append(o)
            plain.append(o)
        elif u == 1:
            t = tuple(Obstacle(f"t{k}_{j}", Box((0.1, 0.1, 0.1)), pose(rng.uniform(-1, 1, 3))) for j in range(3))
            parts.append(t)
            plain += t
        else:
            m = int(rng.integers(0, 40))
            lo = rng.uniform(-1, 1, (m, 3))
            hi = lo + rng.uniform(0, 0.1, (m, 3))
            b = BoxBlock.from_corners(f"b{k}", lo, hi, COLOR)
            parts.append(Obstacles(b) if u == 3 else b)
            plain += axis_aligned_boxes(f"b{k}", lo, hi, COLOR)
    return parts, plain


def test_obstacles_read_as_the_tuple_they_stand_for(rng: np.random.Generator) -> None:
    for _ in range(300):
        parts, plain = _random_parts(rng)
        obs = Obstacles(*parts)
        assert len(obs) == len(plain) and bool(obs) == bool(plain)
        assert all(_same(a, b) for a, b in zip(obs, plain, strict=True))
        for k in range(-len(plain), len(plain)):
            assert _same(obs[k], plain[k])
        for k in (len(plain), -len(plain) - 1):
            with pytest.raises(IndexError):
                obs[k]
        s = slice(int(rng.integers(-3, 5)), int(rng.integers(-3, 50)), int(rng.choice([1, 2, -1])))
        assert [o.name for o in obs[s]] == [o.name for o in plain[s]]
        extra = (Obstacle("extra", Box((1.0, 1.0, 1.0)), np.eye(4)),)
        assert [o.name for o in extra + obs] == ["extra", *[o.name for o in plain]]
        assert [o.name for o in obs + extra + obs] == [o.name for o in (*plain, *extra, *plain)]
        back = pickle.loads(pickle.dumps(obs))
        assert all(_same(a, b) for a, b in zip(back, plain, strict=True))
        # the parts: the singles joined, each block whole, in order, and the starts where each begins
        starts = [s for s, _ in obstacle_parts(obs)]
        assert starts == sorted(starts) and all(len(p) for _, p in obstacle_parts(obs))


def test_a_block_is_not_made_until_asked_for_and_its_bounds_are_its_obstacles(rng: np.random.Generator) -> None:
    base = load_scene("cluttered_table")
    lo = rng.uniform([0.0, -0.6, 0.3], [0.8, 0.6, 0.8], (2000, 3))
    hi = lo + rng.uniform(0.0, 0.04, (2000, 3))
    block = BoxBlock.from_corners("perceived_x", lo, hi, COLOR)
    scene = dataclasses.replace(base, obstacles=Obstacles(base.obstacles, block))
    centres, radii = obstacle_spheres(scene)
    near = obstacles_near(scene, [0.3, 0.0, 0.5], 0.2)
    assert block._made is None  # the broad phase read the arrays
    made = axis_aligned_boxes("perceived_x", lo, hi, COLOR)
    n0 = len(base.obstacles)
    want = np.array([o.bound for o in made])
    assert np.array_equal(centres[n0:], want[:, :3])
    # the broad phase's radius: the bound's (within a few ulps) plus its slack, never below the bound
    assert np.allclose(radii[n0:] - SLACK, want[:, 3], rtol=1e-15, atol=0) and np.all(radii[n0:] > want[:, 3])
    plain = dataclasses.replace(base, obstacles=(*base.obstacles, *made))
    assert near == obstacles_near(plain, [0.3, 0.0, 0.5], 0.2) and len(near) > 50
    assert all(_same(a, b) for a, b in zip(block.obstacles(), made, strict=True))
    assert block.obstacles() is block.obstacles()  # made once and kept


def test_grown_blocks_are_the_boxes_grown_one_by_one(rng: np.random.Generator) -> None:
    """``grown_perceived`` of a scene with blocks: the perceived blocks' boxes are each box grown by
    ``grown_shape`` (the same numbers), other blocks and the support stay as they are; ``map_obstacles`` keeps the
    blocks as blocks."""
    base = load_scene("table_pick")
    lo = rng.uniform(-0.5, 0.5, (300, 3))
    hi = lo + rng.uniform(0.001, 0.05, (300, 3))
    grown_block = BoxBlock.from_corners("perceived_fine0", lo, hi, COLOR)
    other = BoxBlock.from_corners("kept", lo, hi, COLOR)
    support = Obstacle("perceived_support", Box((0.5, 0.5, 0.02)), pose([0.3, 0, 0.3]))
    board = Obstacle("perceived_board0", Box((0.3, 0.01, 0.2)), pose([0.3, 0.2, 0.4]))
    scene = dataclasses.replace(base, obstacles=Obstacles(support, board, grown_block, other))
    m = 0.007
    got = grown_perceived(scene, m)
    assert isinstance(got.obstacles, Obstacles) and len(got.obstacles.blocks()) == 2
    plain = grown_perceived(dataclasses.replace(scene, obstacles=tuple(scene.obstacles)), m)
    assert isinstance(plain.obstacles, tuple)
    assert all(_same(a, b) for a, b in zip(got.obstacles, plain.obstacles, strict=True))
    for a, b in zip(got.obstacles, scene.obstacles, strict=True):
        if b.name.startswith("perceived_") and b.name != "perceived_support":
            assert a.shape == grown_shape(b.shape, m) and np.array_equal(a.X_WG, b.X_WG)  # type: ignore[arg-type]
        else:
            assert _same(a, b)
    same = map_obstacles(scene.obstacles, lambda o: o)
    assert [b for _, b in same.blocks()] == [grown_block, other]


@pytest.mark.parametrize(
    "lo, hi, color, what",
    [
        (np.zeros((3, 2)), np.ones((3, 2)), COLOR, "two \\(n, 3\\) arrays"),
        (np.zeros((3, 3)), np.ones((4, 3)), COLOR, "corners of shapes"),
        (np.zeros((3, 3)), np.full((3, 3), np.nan), COLOR, "must be finite"),
        (np.ones((3, 3)), np.zeros((3, 3)), COLOR, "size is negative"),
        (np.zeros((3, 3)), np.ones((3, 3)), (1.0, 1.0, 2.0, 1.0), "colour must be 4 numbers"),
    ],
)
def test_bad_blocks_are_refused(lo, hi, color, what) -> None:
    with pytest.raises(InputError, match=what):
        BoxBlock.from_corners("b", lo, hi, color)


def test_a_block_keeps_its_own_arrays() -> None:
    lo, hi = np.zeros((2, 3)), np.ones((2, 3))
    b = BoxBlock.from_corners("b", lo, hi, COLOR)
    lo[:] = 5.0
    assert np.array_equal(b.centres, np.full((2, 3), 0.5))
    with pytest.raises(ValueError):
        b.centres[0, 0] = 1.0  # read only
    with pytest.raises(InputError, match="holds obstacles"):
        Obstacles([1, 2])  # type: ignore[list-item]
    for bad in (None, 3.0, "box", b"box"):
        with pytest.raises(InputError, match="is made of obstacles"):
            Obstacles(bad)  # type: ignore[arg-type]


def test_an_obstacle_asked_for_alone_is_the_one_the_block_makes(rng: np.random.Generator) -> None:
    """Indexing a block's obstacles one at a time makes only those (the same obstacle as the whole block's), and
    the block made afterwards holds those very objects; ``singles`` walks the single obstacles only."""
    lo = rng.uniform(-1, 1, (50, 3))
    hi = lo + rng.uniform(0, 0.1, (50, 3))
    block = BoxBlock.from_corners("p", lo, hi, COLOR)
    support = Obstacle("perceived_support", Box((1.0, 1.0, 0.02)), np.eye(4))
    obs = Obstacles(support, block)
    picked = {k: obs[1 + k] for k in (0, 7, 49)}
    assert block._made is None and sorted(block._single) == [0, 7, 49]
    made = axis_aligned_boxes("p", lo, hi, COLOR)
    for k, o in picked.items():
        assert _same(o, made[k])
        assert block.obstacles()[k] is o
    assert all(_same(a, b) for a, b in zip(block.obstacles(), made, strict=True))
    assert list(obs.singles()) == [support]
    for k in (-1, 50):
        with pytest.raises(IndexError, match="out of range"):
            BoxBlock.from_corners("q", lo, hi, COLOR).obstacle(k)

"""Box blocks in the collision model: a scene whose boxes come as arrays (``Obstacles`` with ``BoxBlock`` s) gives
the model the environment that the same boxes given one by one (a tuple of the obstacles the blocks stand for) give:
the same entry names in the same order, the same kernel tables bit for bit, and the same verdicts of every path
(kernel, numpy culling, plain FCL, the colliding pairs, distances) at thousands of seeded configurations, also after
attaching and detaching an object and taking a box out by name; the blocks' obstacles are never made for it; and the
environment's edits (insert, remove) keep the order a plain list would."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kejia_arm.planning.collision import kernel_pack
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.collision.environment import EnvBlock, EnvEntry, Environment
from kejia_arm.planning.world.obstacle_blocks import BoxBlock, Obstacles
from kejia_arm.planning.world.scene import Box, Cylinder, Obstacle, Sphere, load_scene, pose
from tests.planning.collision.test_collision import _near_contact, _random_q


def _blocks(rng: np.random.Generator, n: int) -> list[BoxBlock]:
    """Seeded blocks of small boxes round the arm's workspace (some out of its reach), one of them of thin boxes."""
    out = []
    for k, (m, thin) in enumerate(((n, False), (n // 2, True), (n // 3, False))):
        lo = rng.uniform([-0.3, -0.7, 0.0], [1.2, 0.7, 0.9], (m, 3))
        size = rng.uniform(0.004, 0.03, (m, 3))
        if thin:
            size[:, rng.integers(3)] = rng.uniform(1e-4, 2e-3, m)
        out.append(BoxBlock.from_corners(f"perceived_b{k}", lo, lo + size, (0.5, 0.5, 0.5, 1.0)))
    far = rng.uniform([3.0, 3.0, 0.0], [4.0, 4.0, 1.0], (20, 3))  # beyond the broad phase's radius
    out.append(BoxBlock.from_corners("perceived_far", far, far + 0.02, (0.5, 0.5, 0.5, 1.0)))
    return out


def _scenes(rng: np.random.Generator, n: int = 150):
    base = load_scene("table_pick")
    singles = (
        Obstacle("post", Cylinder(0.02, 0.3), pose([0.45, 0.25, 0.45])),
        Obstacle("ball", Sphere(0.04), pose([0.35, -0.3, 0.55])),
        Obstacle("plate", Box((0.1, 0.2, 0.01)), pose([0.5, 0.0, 0.7], [0.3, 0.2, 0.1])),
    )
    blocks = _blocks(rng, n)
    lazy = Obstacles(base.obstacles, blocks[0], singles[:2], blocks[1], blocks[2], singles[2:], blocks[3])
    plain = tuple(lazy)  # the same obstacles, one by one
    for b in blocks:
        b._made = None  # made by tuple(lazy): forgotten, so that the models below must not make them
    return (dataclasses.replace(base, obstacles=lazy), dataclasses.replace(base, obstacles=plain), blocks)


def _same_tables(a: CollisionModel, b: CollisionModel) -> None:
    for x, y in zip(kernel_pack._obstacle_tables(a), kernel_pack._obstacle_tables(b), strict=True):
        assert x.dtype == y.dtype and np.array_equal(x, y)


def test_blocks_give_the_environment_and_verdicts_of_the_boxes_one_by_one(rng: np.random.Generator) -> None:
    lazy_scene, plain_scene, blocks = _scenes(rng)
    lazy, plain = CollisionModel(lazy_scene), CollisionModel(plain_scene)
    assert lazy._env.has_blocks() and not plain._env.has_blocks()
    assert lazy.environment_names == plain.environment_names
    assert len(lazy._far) >= 20 and lazy._far == plain._far  # the far block, and boxes out of reach
    _same_tables(lazy, plain)
    assert all(b._made is None for b in blocks)  # the model read the arrays: no obstacle of a block was made
    Q = _random_q(plain, rng, 3000)
    v_plain = plain.in_collision_batch(Q)
    assert 0.1 < v_plain.mean() < 0.95  # both verdicts are common
    assert np.array_equal(lazy.in_collision_batch(Q), v_plain)
    assert [lazy.in_collision(q) for q in Q[:500]] == v_plain[:500].tolist()
    assert np.array_equal(lazy.in_collision_batch_numpy(Q[:500]), v_plain[:500])
    edge = _near_contact(plain, rng, Q[:300], v_plain[:300], 40)  # within 1e-7 rad of contact: FCL decides
    assert [lazy.in_collision(q) for q in edge] == [plain.in_collision(q) for q in edge]
    assert [lazy.in_collision_fcl(q) for q in edge] == [plain.in_collision_fcl(q) for q in edge]
    for q in Q[:60]:
        assert lazy.check(q).pairs == plain.check(q).pairs
    for q in Q[:3]:
        da, db = lazy.distances(q), plain.distances(q)
        assert [(p.link, p.other) for p in da] == [(p.link, p.other) for p in db]
        assert np.allclose([p.distance for p in da], [p.distance for p in db], rtol=0, atol=1e-12)
    assert all(b._made is None for b in blocks)  # FCL's entries come from the block's arrays too


def test_blocks_follow_the_model_edits(rng: np.random.Generator) -> None:
    """Attach and detach (the object leaves and comes back to its place), a touch naming a box, taking boxes out by
    name (a block parted round each): names, tables and verdicts stay those of the model given the boxes one by
    one."""
    lazy_scene, plain_scene, blocks = _scenes(rng, 200)
    lazy, plain = CollisionModel(lazy_scene), CollisionModel(plain_scene)
    Q = _random_q(plain, rng, 800)
    obj = lazy_scene.objects[0].name
    X_TO = pose([0, 0, 0.05])
    names = [n for n in plain.environment_names if n.startswith("perceived_b")]
    gone = [names[0], names[len(names) // 2], names[-1]]
    touched = names[len(names) // 3]
    steps = [
        lambda m: m.attach(obj, X_TO),
        lambda m: m.set_allowed_touches({("link6", touched)}),
        lambda m: m.detach(),
        lambda m: m.remove_environment_object(gone[0]),
        lambda m: m.remove_environment_object(gone[1]),
        lambda m: m.allow_touch(None),
        lambda m: m.remove_environment_object(gone[2]),
    ]
    for step in steps:
        step(lazy)
        step(plain)
        assert lazy.environment_names == plain.environment_names
        _same_tables(lazy, plain)
        assert np.array_equal(lazy._g_env_pairs, plain._g_env_pairs)
        assert np.array_equal(lazy.in_collision_batch(Q), plain.in_collision_batch(Q))
    assert not set(gone) & set(lazy.environment_names)


def test_environment_edits_keep_a_lists_order(rng: np.random.Generator) -> None:
    """Seeded runs of inserts (anywhere, also inside a block), removals by position and by name and appends: the
    entries' names stay those of a plain list edited the same way, and each position gives the same entry."""
    block = BoxBlock.from_corners("b", np.zeros((30, 3)), np.ones((30, 3)), (1.0, 1.0, 1.0, 1.0))

    def single(name: str) -> EnvEntry:
        return EnvEntry(name, Box((1.0, 1.0, 1.0)), np.eye(4), 0, np.full(3, 0.5), np.zeros(3))

    for trial in range(200):
        env, ref = Environment(), []
        env.append(single("s0"))
        ref.append("s0")
        env.add_block(EnvBlock(block, np.arange(0, 30, 1 + trial % 3)))
        ref += [f"b_{k}" for k in range(0, 30, 1 + trial % 3)]
        for step in range(12):
            op = rng.integers(4)
            if op == 0:
                k = int(rng.integers(-2, len(ref) + 3))
                env.insert(k, single(f"x{step}"))
                ref.insert(k, f"x{step}")
            elif op == 1 and ref:
                k = int(rng.integers(len(ref)))
                env.remove_at(k)
                del ref[k]
            elif op == 2 and ref:
                name = ref[int(rng.integers(len(ref)))]
                env.remove_named(name)
                ref = [r for r in ref if r != name]
            else:
                env.append(single(f"a{step}"))
                ref.append(f"a{step}")
            assert env.names() == ref and [e.name for e in env] == ref and len(env) == len(ref)
            for k in range(len(ref)):
                assert env[k].name == ref[k] and env.position(ref[k]) == ref.index(ref[k])
        assert env.position("nope") is None and env.position("b_x") is None and env.position("b_01") is None
    with pytest.raises(IndexError):
        Environment()[0]


def test_names_that_only_look_like_a_boxs_are_not_found() -> None:
    """A box is found by its name as the model writes it; other digits, signs, leading zeros, another block's prefix
    and names past the block's boxes find nothing (and raise nothing)."""
    block = BoxBlock.from_corners("perceived", np.zeros((12, 3)), np.ones((12, 3)), (1.0, 1.0, 1.0, 1.0))
    b = EnvBlock(block, np.array([0, 3, 11]))
    assert [b.find(n) for n in ("perceived_0", "perceived_3", "perceived_11")] == [0, 1, 2]
    for name in ("perceived_1", "perceived_12", "perceived_03", "perceived_+3", "perceived_-3", "perceived_\u00b3",
                 "perceived_\u0663", "perceived_", "perceived", "perceived_unseen_3", "other_3", ""):
        assert b.find(name) is None, name

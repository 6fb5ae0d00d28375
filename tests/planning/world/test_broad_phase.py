"""The scene's broad phase: its spheres contain the obstacles, and no obstacle near a ball is missed (FCL's
distances the reference); the collision model leaves out only what the arm cannot reach and takes it back
when a state reaches farther."""

from __future__ import annotations

import dataclasses
import math

import fcl
import numpy as np

from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.collision.fcl_geometry import fcl_geometry
from kejia_arm.planning.world.broad_phase import obstacle_spheres, obstacles_near
from kejia_arm.planning.world.scene import Box, Cylinder, Mesh, Obstacle, Scene, Sphere, load_scene, pose
from kejia_arm.system.kinematics.dh import fk


def _cube_mesh(scale: float) -> Mesh:
    from pathlib import Path

    V = scale * np.array([[x, y, z] for x in (-1, 2) for y in (-1, 1) for z in (0, 1.5)], dtype=float)
    return Mesh(Path("cube.obj"), 1.0, V)


def _random_obstacles(rng: np.random.Generator, k: int, spread: float) -> tuple[Obstacle, ...]:
    out = []
    for i in range(k):
        kind = i % 4
        shape = (
            Box(tuple(rng.uniform(0.01, 0.3, 3))),
            Cylinder(float(rng.uniform(0.01, 0.2)), float(rng.uniform(0.01, 0.5))),
            Sphere(float(rng.uniform(0.01, 0.2))),
            _cube_mesh(float(rng.uniform(0.02, 0.1))),
        )[kind]
        out.append(Obstacle(f"o{i}", shape, pose(rng.uniform(-spread, spread, 3), rng.uniform(-np.pi, np.pi, 3))))
    return tuple(out)


def _surface_points(ob: Obstacle, rng: np.random.Generator, n: int = 200) -> np.ndarray:
    """Points of the shape's surface in W (a box's and a mesh's corners among them)."""
    s = ob.shape
    if isinstance(s, Box):
        h = np.asarray(s.size) / 2
        P = rng.uniform(-1, 1, (n, 3))
        P[np.arange(n), rng.integers(0, 3, n)] = rng.choice([-1.0, 1.0], n)
        P = np.vstack([P, [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]]) * h
    elif isinstance(s, Cylinder):
        a = rng.uniform(0, 2 * np.pi, n)
        P = np.column_stack([s.radius * np.cos(a), s.radius * np.sin(a), rng.choice([-1, 1], n) * s.length / 2])
    elif isinstance(s, Sphere):
        u = rng.normal(size=(n, 3))
        P = s.radius * u / np.linalg.norm(u, axis=1, keepdims=True)
    else:
        P = s.vertices
    return P @ ob.X_WG[:3, :3].T + ob.X_WG[:3, 3]


def _scene_with(obstacles: tuple[Obstacle, ...], base: Scene | None = None) -> Scene:
    base = base or load_scene("table_pick")
    return dataclasses.replace(base, obstacles=tuple(base.obstacles) + obstacles)


def test_spheres_contain_every_obstacle() -> None:
    rng = np.random.default_rng(3)
    scene = _scene_with(_random_obstacles(rng, 80, 1.0))
    C, R = obstacle_spheres(scene)
    assert C.shape == (len(scene.obstacles), 3)
    for ob, c, r in zip(scene.obstacles, C, R, strict=True):
        d = np.linalg.norm(_surface_points(ob, rng) - c, axis=1)
        assert d.max() <= r, ob.name
        assert r - d.max() < max(0.5 * r, 1e-6) or isinstance(ob.shape, Cylinder)  # not uselessly loose


def test_an_obstacle_moved_or_reshaped_by_replace_has_its_own_bound() -> None:
    # the bound is made with the obstacle: dataclasses.replace makes it anew, equality ignores it
    rng = np.random.default_rng(8)
    for ob in _random_obstacles(rng, 40, 1.0):
        moved = dataclasses.replace(ob, X_WG=pose(rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, 3)))
        C, R = obstacle_spheres(_scene_with((moved,)))
        d = np.linalg.norm(_surface_points(moved, rng) - C[-1], axis=1)
        assert np.allclose(C[-1], moved.X_WG[:3, 3], atol=0) and d.max() <= R[-1]
        grown = dataclasses.replace(ob, shape=Sphere(1.5))
        assert grown.bound[3] == 1.5 and grown.bound[:3] == ob.bound[:3]
        assert dataclasses.replace(ob) == ob


def test_nothing_near_a_ball_is_missed() -> None:
    """Every obstacle FCL finds within ``radius`` of a point is among obstacles_near; seeded points and radii."""
    rng = np.random.default_rng(4)
    scene = _scene_with(_random_obstacles(rng, 60, 0.8), load_scene("cluttered_table"))
    objs = [fcl.CollisionObject(fcl_geometry(o.shape), fcl.Transform(o.X_WG[:3, :3], o.X_WG[:3, 3]))
            for o in scene.obstacles]
    hits = 0
    for _ in range(150):
        p = rng.uniform(-1.0, 1.0, 3)
        radius = float(rng.uniform(0.0, 0.4))
        point = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform(np.eye(3), p))
        near = set(obstacles_near(scene, p, radius))
        for i, o in enumerate(objs):
            d = fcl.distance(point, o, fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())
            if d <= radius:
                assert i in near, (scene.obstacles[i].name, d, radius)
                hits += 1
    assert hits > 100


def _ring(scene: Scene, k: int, radius: float, prefix: str) -> tuple[Obstacle, ...]:
    X_WB = scene.X_WB
    out = []
    for i, t in enumerate(np.linspace(0, 2 * np.pi, k, endpoint=False)):
        p = (X_WB @ np.array([radius * math.cos(t), radius * math.sin(t), 0.0, 1.0]))[:3]
        out.append(Obstacle(f"{prefix}_{i}", Box((0.05, 0.05, 0.05)), pose(p)))
    return tuple(out)


def test_model_leaves_out_only_what_the_arm_cannot_reach() -> None:
    base = load_scene("table_pick")
    r = CollisionModel(base).far_radius
    # the bound holds: no geometry of the arm, at any finger travel, in random configurations, is farther
    rng = np.random.default_rng(6)
    model = CollisionModel(base)
    lim = model.params.limits
    far_pts = 0.0
    for s in (0.0, 0.02, 0.04):
        model.set_finger_position(s)
        for q in lim.lower + (lim.upper - lim.lower) * rng.random((200, 6)):
            for Xs in model.geometry_poses(q).values():
                for X in Xs:
                    far_pts = max(far_pts, float(np.linalg.norm(X[:3, 3] - base.X_WB[:3, 3])))
    assert far_pts < r
    beyond, inside = _ring(base, 40, r + 0.06, "beyond"), _ring(base, 12, r - 0.1, "inside")
    scene = _scene_with(beyond + inside, base)
    m = CollisionModel(scene)
    assert len(m._far) == 40
    kept = {e.name for e in m._env}
    assert all(o.name in kept for o in inside) and not any(o.name in kept for o in beyond)
    assert sorted(m.environment_names) == sorted([o.name for o in scene.obstacles] + [o.name for o in scene.objects])
    # the kernel's verdicts equal FCL's over every obstacle (a model with all of them back)
    full = CollisionModel(scene)
    full._restore_far()
    full._rebuild()
    assert not full._far and len(full._env) == len(m._env) + 40
    Q = lim.lower + (lim.upper - lim.lower) * rng.random((2000, 6))
    got = m.in_collision_batch(Q)
    assert got.tolist() == [full.in_collision_fcl(q) for q in Q]
    assert 0 < got.sum() < len(Q)
    # distances measure every obstacle, those left out included
    d_full = {(p.link, p.other): p.distance for p in full.distances(Q[0])}
    d_m = {(p.link, p.other): p.distance for p in m.distances(Q[0])}
    assert d_m == d_full and any(k[1].startswith("beyond_") for k in d_m)


def test_an_attached_object_reaching_past_the_radius_brings_them_back() -> None:
    """An object held 2.5 m out along the tool's z axis: the obstacle where it then is, far beyond the arm's
    reach, is back in the environment and the configuration collides (FCL over every obstacle agrees)."""
    base = load_scene("table_pick")
    model0 = CollisionModel(base)
    q = np.radians([10.0, 60.0, -150.0, 180.0, 110.0, 0.0])
    X_TO = pose((0.0, 0.0, 2.5))
    X_WO = base.X_WB @ fk(model0.params, q) @ X_TO
    assert np.linalg.norm(X_WO[:3, 3] - base.X_WB[:3, 3]) > model0.far_radius + 0.2
    scene = _scene_with((Obstacle("far_target", Box((0.3, 0.3, 0.3)), X_WO),), base)
    m = CollisionModel(scene)
    assert m._far == [len(scene.obstacles) - 1]
    name = scene.objects[0].name
    m.attach(name, X_TO)
    assert not m._far and "far_target" in {e.name for e in m._env}
    assert m.in_collision(q) and m.in_collision_fcl(q)
    assert ("far_target" in {b for _, b in m.check(q).pairs})
    m.detach()
    assert not m.in_collision(q)


def test_axis_aligned_boxes_are_the_obstacles_the_constructor_makes() -> None:
    """Seeded corners (some boxes thin, some across the origin): every obstacle axis_aligned_boxes makes equals
    Obstacle(name, Box(hi - lo), translation to the centre, colour) - fields, pose bits, bound, the shape's hash -
    and is frozen like it."""
    from kejia_arm.planning.world.scene import axis_aligned_boxes

    rng = np.random.default_rng(77)
    lo = rng.uniform(-0.5, 0.5, (400, 3))
    hi = lo + rng.choice([1e-4, 0.01, 0.3], (400, 3)) * rng.random((400, 3))
    color = (0.1, 0.2, 0.3, 1.0)
    got = axis_aligned_boxes("p", lo, hi, color)
    assert len(got) == 400
    for k, o in enumerate(got):
        X = np.eye(4)
        X[:3, 3] = (lo[k] + hi[k]) / 2
        ref = Obstacle(f"p_{k}", Box(tuple((hi[k] - lo[k]).tolist())), X, color)
        assert (o.name, o.shape, o.color, o.bound) == (ref.name, ref.shape, ref.color, ref.bound)
        assert hash(o.shape) == hash(ref.shape)
        assert not hasattr(o, "__dict__") and not hasattr(o.shape, "__dict__")  # slots only, every one of them set
        assert [getattr(o, f) for f in Obstacle.__slots__ if f != "X_WG"] == [
            getattr(ref, f) for f in Obstacle.__slots__ if f != "X_WG"]
        assert np.array_equal(o.X_WG, ref.X_WG) and o.X_WG.dtype == ref.X_WG.dtype
        assert type(o.shape.size[0]) is float and (o.shape.size, o.shape.kind) == (ref.shape.size, ref.shape.kind)
    try:
        got[0].name = "x"  # type: ignore[misc]
    except dataclasses.FrozenInstanceError:
        pass
    else:
        raise AssertionError("not frozen")


def test_the_collector_is_given_back_as_it_was() -> None:
    """scene.collector_paused holds the cyclic collector off inside and leaves it as the caller had it - on, or off -
    after, also when what runs inside raises; axis_aligned_boxes (which holds it off while it makes its boxes) leaves
    it on."""
    import gc

    import pytest

    from kejia_arm.planning.world.scene import axis_aligned_boxes, collector_paused

    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(RuntimeError), collector_paused():
        raise RuntimeError("inside")
    assert gc.isenabled()
    gc.disable()
    try:
        with collector_paused():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()
    axis_aligned_boxes("p", np.zeros((3, 3)), np.ones((3, 3)), (1.0, 1.0, 1.0, 1.0))
    assert gc.isenabled()

"""The collision model's per-state tables made lazily or taken from a shared cache give what making them afresh
gives: obstacle rows kept by what they are made from equal one fresh pass over the environment, bit for bit,
for models of scenes that share some obstacles; the numpy path's sphere tables, made on its first use in a
state, follow every state change (finger travel, touch, an object attached at two poses, detached), with the
numpy verdicts equal to FCL's and the tables equal to those of a model put straight into that state."""

from __future__ import annotations

import numpy as np

from kejia_arm.planning.collision import kernel_pack
from kejia_arm.planning.collision.collision_model import CollisionModel
from kejia_arm.planning.grasping.grasps import grasp_candidates
from kejia_arm.planning.world.scene import BUILTIN_SCENES, load_scene, sample_placement
from kejia_arm.system.model.frames import FINGER_LINKS
from tests.planning.collision.test_collision import _near_contact, _random_q


def test_cached_obstacle_rows_equal_a_fresh_pass(rng: np.random.Generator) -> None:
    seen_shared = 0
    for name in BUILTIN_SCENES:
        scene = load_scene(name)
        for i in range(6):
            obj = scene.objects[i % len(scene.objects)].name
            s = scene.with_object_pose(obj, sample_placement(scene, obj, rng)) if scene.regions else scene
            model = CollisionModel(s)
            keys = kernel_pack._row_keys(model._env, model.X_WB.tobytes())
            seen_shared += sum(k in kernel_pack._ROWS for k in keys)
            got = kernel_pack._obstacle_tables(model)
            fresh = kernel_pack._new_obstacle_tables(model, model._env)
            for a, b in zip(got, fresh, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a, b)
    assert seen_shared > 0  # some rows came from the cache


def test_many_boxes_enter_the_environment_as_one_by_one(rng: np.random.Generator, monkeypatch) -> None:
    """A scene of many seeded boxes (turned and not) among cylinders and spheres: the environment the model makes
    of its boxes in one array is, entry by entry, what adding each obstacle alone makes (kind, half sizes, offset,
    pose, in order), the row keys tell every different obstacle apart and find a repeated one, and the packed rows
    equal one fresh pass."""
    import dataclasses

    from kejia_arm.planning.collision.bounding_spheres import cull_shape
    from kejia_arm.planning.world.scene import Box, Cylinder, Obstacle, Sphere, pose

    base = load_scene("table_pick")
    obs = []
    for k in range(300):
        X = pose(rng.uniform([0.1, -0.5, 0.0], [0.8, 0.5, 0.6]), rng.uniform(-1, 1, 3) if k % 3 else (0, 0, 0))
        u = rng.random()
        shape = Box(tuple(rng.uniform(0.005, 0.1, 3))) if u < 0.8 else (
            Cylinder(float(rng.uniform(0.01, 0.05)), float(rng.uniform(0.02, 0.2))) if u < 0.9
            else Sphere(float(rng.uniform(0.01, 0.05))))
        obs.append(Obstacle(f"o{k}", shape, X))
    obs.append(dataclasses.replace(obs[0], name="again"))  # the same box twice: one row key
    model = CollisionModel(dataclasses.replace(base, obstacles=tuple(obs)))
    envs = [e for e in model._env if e.name in {o.name for o in obs}]
    kept = [o for o in obs if o.name in {e.name for e in envs}]
    assert len(envs) == len(kept) > 250
    for e, o in zip(envs, kept, strict=True):
        kind, half, off = cull_shape(o.shape)
        assert (e.name, e.shape, e.kind, e.mesh) == (o.name, o.shape, kind, False)
        assert np.array_equal(e.half, half) and np.array_equal(e.off, off) and np.array_equal(e.X_WG, o.X_WG)
        # every field set, as the constructor sets them (a slot left unset would raise here)
        assert all(hasattr(e, f.name) for f in dataclasses.fields(e))
        assert isinstance(e.half, np.ndarray) and isinstance(e.off, np.ndarray) and isinstance(e.uid, int)
        assert e._geom is None and e._obj is None
    assert len({e.uid for e in model._env}) == len(model._env)
    keys = kernel_pack._row_keys(model._env, model.X_WB.tobytes())
    names = [e.name for e in model._env]
    assert len(set(keys)) == len(keys) - 1 and keys[names.index("again")] == keys[names.index("o0")]
    fresh = kernel_pack._new_obstacle_tables(model, model._env)
    default = kernel_pack._ROWS_KEPT_MAX_ENV
    for kept_max in (default, 10**6):  # made in one pass; kept row by row (twice: from the store)
        monkeypatch.setattr(kernel_pack, "_ROWS_KEPT_MAX_ENV", kept_max)
        for _ in range(2):
            for a, b in zip(kernel_pack._obstacle_tables(model), fresh, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a, b)
    assert len(model._env) > default and all(k in kernel_pack._ROWS for k in keys)


def _sphere_tables(model: CollisionModel) -> tuple[np.ndarray, ...]:
    model._numpy_tables()
    return (model._s_centre, model._c_h, model._s_radius, model._b_key if model._b_key is not None else np.zeros(0))


def test_numpy_tables_follow_state_changes(rng: np.random.Generator) -> None:
    scene = load_scene("table_pick")
    obj = scene.objects[0].name
    cands, _ = grasp_candidates(scene, obj)
    c1, c2 = cands[0], next(c for c in cands[1:] if not np.array_equal(c.X_TO, cands[0].X_TO))
    fingers = {(lk, obj) for lk in FINGER_LINKS}
    states = [
        (0.04, None, set()),
        (c1.finger_open, None, fingers),
        (c1.finger_closed, (obj, c1.X_TO), set()),
        (c2.finger_closed, (obj, c2.X_TO), set()),
        (c1.finger_closed, (obj, c1.X_TO), set()),  # revisited: from the model's cache
        (0.0, None, set()),
    ]
    model = CollisionModel(scene)
    Q = _random_q(model, rng, 300)
    for finger, attached, touches in states:
        model.configure(finger, attached=attached, touches=touches)
        ref = np.array([model.in_collision_fcl(q) for q in Q])
        assert 0 < ref.sum() < len(Q)
        near = _near_contact(model, rng, Q, ref, 40)
        for X in (Q, near):
            want = np.array([model.in_collision_fcl(q) for q in X])
            assert np.array_equal(model.in_collision_batch_numpy(X), want)
            assert [model.in_collision_numpy(q) for q in X] == want.tolist()
            assert np.array_equal(model.in_collision_batch(X), want)
        fresh = CollisionModel(scene)
        fresh.configure(finger, attached=attached, touches=touches)
        for a, b in zip(_sphere_tables(model), _sphere_tables(fresh), strict=True):
            assert np.array_equal(a, b)

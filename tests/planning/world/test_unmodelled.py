"""The unmodelled-obstacle generator: seeded, standing on the object's surface, clear of the object, its
target and the modelled geometry (checked with FCL, independently of the generator's bounds)."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from kejia_arm.errors import InputError, ScenarioError
from kejia_arm.planning.collision.fcl_geometry import fcl_geometry, fcl_transform
from kejia_arm.planning.world.scene import Box, Cylinder, Mesh, load_mesh, load_scene
from kejia_arm.planning.world.unmodelled import MAX_COUNT, grown, support_of, unmodelled_obstacles

SCENES = ("table_pick", "cluttered_table", "shelf_pick")


def _fcl(shape, X) -> fcl.CollisionObject:
    return fcl.CollisionObject(fcl_geometry(shape), fcl_transform(X))


def _distance(a, b) -> float:
    req = fcl.DistanceRequest()
    res = fcl.DistanceResult()
    return float(fcl.distance(a, b, req, res))


def _lowest_z(shape, X) -> float:
    R, t = X[:3, :3], X[:3, 3]
    if isinstance(shape, Box):
        h = np.asarray(shape.size) / 2
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        return float((corners @ R.T + t)[:, 2].min())
    if isinstance(shape, Cylinder):
        assert abs(R[2, 2]) > 1 - 1e-12  # upright
        return float(t[2] - shape.length / 2)
    assert isinstance(shape, Mesh)
    return float((shape.vertices @ R.T + t)[:, 2].min())


@pytest.mark.parametrize("scene_name", SCENES)
def test_obstacles_stand_on_the_surface_clear_of_everything(scene_name: str) -> None:
    scene = load_scene(scene_name)
    name = scene.default_object
    assert name is not None
    surface = support_of(scene, name)
    obj = scene.object(name)
    top = float(surface.X_WS[2, 3])
    for seed in range(12):
        n = 3 + seed % 3
        obs = unmodelled_obstacles(scene, name, n, seed)
        assert len(obs) == n and len({o.name for o in obs}) == n
        kinds = {type(o.shape) for o in obs}
        assert kinds == {Box, Cylinder, Mesh}, kinds
        for o in obs:
            assert abs(_lowest_z(o.shape, o.X_WG) - top) < 1e-9, (scene_name, seed, o.name)
            assert surface.contains(o.X_WG[:3, 3], 0.0)
            mine = _fcl(o.shape, o.X_WG)
            # clear of the object where it is and where it goes (the footprint rule keeps more room)
            assert _distance(mine, _fcl(obj.shape, obj.X_WO)) >= 0.03 - 1e-9
            assert _distance(mine, _fcl(obj.shape, obj.X_WO_place)) >= 0.03 - 1e-9
            for m in scene.obstacles:
                if m.name != surface.name:
                    assert _distance(mine, _fcl(m.shape, m.X_WG)) >= 0.015 - 1e-9, (o.name, m.name)
            for other in obs:
                if other is not o:
                    assert _distance(mine, _fcl(other.shape, other.X_WG)) >= 0.015 - 1e-9


def test_the_same_seed_gives_the_same_obstacles() -> None:
    scene = load_scene("table_pick")
    a = unmodelled_obstacles(scene, "red_box", 5, 11)
    b = unmodelled_obstacles(scene, "red_box", 5, 11)
    c = unmodelled_obstacles(scene, "red_box", 5, 12)
    assert [o.name for o in a] == [o.name for o in b]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.X_WG, y.X_WG)
        assert x.shape == y.shape
    assert any(not np.array_equal(x.X_WG, y.X_WG) for x, y in zip(a, c, strict=True))


def test_obstacles_are_where_they_matter() -> None:
    """Every obstacle is within the ring's outer radius of the object, its target or a point between."""
    scene = load_scene("table_pick")
    obj = scene.object("red_box")
    a, b = obj.X_WO[:2, 3], obj.X_WO_place[:2, 3]
    for seed in range(20):
        for o in unmodelled_obstacles(scene, "red_box", 6, seed):
            p = o.X_WG[:2, 3]
            s = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
            assert np.linalg.norm(p - (a + s * (b - a))) <= 0.25 + 1e-9


def test_a_refused_set_is_drawn_again_and_a_screen_that_refuses_all_ends_in_an_error() -> None:
    scene = load_scene("table_pick")
    seen: list[tuple] = []

    def refuse_twice(obs) -> bool:
        seen.append(obs)
        return len(seen) > 2

    got = unmodelled_obstacles(scene, "red_box", 4, 5, accept=refuse_twice)
    assert len(seen) == 3 and got is seen[-1]
    assert not np.array_equal(seen[0][0].X_WG, seen[2][0].X_WG)
    with pytest.raises(ScenarioError, match="found no set of 4"):
        unmodelled_obstacles(scene, "red_box", 4, 5, accept=lambda obs: False, max_sets=3)


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"count": -1}, "integer in"),
        ({"count": MAX_COUNT + 1}, "integer in"),
        ({"count": 2.5}, "integer in"),
        ({"gap": float("inf")}, "gap"),
        ({"spacing": -0.1}, "spacing"),
        ({"ring": (0.3, 0.1)}, "ring"),
    ],
)
def test_bad_requests_are_refused(kw, needle: str) -> None:
    scene = load_scene("table_pick")
    args = {"count": 3, **kw}
    with pytest.raises(InputError, match=needle):
        unmodelled_obstacles(scene, "red_box", args.pop("count"), 0, **args)


def test_zero_obstacles_is_none_and_an_unknown_object_is_a_scenario_error() -> None:
    scene = load_scene("table_pick")
    assert unmodelled_obstacles(scene, "red_box", 0, 0) == ()
    with pytest.raises(ScenarioError, match="no object named"):
        unmodelled_obstacles(scene, "nothing", 3, 0)


def test_the_shipped_mesh_and_bad_meshes(tmp_path) -> None:
    m = load_mesh("meshes/wedge.obj")
    assert m.vertices.shape == (6, 3)
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n")
    with pytest.raises(ScenarioError, match="no volume"):
        load_mesh(flat)
    with pytest.raises(ScenarioError, match="not found"):
        load_mesh(tmp_path / "missing.obj")
    with pytest.raises(ScenarioError, match="scale"):
        load_mesh("meshes/wedge.obj", scale=0.0)


def _inside(shape, X, p) -> np.ndarray:
    """Which points p (n, 3) lie in a box or an upright cylinder of pose X (exact)."""
    q = (p - X[:3, 3]) @ X[:3, :3]
    if isinstance(shape, Box):
        return np.all(np.abs(q) <= np.asarray(shape.size) / 2 + 1e-12, axis=1)
    return (np.hypot(q[:, 0], q[:, 1]) <= shape.radius + 1e-12) & (np.abs(q[:, 2]) <= shape.length / 2 + 1e-12)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_grown_obstacle_holds_every_point_within_the_room_of_the_true_one(seed: int) -> None:
    """Seeded sets on the three scenes (boxes, cylinders, the wedge mesh): 3,000 random points a set around each
    obstacle; every point the true shape has within the room (FCL's distance to a 0.01 mm ball, less its radius)
    lies in the grown shape; for boxes and cylinders, the grown shape is no larger than that (its faces' centres
    are at the room, to 0.01 mm)."""
    rng = np.random.default_rng(seed)
    room = 0.01
    tiny = fcl.Sphere(1e-5)
    for scene_name in SCENES:
        sc = load_scene(scene_name)
        for ob in unmodelled_obstacles(sc, sc.default_object, 5, seed):
            g = grown(ob, room)
            assert g.name == ob.name and isinstance(g.shape, (Box, Cylinder))
            true = _fcl(ob.shape, ob.X_WG)
            gh = np.asarray(g.shape.size) / 2 if isinstance(g.shape, Box) else (
                np.array([g.shape.radius, g.shape.radius, g.shape.length / 2]))
            local = rng.uniform(-1, 1, size=(3000, 3)) * (gh + 0.01)
            p = local @ g.X_WG[:3, :3].T + g.X_WG[:3, 3]
            d = np.array([_distance(true, fcl.CollisionObject(tiny, fcl_transform(_at(x)))) + 1e-5 for x in p])
            near = d <= room - 1e-6
            assert near.sum() > 300 and (~near).sum() > 300
            assert np.all(_inside(g.shape, g.X_WG, p[near])), p[near][~_inside(g.shape, g.X_WG, p[near])][:3]
            if not isinstance(ob.shape, Mesh):
                n = np.asarray(g.X_WG[:3, :3])
                for k in range(3):
                    face = g.X_WG[:3, 3] + n[:, k] * gh[k]
                    dd = _distance(true, fcl.CollisionObject(tiny, fcl_transform(_at(face)))) + 1e-5
                    assert abs(dd - room) < 1e-5, (ob.shape, k, dd)


def _at(x) -> np.ndarray:
    X = np.eye(4)
    X[:3, 3] = x
    return X


def test_grown_refuses_an_implausible_room_and_keeps_a_zero_room() -> None:
    sc = load_scene("table_pick")
    ob = unmodelled_obstacles(sc, sc.default_object, 3, 1)[0]
    assert grown(ob, 0.0) is ob
    for bad in (-0.001, 0.06, float("nan"), float("inf")):
        with pytest.raises(InputError, match="room"):
            grown(ob, bad)

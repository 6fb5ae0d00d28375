"""The compiled sphere filter: its spheres contain the geometry, its FK is fastkin's, its verdicts are
FCL's (uniform, near-contact, fingers at several openings, allowed touch, attached object, a mesh
obstacle), its AVX2 and scalar lanes agree, an edge call agrees with its states checked one by one,
and obstacles out of reach are dropped. Sizes: ``KEJIA_TEST_SIZE=full`` checks 10^6 configurations."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from kejia_arm.errors import InputError
from kejia_arm.planning.collision import _sphere_kernel
from kejia_arm.planning.collision.arm_geometry import load_arm_geometry
from kejia_arm.planning.collision.collision_model import DENSE_CARTESIAN_STEP, DENSE_JOINT_STEP, CollisionModel
from kejia_arm.planning.collision.sphere_fit import fit_spheres
from kejia_arm.planning.world.scene import (
    BUILTIN_SCENES,
    Box,
    Cylinder,
    Mesh,
    Obstacle,
    Scene,
    Shape,
    Sphere,
    load_scene,
    pose,
)
from kejia_arm.system.kinematics import fastkin
from tests.conftest import sized
from tests.planning.collision.test_collision import _near_contact, _random_q


@contextmanager
def _lanes(avx2: bool) -> Iterator[bool]:
    before = _sphere_kernel.avx2()
    try:
        yield _sphere_kernel.set_avx2(avx2)
    finally:
        _sphere_kernel.set_avx2(before)


def _points_in(shape: Shape, rng: np.random.Generator, n: int) -> np.ndarray:
    """Seeded points in the shape and on its surface (a mesh: its vertices and points of its bounds'
    inside that lie in the hull are not needed: the fit covers the whole bounding box)."""
    if isinstance(shape, Box):
        h = np.asarray(shape.size) / 2
        P = rng.uniform(-h, h, (n, 3))
        S = rng.uniform(-h, h, (n, 3))  # onto a face, and corners
        ax = rng.integers(3, size=n)
        S[np.arange(n), ax] = np.where(rng.random(n) < 0.5, -h[ax], h[ax])
        corners = np.array(np.meshgrid(*[[-v, v] for v in h])).reshape(3, -1).T
        return np.vstack([P, S, corners])
    if isinstance(shape, Cylinder):
        r, L = shape.radius, shape.length
        a = rng.uniform(0, 2 * np.pi, n)
        rho = r * np.sqrt(rng.random(n))
        z = rng.uniform(-L / 2, L / 2, n)
        vol = np.column_stack([rho * np.cos(a), rho * np.sin(a), z])
        rim = np.column_stack([r * np.cos(a), r * np.sin(a), np.where(rng.random(n) < 0.5, -L / 2, L / 2)])
        side = np.column_stack([r * np.cos(a), r * np.sin(a), z])
        return np.vstack([vol, rim, side])
    if isinstance(shape, Sphere):
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        return np.vstack([v * shape.radius, v * shape.radius * rng.random((n, 1)) ** (1 / 3)])
    assert isinstance(shape, Mesh)
    lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
    return np.vstack([shape.vertices, rng.uniform(lo, hi, (n, 3))])


def _inside(shape: Shape, P: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    if isinstance(shape, Box):
        return (np.abs(P) <= np.asarray(shape.size) / 2 + tol).all(axis=1)
    if isinstance(shape, Cylinder):
        return (np.hypot(P[:, 0], P[:, 1]) <= shape.radius + tol) & (np.abs(P[:, 2]) <= shape.length / 2 + tol)
    assert isinstance(shape, Sphere)
    return np.linalg.norm(P, axis=1) <= shape.radius + tol


SHAPES: list[Shape] = [g.shape for g in load_arm_geometry().geometries] + [
    Box((0.04, 0.04, 0.08)),
    Cylinder(0.025, 0.10),
    Box((0.5, 0.01, 0.2)),
    Cylinder(0.1, 0.01),
]


@pytest.mark.parametrize("k", range(len(SHAPES)))
def test_outer_spheres_contain_the_shape_and_inner_spheres_lie_in_it(k: int, rng: np.random.Generator) -> None:
    """Every URDF collision geometry (and a few object shapes): 3 x 2,000 seeded points in it and on its
    surface lie in some outer sphere (tolerance 1e-12 m); seeded points in the inner spheres lie in the
    shape; the excess volume is reported (finite, and the spheres add volume unless the shape is a sphere)."""
    shape = SHAPES[k]
    fit = fit_spheres(shape)
    P = _points_in(shape, rng, 2000)
    d2 = ((P[:, None, :] - fit.centres[None]) ** 2).sum(axis=2)
    assert ((d2 <= (fit.radii**2)[None] + 1e-12).any(axis=1)).all()
    v = rng.normal(size=(500, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    for c, r in zip(fit.inner_centres, fit.inner_radii, strict=True):
        assert _inside(shape, c + v * r * rng.random((500, 1)) ** (1 / 3), 1e-12).all()
        assert _inside(shape, c + v * r, 1e-12).all()
    assert len(fit.inner_radii) >= 1
    assert math.isfinite(fit.excess_volume) and fit.excess_volume >= 0
    assert (fit.excess_volume == 0) == isinstance(shape, Sphere)


def test_mesh_fit_contains_its_vertices(rng: np.random.Generator, tmp_path) -> None:
    V = rng.normal(size=(30, 3)) * [0.05, 0.02, 0.03]
    shape = Mesh(tmp_path / "m.obj", 1.0, V)
    fit = fit_spheres(shape)
    P = _points_in(shape, rng, 2000)
    d2 = ((P[:, None, :] - fit.centres[None]) ** 2).sum(axis=2)
    assert ((d2 <= (fit.radii**2)[None] + 1e-12).any(axis=1)).all()
    assert len(fit.inner_radii) == 0  # a mesh never claims a collision on its own


def test_kernel_fk_is_fastkins(rng: np.random.Generator) -> None:
    """The kernel's frames (its own port of the D-H product) are fastkin's to 1e-12 (in fact bit for bit)."""
    model = CollisionModel(None)
    Q = _random_q(model, rng, 2000)
    F = fastkin.fk_frames(model.params, Q)
    out = np.empty((6, 12))
    worst = 0.0
    for q, Fq in zip(Q, F, strict=True):
        model._kern.frames(q, out)
        worst = max(worst, float(np.abs(out.reshape(6, 3, 4) - Fq[:6, :3, :]).max()))
    assert worst <= 1e-12


def _mesh_scene() -> Scene:
    scene = load_scene("table_pick")
    wedge = np.array([[0, 0, 0], [0.12, 0, 0], [0, 0.12, 0], [0, 0, 0.12], [0.1, 0.1, 0.05]], dtype=float)
    mesh = Obstacle("wedge", Mesh(Path("wedge.obj"), 1.0, wedge), pose([0.25, -0.15, 0.33]))
    ball = Obstacle("ball", Sphere(0.05), pose([0.3, 0.2, 0.45]))
    post = Obstacle("post", Cylinder(0.03, 0.3), pose([0.35, 0.0, 0.5], [0.3, 0.2, 0.0]))
    return dataclasses.replace(scene, obstacles=scene.obstacles + (mesh, ball, post))


def _codes(model: CollisionModel, Q: np.ndarray) -> np.ndarray:
    return model.kernel_verdicts(Q)


def _states(model: CollisionModel, rng: np.random.Generator, n: int) -> Iterator[tuple[str, np.ndarray]]:
    """The model set to each state in turn, with its configurations: uniform, near contact, short motions."""
    scene = model.scene
    assert scene is not None
    obj = scene.objects[0].name
    X_TO = np.eye(4)
    X_TO[2, 3] = 0.03
    plan = [("open", 0.04, None), ("mid", 0.027, None), ("near", 0.013, None), ("closed", 0.0, None),
            ("touch", 0.02, "touch"), ("attached", 0.015, "attach")]
    per = max(1, n // len(plan))
    for what, f, extra in plan:
        model.allow_touch(None)
        model.detach()
        model.set_finger_position(f)
        if extra == "touch":
            model.allow_touch(obj)
        if extra == "attach":
            model.attach(obj, X_TO)
        Q = _random_q(model, rng, per)
        yield what, Q
        ref = np.array([model.in_collision_fcl(q) for q in Q[:400]])
        yield what + "/near-contact", _near_contact(model, rng, Q[:400], ref, max(5, per // 40))
        a, b = Q[: per // 100 + 2], Q[per // 100 + 2 : 2 * (per // 100 + 2)]
        yield what + "/short", (a[:, None] + (b - a)[:, None] * np.linspace(0, 0.1, 40)[None, :, None]).reshape(-1, 6)


@pytest.mark.parametrize("scene_name", [*BUILTIN_SCENES, "mesh"])
def test_verdicts_are_fcls(scene_name: str, rng: np.random.Generator) -> None:
    """in_collision and in_collision_batch (the kernel, FCL where it is unsure) equal the plain FCL verdict
    on seeded configurations: ~7,500 per scene, 3 x 10^4 in all by default (10^6 with KEJIA_TEST_SIZE=full), uniform in
    the limits, within 1e-7 rad of contact (both sides), and along short motions, at four finger
    openings, with the object's touch allowed and with the object attached. The kernel's own word is
    checked too: never "free" where FCL says collision, never "collision" where FCL says free."""
    scene = _mesh_scene() if scene_name == "mesh" else load_scene(scene_name)
    model = CollisionModel(scene)
    n = sized(1_000_000 // (len(BUILTIN_SCENES) + 1), 5_000)
    seen = {0: 0, 1: 0, 2: 0}
    for what, Q in _states(model, rng, n):
        ref = np.array([model.in_collision_fcl(q) for q in Q])
        codes = _codes(model, Q)
        assert not np.any((codes == 0) & ref), f"{what}: the spheres cleared a colliding configuration"
        assert not np.any((codes == 1) & ~ref), f"{what}: the inner spheres claimed a free configuration"
        for c in seen:
            seen[c] += int(np.count_nonzero(codes == c))
        batch = model.in_collision_batch(Q)
        assert np.array_equal(batch, ref), f"{what}: {np.count_nonzero(batch != ref)} batch differences"
        m = Q[: min(len(Q), 500)]
        single = np.array([model.in_collision(q) for q in m])
        assert np.array_equal(single, ref[: len(m)]), f"{what}: single-check differences"
        listed = np.array([model.in_collision(q.tolist()) for q in m[:100]])
        assert np.array_equal(listed, ref[:100])
        first = model.in_collision_batch(Q[:64], stop_at_first=True)
        k = int(np.argmax(ref[:64])) if ref[:64].any() else 64
        assert not first[:k].any() and first[k:].all()
    assert all(v > 0 for v in seen.values()), seen  # free, collision and FCL's cases all occur


def test_avx2_and_scalar_lanes_agree(rng: np.random.Generator) -> None:
    """The same codes (free / collision / ask FCL) and the same pairs left to FCL from both lane codes."""
    model = CollisionModel(_mesh_scene())
    model.set_finger_position(0.02)
    Q = _random_q(model, rng, sized(100_000, 10_000))
    with _lanes(True) as on:
        if not on:
            pytest.skip("this CPU has no AVX2")
        a = _codes(model, Q)
        pa = [model._kern.check(q, True) and model._kern.pairs() for q in Q[:1000]]
    with _lanes(False) as on:
        assert not on
        b = _codes(model, Q)
        pb = [model._kern.check(q, True) and model._kern.pairs() for q in Q[:1000]]
    assert np.array_equal(a, b)
    assert pa == pb
    assert 0 < np.mean(a == 2) < 0.5


def test_with_fcl_confirming_every_collision_the_verdicts_are_the_same(rng: np.random.Generator) -> None:
    """set_claims(False): the kernel only clears, FCL decides every collision; same verdicts, and the kernel
    then never answers "collision" itself."""
    model = CollisionModel(load_scene("cluttered_table"))
    Q = _random_q(model, rng, sized(20_000, 3_000))
    ref = np.array([model.in_collision_fcl(q) for q in Q])
    assert _sphere_kernel.set_claims(False) is False
    try:
        codes = _codes(model, Q)
        assert not np.any(codes == 1) and not np.any((codes == 0) & ref)
        assert np.array_equal(model.in_collision_batch(Q), ref)
        a, b = Q[:50], Q[50:100]
        edges = [model.edge_in_collision(x, x + (y - x) * 0.2) for x, y in zip(a, b, strict=True)]
    finally:
        _sphere_kernel.set_claims(True)
    assert edges == [model.edge_in_collision(x, x + (y - x) * 0.2) for x, y in zip(a, b, strict=True)]


@pytest.mark.parametrize("dense", [False, True])
def test_edge_call_agrees_with_its_states_one_by_one(dense: bool, rng: np.random.Generator) -> None:
    """edge_in_collision (one compiled call, end first then by halving, FCL for the states it leaves open)
    is True exactly when some state of edge_states collides by the plain FCL check; its states are the
    motion validator's (k / n, k = 1..n, n = ceil(max |dq| / 1 deg)) or the dense re-check's (k = 0..n,
    joint steps <= 0.5 deg, every geometry point moving <= 1 mm: checked on the fitted spheres' points)."""
    model = CollisionModel(load_scene("cluttered_table"))
    model.allow_touch("red_box")
    Q = _random_q(model, rng, 400)
    count = sized(400, 60) if dense else sized(2000, 200)
    hits = 0
    for i in range(count):
        a = Q[i % len(Q)]
        b = a + (Q[(i * 7 + 3) % len(Q)] - a) * (0.05 + 0.3 * rng.random())
        S = model.edge_states(a, b, dense=dense)
        assert model.edge_state_count(a.tolist(), b.tolist(), dense=dense) == len(S)
        n = len(S) - (1 if dense else 0)
        if dense:
            assert np.array_equal(S[0], a) and np.abs(np.diff(S, axis=0)).max() <= DENSE_JOINT_STEP + 1e-12
        else:
            assert n == max(1, math.ceil(np.abs(b - a).max() / math.radians(1.0)))
        np.testing.assert_allclose(S[-1], b, atol=1e-15)
        ref = any(model.in_collision_fcl(q) for q in S)
        with _lanes(i % 2 == 0):
            got = model.edge_in_collision(a.tolist(), b.tolist(), dense=dense)
        assert got == ref
        assert model.edge_in_collision(a, b, dense=dense) == ref
        hits += ref
        if dense and i < 10:  # every point of the outer spheres' surfaces moves <= 1 mm between states
            F = model.frames(S)
            for g in range(len(model._g_link)):
                fit = model._g_fit[g]
                X = np.einsum("nij,jk->nik", F[:, model._g_parent[g] + 1], model._g_X_PG[g])
                for c, r in zip(fit.centres, fit.radii, strict=True):
                    pts = c + r * np.eye(3)
                    P = np.einsum("nij,pj->npi", X[:, :3, :3], pts) + X[:, None, :3, 3]
                    assert np.linalg.norm(np.diff(P, axis=0), axis=2).max() <= DENSE_CARTESIAN_STEP + 1e-12
    assert 0 < hits < count


def test_far_obstacles_are_dropped(rng: np.random.Generator) -> None:
    """1,000 boxes out of the arm's reach leave the kernel's obstacle list as 10 of them do, and the verdicts."""
    scene = load_scene("table_pick")

    def with_far(k: int) -> CollisionModel:
        a = np.linspace(0, 2 * np.pi, k, endpoint=False)
        far = tuple(Obstacle(f"far{i}", Box((0.05, 0.05, 0.05)), pose([2.0 * np.cos(t), 2.0 * np.sin(t), 1.0]))
                    for i, t in enumerate(a))
        return CollisionModel(dataclasses.replace(scene, obstacles=scene.obstacles + far))

    base, m10, m1000 = CollisionModel(scene), with_far(10), with_far(1000)
    # the model's broad phase leaves them out before the kernel is packed (tests/planning/world/test_broad_phase.py)
    assert len(m1000._far) == 1000 and len(m10._far) == 10
    assert m1000.kernel_summary["obstacles"] == base.kernel_summary["obstacles"] == len(scene.obstacles) + len(
        scene.objects
    ) - len(base._far)
    assert m1000.kernel_summary["obstacles_in_reach"] == m10.kernel_summary["obstacles_in_reach"]
    assert m10.kernel_summary["obstacles_in_reach"] == base.kernel_summary["obstacles_in_reach"]
    Q = _random_q(base, rng, 2000)
    ref = base.in_collision_batch(Q)
    assert np.array_equal(m1000.in_collision_batch(Q), ref) and np.array_equal(m10.in_collision_batch(Q), ref)
    one = Obstacle("near", Box((0.05, 0.05, 0.05)), pose([0.3, 0, 1]))
    near = dataclasses.replace(scene, obstacles=scene.obstacles + (one,))
    assert CollisionModel(near).kernel_summary["obstacles_in_reach"] == base.kernel_summary["obstacles_in_reach"] + 1


def test_checks_count_every_configuration(rng: np.random.Generator) -> None:
    """model.checks counts the kernel's configurations across states, and keeps them when old states' tables go."""
    model = CollisionModel(load_scene("table_pick"))
    Q = _random_q(model, rng, 10)
    c0 = model.checks
    _sphere_kernel.set_claims(False)  # collisions go to FCL too: the second look is not counted twice
    try:
        for k in range(100):  # more finger states than the model keeps tables for
            model.set_finger_position(0.0004 * k)
            hit = model.in_collision_batch(Q)
            model.in_collision(Q[0])
            model.check(Q[1])
    finally:
        _sphere_kernel.set_claims(True)
    assert hit.any() and model.checks - c0 == 100 * 11
    n = model.edge_state_count(Q[0], Q[1])
    model.edge_in_collision(Q[0], Q[0] + 1e-9)  # one state
    assert model.checks - c0 == 100 * 11 + 1
    assert n >= 1


def test_many_obstacles_in_reach_go_through_the_grid(rng: np.random.Generator) -> None:
    """300 small boxes, cylinders and spheres scattered in the arm's reach (the kernel's grid broad phase
    takes over above 24 obstacles): verdicts = plain FCL on uniform and near-contact configurations, both lane
    codes agree; with 600 boxes of 1-2 cm, so do models whose grid's smallest cell is 1, 4 or 15 cm."""
    scene = load_scene("table_pick")
    X_WB = np.asarray(scene.X_WB)
    extra = []
    for i in range(300):
        d = rng.normal(size=3)
        p_B = d / np.linalg.norm(d) * rng.uniform(0.25, 0.9)
        X = pose((X_WB @ np.append(p_B, 1.0))[:3], rng.uniform(-np.pi, np.pi, 3))
        shape: Shape = (Box((0.03, 0.02, 0.04)), Cylinder(0.01, 0.05), Sphere(0.015))[i % 3]
        extra.append(Obstacle(f"o{i}", shape, X))
    model = CollisionModel(dataclasses.replace(scene, obstacles=scene.obstacles + tuple(extra)))
    assert model.kernel_summary["obstacles_in_reach"] > 24
    Q = _random_q(model, rng, sized(20_000, 2_000))
    ref = np.array([model.in_collision_fcl(q) for q in Q])
    B = _near_contact(model, rng, Q[:300], ref[:300], sized(200, 40))
    Q = np.concatenate([Q, B])
    ref = np.concatenate([ref, [model.in_collision_fcl(q) for q in B]])
    assert 0.2 < ref.mean() < 0.95
    assert np.array_equal(model.in_collision_batch(Q), ref)
    with _lanes(False):
        scalar = model.kernel_verdicts(Q)
    with _lanes(True):
        assert np.array_equal(model.kernel_verdicts(Q), scalar)
    # the broad phase's smallest cell changes which obstacles a link is handed, never a verdict: 600 boxes of 1-2 cm
    # (a perceived world's; cells of twice the median edge, so the smallest cell decides) in the arm's reach
    tiny = []
    for i in range(600):
        d = rng.normal(size=3)
        p_B = d / np.linalg.norm(d) * rng.uniform(0.25, 0.9)
        tiny.append(Obstacle(f"t{i}", Box(tuple(rng.uniform(0.01, 0.02, 3))), pose((X_WB @ np.append(p_B, 1.0))[:3])))
    small = dataclasses.replace(scene, obstacles=scene.obstacles + tuple(tiny))
    want = np.array([CollisionModel(small).in_collision_fcl(q) for q in Q[:800]])
    assert 0.2 < want.mean() < 0.95
    for cell in (0.01, 0.04, 0.15):
        before = _sphere_kernel.set_small_cell(cell)
        try:
            other = CollisionModel(small)
        finally:
            _sphere_kernel.set_small_cell(before)
        assert np.array_equal(other.in_collision_batch(Q[:800]), want), cell
    for bad in (0.0, 0.2, float("nan")):
        with pytest.raises(ValueError):
            _sphere_kernel.set_small_cell(bad)


def _touch_depths_by_fcl(model: CollisionModel, q: np.ndarray) -> list[tuple[str, str, float]]:
    """touch_penetrations' pairs measured by FCL alone (every geometry placed)."""
    import fcl

    model._place_all(q)
    req = fcl.CollisionRequest(num_max_contacts=16, enable_contact=True)
    pairs = [
        (int(g), model._env[int(k)].obj, model._env[int(k)].name)
        for g, k in zip(*np.nonzero(~model._g_env_pairs), strict=True)
    ]
    if model._attached is not None:
        obj, a = model._attached
        pairs += [(g, model._g_obj[a], obj) for g, lk in enumerate(model._g_link) if g != a and model._allowed(lk, obj)]
    out = []
    for g, other, name in pairs:
        res = fcl.CollisionResult()
        depth = 0.0
        if fcl.collide(model._g_obj[g], other, req, res) > 0:
            depth = max((float(c.penetration_depth) for c in res.contacts), default=0.0)
        out.append((model._g_link[g], name, depth))
    return sorted(out, key=lambda x: -x[2])


def test_touch_penetrations_are_fcls_where_the_kernel_calls_pairs_apart(rng: np.random.Generator) -> None:
    """touch_penetrations skips FCL for the touch pairs the kernel finds apart: the same list as FCL alone
    (touch allowed, object attached and touching its support), near the object and at random."""
    scene = load_scene("table_pick")
    model = CollisionModel(scene)
    obj = scene.objects[0].name
    Q = _random_q(model, rng, sized(4000, 600))
    X_TO = np.eye(4)
    X_TO[2, 3] = 0.03
    near = {"touch": 0, "attached": 0}
    for what in near:
        model.detach()
        model.allow_touch(None)
        if what == "touch":
            model.allow_touch(obj)
        else:
            model.attach(obj, X_TO)
            model.set_allowed_touches({(obj, "table_top")})
        for q in Q:
            got = model.touch_penetrations(q)
            assert got == _touch_depths_by_fcl(model, q)
            near[what] += any(d > 0 for _, _, d in got)
    assert all(near.values()), near  # some touches overlap in both states: both paths are exercised


def test_bad_input_raises() -> None:
    model = CollisionModel(load_scene("table_pick"))
    q = [0.0, 1.0, -2.0, 3.0, 1.5, 0.0]
    for bad in ([math.nan, *q[1:]], [math.inf, *q[1:]]):
        with pytest.raises(InputError, match="NaN or inf"):
            model.in_collision(bad)
        with pytest.raises(InputError, match="NaN or inf"):
            model.edge_in_collision(bad, q)
        with pytest.raises(InputError, match="NaN or inf"):
            model.in_collision_batch(np.array([q, bad]))
    with pytest.raises(InputError, match="6 numbers"):
        model.in_collision(["a", *q[1:]])
    with pytest.raises(InputError, match="6 numbers"):
        model.edge_in_collision(q, ["a", *q[1:]])
    with pytest.raises(InputError):
        model.edge_in_collision(q[:5], q)
    with pytest.raises(InputError, match="shape"):
        model.edge_in_collision(np.zeros((2, 6)), q)
    with pytest.raises(InputError, match="shape"):
        model.edge_states(q, np.zeros(7))
    with pytest.raises(InputError, match="step"):
        model.edge_in_collision(q, q, step=0.0)

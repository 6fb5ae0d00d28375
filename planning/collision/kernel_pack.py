"""The tables of the compiled sphere filter (:mod:`kejia_arm.planning.collision._sphere_kernel`), packed
from a :class:`~kejia_arm.planning.collision.collision_model.CollisionModel`'s current state.

What is packed (the kernel's frames: 0 = the mount frame B, 1..6 = the D-H frames):

* every geometry of the arm (and an attached object) with its outer and inner spheres
  (:func:`~kejia_arm.planning.collision.sphere_fit.fit_spheres`) moved into the frame it hangs from;
  the outer radii widened by the culling margin, the inner ones narrowed by
  :data:`INNER_MARGIN`;
* one coarse sphere per link, containing the link's outer spheres;
* per geometry its box (a box containing it, one inside it) and, for a cylinder or sphere, its
  capsule: the exact shapes the kernel tries where the spheres leave a pair open;
* the scene's obstacles in B (box, cylinder, sphere; a mesh by the box of its vertices' bounds,
  used only to clear, never to claim a collision), each with the geometries it is not checked
  against (allowed touches) and its boxes and capsule as above; an obstacle no point of the arm
  can reach in any configuration (beyond a bound, from the link lengths, on the distance of the
  arm's spheres from B's origin) is left out: the broad phase of the scene, made once per
  environment and arm state (the rows of all obstacles in one pass of array operations);
* the self-collision geometry pairs of the ACM;
* ``rho``: per joint, a bound (m per rad) on the speed of any point of the arm about that joint
  (the distance to the joint's axis along the chain), for the dense re-check's 1 mm rule.

Rebuilt when the model's finger opening, touches, attached object or environment change
(the model caches one per state).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import ModelError
from kejia_arm.planning.collision import _sphere_kernel
from kejia_arm.planning.collision.bounding_spheres import CULL_MARGIN
from kejia_arm.planning.collision.environment import Environment
from kejia_arm.planning.collision.sphere_fit import SphereFit

if TYPE_CHECKING:
    from kejia_arm.planning.collision.collision_model import CollisionModel

#: Inner spheres are narrowed by this much (m): an obstacle must reach this deep into the geometry
#: before the kernel calls the configuration colliding without FCL.
INNER_MARGIN = 1e-5

_LINK_LENGTHS: dict[bytes, NDArray[np.float64]] = {}


def link_lengths(fk_pack: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance between consecutive D-H frame origins (6,), the same in every configuration:
    frame i's origin is frame i-1's plus its rotation times (t_i + d_i z_i) of the constant part."""
    P = np.asarray(fk_pack, dtype=float)
    key = P.tobytes()
    out = _LINK_LENGTHS.get(key)
    if out is None:
        out = np.empty(6)
        for i in range(6):
            C = P[12 + 12 * i : 24 + 12 * i].reshape(3, 4)
            out[i] = float(np.linalg.norm(C[:, 3] + P[84 + i] * C[:, 2]))
        _LINK_LENGTHS[key] = out
    return out


def _sphere_bounds(
    frame: NDArray[np.int64], centre: NDArray[np.float64], radius: NDArray[np.float64], fk_pack: NDArray[np.float64]
) -> tuple[float, NDArray[np.float64]]:
    """(reach, rho): a bound on the distance of any sphere point from B's origin, and per joint j a bound
    on its distance from joint j's axis (spheres on frames >= j only)."""
    ell = link_lengths(fk_pack)
    base = float(np.linalg.norm(np.asarray(fk_pack)[[3, 7, 11]]))
    own = np.linalg.norm(centre, axis=1) + radius
    cum = np.concatenate([[0.0], np.cumsum(ell)])  # cum[f] = sum of the first f link lengths
    reach_each = np.where(frame == 0, own, base + cum[frame] + own)
    rho = np.zeros(6)
    for j in range(1, 7):
        sel = frame >= j
        if sel.any():
            rho[j - 1] = float((cum[frame[sel]] - cum[j] + own[sel]).max())
    return float(reach_each.max()) if reach_each.size else 0.0, rho


#: Obstacle rows by what they are made from (kind, mesh flag, half sizes, centre offset, pose in W, the mount's
#: pose): shared between models, so that a model of a scene whose obstacles another model has packed (a plan's
#: models of one scene, a scene planned in again) packs only its new ones.
_ROWS: dict[bytes, tuple[NDArray[np.float64], NDArray[np.float64], float]] = {}
_ROWS_KEPT = 4096
#: above this many environment objects the rows are made in one fresh pass and not kept: looking up and stacking
#: thousands of kept rows costs as much as making them (a perceived world's boxes, new with each view)
_ROWS_KEPT_MAX_ENV = 256


def _row_keys(envs: Sequence[Any], mount: bytes) -> list[bytes]:
    """Each environment object's key in :data:`_ROWS`: what its row is made from (kind, mesh flag, half sizes,
    centre offset, pose in W) as the bytes of one float64 row, and the mount's pose; all rows in one array."""
    E = len(envs)
    M = np.empty((E, 24))
    M[:, 0] = [e.kind for e in envs]
    M[:, 1] = [e.mesh for e in envs]
    M[:, 2:5] = [e.half for e in envs]
    M[:, 5:8] = [e.off for e in envs]
    M[:, 8:24] = np.reshape([e.X_WG for e in envs], (E, 16))
    raw, w = M.tobytes(), 24 * 8
    return [raw[k * w : (k + 1) * w] + mount for k in range(E)]


def _obstacle_tables(model: CollisionModel) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Rows (E, 16), boxes (E, 8) and distance from B's origin (E,) of every environment object, the new ones in
    one pass of array operations (each row kept by what it is made from, :data:`_ROWS`; all of them in one pass and
    none kept above :data:`_ROWS_KEPT_MAX_ENV` objects)."""
    envs = model._env
    if not envs:
        return np.zeros((0, 16)), np.zeros((0, 8)), np.zeros(0)
    if len(envs) > _ROWS_KEPT_MAX_ENV or envs.has_blocks():  # a block's rows from its arrays, its entries not made
        return _tables_of(model, *envs.arrays())
    keys = _row_keys(envs, model.X_WB.tobytes())
    new = [k for k, key in enumerate(keys) if key not in _ROWS]
    if new:
        rows, boxes, dist = _new_obstacle_tables(model, [envs[k] for k in new])
        made = dict(zip([keys[k] for k in new], zip(list(rows), list(boxes), dist.tolist(), strict=True), strict=True))
        # the kept rows are read before the store is cleared (cleared first, the old rows were gone: a KeyError)
        got = [made.get(key) or _ROWS[key] for key in keys] if len(new) < len(envs) else None
        if len(_ROWS) + len(new) > _ROWS_KEPT:
            _ROWS.clear()
        _ROWS.update(made)
        if got is None:
            return rows, boxes, dist
    else:
        got = [_ROWS[key] for key in keys]
    return np.stack([g[0] for g in got]), np.stack([g[1] for g in got]), np.array([g[2] for g in got])


def _new_obstacle_tables(
    model: CollisionModel, envs: Iterable[Any]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The tables of the entries ``envs`` (any of them, in their order)."""
    env = Environment()
    for e in envs:
        env.append(e)
    return _tables_of(model, *env.arrays())


def _tables_of(
    model: CollisionModel, X_WG: NDArray[np.float64], off: NDArray[np.float64], kind: NDArray[np.int64],
    half: NDArray[np.float64], mesh: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Rows (E, 16), boxes (E, 8) and distance from B's origin (E,) of entries given by their arrays
    (:meth:`~kejia_arm.planning.collision.environment.Environment.arrays`)."""
    E = kind.shape[0]
    R_WC = X_WG[:, :3, :3]
    p_WC = X_WG[:, :3, 3] + np.einsum("eij,ej->ei", R_WC, off)
    X_WB = model.X_WB
    R_CB = np.einsum("eji,jk->eik", R_WC, X_WB[:3, :3])  # R_WC^T R_WB
    p_CB = np.einsum("eji,ej->ei", R_WC, X_WB[:3, 3] - p_WC)  # R_WC^T (p_WB - p_WC)
    h = half.copy()
    cyl, sph = kind == 1, kind == 2
    h[cyl] = np.column_stack([half[cyl, 0], np.zeros(int(cyl.sum())), half[cyl, 1]])
    h[sph] = np.column_stack([half[sph, 0], np.zeros(int(sph.sum())), np.zeros(int(sph.sum()))])
    rows = np.zeros((E, 16))
    rows[:, 0] = np.where(mesh, 3, kind)
    rows[:, 1:10] = R_CB.reshape(E, 9)
    rows[:, 10:13] = p_CB
    rows[:, 13:16] = h
    # a box containing each and one inside it (a cylinder's inscribed square prism, a sphere's cube; none for a
    # mesh's bounds), and the capsule of a cylinder or sphere
    boxes = np.zeros((E, 8))
    r, hl = half[:, 0], half[:, 1]
    solid = ~mesh & (kind == 0)
    boxes[kind == 0, :3] = half[kind == 0]
    boxes[solid, 3:6] = half[solid]
    boxes[cyl] = np.column_stack([r[cyl], r[cyl], hl[cyl], r[cyl] / np.sqrt(2.0), r[cyl] / np.sqrt(2.0), hl[cyl],
                                  r[cyl], hl[cyl]])
    rs = r[sph][:, None]
    boxes[sph] = np.hstack([np.repeat(rs, 3, axis=1), np.repeat(rs / np.sqrt(3.0), 3, axis=1), rs, 0.0 * rs])
    # distance from B's origin (in the obstacle's frame, the point p_CB) to each shape
    ax = np.abs(p_CB)
    box_d = np.linalg.norm(np.maximum(ax - h, 0.0), axis=1)
    cyl_d = np.hypot(np.maximum(np.hypot(p_CB[:, 0], p_CB[:, 1]) - h[:, 0], 0.0), np.maximum(ax[:, 2] - h[:, 2], 0.0))
    sph_d = np.maximum(np.linalg.norm(p_CB, axis=1) - h[:, 0], 0.0)
    dist = np.where(cyl, cyl_d, np.where(sph, sph_d, box_d))
    return rows, boxes, dist


_ARM_TABLES: dict[tuple[object, ...], tuple[tuple[NDArray[Any], ...], list[SphereFit]]] = {}
_Rows = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], SphereFit]
_GEOMETRY_ROWS: dict[tuple[object, ...], _Rows] = {}
_COARSE: dict[tuple[object, ...], NDArray[np.float64]] = {}
_SCENES: dict[tuple[object, ...], tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = {}
_IN_REACH: dict[tuple[object, ...], tuple[NDArray[Any], ...]] = {}
_PAIRS: dict[int, tuple[list[tuple[int, int]], NDArray[np.int64]]] = {}



def _geometry_rows(
    f: SphereFit, frame: int, X: NDArray[np.float64], margin: float
) -> tuple[tuple[object, ...], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(key, outer rows, inner rows, box row) of one geometry hanging from ``frame`` at ``X`` (cached; the
    cache holds the fit, so its id in the key stays its own)."""
    key = (id(f), frame, X.tobytes(), margin)
    hit = _GEOMETRY_ROWS.get(key)
    if hit is None:
        co = f.centres @ X[:3, :3].T + X[:3, 3]
        ci = f.inner_centres @ X[:3, :3].T + X[:3, 3]
        ri = f.inner_radii - INNER_MARGIN
        keep = ri > 0
        box = np.concatenate(
            [X[:3, :3].ravel(), X[:3, :3] @ f.box_centre + X[:3, 3], f.box_half + margin, f.box_inner_half, f.capsule]
        )
        if len(_GEOMETRY_ROWS) > 4096:
            _GEOMETRY_ROWS.clear()
        hit = _GEOMETRY_ROWS[key] = (
            np.column_stack([np.full(len(co), frame), co, f.radii + margin]),
            np.column_stack([np.full(int(keep.sum()), frame), ci[keep], ri[keep]]),
            box,
            f,
        )
    return key, hit[0], hit[1], hit[2]


def _coarse_ball(key: tuple[object, ...], rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """A ball around a link's outer spheres (frame, centre, radius), about the middle of their bounds."""
    hit = _COARSE.get(key)
    if hit is None:
        lo = (rows[:, 1:4] - rows[:, 4:5]).min(axis=0)
        hi = (rows[:, 1:4] + rows[:, 4:5]).max(axis=0)
        c = (lo + hi) / 2
        r = float((np.linalg.norm(rows[:, 1:4] - c, axis=1) + rows[:, 4]).max())
        if len(_COARSE) > 4096:
            _COARSE.clear()
        hit = _COARSE[key] = np.array([rows[0, 0], *c, r * (1 + 1e-12) + 1e-12])
    return hit


def _arm_tables(model: CollisionModel, fits: list[SphereFit], margin: float) -> tuple[NDArray[Any], ...]:
    """(fk, outer, inner, coarse, geoms, rho, reach, geometry boxes) of the arm in its current state (finger
    travel, attached object and its pose), shared between models with the same geometry."""
    G = len(model._g_link)
    fk: NDArray[np.float64] = np.ascontiguousarray(model.params._fk_pack, dtype=np.float64)  # type: ignore[attr-defined]
    key = (
        fk.tobytes(), tuple(model._g_link), tuple(model._g_parent), b"".join(X.tobytes() for X in model._g_X_PG),
        tuple(id(f) for f in fits), margin,
    )
    cached = _ARM_TABLES.get(key)
    if cached is not None:
        return cached[0]
    link_of: dict[str, int] = {}
    outer: list[NDArray[np.float64]] = []
    inner: list[NDArray[np.float64]] = []
    link_keys: list[list[object]] = []
    geoms = np.zeros((G, 5), dtype=np.int64)
    gboxes = np.zeros((G, 20))
    s = t = 0
    for g in range(G):
        name = model._g_link[g]
        if name not in link_of:
            link_of[name] = len(link_of)
            link_keys.append([])
        elif model._g_link[g - 1] != name:
            raise ModelError(f"geometries of link {name} are not contiguous")
        gkey, co, ci, box = _geometry_rows(fits[g], model._g_parent[g] + 1, model._g_X_PG[g], margin)
        link_keys[-1].append(gkey)
        outer.append(co)
        inner.append(ci)
        geoms[g] = (link_of[name], s, s + len(co), t, t + len(ci))
        gboxes[g] = box
        s += len(co)
        t += len(ci)
    O = np.ascontiguousarray(np.vstack(outer))
    I = np.ascontiguousarray(np.vstack(inner)) if t else np.zeros((0, 5))
    K = len(link_of)
    coarse = np.zeros((K, 5))
    for k in range(K):
        mine = geoms[geoms[:, 0] == k]
        coarse[k] = _coarse_ball(tuple(link_keys[k]), O[mine[:, 1].min() : mine[:, 2].max()])
    reach, rho = _sphere_bounds(O[:, 0].astype(np.int64), O[:, 1:4], O[:, 4], fk)
    out = (fk, O, np.ascontiguousarray(I, dtype=float), coarse, geoms, np.ascontiguousarray(rho), np.array(reach),
           gboxes)
    if len(_ARM_TABLES) > 256:
        _ARM_TABLES.clear()
    _ARM_TABLES[key] = (out, list(fits))  # the fits kept: their ids in the key stay theirs
    return out


def arm_reach(model: CollisionModel) -> float:
    """A bound (m) on the distance from B's origin of any point of the model's geometries as they are placed
    now (their outer spheres'), in any configuration."""
    return float(_arm_tables(model, model._g_fit, CULL_MARGIN)[6])


def pack_kernel(model: CollisionModel, fits: list[SphereFit], margin: float) -> tuple[object, dict[str, float]]:
    """The kernel model of ``model``'s current state, and a summary (sphere counts, reach, obstacles kept)."""
    G = len(model._g_link)
    if G > 63:
        raise ModelError(f"the sphere kernel takes at most 63 geometries, the model has {G}")
    fk, O, I, coarse, geoms, rho, reach_a, gboxes = _arm_tables(model, fits, margin)
    reach = float(reach_a)
    K = len(coarse)
    # the scene, in B; obstacles out of reach are left out
    E = len(model._env)
    mount = model.X_WB.tobytes()
    env_key = (mount, model._env.key())
    hit = _SCENES.get(env_key)
    if hit is None:
        if len(_SCENES) > 64:
            _SCENES.clear()
        hit = _SCENES[env_key] = _obstacle_tables(model)
    rows, boxes, dist = hit
    within = _IN_REACH.get((env_key, reach))
    if within is None:  # the obstacles in reach, by the environment and the arm's reach (most states share both)
        ids = np.flatnonzero(dist <= reach).astype(np.int64)
        if len(_IN_REACH) > 256:
            _IN_REACH.clear()
        within = _IN_REACH[(env_key, reach)] = (
            ids, np.ascontiguousarray(rows[ids]), np.ascontiguousarray(boxes[ids]), np.zeros(ids.size, np.int64)
        )
    ids, obstacles, oboxes, no_skip = within
    if model._touch and ids.size:  # the geometries each obstacle is not checked against, as a bit mask
        bits = np.left_shift(np.int64(1), np.arange(G, dtype=np.int64))
        skip = (~model._g_env_pairs[:, ids]).astype(np.int64).T @ bits
    else:
        skip = no_skip
    obstacle_ids = np.ascontiguousarray(np.column_stack([ids, skip]).reshape(-1, 2))
    made = _PAIRS.get(id(model._self_pairs))
    if made is None or made[0] is not model._self_pairs:  # one array per self-pair list (the lists are shared)
        if len(_PAIRS) > 64:
            _PAIRS.clear()
        made = _PAIRS[id(model._self_pairs)] = (
            model._self_pairs, np.ascontiguousarray(np.array(model._self_pairs, dtype=np.int64).reshape(-1, 2))
        )
    pairs = made[1]
    kern = _sphere_kernel.Model(fk, O, I, coarse, geoms, obstacles, obstacle_ids, pairs, E, rho, gboxes, oboxes)
    summary = {
        "outer_spheres": float(len(O)),
        "inner_spheres": float(len(I)),
        "links": float(K),
        "obstacles": float(E),
        "obstacles_in_reach": float(len(ids)),
        "reach_m": reach,
    }
    return kern, summary

"""The collision model's answers from FCL alone: the plain verdict, the colliding pairs, signed
distances and the depth of the allowed touches.

:class:`FclChecks` is a mixin of :class:`~kejia_arm.planning.collision.collision_model.CollisionModel`:

* :meth:`FclChecks.in_collision_fcl` - every geometry placed, every checked pair through
  ``fcl.collide``: the reference the sphere paths are tested against;
* :meth:`FclChecks.check` - every colliding (link, other) pair (:class:`CollisionDetail`): FCL's
  broad-phase manager with contacts for the environment, pairwise FCL for the self-collision pairs
  (nothing asked when the compiled kernel's spheres clear every pair);
* :meth:`FclChecks.touch_penetrations` - how deep each allowed touch overlaps (FCL's penetration
  depth; a pair the kernel finds apart is 0 without asking FCL);
* :meth:`FclChecks.distances` / :meth:`FclChecks.min_distance` - signed distances with witness
  points in W (:class:`DistancePair`, ``fcl.distance``, GJK/EPA).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.planning.collision.kernel_checks import _one_q
from kejia_arm.system.kinematics.dh import N_JOINTS, check_q


@dataclass
class CollisionDetail:
    """Result of :meth:`FclChecks.check`: the colliding pairs (link, other)."""

    in_collision: bool
    pairs: list[tuple[str, str]] = field(default_factory=list)
    out_of_limits: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        return {
            "in_collision": self.in_collision,
            "pairs": [list(p) for p in self.pairs],
            "out_of_limits": self.out_of_limits,
        }

    def __str__(self) -> str:
        if not self.in_collision:
            return "collision-free"
        return "in collision: " + ", ".join(f"{a} - {b}" for a, b in self.pairs)


@dataclass(frozen=True)
class DistancePair:
    """Signed distance (m, negative = penetration) between an arm link and another body, with witness points in W."""

    link: str
    other: str
    distance: float
    p_W_link: NDArray[np.float64]
    p_W_other: NDArray[np.float64]


class FclChecks:
    """The collision model's FCL queries (see the module docstring); mixed into ``CollisionModel``."""

    def in_collision_fcl(self, q: ArrayLike) -> bool:
        """The plain FCL verdict, without the bounding spheres: every geometry placed and every checked
        pair - geometry and obstacle, and the self-collision pairs - through ``fcl.collide``. The
        reference the two fast paths are tested against (they ask FCL the same way for the pairs the
        spheres do not clear). FCL's broad-phase manager (:meth:`check`) calls the narrow phase with
        the objects the other way round; the two orders can differ within a fraction of a micrometre
        of contact (seen: box against cylinder at 5e-8 and 2e-7 m penetration)."""
        qq = check_q(q).reshape(N_JOINTS)
        self._place_all(qq)
        objs = self._g_obj
        req, res = fcl.CollisionRequest(), fcl.CollisionResult()  # no contact is kept: it returns at the first
        for g in range(len(objs)):
            for k in np.nonzero(self._g_env_pairs[g])[0]:
                if fcl.collide(objs[g], self._env[k].obj, req, res) > 0:
                    return True
        for a, b in self._self_pairs:
            if fcl.collide(objs[a], objs[b], req, res) > 0:
                return True
        return False

    def _place_all(self, q: NDArray[np.float64]) -> None:
        F = self._frames(q.reshape(1, N_JOINTS))[0]
        for g, o in enumerate(self._g_obj):
            X = self.X_WB @ (F[self._g_parent[g] + 1] @ self._g_X_PG[g])  # as the fast paths place them
            o.setRotation(X[:3, :3])
            o.setTranslation(X[:3, 3])

    def _manager(self) -> fcl.DynamicAABBTreeCollisionManager:
        if self._env_manager is None:
            m = fcl.DynamicAABBTreeCollisionManager()
            m.registerObjects([e.obj for e in self._env])
            m.setup()
            self._env_manager = m
        return self._env_manager

    def check(self, q: ArrayLike) -> CollisionDetail:
        """Every colliding (link, other) pair at q, and the joints out of limits."""
        qq = np.ascontiguousarray(check_q(q).reshape(N_JOINTS))
        if self._kern.check(qq, False, False) == 0:  # the spheres clear every pair: no pair to name
            return CollisionDetail(False, [], self.params.limits.violations(qq))
        self._place_all(qq)
        pairs: set[tuple[str, str]] = set()
        env_index = {id(e.geom): k for k, e in enumerate(self._env)}
        if self._env:
            m = self._manager()
            for g, o in enumerate(self._g_obj):
                data = fcl.CollisionData(request=fcl.CollisionRequest(num_max_contacts=100, enable_contact=True))
                m.collide(o, data, fcl.defaultCollisionCallback)
                for c in data.result.contacts:
                    for geo in (c.o1, c.o2):
                        k = env_index.get(id(geo))
                        if k is not None and self._g_env_pairs[g, k]:
                            pairs.add((self._g_link[g], self._env[k].name))
        for a, b in self._self_pairs:
            res = fcl.CollisionResult()
            if fcl.collide(self._g_obj[a], self._g_obj[b], self._req, res) > 0:
                pairs.add((self._g_link[a], self._g_link[b]))
        return CollisionDetail(bool(pairs), sorted(pairs), self.params.limits.violations(qq))

    def touch_penetrations(self, q: ArrayLike) -> list[tuple[str, str, float]]:
        """Penetration depth (m) of every allowed touch at q: the fingers (or an attached object) and the
        environment objects they may touch, and an attached object and the gripper that holds it.

        Allowed touches are left out of every collision verdict; this says how far they overlap
        (FCL's contact penetration depth, 0 where the two do not intersect; a pair the compiled kernel
        finds apart is 0 without asking FCL). Sorted deepest first. Planners hold them to
        :data:`TOUCH_TOLERANCE`.
        """
        qq = _one_q(q)
        kern = self._kern
        req = fcl.CollisionRequest(num_max_contacts=16, enable_contact=True)
        # (geometry, other FCL object or None where the kernel finds the two apart, name), in a fixed order
        pairs: list[tuple[int, fcl.CollisionObject | None, str]] = []
        for g, k in zip(*np.nonzero(~self._g_env_pairs), strict=True):
            e = self._env[int(k)]
            pairs.append((int(g), None if kern.apart(qq, int(g), int(k), False) else e.obj, e.name))
        placed = {g for g, o, _ in pairs if o is not None}
        if self._attached is not None:
            obj, a = self._attached
            for g, link in enumerate(self._g_link):
                if g != a and self._allowed(link, obj):
                    apart = kern.apart(qq, g, a, True)
                    pairs.append((g, None if apart else self._g_obj[a], obj))
                    if not apart:
                        placed |= {g, a}
        if placed:
            F = self.frames_single(qq)  # only the geometries of the pairs FCL measures are placed
            for g in placed:
                X = self.X_WB @ (F[self._g_parent[g] + 1] @ self._g_X_PG[g])
                self._g_obj[g].setRotation(X[:3, :3])
                self._g_obj[g].setTranslation(X[:3, 3])
        out: list[tuple[str, str, float]] = []
        for g, other, name in pairs:
            depth = 0.0
            if other is not None:
                res = fcl.CollisionResult()
                if fcl.collide(self._g_obj[g], other, req, res) > 0:
                    depth = max((float(c.penetration_depth) for c in res.contacts), default=0.0)
            out.append((self._g_link[g], name, depth))
        return sorted(out, key=lambda x: -x[2])

    def deepest_touch(self, Q: ArrayLike, tolerance: float) -> tuple[int, tuple[str, str, float]] | None:
        """The first row of Q (N, 6) where an allowed touch overlaps by more than ``tolerance`` (m), and
        that row's deepest touch (link, other, depth); None if no row has one. The same as asking
        :meth:`touch_penetrations` row by row (tested), with the pairs listed once for all rows: most
        rows cost a few kernel calls (pairs it finds apart are 0 without FCL)."""
        rows = np.ascontiguousarray(check_q(Q).reshape(-1, N_JOINTS))
        kern = self._kern
        # (geometry, the other's environment index or geometry, self pair?, other's FCL object, name), in
        # touch_penetrations' order
        pairs: list[tuple[int, int, bool, fcl.CollisionObject, str]] = []
        for g, k in zip(*np.nonzero(~self._g_env_pairs), strict=True):
            e = self._env[int(k)]
            pairs.append((int(g), int(k), False, e.obj, e.name))
        if self._attached is not None:
            obj, a = self._attached
            for g, link in enumerate(self._g_link):
                if g != a and self._allowed(link, obj):
                    pairs.append((g, a, True, self._g_obj[a], obj))
        if not pairs:
            return None
        req = fcl.CollisionRequest(num_max_contacts=16, enable_contact=True)
        for i in range(rows.shape[0]):
            qq = rows[i]
            near = [p for p in pairs if not kern.apart(qq, p[0], p[1], p[2])]
            if not near:
                continue
            F = self.frames_single(qq)
            for g in {p[0] for p in near} | {p[1] for p in near if p[2]}:
                X = self.X_WB @ (F[self._g_parent[g] + 1] @ self._g_X_PG[g])
                self._g_obj[g].setRotation(X[:3, :3])
                self._g_obj[g].setTranslation(X[:3, 3])
            best: tuple[str, str, float] | None = None
            for g, _, _, other, name in near:
                res = fcl.CollisionResult()
                if fcl.collide(self._g_obj[g], other, req, res) > 0:
                    depth = max((float(c.penetration_depth) for c in res.contacts), default=0.0)
                    if depth > tolerance and (best is None or depth > best[2]):
                        best = (self._g_link[g], name, depth)
            if best is not None:
                return i, best
        return None

    def distances(
        self, q: ArrayLike, *, max_distance: float = math.inf, include_self: bool = True
    ) -> list[DistancePair]:
        """Signed distance and witness points (in W) of every checked (link, other) pair within ``max_distance``.

        One entry per pair of bodies (the nearest of their primitives). Pairs allowed by the
        ACM, and allowed touches, are left out.
        """
        qq = check_q(q).reshape(N_JOINTS)
        if self._far:  # every obstacle is measured: those the broad phase left out come back
            self._restore_far()
            self._rebuild()
        self._place_all(qq)
        best: dict[tuple[str, str], DistancePair] = {}

        def consider(a: str, b: str, oa: fcl.CollisionObject, ob_: fcl.CollisionObject) -> None:
            req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
            res = fcl.DistanceResult()
            d = float(fcl.distance(oa, ob_, req, res))
            if d > max_distance:
                return
            key = (a, b)
            if key not in best or d < best[key].distance:
                best[key] = DistancePair(a, b, d, np.array(res.nearest_points[0]), np.array(res.nearest_points[1]))

        for g, o in enumerate(self._g_obj):
            for k, e in enumerate(self._env):
                if self._g_env_pairs[g, k]:
                    consider(self._g_link[g], e.name, o, e.obj)
        if include_self:
            for a, b in self._self_pairs:
                consider(self._g_link[a], self._g_link[b], self._g_obj[a], self._g_obj[b])
        return sorted(best.values(), key=lambda p: p.distance)

    def min_distance(self, q: ArrayLike) -> float:
        """Smallest signed distance over all checked pairs (m); inf if there is nothing to check."""
        ds = self.distances(q)
        return ds[0].distance if ds else math.inf

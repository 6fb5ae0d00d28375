"""The numpy reference path of the collision model: bounding spheres culled by numpy array operations,
FCL's exact test for the pairs they do not clear.

:class:`NumpyCulling` is a mixin of :class:`~kejia_arm.planning.collision.collision_model.CollisionModel`
(it uses the model's geometry lists and the sphere constants its ``_rebuild`` sets):

* :meth:`NumpyCulling.in_collision_numpy` - one configuration: every geometry's bounding spheres
  (:mod:`kejia_arm.planning.collision.bounding_spheres`) against the obstacles' bounding boxes and
  against the spheres of the self-collision pairs, in a handful of array operations;
* :meth:`NumpyCulling.in_collision_batch_numpy` - many, in chunks of 64 configurations, each sphere
  first bounded over the chunk;
* :meth:`NumpyCulling.step_displacement` - a bound on how far any point of the arm moves between
  consecutive configurations (from the same spheres).

The same verdicts as the compiled kernel and the plain FCL check; the benchmark's reference for the
kernel. The obstacle tables are made when this path is first used in a model state.
"""

from __future__ import annotations

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError
from kejia_arm.system.kinematics import _kinematics
from kejia_arm.system.kinematics.dh import N_JOINTS, check_q
from kejia_arm.system.kinematics.spatial import rotation_angles

_SHAPE1 = (6,)
_ONES4 = np.ones(4)
_ONES3 = np.ones(3)
_EYE4 = np.eye(4)
#: Configurations culled per array operation in a batch.
_CULL_CHUNK = 64
#: Above this share of pairs within reach of a chunk, all pairs are tested (one product) instead of a selection.
_SPARSE_SHARE = 0.15


class NumpyCulling:
    """The collision model's numpy culling (see the module docstring); mixed into ``CollisionModel``."""

    def _numpy_tables(self) -> None:
        """The sphere and obstacle tables of the numpy culling (:meth:`in_collision_numpy`,
        :meth:`_candidate_arrays`, :meth:`_centres`), made on the path's first use in a model state."""
        if self.__dict__.get("_numpy_ready"):
            return
        self._numpy_ready = True
        self._sphere_tables()  # type: ignore[attr-defined]
        S = self._s_radius.shape[0]
        E = len(self._env)
        s_env = self._g_env_pairs[self._s_geom]  # (S, E)
        X_CB = [e.X_CW @ self.X_WB for e in self._env]  # the culling works in the mount frame B
        # every obstacle by its box (a cylinder or sphere by its bounding box), all in one product
        if E:
            RtP = np.zeros((4, 3 * E))
            boxes = []
            for j, e in enumerate(self._env):
                RtP[:3, 3 * j : 3 * j + 3] = X_CB[j][:3, :3].T
                RtP[3, 3 * j : 3 * j + 3] = X_CB[j][:3, 3]
                h = e.half
                boxes.append(h if e.kind == 0 else (np.array([h[0], h[0], h[1]]) if e.kind == 1 else np.full(3, h[0])))
            self._b_RtP = RtP
            self._b_Rt3 = np.ascontiguousarray(RtP[:3])
            self._b_p3 = RtP[3].copy()
            # per obstacle: local = c @ Rte[e] + pe[e]
            self._b_Rte = np.stack([RtP[:3, 3 * j : 3 * j + 3] for j in range(E)])
            self._b_pe = RtP[3].reshape(E, 3).copy()
            self._b_half = np.concatenate(boxes)
            self._b_he = self._b_half.reshape(E, 3).copy()
            self._b_sum = np.kron(np.eye(E), np.ones((3, 1)))  # (3E, E): sums each obstacle's three terms
            self._b_r2 = self._s_r2[:, None]
            self._b_mask = None if s_env.all() else np.ascontiguousarray(s_env)
            # flat index (sphere, obstacle) -> geometry * E + obstacle
            self._b_key = (self._s_geom[:, None] * E + np.arange(E)[None, :]).ravel()
        else:
            self._b_RtP = self._b_half = self._b_sum = self._b_r2 = self._b_mask = self._b_key = None
            self._b_Rt3 = self._b_p3 = self._b_Rte = self._b_pe = self._b_he = None
        # one configuration: the obstacle rows and the self-pair rows in one array (see in_collision)
        self._u_SE = S * E
        RtP4 = np.zeros((4, 4 * E))
        half4 = np.zeros((E, 4))
        if E:
            for j in range(E):
                RtP4[:, 4 * j : 4 * j + 3] = self._b_RtP[:, 3 * j : 3 * j + 3]
                half4[j, :3] = self._b_half[3 * j : 3 * j + 3]
            thr_env = np.where(s_env, self._s_r2[:, None], -1.0).ravel()  # -1: pair not checked
            key_env = self._b_key
        else:
            thr_env = np.zeros(0)
            key_env = np.zeros(0, dtype=int)
        self._u_RtP = RtP4
        self._u_half = np.vstack([np.tile(half4, (S, 1)), np.zeros((self._p_a.size, 4))])
        self._u_thr = np.concatenate([thr_env, self._p_thr2])
        self._u_key = np.concatenate([key_env, -1 - self._p_pair])

    def _centres(self, F: NDArray[np.float64]) -> NDArray[np.float64]:
        """Bounding-sphere centres in B (n, S, 3) for frames F (n, 8, 4, 4): one product per parent frame."""
        self._numpy_tables()
        n = F.shape[0]
        C = np.empty((n, self._s_radius.shape[0], 3))
        for f, sel in self._c_parents:
            X = np.ascontiguousarray(F[:, f, :3, :]).reshape(3 * n, 4) @ self._c_h[:, sel]
            C[:, sel] = X.reshape(n, 3, -1).transpose(0, 2, 1)
        return C

    def _candidate_arrays(self, C: NDArray[np.float64]) -> tuple[list[int], list[int], list[int], list[int]]:
        """Geometry pairs the bounding spheres do not clear, for sphere centres C (n, S, 3) in B, ordered
        by configuration: (config, 0 = environment / 1 = self, geometry, environment index or second
        geometry), as lists.

        Each sphere against each obstacle's box (a cylinder or sphere obstacle by its bounding box:
        looser, still conservative; exact point-to-box distance) and the sphere pairs of the
        self-collision pairs, in chunks of ``_CULL_CHUNK`` configurations (small array products:
        fast, and below the size where the BLAS library starts threads). Per chunk, each sphere's
        centres are first bounded by one ball (around the middle of their bounding box): the
        (sphere, obstacle) and sphere pairs whose balls stay out of reach cannot overlap in any
        configuration of the chunk and are not tested one by one (exact: the distance to a box,
        or between two points, changes by at most the distance the points move)."""
        self._numpy_tables()
        n, S, _ = C.shape
        E = len(self._env)
        GE = len(self._g_link) * max(E, 1)
        parts = []
        for a in range(0, n, _CULL_CHUNK):
            Cc = C[a : a + _CULL_CHUNK]
            m = Cc.shape[0]
            lo, hi = Cc.min(axis=0), Cc.max(axis=0)
            mid = (lo + hi) * 0.5
            d = hi - lo
            reach = self._s_radius + 0.5 * np.sqrt((d * d) @ _ONES3)  # (S,)
            if E:
                L = mid @ self._b_Rt3
                L += self._b_p3
                np.abs(L, out=L)
                L -= self._b_half
                np.maximum(L, 0.0, out=L)
                L *= L
                near = (L @ self._b_sum) <= (reach * reach)[:, None]  # (S, E)
                if self._b_mask is not None:
                    near &= self._b_mask
                ss, ee = np.nonzero(near)
                if ss.size > _SPARSE_SHARE * near.size:  # many pairs within reach (far-apart configurations): all
                    L = Cc.reshape(m * S, 3) @ self._b_Rt3
                    L += self._b_p3
                    np.abs(L, out=L)
                    L -= self._b_half
                    np.maximum(L, 0.0, out=L)
                    L *= L
                    hit = ((L @ self._b_sum).reshape(m, S, E) <= self._b_r2) & near
                    if hit.any():
                        ii, gg, ee = np.nonzero(np.logical_or.reduceat(hit, self._g_starts, axis=1))
                        parts.append((ii + a, np.zeros_like(ii), gg, ee))
                elif ss.size:
                    Lk = np.einsum("nkj,kji->nki", Cc[:, ss], self._b_Rte[ee]) + self._b_pe[ee]
                    np.abs(Lk, out=Lk)
                    Lk -= self._b_he[ee]
                    np.maximum(Lk, 0.0, out=Lk)
                    Lk *= Lk
                    ii, kk = np.nonzero((Lk @ _ONES3) <= self._s_r2[ss])
                    if ii.size:
                        u = np.unique(ii * GE + self._s_geom[ss[kk]] * E + ee[kk])
                        g, e = np.divmod(u % GE, E)
                        parts.append((u // GE + a, np.zeros_like(u), g, e))
            if self._p_a.size:
                dm = mid[self._p_a] - mid[self._p_b]
                rr = reach[self._p_a] + reach[self._p_b]
                near_p = (dm * dm) @ _ONES3 <= rr * rr
                kk = np.arange(near_p.size) if near_p.sum() > _SPARSE_SHARE * near_p.size else np.flatnonzero(near_p)
                if kk.size:
                    dd = Cc[:, self._p_a[kk]] - Cc[:, self._p_b[kk]]
                    dd *= dd
                    ii, jj = np.nonzero((dd @ _ONES3) <= self._p_thr2[kk])
                    if ii.size:
                        npair = len(self._self_pairs)
                        u = np.unique(ii * npair + self._p_pair[kk[jj]])
                        k = u % npair
                        parts.append((u // npair + a, np.ones_like(u), self._p_ga[k], self._p_gb[k]))
        if not parts:
            return [], [], [], []
        ci, ck, ca, cb = (np.concatenate([p[j] for p in parts]) for j in range(4))
        if len(parts) > 1:
            o = np.argsort(ci, kind="stable")
            ci, ck, ca, cb = ci[o], ck[o], ca[o], cb[o]
        return ci.tolist(), ck.tolist(), ca.tolist(), cb.tolist()

    def _candidates(self, F: NDArray[np.float64]) -> dict[int, list[tuple[int, int, int]]]:
        """Pairs whose bounding spheres overlap, per configuration: (0, geometry, env) or (1, geom, geom)."""
        cand: dict[int, list[tuple[int, int, int]]] = {}
        for i, k, a, b in zip(*self._candidate_arrays(self._centres(F)), strict=True):
            cand.setdefault(i, []).append((k, a, b))
        return cand

    def _place(self, Fi: NDArray[np.float64], g: int) -> None:
        X = self.X_WB @ (Fi[self._g_parent[g] + 1] @ self._g_X_PG[g])
        o = self._g_obj[g]
        o.setRotation(X[:3, :3])
        o.setTranslation(X[:3, 3])

    def in_collision_numpy(self, q: ArrayLike) -> bool:
        """The numpy culling's verdict on one configuration (the benchmark's reference for the compiled
        kernel): the bounding spheres of every
        geometry are tested in a few array operations against the obstacles' bounding boxes
        (a cylinder or sphere obstacle by its box: looser, still conservative) and against the
        spheres of the other geometries of the self-collision pairs; only the pairs they do not
        clear go to FCL's exact test (``fcl.collide``), and the first FCL collision decides. If
        the spheres clear every pair the configuration is free without asking FCL. Same
        verdict as :meth:`in_collision_fcl`, the plain FCL check (tested).
        """
        if not (type(q) is np.ndarray and q.shape == _SHAPE1 and q.dtype == np.float64 and q.flags.c_contiguous):
            q = np.ascontiguousarray(check_q(q).reshape(N_JOINTS))
        self._numpy_tables()
        self._checks += 1
        F = np.empty((N_JOINTS + 2, 4, 4))  # as frames_single (inline: the call is a tenth of the time)
        F[0] = _EYE4
        if _kinematics.fk_frames(self.params._fk_pack, q, F[1:], 1):  # type: ignore[attr-defined]
            raise InputError("joint configuration contains NaN or inf")
        # homogeneous sphere centres in B (S, 4): every frame row times the local centres, picked
        C = (F.reshape(-1, 4) @ self._c_h).ravel()[self._c_take4].reshape(-1, 4)
        # one array for both tests: rows (sphere, obstacle) = the centre in the obstacle's frame,
        # rows (sphere pair) = the difference of the two centres; then the distance to the box
        # (zero half sizes for the pairs) against the reach of the spheres
        SE = self._u_SE
        V = np.empty((SE + self._p_a.size, 4))
        if SE:
            np.matmul(C, self._u_RtP, out=V[:SE].reshape(C.shape[0], -1))
        np.matmul(self._p_M, C, out=V[SE:])
        np.abs(V, out=V)
        V -= self._u_half
        np.maximum(V, 0.0, out=V)  # what lies outside the box (all of a pair's difference)
        V *= V
        flagged = np.flatnonzero((V @ _ONES4) <= self._u_thr)
        if not flagged.size:
            return False
        return self._fcl_pairs(F, self._u_key[flagged].tolist())  # FCL decides the pairs left open

    def in_collision_batch_numpy(
        self, Q: ArrayLike, *, stop_at_first: bool = False, frames: NDArray[np.float64] | None = None
    ) -> NDArray[np.bool_]:
        """The numpy culling's verdicts for configurations Q (N, 6), as :meth:`in_collision_batch` (the
        benchmark's reference for the compiled kernel)."""
        Q = check_q(Q).reshape(-1, N_JOINTS)
        n = Q.shape[0]
        if n <= 2 and frames is None:  # the array set-up costs more than it saves
            out = np.zeros(n, dtype=bool)
            for i in range(n):
                out[i] = self.in_collision_numpy(Q[i])
                if out[i] and stop_at_first:
                    out[i:] = True
                    break
            return out
        self._checks += n
        F = self._frames(Q) if frames is None else frames
        out = np.zeros(n, dtype=bool)
        ci, ck, ca, cb = self._candidate_arrays(self._centres(F))
        if not ci:
            return out
        objs = self._g_obj
        env_objs = [e.obj for e in self._env]
        parent, X_PG, X_WB = self._g_parent, self._g_X_PG, self.X_WB
        req, res = self._req, self._res
        cur, done = -1, -1
        placed: set[int] = set()
        Fi = F[0]
        for i, k, a, b in zip(ci, ck, ca, cb, strict=True):
            if i == done:
                continue
            if i != cur:
                cur, Fi = i, F[i]
                placed = set()
            for g in (a,) if k == 0 else (a, b):
                if g not in placed:
                    X = X_WB @ (Fi[parent[g] + 1] @ X_PG[g])
                    objs[g].setRotation(X[:3, :3])
                    objs[g].setTranslation(X[:3, 3])
                    placed.add(g)
            if fcl.collide(objs[a], env_objs[b] if k == 0 else objs[b], req, res) > 0:
                res.is_collision = False
                res.contacts.clear()  # the result is reused: FCL appends its contact
                out[i] = True
                done = i
                if stop_at_first:
                    out[i:] = True
                    break
        return out

    def step_displacement(self, Q: ArrayLike, *, frames: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Bound (m) on how far any point of the arm's collision geometry (and an attached object)
        moves between consecutive configurations of Q (n, 6) -> (n-1,). ``frames``: :meth:`frames` of Q.

        Each point lies in one of the bounding spheres of its link; between two poses of the
        link it moves at most |delta c| + angle(R_a^T R_b) * r for that sphere (centre c, radius r).
        """
        F = self._frames(check_q(Q).reshape(-1, N_JOINTS)) if frames is None else frames
        C = self._centres(F)
        dC = np.diff(C, axis=0)
        dc = np.sqrt(np.einsum("nsk,nsk->ns", dC, dC))  # (n-1, S)
        R = F[:, :, :3, :3]
        ang = rotation_angles(np.swapaxes(R[:-1], -1, -2) @ R[1:])  # angle(R_a^T R_b) per frame, (n-1, 7)
        return (dc + ang[:, self._s_parent] * self._s_radius[None]).max(axis=1)

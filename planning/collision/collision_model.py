"""Collision model of the arm in a scene: :class:`CollisionModel`, its geometry and its state.

Geometry: the URDF's collision primitives (``urdf/kejia_arm.urdf``) become
``fcl.CollisionObject``s; their poses come from the vectorized D-H forward kinematics
(``dh.fk_frames``): each URDF link frame *is* the D-H frame (``system/model/urdf_model.py``),
the gripper palm is welded to link 6 and the fingers slide along +-y of the tool frame by
the finger position (0..0.04 m each; the opening between the fingers is twice that).

Queries (``q``: six joint angles in rad, frames: W = scene world, B = arm mount), each from the
module of its concern, mixed into :class:`CollisionModel`:

* :mod:`kejia_arm.planning.collision.kernel_checks` - :meth:`CollisionModel.in_collision` (one
  configuration, OMPL's state validity checker), :meth:`CollisionModel.in_collision_batch` (many),
  :meth:`CollisionModel.edge_in_collision` (the states of a straight segment: the motion validator,
  the dense re-check), each in one call of the compiled collision kernel
  (:mod:`kejia_arm.planning.collision._sphere_kernel`, tables from
  :mod:`kejia_arm.planning.collision.kernel_pack`): FK fused with spheres fitted to every geometry
  (:mod:`kejia_arm.planning.collision.sphere_fit`), checked against the obstacles in reach and the
  self-collision pairs, the pairs the spheres leave open tried by the shapes' own support functions
  and a search for a common point. The kernel answers free or colliding only with a certificate
  (margins of micrometres); FCL's exact test (``fcl.collide``) decides the pairs it leaves open,
  the first FCL collision deciding. Same verdicts as :meth:`CollisionModel.in_collision_fcl` (tested).
* :mod:`kejia_arm.planning.collision.numpy_culling` - :meth:`CollisionModel.in_collision_numpy`,
  :meth:`CollisionModel.in_collision_batch_numpy`: the same verdicts by bounding spheres culled in
  numpy (a handful of array operations per configuration, batches in chunks of 64 with each sphere
  bounded over the chunk first), FCL for the pairs the spheres do not clear: the benchmark's
  reference for the kernel; and :meth:`CollisionModel.step_displacement`.
* :mod:`kejia_arm.planning.collision.fcl_checks` - :meth:`CollisionModel.in_collision_fcl`, the plain
  FCL verdict without the spheres (every geometry placed, every checked pair through ``fcl.collide``):
  the reference the fast paths are tested against; :meth:`CollisionModel.check`, the same verdict with
  detail (every colliding pair); :meth:`CollisionModel.touch_penetrations`, how deep the allowed
  touches go; :meth:`CollisionModel.distances` / :meth:`CollisionModel.min_distance`, signed
  distances with witness points ``p_W_link``, ``p_W_other`` (``fcl.distance``, GJK/EPA), for
  clearance and linearized collision constraints.

This module holds the model's geometry lists, its state (finger travel, allowed touches, attached
object, environment) and the per-state constants. The culling works in the mount frame B (the FK's
frame; the obstacles are moved into B once). Per-state constants (geometry poses in their link
frames, pair lists, the kernel's tables; the numpy path's sphere and obstacle tables when that path
is used) are computed when the finger travel, the allowed touches, the attached object or the
environment change, and cached by that state.

Self-collision uses the allowed-collision matrix of :mod:`kejia_arm.planning.collision.allowed_collisions`
(adjacent links and pairs never seen colliding in a sample). The environment is the
scene's obstacles and graspable objects; a grasped object is :meth:`CollisionModel.attach`-ed to the
tool frame (then it moves with the gripper, is checked against the environment and against
the links other than the gripper, and is no longer part of the environment).
:meth:`CollisionModel.allow_touch` lets the fingers touch one object (the one being grasped).
"""

from __future__ import annotations

import os
from pathlib import Path

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError
from kejia_arm.paths import ARM_URDF
from kejia_arm.planning.collision.arm_geometry import FINGER_STROKE, ArmGeometry, load_arm_geometry
from kejia_arm.planning.collision.bounding_spheres import CULL_MARGIN, bounding_spheres, cull_shape
from kejia_arm.planning.collision.environment import ENV_IDS, NO_OFFSET, EnvBlock, EnvEntry, Environment
from kejia_arm.planning.collision.fcl_checks import CollisionDetail as CollisionDetail
from kejia_arm.planning.collision.fcl_checks import DistancePair as DistancePair
from kejia_arm.planning.collision.fcl_checks import FclChecks
from kejia_arm.planning.collision.fcl_geometry import fcl_geometry
from kejia_arm.planning.collision.kernel_checks import DENSE_CARTESIAN_STEP as DENSE_CARTESIAN_STEP
from kejia_arm.planning.collision.kernel_checks import DENSE_JOINT_STEP as DENSE_JOINT_STEP
from kejia_arm.planning.collision.kernel_checks import EDGE_STEP as EDGE_STEP
from kejia_arm.planning.collision.kernel_checks import KernelChecks
from kejia_arm.planning.collision.kernel_pack import arm_reach
from kejia_arm.planning.collision.numpy_culling import NumpyCulling
from kejia_arm.planning.collision.sphere_fit import SphereFit, fit_spheres
from kejia_arm.planning.world.broad_phase import obstacles_near
from kejia_arm.planning.world.obstacle_blocks import BoxBlock, obstacle_name, parts_at
from kejia_arm.planning.world.scene import Box, Mesh, Obstacle, Scene, Shape, collector_paused
from kejia_arm.system.kinematics import _kinematics
from kejia_arm.system.kinematics.dh import N_JOINTS, DHParameters, check_q, fk_frames, nominal
from kejia_arm.system.model.frames import BASE_FRAME, FINGER_LINKS, GRIPPER_BASE, GRIPPER_LINKS

_SHAPE1 = (6,)
_EYE4 = np.eye(4)

_STRUCTURES: dict[tuple[object, ...], dict[str, object]] = {}
_SELF_PAIRS: dict[tuple[object, ...], list[tuple[int, int]]] = {}
_Template = tuple[ArmGeometry, list[tuple[NDArray[np.float64], NDArray[np.float64]]], list[SphereFit]]
_TEMPLATES: dict[tuple[str, int, int], _Template] = {}


_TEMPLATE_FCL: dict[int, tuple[ArmGeometry, list[fcl.CollisionGeometry]]] = {}  # by id of the (kept) template
_FIXED_X_PG: dict[int, tuple[ArmGeometry, dict[object, NDArray[np.float64]]]] = {}  # frames (fingers' by travel)
_RESOLVED: dict[str, Path] = {}  # an absolute URDF path as given -> resolved (the file is still stat-ed each time)


def _arm_template(urdf: str | Path) -> _Template:
    """The URDF's collision geometry, each primitive's bounding spheres (the numpy culling) and its
    sphere fit (the compiled filter), made once per file version (a model is built per planning problem)."""
    given = os.fspath(urdf)
    path = _RESOLVED.get(given)
    if path is None:
        path = Path(given).resolve()
        if os.path.isabs(given):  # a relative path depends on the working folder: resolved every time
            _RESOLVED[given] = path
    try:
        st = path.stat()
        key = (str(path), st.st_mtime_ns, st.st_size)
    except OSError:
        key = None
    hit = _TEMPLATES.get(key) if key is not None else None
    if hit is None:
        geo = load_arm_geometry(urdf)
        hit = (
            geo,
            [bounding_spheres(g.shape) for g in geo.geometries],
            [fit_spheres(g.shape, excess=False) for g in geo.geometries],
        )
        if key is not None:
            _TEMPLATES[key] = hit
    return hit


_OBJECT_SPHERES: dict[Shape, tuple[tuple[NDArray[np.float64], NDArray[np.float64]], SphereFit]] = {}


def _object_spheres(shape: Shape) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64]], SphereFit]:
    """An attachable object's bounding spheres and sphere fit, made once per shape (read-only, shared between
    models: a plan builds its own model, and the same object is held in many plans). A mesh, whose equality
    leaves its vertices out, is fitted every time."""
    hit = None if isinstance(shape, Mesh) else _OBJECT_SPHERES.get(shape)
    if hit is None:
        hit = (bounding_spheres(shape), fit_spheres(shape, excess=False))
        if not isinstance(shape, Mesh):
            if len(_OBJECT_SPHERES) > 256:
                _OBJECT_SPHERES.clear()
            _OBJECT_SPHERES[shape] = hit
    return hit


# ------------------------------------------------------------------ the model
#: Deepest overlap (m) an allowed touch may have: fingers on the object they grasp, a held object in
#: the gripper or on the surface it is lifted from. The same as the scene's tolerance for an
#: object resting on its support (object_contacts.OVERLAP_TOL); the fingers closed to where they
#: stop on the object overlap it by ~1e-17 m.
TOUCH_TOLERANCE = 0.001
#: The broad phase leaves out obstacles this much (m) beyond the bare arm's reach: an attached object may
#: stick out this far past the arm before they come back (a held object of the scenes sticks out < 0.15 m).
FAR_MARGIN = 0.25


class CollisionModel(KernelChecks, NumpyCulling, FclChecks):
    """The arm (with gripper) in a scene; see the module docstring for the queries.

    ``finger_position`` is each finger's travel (0 = closed, 0.04 m = open), which sets
    the gripper opening ``2 * finger_position``. ``acm`` defaults to the stored
    allowed-collision matrix.
    """

    def __init__(
        self,
        scene: Scene | None,
        params: DHParameters | None = None,
        *,
        finger_position: float = FINGER_STROKE,
        acm: frozenset[tuple[str, str]] | None = None,
        urdf: str | Path = ARM_URDF,
    ):
        from kejia_arm.planning.collision.allowed_collisions import load_allowed_collisions

        self.params = params or nominal()
        self.scene = scene
        self.X_WB = np.eye(4) if scene is None else np.asarray(scene.X_WB, dtype=float)
        self.geometry, spheres, fits = _arm_template(urdf)
        self.acm: frozenset[tuple[str, str]] = acm if acm is not None else load_allowed_collisions().pairs
        self._checks = 0  # configurations checked by the numpy paths (the kernels count their own)
        self._finger = -1.0
        self._req = fcl.CollisionRequest()
        self._res = fcl.CollisionResult()
        # ---- arm geometries
        self._g_link: list[str] = []
        self._g_parent: list[int] = []  # -1 base, 0..5 D-H frames
        self._g_X_PG: list[NDArray[np.float64]] = []
        self._g_X_LG: list[NDArray[np.float64]] = []
        self._g_obj: list[fcl.CollisionObject] = []
        self._g_spheres: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
        self._g_fit: list[SphereFit] = []
        geoms = _TEMPLATE_FCL.get(id(self.geometry))
        if geoms is None:  # FCL's geometries of the arm, shared by the models (each has its own objects)
            geoms = (self.geometry, [fcl_geometry(g.shape) for g in self.geometry.geometries])
            _TEMPLATE_FCL[id(self.geometry)] = geoms
        for lg, sph, fit, gm in zip(self.geometry.geometries, spheres, fits, geoms[1], strict=True):
            self._add_arm_geometry(lg.link, lg.shape, lg.X_LG, sph, fcl.CollisionObject(gm, fcl.Transform()), fit)
        self._n_robot_geoms = len(self._g_link)
        self._attached: tuple[str, int] | None = None  # (object name, geometry index)
        self._touch: set[tuple[str, str]] = set()
        self._env = Environment()
        self._env_manager: fcl.DynamicAABBTreeCollisionManager | None = None
        self._far: list[int] = []  # scene obstacles left out: beyond the arm's reach (see _add_scene)
        self.far_radius = float("inf")
        if scene is not None:
            self._add_scene(scene)
        self.set_finger_position(finger_position)

    def _add_scene(self, scene: Scene) -> None:
        """The scene's objects, and its obstacles that some point of the arm could reach: the broad phase.

        An obstacle whose bounding sphere lies farther than :attr:`far_radius` from B's origin (the
        bare arm's reach at any finger travel, from its spheres, plus :data:`FAR_MARGIN`) is left out of
        the environment: no verdict can change, since no point of the arm comes that far. It comes back
        (:meth:`_restore_far`) if a state reaches farther (an attached object sticking out beyond the
        margin; checked after each change of state), if a touch names it, and for :meth:`distances`,
        which measures every obstacle."""
        self._finger = FINGER_STROKE  # the bound holds for any travel: a finger moves at most the stroke
        self._place_geometries()
        self.far_radius = arm_reach(self) + FINGER_STROKE + FAR_MARGIN
        self._finger = -1.0
        near = obstacles_near(scene, self.X_WB[:3, 3], self.far_radius)
        far = np.ones(len(scene.obstacles), dtype=bool)
        far[near] = False
        self._far = np.flatnonzero(far).tolist()
        self._add_obstacles(scene, near)
        self._env_manager = None
        for o in scene.objects:
            self._add_env(o.name, o.shape, o.X_WO)

    def _add_obstacles(self, scene: Scene, indices: list[int]) -> None:
        """Environment entries for the scene's obstacles ``indices`` (ascending), in order: a box block's boxes
        among them as one block of arrays (see environment.EnvBlock), the others one entry each."""
        for part, mine in parts_at(scene.obstacles, indices):
            if isinstance(part, BoxBlock):
                self._env.add_block(EnvBlock(part, mine))
            else:
                self._add_singles([part[i] for i in mine.tolist()])

    def _add_singles(self, obstacles: list[Obstacle]) -> None:
        """Environment entries for ``obstacles``, in order; many boxes given one by one (a tuple of them) are filled
        in directly, as :meth:`_add_env` would make them."""
        boxes = [ob for ob in obstacles if type(ob.shape) is Box]
        if len(boxes) > 1:  # their half sizes in one array, not one by one
            halves = iter(np.array([ob.shape.size for ob in boxes], dtype=np.float64) / 2)  # type: ignore[union-attr]
        new, env, ids, asarray = object.__new__, self._env, ENV_IDS, np.asarray
        with collector_paused():  # an entry a box: see collector_paused
            for ob in obstacles:
                if len(boxes) < 2 or type(ob.shape) is not Box:
                    self._add_env(ob.name, ob.shape, ob.X_WG)
                    continue
                # what _add_env makes of a box (cull_shape: kind 0, half the size, no offset), filled in directly;
                # the offset is one zero vector, read only, shared by them all
                e = new(EnvEntry)
                e.name, e.shape, e.X_WG, e.kind = ob.name, ob.shape, asarray(ob.X_WG, dtype=float), 0
                e.half, e.off, e.mesh, e.uid, e._geom, e._obj = next(halves), NO_OFFSET, False, next(ids), None, None
                env.append(e)

    def _restore_far(self) -> None:
        """Put the obstacles the broad phase left out back into the environment (after the others)."""
        if not self._far or self.scene is None:
            return
        far, self._far = self._far, []
        self._add_obstacles(self.scene, far)
        self._env_manager = None

    # ---- construction helpers
    def _parent_of(self, link: str) -> int:
        if link == BASE_FRAME:
            return -1
        if link.startswith("link"):
            return int(link[4:]) - 1
        return N_JOINTS - 1  # gripper links and attached objects hang from link6

    def _add_arm_geometry(
        self,
        link: str,
        shape: Shape,
        X_LG: NDArray[np.float64],
        spheres: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        obj: fcl.CollisionObject | None = None,
        fit: SphereFit | None = None,
    ) -> int:
        self._g_link.append(link)
        self._g_parent.append(self._parent_of(link))
        self._g_X_LG.append(np.asarray(X_LG, dtype=float))
        self._g_X_PG.append(np.asarray(X_LG, dtype=float))  # completed by _update_gripper_frames
        self._g_obj.append(fcl.CollisionObject(fcl_geometry(shape), fcl.Transform()) if obj is None else obj)
        self._g_spheres.append(bounding_spheres(shape) if spheres is None else spheres)
        self._g_fit.append(fit_spheres(shape, excess=False) if fit is None else fit)
        return len(self._g_link) - 1

    def _add_env(self, name: str, shape: Shape, X_WG: NDArray[np.float64]) -> None:
        X_WG = np.asarray(X_WG, dtype=float)
        kind, half, off = cull_shape(shape)
        self._env.append(EnvEntry(name, shape, X_WG, kind, half, off, isinstance(shape, Mesh)))
        self._env_manager = None

    def _link_frame_in_parent(self, link: str) -> NDArray[np.float64]:
        g = self.geometry
        if link == GRIPPER_BASE:
            return g.X_6G
        if link in FINGER_LINKS:
            T = np.eye(4)  # pose(travel * axis): a translation
            T[:3, 3] = self._finger * np.asarray(g.finger_axis[link], dtype=float)
            return g.X_6G @ g.X_GF[link] @ T
        return np.eye(4)

    _self_pairs: list[tuple[int, int]]  # geometry pairs checked for self-collision (set by _rebuild_now)
    _g_env_pairs: NDArray[np.bool_]  # (geometry, environment object) pairs checked (set by _rebuild_now)

    def _rebuild(self) -> None:
        """The per-state constants of the verdicts: each arm geometry's pose in its parent frame (the
        fingers' at the current travel), the self-collision pairs, the (geometry, environment object)
        pairs checked (allowed touches left out), and the kernel's tables for the state.

        Cached by the model's state (finger travel, allowed touches, which object is attached, the
        environment; the kernel's tables also by the attached object's pose). The numpy path's sphere
        and obstacle tables are made from them when that path is first used in a state
        (:meth:`_sphere_tables`)."""
        if self._far and self._touch and any(self._env.position(n) is None for _, n in self._touch):
            self._restore_far()  # a touch names an obstacle left out
        att = None if self._attached is None else self._attached[0]
        key = (self._finger, frozenset(self._touch), att, self._env.key())
        cache = self.__dict__.setdefault("_rebuild_cache", {})
        hit = cache.get(key)
        self._numpy_ready = False  # the numpy path's tables, made when that path is used
        if hit is None:
            self._rebuild_now()
            if len(cache) > 256:
                cache.clear()
            cache[key] = (self._self_pairs, self._g_env_pairs, self._g_X_PG[: self._n_robot_geoms])
        else:
            self._self_pairs, self._g_env_pairs, robot = hit
            self._g_X_PG = list(robot) + self._g_X_LG[self._n_robot_geoms :]
        self._set_kernel(key)
        self._check_reach()

    def _check_reach(self) -> None:
        """The obstacles left out come back if this state's arm reaches past the broad phase's radius."""
        if self._far and self.kernel_summary["reach_m"] > self.far_radius:
            self._restore_far()
            self._rebuild()

    def _pairs(self) -> list[tuple[int, int]]:
        """The self-collision geometry pairs (different links, not allowed by the ACM or by holding an
        object), shared between models with the same geometries, attached object and ACM."""
        att = None if self._attached is None else self._attached[0]
        key = (tuple(self._g_link), att, self.acm)
        pairs = _SELF_PAIRS.get(key)
        if pairs is None:
            n = len(self._g_link)
            links = self._g_link
            pairs = [
                (i, j)
                for i in range(n)
                for j in range(i + 1, n)
                if links[i] != links[j] and not self._allowed(links[i], links[j])
            ]
            if len(_SELF_PAIRS) > 64:
                _SELF_PAIRS.clear()
            _SELF_PAIRS[key] = pairs
        return pairs

    def _structure(self) -> dict[str, object]:
        """The numpy path's constants that depend only on which geometries there are (the arm's, and an
        attached object's) and on the ACM: sphere radii and owners, the self-collision pairs' sphere
        pairs. Shared between models (read-only arrays)."""
        att = None if self._attached is None else self._attached[0]
        counts = [len(r) for _, r in self._g_spheres]
        radius = np.concatenate([r for _, r in self._g_spheres]) + CULL_MARGIN
        key = (tuple(self._g_link), tuple(self._g_parent), tuple(counts), radius.tobytes(), att, self.acm)
        st = _STRUCTURES.get(key)
        if st is not None:
            return st
        n = len(self._g_link)
        s_geom = np.repeat(np.arange(n), counts)
        S = radius.size
        g_parent_idx = np.array(self._g_parent) + 1  # index into the frames (mount frame at 0)
        s_parent = g_parent_idx[s_geom]
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
        spheres_of = [np.arange(starts[g], starts[g] + counts[g]) for g in range(n)]
        parents = []  # (frame, spheres hanging from it: a slice where contiguous)
        for f in np.unique(s_parent).tolist():
            ix = np.nonzero(s_parent == f)[0]
            parents.append((f, slice(int(ix[0]), int(ix[-1]) + 1) if ix[-1] - ix[0] + 1 == ix.size else ix))
        self_pairs = self._pairs()
        pa = [np.repeat(spheres_of[a], counts[b]) for a, b in self_pairs]
        pb = [np.tile(spheres_of[b], counts[a]) for a, b in self_pairs]
        p_a = np.concatenate(pa) if pa else np.zeros(0, dtype=int)
        p_b = np.concatenate(pb) if pb else np.zeros(0, dtype=int)
        sizes = np.array([counts[a] * counts[b] for a, b in self_pairs], dtype=int)
        P = p_a.size
        p_M = np.zeros((P, S))  # sphere-pair centre differences as one product
        p_M[np.arange(P), p_a] = 1.0
        p_M[np.arange(P), p_b] -= 1.0
        st = {
            "_s_radius": radius,
            "_s_r2": radius**2,
            "_s_geom": s_geom,
            "_s_parent": s_parent,
            "_g_parent_idx": g_parent_idx,
            "_g_starts": starts,
            "_c_parents": parents,
            "_c_take4": ((s_parent[:, None] * 4 + np.arange(4)[None, :]) * S + np.arange(S)[:, None]).ravel(),
            "_p_a": p_a,
            "_p_b": p_b,
            "_p_thr2": (radius[p_a] + radius[p_b]) ** 2,
            "_p_starts": np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int) if sizes.size else np.zeros(0, int),
            "_p_ga": np.array([a for a, _ in self_pairs], dtype=int),
            "_p_gb": np.array([b for _, b in self_pairs], dtype=int),
            "_p_pair": np.repeat(np.arange(len(self_pairs)), sizes),
            "_p_M": p_M,
        }
        if len(_STRUCTURES) > 64:
            _STRUCTURES.clear()
        _STRUCTURES[key] = st
        return st

    def _sphere_tables(self) -> None:
        """The numpy path's sphere constants of the current state (:meth:`_structure`, and the bounding
        spheres' centres in their parent frames, homogeneous (4, S)); made by that path's first use in a
        state (:meth:`NumpyCulling._numpy_tables`)."""
        self.__dict__.update(self._structure())
        self._s_centre = np.concatenate(
            [c @ X[:3, :3].T + X[:3, 3] for (c, _), X in zip(self._g_spheres, self._g_X_PG, strict=True)]
        )
        self._c_h = np.vstack([self._s_centre.T, np.ones(self._s_radius.shape[0])])

    def _place_geometries(self) -> None:
        """Each arm geometry's pose in the frame it hangs from (the fingers' at the current travel)."""
        fixed = _FIXED_X_PG.setdefault(id(self.geometry), (self.geometry, {}))[1]  # read-only, shared
        for i in range(self._n_robot_geoms):
            link = self._g_link[i]
            key: int | tuple[int, float] = (i, self._finger) if link in FINGER_LINKS else i  # a finger's by travel
            X = fixed.get(key)
            if X is None:
                X = self._link_frame_in_parent(link) @ self._g_X_LG[i]
                if len(fixed) > 4096:
                    fixed.clear()
                fixed[key] = X
            self._g_X_PG[i] = X

    def _rebuild_now(self) -> None:
        n = len(self._g_link)
        self._place_geometries()
        self._self_pairs = self._pairs()
        # environment pairs to check
        E = len(self._env)
        self._g_env_pairs = np.ones((n, E), dtype=bool)
        if self._touch:
            env_index = {en: self._env.position(en) for _, en in self._touch}
            for i in range(n):
                for lk, en in self._touch:
                    j = env_index[en]
                    if lk == self._g_link[i] and j is not None:
                        self._g_env_pairs[i, j] = False

    def _allowed(self, a: str, b: str) -> bool:
        if self._attached is not None:
            obj = self._attached[0]
            if obj in (a, b):
                other = b if a == obj else a
                return other in GRIPPER_LINKS or other == "link6"
        return (a, b) in self.acm or (b, a) in self.acm

    # ---- configuration of the model
    @property
    def finger_position(self) -> float:
        return self._finger

    def set_finger_position(self, s: float) -> None:
        """Each finger's travel s in [0, 0.04] m (opening between the fingers = 2 s)."""
        if not (0.0 <= s <= FINGER_STROKE + 1e-12):
            raise InputError(f"finger position must lie in [0, {FINGER_STROKE}] m, got {s}")
        if float(s) == self._finger and "_kern" in self.__dict__:
            return
        self._finger = float(s)
        self._rebuild()

    def set_opening(self, width: float) -> None:
        """Gripper opening between the fingers' inner faces (m), 0 .. 0.08."""
        self.set_finger_position(width / 2.0)

    def attach(self, object_name: str, X_TO: ArrayLike) -> None:
        """Attach a scene object to the tool frame T at ``X_TO`` (its pose in T); it leaves the environment."""
        X = self._check_attach(object_name, X_TO)
        if self._attached is not None:
            self._detach_only()
        self._attach_only(object_name, X)
        self._rebuild()

    def detach(self, X_WO: ArrayLike | None = None) -> None:
        """Remove the attached object from the gripper. It returns to the environment at ``X_WO``
        (default: its pose in the scene, where it was picked up)."""
        if self._attached is None:
            return
        self._detach_only(X_WO)
        self._rebuild()

    def configure(
        self,
        finger_position: float | None = None,
        *,
        attached: tuple[str, ArrayLike] | None = None,
        touches: set[tuple[str, str]] | frozenset[tuple[str, str]] = frozenset(),
    ) -> None:
        """Set the finger travel (unchanged if None), the attached object ((name, X_TO) or None =
        nothing attached; the object returns to where it was picked up) and the allowed touches
        (as :meth:`set_allowed_touches`) in one step: the constants are updated once, not after
        each change as with the single setters."""
        if finger_position is not None and not (0.0 <= finger_position <= FINGER_STROKE + 1e-12):
            raise InputError(f"finger position must lie in [0, {FINGER_STROKE}] m, got {finger_position}")
        before = (self._finger, frozenset(self._touch), self.attached)
        moved = False
        if attached is None:
            if self._attached is not None:
                self._detach_only()
        else:
            name, X_TO = attached
            X = self._check_attach(name, X_TO)
            cur = self._attached
            if cur is None or cur[0] != name or not np.array_equal(self._g_X_LG[cur[1]], self.params.tool @ X):
                if cur is not None:
                    self._detach_only()
                self._attach_only(name, X)
                moved = True
        if finger_position is not None:
            self._finger = float(finger_position)
        self._touch = set(touches)
        if moved or before != (self._finger, frozenset(self._touch), self.attached):
            self._rebuild()

    def _check_attach(self, object_name: str, X_TO: ArrayLike) -> NDArray[np.float64]:
        if self.scene is None:
            raise InputError("no scene: nothing to attach")
        self.scene.object(object_name)  # raises for an unknown name
        X = np.asarray(X_TO, dtype=float)
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise InputError("X_TO must be a finite 4x4 pose")
        return X

    def _attach_only(self, object_name: str, X_TO: NDArray[np.float64]) -> None:
        obj = self.scene.object(object_name)  # type: ignore[union-attr]
        parts = self.__dict__.setdefault("_attach_parts", {})
        if object_name not in parts:  # the FCL object and spheres of an object, made once
            fobj = fcl.CollisionObject(fcl_geometry(obj.shape), fcl.Transform())
            parts[object_name] = (fobj, *_object_spheres(obj.shape))
        fobj, spheres, fit = parts[object_name]
        idx = self._add_arm_geometry(object_name, obj.shape, self.params.tool @ X_TO, spheres, fobj, fit)
        self._attached = (object_name, idx)
        for finger in FINGER_LINKS:
            self._touch.discard((finger, object_name))
        k = self._env.position(object_name)
        if k is not None:  # kept, with its place in the list, for the return
            self.__dict__.setdefault("_env_objects", {})[object_name] = (k, self._env[k])
        self._env.remove_named(object_name)
        self._env_manager = None

    def _detach_only(self, X_WO: ArrayLike | None = None) -> None:
        name, idx = self._attached  # type: ignore[misc]
        lists = (self._g_link, self._g_parent, self._g_X_PG, self._g_X_LG, self._g_obj, self._g_spheres, self._g_fit)
        for lst in lists:
            del lst[idx]
        self._attached = None
        if self.scene is not None:
            obj = self.scene.object(name)
            cached = self.__dict__.get("_env_objects", {}).get(name)
            if X_WO is None and cached is not None:
                self._env.insert(min(cached[0], len(self._env)), cached[1])
                self._env_manager = None
            else:
                self._add_env(name, obj.shape, obj.X_WO if X_WO is None else np.asarray(X_WO, dtype=float))

    @property
    def attached(self) -> str | None:
        return None if self._attached is None else self._attached[0]

    def allow_touch(self, object_name: str | None, links: tuple[str, ...] = FINGER_LINKS) -> None:
        """Let ``links`` touch ``object_name`` (e.g. the fingers and the object being grasped); None clears."""
        new = set() if object_name is None else {(lk, object_name) for lk in links}
        if new == self._touch:
            return
        self._touch = new
        self._rebuild()

    def set_allowed_touches(self, pairs: set[tuple[str, str]]) -> None:
        """Replace the allowed (link or attached object, environment object) contacts."""
        if set(pairs) == self._touch:
            return
        self._touch = set(pairs)
        self._rebuild()

    def remove_environment_object(self, name: str) -> None:
        self._restore_far()  # the name may be one left out
        self._env.remove_named(name)
        self._env_manager = None
        self._rebuild()

    @property
    def environment_names(self) -> list[str]:
        """Every object and obstacle of the environment (those the broad phase left out last)."""
        far: list[str] = []
        if self.scene is not None and self._far:  # a box block's names, without making its obstacles
            far = [obstacle_name(part, k) for part, mine in parts_at(self.scene.obstacles, self._far)
                   for k in mine.tolist()]
        return self._env.names() + far

    @property
    def self_pairs(self) -> list[tuple[str, str]]:
        """Link pairs checked for self-collision (not allowed by the ACM)."""
        names = {(self._g_link[i], self._g_link[j]) for i, j in self._self_pairs}
        return sorted({(a, b) if a <= b else (b, a) for a, b in names})

    # ---- kinematics
    def _frames(self, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 8, 4, 4) in the mount frame B: B itself (identity), D-H frames 1..6, the tool frame."""
        out = np.empty((Q.shape[0], N_JOINTS + 2, 4, 4))
        out[:, 0] = _EYE4
        out[:, 1:] = fk_frames(self.params, Q)
        return out

    def frames(self, Q: ArrayLike) -> NDArray[np.float64]:
        """(N, 8, 4, 4) for configurations Q (N, 6): the mount frame, D-H frames 1..6 and the tool
        frame, in the mount frame B (the culling works in B; poses in W are ``X_WB @ frame``). Can be
        passed to :meth:`in_collision_batch` and :meth:`step_displacement` as ``frames``."""
        return self._frames(check_q(Q).reshape(-1, N_JOINTS))

    def geometry_poses(self, q: ArrayLike) -> dict[str, list[NDArray[np.float64]]]:
        """Pose in W of every collision geometry, by link (for drawing and tests)."""
        Q = check_q(q).reshape(1, N_JOINTS)
        F = self._frames(Q)[0]
        out: dict[str, list[NDArray[np.float64]]] = {}
        for i, link in enumerate(self._g_link):
            out.setdefault(link, []).append(self.X_WB @ (F[self._g_parent[i] + 1] @ self._g_X_PG[i]))
        return out

    def frames_single(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """(8, 4, 4) for one configuration: the mount frame, D-H frames 1..6 and the tool frame, in
        the mount frame B. The compiled FK of :mod:`kejia_arm.system.kinematics.fastkin` (its C function, which
        writes straight into the result: ``fastkin.fk_frames`` with one copy less); InputError for
        NaN / inf."""
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != _SHAPE1:
            q = check_q(q).reshape(N_JOINTS)
        out = np.empty((N_JOINTS + 2, 4, 4))
        out[0] = _EYE4
        if _kinematics.fk_frames(self.params._fk_pack, q, out[1:], 1):  # type: ignore[attr-defined]
            raise InputError("joint configuration contains NaN or inf")
        return out

    # ---- statistics and the limits
    @property
    def checks(self) -> int:
        """Configurations checked so far (statistics for planners): by the compiled filter and the numpy paths."""
        return self._checks + sum(k.checked() for k, _ in self.__dict__.get("_kernel_cache", {}).values())

    def is_valid(self, q: ArrayLike) -> bool:
        """Within the joint limits and collision-free."""
        qq = check_q(q)
        return bool(self.params.limits.contains(qq)) and not self.in_collision(qq)

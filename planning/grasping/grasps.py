"""Grasp candidates for boxes and cylinders, with pre-grasp poses and closed-form IK of each.

Frames: W world, B arm mount, T tool (``+z_T`` = approach direction, out of the gripper;
the fingers close along ``y_T``), O the object (centre; for a cylinder ``z_O`` is its axis).

Family of grasps. The fingers close across the object along a *clamp axis* ``y_T``; the
approach ``z_T`` is perpendicular to it, tilted down from the horizontal by ``tilt``:
``z_T = cos(tilt) h - sin(tilt) z_W`` with ``h`` the horizontal unit vector perpendicular
to ``y_T``. ``tilt = 0`` is a side grasp, 90 deg a top grasp, in between a tilted grasp.

* box standing upright: the clamp axis is one of the box's horizontal axes (both signs),
  provided the box is at most ``MAX_GRASP_WIDTH`` wide across it; the approach comes from
  either side along the other horizontal axis;
* upright cylinder: the clamp axis is any horizontal direction (``yaw_step`` apart);
* tilts ``TILTS_DEG``, and grasp heights along the object's axis from its centre up to
  ``FINGER_HALF_WIDTH`` below its top. The tool point starts at that grasp point and is pulled
  back along ``-z_T`` until no point of the object lies more than ``PALM_CLEARANCE_Z`` behind
  it (the palm's face is 0.03 m behind the tool point); shifts beyond ``MAX_DEPTH_SHIFT`` would
  leave the grasp point beyond the fingertips (0.02 m past the tool point) and are dropped;
* objects that do not stand upright (``z_O`` more than 10 deg off ``z_W``) get only the grasps
  across their own axes that are perpendicular to the approach.

Pre-grasp: the grasp pose backed off by ``approach_distance`` along ``-z_T`` (``back``, the
default and the only one of the original family). ``pre_grasps`` adds others of the same grasp
(:func:`pre_grasp_poses`): half as far back (``back_short``), straight above (``above``) and
between the two (``back_above``); the pick asks for all of them, since near the arm's inner edge
of reach the backed-off pre-grasp had no IK and beside a neighbour it met the neighbour. The
lift after closing goes straight up by ``lift_height`` in W.

IK: every candidate pose goes through :func:`~kejia_arm.system.kinematics.numeric_ik.ik_batch_any` (the closed form
:func:`~kejia_arm.system.kinematics.inverse_kinematics.ik_batch` on the nominal arm, numeric IK on a calibrated one)
(all closed-form branches within the joint limits); each in-limit branch is one
candidate. The pre-grasp configuration is the IK solution of the pre-grasp pose nearest to
the grasp configuration.

Ranking cost (dimensionless, lower is better)::

    cost = |q_grasp - q_ref|_2 [rad] + 2 * max(0, 0.1 - m) / 0.1 + 0.3 * tilt [rad] + PRE_GRASP_COST[pre-grasp]

``m`` is the smallest margin of ``q_grasp`` to a joint limit as a fraction of that joint's
range (so grasps within 10 % of a limit pay up to 2), and the tilt term prefers side grasps,
which leave the most room to the support surface.

Gripper opening: each finger travels 0..0.04 m (its inner face that far from the tool's
x_T-z_T plane). The fingers close until they touch the object: per grasp, the closed travel is
the object's extent along ``+-y_T`` from the tool point (:func:`closed_travel`; for a box the
half size across the faces the fingers grasp, not its narrowest half width). The approach is
made with one opening per object, ``OPEN_CLEARANCE`` beyond the widest of its grasps, at most
0.04 m (:func:`open_travel`). A grasp whose closed travel exceeds the stroke is dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError
from kejia_arm.planning.collision.arm_geometry import FINGER_STROKE
from kejia_arm.planning.world.scene import MAX_GRASP_WIDTH, Box, Cylinder, GraspableObject, Scene, invert
from kejia_arm.system.kinematics.dh import N_JOINTS, DHParameters, nominal
from kejia_arm.system.kinematics.numeric_ik import ik_batch_any

TILTS_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
#: the tilts halfway between those of TILTS_DEG: a second family of grasps, tried where the first gave no plan
#: (in a world seen by a camera, what blocks every grasp of the first family may leave one between them free)
BETWEEN_TILTS_DEG = (7.5, 22.5, 37.5, 52.5, 67.5, 82.5)
#: Clearance per finger beyond the object's half width when approaching (m).
OPEN_CLEARANCE = 0.01
APPROACH_DISTANCE = 0.04
LIFT_HEIGHT = 0.05
UPRIGHT_TOL_DEG = 10.0
#: The palm's front face is 0.03 m behind the tool point; the object must stay this far (m) ahead of it.
PALM_CLEARANCE_Z = 0.026
#: Half the fingers' width along x_T (m): grasp heights keep the fingers on the object.
FINGER_HALF_WIDTH = 0.012
#: The pre-grasps of a grasp (:func:`pre_grasp_poses`) and what each adds to its ranking cost: backed
#: off along -z_T (the original), the same at SHORT_PRE_GRASP of the distance, straight above the
#: grasp, and between the two (45 deg). Near the inner edge of reach or beside a neighbour the
#: pre-grasp backed off toward the arm had no IK or met the neighbour while another had neither.
PRE_GRASP_COST: dict[str, float] = {"back": 0.0, "back_above": 0.3, "above": 0.4, "back_short": 0.5}
PRE_GRASPS = tuple(PRE_GRASP_COST)
#: the ``back_short`` pre-grasp's distance as a fraction of the approach distance
SHORT_PRE_GRASP = 0.5
#: Largest pull-back of the tool point from the grasp point (the fingertips reach 0.02 m past it) (m).
MAX_DEPTH_SHIFT = 0.018


@dataclass
class GraspCandidate:
    """One grasp with one IK branch. Poses 4x4 in W; configurations (6,) rad."""

    object_name: str
    kind: str  # side | tilted | top
    tilt: float  # rad below horizontal
    X_WT: NDArray[np.float64]  # tool pose at the grasp
    X_WT_pre: NDArray[np.float64]  # tool pose at the pre-grasp
    X_TO: NDArray[np.float64]  # object pose in the tool frame (for attaching)
    q_grasp: NDArray[np.float64]
    q_pre: NDArray[np.float64]
    finger_open: float  # per-finger travel on approach (m)
    finger_closed: float  # per-finger travel when holding (m)
    cost: float
    branch: int
    notes: list[str] = field(default_factory=list)
    pre_grasp: str = "back"  # which of PRE_GRASPS

    def as_dict(self) -> dict[str, object]:
        return {
            "object": self.object_name,
            "kind": self.kind,
            "tilt_deg": math.degrees(self.tilt),
            "X_WT": self.X_WT.tolist(),
            "X_WT_pre": self.X_WT_pre.tolist(),
            "q_grasp": self.q_grasp.tolist(),
            "q_pre": self.q_pre.tolist(),
            "finger_open": self.finger_open,
            "finger_closed": self.finger_closed,
            "cost": self.cost,
            "pre_grasp": self.pre_grasp,
        }


def _tool_pose(
    p_W: NDArray[np.float64], y_T: NDArray[np.float64], h: NDArray[np.float64], tilt: float
) -> NDArray[np.float64]:
    ct, st = math.cos(tilt), math.sin(tilt)
    z = np.array([ct * h[0], ct * h[1], ct * h[2] - st])
    z /= math.sqrt(z @ z)
    y = y_T - (y_T @ z) * z
    y /= math.sqrt(y @ y)
    x = np.array([y[1] * z[2] - y[2] * z[1], y[2] * z[0] - y[0] * z[2], y[0] * z[1] - y[1] * z[0]])
    X = np.eye(4)
    X[:3, 0], X[:3, 1], X[:3, 2], X[:3, 3] = x, y, z, p_W
    return X


_Poses = tuple[list[tuple[str, float]], NDArray[np.float64]]
#: grasp poses by object shape, pose and family (a plan asks for the same object's poses twice): (kind, tilt)
#: of each and the poses stacked (n, 4, 4), read-only
_POSES: dict[tuple[object, ...], _Poses] = {}


def grasp_poses(
    obj: GraspableObject, *, yaw_step_deg: float = 15.0, tilts_deg: tuple[float, ...] = TILTS_DEG
) -> list[tuple[str, float, NDArray[np.float64]]]:
    """Candidate tool poses ``X_WT`` at the grasp: (kind, tilt, pose); each call gets its own arrays."""
    kinds, X = _pose_stack(obj, yaw_step_deg, tilts_deg)
    return [(k, t, X[i].copy()) for i, (k, t) in enumerate(kinds)]


def _pose_stack(obj: GraspableObject, yaw_step_deg: float = 15.0, tilts_deg: tuple[float, ...] = TILTS_DEG) -> _Poses:
    """:func:`grasp_poses` as (kind, tilt) per pose and the poses (n, 4, 4), made once per object pose (read-only)."""
    key = (obj.shape, np.asarray(obj.X_WO, dtype=float).tobytes(), float(yaw_step_deg), tuple(tilts_deg))
    hit = _POSES.get(key)
    if hit is None:
        made = _grasp_poses(obj, yaw_step_deg, tuple(tilts_deg))
        X = np.stack([p[2] for p in made]) if made else np.zeros((0, 4, 4))
        X.flags.writeable = False
        hit = ([(k, t) for k, t, _ in made], X)
        if len(_POSES) > 64:
            _POSES.clear()
        _POSES[key] = hit
    return hit


def _grasp_poses(
    obj: GraspableObject, yaw_step_deg: float, tilts_deg: tuple[float, ...]
) -> list[tuple[str, float, NDArray[np.float64]]]:
    X = obj.X_WO
    R = X[:3, :3]
    p = X[:3, 3]
    up = np.array([0.0, 0.0, 1.0])
    upright = abs(float(R[:, 2] @ up)) >= math.cos(math.radians(UPRIGHT_TOL_DEG))
    out: list[tuple[str, float, NDArray[np.float64]]] = []

    def kind_of(t: float) -> str:
        return "side" if t == 0 else ("top" if abs(t - math.pi / 2) < 1e-9 else "tilted")

    clamps: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []  # (y_T, h)
    if isinstance(obj.shape, Cylinder) and upright:
        for k in range(int(round(360.0 / yaw_step_deg))):
            a = math.radians(k * yaw_step_deg)
            h = np.array([math.cos(a), math.sin(a), 0.0])
            clamps.append((np.cross(up, h), h))
    elif isinstance(obj.shape, Box) and upright:
        for ax_clamp, ax_app in ((0, 1), (1, 0)):
            if obj.shape.size[ax_clamp] > MAX_GRASP_WIDTH:
                continue
            yc = R[:, ax_clamp].copy()
            yc[2] = 0.0
            yc /= np.linalg.norm(yc)
            ha = R[:, ax_app].copy()
            ha[2] = 0.0
            ha /= np.linalg.norm(ha)
            for sy in (1.0, -1.0):
                for sh in (1.0, -1.0):
                    clamps.append((sy * yc, sh * ha))
    else:
        # lying object: clamp across a horizontal-ish object axis, approach from above only
        axes = [0, 1] if isinstance(obj.shape, Box) else [0, 1]
        for ax in axes:
            width = obj.shape.size[ax] if isinstance(obj.shape, Box) else 2 * obj.shape.radius
            if width > MAX_GRASP_WIDTH:
                continue
            yc = R[:, ax].copy()
            if abs(yc[2]) > 0.5:
                continue
            yc[2] = 0.0
            yc /= np.linalg.norm(yc)
            ha = np.cross(yc, up)
            for sy in (1.0, -1.0):
                clamps.append((sy * yc, ha))
        tilts_deg = (90.0,)
    hh = _half_extent(obj, R[:, 2]) if upright else 0.0
    heights = sorted({0.0, 0.5 * max(0.0, hh - FINGER_HALF_WIDTH), max(0.0, hh - FINGER_HALF_WIDTH)})
    if not clamps:
        return out
    # every (clamp, tilt, height) at once, in that nesting order
    Y = np.array([y for y, _ in clamps])[:, None, :]  # (m, 1, 3)
    Hd = np.array([h for _, h in clamps])[:, None, :]
    tilts = np.radians(np.asarray(tilts_deg, dtype=float))
    ct, st = np.cos(tilts)[None, :], np.sin(tilts)[None, :]
    z = np.stack([ct * Hd[..., 0], ct * Hd[..., 1], ct * Hd[..., 2] - st], axis=-1)  # approach axis (m, t, 3)
    z /= np.sqrt(z[..., 0] ** 2 + z[..., 1] ** 2 + z[..., 2] ** 2)[..., None]
    y = Y - (Y[..., 0] * z[..., 0] + Y[..., 1] * z[..., 1] + Y[..., 2] * z[..., 2])[..., None] * z
    y /= np.sqrt(y[..., 0] ** 2 + y[..., 1] ** 2 + y[..., 2] ** 2)[..., None]
    x = np.stack(
        [
            y[..., 1] * z[..., 2] - y[..., 2] * z[..., 1],
            y[..., 2] * z[..., 0] - y[..., 0] * z[..., 2],
            y[..., 0] * z[..., 1] - y[..., 1] * z[..., 0],
        ],
        axis=-1,
    )
    m, t, k = z.shape[0], z.shape[1], len(heights)
    Xs = np.zeros((m, t, k, 4, 4))
    Xs[..., 3, 3] = 1.0
    Xs[..., :3, 0] = x[:, :, None]
    Xs[..., :3, 1] = y[:, :, None]
    Xs[..., :3, 2] = z[:, :, None]
    Xs[..., :3, 3] = p
    Xs[..., 2, 3] += np.asarray(heights)
    # pull the tool point back along -z_T until the object clears the palm
    back = _support_many(obj, -z[:, :, None, :], Xs[..., :3, 3])
    shift = np.maximum(0.0, back - PALM_CLEARANCE_Z)
    keep = shift <= MAX_DEPTH_SHIFT
    Xs[..., :3, 3] -= shift[..., None] * z[:, :, None, :]
    kinds = [kind_of(float(tl)) for tl in tilts]
    for i, j, _h in zip(*np.nonzero(keep), strict=True):
        out.append((kinds[j], float(tilts[j]), Xs[i, j, _h].copy()))
    return out


def _support_many(obj: GraspableObject, u: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`_support` for directions u (..., 3) and points p (..., 3) (broadcast)."""
    R = obj.X_WO[:3, :3]
    c = obj.X_WO[:3, 3]
    uo = u @ R  # R^T u for each row
    if isinstance(obj.shape, Box):
        half = np.asarray(obj.shape.size, dtype=float) / 2
        ext = np.abs(uo[..., 0]) * half[0] + np.abs(uo[..., 1]) * half[1] + np.abs(uo[..., 2]) * half[2]
    else:
        a = np.abs(uo[..., 2])
        ext = a * obj.shape.length / 2 + obj.shape.radius * np.sqrt(np.maximum(0.0, 1 - a * a))
    d = c - p
    return ext + (d[..., 0] * u[..., 0] + d[..., 1] * u[..., 1] + d[..., 2] * u[..., 2])


def _half_extent(obj: GraspableObject, u: NDArray[np.float64]) -> float:
    """Support of the object about its centre in direction u (m)."""
    return _support(obj, u, obj.X_WO[:3, 3])


def _support(obj: GraspableObject, u: NDArray[np.float64], p: NDArray[np.float64]) -> float:
    """max over the object's points x of (x - p) . u (m)."""
    R = obj.X_WO[:3, :3]
    c = obj.X_WO[:3, 3]
    uo = R.T @ u
    if isinstance(obj.shape, Box):
        ext = float(np.abs(uo) @ (np.asarray(obj.shape.size) / 2))
    else:
        a = abs(float(uo[2]))
        ext = a * obj.shape.length / 2 + obj.shape.radius * math.sqrt(max(0.0, 1 - a * a))
    return ext + float((c - p) @ u)


def closed_travel(obj: GraspableObject, X_WT: NDArray[np.float64]) -> float:
    """Per-finger travel (m) at which the fingers of the grasp with tool pose ``X_WT`` stop on the object.

    The larger of the object's extents along ``+y_T`` and ``-y_T`` from the tool point (each
    finger's inner face moves along ``+-y_T``): for a box, the half size across the faces the
    fingers grasp. May exceed the stroke (such a grasp is dropped).
    """
    y = X_WT[:3, 1]
    p = X_WT[:3, 3]
    return max(_support(obj, y, p), _support(obj, -y, p))


def closed_travels(obj: GraspableObject, X_WT: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`closed_travel` of many grasps at once: tool poses (n, 4, 4) -> (n,) m."""
    X = np.asarray(X_WT, dtype=float).reshape(-1, 4, 4)
    y = X[:, :3, 1]
    p = X[:, :3, 3]
    return np.maximum(_support_many(obj, y, p), _support_many(obj, -y, p))


def open_travel(obj: GraspableObject, poses: list[tuple[str, float, NDArray[np.float64]]] | None = None) -> float:
    """Per-finger travel (m) on the approach, the same for every grasp of the object (the free-space
    path and the pre-grasp checks use one opening): ``OPEN_CLEARANCE`` beyond the widest closed
    travel among its grasps that fit the stroke, at most the stroke."""
    X = _pose_stack(obj)[1] if poses is None else np.stack([X for _, _, X in poses]) if poses else np.zeros((0, 4, 4))
    return _open_of(obj, closed_travels(obj, X))


def _open_of(obj: GraspableObject, closed: NDArray[np.float64]) -> float:
    """:func:`open_travel` from the closed travels of the object's grasps."""
    closed = closed[closed <= FINGER_STROKE]
    widest = float(closed.max()) if closed.size else obj.width / 2.0
    return min(FINGER_STROKE, widest + OPEN_CLEARANCE)


def pre_grasp_poses(X_WT: NDArray[np.float64], name: str, distance: float) -> NDArray[np.float64]:
    """Tool poses (n, 4, 4) of the pre-grasp ``name`` (:data:`PRE_GRASPS`) of the grasps ``X_WT`` (n, 4, 4).

    Every pre-grasp keeps the grasp's orientation and lies off it in the plane of ``x_T`` and
    ``z_T``, never ahead along ``+z_T``: the straight approach then moves the open fingers
    parallel to the faces they close on and the palm toward the object no faster than along
    the approach axis, so no pre-grasp of the family runs the gripper into the object.
    ``above`` is ``distance`` straight up in W; for a grasp whose closing axis is not horizontal
    it is turned into that plane (the part of ``z_W`` square to ``y_T``).
    """
    X = np.array(X_WT, dtype=float, copy=True)
    z = X[:, :3, 2]
    y = X[:, :3, 1]
    up = np.array([0.0, 0.0, 1.0])
    up_t = up[None, :] - (y @ up)[:, None] * y  # z_W without its part along y_T
    up_t /= np.maximum(np.linalg.norm(up_t, axis=1), 1e-9)[:, None]
    # never ahead along +z_T: drop the part of "up" that would push the palm toward the object
    up_t -= np.maximum(0.0, np.sum(up_t * z, axis=1))[:, None] * z
    up_t /= np.maximum(np.linalg.norm(up_t, axis=1), 1e-9)[:, None]
    if name == "back":
        d = -z * distance
    elif name == "back_short":
        d = -z * distance * SHORT_PRE_GRASP
    elif name == "above":
        d = up_t * distance
    elif name == "back_above":
        v = up_t - z
        d = v / np.maximum(np.linalg.norm(v, axis=1), 1e-9)[:, None] * distance
    else:
        raise InputError(f"unknown pre-grasp {name!r} (one of {list(PRE_GRASPS)})")
    X[:, :3, 3] += d
    return X


def grasp_candidates(
    scene: Scene,
    object_name: str,
    *,
    params: DHParameters | None = None,
    q_ref: ArrayLike | None = None,
    approach_distance: float = APPROACH_DISTANCE,
    yaw_step_deg: float = 15.0,
    tilts_deg: tuple[float, ...] = TILTS_DEG,
    pre_grasps: tuple[str, ...] = ("back",),
) -> tuple[list[GraspCandidate], dict[str, int]]:
    """All grasp candidates of an object with in-limit IK branches, cheapest first.

    ``pre_grasps``: the pre-grasps tried for every grasp pose, names of :data:`PRE_GRASPS`
    (``"back"`` alone is the original family; each further one adds a candidate per grasp
    whose pre-grasp has IK, ranked with :data:`PRE_GRASP_COST` added).

    Returns ``(candidates, counts)`` where ``counts`` has the number of poses tried, poses
    with an IK solution and candidates (branches). Collision checks are left to the caller.
    """
    params = params or nominal()
    obj = scene.object(object_name)
    q_ref = np.asarray(scene.q_start if q_ref is None else q_ref, dtype=float).reshape(-1)
    if q_ref.size != N_JOINTS or not np.all(np.isfinite(q_ref)):
        raise InputError(f"q_ref must be 6 finite joint angles, got {q_ref.tolist()}")
    if not approach_distance > 0:
        raise InputError(f"approach_distance must be positive, got {approach_distance}")
    bad = [p for p in pre_grasps if p not in PRE_GRASPS]
    if bad or not pre_grasps:
        raise InputError(f"pre_grasps must name some of {list(PRE_GRASPS)}, got {list(pre_grasps)}")
    poses, X_WT = _pose_stack(obj, yaw_step_deg, tilts_deg)
    counts = {"poses": len(poses), "poses_with_ik": 0, "candidates": 0}
    if not poses:
        return [], counts
    X_BW = invert(scene.X_WB)
    X_WT = X_WT.copy()  # the candidates' own
    br = ik_batch_any(params, X_BW @ X_WT, q_ref)
    counts["poses_with_ik"] = int((br.count > 0).sum())
    closed_a = closed_travels(obj, X_WT)
    closed = closed_a.tolist()
    f_open = _open_of(obj, closed_a)
    lim = params.limits
    rng_j = lim.upper - lim.lower
    rows, sols = np.nonzero(np.arange(br.solutions.shape[1])[None, :] < br.count[:, None])
    if rows.size == 0:
        return [], counts
    fits = np.asarray(closed)[rows] <= FINGER_STROKE  # a grasp whose closed travel exceeds the stroke is dropped
    rows, sols = rows[fits], sols[fits]
    if rows.size == 0:
        return [], counts
    Qg = br.solutions[rows, sols]
    # per IK branch, made once for all pre-grasps (the same operations, row by row, as one at a time)
    margins = np.min(np.minimum(Qg - lim.lower, lim.upper - Qg) / rng_j, axis=1).tolist()
    D = Qg - q_ref
    base_cost: list[float] = []
    for k, i in enumerate(rows.tolist()):
        m = margins[k]
        d = D[k]
        # |d|_2 as np.linalg.norm takes it (the square root of d.d), without its per-call overhead
        base_cost.append(math.sqrt(float(d.dot(d))) + 2.0 * max(0.0, 0.1 - m) / 0.1 + 0.3 * poses[i][1])
    X_TO: dict[int, NDArray[np.float64]] = {}
    out: list[GraspCandidate] = []
    for pre_name in pre_grasps:
        X_WT_pre = pre_grasp_poses(X_WT[rows], pre_name, approach_distance)
        pre = ik_batch_any(params, X_BW @ X_WT_pre, Qg)
        extra = PRE_GRASP_COST[pre_name]
        for k in np.flatnonzero(pre.count[: rows.size] > 0).tolist():
            i = int(rows[k])
            kind, tilt = poses[i]
            if i not in X_TO:
                X_TO[i] = invert(X_WT[i]) @ obj.X_WO
            cost = base_cost[k]
            cost += extra
            out.append(
                GraspCandidate(
                    obj.name, kind, tilt, X_WT[i], X_WT_pre[k], X_TO[i], Qg[k], pre.solutions[k, 0], f_open,
                    closed[i], cost, int(sols[k]), pre_grasp=pre_name,
                )
            )
    out.sort(key=lambda c: c.cost)
    counts["candidates"] = len(out)
    return out, counts

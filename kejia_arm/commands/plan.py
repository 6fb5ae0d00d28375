"""``kejia-arm plan``: a collision-free grasp approach (OMPL + FCL) to a named object of a scene.

Prints the status, the chosen grasp, the statistics and (with ``--json``) the segments'
joint paths. Exits non-zero with the status and reason when no plan was found.
``--plot FILE.png`` draws the joint paths of the three segments and the tool path.
``--write-acm`` re-samples the allowed-collision matrix into ``urdf/allowed_collisions.yaml``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import check_output_path, check_package_write, fmt_vec, parse_vector
from kejia_arm.errors import InputError, PlanningError

#: plausible range of each number option (dest -> lowest, highest, unit), held by kejia_arm.cli
RANGES: dict[str, tuple[float, float, str]] = {
    'timeout': (0.001, 600, 's'),
}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scene", default="table_pick", help="built-in scene name or a scene YAML file (default table_pick)"
    )
    p.add_argument("--object", dest="object_name", help="object to grasp (default: the scene's default object)")
    p.add_argument(
        "--planner", default="RRTConnect", help="RRTConnect (default), RRTstar, BITstar, PRM, PRMstar, KPIECE1"
    )
    p.add_argument("--timeout", type=float, default=1.0, help="planning time limit, s (default 1)")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="OMPL random seed: the same seed gives the same plan (the planner stops by an iteration budget, "
        "--timeout is then a safety net)",
    )
    p.add_argument(
        "--start", nargs="+", metavar="Q", help="start configuration (default: the scene's); rad unless --deg"
    )
    p.add_argument("--deg", action="store_true", help="--start and printed joint values in degrees")
    p.add_argument(
        "--time",
        dest="time_method",
        choices=("434", "toppra", "ruckig", "none"),
        default="434",
        help="time the path with this method (default 434)",
    )
    p.add_argument("--plot", metavar="FILE.png", help="plot the joint paths and the tool path")
    p.add_argument(
        "--model",
        default="nominal",
        help="arm model: nominal (default), seed, or a parameter file (e.g. a calibrated arm from "
        "'kejia-arm errors calibrate --out FILE'); non-nominal arms use the numeric IK",
    )
    p.add_argument("--write-acm", action="store_true", help="re-sample the allowed-collision matrix and write it")


def _plot(res, scene, path: str, params) -> str:
    """Joint paths and the tool point's side view; the tool point by the FK of the arm that was planned for."""
    from kejia_arm.plotting import figure, save_figure
    from kejia_arm.system.kinematics.dh import fk

    fig, (ax1, ax2) = figure(1, 2, figsize=(11, 4))
    k0 = 0
    colors = {"free": "C0", "approach": "C1", "lift": "C2"}
    for seg in res.segments:
        P = seg.path
        x = np.arange(k0, k0 + len(P))
        for j in range(6):
            ax1.plot(x, np.degrees(P[:, j]), color=colors.get(seg.name, "k"), lw=1)
        k0 += len(P) - 1
        X = fk(params, P)
        p_W = (scene.X_WB[:3, :3] @ X[:, :3, 3].T).T + scene.X_WB[:3, 3]
        ax2.plot(p_W[:, 0], p_W[:, 2], color=colors.get(seg.name, "k"), label=seg.name)
    ax1.set_xlabel("waypoint")
    ax1.set_ylabel("joint angle (deg)")
    ax1.set_title("joint paths (free / approach / lift)")
    for ob in scene.obstacles:
        c = ob.X_WG[:3, 3]
        ax2.plot(c[0], c[2], "s", color="0.6", ms=3)
    o = scene.object(res.grasp.object_name)
    ax2.plot(o.X_WO[0, 3], o.X_WO[2, 3], "o", color="r", label=o.name)
    ax2.set_xlabel("x_W (m)")
    ax2.set_ylabel("z_W (m)")
    ax2.set_title("tool point (side view)")
    ax2.axis("equal")
    ax2.legend(fontsize=8)
    return save_figure(fig, path)


def run(args: argparse.Namespace) -> CommandOutput:
    if args.write_acm:
        from kejia_arm.planning.collision.allowed_collisions import ACM_FILE, write_allowed_collisions

        check_package_write(ACM_FILE.parent, "plan --write-acm", force=args.force)
        acm = write_allowed_collisions()
        return CommandOutput(
            acm.as_dict(),
            f"wrote {ACM_FILE}: {len(acm.checked)} pairs checked, "
            f"{len(acm.adjacent)} adjacent and {len(acm.never)} never colliding in {acm.samples} samples",
            files=[str(ACM_FILE)],
        )
    from kejia_arm.planning.grasping.grasp_planning import plan_grasp
    from kejia_arm.planning.world.scene import load_scene

    if args.plot:
        check_output_path(args.plot, "--plot", plot=True, force=args.force)
    from kejia_arm.system.kinematics.dh import model_by_name

    t0 = time.monotonic()  # --timeout counts from here: loading the scene and the model are part of the request
    scene = load_scene(args.scene)
    obj = args.object_name or scene.default_object
    q0 = parse_vector(args.start, deg=args.deg, what="--start") if args.start else None
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        raise InputError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    params = model_by_name(args.model)
    left = args.timeout - (time.monotonic() - t0)
    if left <= 0:
        raise PlanningError(
            f"timeout: loading the scene and the model took {time.monotonic() - t0:.2f} s of --timeout {args.timeout:g} s"  # noqa: E501
        )
    res = plan_grasp(
        scene,
        obj,
        q0,
        planner=args.planner,
        timeout=left,
        seed=args.seed,
        time_method=None if args.time_method == "none" else args.time_method,
        params=params,
    )
    data = res.as_dict()
    data.update({"scene": scene.name, "object": obj, "model": params.name})
    unit = "deg" if args.deg else "rad"
    lines = [
        f"scene {scene.name}, object {obj}, model {params.name}, planner {res.stats.get('planner', args.planner)}: "
        f"{res.status.value} - {res.message}"
    ]
    st = res.stats
    if res.ok:
        g = res.grasp
        lines.append(
            f"  grasp: {g.kind}, tilt {math.degrees(g.tilt):.0f} deg, cost {g.cost:.3f}, fingers open {g.finger_open * 1000:.0f} mm "  # noqa: E501
            f"-> closed {g.finger_closed * 1000:.0f} mm (each)"
        )
        lines.append(f"  q_pre   {fmt_vec(g.q_pre, deg=args.deg, prec=3)} {unit}")
        lines.append(f"  q_grasp {fmt_vec(g.q_grasp, deg=args.deg, prec=3)} {unit}")
        for seg in res.segments:
            lines.append(f"  segment {seg.name:<8} {len(seg.path):4d} waypoints")
        lines.append(
            f"  path length {st['path_length']:.3f} rad (free part {st['free_path_length']:.3f}), "
            f"{st.get('collision_checks', 0)} collision checks"
        )
        if res.trajectory is not None:
            for seg, tr in zip(res.segments, res.trajectory, strict=False):
                dur = getattr(getattr(tr, "trajectory", None), "duration", None)
                lines.append(
                    f"  timing ({args.time_method}) {seg.name:<8}: {tr.status.value}"
                    + (f", {dur:.3f} s" if dur else f" - {tr.message}")
                )
            lines.append(
                f"  timed trajectory collision-free (sampled every 2 ms): {st.get('trajectory_collision_free')}"
            )
    t = [
        f"{k.replace('_time', '')} {st[k] * 1000:.1f} ms"
        for k in ("total_time", "planning_time", "simplify_time", "dense_check_time")
        if k in st
    ]
    if t:
        lines.append("  times: " + ", ".join(t))
    if st.get("time_limit_hit"):
        lines.append(
            f"  the time limit ({args.timeout:g} s) stopped the seeded search before its iteration budget: "
            "a rerun may differ"
        )
    rej = st.get("candidates_rejected")
    if rej:
        lines.append(
            f"  grasp candidates: {st.get('grasp_candidates', 0)} with IK of {st.get('grasp_poses', 0)} poses, "
            f"{st.get('candidates_ok', 0)} usable; rejected: " + ", ".join(f"{v} {k}" for k, v in sorted(rej.items()))
        )
    files = []
    if args.plot and res.ok:
        files.append(_plot(res, scene, args.plot, params))
    reason = f"{res.status.value}: {res.message}"
    if res.status.value == "timeout" and not params.is_nominal_structure:
        reason += (
            f" (model {params.name!r} has no closed-form IK: the numeric IK of the grasp candidates counts "
            f"against --timeout {args.timeout:g} s; give it more, e.g. --timeout 10)"
        )
    return CommandOutput(data, "\n".join(lines), ok=res.ok, reason=reason, files=files)

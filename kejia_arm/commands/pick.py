"""``kejia-arm pick``: run the pick task (the project's main job) on the scenario's station.

``driver: simulated`` (the default): the simulated station with contact. ``driver: can``: the same
supervisor on the CAN station - with ``can.interface: virtual`` (no adapter named) the simulated
drives process behind the slcan emulator simulates the scene with contact and reports the object,
else the real drives on the named adapter (the pick then runs, but nothing reports the object).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kejia_arm.cli import CommandOutput
from kejia_arm.cli_util import check_output_dir, check_output_path, fmt_vec
from kejia_arm.errors import InputError
from kejia_arm.plotting import figure, save_figure

#: the files ``--plot-dir`` writes
PLOT_FILES = ("pick_tracking.png", "pick_torques.png")
#: ... and with ``camera.enabled``
CAMERA_PLOT_FILES = ("pick_camera.png", "pick_cloud.png")
#: ... and with ``world: perceived`` or ``both``
PERCEIVED_PLOT_FILES = ("pick_perceived_cloud.png", "pick_perceived_cells.png")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (default urdf/scenario_default.yaml)")
    p.add_argument(
        "--seed", type=int, help="random placement of the object, drawn with this seed (overrides the scenario)"
    )
    p.add_argument(
        "--timing", choices=("434", "toppra", "ruckig"), help="time parameterization (overrides the scenario)"
    )
    p.add_argument(
        "--meshcat",
        action="store_true",
        help="draw the run in Meshcat (prints its URL; waits for Enter at the end on a terminal)",
    )
    p.add_argument(
        "--meshcat-host",
        default="127.0.0.1",
        metavar="ADDRESS",
        help="interface the Meshcat viewer listens on (default 127.0.0.1, this machine only; '*' = every "
        "interface, reachable from the network)",
    )
    p.add_argument("--record", metavar="FILE.html", help="write the Meshcat recording as a standalone HTML file")
    p.add_argument(
        "--plot-dir", "--plot", dest="plot_dir", metavar="DIR", help="write tracking and torque plots (PNG) into DIR"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a scenario field, e.g. controller.bandwidth_hz=6 or plant.time_step=0.002 (repeatable)",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="driver: can: the interface and the drives process in lock-step (each cycle waits for its answers, "
        "no wall-clock deadline)",
    )
    p.add_argument(
        "--log-dir", default="out/can", help="driver: can: where the CAN log and the event log go (default out/can)"
    )
    p.add_argument(
        "--auto-recover",
        action="store_true",
        help="driver: can: after a drive or bus fault, report it, reset it and resume the pick from where the arm "
        "is, without asking (on a terminal the run asks; otherwise, without this, a fault ends the pick); a fault "
        "that repeats within can.recovery_window_s still ends it",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _load(args: argparse.Namespace):
    from kejia_arm.control.scenario import apply_overrides, default_scenario, load_scenario

    sc = load_scenario(args.scenario) if args.scenario else default_scenario()
    if args.seed is not None:
        if args.seed < 0:
            raise InputError(f"--seed must be >= 0, got {args.seed}")
        sc.seed = args.seed
        sc.task.placement.randomize = True
    if args.timing:
        sc.task.timing = args.timing
    return apply_overrides(sc, args.set)


def plots(result, plot_dir: str) -> list[str]:
    """Tracking error and torque plots of a pick; returns the files written."""
    logs = result.logs
    if not logs:
        return []
    t = logs["t"]
    fig, ax = figure(2, 1, figsize=(9, 6), sharex=True)
    err = (logs["q_desired"] - logs["q_measured"]) * 1e3
    for i in range(6):
        ax[0].plot(t, err[i], label=f"joint {i + 1}")
    ax[0].set_ylabel("desired - measured (mrad)")
    ax[0].legend(ncol=6, fontsize=7)
    ax[0].set_title(f"pick: {result.status.value} - {result.message}", fontsize=9)
    for i in range(6):
        ax[1].plot(t, logs["q_desired"][i], lw=0.8)
    ax[1].set_ylabel("desired q (rad)")
    ax[1].set_xlabel("time (s)")
    files = [save_figure(fig, Path(plot_dir) / PLOT_FILES[0])]
    fig, ax = figure(1, 1, figsize=(9, 4))
    for i in range(6):
        (line,) = ax.plot(t, logs["torque"][i], label=f"joint {i + 1}")
        ax.axhline(result.torque_limit[i], color=line.get_color(), ls=":", lw=0.7)
        ax.axhline(-result.torque_limit[i], color=line.get_color(), ls=":", lw=0.7)
    ax.set_ylabel("applied torque (N m); dotted: limits")
    ax.set_xlabel("time (s)")
    ax.legend(ncol=6, fontsize=7)
    files.append(save_figure(fig, Path(plot_dir) / PLOT_FILES[1]))
    return files


def perception_plots(sight, obj, plot_dir: str) -> list[str]:
    """The camera's colour and depth images with the segmented object, and the segmented cloud
    against the fitted and the true footprint; returns the files written."""
    import numpy as np

    from kejia_arm.planning.world.scene import Box

    e = sight.estimate
    rgb, depth = sight.images["rgb"], sight.images["depth"]
    fig, ax = figure(1, 2, figsize=(12, 4.6))
    ax[0].imshow(rgb)
    if len(e.object_pixels):
        ax[0].scatter(e.object_pixels[:, 1], e.object_pixels[:, 0], s=0.3, c="magenta", alpha=0.4)
    ax[0].set_title(f"camera colour; magenta: {obj.name}'s segmented points ({e.n_points})", fontsize=9)
    im = ax[1].imshow(np.where(depth > 0, depth, np.nan), cmap="viridis")
    fig.colorbar(im, ax=ax[1], label="depth (m); white: no reading")
    ax[1].set_title("camera depth (noise model applied)", fontsize=9)
    files = [save_figure(fig, Path(plot_dir) / "pick_camera.png")]

    def outline(X, color, label):
        shp = obj.shape
        if isinstance(shp, Box):
            hx, hy = shp.size[0] / 2, shp.size[1] / 2
            c = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
        else:
            a = np.linspace(0, 2 * np.pi, 60)
            c = shp.radius * np.column_stack([np.cos(a), np.sin(a)])
        w = c @ X[:2, :2].T + X[:2, 3]
        ax[0].plot(w[:, 0] * 1000, w[:, 1] * 1000, color=color, label=label)

    fig, ax = figure(1, 2, figsize=(12, 5))
    pts = e.object_points
    if len(e.plane_points):
        pp = e.plane_points[:: max(1, len(e.plane_points) // 3000)]
        ax[0].scatter(pp[:, 0] * 1000, pp[:, 1] * 1000, s=0.5, c="0.75", label="support plane inliers")
    if len(pts):
        ax[0].scatter(pts[:, 0] * 1000, pts[:, 1] * 1000, s=1, c=pts[:, 2], cmap="plasma", label="object points")
        ax[1].scatter(pts[:, 0] * 1000, pts[:, 2] * 1000, s=1, c="magenta")
    if e.X_WO is not None:
        outline(e.X_WO, "green", "fitted model")
    outline(obj.X_WO, "black", "true pose (simulator)")
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("x (mm)")
    ax[0].set_ylabel("y (mm)")
    ax[0].legend(fontsize=7)
    err = f"error {sight.position_error * 1000:.2f} mm" + (
        f", yaw {np.degrees(sight.yaw_error):.2f} deg" if np.isfinite(sight.yaw_error) else ""
    )
    ax[0].set_title(f"segmented cloud, top view: {e.status.value}, {err}", fontsize=9)
    ax[1].set_xlabel("x (mm)")
    ax[1].set_ylabel("z (mm)")
    ax[1].set_aspect("equal")
    ax[1].set_title("segmented cloud, side view", fontsize=9)
    files.append(save_figure(fig, Path(plot_dir) / "pick_cloud.png"))
    return files


def perceived_plots(prep, params, plot_dir: str) -> list[str]:
    """The perceived world the pick was planned in: its kept points coloured by view, and its occupied and
    unseen blocking cells, each from above and from the side, with the tool's planned path; returns the files."""
    import numpy as np

    from kejia_arm.control.perceived_display import PATH_COLORS, point_colors, tool_paths, unseen_blocking

    world = prep.perceived.world
    paths = tool_paths(prep.plan.segments, params, prep.plan_scene.X_WB) if prep.plan.ok else []
    g = world.grid
    views = world.point_view if world.point_view is not None else np.zeros(len(world.points), dtype=int)
    colors = point_colors(world)
    fig, ax = figure(1, 2, figsize=(13, 5.2))
    inside = g.index(world.points)[1]  # drawn: the kept points inside the grid, at most ~40,000 of them
    step = max(1, int(inside.sum()) // 40_000)
    for k in np.unique(views):
        sel = np.flatnonzero((views == k) & inside)[::step]
        p, c = world.points[sel], colors[sel]
        ax[0].scatter(p[:, 0], p[:, 1], s=0.5, c=c, label=f"view {k + 1}: {int(((views == k) & inside).sum())} points")
        ax[1].scatter(p[:, 0], p[:, 2], s=0.5, c=c)
    views_note = (f"{int(inside.sum())} of the {len(world.points)} points kept from {len(np.unique(views))} views "
                  "lie in the grid")
    ax[0].set_title(f"perceived world, top view: {views_note}", fontsize=9)
    ax[0].legend(fontsize=7, markerscale=12, loc="upper right")
    ax[1].set_title("side view (x-z)", fontsize=9)
    for a, ylab, j in ((ax[0], "y (m)", 1), (ax[1], "z (m)", 2)):
        a.set_xlabel("x (m)")
        a.set_ylabel(ylab)
        a.set_xlim(g.lo[0], g.hi[0])
        a.set_ylim(g.lo[j], g.hi[j])
        a.set_aspect("equal")
    files = [save_figure(fig, Path(plot_dir) / PERCEIVED_PLOT_FILES[0])]

    from matplotlib.colors import ListedColormap

    occ, uns = world.occupied, unseen_blocking(world)
    cmap = ListedColormap(["white", "0.72", "tab:orange"])
    fig, ax = figure(1, 2, figsize=(13, 5.2))
    for a, axis, (i, j) in ((ax[0], 2, (0, 1)), (ax[1], 1, (0, 2))):
        cat = np.where(occ.any(axis=axis), 2, np.where(uns.any(axis=axis), 1, 0))
        a.imshow(cat.T, origin="lower", cmap=cmap, vmin=0, vmax=2, interpolation="nearest",
                 extent=(g.lo[i], g.hi[i], g.lo[j], g.hi[j]))
        for k, (name, p) in enumerate(paths):
            a.plot(p[:, i], p[:, j], color=PATH_COLORS[k % len(PATH_COLORS)], lw=1.2, label=name)
        a.set_xlabel("x (m)")
        a.set_ylabel("y (m)" if j == 1 else "z (m)")
    ax[0].set_title(
        f"cells, top view: orange occupied ({int(occ.sum())}), grey unseen and blocking ({int(uns.sum())}); "
        f"{g.voxel * 100:g} cm voxels", fontsize=9)
    ax[1].set_title("side view (x-z); " + ("lines: the tool's planned path" if paths else "no plan"), fontsize=9)
    if paths:
        ax[0].legend(fontsize=7, loc="upper right")
    files.append(save_figure(fig, Path(plot_dir) / PERCEIVED_PLOT_FILES[1]))
    return files


def recovery_lines(recoveries: list[dict]) -> list[str]:
    """One line per fault of a recovering pick over CAN (``PickResult.station["recoveries"]``)."""
    out = []
    for r in recoveries:
        d = r.get("detail") or {}
        where = f" in {d['segment']}" if d.get("segment") else ""
        if d.get("fraction") is not None:
            where += f" ({100 * d['fraction']:.0f} %" + (", object held)" if d.get("object_held") else ")")
        head = f"fault at t = {r['t_fault']:.3f} s{where}: {r['fault']}; "
        if r["outcome"] != "recovered":
            out.append(head + f"not recovered: {r['outcome']}")
            continue
        out.append(
            head + f"recovered: enabled again at t = {r['t_enabled']:.3f} s at the measured position, "
            f"{1e3 * d.get('rejoin_distance', 0.0):.1f} mrad off the path, back by {d.get('way_back', '?')}; "
            f"{r['replanned_s']:.2f} s re-timed to the segment's end"
        )
    return out


def placed_again_lines(info: dict | None) -> list[str]:
    """The look at the placed object after a recovered stop with it held (``PickResult.station["placed_again"]``)."""
    if not info:
        return []
    if "seen_off_target" not in info:
        return [f"after the place: not looked at ({info.get('why', '?')})"]
    head = f"after the place: the camera saw the object {info['seen_off_target'] * 1000:.1f} mm from its target"
    if info.get("placed_again"):
        return [head + "; picked and placed again"]
    return [head + (f"; left there ({info['why']})" if info.get("why") else "; left there")]


def text_report(r) -> str:
    lines = [
        f"pick {r.object_name}: {'SUCCESS' if r.success else 'FAILED (' + r.status.value + ')'} - {r.message}",
        f"  object start {fmt_vec(r.p_WO_start, prec=3)} m, target {fmt_vec(r.p_WO_target, prec=3)} m"
        + (f", final {fmt_vec(r.p_WO_final, prec=4)} m" if r.p_WO_final else ""),
    ]
    pe = r.perception
    if pe:
        err = (
            f"error {pe['position_error_mm']:.2f} mm"
            + (f", yaw {pe['yaw_error_deg']:.2f} deg" if pe["yaw_error_deg"] is not None else "")
            if pe["X_WO_estimated"] is not None
            else "no estimate"
        )
        where = fmt_vec([row[3] for row in pe["X_WO_estimated"][:3]], prec=4) + " m, " if pe["X_WO_estimated"] else ""
        again = (
            f", seen from camera position {pe['view'] + 1} of {len(pe['views'])} (the first saw too little)"
            if pe.get("view")
            else ""
        )
        lines.append(f"  perception: {pe['status']}, estimated {where}{err} ({pe['message']}){again}")
    if r.world:
        w = r.world
        lines.append(
            f"  world: {w['world']}: {w['boxes']} boxes from {w['points']} points in {w['views']} views "
            f"({w['voxel'] * 100:g} cm voxels, unseen space {'blocks' if w['unseen_occupied'] else 'free'})"
        )
    if r.unmodelled:
        c = r.unmodelled.get("contacts")
        touched = (
            "not run (the pick stopped before the station started)" if c is None
            else c if isinstance(c, str)
            else f"{c['robot_contacts']} touched by the robot (deepest {c['robot_deepest_penetration'] * 1000:.1f} mm)"
        )
        lines.append(f"  unmodelled obstacles: {len(r.unmodelled['obstacles'])}, {touched}")
    if r.grasp:
        lines.append(
            f"  grasp: {r.grasp['kind']}, tilt {r.grasp['tilt_deg']:.0f} deg (candidate {r.grasp['candidates_tried']});"
            f" grip force {r.grip_force:.1f} N per finger, opening {r.grip_opening * 1000:.1f} mm"
        )
    for s in r.segments:
        lines.append(f"  {s['name']:<12} {s['duration']:6.2f} s  {s['source']}")
    if r.tracking_max:
        lines.append("  tracking error (desired - measured), mrad:")
        lines.append("    RMS " + " ".join(f"{1e3 * v:7.3f}" for v in r.tracking_rms))
        lines.append("    max " + " ".join(f"{1e3 * v:7.3f}" for v in r.tracking_max))
        lines.append(
            "  peak torque / limit (N m): "
            + "  ".join(f"{a:.2f}/{b:.0f}" for a, b in zip(r.peak_torque, r.torque_limit, strict=True))
        )
    st = r.station
    if r.driver == "can" and st:
        cpu = st.get("cpu_ms_per_cycle")
        lines.append(
            f"  over CAN, {'lock-step' if st.get('lockstep') else 'real time'}: {st.get('cycles', 0)} cycles, missed "
            f"deadlines {st.get('missed_deadlines', 0)}, master CPU "
            + (f"{cpu:.2f} ms" if cpu is not None else "?")
            + f" a cycle; CAN log {st.get('can_log')}"
        )
        if st.get("preflight"):
            from kejia_arm.control.segment_preflight import segments_line

            lines.append("  " + segments_line(st["preflight"]))
        done = recovery_lines(st.get("recoveries", [])) + placed_again_lines(st.get("placed_again"))
        lines += ["  " + ln for ln in done]
    tp = r.time_per_subsystem
    lines.append(
        f"  simulated {r.sim_time:.2f} s in {r.wall_time:.2f} s wall"
        + (f" (real-time factor {r.sim_time / r.wall_time:.2f})" if r.wall_time > 0 and r.sim_time > 0 else "")
        + "; "
        + ", ".join(f"{k} {v:.2f} s" for k, v in tp.items())
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> CommandOutput:
    from kejia_arm.control.pick_task import run_pick

    sc = _load(args)
    if args.record and not args.record.lower().endswith((".html", ".htm")):
        raise InputError(f"--record: expected a .html file name, got {args.record!r}")
    # refuse unwritable outputs now, not after the run
    if args.record:
        check_output_path(args.record, "--record", suffixes=(".html", ".htm"), force=args.force)
    if args.plot_dir:
        check_output_dir(args.plot_dir, "--plot-dir")
        names = PLOT_FILES + (CAMERA_PLOT_FILES if sc.camera.enabled else ()) + (
            PERCEIVED_PLOT_FILES if sc.world != "modelled" else ()
        )
        for name in names:  # the files --plot-dir writes: refused before the run if they exist
            check_output_path(Path(args.plot_dir) / name, "--plot-dir", force=args.force, create_folder=True)
    meshcat = None
    files: list[str] = []
    if args.meshcat or args.record:
        from kejia_arm.control.recording import is_loopback, start_meshcat

        meshcat = start_meshcat(args.meshcat_host)
        if not is_loopback(args.meshcat_host):  # said even with --quiet: the user opened a port to the network
            print(
                f"pick: warning: Meshcat listens on {args.meshcat_host} port {meshcat.port()}, reachable from "
                "other machines (--meshcat-host)",
                file=sys.stderr,
            )
        if not args.quiet:
            print(f"pick: Meshcat at {meshcat.web_url()}", file=sys.stderr)
    say = None if args.quiet else (lambda m: print(f"pick: {m}", file=sys.stderr, flush=True))
    if sc.driver == "can":
        if meshcat is not None:
            raise InputError("--meshcat/--record: the CAN station has no geometry to draw (driver: can)")
        check_output_dir(args.log_dir, "--log-dir")
    elif args.lockstep or args.auto_recover:
        opt = "--lockstep" if args.lockstep else "--auto-recover"
        raise InputError(f"{opt} applies to driver: can (the scenario's driver is simulated)")
    recovery = None
    if sc.driver == "can":
        from kejia_arm.commands.hil import recovery_policy

        recovery = recovery_policy(sc, auto=args.auto_recover)
    sightings: list = []
    prepared: list = []
    r = run_pick(
        sc, meshcat=meshcat, progress=say, sightings=sightings, lockstep=args.lockstep, log_dir=args.log_dir,
        prepared_out=prepared, recovery=recovery,
    )
    if args.record and meshcat is not None:
        from kejia_arm.control.recording import save_recording

        files.append(save_recording(meshcat, args.record, force=args.force))
    if args.plot_dir:
        files += plots(r, args.plot_dir)
        if sightings:
            from kejia_arm.control.pick_task import pick_scene

            files += perception_plots(sightings[0], pick_scene(sc)[0].object(r.object_name), args.plot_dir)
        if prepared and prepared[0].perceived is not None:
            files += perceived_plots(prepared[0], sc.pick_plan_settings().params, args.plot_dir)
    if args.meshcat and not args.record and sys.stdin.isatty():
        input(f"pick: the recording is in Meshcat at {meshcat.web_url()} - press Enter to quit ")
    data = r.as_dict()
    data["scenario"] = sc.source
    text = text_report(r)
    return CommandOutput(
        data, text, ok=r.success, reason="" if r.success else f"pick failed: {r.status.value}: {r.message}", files=files
    )

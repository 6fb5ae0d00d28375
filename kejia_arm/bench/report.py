"""Tables of measured figures, rendered from the committed results files.

README.md and ``docs/*.md`` hold regions between two markers::

    <!-- generated: NAME -->
    ...
    <!-- end generated -->

whose text is rendered by ``RENDERERS[NAME]`` from ``benchmarks/results/``:

* ``benchmarks/results/<area>/bench_<area>.json`` (``kejia-arm bench AREA --save``, see
  :mod:`kejia_arm.bench.results`) for the areas model, trajectory, cartesian, pick, planning, hil;
* ``benchmarks/results/planning_suites_all/`` (``kejia-arm bench planning --suite all --out DIR``:
  ``summary.json``, ``results.jsonl``, ``run.json``) for the planning-suite tables.

``python -m kejia_arm.bench.report`` checks that every region is what the files give (exit 1 and
the names of the stale regions otherwise); ``--write`` rewrites them. A missing results file
renders as a line that says which command writes it, so a fresh area never breaks the check.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from kejia_arm.bench.perceived_world import render_table as _perceived_table

REGION = re.compile(r"(<!-- generated: ([a-z0-9_]+) -->\n)(.*?)(<!-- end generated -->)", re.DOTALL)
SUITES_DIR = Path("benchmarks/results/planning_suites_all")
AREAS = ("model", "trajectory", "planning", "cartesian", "pick", "hil")


def _area_file(root: Path, area: str) -> Path:
    return root / "benchmarks" / "results" / area / f"bench_{area}.json"


def _load(root: Path, area: str) -> dict[str, Any] | None:
    p = _area_file(root, area)
    return json.loads(p.read_text()) if p.exists() else None


def _missing(area: str) -> str:
    return (
        f"(no results file `benchmarks/results/{area}/bench_{area}.json` yet: "
        f"`kejia-arm bench {area} --save` writes it)"
    )


# ------------------------------------------------------------------ number formats
def _g(x: float | None, sig: int = 3) -> str:
    """A measured figure to ``sig`` significant digits, thousands separated."""
    if x is None:
        return "–"
    if x == 0:
        return "0"
    from math import floor, log10

    digits = max(0, sig - 1 - int(floor(log10(abs(x)))))
    return f"{x:,.{digits}f}"


def _per_s(x: float | None) -> str:
    """A rate rounded to 3 significant digits, as an integer (1,490,000)."""
    if x is None:
        return "–"
    from math import floor, log10

    step = 10 ** max(0, int(floor(log10(abs(x)))) - 2)
    return f"{round(x / step) * step:,.0f}"


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def _load_range(rec: dict[str, Any]) -> str:
    start = (rec.get("machine") or {}).get("load_average_1_5_15min")
    end = rec.get("load_average_end_1_5_15min")
    if not start:
        return "load not recorded"
    return f"{start[0]:.1f} → {end[0]:.1f}" if end else f"{start[0]:.1f}"


def _machine(m: dict[str, Any]) -> str:
    return f"{m.get('cpus', '?')} CPUs ({m.get('cpu_model', m.get('processor', '?'))}), Python {m.get('python', '?')}"


# ------------------------------------------------------------------ headline rows per area
Row = tuple[str, str, str]  # figure, measured, goal


def _rows_model(d: dict[str, Any]) -> list[Row]:
    rows: list[Row] = [
        (
            "one closed-form IK call (compiled): wall (CPU)",
            f"{_g(d['ik_single_us'], 2)} µs ({_g(d['ik_single_cpu_us'], 2)} µs); pure-Python reference "
            f"{_g(d['ik_single_python_us'])} µs",
            "≤ 20 µs",
        ),
        (
            f"batch closed-form IK (N = {d['n_batch']:,}): wall (per CPU-second)",
            f"{_per_s(d['ik_batch_poses_per_s'])} ({_per_s(d['ik_batch_poses_per_cpu_s'])}) poses/s; numpy reference "
            f"{_per_s(d['ik_batch_python_poses_per_s'])}",
            "≥ 1,000,000 /s",
        ),
        (
            f"batch FK (N = {d['n_batch']:,}): wall (per CPU-second)",
            f"{_per_s(d['fk_batch_poses_per_s'])} ({_per_s(d['fk_batch_poses_per_cpu_s'])}) poses/s",
            "≥ 1,000,000 /s",
        ),
        (
            "FK / FK + tool Jacobian, one configuration",
            f"{_g(d['fk_single_us'], 2)} µs / {_g(d['fk_jacobian_single_us'], 2)} µs",
            "",
        ),
    ]
    peers = d.get("peers", {})
    ours = peers.get("closed_form", {})
    for key, label in (("drake_inverse_kinematics", "Drake `InverseKinematics`"), ("rtb_ikine_LM", "rtb `ikine_LM`")):
        p = peers.get(key, {})
        if p.get("available", True) and "ratio_to_ours" in p:
            rows.append(
                (
                    f"{label} vs our closed form, same {d['peer_targets']} targets",
                    f"{_g(p['ratio_to_ours'])}× slower; success {_pct(p['success_rate'])} vs "
                    f"{_pct(ours.get('success_rate'))}",
                    "",
                )
            )
    # the reference and any faster implementation; the Lagrange and simplified models are on docs/dynamics.md
    dyn = [e for e in d.get("dynamics", []) if not e["name"].startswith(("lagrange", "simplified"))]
    if dyn:
        rows.append(
            (
                "inverse dynamics, µs a call",
                "; ".join(f"{e['name']} {_g(e['median_us_per_call'])}" for e in dyn),
                "",
            )
        )
    return rows


def _rows_model_page(d: dict[str, Any]) -> list[Row]:
    """The headline rows, the numeric IK and every peer (for docs/kinematics.md)."""
    rows = [r for r in _rows_model(d) if not r[0].startswith("inverse dynamics")]
    if "numeric_single_ms" in d:
        rows.append(
            (
                "numeric IK, seed-literal arm: one call, wall (CPU) / batched, per target",
                f"{_g(d['numeric_single_ms'])} ms ({_g(d['numeric_single_cpu_ms'])} ms) / "
                f"{_g(d['numeric_batch_ms_per_target'])} ms; success {_pct(d['numeric_single_success'])} / "
                f"{_pct(d['numeric_batch_success'])}",
                "",
            )
        )
    for key, p in d.get("peers", {}).items():
        if not p.get("available", True):
            rows.append((f"peer `{key}`", f"not measured: {p.get('reason', 'not available')}", ""))
    return rows


def _rows_dynamics(d: dict[str, Any]) -> list[Row]:
    """Every inverse-dynamics timing of ``bench model`` (for docs/dynamics.md)."""
    ratios = d.get("dynamics_ratio_to_compiled", {})
    rows: list[Row] = []
    for e in d.get("dynamics", []):
        r = ratios.get(e["name"].removesuffix(" (one call)"))
        rows.append(
            (
                e["name"],
                f"{_g(e['median_us_per_call'])} µs (best {_g(e['best_us_per_call'])})"
                + (f"; {_g(r, 2)}× the compiled call" if r is not None else ""),
                "",
            )
        )
    return rows


def _rows_trajectory(d: dict[str, Any]) -> list[Row]:
    med = {k: d[f"duration_{k}_s"].get("median") for k in ("434", "toppra", "ruckig")}
    return [
        (
            "4-3-4 solve, six joints: wall (CPU); with checks and the trajectory object",
            f"{_g(d['solve_434_core_us'])} µs ({_g(d['solve_434_core_cpu_us'])} µs); "
            f"{_g(d['solve_434_full_us'])} µs ({_g(d['solve_434_full_cpu_us'])} µs)",
            "≤ 50 µs",
        ),
        (
            "fastest 4-3-4 scaling, kinematic / with torque",
            f"{_g(d['fastest_kinematic_ms'])} ms / {_g(d['fastest_with_torque_ms'])} ms",
            "",
        ),
        (
            "toppra, 100 / 1000 grid points (with the re-check)",
            f"{_g(d['toppra_100_solve_ms'])} ms ({_g(d['toppra_100_with_recheck_ms'])}) / "
            f"{_g(d['toppra_1000_solve_ms'])} ms ({_g(d['toppra_1000_with_recheck_ms'])})",
            "",
        ),
        (
            "ruckig, per offline leg / per 1 ms update",
            f"{_g(d['ruckig_calculate_per_leg_us'], 2)} µs / {_g(d['ruckig_update_per_cycle_us'], 2)} µs",
            "",
        ),
        (
            f"median durations 4-3-4 : toppra : ruckig, {d['motions']} motions",
            f"{med['434']:.2f} : {med['toppra']:.2f} : {med['ruckig']:.2f} s (median ratios to toppra "
            f"{d['ratio_434_to_toppra']['median']:.2f} and {d['ratio_ruckig_to_toppra']['median']:.2f})",
            "",
        ),
    ]


def _rows_trajectory_page(d: dict[str, Any]) -> list[Row]:
    """Every figure of ``bench trajectory`` (for docs/trajectories.md)."""
    r434, rrk = d["ratio_434_to_toppra"], d["ratio_ruckig_to_toppra"]
    counts = d.get("counts", {})
    binds = ", ".join(f"{k.split()[-1]} {v}" for k, v in sorted(counts.items()) if k.startswith("434 binds"))
    status = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()) if ":" in k)
    return [
        (
            "4-3-4 solve, six joints (factorize + solve): wall (CPU)",
            f"{_g(d['solve_434_core_us'])} µs ({_g(d['solve_434_core_cpu_us'])} µs)",
            "≤ 50 µs",
        ),
        (
            "same, with input checks and the trajectory object: wall (CPU)",
            f"{_g(d['solve_434_full_us'])} µs ({_g(d['solve_434_full_cpu_us'])} µs)",
            "",
        ),
        *_rows_trajectory(d)[1:4],
        (
            f"{d['motions']} pick-and-place motions (seed {d['seed']}; toppra grid {d['toppra_grid_for_ratios']}): "
            "duration 4-3-4 / toppra",
            f"median {r434['median']:.2f} (p10–p90 {r434['p10']:.2f}–{r434['p90']:.2f})",
            "",
        ),
        ("same, ruckig / toppra", f"median {rrk['median']:.2f} (p10–p90 {rrk['p10']:.2f}–{rrk['p90']:.2f})", ""),
        _rows_trajectory(d)[4],
        ("what binds the fastest 4-3-4; statuses", f"{binds}; {status}", ""),
    ]


def _span(values: list[float], unit: str) -> str:
    lo, hi = min(values), max(values)
    return f"{_g(lo)} {unit}" if _g(lo) == _g(hi) else f"{_g(lo)}–{_g(hi)} {unit}"


def _rows_cartesian(d: dict[str, Any]) -> list[Row]:
    sc = d["scenarios"]
    n = len(sc)
    return [
        (
            f"one OSQP differential-IK step (QP step), median per move, {n} moves",
            _span([s["osqp_step_us"]["median"] for s in sc.values()], "µs"),
            "≤ 100 µs",
        ),
        (
            "control step (compiled FK + Jacobian + QP step)",
            _span([s["control_step_us"]["median"] for s in sc.values()], "µs"),
            "",
        ),
        (
            "Drake `DoDifferentialInverseKinematics` on the same steps",
            _span([s["drake_step_us"]["median"] for s in sc.values()], "µs")
            + f" (Drake / ours {_span([s['drake_over_ours_qp_step'] for s in sc.values()], '')})".replace(" )", ")"),
            "",
        ),
    ]


def _rows_pick(d: dict[str, Any]) -> list[Row]:
    ok = d["default_success"]
    per = d.get("time_per_subsystem_median", {})
    rows: list[Row] = [
        (
            f"default pick, {d['runs']} runs",
            f"{sum(ok)} / {len(ok)} succeed; real-time factor {_g(d['real_time_factor_median'], 2)} "
            f"(simulation alone {_g(d['simulation_real_time_factor_median'], 2)})",
            "",
        ),
        (
            "default pick, time per part (median)",
            ", ".join(f"{k} {v:.2f} s" for k, v in per.items()),
            "",
        ),
    ]
    for scene, rd in _random_runs(d):
        where = f" on {scene}" if scene else ""
        rows.append((f"{rd['n']} random placements{where}", f"{rd['success']} / {rd['n']} succeed", "≥ 95 %"))
    return rows


def _random_runs(d: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(scene, random-placement results) of a ``bench pick`` run: one per ``--scene`` (``random_by_scene``),
    or the one run of the scenario's own scene (``random``, scene name "")."""
    by_scene = d.get("random_by_scene")
    if by_scene:
        return list(by_scene.items())
    return [("", d["random"])] if d.get("random") else []


def _rows_pick_page(d: dict[str, Any]) -> list[Row]:
    """Every figure of ``bench pick`` (for docs/pick.md)."""
    rows = _rows_pick(d)[:2]
    for scene, rd in _random_runs(d):
        on = f" on {scene}" if scene else ""
        rows.append(
            (f"random placements{on} (seeds 1–{rd['n']}), end to end", f"{rd['success']} / {rd['n']}", "≥ 95 %")
        )
        ok_planned = round((rd["success_rate_of_planned"] or 0) * rd["planned"])
        rows.append((f"of those planned{on}, succeeded in simulation", f"{ok_planned} / {rd['planned']}", ""))
        for f in rd["failures"]:
            rows.append((f"failure{on}: seed {f['seed']}", f"`{f['status']}`: {f['message']}".replace("|", "\\|"), ""))
        if rd.get("place_error_max") is not None:
            rows.append(
                (f"largest placement error of the successes{on}", f"{rd['place_error_max'] * 1e3:.2f} mm", "≤ 10 mm")
            )
    return rows


def _rows_planning(d: dict[str, Any]) -> list[Row]:
    rows: list[Row] = []
    cps = {name: sc["checks_per_s"] for name, sc in d["scenes"].items()}
    rows.append(
        (
            "validity checks, one configuration at a time: wall (CPU) per s",
            ", ".join(f"{n} {_per_s(c['single'])} ({_per_s(c.get('single_cpu'))})" for n, c in cps.items()),
            "≥ 20,000 /s",
        )
    )
    for name, sc in d["scenes"].items():
        if name != "table_pick" and "table_pick" in d["scenes"]:
            continue  # the goal is on table_pick; every scene: docs/planning.md
        rows.append(
            (
                f"`plan_grasp` on {name}, {sc['problems']} problems: median (p95) wall; CPU median",
                f"{_g(sc['total_ms_median'])} ms ({_g(sc['total_ms_p95'])} ms); {_g(sc.get('cpu_ms_median'))} ms; "
                f"success {_pct(sc['success_rate'])}",
                "≤ 50 ms" if name == "table_pick" else "",
            )
        )
    if "kernel" in d:
        from kejia_arm.bench.kernel_tables import kernel_rows

        rows += kernel_rows(d["kernel"], _g)
    return rows


def _rows_hil(d: dict[str, Any]) -> list[Row]:
    best = d.get("sustained_rate_hz")
    if best is None:
        return [(f"highest cycle rate with no missed deadline over {d['duration_s']:g} s", "none sustained", "")]
    r = next(r for r in d["rows"] if r.get("rate_hz") == best)
    return [
        (
            f"highest cycle rate with no missed deadline over {d['duration_s']:g} s",
            f"{best:g} Hz (SYNC period on the bus: deviation p99 {r['sync_jitter_p99_ms']:.2f} ms, "
            f"max {r['sync_jitter_max_ms']:.2f} ms)",
            "250 Hz",
        )
    ]


ROWS: dict[str, Callable[[dict[str, Any]], list[Row]]] = {
    "model": _rows_model,
    "trajectory": _rows_trajectory,
    "planning": _rows_planning,
    "cartesian": _rows_cartesian,
    "pick": _rows_pick,
    "hil": _rows_hil,
    "dynamics": _rows_dynamics,
    "model_page": _rows_model_page,
    "trajectory_page": _rows_trajectory_page,
    "pick_page": _rows_pick_page,
}


def rows_of(kind: str, rec: dict[str, Any]) -> list[Row]:
    """``ROWS[kind]`` of a results record; a record without a figure the table needs (written by an
    older or newer ``bench``) renders as one row that says so, instead of failing the whole report."""
    try:
        return ROWS[kind](rec["data"])
    except (KeyError, TypeError, IndexError) as e:
        return [(f"`{rec.get('command', kind)}`", f"results file lacks {e}: re-run with `--save`", "")]


def render_headline(root: Path) -> str:
    """One table of every area with a results file, then the command, date and load of each."""
    lines = ["| area | figure | measured | goal |", "|---|---|---|---|"]
    runs, missing = [], []
    for area in AREAS:
        rec = _load(root, area)
        if rec is None:
            missing.append(area)
        else:
            for fig, val, goal in rows_of(area, rec):
                lines.append(f"| {area} | {fig} | {val} | {goal} |")
            runs.append(
                f"- {area}: `{rec['command']}` ({rec['date'][:10]}, {_machine(rec['machine'])}, "
                f"1-min load average {_load_range(rec)})"
            )
        s = _suites_overview(root) if area == "planning" else None
        if s:
            lines.append(f"| planning | {s[0]} | {s[1]} | |")
            runs.append(f"- planning suites: {s[2]}")
    out = (
        "\n".join(lines)
        + "\n\nMeasured with (date, machine, 1-min load average at the start → end):\n\n"
        + "\n".join(runs)
    )
    if missing:
        out += "\n\nNot measured into a results file yet: " + ", ".join(f"`bench {a}`" for a in missing) + "."
    return out


# ------------------------------------------------------------------ planning suites
def _suites(root: Path) -> tuple[dict[str, Any], list[dict[str, Any]], dict[str, Any]] | None:
    d = root / SUITES_DIR
    if not (d / "summary.json").exists():
        return None
    summary = json.loads((d / "summary.json").read_text())
    records = [json.loads(line) for line in (d / "results.jsonl").read_text().splitlines() if line.strip()]
    run = json.loads((d / "run.json").read_text())
    return summary, records, run


def _suite_command(run: dict[str, Any], out_dir: str) -> str:
    """The recorded command, with the ``--out`` directory it was run in replaced by the committed one."""
    cmd = run["sessions"][-1]["command"]
    return re.sub(r"--out \S+", f"--out {out_dir}", cmd)


def _planner_totals(summary: dict[str, Any], records: list[dict[str, Any]]) -> list[tuple[str, int, int, float | None]]:
    out = []
    for pl in summary["config"]["planners"]:
        planned = [r for r in records if r["planner"] == pl and r.get("planned")]
        solved = [r for r in planned if r.get("solved")]
        t = [r["planning_time"] for r in solved if r.get("planning_time") is not None]
        out.append((pl, len(solved), len(planned), statistics.median(t) if t else None))
    return out


def _suites_overview(root: Path) -> tuple[str, str, str] | None:
    s = _suites(root)
    if s is None:
        return None
    summary, records, run = s
    cfg = summary["config"]
    tot = _planner_totals(summary, records)
    val = ", ".join(f"{pl} {ok}/{n} (median {_g(t * 1000 if t is not None else None)} ms)" for pl, ok, n, t in tot)
    session = run["sessions"][-1]
    fig = f"problem suites, {len(cfg['planners'])} planners × {len(cfg['suites'])} suites × {cfg['runs']} runs, solved / planned"  # noqa: E501
    cmd = _suite_command(run, SUITES_DIR.as_posix())
    load = session["machine"].get("load_average_1_5_15min")
    how = (
        f"`{cmd}` ({session['started'][:10]}, {_machine(session['machine'])}, "
        f"1-min load average {load[0]:.1f} at the start)"
        if load
        else f"`{cmd}`"
    )
    return fig, val, how


def render_planning_suites(root: Path) -> str:
    from kejia_arm.bench.planning_report import markdown_table

    s = _suites(root)
    if s is None:
        return f"(no results in `{SUITES_DIR.as_posix()}/` yet)"
    summary, _, _ = s
    return markdown_table(summary["per_suite_planner"], list(summary["config"]["timing"]))


def render_planning_suites_run(root: Path) -> str:
    s = _suites(root)
    if s is None:
        return f"(no results in `{SUITES_DIR.as_posix()}/` yet)"
    summary, records, run = s
    session = run["sessions"][-1]
    m = session["machine"]
    v = m.get("versions", {})
    load = m.get("load_average_1_5_15min")
    return (
        "```sh\n" + _suite_command(run, SUITES_DIR.as_posix()) + "\n```\n\n"
        f"Run {session['started']} on {m.get('cpus', '?')} CPUs ({m.get('cpu_model', '?')}), {m.get('platform', '?')}, "
        f"Python {m.get('python', '?')}, "
        + ", ".join(f"{k} {v[k]}" for k in ("ompl", "drake", "toppra", "ruckig") if k in v)
        + (f"; load average {load[0]} / {load[1]} / {load[2]} at the start" if load else "")
        + f"; {len(records)} runs in {session['elapsed_s']:.0f} s."
    )


def render_planning_suites_totals(root: Path) -> str:
    s = _suites(root)
    if s is None:
        return f"(no results in `{SUITES_DIR.as_posix()}/` yet)"
    summary, records, _ = s
    tot = _planner_totals(summary, records)
    feasible = {(r["suite"], r["problem"]) for r in records if r.get("planned")}
    infeasible = [r for r in records if not r.get("planned") and r.get("status") == "goal_invalid"]
    claimed = sum(1 for r in records if r.get("feasibility") == "infeasible" and r.get("solved"))
    parts = []
    for pl, ok, n, t in tot:
        to = sum(1 for r in records if r["planner"] == pl and r.get("planned") and r.get("status") == "timeout")
        parts.append(
            f"{pl} {ok} / {n} (median {f'{t:.3f}' if t is not None else '–'} s, {to} timeout{'' if to == 1 else 's'})"
        )
    lines = [
        f"Over all suites ({len(feasible)} feasible problems × {summary['config']['runs']} runs = "
        f"{tot[0][2] if tot else 0} planned runs per planner): " + ", ".join(parts) + ".",
        f"No planner claimed a path on a known-infeasible problem ({len(infeasible)} such runs; claimed: {claimed})."
        if claimed == 0
        else f"Paths claimed on known-infeasible problems: {claimed} of {len(infeasible)} runs.",
    ]
    methods = summary["config"]["timing"]
    if "toppra" in methods and "434" in methods:
        pairs = [
            (r["timing"]["434"]["duration"], r["timing"][m]["duration"])
            for r in records
            for m in ("toppra",)
            if r.get("solved")
            and r.get("timing", {}).get("434", {}).get("duration")
            and r.get("timing", {}).get(m, {}).get("duration")
        ]
        ratio_t = statistics.median(b / a for a, b in pairs) if pairs else None
        rk = [
            r["timing"]["ruckig"]["duration"] / r["timing"]["434"]["duration"]
            for r in records
            if r.get("solved")
            and r.get("timing", {}).get("434", {}).get("duration")
            and r.get("timing", {}).get("ruckig", {}).get("duration")
        ]
        if ratio_t is not None:
            lines.append(
                f"Over the {len(pairs)} solved paths timed by both, the median toppra duration is {ratio_t:.2f} × the "
                f"4-3-4's" + (f" and ruckig's {statistics.median(rk):.2f} × ({len(rk)} paths)." if rk else ".")
            )
    return "\n".join(lines)


def render_planning_scenes(root: Path) -> str:
    """``bench planning`` per scene: validity checks per second and ``plan_grasp`` times (docs/planning.md)."""
    rec = _load(root, "planning")
    if rec is None:
        return _missing("planning")
    d = rec["data"]
    lines = [
        "| scene | validity checks/s, batches of 64: wall (CPU) | along motions: wall (CPU) "
        "| one at a time: wall (CPU) | one at a time through OMPL: wall (CPU) | success "
        "| plan time median / p95: wall; CPU | OMPL part, median / p95 wall |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, sc in d["scenes"].items():
        c = sc["checks_per_s"]

        def pair(k: str, c: dict[str, Any] = c) -> str:
            return f"{_per_s(c[k])} ({_per_s(c.get(k + '_cpu'))})"

        lines.append(
            f"| {name} | {pair('batch64')} | {pair('motion')} | {pair('single')} | {pair('single_ompl')} "
            f"| {round(sc['success_rate'] * sc['problems'])}/{sc['problems']} "
            f"| {_g(sc['total_ms_median'])} / {_g(sc['total_ms_p95'])} ms; "
            f"{_g(sc.get('cpu_ms_median'))} / {_g(sc.get('cpu_ms_p95'))} ms "
            f"| {_g(sc['ompl_ms_median'])} / {_g(sc['ompl_ms_p95'])} ms |"
        )
    lines.append(
        f"\n`{rec['command']}` ({d['planner']}, timeout {d['timeout']:g} s, {d['problems_per_scene']} problems per "
        f"scene; {rec['date'][:10]}, {_machine(rec['machine'])}, 1-min load average {_load_range(rec)})"
    )
    return "\n".join(lines)


def render_cartesian_moves(root: Path) -> str:
    """``bench cartesian`` per recorded move (docs/cartesian.md)."""
    rec = _load(root, "cartesian")
    if rec is None:
        return _missing("cartesian")
    d = rec["data"]
    lines = [
        "| move (steps) | QP step: median, p99, CPU (of it OSQP update + solve) | ADMM iterations mean / max "
        "| control step: median (CPU) | Drake `DoDifferentialInverseKinematics`: median (CPU) "
        "| Drake / ours (QP step) | \\|Δv\\| to a tight solve, max |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, m in d["scenarios"].items():
        q, c, dr, it, a = (
            m["osqp_step_us"],
            m["control_step_us"],
            m["drake_step_us"],
            m["osqp_iterations"],
            m["agreement_rad_s"],
        )
        lines.append(
            f"| {name} ({m['steps']:,}) | {_g(q['median'])}, {_g(q['p99'])}, {_g(q['cpu'])} µs "
            f"({_g(m['osqp_update_solve_us']['median'])}) | {it['mean']:.0f} / {it['max']} "
            f"| {_g(c['median'])} ({_g(c['cpu'])}) µs | {_g(dr['median'])} ({_g(dr['cpu'])}) µs "
            f"| {m['drake_over_ours_qp_step']:.2f} | {a['dv_max']:.1e} rad/s |"
        )
    drake_v = (rec["machine"].get("versions") or {}).get("drake", d["drake_version"])
    lines.append(
        f"\n`{rec['command']}` ({d['runs']} runs; machine speed `sum(range(100))` "
        f"{d['calibration_sum_range_100_us']:.2f} µs; OSQP {d['osqp_version']}, Drake {drake_v}; "
        f"{rec['date'][:10]}, {_machine(rec['machine'])}, 1-min load average {_load_range(rec)})"
    )
    return "\n".join(lines)


def _task_reasons(rd: dict[str, Any]) -> str:
    """What the objects not placed were, by the first words of their reasons (numbers as N), most first."""
    counts: dict[str, int] = {}
    for f in rd["not_placed"]:
        words = re.sub(r"\d+(\.\d+)?", "N", f["reason"].split(":")[0].split("(")[0]).strip()
        key = f"{f['status']}: {words}"
        counts[key] = counts.get(key, 0) + 1
    return "; ".join(f"{k} × {n}" for n, k in sorted(((n, k) for k, n in counts.items()), key=lambda x: -x[0])) or "–"


def render_task_objects(root: Path) -> str:
    """``bench task`` per scene (docs/task.md): objects placed, what the others were, placement, real-time factor."""
    rec = _load(root, "task")
    if rec is None:
        return _missing("task")
    d = rec["data"]
    lines = [
        "| scene | scenes (not generated) | objects placed | skipped / failed | below the supports (unreported) "
        "| placement error of the placed, median / max | real-time factor, end to end / simulation alone "
        "(median) | not placed, by reason |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, rd in d["by_scene"].items():
        err = (rd["placement_error_median"], rd["placement_error_max"])
        lines.append(
            f"| {name} | {rd['scenes']} ({len(rd['not_generated'])}) | {rd['placed']} / {rd['objects']} "
            f"({_pct(rd['placed_rate'])}) | {rd['skipped']} / {rd['failed']} | {rd['left_off']} ({rd['unreported']}) "
            f"| {_g(None if err[0] is None else 1000 * err[0], 2)} / {_g(None if err[1] is None else 1000 * err[1], 2)}"
            f" mm | {_g(rd['real_time_factor_median'], 2)} / {_g(rd['simulation_real_time_factor_median'], 2)} "
            f"| {_task_reasons(rd)} |"
        )
    lines.append(f"| all | | **{d['placed']} / {d['objects']} ({_pct(d['placed_rate'])})** | | | | | |")
    lines.append(
        f"\n`{rec['command']}` ({rec['date'][:10]}, {_machine(rec['machine'])}, 1-min load average {_load_range(rec)})"
    )
    return "\n".join(lines)


def _steal_cell(v: object) -> str:
    return f"{v:.2f} %" if isinstance(v, int | float) else "–"


def _hil_command_line(rec: dict, load: object) -> str:
    """The line under a HIL table: the command, date, machine, load average and any load the benchmark started."""
    return (
        f"\n`{rec['command']}` ({rec['date'][:10]}, {_machine(rec['machine'])}, 1-min load average {_load_range(rec)}"
        + (f"; {load} CPU-bound process(es) started by the benchmark" if load else "")
        + ")"
    )


def render_hil_rates(root: Path, sub: str = "") -> str:
    """The rate table of ``benchmarks/results/hil[/sub]/bench_hil.json`` (``sub``: e.g. ``load1``, a run beside
    CPU-bound processes, written with ``--save benchmarks/results/hil/load1``)."""
    path = root / "benchmarks" / "results" / "hil" / sub / "bench_hil.json"
    if not path.exists():
        where = "hil" + (f"/{sub}" if sub else "")
        return (
            f"(no results file `benchmarks/results/{where}/bench_hil.json` yet: `kejia-arm bench hil --save` writes it)"
        )
    from kejia_arm.bench.host_probe import describe

    rec = json.loads(path.read_text())
    d = rec["data"]
    # the host's steal time per rate: a column only where the record has it (older runs did not measure it)
    steal = any("host_steal_pct" in r for r in d["rows"])
    lines = [
        "| rate | bus load (worst case) | cycles | missed deadlines | SYNC period on the bus: deviation mean / p99 / "
        "max (ms) | loop wake-up jitter p99 (ms) | CPU per cycle, master / drives (ms) | "
        + ("host steal | " if steal else "")
        + "result |",
        "|---|---|---|---|---|---|---|---|" + ("---|" if steal else ""),
    ]
    for r in d["rows"]:
        st = (_steal_cell(r.get("host_steal_pct")) + " | ") if steal else ""
        if "refused" in r:
            lines.append(f"| {r['rate_hz']:g} Hz | – | – | – | – | – | – | {st}refused: {r['refused']} |")
            continue
        if "error" in r:
            load = _pct(r.get("bus_load"))
            lines.append(f"| {r['rate_hz']:g} Hz | {load} | – | – | – | – | – | {st}error: {r['error']} |")
            continue
        result = "sustained" if r["sustained"] else ("not sustained" + (f": {r['fault']}" if r.get("fault") else ""))
        cpu = f"{_g(r['master_cpu_ms_per_cycle'])} / {_g(r['drives_cpu_ms_per_sync'])}"
        lines.append(
            f"| {r['rate_hz']:g} Hz | {_pct(r['bus_load'])} | {r['cycles']} | {r['missed_deadlines']} "
            f"| {_g(r['sync_jitter_mean_ms'])} / {_g(r['sync_jitter_p99_ms'])} / {_g(r['sync_jitter_max_ms'])} "
            f"| {_g(r['wakeup_jitter_p99_ms'])} | {cpu} | {st}{result} |"
        )
    baseline = describe(d.get("host_probe"))
    if baseline:
        lines.append("\n" + "\n".join(x.strip() for x in baseline))
    load = d.get("load_processes")
    lines.append(_hil_command_line(rec, load))
    return "\n".join(lines)


def render_hil_cost(root: Path, sub: str = "cost") -> str:
    """CPU per cycle in real time beside the same move in lock-step, back to back and paced at the rate
    (``bench hil --lockstep-cost --save benchmarks/results/hil/cost``)."""
    path = root / "benchmarks" / "results" / "hil" / sub / "bench_hil.json"
    if not path.exists():
        return (
            f"(no results file `benchmarks/results/hil/{sub}/bench_hil.json` yet: "
            f"`kejia-arm bench hil --lockstep-cost --save benchmarks/results/hil/{sub}` writes it)"
        )
    rec = json.loads(path.read_text())
    lines = [
        "| rate | real time: CPU per cycle, master / drives (ms) | missed deadlines | lock-step back to back (ms) "
        "| lock-step paced at the rate (ms) | paced / back to back, master / drives |",
        "|---|---|---|---|---|---|",
    ]
    for r in rec["data"]["rows"]:
        c = r.get("lockstep_cost")
        if c is None or "refused" in r or "error" in r:
            why = r.get("refused") or r.get("error") or "no lock-step cost measured"
            lines.append(f"| {r['rate_hz']:g} Hz | – | – | – | – | {why} |")
            continue
        rt = f"{_g(r.get('master_cpu_ms_per_cycle'))} / {_g(r.get('drives_cpu_ms_per_sync'))}"
        if "error" in c:
            lines.append(f"| {r['rate_hz']:g} Hz | {rt} | {r.get('missed_deadlines')} | – | – | {c['error']} |")
            continue
        b, p = c["back_to_back"], c["paced"]

        def ratio(k: str, b: dict = b, p: dict = p) -> str:
            num, den = p.get(k), b.get(k)
            return f"{num / den:.2f}" if isinstance(num, int | float) and isinstance(den, int | float) and den else "–"

        lines.append(
            f"| {r['rate_hz']:g} Hz | {rt} | {r.get('missed_deadlines')} "
            f"| {_g(b['master_cpu_ms_per_cycle'])} / {_g(b['drives_cpu_ms_per_sync'])} "
            f"| {_g(p['master_cpu_ms_per_cycle'])} / {_g(p['drives_cpu_ms_per_sync'])} "
            f"| {ratio('master_cpu_ms_per_cycle')} / {ratio('drives_cpu_ms_per_sync')} |"
        )
    load = rec["data"].get("load_processes")
    lines.append(_hil_command_line(rec, load))
    return "\n".join(lines)


def _render_kernel(root: Path) -> str:
    from kejia_arm.bench.kernel_tables import render_collision_kernel

    rec = _load(root, "planning")
    run = "" if rec is None else (
        f"`{rec['command']}` ({rec['date'][:10]}, {_machine(rec['machine'])}, 1-min load average {_load_range(rec)})"
    )
    return render_collision_kernel(rec, _g, run)


def _area_table(area: str, rows: str | None = None) -> Callable[[Path], str]:
    """The rows ``ROWS[rows or area]`` of an area's results, with the command that measured them."""

    def render(root: Path) -> str:
        rec = _load(root, area)
        if rec is None:
            return _missing(area)
        lines = ["| figure | measured | goal |", "|---|---|---|"]
        lines += [f"| {fig} | {val} | {goal} |" for fig, val, goal in rows_of(rows or area, rec)]
        lines.append(
            f"\n`{rec['command']}` ({rec['date'][:10]}, {_machine(rec['machine'])}, "
            f"1-min load average {_load_range(rec)})"
        )
        return "\n".join(lines)

    return render


from kejia_arm.bench.pick_report import render_pick_unmodelled  # noqa: E402  (the pick's obstacle table)

RENDERERS: dict[str, Callable[[Path], str]] = {
    "headline": render_headline,
    "planning_suites": render_planning_suites,
    "planning_suites_run": render_planning_suites_run,
    "planning_suites_totals": render_planning_suites_totals,
    "hil_rates": render_hil_rates,
    "hil_load1": lambda root: render_hil_rates(root, "load1"),
    "hil_cost": render_hil_cost,
    "planning_scenes": render_planning_scenes,
    "planning_perceived": lambda root: _perceived_table(_load(root, "planning")),
    "collision_kernel": lambda root: _render_kernel(root),
    "cartesian_moves": render_cartesian_moves,
    "task_objects": render_task_objects,
    **{f"{a}_figures": _area_table(a) for a in AREAS},
    "pick_figures": _area_table("pick", "pick_page"),
    "model_figures": _area_table("model", "model_page"),
    "trajectory_figures": _area_table("trajectory", "trajectory_page"),
    "dynamics_figures": _area_table("model", "dynamics"),
    "pick_unmodelled": render_pick_unmodelled,
}


# ------------------------------------------------------------------ files
def documents(root: Path) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def regenerate(text: str, root: Path, where: str = "") -> tuple[str, list[str]]:
    """The text with every generated region re-rendered, and the names of the regions that changed."""
    changed: list[str] = []

    def sub(m: re.Match[str]) -> str:
        name = m.group(2)
        if name not in RENDERERS:
            raise KeyError(f"{where}: unknown generated region '{name}' (known: {', '.join(sorted(RENDERERS))})")
        new = RENDERERS[name](root).rstrip("\n") + "\n"
        if new != m.group(3):
            changed.append(name)
        return m.group(1) + new + m.group(4)

    return REGION.sub(sub, text), changed


def stale_regions(root: Path) -> list[str]:
    """``file: region`` for every region whose text differs from what the results files give."""
    out = []
    for p in documents(root):
        if p.exists():
            _, changed = regenerate(p.read_text(), root, str(p))
            out += [f"{p.relative_to(root)}: {n}" for n in changed]
    return out


def write_all(root: Path) -> list[str]:
    out = []
    for p in documents(root):
        if not p.exists():
            continue
        new, changed = regenerate(p.read_text(), root, str(p))
        if changed:
            p.write_text(new)
            out += [f"{p.relative_to(root)}: {n}" for n in changed]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m kejia_arm.bench.report",
        description="Check (default) or rewrite (--write) the generated tables of README.md and docs/*.md "
        "from benchmarks/results/.",
    )
    ap.add_argument("--write", action="store_true", help="rewrite the stale regions")
    ap.add_argument("--root", help="the checkout (default: the one this package runs from, else the current folder)")
    a = ap.parse_args(argv)
    from kejia_arm.bench.results import checkout_root

    root = Path(a.root).resolve() if a.root else (checkout_root() or Path.cwd())
    if a.write:
        done = write_all(root)
        print("\n".join(f"rewrote {x}" for x in done) or "every generated region is up to date")
        return 0
    stale = stale_regions(root)
    if stale:
        print("stale generated regions (run python -m kejia_arm.bench.report --write):\n  " + "\n  ".join(stale))
        return 1
    print("every generated region is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The collision kernel's figures of ``kejia-arm bench planning`` (:mod:`kejia_arm.bench.collision_kernel`) as table
rows: :func:`kernel_rows` for the headline table, :func:`render_collision_kernel` for the planning page. Both read
the ``kernel`` part of ``benchmarks/results/planning/bench_planning.json``; :mod:`kejia_arm.bench.report` calls
them (its formatting helpers are passed in, so this module imports nothing of it)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Row = tuple[str, str, str]  # figure, measured, goal


def kernel_rows(k: dict[str, Any], g: Callable[[float | None], str]) -> list[Row]:
    """Headline rows: per-check costs, the suites' planning times, plan_grasp, the far-obstacle ratios, the budget."""
    c, s, gr = k["checks"], k["suites"], k["grasp"]
    suites = {n: v for n, v in s.items() if isinstance(v, dict) and "solved" in v}
    meds = [v["planning_ms_median"] for v in suites.values() if v["planning_ms_median"] is not None]
    solved = sum(v["solved"] for v in suites.values())
    tried = sum(v["problems"] for v in suites.values())
    rows: list[Row] = [
        (
            f"collision kernel on {c['scene']}, one configuration / a state along an edge, µs wall (CPU); numpy path, "
            "FCL alone, Drake's `SceneGraphCollisionChecker` (wall)",
            f"{g(c['config_kernel'])} / {g(c['state_kernel'])} ({g(c.get('config_kernel_cpu'))} / "
            f"{g(c.get('state_kernel_cpu'))}); numpy {g(c['config_numpy'])} / {g(c['state_numpy'])}, FCL "
            f"{g(c['config_fcl'])} / {g(c['state_fcl'])}, Drake {g(c['config_drake'])} / {g(c['state_drake'])}",
            "≤ 3 / ≤ 0.6 µs",
        ),
        (
            "RRTConnect on the stored suites (seeded): median OMPL planning time per suite",
            f"{g(min(meds))}–{g(max(meds))} ms; {solved}/{tried} feasible problems solved" if meds else "–",
            "≤ 1 ms",
        ),
        (
            f"`plan_grasp` on table_pick, {gr['table_pick']['problems']} problems × {gr['table_pick']['runs'] // max(1, gr['table_pick']['problems'])} "  # noqa: E501
            "(kernel pass): median wall (CPU)",
            f"{g(gr['table_pick']['total_ms_median'])} ms ({g(gr['table_pick'].get('cpu_ms_median'))} ms); "
            f"{gr['table_pick']['success']}/{gr['table_pick']['problems']} planned",
            "≤ 5 ms",
        ),
        (
            "1,000 boxes out of reach over 10: `plan()` on the suites / `plan_grasp` on table_pick (median ratio)",
            f"{s['far_1000_over_far_10']:.2f} / {gr['far_1000_over_far_10']:.2f} (CPU "
            f"{gr.get('far_1000_over_far_10_cpu', float('nan')):.2f})",
            "≤ 1.2",
        ),
    ]
    b = k.get("budgets")
    if b:
        sweep = ", ".join(f"{n}: {v['solved']}" for n, v in b["budgets"].items())
        rows.append(
            (
                f"seeded planner's iteration budget (default {b['default']}): suite problems solved at each budget "
                f"(of {b['suite_problems']}); iterations a seeded `plan_grasp` used",
                f"{sweep}; {b['grasp']['problems']} problems: median {b['grasp']['iterations_median']:g}, "
                f"p99 {b['grasp']['iterations_p99']:.0f}, most {b['grasp']['iterations_max']}",
                "",
            )
        )
    return rows


def render_collision_kernel(rec: dict[str, Any] | None, g: Callable[[float | None], str], run_line: str) -> str:
    """The planning page's table of every kernel figure (µs per check by method, suites, plan_grasp, budgets)."""
    if rec is None or "kernel" not in rec.get("data", {}):
        return "(no kernel figures in `benchmarks/results/planning/bench_planning.json` yet: `kejia-arm bench planning --save` writes them)"  # noqa: E501
    k = rec["data"]["kernel"]
    c = k["checks"]
    lines = [
        f"Check costs on {c['scene']} ({c['configs']} seeded configurations, {c['edges']} free edges of "
        f"{c['states_per_edge']:.1f} states at 1°; AVX2 {'on' if c['avx2'] else 'off'}; the spheres leave "
        f"{100 * c['fcl_asked_share']:.2f} % of the configurations to FCL), µs, medians of interleaved runs:",
        "",
        "| wall (CPU) | kernel | kernel, scalar lanes | numpy path | FCL alone | Drake `SceneGraphCollisionChecker` |",
        "|---|---|---|---|---|---|",
    ]

    def both(k: str) -> str:
        return f"{g(c[k])} ({g(c.get(k + '_cpu'))})"

    for what, key in (("one configuration", "config"), ("a state along an edge", "state")):
        lines.append(
            f"| {what} | {both(key + '_kernel')} | {both(key + '_kernel_scalar')} | {both(key + '_numpy')} "
            f"| {both(key + '_fcl')} | {both(key + '_drake')} |"
        )
    s = k["suites"]
    lines += ["", "| suite (RRTConnect, seeded) | solved | OMPL planning, median | `plan()` call, median |",
              "|---|---|---|---|"]
    for name, v in s.items():
        if isinstance(v, dict) and "solved" in v:
            lines.append(f"| {name} | {v['solved']}/{v['problems']} | {g(v['planning_ms_median'])} ms "
                         f"| {g(v['plan_call_ms_median'])} ms |")
    fm = s["far_plan_call_ms_median"]
    gr = k["grasp"]
    same = "in every problem" if s.get("far_same_paths") and gr.get("far_same_paths") else "NOT in every problem"
    lines += [
        "",
        "| `plan_grasp` on table_pick | median wall | median CPU | planned |",
        "|---|---|---|---|",
    ]
    for label, what in (("table_pick", "as it is"), ("far_10", "10 boxes out of reach added"),
                        ("far_1000", "1,000 boxes out of reach added")):
        v = gr[label]
        lines.append(f"| {what} | {g(v['total_ms_median'])} ms | {g(v.get('cpu_ms_median'))} ms "
                     f"| {v['success']}/{v['problems']} |")
    lines.append(
        f"\n`plan()` on every feasible suite problem with 10 / 1,000 boxes out of reach: median {g(fm['far_10'])} / "
        f"{g(fm['far_1000'])} ms (ratio {s['far_1000_over_far_10']:.2f}); `plan_grasp`: ratio "
        f"{gr['far_1000_over_far_10']:.2f} (CPU {gr.get('far_1000_over_far_10_cpu', float('nan')):.2f})"
        + ("" if "far_same_paths" not in s else
           f"; each count planned in fresh processes making the same calls ({s['far_runs']} rounds), so both "
           f"searched alike: same paths {same}")
        + "."
    )
    b = k.get("budgets")
    if b:
        lines += ["", f"| iteration budget (default {b['default']}) | suite problems solved (of {b['suite_problems']}) "
                  "| `plan()` median | most iterations a search used |", "|---|---|---|---|"]
        for n, v in b["budgets"].items():
            lines.append(f"| {n} | {v['solved']} | {g(v['plan_ms_median'])} ms | {v['iterations_max']} |")
        bg = b["grasp"]
        lines.append(
            f"\nSeeded `plan_grasp` on {bg['problems']} random problems of the built-in scenes at the default budget: "
            f"{bg['planned']} planned, {bg['searched']} needed OMPL; iterations used median "
            f"{bg['iterations_median']:g}, p99 {bg['iterations_p99']:.0f}, most {bg['iterations_max']}"
            + (" (a search that used the whole budget)." if bg["iterations_max"] >= b["default"] else ".")
        )
    lines.append("\n" + run_line)
    return "\n".join(lines)

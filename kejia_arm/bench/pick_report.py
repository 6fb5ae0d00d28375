"""The generated table of the pick among unmodelled obstacles (docs/pick.md, region ``pick_unmodelled``).

Rendered from the results files of ``kejia-arm bench pick --obstacles 3-8 --set world=W --scene S --save
benchmarks/results/pick_unmodelled/W_S`` (world W = ``perceived`` or ``modelled``, scene S). Where the modelled
run has more placements than the perceived one, a second modelled row counts the same seeds as the perceived
run from its per-seed failures and contact seeds, so the two worlds are compared on the same placements. The room
column is the room the obstacle screen asked of the all-knowing pick (``unmodelled_room``; "none" for a record from
before that field).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

SCENES = ("table_pick", "cluttered_table", "shelf_pick")
WORLDS = ("perceived", "modelled")
DIR = Path("benchmarks") / "results" / "pick_unmodelled"


def _load(root: Path, world: str, scene: str) -> dict[str, Any] | None:
    p = root / DIR / f"{world}_{scene}" / "bench_pick.json"
    return json.loads(p.read_text()) if p.exists() else None


def _by_status(fails: list[dict[str, Any]]) -> str:
    counts: dict[str, int] = {}
    for f in fails:
        counts[f["status"]] = counts.get(f["status"], 0) + 1
    return ", ".join(f"`{k}` {v}" for k, v in sorted(counts.items(), key=lambda x: -x[1])) or "none"


def _row(scene: str, world: str, r: dict[str, Any], n: int | None = None) -> str:
    """One table row of a scene's ``random`` result, over seeds 1..n (default all of them; a run of chosen seeds,
    ``bench pick --seeds``, is shown whole, its seeds listed)."""
    u = r["unmodelled"]
    chosen = r.get("seeds")
    if chosen or n is None or n >= r["n"]:
        n = r["n"]
        fails = r["failures"]
        touched = u["runs_with_robot_contact"]
        contact = f"{touched} runs ({u['robot_contact_pairs']} pairs, deepest {u['deepest_penetration'] * 1e3:.1f} mm)"
        label = world
    else:
        fails = [f for f in r["failures"] if f["seed"] <= n]
        touched = sum(1 for s in u["seeds_with_robot_contact"] if s <= n)
        contact = f"{touched} runs"
        label = f"{world} (the same seeds)"
    ok = n - len(fails)
    contact = "0" if touched == 0 else contact
    span = f"1–{n}" if not chosen else (", ".join(map(str, chosen)) if len(chosen) <= 8 else f"{len(chosen)} chosen")
    room = r.get("unmodelled_room")
    # a record from before the room existed: its screen asked for none
    room_s = f"{float(room) * 1000:g} mm" if room is not None else "none"
    return (f"| {scene} | {label} | {span} | {room_s} | {ok} / {n} ({100 * ok / n:.0f} %) | {contact} |"
            f" {_by_status(fails)} |")


def render_pick_unmodelled(root: Path) -> str:
    lines = [
        "| scene | world | seeds | room the screen asked | success | runs with a robot↔obstacle contact (plant) |"
        " failures |",
        "|---|---|---|---|---|---|---|",
    ]
    runs, missing = [], []
    for scene in SCENES:
        recs = {w: _load(root, w, scene) for w in WORLDS}
        n_perceived = None
        for world in WORLDS:
            rec = recs[world]
            if rec is None:
                missing.append(f"{world}_{scene}")
                continue
            r = rec["data"]["random"]
            lines.append(_row(scene, world, r))
            if world == "perceived":
                n_perceived = None if r.get("seeds") else r["n"]
            elif n_perceived is not None and n_perceived < r["n"] and not r.get("seeds"):
                lines.append(_row(scene, world, r, n_perceived))
            end = rec.get("load_average_end_1_5_15min") or ["?"]
            start = (rec["machine"].get("load_average_1_5_15min") or ["?"])[0]
            runs.append(f"- `{rec['command']}` ({rec['date'][:16]}, {rec['elapsed_s'] / 60:.0f} min, "
                        f"1-min load average {start} → {end[0]})")
    lines.append("")
    lines += runs
    if missing:
        lines.append(f"- not measured yet: {', '.join(missing)} (under `benchmarks/results/pick_unmodelled/`)")
    return "\n".join(lines)

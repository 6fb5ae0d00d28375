"""The table of the pick among unmodelled obstacles: the modelled row on the perceived run's seeds is recounted
from the per-seed failures and contact seeds of the longer run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from kejia_arm.bench.pick_report import DIR, render_pick_unmodelled


def _record(n: int, fail_seeds: list[int], contact_seeds: list[int]) -> dict:
    return {
        "command": f"kejia-arm bench pick --n {n}",
        "date": "2026-12-24T15:00:00+0000",
        "elapsed_s": 60.0,
        "machine": {"load_average_1_5_15min": [1.0, 1.0, 1.0]},
        "load_average_end_1_5_15min": [2.0, 2.0, 2.0],
        "data": {"random": {
            "n": n,
            "failures": [{"seed": s, "status": "not_lifted" if s % 2 else "no_grasp"} for s in fail_seeds],
            "unmodelled": {"runs_with_robot_contact": len(contact_seeds), "robot_contact_pairs": 2 * len(contact_seeds),
                           "deepest_penetration": 0.004, "seeds_with_robot_contact": contact_seeds},
        }},
    }


def test_the_same_seeds_are_recounted_from_the_longer_run(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    fails = sorted(rng.choice(np.arange(1, 51), 12, replace=False).tolist())
    touched = sorted(rng.choice(np.arange(1, 51), 9, replace=False).tolist())
    for world, rec in (("perceived", _record(20, [4], [])), ("modelled", _record(50, fails, touched))):
        d = tmp_path / DIR / f"{world}_table_pick"
        d.mkdir(parents=True)
        (d / "bench_pick.json").write_text(json.dumps(rec))
    rows = [r for r in render_pick_unmodelled(tmp_path).splitlines() if r.startswith("| table_pick")]
    assert len(rows) == 3
    perceived, modelled, same = rows
    assert "| 1–20 | none | 19 / 20 (95 %) | 0 |" in perceived
    assert f"| {50 - len(fails)} / 50 " in modelled and f"{len(touched)} runs (18 pairs" in modelled
    n_fail = sum(s <= 20 for s in fails)
    n_touch = sum(s <= 20 for s in touched)
    assert f"| {20 - n_fail} / 20 " in same
    assert (f"| {n_touch} runs |" if n_touch else "| 0 |") in same
    assert "not measured yet" in render_pick_unmodelled(tmp_path)  # the other scenes


def test_a_run_of_chosen_seeds_is_shown_whole_and_not_recounted(tmp_path: Path) -> None:
    """``bench pick --seeds 3,9,40``: the row lists those seeds (not 1-3), and no modelled row is recounted on
    "seeds 1..3", which were never run."""
    chosen = _record(3, [9], [])
    chosen["data"]["random"]["seeds"] = [3, 9, 40]
    chosen["data"]["random"]["unmodelled_room"] = 0.01
    for world, rec in (("perceived", chosen), ("modelled", _record(50, [2, 9], [5]))):
        d = tmp_path / DIR / f"{world}_table_pick"
        d.mkdir(parents=True)
        (d / "bench_pick.json").write_text(json.dumps(rec))
    rows = [r for r in render_pick_unmodelled(tmp_path).splitlines() if r.startswith("| table_pick")]
    assert len(rows) == 2
    assert "| 3, 9, 40 | 10 mm | 2 / 3 (67 %) |" in rows[0]
    assert "| 1–50 | none | 48 / 50 " in rows[1]

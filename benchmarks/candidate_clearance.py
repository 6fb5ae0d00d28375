"""How much room the true scene leaves the pick's grasp candidates (issue #24): for a seed of ``bench pick
--obstacles LO-HI``, the simulated scene (the scene file's obstacles and the seeded unmodelled ones, all known
here), every grasp candidate of the object at its true pose (every pre-grasp of :data:`PRE_GRASPS`), and per
candidate its clearance (FCL's signed distance, m) at the pre-grasp (fingers open) and at the grasp to everything
but the target (the planner is given the target's shape at its estimated pose, whatever the world). A planner
that keeps any clearance to what it perceives can only use the candidates whose clearance exceeds it; where the
best candidate's is a few millimetres, the pick is refused for lack of room, not for what the camera missed.
A negative clearance says only that the two overlap or touch: FCL's depth between boxes that touch is no guide
(it gave -64 mm for a finger face on a box face).

    .venv/bin/python benchmarks/candidate_clearance.py --scene shelf_pick --seeds 5 6 30

Prints one line per seed (the best candidate's clearance and what it is nearest to, and how many candidates keep
at least 5, 10 and 20 mm) and writes JSON with ``--out FILE``. Perception and planning are not run, so a seed
takes seconds.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

#: clearances (m) the candidates are counted against
LEVELS = (0.005, 0.01, 0.02)


def truth_scene(scene: str, seed: int, lo: int, hi: int, sets: list[str]) -> tuple[Any, Any, str]:
    """(scenario, the simulated scene, object name) of ``seed`` as ``bench pick --obstacles LO-HI`` draws it:
    the seeded number of obstacles in LO..HI, one fewer where the generator finds no feasible set."""
    from kejia_arm.control.pick_task import pick_scene, with_unmodelled
    from kejia_arm.control.scenario import apply_overrides, default_scenario
    from kejia_arm.errors import ScenarioError

    n = int(np.random.default_rng([seed, 24]).integers(lo, hi + 1))
    while True:
        sc = apply_overrides(default_scenario(), [f"scene={scene}", *sets])
        sc.seed = seed
        sc.task.placement.randomize = True
        sc.unmodelled_obstacles = n
        modelled, name = pick_scene(sc)
        try:
            truth, _extra = with_unmodelled(sc, modelled, name)
            return sc, truth, name
        except ScenarioError as e:
            if "found no set" not in str(e) or n <= lo:
                raise
            n -= 1


def clearances(sc: Any, truth: Any, name: str) -> list[dict[str, Any]]:
    """Per grasp candidate of ``name`` in ``truth``: its pre-grasp, kind, tilt, opening (m), configurations (rad),
    and the clearance (m) and nearest (link, other) at its pre-grasp and at its grasp, the target left out."""
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.grasping.grasps import PRE_GRASPS, grasp_candidates

    params = sc.pick_plan_settings().params
    q0 = np.asarray(truth.q_start, dtype=float)
    cands, _ = grasp_candidates(truth, name, params=params, q_ref=q0, pre_grasps=PRE_GRASPS)
    cm = CollisionModel(truth, params)
    rows = []
    for c in cands:
        row: dict[str, Any] = {"pre_grasp": c.pre_grasp, "kind": c.kind, "tilt_deg": round(float(np.degrees(c.tilt))),
                               "finger_open": float(c.finger_open), "q_pre": c.q_pre.tolist(),
                               "q_grasp": c.q_grasp.tolist()}
        cm.set_finger_position(c.finger_open)
        for what, q in (("pre", c.q_pre), ("grasp", c.q_grasp)):
            ds = [d for d in cm.distances(q, include_self=False) if d.other != name]
            near = min(ds, key=lambda d: d.distance)
            row[what] = float(near.distance)
            row[f"{what}_nearest"] = [near.link, near.other]
        row["clearance"] = min(row["pre"], row["grasp"])
        rows.append(row)
    return rows


def summary(seed: int, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The seed's best candidate and the count of candidates at each of :data:`LEVELS`."""
    best = max(rows, key=lambda r: r["clearance"]) if rows else None
    return {
        "seed": seed,
        "candidates": len(rows),
        "best_mm": None if best is None else round(1000 * best["clearance"], 1),
        "best": best,
        "at_least_mm": {f"{1000 * v:.0f}": sum(r["clearance"] >= v for r in rows) for v in LEVELS},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="shelf_pick")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--obstacles", default="3-8")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="")
    a = ap.parse_args()
    lo, hi = (int(x) for x in a.obstacles.split("-"))
    out = []
    for s in a.seeds:
        sc, truth, name = truth_scene(a.scene, s, lo, hi, a.set)
        d = summary(s, clearances(sc, truth, name))
        out.append(d)
        b = d["best"]
        where = "" if b is None else (f" ({b['kind']} {b['tilt_deg']} deg, {b['pre_grasp']}; pre {b['pre'] * 1000:.1f}"
                                      f" mm to {b['pre_nearest'][1]}, grasp {b['grasp'] * 1000:.1f} mm to"
                                      f" {b['grasp_nearest'][1]})")
        print(f"{a.scene} seed {s}: {d['candidates']} candidates, best clearance {d['best_mm']} mm{where};"
              f" candidates with >= 5/10/20 mm: {'/'.join(str(v) for v in d['at_least_mm'].values())}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()

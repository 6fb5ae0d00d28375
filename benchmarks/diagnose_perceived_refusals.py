"""Why the pick refuses in the perceived world (issue #24): for a seed of ``bench pick --obstacles LO-HI --set
world=perceived``, every grasp candidate's pre-grasp (and grasp) that collides in the perceived scene (where
both are free, what its lift or else its set-downs meet, as the refusal look counts them), which
perceived boxes it hits, what those boxes are (unseen cells, cells seen occupied by a true unmodelled obstacle,
or cells occupied by something else: the object, the support, the arm), and how far the colliding configuration
stands from every true surface (the simulated scene, FCL's signed distance).

    .venv/bin/python benchmarks/diagnose_perceived_refusals.py --scene table_pick --seeds 1 5 6

Prints one block per seed and writes JSON with ``--out FILE``.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np


def _scenario(scene: str, seed: int, n_obst: int, sets: list[str]) -> Any:
    from kejia_arm.control.scenario import apply_overrides, default_scenario

    sc = apply_overrides(default_scenario(), ["world=perceived", f"scene={scene}", *sets])
    sc.seed = seed
    sc.task.placement.randomize = True
    sc.unmodelled_obstacles = n_obst
    return sc


def _prepared(scene: str, seed: int, lo: int, hi: int, sets: list[str]) -> tuple[Any, Any, Any, str, Any]:
    """(scenario, truth scene, PerceivedPlanScene, object name, q to plan from) as bench pick builds them."""
    from kejia_arm.control.pick_task import _perceive_step, pick_scene, with_unmodelled
    from kejia_arm.control.world_view import perceived_plan_scene
    from kejia_arm.errors import ScenarioError

    n = int(np.random.default_rng([seed, 24]).integers(lo, hi + 1))
    while True:
        sc = _scenario(scene, seed, n, sets)
        modelled, name = pick_scene(sc)
        try:
            truth, _extra = with_unmodelled(sc, modelled, name)
            break
        except ScenarioError as e:
            if "found no set" not in str(e) or n <= lo:
                raise
            n -= 1
    q0 = np.asarray(truth.q_start, dtype=float)
    sight = _perceive_step(sc, truth, name, q0, None, None)
    plan_scene = modelled.with_object_pose(name, sight.planned_X_WO)
    seen = perceived_plan_scene(sc, plan_scene, name, sight, q0, sc.gripper.open_width, truth)
    q_plan = seen.survey_path[-1] if seen.survey_path is not None else q0
    return sc, truth, seen, name, q_plan


def _kind(world: Any, fine: list[Any], obst: Any) -> str:
    n = obst.name
    if n == "perceived_support":
        return "support"
    if "_unseen" in n:
        return "unseen"
    return "occupied"


def _box_points(world: Any, obst: Any) -> Any:
    """The kept points of ``world`` (and its finer worlds) inside the box obstacle."""
    half = np.asarray(obst.shape.size) / 2 + 1e-9
    c = np.asarray(obst.X_WG)[:3, 3]
    pts = np.concatenate([world.points, *[f.points for f in world.fine]])
    return pts[np.all(np.abs(pts - c) <= half, axis=1)]


def diagnose(scene: str, seed: int, lo: int, hi: int, sets: list[str]) -> dict[str, Any]:
    from kejia_arm.planning.collision.collision_model import CollisionModel
    from kejia_arm.planning.grasping.grasps import PRE_GRASPS, grasp_candidates
    from kejia_arm.planning.world.perceived import shape_distance
    from kejia_arm.planning.world.unmodelled import NAME_PREFIX

    sc, truth, seen, name, q_plan = _prepared(scene, seed, lo, hi, sets)
    ps = seen.scene
    w = seen.world
    params = sc.pick_plan_settings().params
    cands, _ = grasp_candidates(ps, name, params=params, q_ref=q_plan, pre_grasps=PRE_GRASPS)
    cm = CollisionModel(ps, params)
    # the truth: the simulated scene with the object where the planner believes it is
    truth_est = truth.with_object_pose(name, ps.object(name).X_WO)
    cm_true = CollisionModel(truth_est, params)
    true_obst = [o for o in truth.obstacles if o.name.startswith(NAME_PREFIX)]
    by_name = {o.name: o for o in ps.obstacles}
    rows = []
    from kejia_arm.control.world_view import _lift_hits, _set_down_hits

    lift_h = sc.pick_plan_settings().lift_height
    for c in cands:
        cm.set_finger_position(c.finger_open)
        cm.allow_touch(None)
        pre_free = not cm.in_collision(c.q_pre)
        cm.allow_touch(name)
        grasp_free = not cm.in_collision(c.q_grasp)
        cm.allow_touch(None)
        if pre_free and grasp_free:
            # free at pre-grasp and grasp: what its lift, else its set-downs, meet (the refusal look's checks)
            for what, hit in (("lift", _lift_hits(cm, ps, c, name, lift_h)),
                              ("set_down", None)):
                if hit is None:
                    hit = _set_down_hits(cm, ps, c, name, lift_h)
                if hit:
                    rows.append({"cand": c.pre_grasp, "what": what, "true_clearance_mm": None, "true_nearest": None,
                                 "hits": [{"link": "", "box": b, "kind": "object" if b not in by_name
                                           else _kind(w, w.fine, by_name[b])} for b in sorted(hit)]})
                    break
            continue
        cm.allow_touch(None)
        for what, q, touch in (("pre", c.q_pre, None), ("grasp", c.q_grasp, name)):
            cm.set_finger_position(c.finger_open)
            cm.allow_touch(touch)
            det = cm.check(q)
            if not det.in_collision:
                cm.allow_touch(None)
                continue
            perceived_d = {(d.link, d.other): d.distance for d in cm.distances(q, max_distance=0.0, include_self=False)}
            cm.allow_touch(None)
            hits = []
            for link, other in det.pairs:
                o = by_name.get(other)
                kind = "object" if o is None else _kind(w, w.fine, o)
                entry: dict[str, Any] = {"link": link, "box": other, "kind": kind}
                if (link, other) in perceived_d:
                    entry["depth_mm"] = round(-1000 * perceived_d[(link, other)], 1)
                if o is not None and kind == "occupied":
                    pts = _box_points(w, o)
                    near_true = ([float(shape_distance(pts, t.shape, t.X_WG).min()) for t in true_obst]
                                 if len(pts) else [])
                    entry["points"] = int(len(pts))
                    entry["nearest_true_obstacle_mm"] = round(1000 * min(near_true), 1) if near_true else None
                    X_obj = ps.object(name).X_WO
                    things = [(t.name, t.shape, t.X_WG) for t in truth.obstacles] + [
                        (b.name, b.shape, b.X_WO) for b in truth_est.objects]
                    if len(pts):
                        dd = [(float(shape_distance(pts, sh, X).min()), nm) for nm, sh, X in things]
                        dmin, nm = min(dd)
                        entry["nearest_truth"] = [nm, round(1000 * dmin, 1)]
                    entry["nearest_object_mm"] = (round(1000 * float(shape_distance(pts, ps.object(name).shape,
                                                                                    X_obj).min()), 1)
                                                  if len(pts) else None)
                hits.append(entry)
            cm_true.set_finger_position(c.finger_open)
            cm_true.allow_touch(touch)
            ds = cm_true.distances(q, include_self=False)
            cm_true.allow_touch(None)
            true_min = min((d for d in ds if d.other != name or touch is None), key=lambda d: d.distance, default=None)
            rows.append({"cand": c.pre_grasp, "what": what, "hits": hits,
                         "true_clearance_mm": None if true_min is None else round(1000 * true_min.distance, 1),
                         "true_nearest": None if true_min is None else [true_min.link, true_min.other]})
            break  # the pre-grasp's verdict decides the candidate
    summary: dict[str, int] = {}
    for r in rows:
        kinds = sorted({h["kind"] for h in r["hits"]})
        key = "+".join(kinds)
        summary[key] = summary.get(key, 0) + 1
    free_kind: dict[str, int] = {}
    for r in rows:
        if r["true_clearance_mm"] is not None and r["true_clearance_mm"] > 0:
            key = "+".join(sorted({h["nearest_truth"][0] if h.get("nearest_truth") else h["kind"] for h in r["hits"]}))
            free_kind[key] = free_kind.get(key, 0) + 1
    return {"scene": scene, "seed": seed, "candidates": len(cands), "colliding": len(rows), "by_kind": summary,
            "free_by_kind": free_kind,
            "unseen_voxels": int(w.unseen.sum()), "fine_unseen": [int(f.unseen.sum()) for f in w.fine],
            "views": seen.summary["views"], "rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="table_pick")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--obstacles", default="3-8")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="")
    ap.add_argument("--show", type=int, default=4, help="refused candidates shown per seed (the clearest first)")
    a = ap.parse_args()
    lo, hi = (int(x) for x in a.obstacles.split("-"))
    out = []
    for s in a.seeds:
        d = diagnose(a.scene, s, lo, hi, a.set)
        out.append(d)
        print(f"{a.scene} seed {s}: {d['colliding']}/{d['candidates']} candidates collide; by kind {d['by_kind']};"
              f" unseen {d['unseen_voxels']} coarse, fine {d['fine_unseen']}; views {d['views']}")
        free = [r for r in d["rows"] if r["true_clearance_mm"] is not None and r["true_clearance_mm"] > 0]
        print(f"   truly free but refused: {len(free)}; by kind {d['free_by_kind']}")
        for r in sorted(free, key=lambda r: -r["true_clearance_mm"])[: a.show]:
            hs = "; ".join(f"{h['link']}->{h['box']}[{h['kind']} in {h.get('depth_mm')}" + (
                f" pts {h['points']} near {h.get('nearest_truth')}" if h["kind"] == "occupied" else "") + "]"
                for h in r["hits"])
            print(f"   {r['cand']:>10} {r['what']:5} true clearance {r['true_clearance_mm']} mm"
                  f" ({r['true_nearest']}): {hs}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()

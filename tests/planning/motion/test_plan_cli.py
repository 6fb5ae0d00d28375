"""``kejia-arm plan`` and ``kejia-arm bench planning``: text, JSON, plot, failures with a one-line reason."""

from __future__ import annotations

import json

import pytest

from kejia_arm.cli import main


def test_plan_text_json_and_plot(capsys, tmp_path) -> None:
    png = tmp_path / "plan.png"
    assert main(["plan", "--scene", "table_pick", "--object", "blue_can", "--plot", str(png), "--time", "none"]) == 0
    out = capsys.readouterr().out
    assert "success" in out and "segment approach" in out and png.is_file() and png.stat().st_size > 1000
    assert main(["plan", "--scene", "shelf_pick", "--json", "--seed", "3"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ok"] and data["status"] == "success" and data["object"] == "green_box"
    assert [s["name"] for s in data["segments"]] == ["free", "approach", "lift"]
    assert data["trajectory"]["status"] == "success" and data["trajectory"]["duration"] > 0


def test_plan_failures_exit_nonzero_with_reason(capsys, tmp_path) -> None:
    assert main(["plan", "--scene", "table_pick", "--start", "0", "90", "-95", "180", "90", "0", "--deg"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "start_in_collision" in err[0]
    assert main(["plan", "--scene", "no_such_scene"]) == 1
    assert "no such scene file" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: x\nrobot: {X_WB: {xyz: [0, 0, 1]}}\nobjects:\n  - {name: b, kind: box, size: [1, 1], mass: 1, X_W: {}, place: {}}\n"  # noqa: E501
    )
    assert main(["plan", "--scene", str(bad), "--json"]) == 1
    cap = capsys.readouterr()
    assert json.loads(cap.out)["ok"] is False and "objects[0].size" in cap.err
    assert main(["plan", "--scene", "table_pick", "--planner", "nope"]) == 1
    assert "invalid_input" in capsys.readouterr().err
    assert main(["plan", "--scene", "table_pick", "--timeout", "0"]) == 2  # refused by the option's range


def test_bench_planning_runs(capsys) -> None:
    code = main(
        [
            "bench",
            "--json",
            "planning",
            "--scenes",
            "table_pick",
            "--problems",
            "2",
            "--repeats",
            "1",
            "--configs",
            "256",
            "--quiet",
        ]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    row = data["benchmarks"]["planning"]["scenes"]["table_pick"]
    assert row["problems"] == 2 and row["checks_per_s"]["batch64"] > 0
    assert {r["status"] for r in row["records"]} <= {"success", "timeout", "unreachable", "goal_in_collision", "no_ik"}
    kernel = data["benchmarks"]["planning"]["kernel"]  # the collision kernel's figures, in the same run
    assert kernel["checks"]["config_kernel"] > 0 and kernel["checks"]["state_drake"] > 0
    assert {"table_pick", "cage"} <= set(kernel["suites"]) and kernel["suites"]["far_1000_over_far_10"] > 0
    assert kernel["grasp"]["far_1000"]["problems"] == 2
    # far boxes change no verdict, so the fresh processes of both counts searched alike and found the same paths
    assert kernel["suites"]["far_same_paths"] and kernel["grasp"]["far_same_paths"]
    assert kernel["suites"]["far_problems"] == kernel["suites"]["cage"]["problems"] + sum(
        v["problems"] for k, v in kernel["suites"].items() if isinstance(v, dict) and "solved" in v and k != "cage"
    )


def test_bench_planning_refuses_a_zero_timeout(capsys) -> None:
    assert main(["bench", "planning", "--timeout", "0", "--problems", "1", "--repeats", "1"]) == 2
    assert "--timeout: 0 is outside" in capsys.readouterr().err


#: a start from which the straight move to the pre-grasp collides, so that OMPL plans the free segment
_PLANNED_START = ["1.559", "0.382", "-2.738", "1.801", "1.317", "0.276"]


def _plan_in_fresh_process(seed: int, planner: str = "RRTConnect") -> dict:
    import subprocess
    import sys

    argv = ["plan", "--scene", "shelf_pick", "--object", "green_box", "--start", *_PLANNED_START]
    argv += ["--seed", str(seed), "--time", "none", "--json", "--planner", planner]
    code = "import sys\nfrom kejia_arm.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    r = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)


@pytest.mark.parametrize("planner", ["RRTConnect", "PRM"])
def test_same_seed_same_plan_in_fresh_processes(planner: str) -> None:
    """OMPL is seeded before its first planner and stops by an iteration budget: two fresh processes, the
    same waypoints (PRM too: driven from the calling thread, planning/motion/prm_drive.py)."""
    import numpy as np

    a, b = _plan_in_fresh_process(3, planner), _plan_in_fresh_process(3, planner)
    assert a["ok"] and b["ok"]
    assert a["stats"]["planner_attempts"] >= 1, "the free segment must come from OMPL, not the straight move"
    assert a["stats"]["time_limit_hit"] is False and b["stats"]["time_limit_hit"] is False
    assert [s["name"] for s in a["segments"]] == [s["name"] for s in b["segments"]]
    for sa, sb in zip(a["segments"], b["segments"], strict=True):
        np.testing.assert_allclose(np.array(sa["path"]), np.array(sb["path"]), rtol=0, atol=1e-12)

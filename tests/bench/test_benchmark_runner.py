"""The planning benchmark runner end to end: executors, outputs that parse, interrupted and resumed runs."""

from __future__ import annotations

import csv
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kejia_arm.bench.benchmark_runner import run_benchmark
from kejia_arm.bench.benchmark_suites import load_suite
from kejia_arm.bench.executors import ray_available
from kejia_arm.bench.ompl_benchmark_log import read_with_ompl
from kejia_arm.bench.planning_config import BenchConfig
from kejia_arm.bench.planning_tasks import collect_hangs, make_tasks
from kejia_arm.bench.result_log import ResultLog
from kejia_arm.cli import main
from kejia_arm.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


def _records(out: Path) -> list[dict]:
    return [json.loads(ln) for ln in (out / "results.jsonl").read_text().splitlines() if ln.strip()]


def _check_outputs(out: Path, n_tasks: int, planners: list[str], methods: list[str]) -> list[dict]:
    """Every output parses and agrees with the JSONL records; returns the records."""
    recs = _records(out)
    keys = [r["key"] for r in recs]
    assert len(keys) == n_tasks == len(set(keys))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tasks_recorded"] == n_tasks
    with open(out / "runs.csv") as f:
        runs = list(csv.DictReader(f))
    assert sorted(r["key"] for r in runs) == sorted(keys)
    by_key = {r["key"]: r for r in recs}
    for row in runs:
        rec = by_key[row["key"]]
        if rec.get("planning_time") is not None:
            assert float(row["planning_time"]) == pytest.approx(rec["planning_time"], rel=1e-12)
    with open(out / "summary.csv") as f:
        srows = list(csv.DictReader(f))
    assert {r["planner"] for r in srows} == set(planners)
    # summary statistics recomputed independently from the records
    for row in summary["per_suite_planner"]:
        solved = [r for r in recs if r["suite"] == row["suite"] and r["planner"] == row["planner"] and r["solved"]]
        planned = [r for r in recs if r["suite"] == row["suite"] and r["planner"] == row["planner"] and r["planned"]]
        assert row["solved"] == len(solved) and row["runs"] == len(planned)
        if solved:
            t = [r["planning_time"] for r in solved]
            assert row["planning_time"]["mean"] == pytest.approx(statistics.fmean(t), rel=1e-12)
            assert row["planning_time"]["median"] == pytest.approx(statistics.median(t), rel=1e-12)
            assert row["planning_time"]["p95"] == pytest.approx(float(np.percentile(t, 95)), rel=1e-12)
            for m in methods:
                d = [r["timing"][m]["duration"] for r in solved]
                assert all(x > 0 for x in d)
                assert row[f"duration_{m}"]["mean"] == pytest.approx(statistics.fmean(d), rel=1e-12)
    # OMPL's own parser reads the logs; one experiment per problem, one run row per record
    logs = sorted((out / "ompl").glob("*.log"))
    assert len(logs) == len({(r["suite"], r["problem"]) for r in recs})
    counts = read_with_ompl(out / "check.db", logs)
    assert counts["runs"] == n_tasks and counts["experiments"] == len(logs)
    # and OMPL's command-line script itself (database + the best-planner views Planner Arena reads)
    db = out / "script.db"
    proc = subprocess.run(
        [PY, "-m", "ompl.ompl_benchmark_statistics", "-d", str(db), *map(str, logs)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    import sqlite3

    con = sqlite3.connect(db)
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == n_tasks
    best = con.execute("SELECT COUNT(*) FROM bestPlannerConfigsPerExperiment").fetchone()[0]
    assert best == len(logs)
    solved_db = con.execute("SELECT SUM(solved) FROM runs").fetchone()[0] or 0
    assert solved_db == sum(1 for r in recs if r["solved"])
    con.close()
    return recs


@pytest.fixture(scope="module")
def process_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench_process")
    argv = [
        "bench",
        "planning",
        "--suite",
        "table_pick,cage",
        "--problems",
        "2",
        "--planners",
        "RRTConnect",
        "--runs",
        "1",
        "--timeout",
        "1.5",
        "--workers",
        "2",
        "--out",
        str(out),
        "--plot",
        "--quiet",
    ]
    assert main(argv) == 0
    return out


def test_small_suite_end_to_end_process_pool(process_run):
    recs = _check_outputs(process_run, 4, ["RRTConnect"], ["434", "toppra", "ruckig"])
    feas = {p.id: p.feasibility for s in ("table_pick", "cage") for p in load_suite(s).problems}
    for r in recs:
        assert r["feasibility"] == feas[r["problem"]]
        if feas[r["problem"]] == "infeasible":
            assert not r["solved"] and r["status"] == "goal_invalid" and not r["planned"]
        if r["solved"]:
            assert set(r["timing"]) == {"434", "toppra", "ruckig"}
            assert all(v["status"] == "success" for v in r["timing"].values())
    assert any(r["solved"] for r in recs)
    assert len({r["worker"] for r in recs if r.get("worker")}) >= 1
    for png in ("success_rate.png", "planning_time.png", "trajectory_duration.png"):
        assert (process_run / "plots" / png).stat().st_size > 1000
    man = json.loads((process_run / "run.json").read_text())
    assert man["sessions"][0]["command"].startswith("kejia-arm bench planning --suite table_pick,cage")
    assert man["sessions"][0]["machine"]["cpus"] == os.cpu_count()


def test_same_suite_on_ray(tmp_path, process_run):
    ok, why = ray_available()
    if not ok:
        pytest.skip(why)
    out = tmp_path / "ray"
    argv = [
        "bench",
        "planning",
        "--suite",
        "table_pick,cage",
        "--problems",
        "2",
        "--planners",
        "RRTConnect",
        "--runs",
        "1",
        "--timeout",
        "1.5",
        "--workers",
        "2",
        "--executor",
        "ray",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    recs = _check_outputs(out, 4, ["RRTConnect"], ["434", "toppra", "ruckig"])
    ref = _records(process_run)
    assert sorted(r["key"] for r in recs) == sorted(r["key"] for r in ref)  # merged without loss or duplicates
    # the problems are the same, so feasibility verdicts of solved/known-infeasible agree between executors
    for a in recs:
        b = next(x for x in ref if x["key"] == a["key"])
        assert a["feasibility"] == b["feasibility"] and a["planned"] == b["planned"]


def _start(out: Path, extra: list[str] = ()) -> subprocess.Popen:
    cmd = [
        PY,
        "-m",
        "kejia_arm.cli",
        "bench",
        "planning",
        "--suite",
        "table_pick,box",
        "--problems",
        "3",
        "--planners",
        "RRTConnect,BITstar",
        "--runs",
        "3",
        "--timeout",
        "0.5",
        "--timing",
        "none",
        "--workers",
        "2",
        "--out",
        str(out),
        *extra,
    ]
    # SIGINT back to its default in the child (a background shell or CI runner may have it ignored): Python then
    # installs its KeyboardInterrupt handler as in a terminal
    return subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_lines(out: Path, n: int, proc: subprocess.Popen, limit: float = 120.0) -> None:
    t0 = time.monotonic()
    f = out / "results.jsonl"
    while time.monotonic() - t0 < limit:
        if f.exists() and f.read_text().count("\n") >= n:
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("no results appeared in time")


N_TASKS = 2 * 3 * 2 * 3  # suites x problems x planners x runs


def test_interrupted_run_resumes_without_redoing_or_losing(tmp_path):
    out = tmp_path / "run"
    proc = _start(out)
    _wait_lines(out, 3, proc)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole foreground process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert "interrupted" in err and "--resume" in err
    first = (out / "results.jsonl").read_text()
    k = first.count("\n")
    assert 3 <= k < N_TASKS, "interrupt came too late to test resuming"
    done_before = [json.loads(ln)["key"] for ln in first.splitlines()]
    proc = _start(out, ["--resume", "--quiet"])
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    final = (out / "results.jsonl").read_text()
    assert final.startswith(first)  # finished records kept byte for byte, none rewritten
    keys = [json.loads(ln)["key"] for ln in final.splitlines()]
    assert len(keys) == N_TASKS == len(set(keys))  # nothing lost, nothing done twice
    assert set(keys) == {t["key"] for t in make_tasks(_cfg(out))}
    man = json.loads((out / "run.json").read_text())
    assert man["sessions"][0]["status"] == "interrupted"
    assert man["sessions"][1]["tasks_resumed_from"] == k and man["sessions"][1]["status"] == "complete"
    assert not set(done_before) & {json.loads(ln)["key"] for ln in final.splitlines()[k:]}
    assert read_with_ompl(out / "c.db", sorted((out / "ompl").glob("*.log")))["runs"] == N_TASKS


def _cfg(out: Path) -> BenchConfig:
    return BenchConfig(
        suites=["table_pick", "box"],
        planners=["RRTConnect", "BITstar"],
        timeout=0.5,
        runs=3,
        problems=3,
        timing=[],
        out=out,
    )


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(x) for x in (task / "children").read_text().split()]
    return out


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc to find the worker processes")
def test_killed_worker_is_replaced_and_no_run_is_lost(tmp_path):
    out = tmp_path / "kill"
    proc = _start(out, ["--quiet"])
    _wait_lines(out, 2, proc)
    workers = [
        c
        for c in _children(proc.pid)
        if "resource_tracker" not in Path(f"/proc/{c}/cmdline").read_text(errors="replace")
    ]
    assert workers, "no worker processes found"
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "worker process died" in err
    keys = [r["key"] for r in _records(out)]
    assert len(keys) == N_TASKS == len(set(keys))


def test_torn_last_line_is_dropped_on_resume(tmp_path):
    f = tmp_path / "results.jsonl"
    good = json.dumps({"key": "a/b/RRTConnect/0", "solved": True}) + "\n"
    f.write_text(good + '{"key": "a/b/RRTConnect/1", "sol')
    log = ResultLog(f)
    assert list(log.records) == ["a/b/RRTConnect/0"] and log.dropped_tail > 0
    log.append({"key": "a/b/RRTConnect/1", "solved": False})
    log.append({"key": "a/b/RRTConnect/1", "solved": True})  # a retried task: the first record stays
    log.close()
    lines = f.read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[1]) == {"key": "a/b/RRTConnect/1", "solved": False}
    f.write_text(good + good)
    with pytest.raises(InputError, match="recorded twice"):
        ResultLog(f)


def test_watchdog_markers(tmp_path):
    """A non-empty marker (the watchdog's traceback) becomes a hung record; an empty one of a dead process is removed."""  # noqa: E501
    dead = subprocess.Popen([PY, "-c", "pass"])
    dead.wait()
    (tmp_path / f"{dead.pid}.s~p_000~PRM~2.hang").write_text('Thread 0x1:\n  File "x.py", line 3 in f\n')
    (tmp_path / f"{dead.pid}.s~p_000~PRM~3.hang").write_text("")
    (tmp_path / f"{os.getpid()}.s~p_000~PRM~4.hang").write_text("")  # still running: left alone
    recs, stale = collect_hangs(tmp_path, 1.0, 5.0)
    assert stale == 1 and len(recs) == 1
    r = recs[0]
    assert r["key"] == "s/p_000/PRM/2" and r["status"] == "error" and r["hung"] and "x.py" in r["message"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{os.getpid()}.s~p_000~PRM~4.hang"]


def test_bad_input(tmp_path, capsys):
    base = [
        "bench",
        "planning",
        "--suite",
        "table_pick",
        "--problems",
        "1",
        "--runs",
        "1",
        "--out",
        str(tmp_path / "x"),
    ]
    for extra, msg in (
        (["--planners", "RRTfoo"], "unknown planner"),
        (["--timeout", "-1"], "--timeout"),
        (["--runs", "0"], "--runs"),
        (["--timing", "spline"], "--timing"),
        (["--suite", "kitchen"], "unknown suite"),
        (["--planners", "PRM,prm"], "twice"),
    ):
        assert main(base + extra) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert msg in err[-1] and err[-1].startswith("kejia-arm bench: error:")
    out = tmp_path / "y"
    cfg = BenchConfig(
        suites=["table_pick"],
        planners=["RRTConnect"],
        timeout=0.3,
        runs=1,
        problems=1,
        timing=[],
        executor="serial",
        out=out,
        quiet=True,
    )
    run_benchmark(cfg)
    with pytest.raises(InputError, match="--resume"):
        run_benchmark(cfg)
    cfg.resume, cfg.runs = True, 2
    with pytest.raises(InputError, match="was written for"):
        run_benchmark(cfg)


def test_json_output(tmp_path, capsys):
    argv = [
        "bench",
        "planning",
        "--suite",
        "clutter",
        "--problems",
        "1",
        "--planners",
        "RRTConnect",
        "--runs",
        "1",
        "--timeout",
        "1",
        "--timing",
        "none",
        "--executor",
        "serial",
        "--out",
        str(tmp_path / "j"),
        "--quiet",
        "--json",
    ]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    rows = data["benchmarks"]["planning"]["per_suite_planner"]
    assert data["ok"] is True and rows[0]["suite"] == "clutter" and rows[0]["runs"] == 1


def _small_cfg(out: Path, **kw) -> BenchConfig:
    d = dict(suites=["table_pick"], planners=["RRTConnect"], timeout=0.3, runs=1, problems=1, timing=[],
             executor="serial", out=out, quiet=True)
    d.update(kw)
    return BenchConfig(**d)


def test_resume_needs_the_exact_configuration(tmp_path):
    """--timing none ([]) and the default (all three methods) are different runs (issue 16)."""
    out = tmp_path / "r"
    run_benchmark(_small_cfg(out))
    before = (out / "run.json").read_text()
    with pytest.raises(InputError, match=r"timing differ: timing \[\] there, \['434', 'toppra', 'ruckig'\] here"):
        run_benchmark(_small_cfg(out, timing=None, resume=True))
    assert (out / "run.json").read_text() == before  # a refused resume adds no session
    assert not (out / ".lock").exists()


def test_a_second_run_on_the_same_out_is_refused_while_the_first_holds_it(tmp_path, capsys):
    from kejia_arm.bench.benchmark_runner import _lock_out, _unlock_out

    out = tmp_path / "busy"
    out.mkdir()
    held = _lock_out(out)  # what a running bench planning holds
    try:
        argv = ["bench", "planning", "--suite", "table_pick", "--problems", "1", "--planners", "RRTConnect",
                "--runs", "1", "--timing", "none", "--executor", "serial", "--out", str(out), "--quiet"]
        assert main(argv) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"pid {os.getpid()}" in err[0] and "another bench planning run" in err[0]
        assert sorted(p.name for p in out.iterdir()) == [".lock"]  # no run.json, no results
    finally:
        _unlock_out(held, out, created=False)
    assert list(out.iterdir()) == []


def test_a_refused_run_leaves_no_run_json(tmp_path, monkeypatch):
    out = tmp_path / "stray"
    out.mkdir()
    (out / "results.jsonl").write_text(json.dumps({"key": "another-suite/p0/PRM/0"}) + "\n")
    with pytest.raises(InputError, match="is missing, so the configuration"):
        run_benchmark(_small_cfg(out, resume=True))
    (out / "run.json").write_text(json.dumps({"config": _small_cfg(out).identity(), "sessions": []}))
    with pytest.raises(InputError, match="outside this configuration"):
        run_benchmark(_small_cfg(out, resume=True))
    assert json.loads((out / "run.json").read_text())["sessions"] == []  # no session was added
    from kejia_arm.bench import benchmark_runner

    def refuse(cfg):
        raise InputError("no tasks for this configuration")

    monkeypatch.setattr(benchmark_runner, "make_tasks", refuse)  # a refusal after the folder was made
    fresh = tmp_path / "new"
    with pytest.raises(InputError, match="no tasks"):
        run_benchmark(_small_cfg(fresh))
    assert not fresh.exists()  # the folder this run created is gone, lock file and all


def test_seeded_runs_repeat_whichever_worker_runs_them(tmp_path):
    """With --seed every run has a seed of its own (from the seed and its key) and runs in a process forked for
    it: the same records (status, path digest, iterations, collision checks) from a pool of two workers as
    from the serial executor, the tasks in whatever order the workers take them; runs 0 and 1 of a problem are
    seeded differently. Each invocation is a fresh process (a process that planned before cannot seed OMPL)."""
    keys = ("status", "solved", "path_sha1", "iterations", "collision_checks", "raw_states", "attempts", "seed")
    outs = {}
    for name, ex in (("pool", ["--executor", "process", "--workers", "2"]), ("serial", ["--executor", "serial"])):
        out = tmp_path / name
        argv = [PY, "-m", "kejia_arm.cli", "bench", "planning", "--suite", "cage,clutter", "--problems", "3",
                "--planners", "RRTConnect,RRTstar", "--runs", "2", "--timeout", "20", "--timing", "none",
                "--seed", "11", "--quiet", "--out", str(out), *ex]
        done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        outs[name] = {r["key"]: r for r in _records(out)}
    pool, serial = outs["pool"], outs["serial"]
    assert pool.keys() == serial.keys() and len(pool) == 2 * 3 * 2 * 2
    planned = [k for k, r in pool.items() if r["planned"]]
    assert len(planned) >= 8
    for k in pool:
        assert not pool[k].get("time_limit_hit")  # the safety net never fired: nothing left to the clock
        assert {f: pool[k].get(f) for f in keys} == {f: serial[k].get(f) for f in keys}, k
    # a problem's two runs are two different seeds, and (here) two different searches
    pairs = [(pool[k], pool[k[:-1] + "1"]) for k in planned if k.endswith("/0")]
    assert all(a["seed"] != b["seed"] for a, b in pairs)
    assert any(a["collision_checks"] != b["collision_checks"] for a, b in pairs)

"""The generated tables of README.md and docs/: they are what the committed results files give."""

from __future__ import annotations

import json
import re
import shutil
from collections import Counter
from pathlib import Path

import pytest

from kejia_arm.bench import report
from kejia_arm.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_every_generated_region_matches_the_results_files():
    stale = report.stale_regions(ROOT)
    assert not stale, f"run python -m kejia_arm.bench.report --write: {stale}"


def test_documents_have_the_expected_regions():
    text = {p.name: p.read_text() for p in report.documents(ROOT)}
    names = {n for t in text.values() for _, n, _, _ in report.REGION.findall(t)}
    assert {"headline", "planning_suites", "planning_suites_totals"} <= names
    assert "<!-- generated: headline -->" in text["README.md"]


def _table_rows(text: str, region: str) -> list[list[str]]:
    m = re.search(rf"<!-- generated: {region} -->\n(.*?)<!-- end generated -->", text, re.DOTALL)
    assert m, region
    rows = [ln for ln in m.group(1).splitlines() if ln.startswith("| ") and not ln.startswith("| suite")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in rows]


def test_planning_table_counts_are_the_records():
    """solved / planned and known-infeasible runs per (suite, planner), recounted from results.jsonl."""
    lines = (ROOT / report.SUITES_DIR / "results.jsonl").read_text().splitlines()
    recs = [json.loads(x) for x in lines if x.strip()]
    planned = Counter((r["suite"], r["planner"]) for r in recs if r["planned"])
    solved = Counter((r["suite"], r["planner"]) for r in recs if r["planned"] and r["solved"])
    infeasible = Counter((r["suite"], r["planner"]) for r in recs if r["status"] == "goal_invalid")
    rows = _table_rows((ROOT / "docs" / "benchmarks.md").read_text(), "planning_suites")
    assert len(rows) == len(planned | infeasible) == 24
    for suite, planner, solved_planned, known_infeasible, *_ in rows:
        assert solved_planned == f"{solved[suite, planner]} / {planned[suite, planner]}"
        assert int(known_infeasible) == infeasible[suite, planner]


def _copy_checkout(tmp_path: Path) -> Path:
    for name in ("README.md", "docs"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / name)
    shutil.copytree(ROOT / "benchmarks", tmp_path / "benchmarks")
    return tmp_path


def test_an_edited_figure_is_found_and_rewritten(tmp_path):
    root = _copy_checkout(tmp_path)
    page = root / "docs" / "benchmarks.md"
    good = page.read_text()
    # the solved / planned count of one row of the committed run, whatever its numbers
    bad = re.sub(r"(\| bookshelf \| RRTConnect \| \d+ / )(\d+)( \|)", lambda m: f"{m[1]}{int(m[2]) + 7}{m[3]}", good)
    assert bad != good
    page.write_text(bad)
    assert report.stale_regions(root) == ["docs/benchmarks.md: planning_suites"]
    assert report.main(["--root", str(root)]) == 1
    assert report.main(["--root", str(root), "--write"]) == 0
    assert page.read_text() == good and report.stale_regions(root) == []


def test_unknown_region_is_an_error(tmp_path):
    root = _copy_checkout(tmp_path)
    (root / "docs" / "extra.md").write_text("<!-- generated: no_such_table -->\nx\n<!-- end generated -->\n")
    with pytest.raises(KeyError, match="no_such_table"):
        report.stale_regions(root)


def test_bench_save_writes_a_results_file_the_headline_renders(tmp_path, capsys):
    out = tmp_path / "benchmarks" / "results" / "model"
    rc = main(["bench", "model", "--n", "2000", "--runs", "1", "--peer-n", "5", "--no-peers", "--save", str(out)])
    assert rc == 0
    capsys.readouterr()
    rec = json.loads((out / "bench_model.json").read_text())
    assert rec["command"] == "kejia-arm bench model --n 2000 --runs 1 --peer-n 5 --no-peers"
    assert rec["area"] == "model" and rec["ok"] is True and re.match(r"\d{4}-\d\d-\d\dT", rec["date"])
    assert len(rec["machine"]["load_average_1_5_15min"]) == 3 and len(rec["load_average_end_1_5_15min"]) == 3
    assert rec["data"]["n_batch"] == 2000 and rec["data"]["ik_single_us"] > 0
    text = report.render_headline(tmp_path)
    assert f"`{rec['command']}`" in text
    ik = next(ln for ln in text.splitlines() if ln.startswith("| model | one closed-form IK call"))
    assert report._g(rec["data"]["ik_single_us"], 2) in ik
    assert "`bench trajectory`" in text  # no results file there: named as not measured


def test_hil_table_renders_every_kind_of_row(tmp_path):
    """A bench hil record with a sustained, a not sustained, a failed and a refused rate: each row
    shows its own figures (the HIL results file is written by another area's runs)."""
    sustained = {
        "rate_hz": 50.0, "bus_load": 0.135, "cycles": 3005, "missed_deadlines": 0, "sync_jitter_mean_ms": 0.083,
        "sync_jitter_p99_ms": 1.09, "sync_jitter_max_ms": 2.77, "wakeup_jitter_p99_ms": 0.41,
        "master_cpu_ms_per_cycle": 1.42, "drives_cpu_ms_per_sync": 1.35, "sustained": True, "fault": None,
    }
    lost = dict(sustained, rate_hz=100.0, bus_load=0.261, cycles=5206, missed_deadlines=90, sustained=False,
                fault="SafetyFault: drive 7: heartbeat lost")
    data = {
        "duration_s": 60.0,
        "rows": [sustained, lost, {"rate_hz": 125.0, "bus_load": 0.324, "error": "PDO timeout"},
                 {"rate_hz": 500.0, "refused": "bus load 128 % > 70 %"}],
        "sustained_rate_hz": 50.0,
        "load_processes": 1,
    }
    rec = {"area": "hil", "command": "kejia-arm bench hil --duration 60", "date": "2026-12-20T12:00:00+0000",
           "machine": {"cpus": 2, "cpu_model": "X", "python": "3.11.7", "load_average_1_5_15min": [3.4, 3.0, 2.0]},
           "load_average_end_1_5_15min": [3.6, 3.1, 2.1], "data": data}
    d = tmp_path / "benchmarks" / "results" / "hil"
    d.mkdir(parents=True)
    (d / "bench_hil.json").write_text(json.dumps(rec))
    table = report.render_hil_rates(tmp_path).splitlines()
    row = {ln.split("|")[1].strip(): ln for ln in table if ln.startswith("| ") and "Hz" in ln.split("|")[1]}
    assert set(row) == {"50 Hz", "100 Hz", "125 Hz", "500 Hz"}
    assert "| 3005 | 0 |" in row["50 Hz"] and "0.0830 / 1.09 / 2.77" in row["50 Hz"] and "sustained" in row["50 Hz"]
    assert "| 0.410 |" in row["50 Hz"] and "1.42 / 1.35" in row["50 Hz"]
    assert "| 5206 | 90 |" in row["100 Hz"] and "not sustained: SafetyFault: drive 7" in row["100 Hz"]
    assert "error: PDO timeout" in row["125 Hz"] and "refused: bus load 128 %" in row["500 Hz"]
    assert "`kejia-arm bench hil --duration 60`" in table[-1] and "3.4 → 3.6" in table[-1]
    assert "1 CPU-bound process(es) started by the benchmark" in table[-1]
    head = report.render_headline(tmp_path)
    assert (
        "| hil | highest cycle rate with no missed deadline over 60 s | 50 Hz "
        "(SYNC period on the bus: deviation p99 1.09 ms" in head
    )


def test_hil_cost_table_puts_real_time_beside_both_lockstep_runs(tmp_path):
    """The lock-step cost table: each rate's real-time CPU, then lock-step back to back and paced, and the ratio
    of the two computed from the record (2.0 / 1.0 = 2.00); rows without the measurement say why."""
    cost = {"seconds": 10.0, "back_to_back": {"master_cpu_ms_per_cycle": 1.0, "drives_cpu_ms_per_sync": 0.8},
            "paced": {"master_cpu_ms_per_cycle": 2.0, "drives_cpu_ms_per_sync": 1.2}}
    rows = [
        {"rate_hz": 100.0, "master_cpu_ms_per_cycle": 1.9, "drives_cpu_ms_per_sync": 1.4, "missed_deadlines": 3,
         "lockstep_cost": cost},
        {"rate_hz": 250.0, "master_cpu_ms_per_cycle": 1.5, "drives_cpu_ms_per_sync": 1.0, "missed_deadlines": 0,
         "lockstep_cost": {"error": "lock-step paced at 250 Hz: drive 3 lost"}},
        {"rate_hz": 500.0, "refused": "bus load 128 % > 70 %"},
    ]
    rec = {"area": "hil", "command": "kejia-arm bench hil --lockstep-cost", "date": "2026-12-21T12:00:00+0000",
           "machine": {"cpus": 2, "cpu_model": "X", "python": "3.11.7", "load_average_1_5_15min": [0.4, 0.3, 0.2]},
           "load_average_end_1_5_15min": [0.9, 0.5, 0.3], "data": {"rows": rows}}
    assert "no results file" in report.render_hil_cost(tmp_path)
    d = tmp_path / "benchmarks" / "results" / "hil" / "cost"
    d.mkdir(parents=True)
    (d / "bench_hil.json").write_text(json.dumps(rec))
    table = report.render_hil_cost(tmp_path).splitlines()
    row = {ln.split("|")[1].strip(): ln for ln in table if ln.startswith("| ") and "Hz" in ln.split("|")[1]}
    assert row["100 Hz"] == "| 100 Hz | 1.90 / 1.40 | 3 | 1.00 / 0.800 | 2.00 / 1.20 | 2.00 / 1.50 |"
    assert "| 1.50 / 1.00 | 0 |" in row["250 Hz"] and "drive 3 lost" in row["250 Hz"]
    assert "refused: bus load" not in row["500 Hz"] and "bus load 128 %" in row["500 Hz"]
    assert "`kejia-arm bench hil --lockstep-cost`" in table[-1] and "0.4 → 0.9" in table[-1]


def test_a_results_file_without_a_needed_figure_renders_a_row_saying_so(tmp_path):
    root = _copy_checkout(tmp_path)
    p = root / "benchmarks" / "results" / "model" / "bench_model.json"
    rec = json.loads(p.read_text())
    del rec["data"]["ik_single_us"]
    p.write_text(json.dumps(rec))
    row = next(ln for ln in report.render_headline(root).splitlines() if ln.startswith("| model |"))
    assert "lacks 'ik_single_us'" in row and rec["command"] in row


def test_task_table_counts_are_the_committed_runs():
    """bench task's table per scene: placed / objects, skipped / failed and the reasons, recounted from the
    per-object statuses of every run in the committed results file."""
    rec = json.loads((ROOT / "benchmarks" / "results" / "task" / "bench_task.json").read_text())
    rows = {r[0]: r for r in _table_rows((ROOT / "docs" / "task.md").read_text(), "task_objects")}
    total = placed_all = 0
    for name, rd in rec["data"]["by_scene"].items():
        objs = [o for run in rd["runs"] for o in run["objects"]]
        placed = sum(o["status"] == "placed" for o in objs)
        skipped = sum(o["status"] == "skipped" for o in objs)
        failed = sum(o["status"] == "failed" for o in objs)
        assert placed + skipped + failed == len(objs)
        row = rows[name]
        assert row[1] == f"{len(rd['runs'])} ({len(rd['not_generated'])})"
        assert row[2].startswith(f"{placed} / {len(objs)} (")
        assert row[3] == f"{skipped} / {failed}"
        by_reason = Counter(o["status"] for o in objs if o["status"] != "placed")
        listed = Counter()
        for part in row[7].split("; "):
            if part != "–":
                key, n = part.rsplit(" × ", 1)
                listed[key.split(":")[0]] += int(n)
        assert listed == by_reason
        total, placed_all = total + len(objs), placed_all + placed
    assert rows["all"][2].startswith(f"**{placed_all} / {total} (")


def test_save_default_is_the_checkout_from_any_folder(tmp_path, monkeypatch, capsys):
    """``--save`` without DIR writes where the report generator reads, the checkout's benchmarks/results/,
    whatever the working folder; an installed copy (no checkout) is refused before the benchmark runs."""
    from kejia_arm.bench import results

    monkeypatch.chdir(tmp_path)
    assert results.result_path("pick") == ROOT / "benchmarks" / "results" / "pick" / "bench_pick.json"
    assert results.result_path("pick", tmp_path / "mine") == tmp_path / "mine" / "bench_pick.json"
    assert report.main([]) == 0  # from tmp_path, the checkout's regions are found (and are up to date)
    assert "up to date" in capsys.readouterr().out

    monkeypatch.setattr(results, "checkout_root", lambda: None)
    ran = []
    monkeypatch.setattr("kejia_arm.bench.model.run", lambda args: ran.append(args))
    assert main(["bench", "model", "--n", "10", "--runs", "1", "--save"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--save DIR" in err[0] and not ran, err
    assert not (tmp_path / "benchmarks").exists()

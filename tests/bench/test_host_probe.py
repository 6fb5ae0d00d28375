"""The host baseline of ``bench hil`` (``kejia_arm/bench/host_probe.py``): its accounting on synthetic
series with known gaps and deadlines, the steal parsing, its text, the options and its place in the
report. Nothing here depends on the scheduler, except one short real run whose checks are structural
(fields there, finite, non-negative), never a bound on timing."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from kejia_arm.bench import hil as bench_hil
from kejia_arm.bench import host_probe as hp
from kejia_arm.bench import report
from kejia_arm.cli import main
from tests.conftest import sized

MS = 1_000_000

# ------------------------------------------------------------------ wake-up gaps
#: injected gaps on and around each threshold (1 ms, 2 ms, the 250 Hz window 3.2 ms), and far beyond
EDGES = [MS, MS + 1, 2 * MS, 2 * MS + 1, 3_200_000, 3_200_001, 20 * MS]


def test_gap_counts_are_exact_on_random_series_with_injected_gaps(rng):
    for _ in range(sized(20000, 3000)):
        n = int(rng.integers(2, 200))
        sleep_ns = int(rng.integers(100_000, 600_000))
        window_ns = int(rng.choice([3_200_000, 4 * MS, 16 * MS]))
        # ordinary wake-ups: up to exactly 1 ms late, which counts as no gap
        extra = [int(x) for x in rng.integers(0, MS + 1, size=n - 1)]
        extra[int(rng.integers(0, n - 1))] = MS  # the boundary itself, in every series
        for i in rng.choice(n - 1, size=int(rng.integers(0, min(n - 1, 8) + 1)), replace=False):
            extra[int(i)] = int(rng.choice(EDGES)) if rng.random() < 0.5 else int(rng.integers(MS, 30 * MS))
        wakes = [int(rng.integers(0, 10**12))]
        for e in extra:
            wakes.append(wakes[-1] + sleep_ns + e)
        s = hp.gap_stats(wakes, sleep_ns, window_ns)
        assert s["wakeups"] == n
        assert s["gaps_over_1ms"] == sum(e > MS for e in extra)
        assert s["gaps_over_2ms"] == sum(e > 2 * MS for e in extra)
        assert s["gaps_over_window"] == sum(e > window_ns for e in extra)
        assert s["max_gap_ms"] == max(extra) / 1e6


def test_gap_stats_of_too_few_wakeups_and_merged_cpus():
    assert hp.gap_stats([], 300_000, 3_200_000) == dict(
        wakeups=0, gaps_over_1ms=0, gaps_over_2ms=0, gaps_over_window=0, max_gap_ms=0.0
    )
    assert hp.gap_stats([5], 300_000, 3_200_000)["wakeups"] == 1
    a = hp.gap_stats([0, 300_000 + 5 * MS, 600_000 + 5 * MS + 1_500_000], 300_000, 3_200_000)
    b = hp.gap_stats([0, 300_000 + 2_500_000], 300_000, 3_200_000)
    assert (a["gaps_over_1ms"], a["gaps_over_2ms"], a["gaps_over_window"]) == (2, 1, 1)
    m = hp.merge_gap_stats([a, b])
    assert m == dict(wakeups=5, gaps_over_1ms=3, gaps_over_2ms=2, gaps_over_window=1, max_gap_ms=5.0)
    assert hp.merge_gap_stats([])["max_gap_ms"] == 0.0


# ------------------------------------------------------------------ round-trip deadlines
def test_roundtrip_misses_are_exact_on_random_cycles(rng):
    for _ in range(sized(5000, 1000)):
        period = int(rng.choice([4 * MS, 5 * MS, 8 * MS, 20 * MS]))
        window = 0.8 * period
        n = int(rng.integers(1, 120))
        due = [10**9 + k * period for k in range(n)]
        starts, sent, got = [], [], []
        want_missed = want_late_start = want_late_answer = want_none = 0
        rtts = []
        for d in due:
            kind = rng.random()
            # how late the cycle started: within a period (on time; exactly a period still is) or beyond
            lag = int(rng.choice([0, period, period + 1])) if kind < 0.1 else int(rng.integers(0, period + 1))
            if 0.1 <= kind < 0.2:
                lag = int(rng.integers(period + 1, 4 * period))
            late = lag > period
            s = d + lag
            w = s + int(rng.integers(1_000, 200_000))  # the write's return
            r = rng.random()
            if r < 0.1:
                a = None
            elif r < 0.25:
                a = w + int(rng.integers(int(window) + 1, 3 * period))
            elif r < 0.3:
                a = w + int(window)  # exactly on the deadline: in time
            else:
                a = w + int(rng.integers(0, int(window) + 1))
            starts.append(s)
            sent.append(w)
            got.append(a)
            bad = a is None or a - w > window
            want_missed += late or bad
            want_late_start += late
            want_late_answer += a is not None and a - w > window
            want_none += a is None
            if a is not None:
                rtts.append(a - w)
        st = hp.roundtrip_stats(due, starts, sent, got, period)
        assert st["cycles"] == n
        assert st["missed_deadlines"] == want_missed
        assert st["late_starts"] == want_late_start
        assert st["late_answers"] == want_late_answer
        assert st["unanswered"] == want_none
        if rtts:
            assert st["max_rtt_ms"] == max(rtts) / 1e6
            assert min(rtts) / 1e6 <= st["rtt_median_ms"] <= st["rtt_p99_ms"] <= st["max_rtt_ms"]
        else:
            assert st["max_rtt_ms"] is None and st["rtt_p99_ms"] is None


def test_slcan_lines_have_the_sizes_of_the_hil_frames():
    assert hp.sync_line(300) == b"t08012C\r"
    reply = hp.reply_lines(b"2C")
    lines = reply.split(b"\r")[:-1]
    assert len(lines) == hp.REPLY_FRAMES == 14 and hp.REPLY_BYTES == len(reply)
    assert all(len(ln) == 5 + 14 and ln[4:5] == b"7" and ln[5:7] == b"2C" for ln in lines)
    assert {ln[1:4] for ln in lines} == {b"%03X" % (b + n) for b in (0x180, 0x280) for n in range(1, 8)}


# ------------------------------------------------------------------ steal time
STAT = """cpu  {user} {nice} {system} {idle} {iowait} {irq} {softirq} {steal} {guest} {guest_nice}
cpu0 1 2 3 4 5 6 7 8 0 0
cpu1 1 2 3 4 5 6 7 8 0 0
intr 12345 0 0
ctxt 999
btime 1766300000
"""
COLS = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal", "guest", "guest_nice")


def test_steal_share_from_synthetic_proc_stat(rng):
    for _ in range(sized(10000, 2000)):
        before = {c: int(rng.integers(0, 10**9)) for c in COLS}
        delta = {c: int(rng.integers(0, 10**5)) for c in COLS}
        delta["idle"] += 1  # some time passed
        after = {c: before[c] + delta[c] for c in COLS}
        b, a = hp.cpu_ticks(STAT.format(**before)), hp.cpu_ticks(STAT.format(**after))
        assert b == (before["steal"], sum(before[c] for c in COLS[:8]))  # guest time is inside user / nice
        total = sum(delta[c] for c in COLS[:8])
        assert hp.steal_pct(b, a) == pytest.approx(100.0 * delta["steal"] / total, rel=1e-12)


def test_steal_without_a_usable_line_is_none():
    assert hp.cpu_ticks("cpu0 1 2 3 4 5 6 7 8\nintr 1\n") is None  # no aggregate line
    assert hp.cpu_ticks("cpu  1 2 3 4 5 6 7\n") is None  # a kernel without the steal column
    assert hp.cpu_ticks("cpu  1 2 x 4 5 6 7 8\n") is None
    assert hp.cpu_ticks("cpu  1 2 3 4 5 6 7 8\n") == (8, 36)
    assert hp.steal_pct(None, (1, 2)) is None and hp.steal_pct((1, 2), None) is None
    assert hp.steal_pct((5, 100), (5, 100)) is None  # no time between the two readings
    assert hp.steal_pct((5, 100), (7, 300)) == 1.0
    assert hp.read_cpu_ticks("/proc/kejia-arm-no-such-file") is None


# ------------------------------------------------------------------ the baseline in words
def _probe(**over: object) -> dict:
    per_cpu = [
        dict(cpu=0, wakeups=60000, gaps_over_1ms=5, gaps_over_2ms=3, gaps_over_window=2, max_gap_ms=5.31,
             pinned=True, sched_fifo=True, notes=[]),
        dict(cpu=1, wakeups=61000, gaps_over_1ms=4, gaps_over_2ms=2, gaps_over_window=2, max_gap_ms=4.02,
             pinned=True, sched_fifo=True, notes=[]),
    ]
    p = {
        "duration_s": 20.0, "priority": 50, "sleep_ms": 0.3, "window_ms": 3.2, "rate_hz": 250.0,
        "roundtrip": dict(cycles=5000, missed_deadlines=3, late_starts=0, late_answers=3, unanswered=0,
                          rtt_median_ms=0.18, rtt_p99_ms=0.91, max_rtt_ms=5.12, rate_hz=250.0, window_ms=3.2,
                          sched_fifo=True, echo_sched_fifo=True, notes=[]),
        "wakeup": dict(hp.merge_gap_stats(per_cpu), per_cpu=per_cpu),
        "host_steal_pct": 1.234, "notes": [], "wall_s": 20.4,
    }
    p.update(over)
    return p


def test_describe_names_the_figures():
    lines = hp.describe(_probe())
    assert len(lines) == 2
    assert lines[0].startswith("host baseline (no HIL work, 20 s): 250 Hz pty round trip missed 3 / 5000 deadlines")
    assert "max 5.12 ms" in lines[0] and "> 1 / 2 / 3.2 ms: 9 / 5 / 4 (max 5.31 ms)" in lines[0]
    assert "steal 1.23 % of CPU time" in lines[0] and "not" not in lines[0]
    assert "CPU 0: 5 / 3 / 2 (max 5.31 ms), CPU 1: 4 / 2 / 2 (max 4.02 ms)" in lines[1]


def test_describe_says_what_was_refused_or_failed():
    p = _probe(notes=["SCHED_FIFO refused (Operation not permitted); the loop runs under the normal scheduler"])
    p["roundtrip"]["sched_fifo"] = False
    p["wakeup"]["per_cpu"][1]["pinned"] = False
    lines = hp.describe(p)
    assert "(not both under SCHED_FIFO)" in lines[0] and "(not all pinned, FIFO)" in lines[0]
    assert "SCHED_FIFO refused" in lines[1]
    failed = hp.describe({"duration_s": 20.0, "error": "no echo"})
    assert failed == ["host baseline (no HIL work, 20 s): failed: no echo"]
    half = hp.describe(_probe(roundtrip={"error": "pty round trip: exit 1"}, host_steal_pct=None))
    assert "pty round trip failed: pty round trip: exit 1" in half[0] and "steal ? %" in half[0]
    assert hp.describe(None) == [] and hp.describe({}) == []
    assert hp.describe({"duration_s": 5})[0].startswith("host baseline (no HIL work, 5 s): steal ?")  # a sparse record


# ------------------------------------------------------------------ the options, the command's output
def _cli_run(monkeypatch, capsys, *argv: str) -> tuple[dict, list]:
    """``kejia-arm bench hil ARGV --json`` with the rates and the probe replaced by stand-ins."""
    probes: list = []

    def fake_probe(duration: float, rate_hz: float, link: str = "?") -> dict:
        probes.append((duration, rate_hz, link))
        return _probe(duration_s=duration, rate_hz=rate_hz, link=link)

    row = {"rate_hz": 250.0, "bus_load": 0.639, "cycles": 5000, "missed_deadlines": 0, "master_cpu_ms_per_cycle": 1.5,
           "drives_cpu_ms_per_sync": 1.0, "sustained": True, "fault": None, "host_steal_pct": 0.5}
    monkeypatch.setattr(hp, "run_probe", fake_probe)
    monkeypatch.setattr(bench_hil, "_run_rates", lambda args, rates: ([row], row))
    code = main(["bench", "hil", "--rates", "250", "--duration", "1", *argv, "--json"])
    out = capsys.readouterr().out
    assert code == 0, out
    return json.loads(out.strip().splitlines()[-1]), probes


def test_the_probe_runs_by_default_and_is_in_the_json(monkeypatch, capsys):
    res, probes = _cli_run(monkeypatch, capsys)
    assert probes == [(bench_hil.DEFAULT_PROBE_S, 250.0, "split")]
    data = res["benchmarks"]["hil"]
    assert data["host_probe"]["roundtrip"]["missed_deadlines"] == 3
    assert data["link"] == "split" and "--link" not in data["command"]
    assert data["rows"][0]["host_steal_pct"] == 0.5
    res, probes = _cli_run(monkeypatch, capsys, "--host-probe-duration", "2.5")
    assert probes == [(2.5, 250.0, "split")] and "--host-probe-duration 2.5" in res["benchmarks"]["hil"]["command"]


def test_the_link_choice_reaches_the_probe_and_the_record(monkeypatch, capsys):
    """``--link pty``: the probe's round trip takes the pty both ways too, and the record says which link ran."""
    res, probes = _cli_run(monkeypatch, capsys, "--link", "pty")
    data = res["benchmarks"]["hil"]
    assert probes == [(bench_hil.DEFAULT_PROBE_S, 250.0, "pty")]
    assert data["link"] == "pty" and "--link pty" in data["command"]
    assert "pty round trip missed" in hp.describe(data["host_probe"])[0]
    assert "socket/pty round trip missed" in hp.describe(_probe(link="split"))[0]


def test_an_unknown_link_is_refused():
    with pytest.raises(ValueError, match="link"):
        hp.run_probe(1.0, 250.0, link="usb")
    code = main(["bench", "hil", "--rates", "250", "--link", "usb"])
    assert code == 2


def test_no_host_probe_skips_it(monkeypatch, capsys):
    res, probes = _cli_run(monkeypatch, capsys, "--no-host-probe")
    data = res["benchmarks"]["hil"]
    assert probes == [] and data["host_probe"] is None and "--no-host-probe" in data["command"]


def test_the_text_output_has_the_baseline_and_the_steal(monkeypatch):
    monkeypatch.setattr(hp, "run_probe", lambda d, r, link: _probe())
    args = argparse.Namespace(duration=1.0, bitrate=1_000_000, load=0, link="split")
    row = {"rate_hz": 250.0, "bus_load": 0.639, "cycles": 5000, "missed_deadlines": 0,
           "master_cpu_ms_per_cycle": 1.5, "drives_cpu_ms_per_sync": 1.0, "sustained": True, "fault": None,
           "host_steal_pct": 0.5}
    out = bench_hil._report(args, [row], row, "cmd", {}, (0.1, 0, 0), (0.2, 0, 0), bench_hil._host_probe(1.0, 250.0))
    text = out.text.splitlines()
    assert text[1].startswith("host baseline (no HIL work, 20 s): 250 Hz pty round trip missed 3 / 5000")
    assert "(host steal 0.50 %)" in text[3]
    failing = bench_hil._report(args, [row], row, "cmd", {}, (0.1, 0, 0), (0.2, 0, 0), None)
    assert not any("host baseline" in ln for ln in failing.text.splitlines())


# ------------------------------------------------------------------ the docs' table
def _hil_record(tmp_path, data_extra: dict, rows_extra: dict) -> None:
    row = {
        "rate_hz": 250.0, "bus_load": 0.639, "cycles": 15025, "missed_deadlines": 98, "sync_jitter_mean_ms": 0.4,
        "sync_jitter_p99_ms": 2.8, "sync_jitter_max_ms": 19.7, "wakeup_jitter_p99_ms": 2.5,
        "master_cpu_ms_per_cycle": 1.81, "drives_cpu_ms_per_sync": 1.14, "sustained": False, "fault": None,
        **rows_extra,
    }
    data = {"duration_s": 60.0, "rows": [row, {"rate_hz": 500.0, "refused": "bus load 128 % > 70 %"}],
            "sustained_rate_hz": None, "load_processes": 0, **data_extra}
    rec = {"area": "hil", "command": "kejia-arm bench hil --rates 250,500", "date": "2026-12-21T12:00:00+0000",
           "machine": {"cpus": 2, "cpu_model": "X", "python": "3.11.7", "load_average_1_5_15min": [0.4, 0, 0]},
           "load_average_end_1_5_15min": [0.9, 0, 0], "data": data}
    d = tmp_path / "benchmarks" / "results" / "hil"
    d.mkdir(parents=True)
    (d / "bench_hil.json").write_text(json.dumps(rec))


def test_hil_table_with_the_baseline_and_steal(tmp_path):
    _hil_record(tmp_path, {"host_probe": _probe()}, {"host_steal_pct": 1.5})
    lines = report.render_hil_rates(tmp_path).splitlines()
    assert lines[0].endswith("| host steal | result |") and lines[1].count("---") == 9
    row = next(ln for ln in lines if ln.startswith("| 250 Hz"))
    assert row.endswith("| 1.50 % | not sustained |") and row.count("|") == 10
    assert next(ln for ln in lines if ln.startswith("| 500 Hz")).endswith("| – | refused: bus load 128 % > 70 % |")
    base = [ln for ln in lines if "host baseline" in ln]
    assert len(base) == 1 and "missed 3 / 5000 deadlines" in base[0]
    assert any(ln.startswith("per CPU, gaps > 1 / 2 / 3.2 ms: CPU 0") for ln in lines)
    assert lines[-1].startswith("`kejia-arm bench hil --rates 250,500`")


def test_hil_table_of_an_older_record_is_as_before(tmp_path):
    """A record written before the baseline existed: no steal column, no baseline line."""
    _hil_record(tmp_path, {}, {})
    lines = report.render_hil_rates(tmp_path).splitlines()
    assert "steal" not in "\n".join(lines) and "baseline" not in "\n".join(lines)
    assert lines[0].endswith("| CPU per cycle, master / drives (ms) | result |") and lines[1].count("---") == 8


# ------------------------------------------------------------------ one short real run (structure only)
@pytest.mark.parametrize("link", ["split", "pty"])
def test_a_short_real_probe_reports_every_field(link):
    p = hp.run_probe(0.5, 250.0, link=link)
    rt, wk = p["roundtrip"], p["wakeup"]
    assert p["link"] == rt["link"] == link
    assert "error" not in rt and "error" not in wk, p
    assert rt["cycles"] == 125 and 0 <= rt["missed_deadlines"] <= rt["cycles"]
    for k in ("late_starts", "late_answers", "unanswered"):
        assert 0 <= rt[k] <= rt["cycles"]
    for v in (rt["rtt_median_ms"], rt["rtt_p99_ms"], rt["max_rtt_ms"], wk["max_gap_ms"], p["wall_s"]):
        assert v is None or (math.isfinite(v) and v >= 0)
    assert len(wk["per_cpu"]) >= 1 and all(c["wakeups"] > 0 for c in wk["per_cpu"])
    assert wk["gaps_over_window"] <= wk["gaps_over_2ms"] <= wk["gaps_over_1ms"] <= wk["wakeups"]  # 3.2 > 2 > 1 ms
    assert p["host_steal_pct"] is None or (math.isfinite(p["host_steal_pct"]) and p["host_steal_pct"] >= 0)
    assert isinstance(p["notes"], list) and isinstance(rt["sched_fifo"], bool)
    what = "socket/pty" if link == "split" else "pty"
    assert hp.describe(p)[0].startswith(f"host baseline (no HIL work, 0.5 s): 250 Hz {what} round trip missed")
    assert np.isfinite(p["window_ms"]) and p["window_ms"] == pytest.approx(3.2)


def test_the_rate_is_held_against_a_probe_of_its_own_length_only():
    """The row of the probe's rate says whether the HIL missed no more than the probe, where the probe ran as long;
    a probe of another length, another rate or one that failed gives no verdict."""
    args = argparse.Namespace(duration=20.0, bitrate=1_000_000, load=0, link="split")

    def row(missed: int, rate: float = 250.0) -> dict:
        return {"rate_hz": rate, "bus_load": 0.5, "cycles": 5000, "missed_deadlines": missed,
                "master_cpu_ms_per_cycle": 1.0, "drives_cpu_ms_per_sync": 1.0, "sustained": missed == 0,
                "fault": None}

    for hil, probe_missed, held in ((0, 0, True), (3, 3, True), (2, 3, True), (4, 3, False), (1, 0, False)):
        p = _probe()
        p["roundtrip"]["missed_deadlines"] = probe_missed
        rows = [row(hil, 100.0), row(hil)]
        out = bench_hil._report(args, rows, None, "cmd", {}, (0, 0, 0), (0, 0, 0), p)
        c = out.data["rows"][1]["probe_comparison"]
        assert (c["hil_missed"], c["probe_missed"], c["hil_not_above_probe"]) == (hil, probe_missed, held)
        assert "probe_comparison" not in out.data["rows"][0]  # 100 Hz: not the probe's rate
        assert ("no more than the probe" if held else "MORE than the probe") in out.text
    for p in (_probe(duration_s=60.0), _probe(roundtrip={"error": "x"}), None):
        rows = [row(0)]
        out = bench_hil._report(args, rows, None, "cmd", {}, (0, 0, 0), (0, 0, 0), p)
        assert "probe_comparison" not in out.data["rows"][0] and "against the host probe" not in out.text

"""The ``kejia-arm`` dispatcher and its helpers (``kejia_arm/cli.py``, ``kejia_arm/cli_util.py``):
one-line errors and exit codes, JSON on failure, closed pipes, and output paths refused before
any work. Each case is what a user typed; the slow commands are run as processes with a time
limit, so a regression (a refusal that no longer happens) fails in seconds instead of running
the work it should have refused."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from kejia_arm.cli import main
from kejia_arm.cli_util import check_output_dir, check_output_path
from kejia_arm.errors import InputError
from kejia_arm.plotting import save_figure

UNWRITABLE = "/proc/kejia-arm-test"  # /proc takes no new files, even for root


def _cli(*argv: str, timeout: float = 60.0, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "kejia_arm.cli", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        input=stdin,
    )


def _one_line_error(err: str, *needles: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and lines[-1].startswith("kejia-arm "), err
    assert "Traceback" not in err and "internal error" not in err, err
    for n in needles:
        assert n in lines[-1], (n, err)


# ---------------------------------------------------------------- the dispatcher
def test_closed_pipe_ends_quietly() -> None:
    """``kejia-arm fk ... --json | head -c 0``: the reader is gone before the answer is written."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "kejia_arm.cli", "fk", "0", "1", "-2", "3", "1.5", "0", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # type: ignore[union-attr]
    err = proc.stderr.read().decode()  # type: ignore[union-attr]
    rc = proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert rc == 1


def test_failure_json_carries_the_reason(capsys) -> None:
    """A command that fails with a result (not an exception) still says why in its JSON."""
    rc = main(["ik", "--X_BT", json.dumps([[1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "--json"])
    out, err = capsys.readouterr()
    d = json.loads(out.strip().splitlines()[-1])
    assert rc == 1 and d["ok"] is False and d["status"] == "unreachable"
    assert d["error"].startswith("unreachable") and d["error"] in err


def test_usage_error_with_json_answers_in_json(capsys) -> None:
    rc = main(["fk", "--json", "--no-such-option"])
    out, err = capsys.readouterr()
    assert rc == 2
    d = json.loads(out.strip().splitlines()[-1])
    assert d == {"ok": False, "command": "fk", "error": "unrecognized arguments: --no-such-option"}
    assert "unrecognized arguments" in err


def test_file_the_user_named_is_a_one_line_error_not_an_internal_one(capsys) -> None:
    """An OSError about a named file (here from the planning-suite runner's --out) exits 1 with its path."""
    rc = main(
        ["bench", "planning", "--suite", "table_pick", "--problems", "1", "--planners", "RRTConnect", "--runs", "1"]
        + ["--timing", "none", "--out", UNWRITABLE + "/suite"]
    )
    assert rc == 1
    _one_line_error(capsys.readouterr().err, UNWRITABLE)


# ---------------------------------------------------------------- output paths
def test_check_output_path_and_dir(tmp_path: Path) -> None:
    f = tmp_path / "a_file"
    f.write_text("x")
    with pytest.raises(InputError, match="does not exist"):  # a missing folder is not created silently
        check_output_path(tmp_path / "new" / "deeper" / "p.png", "--plot", plot=True)
    p = check_output_path(tmp_path / "new" / "deeper" / "p.png", "--plot", plot=True, create_folder=True)
    assert p.name == "p.png"
    assert not (tmp_path / "new").exists()  # nothing is created by the check
    with pytest.raises(InputError, match="already exists"):
        check_output_path(f, "--out")
    assert check_output_path(f, "--out", force=True) == f
    with pytest.raises(InputError, match="is an input of this run"):
        check_output_path(f, "--out", force=True, inputs=[str(f)])
    assert check_output_path(tmp_path / "p.svg", "--plot", plot=True).suffix == ".svg"
    assert check_output_dir(tmp_path / "plots" / "run1", "--plot-dir").name == "run1"
    bad = [
        (lambda: check_output_path(tmp_path / "p.txt", "--plot", plot=True), "cannot write a plot as '.txt'"),
        (lambda: check_output_path(tmp_path / "p", "--plot", plot=True), "without a suffix"),
        (lambda: check_output_path(tmp_path, "--plot", plot=True), "is a folder"),
        (lambda: check_output_path(f / "p.png", "--plot", plot=True), "is not a folder"),
        (lambda: check_output_path(UNWRITABLE + "/p.png", "--plot", plot=True), "does not exist"),
        (
            lambda: check_output_path(UNWRITABLE + "/p.png", "--plot", plot=True, create_folder=True),
            "cannot write into /proc",
        ),
        (lambda: check_output_path(tmp_path / "r.htm5", "--record", suffixes=(".html",)), "ending in .html"),
        (lambda: check_output_dir(f, "--plot-dir"), "is not a folder"),
        (lambda: check_output_dir("", "--plot-dir"), "empty folder name"),
    ]
    for call, match in bad:
        with pytest.raises(InputError, match=match):
            call()
    assert list(tmp_path.iterdir()) == [f]


def test_save_figure_refuses_with_an_input_error(tmp_path: Path) -> None:
    from kejia_arm.plotting import figure

    fig, _ = figure()
    with pytest.raises(InputError, match="cannot write the plot"):
        save_figure(fig, UNWRITABLE + "/p.png")
    fig, _ = figure()
    with pytest.raises(InputError, match="cannot write the plot"):
        save_figure(fig, tmp_path / "p.nosuchformat")
    fig, _ = figure()
    assert Path(save_figure(fig, tmp_path / "sub" / "p.png")).stat().st_size > 0


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["pick", "--plot-dir", "FILE"], "--plot-dir"),
        (["pick", "--record", UNWRITABLE + "/r.html"], "--record"),
        (["dynamics", "--compare-plot", "cmp.txt"], "'.txt'"),
        (
            ["trajectory", "--via", "0 90 -95 180 90 0;10 80 -100 175 95 5;40 60 -120 160 100 10;50 55 -125 150 100 15"]
            + ["--deg", "--plot", UNWRITABLE + "/t.png"],
            "--plot",
        ),
        (["plan", "--plot", "DIR"], "is a folder"),
        (
            ["cartesian", "--from", "10", "40", "-140", "170", "80", "5", "--deg", "--line", "0,0,-0.1"]
            + ["--plot", UNWRITABLE + "/c.png"],
            "--plot",
        ),
        (["workspace", "--plot", "w.txt"], "'.txt'"),
        (["errors", "calibrate", "--out", UNWRITABLE + "/cal.json"], "--out"),
        (["errors", "calibrate", "--write-measurements", UNWRITABLE + "/m.csv"], "--write-measurements"),
        (["errors", "montecarlo", "--plot", "DIR"], "is a folder"),
        (["hil", "--plot", UNWRITABLE + "/h.png"], "--plot"),
        (["hil", "--log-dir", UNWRITABLE + "/can"], "--log-dir"),
        (["bench", "model", "--plot", UNWRITABLE + "/b.png"], "--plot"),
    ],
)
def test_unwritable_outputs_are_refused_before_the_work(tmp_path: Path, argv: list[str], needle: str) -> None:
    (tmp_path / "FILE").write_text("")
    (tmp_path / "DIR").mkdir()
    argv = [str(tmp_path / a) if a in ("FILE", "DIR", "cmp.txt", "w.txt") else a for a in argv]
    r = _cli(*argv, "--json", timeout=30)  # the refused work (a pick, a workspace of 200,000) takes longer
    assert r.returncode == 1, r.stderr
    _one_line_error(r.stderr, needle)
    assert json.loads(r.stdout.strip().splitlines()[-1])["ok"] is False


# ---------------------------------------------------------------- values refused up front
@pytest.mark.parametrize(
    "argv, needle",
    [
        (["errors", "calibrate", "--simulate", "0"], "--simulate: 0 is outside [1, "),
        (["errors", "calibrate", "--holdout-poses", "0"], "--holdout-poses: 0 is outside"),
        (["hil", "--heartbeat-ms", "0"], "--heartbeat-ms"),
        (["hil", "--tolerance=-1"], "--tolerance"),
        (["hil", "--seed", "3"], "--seed applies to --pick"),
        (["hil", "--check", "--auto-recover"], "--auto-recover applies to the reference move, --pick and --task"),
        (["hil", "--compare-modes", "50", "--auto-recover"], "--auto-recover applies to the reference move, --pick"),
        (["pick", "--auto-recover"], "--auto-recover applies to driver: can"),
        (["drives", "--fault", "bus_error:ms=0"], "ms must be a time in (0, 10000] ms"),
        (["drives", "--fault", "heartbeat_stop:node=2,ms=-1"], "ms must be 0 (for good)"),
        (["hil", "--fault", "bogus"], "unknown fault 'bogus'"),
        (["hil", "--task", "--pick"], "--pick and --task: one run at a time"),
        (["hil", "--task", "--seed", "-1"], "--seed: -1 is outside"),
        (["hil", "--task", "--set", "task.clear.place=bin"], "has no bin"),
        (["hil", "--task", "--amplitude", "0", "0", "0", "0", "0", "0.1"], "--amplitude does not apply to --task"),
        (["drives", "--pick-scene", "--task-scene"], "one scene at a time"),
        (["drives", "--duration", "nan"], "--duration"),
        (["drives", "--finger", "0.5"], "--finger: 0.5 is outside [0, 0.04] m"),
        (["drives", "--bitrate", "0"], "not a classic CAN rate"),
        (["bench", "all", "--runs", "1"], "takes no options"),
        (["bench", "hil", "--load", "-1"], "--load: -1 is outside [0, 16]"),
        (["bench", "hil", "--duration", "0"], "--duration: 0 is outside"),
        (["bench", "hil", "--host-probe-duration", "0"], "--host-probe-duration: 0 is outside [0.1, 600] s"),
        (["bench", "hil", "--host-probe-duration", "nan"], "--host-probe-duration: nan is outside"),
        (["bench", "trajectory", "--repeats", "0"], "--repeats: 0 is outside"),
        (["bench", "trajectory", "--motions", "0"], "--motions: 0 is outside"),
        (["bench", "trajectory", "--grid", "1"], "--grid: 1 is outside"),
        (["workspace", "--samples", "1000", "--z-section", "5", "--plot", "OUT/w.png"], "outside the sampled"),
        (
            ["cartesian", "--from", "10", "40", "-140", "170", "80", "5", "--deg", "--line", "0,0,-0.1"]
            + ["--speed", "1e-5"],
            "would take 10000 s",
        ),
    ],
)
def test_bad_values_are_refused_with_one_line(tmp_path: Path, argv: list[str], needle: str) -> None:
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    r = _cli(*argv, timeout=45)  # old behaviour: ran (drives --duration nan: forever), then failed or not
    assert r.returncode in (1, 2), (r.stdout[-500:], r.stderr[-500:])  # 2: refused by the option's range
    _one_line_error(r.stderr, needle)
    assert not (tmp_path / "w.png").exists()


def test_bench_all_help_prints_help_and_runs_nothing() -> None:
    r = _cli("bench", "all", "--help", timeout=30)
    assert r.returncode == 0 and "usage: kejia-arm bench all" in r.stdout
    assert "== bench" not in r.stdout


def test_bench_planning_help_shows_the_suite_runner_options() -> None:
    """``bench planning --help`` lists the options of the per-scene benchmark and, after them,
    those of the problem-suite runner (before, they appeared only after ``--suite X --help``)."""
    r = _cli("bench", "planning", "--help", timeout=30)
    assert r.returncode == 0, r.stderr
    per_scene, _, suites = r.stdout.partition("With --suite")
    assert "--scenes" in per_scene and "--repeats" in per_scene
    for opt in ("--suite SUITE", "--planners", "--executor", "--workers", "--resume", "--out", "--watchdog"):
        assert opt in suites, (opt, r.stdout)
    r = _cli("bench", "planning", "--suite", "table_pick", "--help", timeout=30)
    assert r.returncode == 0 and "--executor" in r.stdout and "--scenes" not in r.stdout, r.stdout


@pytest.mark.parametrize(
    "argv",
    [
        ["workspace", "--samples", "2000", "--plot", "OUT/w.png"],
        ["errors", "montecarlo", "--configs", "5", "--samples", "5", "--plot", "OUT/m.png"],
        ["trajectory", "--via", "0,0,0,0,0,0;10,0,0,0,0,0;20,0,0,0,0,0;30,0,0,0,0,0", "--deg", "--plot", "OUT/t.png"],
    ],
)
def test_plot_without_matplotlib_is_a_one_line_error(tmp_path: Path, argv: list[str]) -> None:
    """matplotlib is the optional extra 'plot': without it, asking for a plot is a one-line input
    error (exit 1, as every ArmError) before any work, and nothing is written. (``sys.modules[name] = None`` makes
    ``import matplotlib`` raise ImportError, as on an installation without it.)"""
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    code = (
        "import sys; sys.modules['matplotlib'] = None; from kejia_arm.cli import main; "
        f"sys.exit(main({argv!r}))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, (r.returncode, r.stdout[-500:], r.stderr[-500:])
    _one_line_error(r.stderr, "matplotlib", "plot")
    assert list(tmp_path.iterdir()) == []


_LONG = "x" * 100_000


@pytest.mark.parametrize(
    "argv",
    [
        ["plan", "--object", _LONG],
        ["plan", "--scene", _LONG],
        ["plan", "--planner", _LONG],
        ["plan", "--time", _LONG],
        ["fk", "0", "0", "0", "0", "0", "0", "--model", _LONG],
        ["pick", "--set", _LONG],
        ["bench", _LONG],
    ],
    ids=["plan-object", "plan-scene", "plan-planner", "plan-time", "fk-model", "pick-set", "bench-area"],
)
def test_a_huge_name_is_not_echoed_whole(capsys, argv: list[str]) -> None:
    """A 100,000-character name in an error message is cut in the middle, its length said."""
    assert main([*argv, "--json"]) in (1, 2)
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and len(err[0]) < 600 and re.search(r"\(10000\d characters\)", err[0]), err[0][:600]
    answer = json.loads(cap.out.strip().splitlines()[-1])
    assert answer["ok"] is False and len(answer["error"]) < 600


def test_shown_cuts_the_middle_of_a_long_name() -> None:
    from kejia_arm.errors import NAME_LIMIT, shown

    assert shown("red_box") == "'red_box'"
    long = shown("a" * 500 + "b")
    assert len(long) < NAME_LIMIT + 30 and long.startswith("'aaa") and "b'" in long and "(501 characters)" in long


#: every command that takes --set, as a user would call it (each must refuse a bad --set before it runs)
SET_COMMANDS = [
    ["pick"],
    ["task"],
    ["hil"],
    ["hil", "--pick"],
    ["hil", "--task"],
    ["bench", "pick", "--runs", "1"],
    ["bench", "task", "--n", "1"],
    ["bench", "perception"],
    ["drives", "--duration", "0.5"],
    ["drives", "home"],
    ["drives", "snapshot"],
    ["drives", "scan"],
]


@pytest.mark.parametrize("command", SET_COMMANDS, ids=" ".join)
@pytest.mark.parametrize(
    ("override", "says"),
    [("bogus=1", "no scenario field 'bogus'"), ("plant.time_step=-1", "plant.time_step")],
)
def test_a_bad_set_is_the_same_one_line_error_and_exit_1_everywhere(
    command: list[str], override: str, says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bad ``--set`` (an unknown field, a value out of range) is an input error, so every command answers it
    the same way: exit status 1, one line on stderr naming the field, and with ``--json`` one JSON object saying
    the same, before anything runs."""
    for as_json in (False, True):
        argv = [*command, "--set", override] + (["--json"] if as_json else [])
        rc = main(argv)
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert rc == 1, (argv, err)
        assert len(lines) == 1 and says in lines[0] and "internal error" not in lines[0], (argv, err)
        if as_json:
            d = json.loads(out.strip().splitlines()[-1])
            assert d["ok"] is False and says in d["error"], (argv, out)
        else:
            assert out == "", (argv, out)

"""The configuration of a planning benchmark run (:class:`BenchConfig`, checked by
:meth:`BenchConfig.validate`), the machine it runs on, and the command line that repeats it."""

from __future__ import annotations

import math
import os
import platform
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kejia_arm.bench.benchmark_suites import parse_suite_names
from kejia_arm.errors import InputError
from kejia_arm.planning.motion.ompl_planner import planner_name

DEFAULT_PLANNERS = ("RRTConnect", "RRTstar", "BITstar", "PRM")
TIMING_METHODS = ("434", "toppra", "ruckig")
EXECUTORS = ("process", "ray", "serial")
#: Pool restarts in a row that record nothing new before the run gives up.
MAX_POOL_RESTARTS = 3
#: Seconds beyond twice the planning timeout before a run counts as hung.
WATCHDOG_GRACE = 30.0
RESULTS = "results.jsonl"
HANGS = "watchdog"
MANIFEST = "run.json"
#: Configuration keys that must match for ``--resume``.
_IDENTITY = ("suites", "planners", "timeout", "runs", "problems", "timing")


@dataclass
class BenchConfig:
    suites: list[str]
    planners: list[str]
    timeout: float = 2.0
    runs: int = 3
    problems: int | None = None  # first N problems of each suite (None = all)
    timing: list[str] | None = None  # methods (None = all three)
    executor: str = "process"
    workers: int | None = None
    ray_address: str | None = None
    out: Path = Path("out/bench_planning")
    resume: bool = False
    plot: bool = False
    quiet: bool = False
    watchdog_grace: float = WATCHDOG_GRACE  # s beyond 2 x timeout before a run counts as hung
    seed: int | None = None  # every run seeded from it and its key, each in a process of its own (repeatable)

    def identity(self) -> dict[str, Any]:
        d = {
            "suites": list(self.suites),
            "planners": list(self.planners),
            "timeout": float(self.timeout),
            "runs": int(self.runs),
            "problems": self.problems,
            # None = all three methods; [] (--timing none) is no timing: the two must not match
            "timing": list(TIMING_METHODS) if self.timing is None else list(self.timing),
        }
        out = {k: d[k] for k in _IDENTITY}
        if self.seed is not None:  # only when given: a run.json of an unseeded run has no seed
            out["seed"] = int(self.seed)
        return out

    def validate(self) -> None:
        self.suites = parse_suite_names(",".join(self.suites))
        self.planners = [planner_name(p) for p in self.planners]
        if len(set(self.planners)) != len(self.planners):
            raise InputError(f"--planners: a planner is listed twice: {self.planners}")
        if not (isinstance(self.timeout, (int, float)) and math.isfinite(self.timeout) and 0 < self.timeout <= 3600):
            raise InputError(f"--timeout must be a number of seconds in (0, 3600], got {self.timeout}")
        if not (isinstance(self.runs, int) and 1 <= self.runs <= 100000):
            raise InputError(f"--runs must be a positive integer, got {self.runs}")
        if self.problems is not None and not (isinstance(self.problems, int) and self.problems >= 1):
            raise InputError(f"--problems must be a positive integer, got {self.problems}")
        if self.timing is not None:
            bad = [m for m in self.timing if m not in TIMING_METHODS]
            if bad:
                raise InputError(
                    f"--timing: unknown method(s) {bad}; choose from {', '.join(TIMING_METHODS)} or 'none'"
                )
        if self.executor not in EXECUTORS:
            raise InputError(f"--executor must be one of {', '.join(EXECUTORS)}, got {self.executor!r}")
        if not (math.isfinite(self.watchdog_grace) and self.watchdog_grace > 0):
            raise InputError(f"--watchdog must be a positive number of seconds, got {self.watchdog_grace}")
        if self.seed is not None and not (isinstance(self.seed, int) and 0 <= self.seed < 2**32 - 1):
            raise InputError(f"--seed must be an integer in [0, {2**32 - 2}], got {self.seed}")
        if self.workers is not None and not (isinstance(self.workers, int) and self.workers >= 1):
            raise InputError(f"--workers must be a positive integer, got {self.workers}")


def machine_info() -> dict[str, Any]:
    info: dict[str, Any] = {
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }
    try:
        info["load_average_1_5_15min"] = [round(x, 2) for x in os.getloadavg()]  # other work on the machine
    except OSError:
        pass
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu_model"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from importlib.metadata import version

        info["versions"] = {p: version(p) for p in ("ompl", "drake", "toppra", "ruckig", "python-fcl", "numpy")}
    except Exception:  # noqa: BLE001
        pass
    return info


def reproduce_command(cfg: BenchConfig) -> str:
    """The command line that runs this configuration again."""
    parts = [
        "kejia-arm bench planning",
        f"--suite {','.join(cfg.suites)}",
        f"--planners {','.join(cfg.planners)}",
        f"--timeout {cfg.timeout:g}",
        f"--runs {cfg.runs}",
    ]
    if cfg.problems is not None:
        parts.append(f"--problems {cfg.problems}")
    parts.append(f"--timing {','.join(cfg.timing) if cfg.timing else 'none'}" if cfg.timing is not None else "")
    parts += [
        f"--executor {cfg.executor}",
        f"--workers {cfg.workers or os.cpu_count()}",
        f"--watchdog {cfg.watchdog_grace:g}",
        f"--seed {cfg.seed}" if cfg.seed is not None else "",
        f"--out {cfg.out}",
    ]
    return " ".join(p for p in parts if p)

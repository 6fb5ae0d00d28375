"""One task of a planning benchmark, run in a worker: plan one problem with one planner
(OMPL through :class:`~kejia_arm.planning.motion.ompl_planner.JointSpacePlanner`), time the path, and
return a flat record; with a ``faulthandler`` watchdog against hung planner calls, whose marker
files :func:`collect_hangs` turns into ``error`` records."""

from __future__ import annotations

import faulthandler
import hashlib
import os
import socket
import time
import zlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from kejia_arm.bench.planning_config import TIMING_METHODS, WATCHDOG_GRACE, BenchConfig


def task_key(suite: str, problem: str, planner: str, run: int) -> str:
    return f"{suite}/{problem}/{planner}/{run}"


def task_seed(seed: int, key: str) -> int:
    """The seed of one run: the configuration's seed and the run's key, mixed (the same on every machine)."""
    return (zlib.crc32(key.encode()) ^ (int(seed) * 2654435761)) % (2**32 - 1)


def make_tasks(cfg: BenchConfig) -> list[dict[str, Any]]:
    """Every (problem, planner, run) of the configuration, in a fixed order."""
    from kejia_arm.bench.benchmark_suites import load_suite

    tasks = []
    for s in cfg.suites:
        suite = load_suite(s)
        probs = suite.problems if cfg.problems is None else suite.problems[: cfg.problems]
        for p in probs:
            for pl in cfg.planners:
                for r in range(cfg.runs):
                    tasks.append(
                        {
                            "key": task_key(suite.name, p.id, pl, r),
                            "suite_ref": s,
                            "suite": suite.name,
                            "problem": p.id,
                            "planner": pl,
                            "run": r,
                            "timeout": float(cfg.timeout),
                            "timing": list(cfg.timing if cfg.timing is not None else TIMING_METHODS),
                        }
                    )
                    if cfg.seed is not None:
                        tasks[-1]["seed"] = task_seed(cfg.seed, task_key(suite.name, p.id, pl, r))
    return tasks


_CACHE: dict[str, Any] = {}


def _problem_and_model(suite_ref: str, pid: str) -> tuple[Any, Any]:
    from kejia_arm.bench.benchmark_suites import load_suite
    from kejia_arm.planning.collision.collision_model import CollisionModel

    suite = _CACHE.get(("suite", suite_ref))  # type: ignore[call-overload]
    if suite is None:
        suite = _CACHE[("suite", suite_ref)] = load_suite(suite_ref)  # type: ignore[index]
    prob = suite.problem(pid)
    key = ("model", suite_ref, pid)
    model = _CACHE.get(key)  # type: ignore[call-overload]
    if model is None:
        for k in [k for k in _CACHE if isinstance(k, tuple) and k[0] == "model"]:
            del _CACHE[k]  # keep one collision model per process
        model = _CACHE[key] = CollisionModel(prob.build_scene(), finger_position=prob.finger_open)  # type: ignore[index]
    return prob, model


def watchdog_seconds(timeout: float, grace: float = WATCHDOG_GRACE) -> float:
    """Wall time (s) after which a planner call counts as hung (planning, simplification and dense check)."""
    return 2.0 * float(timeout) + float(grace)


def _hang_file(folder: str, key: str) -> Path:
    return Path(folder) / f"{os.getpid()}.{key.replace('/', '~')}.hang"


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """One benchmark run; never raises for a planning or timing failure (it is recorded).

    With ``task["watchdog_dir"]`` the planner call is guarded by a ``faulthandler`` watchdog (a C
    thread that needs no GIL): if ``plan`` has not returned after :func:`watchdog_seconds`, it
    writes every thread's traceback to ``<watchdog_dir>/<pid>.<key>.hang`` and ends the process;
    the driver then records the run as hung (see :func:`collect_hangs`). The file exists, empty,
    while the run is going. Trajectory timing (which may be slow, but does not block) is not guarded.
    """
    _warm_up(task.get("timing", TIMING_METHODS))  # imports and model loading are not part of any run's watchdog time
    if task.get("seed") is not None and hasattr(os, "fork"):
        return _run_forked(task)
    return _run_watched(task)


def _run_watched(task: dict[str, Any]) -> dict[str, Any]:
    wd = task.get("watchdog_dir")
    if not wd:
        return _run_task(task, None)
    hf = _hang_file(wd, task["key"])
    hf.parent.mkdir(parents=True, exist_ok=True)
    with open(hf, "w") as fh:
        try:
            return _run_task(task, (fh, watchdog_seconds(task["timeout"], task.get("watchdog_grace", WATCHDOG_GRACE))))
        finally:
            fh.close()
            hf.unlink(missing_ok=True)


def _run_forked(task: dict[str, Any]) -> dict[str, Any]:
    """A seeded run in a child process forked for it, so that a run that hangs or dies takes only its own
    process (each seeded plan re-seeds OMPL for itself, so the run repeats in any process). The
    problem and its collision model are made here first (the child shares them); the child sends its
    record back through a pipe. A child that ends without one hung (the watchdog's marker holds its
    traceback) or died; either becomes an ``error`` record."""
    import pickle

    _problem_and_model(task["suite_ref"], task["problem"])
    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report, then leave without running the parent's exit handlers
        code = 1
        try:
            os.close(rfd)
            made = _run_watched(task)
            with os.fdopen(wfd, "wb") as f:
                f.write(pickle.dumps(made))
            code = 0
        finally:
            os._exit(code)
    os.close(wfd)
    with os.fdopen(rfd, "rb") as f:
        data = f.read()
    _, status = os.waitpid(pid, 0)
    if data:
        return pickle.loads(data)  # noqa: S301 - our own child's record
    rec: dict[str, Any] = {k: task[k] for k in ("key", "suite", "problem", "planner", "run", "timeout")}
    rec.update(planned=True, solved=False, status="error", worker=f"{socket.gethostname()}:{pid}")
    wd = task.get("watchdog_dir")
    marker = Path(wd) / f"{pid}.{task['key'].replace('/', '~')}.hang" if wd else None  # the child's _hang_file
    text = marker.read_text(errors="replace") if marker is not None and marker.exists() else ""
    if marker is not None:
        marker.unlink(missing_ok=True)
    if text.strip():
        tb = " | ".join(ln.strip() for ln in text.splitlines() if ln.strip().startswith("File"))[:400]
        grace = task.get("watchdog_grace", WATCHDOG_GRACE)
        rec.update(hung=True, wall_time=watchdog_seconds(task["timeout"], grace),
                   message=f"hung: no result within {watchdog_seconds(task['timeout'], grace):.0f} s, the watchdog "
                   f"ended the run's process ({tb})")
    else:
        rec["message"] = f"the run's process ended without a result (wait status {status})"
    return rec


_WARM = False


def _warm_up(methods: Iterable[str]) -> None:
    """Import the planning stack and load the arm's dynamics once per process."""
    global _WARM
    if _WARM:
        return
    import kejia_arm.planning.collision.collision_model  # noqa: F401
    import kejia_arm.planning.motion.ompl_planner  # noqa: F401

    if list(methods):
        from kejia_arm.planning.trajectory.timing import default_dynamics

        default_dynamics()
        import kejia_arm.planning.trajectory.ruckig_timing  # noqa: F401
        import kejia_arm.planning.trajectory.toppra_timing  # noqa: F401
        from kejia_arm.planning.trajectory.toppra_import import import_toppra

        import_toppra()  # here, not in each forked run
    _WARM = True


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def collect_hangs(folder: Path, timeout: float, grace: float = WATCHDOG_GRACE) -> tuple[list[dict[str, Any]], int]:
    """(records of runs the watchdog ended, number of stale markers of killed runs removed).

    A non-empty marker is a watchdog's traceback: that run hung and is recorded as ``error``
    (not retried). An empty marker whose process is gone is a run whose worker was killed from
    outside (or interrupted): it is removed, and the run is done again.
    """
    recs: list[dict[str, Any]] = []
    stale = 0
    if not folder.is_dir():
        return recs, stale
    for f in sorted(folder.glob("*.hang")):
        pid_s, _, rest = f.name.partition(".")
        key = rest[: -len(".hang")].replace("~", "/")
        try:
            pid = int(pid_s)
        except ValueError:
            continue
        text = f.read_text(errors="replace")
        if text.strip():
            suite, problem, planner, run = key.split("/")
            tb = " | ".join(ln.strip() for ln in text.splitlines() if ln.strip().startswith("File"))[:400]
            recs.append(
                {
                    "key": key,
                    "suite": suite,
                    "problem": problem,
                    "planner": planner,
                    "run": int(run),
                    "timeout": timeout,
                    "planned": True,
                    "solved": False,
                    "status": "error",
                    "message": f"hung: no result within {watchdog_seconds(timeout, grace):.0f} s, "
                    f"the watchdog ended the worker ({tb})",
                    "hung": True,
                    "wall_time": watchdog_seconds(timeout, grace),
                    "worker": f"pid {pid}",
                }
            )
            f.unlink()
        elif not _pid_alive(pid):
            f.unlink()
            stale += 1
    return recs, stale


def _run_task(task: dict[str, Any], watch: tuple[Any, float] | None) -> dict[str, Any]:

    t0 = time.perf_counter()
    rec: dict[str, Any] = {k: task[k] for k in ("key", "suite", "problem", "planner", "run", "timeout")}
    rec.update(worker=f"{socket.gethostname()}:{os.getpid()}", planned=False, solved=False)
    try:
        from kejia_arm.planning.motion.ompl_planner import JointSpacePlanner, path_length

        prob, model = _problem_and_model(task["suite_ref"], task["problem"])
        rec["feasibility"] = prob.feasibility
        if len(prob.goals) == 0:
            rec.update(status="goal_invalid", message=f"known infeasible, not planned: {prob.reason}")
        else:
            planner = JointSpacePlanner(model, planner=task["planner"], seed=task.get("seed"))
            if watch is not None:
                faulthandler.dump_traceback_later(watch[1], exit=True, file=watch[0])
            try:
                res = planner.plan(prob.q_start, prob.goals, float(task["timeout"]))
            finally:
                if watch is not None:
                    faulthandler.cancel_dump_traceback_later()
            rec.update(
                planned=True,
                status=res.status.value,
                message=res.message,
                solved=res.ok,
                direct=res.ok and res.attempts == 0,
                planning_time=res.planning_time,
                simplify_time=res.simplify_time,
                dense_check_time=res.dense_check_time,
                collision_checks=res.collision_checks,
                attempts=res.attempts,
                raw_states=res.raw_states,
            )
            if task.get("seed") is not None:
                rec.update(seed=task["seed"], iterations=res.iterations, time_limit_hit=res.time_limit_hit)
            if res.ok:
                rec.update(path_length=path_length(res.path), waypoints=int(len(res.path)), goal_index=res.goal_index,
                           path_sha1=hashlib.sha1(np.ascontiguousarray(res.path).tobytes()).hexdigest()[:16])
                rec["timing"] = _time_all(res.path, task["timing"])
    except Exception as e:  # noqa: BLE001 - a crash in one run is a recorded outcome, not the end of the benchmark
        rec.update(status="error", message=f"{type(e).__name__}: {e}", solved=False)
    rec["wall_time"] = time.perf_counter() - t0
    rec["finished_at"] = time.time()
    return rec


def _time_all(path: np.ndarray, methods: Iterable[str]) -> dict[str, Any]:
    from kejia_arm.planning.trajectory.timing import time_path

    out: dict[str, Any] = {}
    for m in methods:
        t = time.perf_counter()
        r = time_path(path, m)
        out[m] = {
            "status": r.status.value,
            "duration": r.trajectory.duration if r.ok and r.trajectory is not None else None,
            "compute_time": time.perf_counter() - t,
            "message": r.message[:160],
        }
    return out


def _worker_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C and stops the workers

"""Results files of ``kejia-arm bench AREA --save``: one JSON per area in ``benchmarks/results/<area>/``.

The file is what the generated tables of the README and ``docs/`` are rendered from
(``python -m kejia_arm.bench.report``), so it carries, beside the area's own JSON output, what a
reader needs to judge a figure: the command, the date, the machine and the load average at the
start and at the end of the run (the development machines are shared)::

    {"area": "model", "command": "kejia-arm bench model --runs 5", "date": "2026-12-20T12:01:02+0000",
     "elapsed_s": 61.2, "ok": true, "machine": {..., "load_average_1_5_15min": [...]},
     "load_average_end_1_5_15min": [...], "data": {<the area's --json output>}}
"""

from __future__ import annotations

import json
import os
import shlex
import time
from pathlib import Path
from typing import Any

from kejia_arm.system.output_files import write_file

#: Where ``--save`` writes by default, inside the checkout the package runs from (see :func:`checkout_root`).
RESULTS_DIR = Path("benchmarks/results")


def checkout_root() -> Path | None:
    """The source checkout this package runs from (an editable install: ``kejia_arm/`` beside the project's
    ``pyproject.toml`` and ``benchmarks/results/``), or None for an installed copy. The generated tables of
    the README and ``docs/`` are rendered from that checkout's results, wherever the command is run from."""
    root = Path(__file__).resolve().parents[2]
    if (root / "pyproject.toml").is_file() and (root / RESULTS_DIR).is_dir():
        return root
    return None


def result_path(area: str, directory: str | Path | None = None) -> Path:
    """The results file of an area: ``DIR/bench_<area>.json``. Without DIR: the checkout's
    ``benchmarks/results/<area>`` (from any working folder); an installed copy has no checkout to write
    into, so DIR must be given (an :class:`~kejia_arm.errors.InputError` says so)."""
    if directory:
        return Path(directory) / f"bench_{area}.json"
    root = checkout_root()
    if root is None:
        from kejia_arm.errors import InputError

        raise InputError(
            "--save: this kejia-arm is not run from a source checkout, so there is no benchmarks/results/ to "
            "write into; give the folder (--save DIR)"
        )
    return root / RESULTS_DIR / area / f"bench_{area}.json"


def _load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


class ResultRecorder:
    """Started before an area's benchmark (machine and load then), written after it."""

    def __init__(self, area: str, argv: list[str]) -> None:
        from kejia_arm.bench.planning_config import machine_info

        self.area = area
        self.command = shlex.join(["kejia-arm", "bench", area, *[a for a in argv if a != "--json"]])
        self.date = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self.machine = machine_info()
        self.t0 = time.perf_counter()

    def write(self, path: Path, data: Any, *, ok: bool, reason: str = "") -> Path:
        from kejia_arm.jsonable import to_jsonable

        record = {
            "area": self.area,
            "command": self.command,
            "date": self.date,
            "elapsed_s": round(time.perf_counter() - self.t0, 1),
            "ok": ok,
            "reason": reason,
            "machine": self.machine,
            "load_average_end_1_5_15min": _load_average(),
            "data": data,
        }
        return write_file(path, json.dumps(to_jsonable(record), indent=1) + "\n", force=True)  # atomic


def load_result(path: str | Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text())

"""Small helpers shared by the CLI subcommands: parsing joint vectors and poses, progress, plots."""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import InputError

T = TypeVar("T")


def parse_vector(values: Sequence[str] | str, n: int | None = 6, *, deg: bool = False, what: str = "q") -> NDArray[np.float64]:
    """Numbers from a list of strings or one string separated by commas/spaces (degrees if ``deg``)."""
    if isinstance(values, str):
        values = values.replace(",", " ").split()
    else:
        values = [t for v in values for t in str(v).replace(",", " ").split()]
    try:
        out = np.array([float(v) for v in values], dtype=float)
    except ValueError:
        raise InputError(f"{what}: expected numbers, got {' '.join(values)!r}") from None
    if n is not None and out.size != n:
        raise InputError(f"{what}: expected {n} values, got {out.size}")
    if not np.all(np.isfinite(out)):
        raise InputError(f"{what}: values must be finite, got {out.tolist()}")
    return np.radians(out) if deg else out


def parse_pose(text: str, what: str = "X_BT") -> NDArray[np.float64]:
    """A 4x4 pose from JSON: nested rows [[...],[...],[...],[...]] or 16 numbers row-major."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{what}: not valid JSON ({e.msg})") from None
    try:
        X = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected numbers") from None
    if X.size == 16:
        X = X.reshape(4, 4)
    if X.shape != (4, 4):
        raise InputError(f"{what}: expected a 4x4 matrix (or 16 numbers), got shape {X.shape}")
    return X


def load_json_file(path: str, what: str = "batch") -> Any:
    p = Path(path)
    try:
        return json.loads(p.read_text())
    except OSError as e:
        raise InputError(f"{path}: cannot read {what} file: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON at line {e.lineno}: {e.msg}") from None


def fmt_vec(v: Iterable[float], deg: bool = False, prec: int = 6) -> str:
    vals = [math.degrees(x) if deg else x for x in v]
    return "[" + ", ".join(f"{x:.{prec}f}" for x in vals) + "]"


def fmt_pose(X: NDArray[np.float64]) -> str:
    return "\n".join("  " + " ".join(f"{x: .6f}" for x in row) for row in np.asarray(X))


class Progress:
    """A progress line on stderr, refreshed at most every ``interval`` s (no output when quiet)."""

    def __init__(self, total: int | None, desc: str, *, quiet: bool = False, interval: float = 0.5):
        self.total, self.desc, self.quiet, self.interval = total, desc, quiet, interval
        self.n = 0
        self.t0 = time.monotonic()
        self._last = 0.0
        self._tty = sys.stderr.isatty()

    def update(self, k: int = 1, info: str = "") -> None:
        self.n += k
        now = time.monotonic()
        if self.quiet or (now - self._last < self.interval and self.n != self.total):
            return
        self._last = now
        el = now - self.t0
        if self.total:
            frac = self.n / self.total
            eta = el / frac - el if frac > 0 else float("nan")
            bar = "#" * int(30 * frac)
            msg = f"{self.desc}: [{bar:<30}] {self.n}/{self.total} {el:.1f}s eta {eta:.1f}s {info}"
        else:
            msg = f"{self.desc}: {self.n} done, {el:.1f}s {info}"
        end = "\r" if self._tty and self.n != self.total else "\n"
        print(msg, end=end, file=sys.stderr, flush=True)

    def close(self) -> None:
        if not self.quiet and self._tty:
            print(file=sys.stderr)


def progress(items: Iterable[T], total: int | None, desc: str, *, quiet: bool = False) -> Iterator[T]:
    bar = Progress(total, desc, quiet=quiet)
    for x in items:
        yield x
        bar.update()


def figure(nrows: int = 1, ncols: int = 1, **kw: Any):  # -> (Figure, axes)
    """A matplotlib figure on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, ncols, **kw)


def save_figure(fig: Any, path: str | Path) -> str:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return str(path)

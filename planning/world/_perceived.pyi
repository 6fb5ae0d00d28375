# The compiled loops of the perceived world's build (its .c file beside this one). Arrays go in through the buffer
# protocol, C order: smooth_at's z (h, w) float64 and valid (h, w) bool, rows and cols (n,) int64, out (n,) float64
# (written); near_any's points (n, 3) float64, shapes (m, 21) float64 (perceived._shape_rows), out (n,) bool (set
# where near, left as it is elsewhere); disk_clear's d (h, w) float64, rows, cols and radius (n,) int64, z (n,)
# float64, out (n,) bool (written); merge_runs' lo, hi (n, 3) float64, follows (n,) bool, out_lo, out_hi (n, 3)
# float64 and head, tail (n,) int64 (written, the first m rows: m is returned).
from typing import Any

def smooth_at(z: Any, valid: Any, h: int, w: int, rows: Any, cols: Any, gate: float, out: Any, /) -> None: ...
def near_any(points: Any, shapes: Any, out: Any, /) -> None: ...
def disk_clear(d: Any, h: int, w: int, rows: Any, cols: Any, radius: Any, z: Any, tol: float, out: Any, /) -> None: ...
def merge_runs(
    lo: Any, hi: Any, follows: Any, factor: float, out_lo: Any, out_hi: Any, head: Any, tail: Any, /
) -> int: ...

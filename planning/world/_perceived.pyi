# The compiled loops of the perceived world's build (its .c file beside this one). Arrays go in through the buffer
# protocol, C order: smooth_at's z (h, w) float64 and valid (h, w) bool, rows and cols (n,) int64, out (n,) float64
# (written); near_any's points (n, 3) float64, shapes (m, 21) float64 (perceived._shape_rows), out (n,) bool (set
# where near, left as it is elsewhere).
from typing import Any

def smooth_at(z: Any, valid: Any, h: int, w: int, rows: Any, cols: Any, gate: float, out: Any, /) -> None: ...
def near_any(points: Any, shapes: Any, out: Any, /) -> None: ...

# The compiled smoothing of depth_readings.py (its .c file beside this one). Arrays go in through the buffer
# protocol: z (h, w) float64 and valid (h, w) bool, C order; rows, cols (n,) int64; out (n,) float64, written.
from typing import Any

def smooth_at(z: Any, valid: Any, h: int, w: int, rows: Any, cols: Any, gate: float, out: Any, /) -> None: ...

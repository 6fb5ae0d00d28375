"""toppra imported with its plotting and spline modules deferred: the same timings as toppra imported plainly,
the deferred modules gone from ``sys.modules`` once it is in, and toppra's own spline paths still real.

Each case runs in a fresh process (what a process imported first decides which route it takes)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]

_TIME = """
import json, sys
if sys.argv[1] == "plain":
    import matplotlib.pyplot, scipy.interpolate, scipy.sparse  # already in: toppra is imported as it is
import numpy as np
from kejia_arm.planning.trajectory.timing import time_path
vias = np.radians([[0, 60, -150, 180, 110, 0], [20, 40, -120, 170, 100, 15], [35, 70, -100, 150, 80, 25]])
out = {}
for payload in (0.0, 3.0):
    r = time_path(vias, "toppra", payload_kg=payload)
    assert r.ok, r.message
    out[str(payload)] = {"breaks": r.trajectory.breaks.tolist(), "coeffs": r.trajectory.coeffs.tolist()}
out["loaded"] = sorted(n for n in ("matplotlib", "matplotlib.pyplot", "scipy.interpolate", "scipy.sparse")
                       if n in sys.modules)
if sys.argv[1] == "deferred":
    import toppra
    from kejia_arm.planning.trajectory.toppra_import import _DeferredModule
    assert not any(isinstance(m, _DeferredModule) for m in sys.modules.values())
    # toppra's spline path: its scipy names, deferred, are the real ones once used
    import scipy.interpolate as si
    ss = np.linspace(0, 1, 5)
    w = np.column_stack([np.sin(3 * ss), ss ** 2])
    sp = toppra.SplineInterpolator(ss, w)
    x = np.linspace(0, 1, 23)
    ref = si.CubicSpline(ss, w, bc_type="not-a-knot")
    out["spline_error"] = float(max(np.abs(sp(x) - ref(x)).max(), np.abs(sp(x, 1) - ref(x, 1)).max()))
    out["scipy_real"] = type(si).__name__ == "module" and hasattr(si, "__file__")
print(json.dumps(out))
"""


def _run(mode: str) -> dict:
    done = subprocess.run([sys.executable, "-c", _TIME, mode], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


def test_deferred_import_times_as_the_plain_import_and_leaves_nothing_behind() -> None:
    deferred, plain = _run("deferred"), _run("plain")
    assert deferred["loaded"] == []  # timing with toppra loaded none of them
    assert plain["loaded"] == ["matplotlib", "matplotlib.pyplot", "scipy.interpolate", "scipy.sparse"]
    for payload in ("0.0", "3.0"):
        assert deferred[payload] == plain[payload]  # bit for bit
        assert len(deferred[payload]["breaks"]) > 10
    assert deferred["scipy_real"] is True
    assert deferred["spline_error"] == 0.0
    assert np.isfinite(deferred["spline_error"])

"""The drive side of the quick stop and the holding brake without a bus or a plant (``simulated_stop``), and the
quick-stop and brake fields of the drive parameter file."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from kejia_arm.control.hil.simulated_stop import DriveStop
from kejia_arm.errors import ModelError
from kejia_arm.system.model.drive_parameters import DRIVES_FILE, load_drive_parameters


def test_the_quick_stop_ramp_stops_at_its_deceleration_over_the_distance_v0_squared_over_2a():
    """Seeded random starts: the reference's speed falls by at most a dt a cycle, it comes to rest in
    ceil(|v0| / (a dt)) cycles, having gone v0^2 / (2 a) in v0's direction (to 1e-12 rad), and then stays."""
    rng = np.random.default_rng(25)
    for _ in range(200):
        v0, a, dt, q0 = rng.uniform(-3, 3), rng.uniform(5, 50), rng.choice([0.004, 0.02]), rng.uniform(-1, 1)
        st = DriveStop(None)
        q, speeds, cycles = q0, [abs(v0)], 0
        while not st.at_rest:
            start, rate = st.ramp(dt, a, q0 if cycles == 0 else 99.0, v0 if cycles == 0 else 99.0)
            assert start == pytest.approx(q, abs=1e-12)  # the ramp goes on from its own reference, not the state
            q = start + rate * dt
            speeds.append(abs(st.vel))
            cycles += 1
        assert cycles == max(1, math.ceil(abs(v0) / (a * dt) - 1e-12))
        assert all(s1 <= s0 and s0 - s1 <= a * dt + 1e-12 for s0, s1 in zip(speeds, speeds[1:], strict=False))
        assert q - q0 == pytest.approx(math.copysign(v0 * v0 / (2 * a), v0), abs=1e-12)
        assert st.ramp(dt, a, 5.0, 5.0) == (pytest.approx(q, abs=1e-12), 0.0)  # at rest: held there
        st.end_ramp()
        assert st.ramp(dt, a, 0.5, 0.0)[0] == 0.5  # a later quick stop starts from the state it is given


def test_a_brake_closes_its_delay_after_its_coil_loses_power_and_not_before():
    st = DriveStop(0.05)
    assert st.brake_closed(0.0)  # power-up: the coil was never powered
    st.update_coil(True, 0.0)
    assert not st.brake_closed(10.0)  # powered, no set-brake: open however long
    st.update_coil(False, 1.0)  # the power stage went off at t = 1 s
    st.update_coil(False, 1.02)  # still off: the delay runs from when it went
    assert not st.brake_closed(1.049) and st.brake_closed(1.05)
    st.update_coil(True, 2.0)
    st.outputs, st.mask = 1, 0  # set-brake without the mask: not the master's to set
    st.update_coil(True, 2.0)
    assert not st.brake_closed(3.0)
    st.mask = 1  # set-brake handed over: the coil loses power with the drive still powered
    st.update_coil(True, 3.0)
    assert not st.brake_closed(3.04) and st.brake_closed(3.05)
    free = DriveStop(None)
    free.update_coil(False, 0.0)
    assert not free.brake_closed(100.0)  # no brake declared: nothing ever holds the joint


def _drives_file(tmp_path, edit, name):
    data = yaml.safe_load(DRIVES_FILE.read_text())
    edit(data)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_quick_stop_and_brake_fields_are_range_checked(tmp_path):
    cases = {
        "option 3": lambda d: d["joints"][0].update(quick_stop_option=3),
        "option 0": lambda d: d["joints"][0].update(quick_stop_option=0),
        "fractional option": lambda d: d["joints"][1].update(quick_stop_option=5.5),
        "deceleration below acceleration": lambda d: d["joints"][2].update(quick_stop_deceleration=4.0),
        "deceleration nan": lambda d: d["joints"][2].update(quick_stop_deceleration=float("nan")),
        "brake delay 0": lambda d: d["joints"][3].update(brake={"engage_delay_ms": 0}),
        "brake delay in s": lambda d: d["joints"][3].update(brake={"engage_delay_ms": 5000}),
        "brake not a mapping": lambda d: d["joints"][4].update(brake=30),
        "brake without delay": lambda d: d["joints"][4].update(brake={}),
        "brake unknown field": lambda d: d["joints"][5].update(brake={"engage_delay_ms": 30, "torque": 5}),
        "brake delay string": lambda d: d["joints"][5].update(brake={"engage_delay_ms": "30"}),
    }
    for what, edit in cases.items():
        p = _drives_file(tmp_path, edit, f"{what.replace(' ', '_')}.yaml")
        with pytest.raises(ModelError) as e:
            load_drive_parameters(p)
        assert "\n" not in str(e.value) and str(p) in str(e.value), what


def test_quick_stop_and_brake_fields_default(tmp_path):
    def drop(d):
        for j in d["joints"]:
            for k in ("quick_stop_option", "quick_stop_deceleration", "brake"):
                j.pop(k, None)

    raw = yaml.safe_load(DRIVES_FILE.read_text())
    params = load_drive_parameters(_drives_file(tmp_path, drop, "defaults.yaml"))
    assert list(params.quick_stop_option) == [6] * 6
    np.testing.assert_array_equal(params.quick_stop_deceleration, [2 * j["acceleration"] for j in raw["joints"]])
    assert not params.has_brake.any()
    packaged = load_drive_parameters()
    delays = [j["brake"]["engage_delay_ms"] / 1e3 for j in raw["joints"]]
    np.testing.assert_array_equal(packaged.brake_engage_delay, delays)

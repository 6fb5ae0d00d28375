"""The arm's one joint-limit object: positions from the URDF, rates and torques from the drive file."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from kejia_arm.errors import InputError, ModelError
from kejia_arm.paths import ARM_URDF
from kejia_arm.planning.cartesian.diff_ik_qp import JointBoxLimits
from kejia_arm.system.kinematics.dh import nominal, seed_limits
from kejia_arm.system.model.arm_limits import ArmLimits, urdf_position_limits
from kejia_arm.system.model.drive_parameters import load_drive_parameters


def _urdf_limits_by_hand(path: Path) -> np.ndarray:
    """(6, 2) lower/upper of joint1..6, read with a regular expression (independent of the reader)."""
    text = path.read_text()
    out = np.zeros((6, 2))
    for i in range(6):
        m = re.search(rf'<joint name="joint{i + 1}"[^>]*>.*?<limit lower="([^"]+)" upper="([^"]+)"', text, re.S)
        assert m is not None
        out[i] = float(m.group(1)), float(m.group(2))
    return out


def test_default_limits_are_the_urdf_and_the_drive_file() -> None:
    lim = ArmLimits.default()
    by_hand = _urdf_limits_by_hand(ARM_URDF)
    np.testing.assert_array_equal(lim.position.lower, by_hand[:, 0])
    np.testing.assert_array_equal(lim.position.upper, by_hand[:, 1])
    d = load_drive_parameters()
    expected = {"velocity": d.velocity, "acceleration": d.acceleration, "jerk": d.jerk, "torque": d.effort}
    for name, ref in expected.items():
        np.testing.assert_array_equal(lim.vector(name), ref, err_msg=name)
    # the shipped URDF is written from Table 3.1: the same bounds, and the table's open ends
    s = seed_limits()
    np.testing.assert_allclose(lim.position.lower, s.lower, rtol=0, atol=1e-15)
    np.testing.assert_allclose(lim.position.upper, s.upper, rtol=0, atol=1e-15)
    assert lim.position.lower_open == s.lower_open and lim.position.upper_open == s.upper_open
    assert ArmLimits.default() is lim  # read once per process


def test_the_shared_default_cannot_be_changed_in_place() -> None:
    lim = ArmLimits.default()
    with pytest.raises(ValueError):
        lim.velocity[0] = 99.0
    faster = lim.scaled(velocity=2.0)
    np.testing.assert_array_equal(faster.velocity, 2.0 * lim.velocity)
    assert ArmLimits.default().velocity[0] == lim.velocity[0]


def _edited_urdf(tmp_path: Path, joint: int, lower: float, upper: float) -> Path:
    root = ET.parse(ARM_URDF).getroot()
    el = root.find(f"./joint[@name='joint{joint}']/limit")
    assert el is not None
    el.set("lower", repr(lower))
    el.set("upper", repr(upper))
    out = tmp_path / "arm.urdf"
    ET.ElementTree(root).write(out)
    return out


def test_another_urdf_gives_its_bounds_with_closed_ends_where_they_are_not_the_tables(tmp_path: Path) -> None:
    # joint3's upper end is open at -90 deg in Table 3.1; a URDF that moves it makes a closed end
    path = _edited_urdf(tmp_path, 3, -3.0, -1.7)
    pos = urdf_position_limits(path)
    assert pos.lower[2] == -3.0 and pos.upper[2] == -1.7
    assert pos.upper_open[2] is False
    # joint4's open lower end stays open: its bound is the table's
    assert pos.lower_open[3] is True
    lim = ArmLimits.from_files(path)
    assert lim.position.contains(np.array([0.0, 0.5, -1.7, 3.0, 1.5, 0.0]))


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda t: t.replace('<joint name="joint5"', '<joint name="jointX"'), "joint5 has no <limit"),
        (lambda t: t.replace('lower="0"', 'lower="zero"', 1), "must be numbers"),
        (lambda t: t[: len(t) // 2], "cannot read the URDF"),
    ],
)
def test_a_broken_urdf_is_one_line_model_error(tmp_path: Path, edit, needle: str) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(edit(ARM_URDF.read_text()))
    with pytest.raises(ModelError, match=needle) as e:
        ArmLimits.from_files(path)
    assert "\n" not in str(e.value)


def test_bad_rate_limits_are_refused() -> None:
    lim = ArmLimits.default()
    with pytest.raises(InputError, match="velocity limits must be positive"):
        lim.with_values(velocity=np.zeros(6))
    with pytest.raises(InputError, match="expected 6 values"):
        lim.with_values(jerk=np.ones(5))


def test_the_qp_takes_its_rates_from_the_arm_limits() -> None:
    params = nominal()
    box = JointBoxLimits.from_params(params)
    lim = ArmLimits.default()
    np.testing.assert_array_equal(box.velocity, lim.velocity)
    np.testing.assert_array_equal(box.acceleration, lim.acceleration)
    slow = JointBoxLimits.from_params(params, lim.scaled(velocity=0.5))
    np.testing.assert_array_equal(slow.velocity, 0.5 * lim.velocity)


@pytest.mark.parametrize(
    "value, needle",
    [(-1.0, "outside the plausible range"), ("a lot", "is not a number"), (2000.0, "beyond what 0x6072 can hold")],
)
def test_a_drive_max_torque_is_range_checked(tmp_path: Path, value, needle: str) -> None:
    """``max_torque`` (N m, the drive's 0x6072): optional, the effort where absent, refused in one line when it
    is not a positive number or more than 0x6072 (UNSIGNED16 per mille of the effort) can hold."""
    import yaml

    from kejia_arm.system.model.drive_parameters import DRIVES_FILE

    d = load_drive_parameters()
    assert d.max_torque is None and np.array_equal(d.drive_max_torque, d.effort)
    raw = yaml.safe_load(Path(DRIVES_FILE).read_text())
    raw["joints"][3]["max_torque"] = 5.5
    ok = tmp_path / "ok.yaml"
    ok.write_text(yaml.safe_dump(raw))
    got = load_drive_parameters(ok).drive_max_torque
    assert got[3] == 5.5 and np.array_equal(np.delete(got, 3), np.delete(d.effort, 3))
    raw["joints"][3]["max_torque"] = value  # joint 4's effort is 11 N m: at most 720.9 N m
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(raw))
    with pytest.raises(ModelError, match=needle) as e:
        load_drive_parameters(bad)
    assert "\n" not in str(e.value) and "joints[3].max_torque" in str(e.value)

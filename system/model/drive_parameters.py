"""The drive parameter file (``urdf/drives.yaml``): gear ratios, rotor inertias, limits, homing, quick stop, brakes."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from kejia_arm.errors import ModelError
from kejia_arm.paths import URDF_DIR
from kejia_arm.system import input_files

DRIVES_FILE = URDF_DIR / "drives.yaml"
_FIELDS = (
    "gear_ratio",
    "rotor_inertia",
    "effort",
    "velocity",
    "acceleration",
    "jerk",
    "encoder_counts",
    "viscous_friction",
)
#: Plausible ranges (inclusive) of each per-joint field, in the file's units: a value outside is a typo or a
#: unit slip (e.g. rotor inertia in kg cm^2, effort in mN m, counts per motor turn instead of per joint turn).
RANGES = {
    "gear_ratio": (1.0, 1000.0),
    "rotor_inertia": (1e-9, 1e-2),  # kg m^2, motor side
    "effort": (0.01, 2000.0),  # N m
    "velocity": (0.01, 50.0),  # rad/s
    "acceleration": (0.01, 1e4),  # rad/s^2
    "jerk": (0.01, 1e6),  # rad/s^3
    "encoder_counts": (16.0, 2.0**31 - 1),  # counts per joint revolution; 0x608F is a UINT32
    "viscous_friction": (0.0, 100.0),  # N m s/rad
}
#: Homing (CiA 402 mode 6) per joint, optional in the file (the defaults below where absent): the method 0x6098,
#: the speeds 0x6099 sub 1 (search for the switch) and sub 2 (search for zero), the acceleration 0x609A, the home
#: offset 0x607C (rad, written in counts) and where the joint's home switch changes state (rad; what the
#: simulated drives model). Speeds and acceleration are checked against the joint's own limits as well.
HOMING_FIELDS = (
    "homing_method",
    "homing_switch_speed",
    "homing_zero_speed",
    "homing_acceleration",
    "home_offset",
    "home_switch",
)
HOMING_DEFAULTS = {
    "homing_method": 37.0,
    "homing_switch_speed": 0.1,
    "homing_zero_speed": 0.02,
    "homing_acceleration": 1.0,
    "home_offset": 0.0,
    "home_switch": 0.0,
}
HOMING_RANGES = {
    "homing_method": (-128.0, 37.0),  # negative: manufacturer-specific; 1..37 CiA 402 (see HOMING_METHODS)
    "homing_switch_speed": (1e-4, 50.0),  # rad/s
    "homing_zero_speed": (1e-4, 50.0),  # rad/s
    "homing_acceleration": (1e-3, 1e4),  # rad/s^2
    "home_offset": (-2 * np.pi, 2 * np.pi),  # rad
    "home_switch": (-2 * np.pi, 2 * np.pi),  # rad
}
#: The drive's own limits beyond the joint's, optional in the file: the motor's top speed (rpm, motor side), held
#: by the simulated drives in 0x6080 and checked by the pre-flight; 3000 rpm where absent (the motor class the
#: joints' velocity limits are derated from). ``max_torque`` (N m at the joint): what the drive was commissioned
#: to give at most, held by the simulated drives in 0x6072 (per mille of 0x6076, the effort); the effort where
#: absent. Neither is a planning limit: the planner and the controller keep the joint's ``velocity`` and
#: ``effort``, and the pre-flight check finds a trajectory that asks more than the drive holds.
DRIVE_LIMIT_DEFAULTS = {"max_motor_speed": 3000.0}
DRIVE_LIMIT_RANGES = {"max_motor_speed": (10.0, 100_000.0)}
MAX_TORQUE_RANGE = (1e-3, 10_000.0)  # N m; at most 65.535 x the effort (0x6072 is an UNSIGNED16 per mille)
#: the homing methods CiA 402 defines (0 = no homing; 15, 16, 31, 32, 36 are reserved)
HOMING_METHODS = frozenset(
    list(range(-128, 0)) + list(range(1, 15)) + list(range(17, 31)) + [33, 34, 35, 37]
)
#: The quick stop per joint, optional (defaults below): the option code 0x605A (CiA 402: 1 / 2 slow down and go
#: to SWITCH ON DISABLED by itself, 5 / 6 slow down and stay in QUICK STOP ACTIVE, holding) and the quick-stop
#: deceleration 0x6085 (rad/s^2, written in counts/s^2), at least the joint's planning acceleration.
STOP_FIELDS = ("quick_stop_option", "quick_stop_deceleration")
STOP_DEFAULTS = {"quick_stop_option": 6.0}  # the deceleration's default: twice the joint's acceleration limit
QUICK_STOP_OPTIONS = frozenset({1, 2, 5, 6})
STOP_RANGES = {"quick_stop_option": (1.0, 6.0), "quick_stop_deceleration": (0.01, 1e4)}
#: A holding brake, optional per joint (``brake: {engage_delay_ms: 40}``): the time from its coil losing power
#: to the brake holding (a spring-applied brake's engage time; datasheets give 10..200 ms).
BRAKE_RANGES = {"engage_delay_ms": (1.0, 1000.0)}
GRIPPER_RANGES = {"stroke": (1e-3, 0.2), "force_limit": (0.1, 1000.0), "velocity": (1e-3, 2.0)}
_TOP = ("joints", "gripper")


@dataclass(frozen=True)
class GripperParameters:
    stroke: float
    force_limit: float
    velocity: float


@dataclass(frozen=True)
class DriveParameters:
    """Per-joint drive data, each an array of 6 (see ``urdf/drives.yaml`` for units and sources)."""

    names: tuple[str, ...]
    gear_ratio: NDArray[np.float64]
    rotor_inertia: NDArray[np.float64]
    effort: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    jerk: NDArray[np.float64]
    encoder_counts: NDArray[np.float64]
    viscous_friction: NDArray[np.float64]
    gripper: GripperParameters
    homing_method: NDArray[np.int64] = field(default_factory=lambda: np.full(6, 37, dtype=np.int64))
    homing_switch_speed: NDArray[np.float64] = field(default_factory=lambda: np.full(6, 0.1))
    homing_zero_speed: NDArray[np.float64] = field(default_factory=lambda: np.full(6, 0.02))
    homing_acceleration: NDArray[np.float64] = field(default_factory=lambda: np.full(6, 1.0))
    home_offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))
    home_switch: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))
    max_motor_speed: NDArray[np.float64] = field(default_factory=lambda: np.full(6, 3000.0))  # rpm, motor side
    quick_stop_option: NDArray[np.int64] = field(default_factory=lambda: np.full(6, 6, dtype=np.int64))
    quick_stop_deceleration: NDArray[np.float64] = field(default_factory=lambda: np.full(6, 20.0))
    #: per joint the holding brake's engage delay (s); NaN where the file declares no brake
    brake_engage_delay: NDArray[np.float64] = field(default_factory=lambda: np.full(6, np.nan))
    max_torque: NDArray[np.float64] | None = None  # N m at the joint, the drive's 0x6072; None: the effort

    @property
    def drive_max_torque(self) -> NDArray[np.float64]:
        """The torque each drive gives at most (N m at the joint): ``max_torque``, or the effort where not given."""
        return self.effort.copy() if self.max_torque is None else self.max_torque

    @property
    def reflected_inertia(self) -> NDArray[np.float64]:
        """Rotor inertia seen at the joint, ``J_rotor * N^2`` (the seed's I_act)."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def has_brake(self) -> NDArray[np.bool_]:
        """Per joint: the file declares a holding brake."""
        return np.isfinite(self.brake_engage_delay)

    @property
    def encoder_resolution(self) -> NDArray[np.float64]:
        """Joint angle per encoder count (rad)."""
        return 2 * np.pi / self.encoder_counts


def load_drive_parameters(path: str | Path = DRIVES_FILE) -> DriveParameters:
    """Read and range-check a drive parameter file (see ``urdf/drives.yaml``); :class:`ModelError` in one line."""
    path = Path(path)
    data = input_files.load_yaml_file(path, "drive parameter file", error=ModelError)
    if not isinstance(data, dict) or not isinstance(data.get("joints"), list):
        raise ModelError(f"{path}: expected a mapping with a 'joints' list")
    extra = sorted(input_files.field_name(k) for k in data if k not in _TOP)
    if extra:
        raise ModelError(f"{path}: unknown field(s) {', '.join(extra)} (known: {', '.join(_TOP)})")
    joints = data["joints"]
    if len(joints) != 6:
        raise ModelError(f"{path}: 'joints' must list 6 drives, found {len(joints)}")
    optional = HOMING_FIELDS + tuple(DRIVE_LIMIT_RANGES)
    cols: dict[str, list[float]] = {f: [] for f in _FIELDS + optional + STOP_FIELDS}
    brakes: list[float] = []
    names = []
    given: dict[int, float] = {}  # joint index -> max_torque, where the file gives one
    for i, j in enumerate(joints):
        if not isinstance(j, dict):
            raise ModelError(f"{path}: joints[{i}] must be a mapping")
        known = _FIELDS + optional + STOP_FIELDS + ("name", "brake", "max_torque")
        unknown = sorted(input_files.field_name(k) for k in j if k not in known)
        if unknown:
            raise ModelError(f"{path}: joints[{i}]: unknown field(s) {', '.join(unknown)}")
        names.append(str(j.get("name", f"joint{i + 1}")))
        for f in _FIELDS:
            if f not in j:
                raise ModelError(f"{path}: joints[{i}] lacks field '{f}'")
            v = _number(path, f"joints[{i}].{f}", j[f], RANGES[f])
            if f == "encoder_counts" and v != round(v):
                raise ModelError(f"{path}: joints[{i}].encoder_counts = {v:g} must be a whole number of counts")
            cols[f].append(v)
        for f in HOMING_FIELDS:
            v = _number(path, f"joints[{i}].{f}", j.get(f, HOMING_DEFAULTS[f]), HOMING_RANGES[f])
            cols[f].append(v)
        for f, bounds in DRIVE_LIMIT_RANGES.items():
            cols[f].append(_number(path, f"joints[{i}].{f}", j.get(f, DRIVE_LIMIT_DEFAULTS[f]), bounds))
        _check_homing(path, i, {f: cols[f][-1] for f in _FIELDS + HOMING_FIELDS})
        for f in STOP_FIELDS:
            default = STOP_DEFAULTS.get(f, 2.0 * cols["acceleration"][-1])
            cols[f].append(_number(path, f"joints[{i}].{f}", j.get(f, default), STOP_RANGES[f]))
        _check_stop(
            path, i, cols["quick_stop_option"][-1], cols["quick_stop_deceleration"][-1], cols["acceleration"][-1]
        )
        brakes.append(_brake(path, i, j.get("brake")))
        if "max_torque" in j:
            t = _number(path, f"joints[{i}].max_torque", j["max_torque"], MAX_TORQUE_RANGE)
            if t > 65.535 * cols["effort"][-1]:
                raise ModelError(
                    f"{path}: joints[{i}].max_torque = {t:g} N m is beyond what 0x6072 can hold (65.535 x the effort)"
                )
            given[i] = t
    g = data.get("gripper")
    if not isinstance(g, dict):
        raise ModelError(f"{path}: 'gripper' needs numeric stroke, force_limit, velocity")
    unknown = sorted(input_files.field_name(k) for k in g if k not in GRIPPER_RANGES)
    if unknown:
        raise ModelError(f"{path}: gripper: unknown field(s) {', '.join(unknown)}")
    missing = [k for k in GRIPPER_RANGES if k not in g]
    if missing:
        raise ModelError(f"{path}: 'gripper' lacks {', '.join(missing)}")
    grip = GripperParameters(*(_number(path, f"gripper.{k}", g[k], r) for k, r in GRIPPER_RANGES.items()))
    arrays = {f: np.array(v) for f, v in cols.items()}
    arrays["homing_method"] = arrays["homing_method"].astype(np.int64)
    arrays["quick_stop_option"] = arrays["quick_stop_option"].astype(np.int64)
    max_torque = None
    if given:
        max_torque = arrays["effort"].copy()
        for i, t in given.items():
            max_torque[i] = t
    return DriveParameters(
        tuple(names), **arrays, gripper=grip, brake_engage_delay=np.array(brakes), max_torque=max_torque
    )


def _check_stop(path: Path, i: int, option: float, decel: float, acceleration: float) -> None:
    """A joint's quick-stop option code (one the drives' ramp implements) and a deceleration no gentler than the
    joint's planning acceleration (a quick stop slower than a normal stop would lengthen every stop)."""
    where = f"{path}: joints[{i}]"
    if option != round(option) or int(option) not in QUICK_STOP_OPTIONS:
        raise ModelError(f"{where}.quick_stop_option = {option:g} is not one of 1, 2, 5, 6 (0x605A: ramp, then stop)")
    if decel < acceleration:
        raise ModelError(
            f"{where}.quick_stop_deceleration = {decel:g} rad/s^2 is below the joint's acceleration limit "
            f"{acceleration:g}"
        )


def _brake(path: Path, i: int, value: object) -> float:
    """A joint's ``brake`` entry: None (no brake) or ``{engage_delay_ms: ...}``; the engage delay in s (NaN: none)."""
    if value is None:
        return float("nan")
    where = f"{path}: joints[{i}].brake"
    if not isinstance(value, dict) or "engage_delay_ms" not in value:
        raise ModelError(f"{where} must be a mapping with engage_delay_ms (or left out: no brake)")
    unknown = sorted(input_files.field_name(k) for k in value if k not in BRAKE_RANGES)
    if unknown:
        raise ModelError(f"{where}: unknown field(s) {', '.join(unknown)}")
    return 1e-3 * _number(
        path, f"joints[{i}].brake.engage_delay_ms", value["engage_delay_ms"], BRAKE_RANGES["engage_delay_ms"]
    )


def _check_homing(path: Path, i: int, j: dict[str, float]) -> None:
    """A joint's homing fields against CiA 402's methods and the joint's own speed and acceleration limits."""
    where = f"{path}: joints[{i}]"
    method = j["homing_method"]
    if method != round(method) or int(method) not in HOMING_METHODS:
        raise ModelError(f"{where}.homing_method = {method:g} is not a CiA 402 homing method (1-14, 17-30, 33-35, 37)")
    for f in ("homing_switch_speed", "homing_zero_speed"):
        if j[f] > j["velocity"]:
            raise ModelError(f"{where}.{f} = {j[f]:g} rad/s is above the joint's velocity limit {j['velocity']:g}")
    if j["homing_acceleration"] > j["acceleration"]:
        raise ModelError(
            f"{where}.homing_acceleration = {j['homing_acceleration']:g} rad/s^2 is above the joint's "
            f"acceleration limit {j['acceleration']:g}"
        )


def _number(path: Path, where: str, value: object, bounds: tuple[float, float]) -> float:
    """A finite number within ``bounds`` (bools and strings refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f"{path}: {where} = {input_files.describe(value)} is not a number")
    v = float(value)
    lo, hi = bounds
    if not (np.isfinite(v) and lo <= v <= hi):
        raise ModelError(f"{path}: {where} = {v:g} is outside the plausible range [{lo:g}, {hi:g}]")
    return v

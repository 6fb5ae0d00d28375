"""The CAN settings of a scenario (block ``can``; :class:`kejia_arm.control.scenario.Scenario` holds them)."""

# no "from __future__ import annotations": Drake's yaml_load_typed reads the field types at run time
from dataclasses import dataclass, field


@dataclass
class CanSettings:
    """The CAN transport of ``driver: can`` (read by ``kejia_arm.control.can.master``).

    ``interface`` is any python-can interface name (``pcan``, ``kvaser``, ``ixxat``, ``gs_usb``,
    ``socketcan``, ``slcan``, ``vector``, ``virtual``, ``udp_multicast``, ...; "" = the one python-can's
    configuration names: ``config_file`` or python-can's usual files and ``CAN_*`` variables, section
    ``config_context``), ``channel`` its channel (``can0``, ``PCAN_USBBUS1``, ``/dev/ttyACM0``, a virtual
    channel name), ``bitrate`` in bit/s (for socketcan: checked against the link's), ``options`` further
    python-can keyword arguments (values read as python-can reads its configuration file: ``"1"`` -> 1,
    ``"true"`` -> True), ``detect``: refuse at load an adapter python-can cannot find on this machine.
    ``cycle_hz`` is the SYNC / PDO cycle rate, ``node_ids`` the CANopen node ids of joints 1..6, ``eds``
    the drive's EDS file ("" = the one in the repository), ``mode`` the CiA 402 mode (``cst`` torque or
    ``csp`` position), ``heartbeat_ms`` the producer heartbeat time the interface configures and supervises.
    ``home_offset``: no longer read (refused when given): the home offset 0x607C has one source, the drive
    parameter file's ``home_offset`` (rad per joint), converted to counts once. ``require_homed``: enable no
    drive while a joint's drive does not report homed (0x2011); ``home_before_run``: first home (each joint's
    method from the drive parameter file) ``home_joints`` (empty = those not homed). A run that recovers from
    faults ends on the ``recovery_max_faults``-th fault within ``recovery_window_s`` s of station time, or when
    a cause has not cleared within ``recovery_wait_s`` s. ``rpdo_cst`` (the joints' RPDO1 in cst),
    ``rpdo_csp_ff`` (the joints' RPDO1 in csp: target position 0x607A + torque offset 0x60B2), ``rpdo_csp``
    (the gripper's RPDO2), ``tpdo1``, ``tpdo2``:
    the objects mapped, by EDS name or index ("Statusword", "0x6041", "0x607D.1"); empty = the default maps
    (``kejia_arm.control.can.canopen_drive``; without the SYNC echo where the EDS has no 0x2010).
    ``freshness``: how a TPDO is known to answer this cycle's SYNC: ``echo`` (0x2010 in both TPDOs),
    ``timing`` (received after the SYNC, before the deadline), ``auto`` (echo where mapped).
    The adapter, the PDO maps (against the EDS) and the bus load (against its bound) are checked when the
    scenario loads (``driver: can``), before anything is opened.
    """

    interface: str = "virtual"
    channel: str = "kejia0"
    bitrate: int = 1_000_000
    options: dict[str, str] = field(default_factory=dict)
    config_file: str = ""
    config_context: str = ""
    detect: bool = True
    cycle_hz: float = 250.0
    node_ids: list[int] = field(default_factory=lambda: [1, 2, 3, 4, 5, 6])
    eds: str = ""
    mode: str = "cst"
    heartbeat_ms: int = 100
    timeout_s: float = 2.0
    home_offset: list[int] = field(default_factory=list)
    require_homed: bool = True
    home_before_run: bool = False
    home_joints: list[int] = field(default_factory=list)
    recovery_window_s: float = 30.0
    recovery_max_faults: int = 2
    recovery_wait_s: float = 5.0
    rpdo_cst: list[str] = field(default_factory=list)
    rpdo_csp: list[str] = field(default_factory=list)
    rpdo_csp_ff: list[str] = field(default_factory=list)
    tpdo1: list[str] = field(default_factory=list)
    tpdo2: list[str] = field(default_factory=list)
    freshness: str = "auto"

"""Parameter snapshots: upload into a CiA 306 DCF, read back, compare, restore.

The simulated drives run in this process on python-can's virtual bus; a separate canopen master takes the
snapshots. The DCF is checked as text (a ``ParameterValue=`` per uploaded object, negative numbers kept),
the diff against values changed by SDO, the restore by what the drive reads back afterwards and by the SDO
downloads in the CAN log (none to a read-only object). The CLI runs from a temporary folder.
"""

from __future__ import annotations

import configparser
import copy
import itertools
import json
import os
import subprocess
import sys
import time

import can
import pytest

from kejia_arm.control.can import parameter_snapshot as ps
from kejia_arm.control.can.can_transport import BusConfig
from kejia_arm.errors import InputError

pytestmark = pytest.mark.timeout(300)
_chan = itertools.count()


@pytest.fixture
def drives():
    from kejia_arm.control.hil.simulated_drives import SimulatedDrives
    from kejia_arm.control.scenario import default_scenario
    from kejia_arm.system.kinematics.dh import HOME_Q

    channel = f"snap-{os.getpid()}-{next(_chan)}-{time.monotonic_ns()}"
    d = SimulatedDrives(can.Bus(interface="virtual", channel=channel), copy.deepcopy(default_scenario()), q0=HOME_Q)
    d.start()
    yield BusConfig("virtual", channel, 1_000_000)
    d.stop()


def _sdo_downloads(log) -> list[tuple[int, int, int]]:
    """(node, index, subindex) of every SDO download request in the log."""
    out = []
    for m in can.ASCReader(str(log)):
        d = bytes(m.data)
        if 0x601 <= m.arbitration_id <= 0x67F and len(d) == 8 and d[0] >> 5 == 1:
            out.append((m.arbitration_id - 0x600, int.from_bytes(d[1:3], "little"), d[3]))
    return out


def test_a_snapshot_round_trips_through_its_dcf(drives, tmp_path):
    """Every readable object of the EDS is uploaded and written with a ParameterValue; read back, the file
    holds the same values (the negative 0x607D.1 and 0x6064 of joint 3 included)."""

    def work(nodes):
        return ps.take_snapshot(nodes[3])

    snap = ps.on_network(drives, (3,), work)
    readable = [v for v in ps._variables(snap.od) if v.access_type in ps.READABLE]
    assert not snap.refused and len(snap.values) == len(readable) > 100
    assert snap.values[(0x607D, 1)] < 0 and snap.values[(0x6064, 0)] < 0  # joint 3 sits at -1.658 rad
    path = ps.write_dcf(snap, tmp_path / "node3.dcf", bitrate=1_000_000)
    cfg = configparser.RawConfigParser()
    cfg.optionxform = str
    cfg.read(path)
    assert cfg.get("DeviceComissioning", "NodeID") == "3" and cfg.get("DeviceComissioning", "Baudrate") == "1000"
    assert cfg.get("607Dsub1", "ParameterValue") == str(snap.values[(0x607D, 1)])
    assert cfg.get("607F", "ParameterValue") == f"0x{snap.values[(0x607F, 0)]:X}"
    with_value = [s for s in cfg.sections() if cfg.has_option(s, "ParameterValue")]
    assert len(with_value) == len(snap.values)
    back = ps.read_dcf(path)
    assert back.node == 3 and ps.diff_snapshots(snap, back) == [] and back.values == snap.values
    with pytest.raises(InputError, match="exists; not overwriting"):
        ps.write_dcf(snap, path)


def test_change_one_parameter_diff_names_it_restore_and_the_diff_is_empty(drives, tmp_path):
    log = tmp_path / "params.asc"

    def work(nodes):
        n = nodes[2]
        before = ps.read_dcf(ps.write_dcf(ps.take_snapshot(n), tmp_path / "node2.dcf"))
        n.sdo[0x607F].raw = 123_456
        changed = ps.diff_snapshots(before, ps.take_snapshot(n))
        report = ps.restore_snapshot(n, before)
        after = ps.diff_snapshots(before, ps.take_snapshot(n))
        return before, changed, report, after, int(n.sdo[0x607F].raw)

    before, changed, report, after, value = ps.on_network(drives, (2,), work, log_path=log)
    assert [(c.key, c.old, c.new) for c in changed] == [((0x607F, 0), before.values[(0x607F, 0)], 123_456)]
    assert changed[0].label == "0x607F Max profile velocity"
    assert report.ok and not report.mismatched and not report.refused
    assert after == [] and value == before.values[(0x607F, 0)]
    downloads = _sdo_downloads(log)
    assert (2, 0x607F, 0) in downloads
    ro = {(v.index, v.subindex) for v in ps._variables(before.od) if v.access_type in ("ro", "const")}
    assert not [d for d in downloads if (d[1], d[2]) in ro]  # nothing read-only was written
    assert not [d for d in downloads if d[1] in ps.NOT_PARAMETERS]  # nor a controlword, set-point, history
    # the mapping count of each PDO went to 0 before its entries were written, and back after them
    maps = [d for d in downloads if d[1] == 0x1600]
    assert maps[0][2] == 0 and maps[-1][2] == 0 and len(maps) == 10


def test_restore_refuses_read_only_objects_and_reports_what_does_not_take(drives, tmp_path):
    def work(nodes):
        n = nodes[4]
        snap = ps.take_snapshot(n)
        snap.values[(0x1018, 4)] += 1  # another serial number: read-only
        snap.values[(0x6098, 0)] = 36  # a reserved homing method: the drive refuses it
        return ps.restore_snapshot(n, snap), int(n.sdo[0x1018][4].raw), int(n.sdo[0x6098].raw)

    report, serial, method = ps.on_network(drives, (4,), work)
    assert not report.ok
    assert [m.split(":")[0] for m in report.refused] == ["0x1018.4 Identity object / Serial number"]
    assert [m.split(":")[0] for m in report.mismatched] == ["0x6098 Homing method"]
    assert "download refused" in report.mismatched[0]
    assert serial == 0x4B4A0004 and method == 37


def test_restore_refuses_an_enabled_drive(drives):
    from kejia_arm.control.can.cia402 import CW_ENABLE_OPERATION, CW_SHUTDOWN, CW_SWITCH_ON

    def work(nodes):
        n = nodes[5]
        snap = ps.take_snapshot(n)
        n.sdo[0x6060].raw = 8
        n.sdo[0x607A].raw = int(n.sdo[0x6064].raw)
        for cw in (CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE_OPERATION):
            n.sdo[0x6040].raw = cw
        try:
            with pytest.raises(InputError, match="node 5 is OPERATION ENABLED; disable it"):
                ps.restore_snapshot(n, snap)
        finally:
            n.sdo[0x6040].raw = 0

    ps.on_network(drives, (5,), work)


def _cli(cwd, *argv):
    return subprocess.run(
        [sys.executable, "-m", "kejia_arm.cli", "drives", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def test_the_cli_from_another_folder(tmp_path):
    """snapshot into a new folder, refused the second time, diff of two files and against the live drive,
    restore; the simulated drives are started for each command (their parameters are the power-up ones)."""
    r = _cli(tmp_path, "snapshot", "--nodes", "1,6", "--out", "snaps/a", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert [n["node"] for n in data["nodes"]] == [1, 6] and all(n["refused"] == 0 for n in data["nodes"])
    assert (tmp_path / "snaps/a/node1.dcf").is_file() and (tmp_path / "snaps/a/node6.dcf").is_file()
    mtime = (tmp_path / "snaps/a/node1.dcf").stat().st_mtime_ns
    r = _cli(tmp_path, "snapshot", "--nodes", "1", "--out", "snaps/a")
    assert r.returncode == 1 and "exists; not overwriting" in r.stderr.splitlines()[-1]
    assert (tmp_path / "snaps/a/node1.dcf").stat().st_mtime_ns == mtime
    r = _cli(tmp_path, "diff", "snaps/a/node1.dcf", "snaps/a/node6.dcf", "--json")
    changed = {c["object"] for c in json.loads(r.stdout)["changes"]}
    assert r.returncode == 0 and {"0x1018.4", "0x1400.1", "0x607F.0"} <= changed  # joint 6: 3 rad/s, joint 1: 2
    r = _cli(tmp_path, "diff", "snaps/a/node1.dcf")
    assert r.returncode == 0 and "0 object(s) differ" in r.stdout, r.stdout + r.stderr
    r = _cli(tmp_path, "restore", "snaps/a/node6.dcf", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["nodes"][0]["ok"], r.stderr
    r = _cli(tmp_path, "diff", "snaps/a/missing.dcf")
    assert r.returncode == 1 and "no such snapshot file" in r.stderr.splitlines()[-1]

"""The real-time set-up's CPU latency request (PM QoS through /dev/cpu_dma_latency), on a stand-in file."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from kejia_arm.control.can.realtime import RealtimeSetup, hold_cpu_latency


def _open_paths() -> set[str]:
    out = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            out.add(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            pass
    return out


def test_the_request_is_the_bound_as_a_native_32_bit_integer(tmp_path: Path) -> None:
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    fd, why = hold_cpu_latency(7, str(dev))
    assert why is None and fd is not None
    os.close(fd)
    assert dev.read_bytes() == (7).to_bytes(4, sys.byteorder, signed=True)


@pytest.mark.parametrize("bad", [-1, 2**31])
def test_a_bound_outside_the_kernels_range_is_refused(bad: int) -> None:
    with pytest.raises(ValueError, match="latency bound"):
        hold_cpu_latency(bad, "/nonexistent")


def test_a_missing_device_is_a_note_not_an_error(tmp_path: Path) -> None:
    fd, why = hold_cpu_latency(0, str(tmp_path / "absent"))
    assert fd is None and why is not None and "not writable" in why


def test_the_setup_holds_the_request_while_entered_and_drops_it_at_exit(tmp_path: Path) -> None:
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    rt = RealtimeSetup(fifo=False, lock=False, latency_device=str(dev)).enter()
    try:
        assert rt.cpu_latency_held and str(dev) in _open_paths()
        assert dev.read_bytes() == (0).to_bytes(4, sys.byteorder, signed=True)
    finally:
        rt.exit()
    assert not rt.cpu_latency_held and str(dev) not in _open_paths()


def test_no_request_when_none_is_asked(tmp_path: Path) -> None:
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    with RealtimeSetup(fifo=False, lock=False, cpu_latency_us=None, latency_device=str(dev)) as rt:
        assert not rt.cpu_latency_held
    assert dev.read_bytes() == b""


def test_the_bound_from_the_environment() -> None:
    from kejia_arm.control.can.realtime import cpu_latency_from_env

    assert cpu_latency_from_env({}) == 0
    assert cpu_latency_from_env({"KEJIA_CPU_LATENCY_US": " 25 "}) == 25
    assert cpu_latency_from_env({"KEJIA_CPU_LATENCY_US": "off"}) is None
    for bad in ("-3", "fast", "1e3", str(2**31)):
        with pytest.raises(ValueError, match="KEJIA_CPU_LATENCY_US"):
            cpu_latency_from_env({"KEJIA_CPU_LATENCY_US": bad})

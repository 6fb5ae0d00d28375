"""The simulated drives' split link (``kejialink://``): the host's bytes reach the adapter by its socket, the
adapter's reach the host by the pty, through python-can's own slcan bus; the plain pty still works both ways."""

from __future__ import annotations

import contextlib
import time

import can
import numpy as np
import pytest

from kejia_arm.control.can.can_transport import BusConfig, open_bus
from kejia_arm.control.can.protocol_kejialink import link_url, parse_link_url
from kejia_arm.control.hil.slcan_emulator import SlcanAdapterBus

WAIT_S = 10.0  # a safety net only: every wait ends as soon as what it waits for is there


def _frames(rng: np.random.Generator, n: int) -> list[can.Message]:
    out = []
    for _ in range(n):
        dlc = int(rng.integers(0, 9))
        out.append(
            can.Message(arbitration_id=int(rng.integers(0, 0x800)), is_extended_id=False, data=rng.bytes(dlc))
        )
    return out


def _recv_all(bus: can.BusABC, n: int) -> list[can.Message]:
    got: list[can.Message] = []
    end = time.monotonic() + WAIT_S
    while len(got) < n and time.monotonic() < end:
        m = bus.recv(0.2)
        if m is not None and not m.is_error_frame:
            got.append(m)
    return got


def _same(a: list[can.Message], b: list[can.Message]) -> bool:
    return [(m.arbitration_id, bytes(m.data)) for m in a] == [(m.arbitration_id, bytes(m.data)) for m in b]


def _both_ways(host: can.BusABC, adapter: SlcanAdapterBus, rng: np.random.Generator, n: int) -> None:
    """``n`` seeded frames from the host to the adapter and ``n`` back, each side receiving them in order, unchanged."""
    out = _frames(rng, n)
    for m in out:
        host.send(m)
    assert _same(_recv_all(adapter, len(out)), out)
    back = _frames(rng, n)
    for m in back:
        adapter.send(m)
    assert _same(_recv_all(host, len(back)), back)


def test_url_round_trip_and_refusals() -> None:
    rng = np.random.default_rng(7)
    alphabet = np.array(list("abcXYZ019-_./"))
    for _ in range(2000):
        a = "/" + "".join(rng.choice(alphabet, int(rng.integers(1, 30))))
        b = "/" + "".join(rng.choice(alphabet, int(rng.integers(1, 30))))
        assert parse_link_url(link_url(a, b)) == (a, b)
    for bad in ("/dev/pts/3", "socket://x:1", "kejialink:///dev/pts/3", "kejialink:///dev/pts/3?tx=", "kejialink://?tx=/s"):
        with pytest.raises(ValueError):
            parse_link_url(bad)
    for a, b in (("/dev/pts/3@115200", "/s"), ("/dev/pts/3", "/tmp/a@b"), ("/dev/pts?3", "/s")):
        with pytest.raises(ValueError):
            link_url(a, b)


@pytest.mark.parametrize("split", [True, False], ids=["split", "pty"])
def test_frames_both_ways(split: bool) -> None:
    """200 seeded frames each way, in order and unchanged; over the split link not one host byte through the pty,
    over the plain pty not one through the socket."""
    adapter = SlcanAdapterBus()
    host = open_bus(BusConfig("slcan", adapter.link_url if split else adapter.tty_path, 1_000_000))
    try:
        _both_ways(host, adapter, np.random.default_rng(11 if split else 12), 200)
        if split:
            assert adapter.bytes_from_socket > 0 and adapter.bytes_from_pty == 0
        else:
            assert adapter.bytes_from_pty > 0 and adapter.bytes_from_socket == 0
    finally:
        host.shutdown()
        adapter.shutdown()


def test_second_host_after_the_first_closed() -> None:
    """A host that closes its port is forgotten; the next one is heard (a bring-up, then the run)."""
    adapter = SlcanAdapterBus()
    try:
        for k in range(3):
            host = open_bus(BusConfig("slcan", adapter.link_url, 1_000_000))
            m = can.Message(arbitration_id=0x600 + k, is_extended_id=False, data=bytes([k] * 8))
            host.send(m)
            assert _same(_recv_all(adapter, 1), [m])
            host.shutdown()
        assert adapter.bytes_from_pty == 0
    finally:
        adapter.shutdown()


def test_unplugged_adapter_fails_the_hosts_write() -> None:
    """Pulling the adapter out ends the link both ways: the host's next write fails (the socket's end is closed) and
    its read does too (the pty), each as python-can's error, not a hang."""
    adapter = SlcanAdapterBus()
    host = open_bus(BusConfig("slcan", adapter.link_url, 1_000_000))
    try:
        adapter.close_adapter()
        with pytest.raises(can.CanError):
            for _ in range(100):  # the first write after the close may still be taken by the kernel's buffer
                host.send(can.Message(arbitration_id=0x80, is_extended_id=False, data=b""))
        with pytest.raises(can.CanError):
            host.recv(1.0)
    finally:
        with contextlib.suppress(can.CanError):  # its closing "C" line cannot go out either (as over a pty)
            host.shutdown()
        adapter.shutdown()


def test_missing_socket_is_a_one_line_error(tmp_path) -> None:  # noqa: ANN001
    from kejia_arm.errors import TransportError

    adapter = SlcanAdapterBus()
    try:
        url = link_url(adapter.tty_path, str(tmp_path / "nothing.sock"))
        with pytest.raises(TransportError, match="could not connect") as e:
            open_bus(BusConfig("slcan", url, 1_000_000))
        assert "\n" not in str(e.value)
    finally:
        adapter.shutdown()


def test_no_socket_leaves_the_pty_both_ways(monkeypatch) -> None:
    """Where no socket can be made (here: no room for its folder), the adapter says why and its link is the pty, which
    still carries frames both ways."""
    import kejia_arm.control.hil.slcan_emulator as emu

    def no_room(**_kw):  # noqa: ANN003, ANN202
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(emu.tempfile, "mkdtemp", no_room)
    adapter = SlcanAdapterBus()
    try:
        assert adapter.link_url == adapter.tty_path and "No space left" in adapter.link_note
        host = open_bus(BusConfig("slcan", adapter.link_url, 1_000_000))
        try:
            _both_ways(host, adapter, np.random.default_rng(13), 50)
            assert adapter.bytes_from_pty > 0 and adapter.bytes_from_socket == 0
        finally:
            host.shutdown()
    finally:
        adapter.shutdown()


def test_a_folder_too_deep_for_a_socket_leaves_the_pty(monkeypatch, tmp_path) -> None:  # noqa: ANN001
    """A temporary folder whose path is too long for a Unix socket (108 bytes on Linux): the pty; the folder gone."""
    import kejia_arm.control.hil.slcan_emulator as emu

    deep = tmp_path / ("d" * 120)
    monkeypatch.setattr(emu.tempfile, "mkdtemp", lambda **_kw: (deep.mkdir(), str(deep))[1])
    adapter = SlcanAdapterBus()
    try:
        assert adapter.link_url == adapter.tty_path and adapter.link_note
        assert not deep.exists()
    finally:
        adapter.shutdown()

"""The host's end of the simulated drives' slcan link: a pyserial port opened by URL (``kejialink://``).

pyserial finds a ``protocol_<name>`` module for a ``<name>://`` URL in the packages listed in
``serial.protocol_handler_packages`` (``kejia_arm.control.can`` is added by :func:`register`). The URL::

    kejialink:///dev/pts/N?tx=/path/to/adapter.sock

names the pty the adapter's lines come from (read as any tty is, by pyserial's POSIX port) and the Unix
stream socket the host's bytes go to. Why two paths: a USB serial adapter's two directions differ. What the
host writes reaches the device inside the host's own ``write`` (the driver submits it); what the device sends
reaches the host through the tty layer, which hands received bytes to its reader through a kernel worker
thread. A pty pair has that worker in *both* directions, so the simulated drives' process would wait for a
kernel worker to see each SYNC, a hop no real drive has (it reads the wire). Over a socket the host's write
wakes the adapter's reader from the write itself. The adapter's lines still come through the pty's worker,
as a real adapter's do. ``kejia-arm drives`` offers this URL as its ``channel``; its ``tty`` (the plain pty,
both directions through the tty layer) stays open to any slcan master.
"""

from __future__ import annotations

import socket
from typing import Any
from urllib.parse import parse_qs, urlsplit

import serial
from serial.serialposix import Serial as PosixSerial

#: the URL scheme
SCHEME = "kejialink"
#: the package that holds this module, as pyserial's handler search wants it
PACKAGE = __name__.rpartition(".")[0]


def register() -> None:
    """Let ``serial.serial_for_url`` open ``kejialink://`` URLs (idempotent)."""
    if PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(PACKAGE)


def link_url(tty_path: str, socket_path: str) -> str:
    """The URL of the link whose adapter writes to ``tty_path`` and reads the host from ``socket_path``."""
    if "@" in tty_path or "@" in socket_path or "?" in tty_path:
        # python-can's slcan takes "channel@baud"; a '?' would end the path
        raise ValueError(f"link paths may not hold '@' or '?': {tty_path!r}, {socket_path!r}")
    return f"{SCHEME}://{tty_path}?tx={socket_path}"


def parse_link_url(url: str) -> tuple[str, str]:
    """(pty path, socket path) of a ``kejialink://`` URL; ValueError naming what is wrong."""
    parts = urlsplit(url)
    if parts.scheme.lower() != SCHEME:
        raise ValueError(f"not a {SCHEME}:// URL: {url!r}")
    tx = parse_qs(parts.query).get("tx", [])
    if not parts.path or len(tx) != 1 or not tx[0]:
        raise ValueError(f"{url!r}: expected {SCHEME}:///dev/pts/N?tx=/path/to/socket")
    return parts.path, tx[0]


class Serial(PosixSerial):
    """pyserial's POSIX port on the pty, with ``write`` going to the adapter's socket instead."""

    _sock: socket.socket | None = None

    def open(self) -> None:
        try:
            tty_path, sock_path = parse_link_url(str(self._port))
        except ValueError as e:
            raise serial.SerialException(str(e)) from None
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(sock_path)
        except OSError as e:
            sock.close()
            raise serial.SerialException(f"could not connect to {sock_path}: {e.strerror or e}") from None
        url: Any = getattr(self, "portstr")  # noqa: B009 - pyserial's attribute has no type mypy can see
        self.portstr = tty_path  # pyserial's open takes the device from portstr
        try:
            super().open()
        except BaseException:
            sock.close()
            raise
        finally:
            self.portstr = url
        self._sock = sock

    def write(self, data: Any) -> int:
        if not self.is_open or self._sock is None:
            raise serial.PortNotOpenError()
        view = memoryview(serial.to_bytes(data))
        try:
            while view:
                view = view[self._sock.send(view, socket.MSG_NOSIGNAL) :]
        except OSError as e:  # the adapter pulled out (its end closed)
            raise serial.SerialException(f"write failed: {e.strerror or e}") from None
        return len(data)

    def flush(self) -> None:
        """Nothing is ever written to the tty, and the socket has no drain: what was written is with the adapter."""
        if not self.is_open:
            raise serial.PortNotOpenError()

    @property
    def out_waiting(self) -> int:
        return 0

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        super().close()

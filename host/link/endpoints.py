"""Serial endpoints of the real-time link emulator: non-blocking byte pipes to one host
program each. ``make_endpoint(spec)`` opens one from a spec string:

- ``pty``: a new pty (its slave path is the label), for any program that opens a tty;
- ``open:PATH``: an existing tty or pty (the native firmware's radio pty, QEMU's
  ``-serial pty``, a USB serial adapter);
- ``tcp-server:PORT`` / ``tcp-server:HOST:PORT`` (PORT 0 picks a free one) or
  ``tcp-client:HOST:PORT`` (for QEMU's ``-serial tcp:HOST:PORT,server=on``).

Every endpoint has ``label``, ``dropped_bytes``, ``fileobjs()`` (what to select on),
``on_readable(fobj) -> bytes``, ``write(bytes)`` and ``close()``.
Example: ``make_endpoint("tcp-server:0").label`` is ``"tcp-server:127.0.0.1:NNNNN"``.
"""

from __future__ import annotations

import os
import socket
import time
import tty
from typing import Any

#: Bytes a pty endpoint keeps for a reader that does not read (older ones are dropped).
PTY_PENDING_MAX_BYTES = 65536
#: Bytes read from an endpoint at a time.
READ_CHUNK_BYTES = 4096
#: Seconds between a TCP client's connection attempts (and its connect timeout).
TCP_RETRY_S = 0.2


class PtyEndpoint:
    """A new pty: the host program opens its slave (the label); we keep the master."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.label = os.ttyname(self.slave)
        self._pending = bytearray()
        self.dropped_bytes = 0

    def fileobjs(self) -> list[Any]:
        return [self.master]

    def on_readable(self, fobj: Any) -> bytes:
        try:
            return os.read(self.master, READ_CHUNK_BYTES)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:  # EIO when no one has the slave open
            return b""

    def write(self, data: bytes) -> None:
        self._pending += data
        if len(self._pending) > PTY_PENDING_MAX_BYTES:  # nobody reads: keep the newest bytes only
            cut = len(self._pending) - PTY_PENDING_MAX_BYTES
            self.dropped_bytes += cut
            del self._pending[:cut]
        while self._pending:
            try:
                n = os.write(self.master, self._pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.dropped_bytes += len(self._pending)
                self._pending.clear()
                return
            del self._pending[:n]

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class TtyEndpoint(PtyEndpoint):
    """An existing serial device or pty opened by path (e.g. the native firmware's
    radio pty, QEMU's ``-serial pty``, or a USB serial adapter)."""

    def __init__(self, path: str) -> None:
        try:
            fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise ValueError(f"endpoint open:{path}: {exc.strerror}") from None
        if os.isatty(fd):
            tty.setraw(fd)
        self.master = fd
        self.slave = -1
        self.label = f"open:{path}"
        self._pending = bytearray()
        self.dropped_bytes = 0

    def close(self) -> None:
        try:
            os.close(self.master)
        except OSError:
            pass


class TcpEndpoint:
    """TCP server (accepts one client at a time) or client (connects, retries)."""

    def __init__(self, spec: str) -> None:
        self.dropped_bytes = 0
        self.conn: socket.socket | None = None
        self.listener: socket.socket | None = None
        parts = spec.split(":")
        if parts[0] == "tcp-server" and len(parts) in (2, 3):
            host = "127.0.0.1" if len(parts) == 2 else parts[1]
            port = _port(parts[-1], spec)
            self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.listener.bind((host, port))
            self.listener.listen(1)
            self.listener.setblocking(False)
            self.label = f"tcp-server:{host}:{self.listener.getsockname()[1]}"
        elif parts[0] == "tcp-client" and len(parts) == 3:
            self.addr = (parts[1], _port(parts[2], spec))
            try:  # a server that is not up yet is retried; a host that does not exist is bad input
                socket.getaddrinfo(parts[1], self.addr[1], type=socket.SOCK_STREAM)
            except socket.gaierror as exc:
                raise ValueError(f"endpoint {spec!r}: cannot resolve host {parts[1]!r} ({exc.strerror})") from None
            self.label = f"tcp-client:{parts[1]}:{self.addr[1]}"
            self._next_try = 0.0
        else:
            raise ValueError(f"endpoint {spec!r}: expected pty, open:PATH, tcp-server:PORT, "
                             "tcp-server:HOST:PORT or tcp-client:HOST:PORT")

    def poll_connect(self) -> bool:
        """Client: try to connect if not connected. Returns True when it connected now."""
        if self.listener is not None or self.conn is not None:
            return False
        now = time.monotonic()
        if now < self._next_try:
            return False
        self._next_try = now + TCP_RETRY_S
        try:
            c = socket.create_connection(self.addr, timeout=TCP_RETRY_S)
        except OSError:
            return False
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        c.setblocking(False)
        self.conn = c
        return True

    def fileobjs(self) -> list[Any]:
        out: list[Any] = []
        if self.listener is not None:
            out.append(self.listener)
        if self.conn is not None:
            out.append(self.conn)
        return out

    def on_readable(self, fobj: Any) -> bytes:
        if fobj is self.listener:
            try:
                c, _ = self.listener.accept()
            except OSError:
                return b""
            if self.conn is not None:
                self.conn.close()
            c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            c.setblocking(False)
            self.conn = c
            return b""
        try:
            data = fobj.recv(READ_CHUNK_BYTES)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:
            self._drop_conn()
        return data

    def _drop_conn(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            except OSError:
                pass
        self.conn = None

    def write(self, data: bytes) -> None:
        if self.conn is None:
            self.dropped_bytes += len(data)
            return
        try:
            self.conn.sendall(data)
        except (BlockingIOError, InterruptedError):
            self.dropped_bytes += len(data)
        except OSError:
            self.dropped_bytes += len(data)
            self._drop_conn()

    def close(self) -> None:
        self._drop_conn()
        if self.listener is not None:
            self.listener.close()


def _port(text: str, spec: str) -> int:
    try:
        p = int(text)
    except ValueError:
        raise ValueError(f"endpoint {spec!r}: port {text!r} is not a number") from None
    if not 0 <= p <= 65535:
        raise ValueError(f"endpoint {spec!r}: port {p} outside 0..65535")
    return p


def make_endpoint(spec: str) -> "PtyEndpoint | TcpEndpoint":
    """Open an endpoint from a spec: "pty" (a new pty; its path is the label),
    "open:PATH" (an existing tty/pty, e.g. the native firmware's radio pty),
    "tcp-server:PORT" (PORT 0 picks a free one), "tcp-server:HOST:PORT" or
    "tcp-client:HOST:PORT" (for QEMU's ``-serial tcp:HOST:PORT,server=on``)."""
    if spec == "pty":
        return PtyEndpoint()
    if spec.startswith("open:") and len(spec) > 5:
        return TtyEndpoint(spec[5:])
    return TcpEndpoint(spec)

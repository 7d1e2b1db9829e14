"""The ground side's stream transports (TCP, serial) and the one place an endpoint becomes a transport.

UDP lives in `udp` (shared with the simulated vehicle). Every transport is non-blocking, exposes
fileno() for select(), and never raises on a peer that went away: the loop keeps flying.
"""
from __future__ import annotations

import os
import socket
import termios
import tty

from .endpoint import Address, Endpoint, EndpointError, Transport
from .udp import UdpTransport

READ_BYTES = 65535
SERIAL_READ_BYTES = 4096
TCP_CONNECT_TIMEOUT_S = 5.0
TCP_SEND_TIMEOUT_S = 0.05


class TcpTransport:
    datagram = False

    def __init__(self, ep: Endpoint, timeout_s: float = TCP_CONNECT_TIMEOUT_S) -> None:
        self.description = str(ep)
        self.errors = 0
        self.closed = False
        self._idle_r, self._idle_w = socket.socketpair()  # selected on after the peer hung up: never readable
        try:
            self._sock = socket.create_connection((ep.host, ep.port), timeout=timeout_s)
        except OSError as exc:
            raise EndpointError(f"{ep}: cannot connect: {exc.strerror or exc} (is the TCP server up?)") from exc
        self._sock.setblocking(False)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def fileno(self) -> int:
        return self._idle_r.fileno() if self.closed else self._sock.fileno()

    def send(self, data: bytes) -> None:
        if self.closed:
            self.errors += 1
            return
        self._sock.setblocking(True)  # a frame is written whole or not at all
        self._sock.settimeout(TCP_SEND_TIMEOUT_S)
        try:
            self._sock.sendall(data)
        except OSError:
            self.errors += 1
        finally:
            self._sock.setblocking(False)

    def recv(self) -> list[tuple[bytes, object]]:
        out: list[tuple[bytes, object]] = []
        while not self.closed:
            try:
                data = self._sock.recv(READ_BYTES)
            except BlockingIOError:
                return out
            except OSError:
                data = b""
            if not data:  # the peer hung up: stop reading; the agent's telemetry watchdog takes over
                self.closed = True
                self.errors += 1
                return out
            out.append((data, None))
        return out

    def reply_to(self, source: object) -> None:
        pass

    def close(self) -> None:
        self._sock.close()
        self._idle_r.close()
        self._idle_w.close()


class SerialTransport:
    """A POSIX serial device in raw mode (termios), non-blocking."""

    datagram = False

    def __init__(self, ep: Endpoint) -> None:
        self.description = str(ep)
        self.errors = 0
        speed = getattr(termios, f"B{ep.baud}", None)
        if speed is None:
            raise EndpointError(f"{ep}: unsupported baud rate {ep.baud}")
        try:
            self._fd = os.open(ep.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise EndpointError(f"{ep}: cannot open serial device: {exc.strerror} (is it plugged in, and yours?)") from exc
        try:
            tty.setraw(self._fd)
            attrs = termios.tcgetattr(self._fd)
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(self._fd, termios.TCSANOW, attrs)
        except termios.error as exc:
            os.close(self._fd)
            raise EndpointError(f"{ep}: not a serial device: {exc}") from exc

    def fileno(self) -> int:
        return self._fd

    def send(self, data: bytes) -> None:
        view = memoryview(data)
        try:
            while view:  # a serial port may take a frame in pieces
                view = view[os.write(self._fd, view):]
        except BlockingIOError:
            self.errors += 1  # the port's buffer is full: this frame is dropped
        except OSError:  # unplugged (EIO): counted; the telemetry watchdog takes over
            self.errors += 1

    def recv(self) -> list[tuple[bytes, object]]:
        out: list[tuple[bytes, object]] = []
        while True:
            try:
                data = os.read(self._fd, SERIAL_READ_BYTES)
            except BlockingIOError:
                return out
            except OSError:
                self.errors += 1
                return out
            if not data:
                return out
            out.append((data, None))

    def reply_to(self, source: object) -> None:
        pass

    def close(self) -> None:
        os.close(self._fd)


def open_transport(ep: Endpoint, default_remote: Address | None = None) -> Transport:
    """The transport of an endpoint; `default_remote` is where a udpin endpoint sends before anyone spoke
    (PX4 SITL's fixed remote port)."""
    if ep.kind in ("udpin", "udpout"):
        return UdpTransport.from_endpoint(ep, default_remote)
    if ep.kind == "tcp":
        return TcpTransport(ep)
    return SerialTransport(ep)

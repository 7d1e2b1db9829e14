"""Byte transports for MAVLink endpoints named in pymavlink's conventions.

  udpin:HOST:PORT     bind and listen; reply to whoever spoke last (PX4's onboard link to us)
  udpout:HOST:PORT    send to HOST:PORT from an ephemeral port (what PX4 expects from a GCS)
  tcp:HOST:PORT       connect as a TCP client (PX4 SITL's tcp server, mavlink-router)
  /dev/ttyX[,BAUD]    a serial device (a flight controller on USB or a telemetry radio), default 57600

Every transport is non-blocking, exposes fileno() for select(), and never raises on a peer that
went away: the loop keeps flying.
"""
from __future__ import annotations

import errno
import os
import socket
import termios
import tty
from dataclasses import dataclass
from typing import Protocol

_MAX_DATAGRAM = 65535
DEFAULT_SERIAL_BAUD = 57600
SERIAL_READ_BYTES = 4096
TCP_CONNECT_TIMEOUT_S = 5.0
TCP_SEND_TIMEOUT_S = 0.05


class TransportError(ValueError):
    """A connection string that cannot be opened, with what to check."""


class Transport(Protocol):
    description: str

    errors: int  # send/receive failures, counted (the link keeps going)
    datagram: bool  # whole frames per read (UDP), or a byte stream (TCP, serial)

    def fileno(self) -> int: ...
    def send(self, data: bytes) -> None: ...
    def recv(self) -> list[tuple[bytes, object]]: ...  # (data, source)
    def reply_to(self, source: object) -> None: ...  # a valid frame came from source: answer there
    def close(self) -> None: ...


@dataclass(frozen=True)
class Endpoint:
    kind: str  # udpin | udpout | tcp | serial
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_SERIAL_BAUD

    def __str__(self) -> str:
        return f"{self.device},{self.baud}" if self.kind == "serial" else f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(text: str) -> Endpoint:
    """Parse a pymavlink-style connection string (see the module docstring)."""
    text = text.strip()
    if text.startswith("/") or text.startswith("COM"):
        device, _, baud = text.partition(",")
        try:
            return Endpoint("serial", device=device, baud=int(baud) if baud else DEFAULT_SERIAL_BAUD)
        except ValueError:
            raise TransportError(f"{text!r}: baud rate must be an integer, e.g. /dev/ttyACM0,921600") from None
    kind, sep, rest = text.partition(":")
    host, sep2, port = rest.rpartition(":")
    if kind not in ("udpin", "udpout", "udp", "tcp") or not sep or not sep2 or not host:
        raise TransportError(f"{text!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or /dev/DEVICE[,BAUD]")
    try:
        port_n = int(port)
    except ValueError:
        raise TransportError(f"{text!r}: port must be an integer") from None
    if not 0 < port_n < 65536:
        raise TransportError(f"{text!r}: port must be in 1..65535")
    return Endpoint("udpin" if kind == "udp" else kind, host=host, port=port_n)


class UdpTransport:
    datagram = True

    def __init__(self, ep: Endpoint) -> None:
        self.description = str(ep)
        self.errors = 0
        self._listening = ep.kind == "udpin"
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._remote: tuple[str, int] | None = None
        try:
            if ep.kind == "udpin":
                self._sock.bind((ep.host, ep.port))
            else:
                self._sock.bind(("0.0.0.0" if ep.host not in ("127.0.0.1", "localhost") else ep.host, 0))
                self._remote = (ep.host, ep.port)
        except OSError as exc:
            self._sock.close()
            raise TransportError(f"{ep}: cannot bind UDP: {exc.strerror} (is another process using the port?)") from exc
        self._sock.setblocking(False)

    def set_default_remote(self, host: str, port: int) -> None:
        """For udpin: where to send before anyone has spoken (PX4 SITL's fixed remote port)."""
        if self._remote is None:
            self._remote = (host, port)

    def fileno(self) -> int:
        return self._sock.fileno()

    def send(self, data: bytes) -> None:
        if self._remote is None:
            return
        try:
            self._sock.sendto(data, self._remote)
        except OSError:  # unreachable, refused, no buffer space: count it and keep flying
            self.errors += 1

    def recv(self) -> list[tuple[bytes, object]]:
        out: list[tuple[bytes, object]] = []
        while True:
            try:
                data, addr = self._sock.recvfrom(_MAX_DATAGRAM)
            except BlockingIOError:
                return out
            except OSError as exc:
                if exc.errno in (errno.ECONNREFUSED, errno.EINTR):
                    continue
                self.errors += 1
                return out
            out.append((data, addr))

    def reply_to(self, source: object) -> None:
        """udpin answers the address valid frames came from (as PX4 and MAVSDK do); udpout keeps its target."""
        if self._listening and isinstance(source, tuple):
            self._remote = source

    def close(self) -> None:
        self._sock.close()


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
            raise TransportError(f"{ep}: cannot connect: {exc.strerror or exc} (is the TCP server up?)") from exc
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
                data = self._sock.recv(_MAX_DATAGRAM)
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
            raise TransportError(f"{ep}: unsupported baud rate {ep.baud}")
        try:
            self._fd = os.open(ep.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise TransportError(f"{ep}: cannot open serial device: {exc.strerror} (is it plugged in, and yours?)") from exc
        try:
            tty.setraw(self._fd)
            attrs = termios.tcgetattr(self._fd)
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(self._fd, termios.TCSANOW, attrs)
        except termios.error as exc:
            os.close(self._fd)
            raise TransportError(f"{ep}: not a serial device: {exc}") from exc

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


def open_transport(ep: Endpoint) -> Transport:
    if ep.kind in ("udpin", "udpout"):
        return UdpTransport(ep)
    if ep.kind == "tcp":
        return TcpTransport(ep)
    return SerialTransport(ep)

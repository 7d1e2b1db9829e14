"""The ground side's stream transports (TCP, serial) and the one place an endpoint becomes a transport.

UDP lives in `udp` (shared with the simulated vehicle). Every transport is non-blocking, exposes
fileno() for select(), and never raises on a peer that went away: the loop keeps flying.
"""
from __future__ import annotations

import os
import socket

import serial

from .endpoint import Address, Endpoint, EndpointError, Transport
from .udp import UdpTransport

READ_BYTES = 65535
SERIAL_WRITE_TIMEOUT_S = 0.05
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
    """A serial device through pyserial (what pymavlink uses), non-blocking; Linux, macOS and Windows."""

    datagram = False

    def __init__(self, ep: Endpoint) -> None:
        self.description = str(ep)
        self.errors = 0
        try:
            self._port = serial.Serial(ep.device, ep.baud, timeout=0, write_timeout=SERIAL_WRITE_TIMEOUT_S,
                                       exclusive=True if os.name == "posix" else None)
        except ValueError as exc:  # pyserial: a baud rate or setting it cannot use
            raise EndpointError(f"{ep}: unsupported serial setting: {exc}") from exc
        except serial.SerialException as exc:
            raise EndpointError(f"{ep}: cannot open serial device: {exc} (is it plugged in, and yours?)") from exc

    def fileno(self) -> int:
        """For select() on POSIX; Windows serial ports cannot be selected (MavlinkLink.wait then polls)."""
        return self._port.fileno()

    def send(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except serial.SerialTimeoutException:
            self.errors += 1  # the port's buffer is full: this frame is dropped
        except (serial.SerialException, OSError):  # unplugged: counted; the telemetry watchdog takes over
            self.errors += 1

    def recv(self) -> list[tuple[bytes, object]]:
        try:
            data = self._port.read(max(self._port.in_waiting, 1))
        except (serial.SerialException, OSError):
            self.errors += 1
            return []
        return [(data, None)] if data else []

    def reply_to(self, source: object) -> None:
        pass

    def close(self) -> None:
        self._port.close()


def open_transport(ep: Endpoint, default_remote: Address | None = None) -> Transport:
    """The transport of an endpoint; `default_remote` is where a udpin endpoint sends before anyone spoke
    (PX4 SITL's fixed remote port)."""
    if ep.kind in ("udpin", "udpout"):
        return UdpTransport.from_endpoint(ep, default_remote)
    if ep.kind == "tcp":
        return TcpTransport(ep)
    return SerialTransport(ep)

"""MAVLink endpoints named in pymavlink's connection-string conventions, and the transport contract.

  udpin:HOST:PORT     bind and listen; reply to whoever sent the last valid frame (PX4's onboard link to us)
  udpout:HOST:PORT    send to HOST:PORT from an ephemeral port (what PX4 expects from a GCS)
  tcp:HOST:PORT       connect as a TCP client (PX4 SITL's tcp server, mavlink-router)
  /dev/ttyX[,BAUD]    a serial device (a flight controller on USB or a telemetry radio), default 57600
  COMn[,BAUD]         the same on Windows

Pure: parsing only. The transports themselves are `udp` (both edges) and `transport` (the ground side).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from gcs.errors import InputError

DEFAULT_SERIAL_BAUD = 57600
Address = tuple[str, int]


class EndpointError(InputError):
    """A connection string that cannot be parsed or opened, with what to check."""


class Transport(Protocol):
    """Bytes in and out of one MAVLink endpoint. Non-blocking; never raises on a peer that went away."""

    description: str
    errors: int  # send/receive failures, counted (the link keeps going)
    datagram: bool  # whole frames per read (UDP), or a byte stream (TCP, serial)

    def fileno(self) -> int: ...
    def send(self, data: bytes) -> None: ...
    def recv(self) -> list[tuple[bytes, object]]: ...  # (data, source), everything waiting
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
    if text.startswith("/") or text.upper().startswith("COM"):
        device, _, baud = text.partition(",")
        try:
            return Endpoint("serial", device=device, baud=int(baud) if baud else DEFAULT_SERIAL_BAUD)
        except ValueError:
            raise EndpointError(f"{text!r}: baud rate must be an integer, e.g. /dev/ttyACM0,921600") from None
    kind, sep, rest = text.partition(":")
    host, sep2, port = rest.rpartition(":")
    if kind not in ("udpin", "udpout", "udp", "tcp") or not sep or not sep2 or not host:
        raise EndpointError(f"{text!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or /dev/DEVICE[,BAUD]")
    try:
        port_n = int(port)
    except ValueError:
        raise EndpointError(f"{text!r}: port must be an integer") from None
    if not 0 < port_n < 65536:
        raise EndpointError(f"{text!r}: port must be in 1..65535")
    return Endpoint("udpin" if kind == "udp" else kind, host=host, port=port_n)

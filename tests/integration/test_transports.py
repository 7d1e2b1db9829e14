"""The transports on real sockets and a pseudo-terminal: UDP both ways, TCP, serial."""
import os
import socket
import time

import pytest

from gcs.mavlink.codec import DropReason, MavCodec
from gcs.mavlink.endpoint import EndpointError, parse_endpoint
from gcs.mavlink.link import MavlinkLink
from gcs.mavlink.transport import SerialTransport, TcpTransport
from gcs.mavlink.udp import UdpTransport


def _mavlink_frame(sysid: int = 1) -> bytes:
    codec = MavCodec(sysid, 1)
    return codec.encode(codec.mav.heartbeat_encode(2, 12, 1, 0, 3))


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _read_stream(t, n: int, timeout: float = 1.0) -> bytes:
    got = b""
    end = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < end:
        got += b"".join(d for d, _ in t.recv())
        time.sleep(0.002)
    return got


def _wait_recv(t, timeout=1.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = t.recv()
        if got:
            return got
        time.sleep(0.005)
    return []


def test_udpin_replies_to_whoever_spoke_and_udpout_sends_to_its_target():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = UdpTransport.from_endpoint(parse_endpoint(f"udpin:127.0.0.1:{port}"))
    client = UdpTransport.from_endpoint(parse_endpoint(f"udpout:127.0.0.1:{port}"))
    try:
        client.send(_mavlink_frame())
        [(data, source)] = _wait_recv(server)
        assert data == _mavlink_frame()
        server.reply_to(source)
        server.send(b"back")
        assert [d for d, _ in _wait_recv(client)] == [b"back"]
    finally:
        server.close()
        client.close()


def test_tcp_transport_and_a_refused_connection():
    lsock = socket.socket()
    lsock.bind(("127.0.0.1", 0))
    lsock.listen(1)
    port = lsock.getsockname()[1]
    t = TcpTransport(parse_endpoint(f"tcp:127.0.0.1:{port}"))
    conn, _ = lsock.accept()
    try:
        t.send(_mavlink_frame())
        assert conn.recv(100) == _mavlink_frame()
        conn.sendall(b"xyz")
        assert b"".join(d for d, _ in _wait_recv(t)) == b"xyz"
    finally:
        t.close()
        conn.close()
        lsock.close()
    with pytest.raises(EndpointError, match="cannot connect"):
        TcpTransport(parse_endpoint(f"tcp:127.0.0.1:{port}"), timeout_s=1.0)


def test_serial_transport_on_a_pseudo_terminal():
    master, slave = os.openpty()
    t = SerialTransport(parse_endpoint(f"{os.ttyname(slave)},921600"))
    try:
        os.write(master, _mavlink_frame())
        assert _read_stream(t, len(_mavlink_frame())) == _mavlink_frame()  # a byte stream: it may come in pieces
        t.send(b"ok")
        time.sleep(0.05)
        assert os.read(master, 10) == b"ok"
    finally:
        t.close()
        os.close(master)
        os.close(slave)
    with pytest.raises(EndpointError, match="cannot open serial device"):
        SerialTransport(parse_endpoint("/dev/does-not-exist,57600"))


def test_a_stray_datagram_does_not_redirect_the_setpoints():
    port = _free_udp_port()
    link = MavlinkLink(UdpTransport.from_endpoint(parse_endpoint(f"udpin:127.0.0.1:{port}")), MavCodec(245, 190),
                       target_system=1)
    vehicle, stranger = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for sock in (vehicle, stranger):
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.5)
    try:
        vehicle.sendto(_mavlink_frame(), ("127.0.0.1", port))  # a valid HEARTBEAT from system 1
        assert link.wait(1.0)
        assert [m.get_type() for m in link.poll()] == ["HEARTBEAT"]
        stranger.sendto(b"\xfdjunk", ("127.0.0.1", port))
        stranger.sendto(_mavlink_frame(sysid=7), ("127.0.0.1", port))
        end = time.monotonic() + 1.0
        while time.monotonic() < end and link.counters.foreign == 0:
            assert link.poll() == []
            time.sleep(0.005)
        assert link.counters.dropped_by[DropReason.TRUNCATED] == 1 and link.counters.foreign == 1
        for _ in range(20):  # a spoofer with the vehicle's own system id, from another address
            stranger.sendto(_mavlink_frame(sysid=1), ("127.0.0.1", port))
        end = time.monotonic() + 1.0
        while time.monotonic() < end and link.counters.foreign_source < 20:
            assert link.poll() == []  # nothing of it reaches the controller
            time.sleep(0.005)
        assert link.counters.foreign_source == 20 and link.source == vehicle.getsockname()
        link.send(link.mav.heartbeat_encode(6, 8, 0, 0, 4))
        assert vehicle.recvfrom(100)  # still addressed to the vehicle
        with pytest.raises(socket.timeout):
            stranger.recvfrom(100)
    finally:
        link.close()
        vehicle.close()
        stranger.close()


def test_a_tcp_peer_that_hangs_up_is_counted_not_spun_on():
    lsock = socket.socket()
    lsock.bind(("127.0.0.1", 0))
    lsock.listen(1)
    t = TcpTransport(parse_endpoint(f"tcp:127.0.0.1:{lsock.getsockname()[1]}"))
    conn, _ = lsock.accept()
    conn.close()
    lsock.close()
    end = time.monotonic() + 1.0
    while not t.closed and time.monotonic() < end:
        assert t.recv() == []
        time.sleep(0.005)
    assert t.closed and t.errors == 1
    import select
    assert select.select([t], [], [], 0.05)[0] == []  # no busy loop on a dead socket
    t.send(b"x")
    assert t.errors == 2
    t.close()

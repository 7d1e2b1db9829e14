import os
import socket
import time

import numpy as np
import pytest

from gcs.agent.vehicle_view import VehicleView
from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.px4 import mavlink2, new_codec
from gcs.mavlink.swarm_frame import local_ned_to_world, world_to_local_ned
from gcs.mavlink.transport import Endpoint, SerialTransport, TcpTransport, TransportError, UdpTransport, parse_endpoint


@pytest.mark.parametrize("text, expect", [
    ("udpin:0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
    ("udpout:10.0.0.5:14580", Endpoint("udpout", "10.0.0.5", 14580)),
    ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
    ("/dev/ttyACM0,921600", Endpoint("serial", device="/dev/ttyACM0", baud=921600)),
    ("/dev/ttyUSB0", Endpoint("serial", device="/dev/ttyUSB0", baud=57600)),
])
def test_connection_strings(text, expect):
    assert parse_endpoint(text) == expect


@pytest.mark.parametrize("bad", ["14540", "udpin:14540", "udpin:h:port", "udpin:h:70000", "/dev/tty,fast", "serial:x"])
def test_bad_connection_strings_say_what_is_expected(bad):
    with pytest.raises(TransportError, match=repr(bad)[1:-1][:6]):
        parse_endpoint(bad)


def _mavlink_frame() -> bytes:
    mav = new_codec(1, 1)
    return bytes(mav.heartbeat_encode(2, 12, 1, 0, 3).pack(mav))


def test_udpin_replies_to_whoever_spoke_and_udpout_sends_to_its_target():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = UdpTransport(parse_endpoint(f"udpin:127.0.0.1:{port}"))
    client = UdpTransport(parse_endpoint(f"udpout:127.0.0.1:{port}"))
    try:
        client.send(_mavlink_frame())
        time.sleep(0.05)
        [(data, source)] = server.recv()
        assert data == _mavlink_frame()
        server.reply_to(source)
        server.send(b"back")
        time.sleep(0.05)
        assert [d for d, _ in client.recv()] == [b"back"]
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
        time.sleep(0.05)
        assert b"".join(d for d, _ in t.recv()) == b"xyz"
    finally:
        t.close()
        conn.close()
        lsock.close()
    with pytest.raises(TransportError, match="cannot connect"):
        TcpTransport(parse_endpoint(f"tcp:127.0.0.1:{port}"), timeout_s=1.0)


def test_serial_transport_on_a_pseudo_terminal():
    master, slave = os.openpty()
    t = SerialTransport(parse_endpoint(f"{os.ttyname(slave)},921600"))
    try:
        os.write(master, _mavlink_frame())
        time.sleep(0.05)
        assert b"".join(d for d, _ in t.recv()) == _mavlink_frame()
        t.send(b"ok")
        time.sleep(0.05)
        assert os.read(master, 10) == b"ok"
    finally:
        t.close()
        os.close(master)
        os.close(slave)
    with pytest.raises(TransportError, match="cannot open serial device"):
        SerialTransport(parse_endpoint("/dev/does-not-exist,57600"))


def test_local_ned_round_trip_around_the_origin():
    origin = np.array([4.0, 1.0, 0.0])
    p, v = np.array([4.5, 2.0, 3.0]), np.array([0.5, -0.2, 0.1])
    ned, vned = world_to_local_ned(p, v, origin)
    np.testing.assert_allclose(ned, [1.0, 0.5, -3.0])
    back_p, back_v = local_ned_to_world(ned, vned, origin)
    np.testing.assert_allclose(back_p, p)
    np.testing.assert_allclose(back_v, v)


def test_global_frame_mode_recovers_world_position_from_global_position_int():
    home = (47.397742, 8.545594, 488.0)
    p, v = np.array([4.3, -2.7, 3.1]), np.array([0.5, -0.4, 0.2])
    lat, lon, alt = enu_offset_to_geodetic(p, *home)  # what the vehicle reports
    mav = new_codec(1, 1)
    msg = mav.global_position_int_encode(10, round(lat * 1e7), round(lon * 1e7), round(alt * 1e3), round(p[2] * 1e3),
                                         round(v[1] * 100), round(v[0] * 100), round(-v[2] * 100), 0)
    view = VehicleView(origin_enu_m=np.zeros(3), frame="global", reference=home)
    view.handle(mavlink2.MAVLink_global_position_int_message(*[getattr(msg, f) for f in msg.fieldnames]), now=1.0)
    np.testing.assert_allclose(view.p, p, atol=0.015)  # degE7 resolution is ~1.1 cm
    np.testing.assert_allclose(view.v, v, atol=0.01)
    assert view.state_count == 1


def test_a_stray_datagram_does_not_redirect_the_setpoints():
    from gcs.mavlink.link import MavlinkLink

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    link = MavlinkLink(parse_endpoint(f"udpin:127.0.0.1:{port}"), 245, 190, target_system=1)
    vehicle, stranger = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for sock in (vehicle, stranger):
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.5)
    try:
        vehicle.sendto(_mavlink_frame(), ("127.0.0.1", port))  # a valid HEARTBEAT from system 1
        time.sleep(0.05)
        assert [m.get_type() for m in link.poll()] == ["HEARTBEAT"]
        other = new_codec(7, 1)
        stranger.sendto(b"\xfdjunk", ("127.0.0.1", port))
        stranger.sendto(bytes(other.heartbeat_encode(2, 12, 1, 0, 3).pack(other)), ("127.0.0.1", port))
        time.sleep(0.05)
        assert link.poll() == []
        assert link.counters.bad_data >= 1 and link.counters.foreign == 1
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
    time.sleep(0.05)
    assert t.recv() == [] and t.closed and t.errors == 1
    import select
    assert select.select([t], [], [], 0.05)[0] == []  # no busy loop on a dead socket
    t.send(b"x")
    assert t.errors == 2
    t.close()

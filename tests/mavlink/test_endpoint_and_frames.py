"""Connection strings and the swarm-frame conversions at the MAVLink edge (no sockets)."""
import numpy as np
import pytest

from gcs.agent.vehicle_view import VehicleView
from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.endpoint import Endpoint, EndpointError, parse_endpoint
from gcs.mavlink.px4 import mavlink2
from gcs.mavlink.swarm_frame import local_ned_to_world, world_to_local_ned


@pytest.mark.parametrize("text, expect", [
    ("udpin:0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
    ("udpout:10.0.0.5:14580", Endpoint("udpout", "10.0.0.5", 14580)),
    ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
    ("/dev/ttyACM0,921600", Endpoint("serial", device="/dev/ttyACM0", baud=921600)),
    ("/dev/ttyUSB0", Endpoint("serial", device="/dev/ttyUSB0", baud=57600)),
    ("COM3,115200", Endpoint("serial", device="COM3", baud=115200)),
])
def test_connection_strings(text, expect):
    assert parse_endpoint(text) == expect


@pytest.mark.parametrize("bad", ["14540", "udpin:14540", "udpin:h:port", "udpin:h:70000", "/dev/tty,fast", "serial:x"])
def test_bad_connection_strings_say_what_is_expected(bad):
    with pytest.raises(EndpointError, match=repr(bad)[1:-1][:6]):
        parse_endpoint(bad)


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
    msg = mavlink2.MAVLink_global_position_int_message(10, round(lat * 1e7), round(lon * 1e7), round(alt * 1e3),
                                                       round(p[2] * 1e3), round(v[1] * 100), round(v[0] * 100),
                                                       round(-v[2] * 100), 0)
    view = VehicleView(origin_enu_m=np.zeros(3), frame="global", reference=home)
    view.handle(msg, now=1.0)
    np.testing.assert_allclose(view.p, p, atol=0.015)  # degE7 resolution is ~1.1 cm
    np.testing.assert_allclose(view.v, v, atol=0.01)
    assert view.state_count == 1

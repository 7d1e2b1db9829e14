"""The mission protocol's client side as MAVSDK's MavlinkMissionTransferClient runs it, over the in-process
vehicle: upload (COUNT, each requested item, the ACK) and download, for any of the three lists."""
from __future__ import annotations

from gcs.mavlink.px4 import mavlink2

from .inproc import InProcessVehicle

M = mavlink2


def upload(v: InProcessVehicle, items: list, mission_type: int = M.MAV_MISSION_TYPE_MISSION):
    """MAVSDK's MavlinkMissionTransferClient upload: COUNT, then each requested item, until the ACK."""
    v.send(v.mav.mission_count_encode(target_system=1, target_component=1, count=len(items), mission_type=mission_type))
    for _ in range(len(items) + 1):
        got = None
        for _ in range(200):
            v.step()
            while v.inbox and got is None:
                msg = v.inbox.popleft()
                if msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"):
                    got = msg
            if got is not None:
                break
        assert got is not None, "no MISSION_REQUEST_INT or MISSION_ACK"
        if got.get_type() == "MISSION_ACK":
            return got
        assert (got.target_system, got.target_component) == (245, 190)
        v.send(v.mav.mission_item_int_encode(target_system=1, target_component=1, **items[got.seq]))
    raise AssertionError("upload did not end")


def download(v: InProcessVehicle, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> list:
    v.send(v.mav.mission_request_list_encode(1, 1, mission_type))
    count = v.wait_for("MISSION_COUNT", lambda m: m.mission_type == mission_type).count
    out = []
    for seq in range(count):
        v.send(v.mav.mission_request_int_encode(1, 1, seq, mission_type))
        out.append(v.wait_for("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s and m.mission_type == mission_type))
    v.send(v.mav.mission_ack_encode(1, 1, M.MAV_MISSION_ACCEPTED, mission_type))
    return out

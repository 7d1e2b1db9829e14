"""The mission protocol as PX4's `MavlinkMissionManager` answers it (`src/modules/mavlink/mavlink_mission.cpp`):
upload (MISSION_COUNT -> MISSION_REQUEST_INT per item -> MISSION_ACK), download (MISSION_REQUEST_LIST ->
MISSION_COUNT -> MISSION_ITEM_INT per request), clear, set current. Sans-IO: messages in, messages out.

`MissionStore` is the vehicle's (one per vehicle, shared by its links) and holds the three lists PX4 keeps:
the mission, the geofence and the rally points; `MissionTransfer` is one link's upload state. What the vehicle
flies is in `MISSION_COMMANDS` (the items of a QGroundControl plan); a camera or gimbal item is kept and skipped
(no payload here); anything else is refused with MISSION_ACK UNSUPPORTED or UNSUPPORTED_FRAME, as PX4 refuses
what it cannot fly. The geofence is enforced by `geofence.Geofence`; rally points are stored and served.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

from gcs.mavlink.px4 import mavlink2

log = logging.getLogger(__name__)

M = mavlink2
MAX_ITEMS = 500  # PX4's dataman limit for a mission is larger; a simulated mission needs no more
PROTOCOL_TIMEOUT_S = 5.0  # MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT
MISSION = M.MAV_MISSION_TYPE_MISSION
# Positional frames PX4 accepts, stored as their int variant (PX4 answers downloads in the frame it stores).
_TO_INT_FRAME = {M.MAV_FRAME_GLOBAL: M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL_INT,
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
_TO_FLOAT_FRAME = {M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL,
                   M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT}
RELATIVE_FRAMES = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,)
SPEED_TYPES = (0, 1)  # DO_CHANGE_SPEED param1: airspeed, ground speed (the same for a multicopter)
SPEED_UNCHANGED = -1.0
FENCE, RALLY = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY
NO_COORDINATE = 2**31 - 1
POSITION_COMMANDS = (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_LOITER_TIME,
                     M.MAV_CMD_NAV_LOITER_UNLIM)
MISSION_COMMANDS = (*POSITION_COMMANDS, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_DELAY, M.MAV_CMD_DO_CHANGE_SPEED,
                    M.MAV_CMD_DO_JUMP)
# payload items of QGroundControl plans and MAVSDK missions: accepted and stepped over (no camera or gimbal here)
PAYLOAD_COMMANDS = (M.MAV_CMD_DO_SET_ROI_LOCATION, M.MAV_CMD_DO_SET_ROI_NONE, M.MAV_CMD_DO_MOUNT_CONTROL,
                    M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, M.MAV_CMD_IMAGE_START_CAPTURE, M.MAV_CMD_IMAGE_STOP_CAPTURE,
                    M.MAV_CMD_VIDEO_START_CAPTURE, M.MAV_CMD_VIDEO_STOP_CAPTURE, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
                    M.MAV_CMD_DO_DIGICAM_CONTROL, M.MAV_CMD_SET_CAMERA_MODE, M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL)
FENCE_POLYGONS = (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
FENCE_CIRCLES = (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
FENCE_COMMANDS = (*FENCE_POLYGONS, *FENCE_CIRCLES, M.MAV_CMD_NAV_FENCE_RETURN_POINT)


@dataclass(frozen=True)
class MissionItem:
    """One stored item: lat/lon in degE7, altitude in m (relative to home in the relative frame)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float


def item_from_message(msg: "M.MAVLink_message") -> MissionItem:
    """MISSION_ITEM_INT as sent, or MISSION_ITEM (float degrees) converted to degE7."""
    is_int = msg.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ITEM_INT
    # a NaN latitude or longitude of a float MISSION_ITEM becomes INT32_MAX: outside the range check_item takes
    to_e7 = (lambda v: int(v)) if is_int else (lambda v: round(v * 1e7) if math.isfinite(v) else NO_COORDINATE)
    return MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                       autocontinue=msg.autocontinue, params=(msg.param1, msg.param2, msg.param3, msg.param4),
                       x=to_e7(msg.x), y=to_e7(msg.y), z=msg.z)


def _check_position(item: MissionItem) -> tuple[int, str] | None:
    name = M.enums["MAV_CMD"][item.command].name
    if item.frame not in _TO_INT_FRAME:
        return M.MAV_MISSION_UNSUPPORTED_FRAME, f"{name} in frame {item.frame}: global frames only"
    if not abs(item.x) <= 900_000_000:
        return M.MAV_MISSION_INVALID_PARAM5_X, f"latitude {item.x / 1e7}"
    if not abs(item.y) <= 1_800_000_000:
        return M.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {item.y / 1e7}"
    if not math.isfinite(item.z):
        return M.MAV_MISSION_INVALID_PARAM7, f"altitude {item.z}"
    return None


def _check_mission_item(item: MissionItem) -> tuple[int, str] | None:
    p1, p2, _p3, _p4 = item.params
    cmd = item.command
    if cmd in POSITION_COMMANDS:
        if cmd in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME) and not (math.isfinite(p1) and p1 >= 0):
            return M.MAV_MISSION_INVALID_PARAM1, f"hold time {p1}"
        if cmd == M.MAV_CMD_NAV_WAYPOINT and not (math.isnan(p2) or p2 >= 0):
            return M.MAV_MISSION_INVALID_PARAM2, f"acceptance radius {p2}"
        return _check_position(item)
    if cmd in (M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_CMD_DO_JUMP, M.MAV_CMD_NAV_DELAY, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
               *PAYLOAD_COMMANDS):
        if item.frame != M.MAV_FRAME_MISSION and cmd not in PAYLOAD_COMMANDS:
            name = M.enums["MAV_CMD"][cmd].name
            return M.MAV_MISSION_UNSUPPORTED_FRAME, f"{name} in frame {item.frame}: MAV_FRAME_MISSION only"
    if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
        if not (math.isfinite(p1) and int(p1) in SPEED_TYPES):
            return M.MAV_MISSION_INVALID_PARAM1, f"speed type {p1}: airspeed or ground speed only"
        if not (p2 == SPEED_UNCHANGED or (math.isfinite(p2) and p2 > 0)):
            return M.MAV_MISSION_INVALID_PARAM2, f"speed {p2}"
    elif cmd == M.MAV_CMD_DO_JUMP:
        if not (math.isfinite(p1) and p1 >= 0 and p1 == int(p1)):
            return M.MAV_MISSION_INVALID_PARAM1, f"jump target {p1}"
        if not (math.isfinite(p2) and p2 >= -1):
            return M.MAV_MISSION_INVALID_PARAM2, f"repeat count {p2}"
    elif cmd == M.MAV_CMD_NAV_DELAY:
        if not (math.isfinite(p1) and p1 >= 0):
            return M.MAV_MISSION_INVALID_PARAM1, f"delay {p1}: seconds only (no time of day)"
    elif cmd not in (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, *PAYLOAD_COMMANDS):
        name = M.enums["MAV_CMD"].get(cmd)
        return M.MAV_MISSION_UNSUPPORTED, f"command {name.name if name else cmd}: not flown by this vehicle"
    return None


def check_fence(items: tuple[MissionItem, ...]) -> tuple[int, str] | None:
    """A whole fence list: each polygon is exactly its param1 vertices in a row, of one kind (PX4's geofence
    takes no other)."""
    k = 0
    while k < len(items):
        it = items[k]
        if it.command in FENCE_POLYGONS:
            count = int(it.params[0])
            run = items[k:k + count]
            if len(run) < count or any(v.command != it.command or int(v.params[0]) != count for v in run):
                return M.MAV_MISSION_INVALID_SEQUENCE, f"polygon at item {it.seq}: not {count} vertices in a row"
            k += count
        else:
            k += 1
    return None


def check_item(item: MissionItem, mission_type: int = MISSION) -> tuple[int, str] | None:
    """(MAV_MISSION_RESULT, why) if this vehicle cannot take the item into that list; None if it can."""
    if mission_type == MISSION:
        return _check_mission_item(item)
    p1 = item.params[0]
    if mission_type == FENCE:
        if item.command not in FENCE_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, f"fence item {item.command}: polygons, circles, return point only"
        if item.command in FENCE_POLYGONS and not (math.isfinite(p1) and p1 >= 3):
            return M.MAV_MISSION_INVALID_PARAM1, f"polygon of {p1} vertices"
        if item.command in FENCE_CIRCLES and not (math.isfinite(p1) and p1 > 0):
            return M.MAV_MISSION_INVALID_PARAM1, f"circle radius {p1}"
    elif item.command != M.MAV_CMD_NAV_RALLY_POINT:
        return M.MAV_MISSION_UNSUPPORTED, f"rally item {item.command}: NAV_RALLY_POINT only"
    return _check_position(item)


@dataclass
class MissionStore:
    """The vehicle's mission, geofence and rally points. `version` counts every change of the mission,
    `fence_version` of the geofence."""

    items: tuple[MissionItem, ...] = ()
    current: int = 0
    version: int = 0
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    fence_version: int = 0
    busy_link: int | None = None  # the link whose upload is in progress (PX4 allows one at a time)

    def replace(self, items: tuple[MissionItem, ...], mission_type: int = MISSION) -> None:
        stored = tuple(replace(it, frame=_TO_INT_FRAME.get(it.frame, it.frame), current=0) for it in items)
        if mission_type == FENCE:
            self.fence, self.fence_version = stored, self.fence_version + 1
        elif mission_type == RALLY:
            self.rally = stored
        else:
            self.items = stored
            self.current = next((k for k, it in enumerate(items) if it.current), 0)
            self.version += 1

    def list_of(self, mission_type: int) -> tuple[MissionItem, ...]:
        return {MISSION: self.items, FENCE: self.fence, RALLY: self.rally}.get(mission_type, ())

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.items):
            return False
        self.current = seq
        self.version += 1
        return True


@dataclass
class MissionTransfer:
    """One link's side of the protocol. `handle` and `tick` return the messages to send on that link."""

    store: MissionStore
    link_id: int
    system_id: int
    component_id: int
    outbox: list[tuple[int, str]] = field(default_factory=list)  # STATUSTEXTs (severity, text)
    _partner: tuple[int, int] | None = None
    _count: int = 0
    _items: list[MissionItem] = field(default_factory=list)
    _asked_at: float = -math.inf
    _heard_at: float = -math.inf
    _last_upload: tuple[tuple[int, int], int] | None = None  # (partner, count) of the last accepted upload
    _type: int = MISSION  # the list being uploaded

    def for_us(self, msg: "M.MAVLink_message") -> bool:
        return msg.target_system == self.system_id and msg.target_component in (
            self.component_id, M.MAV_COMP_ID_MISSIONPLANNER, 0)

    @property
    def uploading(self) -> bool:
        return self._partner is not None

    def handle(self, now: float, msg: "M.MAVLink_message", mav: "M.MAVLink") -> list:
        kind = msg.get_msgId()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", MISSION)
        if kind == M.MAVLINK_MSG_ID_MISSION_COUNT:
            return self._count_received(now, src, msg.count, mission_type, mav)
        if kind in (M.MAVLINK_MSG_ID_MISSION_ITEM_INT, M.MAVLINK_MSG_ID_MISSION_ITEM):
            return self._item_received(now, src, msg, mission_type, mav)
        if kind == M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
            count = len(self.store.list_of(mission_type))
            return [mav.mission_count_encode(target_system=src[0], target_component=src[1], count=count,
                                             mission_type=mission_type)]
        if kind in (M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, M.MAVLINK_MSG_ID_MISSION_REQUEST):
            return self._item_requested(src, msg.seq, mission_type, kind == M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, mav)
        if kind == M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL:
            if not self.uploading:
                for kind in ((MISSION, FENCE, RALLY) if mission_type == M.MAV_MISSION_TYPE_ALL else (mission_type,)):
                    self.store.replace((), kind)
                log.info("mission type %d cleared", mission_type)
            result = M.MAV_MISSION_ERROR if self.uploading else M.MAV_MISSION_ACCEPTED
            return [self._ack(mav, src, result, mission_type)]
        if kind == M.MAVLINK_MSG_ID_MISSION_ACK and self._partner == src:
            self._abort(f"upload cancelled by the ground station (MISSION_ACK {msg.type})")
        if kind == M.MAVLINK_MSG_ID_MISSION_SET_CURRENT and not self.store.set_current(msg.seq):
            self.outbox.append((M.MAV_SEVERITY_WARNING, "WPM: WP CURR CMD: Not in list"))
        return []

    def tick(self, now: float, retry_s: float, mav: "M.MAVLink") -> list:
        """Re-request the awaited item every `retry_s` (MAV_MIS_RETRY_T); give up after the protocol timeout."""
        if self._partner is None:
            return []
        if now - self._heard_at > PROTOCOL_TIMEOUT_S:
            self._abort("Operation timeout")
            return []
        if now - self._asked_at >= retry_s:
            return [self._request(now, mav)]
        return []

    def _count_received(self, now: float, src: tuple[int, int], count: int, mission_type: int, mav) -> list:
        if self._partner is not None and self._partner == src and not self._items:
            self._heard_at = now  # a repeated COUNT while item 0 is awaited: ask again
            return [self._request(now, mav)]
        if self._partner is not None or self.store.busy_link not in (None, self.link_id):
            return [self._ack(mav, src, M.MAV_MISSION_ERROR, mission_type)]
        if mission_type not in (MISSION, FENCE, RALLY):
            return [self._ack(mav, src, M.MAV_MISSION_UNSUPPORTED, mission_type)]
        if count == 0:
            self.store.replace((), mission_type)
            return [self._ack(mav, src, M.MAV_MISSION_ACCEPTED, mission_type)]
        if count > MAX_ITEMS:
            return [self._ack(mav, src, M.MAV_MISSION_NO_SPACE, mission_type)]
        self._partner, self._count, self._items, self._heard_at = src, count, [], now
        self._type = mission_type
        self.store.busy_link = self.link_id
        return [self._request(now, mav)]

    def _item_received(self, now: float, src: tuple[int, int], msg, mission_type: int, mav) -> list:
        if self._partner is None:
            if self._last_upload == (src, msg.seq + 1):  # our final ACK was lost: say it again
                return [self._ack(mav, src, M.MAV_MISSION_ACCEPTED, mission_type)]
            return []
        if src != self._partner or msg.seq != len(self._items):
            return []  # not the awaited item: PX4 ignores it and asks again
        self._heard_at = now
        if mission_type != self._type:
            return self._fail(mav, src, M.MAV_MISSION_ERROR, f"item of mission type {mission_type} in a {self._type}")
        item = item_from_message(msg)
        problem = check_item(item, self._type)
        if problem is not None:
            return self._fail(mav, src, problem[0], f"item {item.seq}: {problem[1]}")
        self._items.append(item)
        if len(self._items) < self._count:
            return [self._request(now, mav)]
        if self._type == FENCE and (problem := check_fence(tuple(self._items))) is not None:
            return self._fail(mav, src, problem[0], problem[1])
        self.store.replace(tuple(self._items), self._type)
        log.info("mission type %d: %d item(s) accepted", self._type, self._count)
        self._last_upload = (src, self._count)
        kind = self._type
        self._end()
        return [self._ack(mav, src, M.MAV_MISSION_ACCEPTED, kind)]

    def _item_requested(self, src: tuple[int, int], seq: int, mission_type: int, as_int: bool, mav) -> list:
        items = self.store.list_of(mission_type)
        if not 0 <= seq < len(items):
            return [self._ack(mav, src, M.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        it = items[seq]
        current = int(seq == self.store.current and mission_type == MISSION)
        p1, p2, p3, p4 = it.params
        if as_int:
            return [mav.mission_item_int_encode(
                target_system=src[0], target_component=src[1], seq=seq, frame=it.frame, command=it.command,
                current=current, autocontinue=it.autocontinue, param1=p1, param2=p2, param3=p3, param4=p4,
                x=it.x, y=it.y, z=it.z, mission_type=mission_type)]
        return [mav.mission_item_encode(
            target_system=src[0], target_component=src[1], seq=seq, frame=_TO_FLOAT_FRAME.get(it.frame, it.frame),
            command=it.command, current=current, autocontinue=it.autocontinue, param1=p1, param2=p2, param3=p3,
            param4=p4, x=it.x / 1e7, y=it.y / 1e7, z=it.z, mission_type=mission_type)]

    def _request(self, now: float, mav) -> "M.MAVLink_message":
        assert self._partner is not None
        self._asked_at = now
        return mav.mission_request_int_encode(target_system=self._partner[0], target_component=self._partner[1],
                                              seq=len(self._items), mission_type=self._type)

    def _ack(self, mav, dst: tuple[int, int], result: int, mission_type: int) -> "M.MAVLink_message":
        return mav.mission_ack_encode(target_system=dst[0], target_component=dst[1], type=result,
                                      mission_type=mission_type)

    def _fail(self, mav, dst: tuple[int, int], result: int, why: str) -> list:
        name = M.enums["MAV_MISSION_RESULT"][result].name
        log.warning("mission upload refused (%s): %s", name, why)
        self.outbox.append((M.MAV_SEVERITY_WARNING, f"Mission refused: {why}"[:50]))
        kind = self._type
        self._end()
        return [self._ack(mav, dst, result, kind)]

    def _abort(self, why: str) -> None:
        log.warning("mission upload aborted: %s", why)
        self.outbox.append((M.MAV_SEVERITY_WARNING, why))
        self._end()

    def _end(self) -> None:
        self._partner, self._items, self._type = None, [], MISSION
        if self.store.busy_link == self.link_id:
            self.store.busy_link = None

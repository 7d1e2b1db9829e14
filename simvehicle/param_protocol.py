"""The parameter protocol on one link, as PX4's `MavlinkParametersManager` answers it
(`src/modules/mavlink/mavlink_parameters.cpp`, main). Sans-IO: messages in, messages out.

PARAM_REQUEST_LIST: `_HASH_CHECK` first (param_index -1, UINT32; while MAV_HASH_CHK_EN = 1), then every
parameter in index order, `BURST` per call of `due` (PX4: 20 per loop on UDP); a second request restarts
the list. PARAM_SET `_HASH_CHECK` stops it (the GCS had the list cached). PARAM_REQUEST_READ by index or name.
An unknown name or index is answered with PARAM_ERROR DOES_NOT_EXIST, as PX4 main does. A refused PARAM_SET
(wrong type, not finite, out of range, an enum value this vehicle does not implement, read-only) is answered
with the current value and counted; PX4 itself would store an out-of-range value, and ignore a wrong type.
"""
from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field

from gcs.mavlink.px4 import mavlink2

from .params import HASH_CHECK, ParamRefused, ParamStore

log = logging.getLogger(__name__)

M = mavlink2
BURST = 20
HASH_INDEX = -1  # PX4's param_index of _HASH_CHECK; PARAM_VALUE.param_index is a uint16, so 65535 on the wire
HASH_WIRE_INDEX = 0xFFFF


def _name(param_id: str | bytes) -> str:
    raw = param_id.decode(errors="replace") if isinstance(param_id, bytes) else param_id
    return raw.split("\0", 1)[0]


@dataclass
class ParamLink:
    store: ParamStore
    refused: int = 0
    last_refusal: str = ""
    _queue: deque = field(default_factory=deque)  # indices still to send (HASH_INDEX: the hash)
    _dst: tuple[int, int] = (0, 0)

    def handle(self, msg: "M.MAVLink_message", mav: "M.MAVLink") -> tuple[list, bool]:
        """The replies to one message, and whether the vehicle's behaviour may have changed."""
        kind = msg.get_msgId()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            restart = bool(self._queue)
            self._queue = deque(range(self.store.count))
            if not restart and bool(self.store.values["MAV_HASH_CHK_EN"]):
                self._queue.appendleft(HASH_INDEX)
            self._dst = src
            return [], False
        if kind == M.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            return [self._read(msg, src, mav)], False
        if kind == M.MAVLINK_MSG_ID_PARAM_SET:
            return self._set(msg, src, mav)
        return [], False

    def due(self, mav: "M.MAVLink") -> list:
        """The next burst of a list being sent."""
        out = []
        while self._queue and len(out) < BURST:
            out.append(self._value(mav, self._queue.popleft()))
        return out

    def _value(self, mav: "M.MAVLink", index: int) -> "M.MAVLink_message":
        if index == HASH_INDEX:
            return mav.param_value_encode(param_id=HASH_CHECK.encode(), param_value=self.store.hash_wire(),
                                          param_type=M.MAV_PARAM_TYPE_UINT32, param_count=self.store.count,
                                          param_index=HASH_WIRE_INDEX)
        name, value, ptype = self.store.wire(index)
        return mav.param_value_encode(param_id=name.encode(), param_value=value, param_type=ptype,
                                      param_count=self.store.count, param_index=index)

    def _error(self, mav: "M.MAVLink", dst: tuple[int, int], name: str, index: int) -> "M.MAVLink_message":
        return mav.param_error_encode(target_system=dst[0], target_component=dst[1], param_id=name.encode()[:16],
                                      param_index=index, error=M.MAV_PARAM_ERROR_DOES_NOT_EXIST)

    def _read(self, msg, src: tuple[int, int], mav: "M.MAVLink") -> "M.MAVLink_message":
        name = _name(msg.param_id)
        if msg.param_index >= 0:
            if msg.param_index < self.store.count:
                return self._value(mav, msg.param_index)
            return self._error(mav, src, name, msg.param_index)
        if name == HASH_CHECK:
            return self._value(mav, HASH_INDEX)
        index = self.store.index(name)
        return self._value(mav, index) if index >= 0 else self._error(mav, src, name, HASH_INDEX)

    def _set(self, msg, src: tuple[int, int], mav: "M.MAVLink") -> tuple[list, bool]:
        name = _name(msg.param_id)
        if name == HASH_CHECK:  # the GCS's cache matched: stop the list
            self._queue.clear()
            return [], False
        index = self.store.index(name)
        try:
            value = self.store.set(name, msg.param_value, msg.param_type)
        except ParamRefused as exc:
            self.refused += 1
            self.last_refusal = f"PARAM_SET refused: {exc}"
            log.warning("%s", self.last_refusal)
            if index < 0:
                return [self._error(mav, src, name, HASH_INDEX)], False
            return [self._value(mav, index)], False  # the current value: the set did not happen
        log.info("parameter %s set to %g", name, value)
        return [self._value(mav, index)], True

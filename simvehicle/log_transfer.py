"""The log protocol of one link (LOG_REQUEST_LIST / LOG_ENTRY, LOG_REQUEST_DATA / LOG_DATA, LOG_REQUEST_END), as
PX4's MAVLink log handler serves its SD card's ULogs (`src/modules/mavlink/mavlink_log_handler.cpp`): the logs are
this vehicle's flight logs (`vehicle_<id>.ulg`, and the logs of its earlier starts in the same run directory), so
QGroundControl's log page and MAVSDK's LogFiles plugin list and download them. Erasing is refused: the logs are
the run's records. Pure: the files are read when asked for, nothing else touches the world."""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    import pymavlink.dialects.v20.common as M

log = logging.getLogger(__name__)

LOG_DATA_BYTES = 90  # LOG_DATA.data
LOG_DATA_PER_WAKE = 32  # packets a wake sends of a download under way
READ_ALL = 0xFFFFFFFF  # LOG_REQUEST_DATA.count: to the end of the log


@dataclass
class Download:
    log_id: int
    data: bytes
    offset: int
    end: int


class LogTransfer:
    def __init__(self, logs: Callable[[], list[Path]]) -> None:
        """`logs`: this vehicle's logs, oldest first (their index is the log id)."""
        self._logs = logs
        self._entries: list[Path] = []
        self._pending_entries: list[int] = []
        self._download: Download | None = None
        self.refused = 0

    def handle(self, msg: "M.MAVLink_message", mav: "M.MAVLink") -> list["M.MAVLink_message"]:
        kind = msg.get_type()
        if kind == "LOG_REQUEST_LIST":
            self._entries = self._logs()
            last = min(msg.end, len(self._entries) - 1)
            self._pending_entries = list(range(msg.start, last + 1))
            if not self._entries:  # PX4: one entry that says there are none
                return [mav.log_entry_encode(id=0, num_logs=0, last_log_num=0, time_utc=0, size=0)]
            return []
        if kind == "LOG_REQUEST_DATA":
            self._entries = self._entries or self._logs()
            if not 0 <= msg.id < len(self._entries):
                self.refused += 1
                return [mav.log_data_encode(id=msg.id, ofs=msg.ofs, count=0, data=bytes(LOG_DATA_BYTES))]
            try:
                data = self._entries[msg.id].read_bytes()
            except OSError as exc:
                log.warning("log %d cannot be read: %s", msg.id, exc)
                return [mav.log_data_encode(id=msg.id, ofs=msg.ofs, count=0, data=bytes(LOG_DATA_BYTES))]
            end = len(data) if msg.count == READ_ALL else min(len(data), msg.ofs + msg.count)
            self._download = Download(msg.id, data, msg.ofs, end)
            if msg.ofs >= len(data):  # past the end: an empty packet says so
                self._download = None
                return [mav.log_data_encode(id=msg.id, ofs=msg.ofs, count=0, data=bytes(LOG_DATA_BYTES))]
            return []
        if kind == "LOG_REQUEST_END":
            self._download = None
            return []
        if kind == "LOG_ERASE":
            self.refused += 1
            log.info("LOG_ERASE refused: the flight logs are the run's records")
            return []
        return []

    def due(self, mav: "M.MAVLink") -> list["M.MAVLink_message"]:
        """The next packets of what was asked for: log entries, then a download's data."""
        out = []
        n = len(self._entries)
        while self._pending_entries and len(out) < LOG_DATA_PER_WAKE:
            i = self._pending_entries.pop(0)
            path = self._entries[i]
            try:
                st = path.stat()
                size, mtime = st.st_size, int(st.st_mtime)
            except OSError:
                size, mtime = 0, 0
            out.append(mav.log_entry_encode(id=i, num_logs=n, last_log_num=n - 1, time_utc=mtime, size=size))
        d = self._download
        while d is not None and len(out) < LOG_DATA_PER_WAKE:
            chunk = d.data[d.offset:min(d.offset + LOG_DATA_BYTES, d.end)]
            out.append(mav.log_data_encode(id=d.log_id, ofs=d.offset, count=len(chunk),
                                           data=chunk.ljust(LOG_DATA_BYTES, b"\0")))
            d.offset += len(chunk)
            if d.offset >= d.end:
                self._download = d = None
        return out


LOG_MESSAGES = ("LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE")

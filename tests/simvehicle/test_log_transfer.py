"""The log protocol as PX4 serves it: LOG_REQUEST_LIST lists the vehicle's ULogs (LOG_ENTRY, with their sizes),
LOG_REQUEST_DATA downloads one byte for byte in 90-byte LOG_DATA packets, past the end an empty packet; with no
logs, one entry that says so; erasing is refused."""
from __future__ import annotations

from .inproc import InProcessVehicle


def _entries(v: InProcessVehicle) -> list:
    v.send(v.mav.log_request_list_encode(v.vehicle.endpoints.system_id, 1, 0, 0xFFFF))
    return [m for m in v.run(0.2) if m.get_type() == "LOG_ENTRY"]


def _download(v: InProcessVehicle, log_id: int, ofs: int = 0, count: int = 0xFFFFFFFF) -> bytes:
    v.send(v.mav.log_request_data_encode(v.vehicle.endpoints.system_id, 1, log_id, ofs, count))
    got = {}
    for m in v.run(1.0):
        if m.get_type() == "LOG_DATA" and m.id == log_id:
            got[m.ofs] = bytes(m.data[:m.count])
    return b"".join(got[k] for k in sorted(got))


def test_the_vehicles_ulogs_are_listed_and_downloaded_byte_for_byte(tmp_path):
    InProcessVehicle(agent=2, flight_log_dir=tmp_path).close()  # an earlier start: vehicle_2.ulg
    v = InProcessVehicle(agent=2, flight_log_dir=tmp_path)  # this one: vehicle_2.2.ulg
    v.run(1.0)
    entries = _entries(v)
    assert [(e.id, e.num_logs, e.last_log_num) for e in entries] == [(0, 2, 1), (1, 2, 1)]
    first = (tmp_path / "vehicle_2.ulg").read_bytes()
    assert entries[0].size == len(first) > 1000
    assert _download(v, 0) == first
    assert _download(v, 0, ofs=100, count=250) == first[100:350]
    assert _download(v, 1).startswith(b"ULog")  # the log being written, as far as it is
    v.send(v.mav.log_request_data_encode(2, 1, 0, len(first) + 10, 90))
    past = [m for m in v.run(0.1) if m.get_type() == "LOG_DATA"]
    assert [(m.id, m.count) for m in past] == [(0, 0)]
    v.send(v.mav.log_erase_encode(2, 1))
    v.run(0.1)
    assert (tmp_path / "vehicle_2.ulg").exists() and v.vehicle.server.logs.refused == 1
    v.close()


def test_without_logs_one_entry_says_there_are_none():
    v = InProcessVehicle(agent=1)
    entries = _entries(v)
    assert [(e.id, e.num_logs, e.size) for e in entries] == [(0, 0, 0)]
    v.close()

"""MAVLink FTP with pymavlink's own client (mavftp.MAVFTP) on the in-process vehicle, and the server's NAKs."""
from __future__ import annotations

import struct

import pytest
from pymavlink import mavftp

from gcs.mavlink.px4 import mavlink2
from simvehicle.ftp import HEADER, FtpServer, Op, crc32_px4, encode_param_pck
from simvehicle.param_table import INT32, PARAMS

from .inproc import InProcessVehicle, PymavlinkMaster

M = mavlink2


@pytest.fixture
def v():
    ip = InProcessVehicle(agent=2)
    yield ip
    ip.close()


def test_pymavlink_downloads_the_parameter_file_with_defaults(v: InProcessVehicle, tmp_path) -> None:
    master = PymavlinkMaster(v)
    ftp = mavftp.MAVFTP(master, master.target_system, master.target_component)
    ret = ftp.cmd_getparams([str(tmp_path / "params.parm"), str(tmp_path / "defaults.parm")])
    assert ret.error_code == mavftp.FtpError.Success
    ret = ftp.process_ftp_reply("OpenFileRO", timeout=10)
    assert ret.error_code == mavftp.FtpError.Success, ret
    lines = dict(line.replace(",", " ").split()[:2] for line in (tmp_path / "params.parm").read_text().splitlines() if line.strip())
    assert len(lines) == len(PARAMS)
    assert float(lines["MAV_SYS_ID"]) == 2 and float(lines["COM_OF_LOSS_T"]) == 1.0
    defaults = dict(line.replace(",", " ").split()[:2] for line in (tmp_path / "defaults.parm").read_text().splitlines() if line.strip())
    assert float(defaults["MAV_SYS_ID"]) == 1 and float(defaults["COM_OBL_RC_ACT"]) == 0  # PX4's defaults


def test_the_param_file_decodes_with_pymavlinks_decoder() -> None:
    typed = [(d.name, d.default + (1 if d.name == "MAV_SYS_ID" else 0), d.type, d.default) for d in PARAMS]
    for with_defaults in (False, True):
        data = encode_param_pck(typed, with_defaults)
        pdata = mavftp.MAVFTP.ftp_param_decode(data)
        assert pdata is not None and len(pdata.params) == len(typed)
        got = {name.decode(): value for name, value, _ in pdata.params}
        for name, value, kind, _ in typed:
            assert got[name] == pytest.approx(value, rel=1e-6), name
            assert isinstance(got[name], int) == (kind == INT32)
        if with_defaults:
            assert {n.decode(): val for n, val, _ in pdata.defaults}["MAV_SYS_ID"] == 1


def _req(opcode: int, data: bytes = b"", session: int = 0, offset: int = 0, seq: int = 7) -> bytes:
    return (HEADER.pack(seq, session, opcode, len(data), 0, 0, 0, offset) + data).ljust(251, b"\0")


def _server() -> FtpServer:
    return FtpServer(lambda: [(d.name, d.default, d.type, d.default) for d in PARAMS])


@pytest.mark.parametrize("opcode, data, error", [
    (M.MAV_FTP_OPCODE_OPENFILERO, b"/fs/microsd/etc/extras.txt", M.MAV_FTP_ERR_FILENOTFOUND),
    (M.MAV_FTP_OPCODE_OPENFILERO, b"@PARAM/other.pck", M.MAV_FTP_ERR_FILENOTFOUND),
    (M.MAV_FTP_OPCODE_LISTDIRECTORY, b"/fs/microsd/etc", M.MAV_FTP_ERR_FILENOTFOUND),
    (M.MAV_FTP_OPCODE_OPENFILERO, b"/fs/microsd/log/vehicle_9.ulg", M.MAV_FTP_ERR_FILENOTFOUND),
    (M.MAV_FTP_OPCODE_CREATEFILE, b"/x.txt", M.MAV_FTP_ERR_FILEPROTECTED),
    (M.MAV_FTP_OPCODE_WRITEFILE, b"abc", M.MAV_FTP_ERR_FILEPROTECTED),
    (M.MAV_FTP_OPCODE_REMOVEFILE, b"/x.txt", M.MAV_FTP_ERR_FILEPROTECTED),
    (M.MAV_FTP_OPCODE_READFILE, b"", M.MAV_FTP_ERR_INVALIDSESSION),
    (M.MAV_FTP_OPCODE_BURSTREADFILE, b"", M.MAV_FTP_ERR_INVALIDSESSION),
    (M.MAV_FTP_OPCODE_TERMINATESESSION, b"", M.MAV_FTP_ERR_INVALIDSESSION),
    (42, b"", M.MAV_FTP_ERR_UNKNOWNCOMMAND),
])
def test_every_unsupported_operation_is_naked_at_once(opcode, data, error) -> None:
    [reply] = _server().handle(0.0, _req(opcode, data))
    op = Op.parse(reply)
    assert (op.opcode, op.req_opcode, op.seq, op.size, op.data[0]) == (M.MAV_FTP_OPCODE_NAK, opcode, 8, 1, error)


def test_open_read_burst_list_crc_and_session_echo() -> None:
    s = _server()
    [ack] = s.handle(0.0, _req(M.MAV_FTP_OPCODE_OPENFILERO, b"@PARAM/param.pck", session=137))
    op = Op.parse(ack)
    size = struct.unpack("<I", op.data)[0]
    assert op.opcode == M.MAV_FTP_OPCODE_ACK and op.session == 137 and size > 239
    burst = [Op.parse(p) for p in s.handle(0.1, _req(M.MAV_FTP_OPCODE_BURSTREADFILE, session=137, seq=9))]
    assert [b.seq for b in burst] == list(range(10, 10 + len(burst)))
    assert b"".join(b.data for b in burst if b.opcode == M.MAV_FTP_OPCODE_ACK) == encode_param_pck(
        [(d.name, d.default, d.type, d.default) for d in PARAMS])
    assert burst[-1].burst_complete == 1
    [eof] = s.handle(0.2, _req(M.MAV_FTP_OPCODE_READFILE, session=137, offset=size))
    assert Op.parse(eof).data[0] == M.MAV_FTP_ERR_EOF
    [crc] = s.handle(0.3, _req(M.MAV_FTP_OPCODE_CALCFILECRC, b"@PARAM/param.pck"))
    assert struct.unpack("<I", Op.parse(crc).data)[0] == crc32_px4(b"".join(b.data for b in burst[:-1]) + burst[-1].data)
    [listing] = s.handle(0.4, _req(M.MAV_FTP_OPCODE_LISTDIRECTORY, b"@PARAM"))
    assert Op.parse(listing).data == f"Fparam.pck\t{size}\0".encode()
    assert Op.parse(s.handle(0.5, _req(M.MAV_FTP_OPCODE_TERMINATESESSION, session=137))[0]).opcode == M.MAV_FTP_OPCODE_ACK
    assert crc32_px4(b"123456789") == 0x2DFD2D88  # CRC-32 with init 0 and no final XOR


def test_the_flight_logs_are_listed_and_read_where_px4_keeps_them(tmp_path) -> None:
    log = tmp_path / "vehicle_1.ulg"
    log.write_bytes(bytes(range(256)) * 3)
    s = FtpServer(lambda: [], lambda: [log])
    listing = {p: Op.parse(s.handle(0.0, _req(M.MAV_FTP_OPCODE_LISTDIRECTORY, p))[0]).data
               for p in (b"/", b"/fs", b"/fs/microsd", b"/fs/microsd/log")}
    assert listing == {b"/": b"D@PARAM\0Dfs\0", b"/fs": b"Dmicrosd\0", b"/fs/microsd": b"Dlog\0",
                       b"/fs/microsd/log": b"Fvehicle_1.ulg\t768\0"}
    [ack] = s.handle(0.1, _req(M.MAV_FTP_OPCODE_OPENFILERO, b"/fs/microsd/log/vehicle_1.ulg", session=2))
    assert struct.unpack("<I", Op.parse(ack).data)[0] == 768
    burst = [Op.parse(p) for p in s.handle(0.2, _req(M.MAV_FTP_OPCODE_BURSTREADFILE, session=2))]
    assert b"".join(b.data for b in burst if b.opcode == M.MAV_FTP_OPCODE_ACK) == log.read_bytes()


def test_an_idle_session_closes_and_a_short_payload_is_rejected() -> None:
    s = _server()
    s.handle(0.0, _req(M.MAV_FTP_OPCODE_OPENFILERO, b"@PARAM/param.pck"))
    [nak] = s.handle(11.0, _req(M.MAV_FTP_OPCODE_READFILE))
    assert Op.parse(nak).data[0] == M.MAV_FTP_ERR_INVALIDSESSION
    with pytest.raises(ValueError):
        s.handle(0.0, b"\x01\x02")


def test_ftp_requests_addressed_elsewhere_are_ignored_and_short_ones_counted(v: InProcessVehicle) -> None:
    v.send(v.mav.file_transfer_protocol_encode(0, 9, 1, list(_req(M.MAV_FTP_OPCODE_OPENFILERO, b"@PARAM/param.pck"))))
    assert not [m for m in v.run(0.05) if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    v.send(v.mav.file_transfer_protocol_encode(0, 2, 1, [1, 2] + [0] * 249))  # a zero-trimmed empty header is valid
    v.run(0.02)
    assert v.vehicle.server.rejected_total == 0

"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) as PX4 answers a ground station (`src/modules/mavlink/mavlink_ftp.cpp`,
`mavlink_ftp_param.cpp`): the virtual parameter file `@PARAM/param.pck` (list, open, read, burst read, CRC32),
the vehicle's flight logs where PX4 keeps them on its SD card (`fs/microsd/log/`, read-only), and a NAK for
everything else, so MAVProxy and QGroundControl fall back to the parameter protocol at once.
Sans-IO: a request payload in, reply payloads out.

Payload: 12-byte header `<HBBBBBBI` (seq, session, opcode, size, req_opcode, burst_complete, padding, offset),
then up to 239 data bytes. A reply is the request with seq + 1, opcode ACK/NAK and req_opcode = the request's.
Deviation from PX4: replies carry the session id the client chose (PX4 uses session 0 only and NAKs others;
MAVProxy 1.8.75 picks a random session per operation and routes replies by it), and a few sessions may be
open at once.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence
from urllib.parse import parse_qs

from gcs.mavlink.px4 import mavlink2

from .param_table import INT32

M = mavlink2
HEADER = struct.Struct("<HBBBBBBI")
PAYLOAD_LEN = 251
MAX_DATA = PAYLOAD_LEN - HEADER.size  # 239
ACK, NAK = M.MAV_FTP_OPCODE_ACK, M.MAV_FTP_OPCODE_NAK
MAX_SESSIONS = 4
SESSION_IDLE_S = 10.0  # PX4 closes an idle session after this
BURST_MAX_BYTES = 35_000  # PX4 marks burst_complete after about this much (the client asks for more)
PARAM_FILE = "@PARAM/param.pck"
PARAM_DIR = "@PARAM"
LOG_DIR = "fs/microsd/log"  # PX4's log directory on the SD card
PCK_MAGIC, PCK_MAGIC_DEFAULTS = 0x671B, 0x671C
PCK_INT32, PCK_FLOAT = 3, 4
PCK_HAS_DEFAULT = 1 << 4
WRITE_OPS = (M.MAV_FTP_OPCODE_CREATEFILE, M.MAV_FTP_OPCODE_WRITEFILE, M.MAV_FTP_OPCODE_REMOVEFILE,
             M.MAV_FTP_OPCODE_CREATEDIRECTORY, M.MAV_FTP_OPCODE_REMOVEDIRECTORY, M.MAV_FTP_OPCODE_OPENFILEWO,
             M.MAV_FTP_OPCODE_TRUNCATEFILE, M.MAV_FTP_OPCODE_RENAME)
Typed = Sequence[tuple[str, float, int, float]]  # (name, value, MAV_PARAM_TYPE, default), in index order


def encode_param_pck(params: Typed, with_defaults: bool = False, block: int = MAX_DATA) -> bytes:
    """The @PARAM/param.pck format (ArduPilot's, which PX4 serves): names prefix-compressed against the previous
    one; with defaults, an entry whose value differs from its default carries the default too. Zero padding
    keeps each value (and default) inside one `block`-sized read, as PX4 does."""
    magic = PCK_MAGIC_DEFAULTS if with_defaults else PCK_MAGIC
    out = bytearray(struct.pack("<HHH", magic, len(params), len(params)))
    prev = b""
    for name, value, kind, default in params:
        n = name.encode()
        common = 0
        while common < min(len(n), len(prev), 15) and n[common] == prev[common]:
            common += 1
        if common == len(n):  # an empty suffix is not representable
            common -= 1
        suffix = n[common:]
        fmt, ptype = ("<i", PCK_INT32) if kind == INT32 else ("<f", PCK_FLOAT)
        val = struct.pack(fmt, int(value) if kind == INT32 else value)
        if with_defaults and value != default:
            val += struct.pack(fmt, int(default) if kind == INT32 else default)
            ptype |= PCK_HAS_DEFAULT
        entry = bytes((ptype, common | ((len(suffix) - 1) << 4))) + suffix + val
        tail = (len(out) + len(entry)) % block
        if 0 < tail < len(val):
            out += bytes(len(val) - tail)
        out += entry
        prev = n
    return bytes(out)


def crc32_px4(data: bytes) -> int:
    """PX4's `crc32part(data, n, 0)`: reflected 0xEDB88320, initial value 0, no final XOR."""
    return zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF


@dataclass(frozen=True)
class Op:
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @classmethod
    def parse(cls, payload: bytes | Sequence[int]) -> "Op":
        raw = bytes(payload)
        if len(raw) < HEADER.size:
            raise ValueError(f"FTP payload of {len(raw)} bytes, shorter than its header")
        seq, session, opcode, size, req, burst, _pad, offset = HEADER.unpack_from(raw)
        return cls(seq, session, opcode, size, req, burst, offset, raw[HEADER.size:HEADER.size + size])

    def reply(self, opcode: int, data: bytes = b"", offset: int | None = None, burst_complete: int = 0,
              seq_step: int = 1) -> bytes:
        head = HEADER.pack((self.seq + seq_step) % 65536, self.session, opcode, len(data), self.opcode,
                           burst_complete, 0, self.offset if offset is None else offset)
        return (head + data).ljust(PAYLOAD_LEN, b"\0")

    def nak(self, error: int) -> bytes:
        return self.reply(NAK, bytes((error,)))


@dataclass
class _Open:
    data: bytes
    touched: float


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return -1


class FtpServer:
    """The vehicle's MAVLink FTP server; `param_list()` gives the current parameters when the file is opened."""

    def __init__(self, param_list: Callable[[], Typed], flight_logs: Callable[[], list[Path]] = lambda: []) -> None:
        self._params = param_list
        self._logs = flight_logs
        self._open: dict[int, _Open] = {}
        self.naks = 0

    def handle(self, now: float, payload: bytes | Sequence[int]) -> list[bytes]:
        op = Op.parse(payload)
        for sid in [s for s, f in self._open.items() if now - f.touched > SESSION_IDLE_S]:
            del self._open[sid]
        out = self._dispatch(now, op)
        self.naks += sum(1 for p in out if p[3] == NAK)
        return out

    def _dispatch(self, now: float, op: Op) -> list[bytes]:
        code = op.opcode
        if op.size > MAX_DATA:
            return [op.nak(M.MAV_FTP_ERR_INVALIDDATASIZE)]
        if code == M.MAV_FTP_OPCODE_NONE:
            return [op.reply(ACK)]
        if code == M.MAV_FTP_OPCODE_RESETSESSION:
            self._open.clear()
            return [op.reply(ACK)]
        if code == M.MAV_FTP_OPCODE_TERMINATESESSION:
            if self._open.pop(op.session, None) is None:
                return [op.nak(M.MAV_FTP_ERR_INVALIDSESSION)]
            return [op.reply(ACK)]
        if code == M.MAV_FTP_OPCODE_LISTDIRECTORY:
            return [self._list(op)]
        if code == M.MAV_FTP_OPCODE_OPENFILERO:
            return [self._open_ro(now, op)]
        if code == M.MAV_FTP_OPCODE_READFILE:
            return [self._read(now, op)]
        if code == M.MAV_FTP_OPCODE_BURSTREADFILE:
            return self._burst(now, op)
        if code == M.MAV_FTP_OPCODE_CALCFILECRC:
            data = self._file(op.data)
            if data is None:
                return [op.nak(M.MAV_FTP_ERR_FILENOTFOUND)]
            return [op.reply(ACK, struct.pack("<I", crc32_px4(data)))]
        if code in WRITE_OPS:
            return [op.nak(M.MAV_FTP_ERR_FILEPROTECTED)]  # a read-only, virtual file system
        return [op.nak(M.MAV_FTP_ERR_UNKNOWNCOMMAND)]

    def _file(self, raw_path: bytes) -> bytes | None:
        """The content of a path, or None. `@PARAM/param.pck[?withdefaults=1&start=N&count=N]` is the only file."""
        text = raw_path.split(b"\0", 1)[0].decode(errors="replace").lstrip("/")
        path, _, query = text.partition("?")
        if path.startswith(LOG_DIR + "/"):
            log = next((p for p in self._logs() if p.name == path[len(LOG_DIR) + 1:]), None)
            try:
                return None if log is None else log.read_bytes()
            except OSError:  # gone (or unreadable) since it was listed
                return None
        if path != PARAM_FILE:
            return None
        q = parse_qs(query)
        params = list(self._params())
        try:
            start = int(q.get("start", ["0"])[0])
            count = int(q.get("count", ["0"])[0])
        except ValueError:
            return None
        if start or count:
            params = params[start:start + count] if count > 0 else params[start:]
        return encode_param_pck(params, with_defaults=q.get("withdefaults", ["0"])[0] == "1")

    def _list(self, op: Op) -> bytes:
        path = op.data.split(b"\0", 1)[0].decode(errors="replace").strip("/")
        parents = {"fs": "microsd", "fs/microsd": "log"}  # the way down to the log directory
        if path == "":
            entries = [f"D{PARAM_DIR}", "Dfs"]
        elif path in parents:
            entries = [f"D{parents[path]}"]
        elif path == PARAM_DIR:
            entries = [f"F{PARAM_FILE.split('/')[-1]}\t{len(self._file(PARAM_FILE.encode()) or b'')}"]
        elif path == LOG_DIR:
            entries = [f"F{p.name}\t{_size(p)}" for p in self._logs() if _size(p) >= 0]
        else:
            return op.nak(M.MAV_FTP_ERR_FILENOTFOUND)
        body = bytearray()
        for entry in entries[op.offset:]:
            e = entry.encode() + b"\0"
            if len(body) + len(e) > MAX_DATA:
                break
            body += e
        if not body:
            return op.nak(M.MAV_FTP_ERR_EOF)
        return op.reply(ACK, bytes(body))

    def _open_ro(self, now: float, op: Op) -> bytes:
        if op.session not in self._open and len(self._open) >= MAX_SESSIONS:
            return op.nak(M.MAV_FTP_ERR_NOSESSIONSAVAILABLE)
        data = self._file(op.data)
        if data is None:
            return op.nak(M.MAV_FTP_ERR_FILENOTFOUND)
        self._open[op.session] = _Open(data, now)
        return op.reply(ACK, struct.pack("<I", len(data)))

    def _session(self, now: float, op: Op) -> _Open | None:
        f = self._open.get(op.session)
        if f is not None:
            f.touched = now
        return f

    def _read(self, now: float, op: Op) -> bytes:
        f = self._session(now, op)
        if f is None:
            return op.nak(M.MAV_FTP_ERR_INVALIDSESSION)
        if op.offset >= len(f.data):
            return op.nak(M.MAV_FTP_ERR_EOF)
        return op.reply(ACK, f.data[op.offset:op.offset + MAX_DATA])  # the request's size is ignored, as by PX4

    def _burst(self, now: float, op: Op) -> list[bytes]:
        """Consecutive ACKs of up to 239 bytes from the offset (seq + 1, + 2, ...); the last one of a burst has
        burst_complete = 1; at the end of the file a NAK EOF with offset = file size, as PX4 sends it."""
        f = self._session(now, op)
        if f is None:
            return [op.nak(M.MAV_FTP_ERR_INVALIDSESSION)]
        size = len(f.data)
        if op.offset >= size:
            return [op.reply(NAK, bytes((M.MAV_FTP_ERR_EOF,)), offset=size, burst_complete=1)]
        out, offset, step = [], op.offset, 1
        end = min(size, op.offset + BURST_MAX_BYTES)
        while offset < end:
            chunk = f.data[offset:offset + MAX_DATA]
            last = offset + len(chunk) >= end
            out.append(op.reply(ACK, chunk, offset=offset, burst_complete=int(last), seq_step=step))
            offset += len(chunk)
            step += 1
        if end == size and len(f.data[op.offset:]) % MAX_DATA == 0:  # no short packet said "end of file"
            out.append(op.reply(NAK, bytes((M.MAV_FTP_ERR_EOF,)), offset=size, burst_complete=1, seq_step=step))
        return out


"""ULog, the log format PX4 writes (PX4's "ULog File Format", version 1), as a sans-IO encoder: each method
returns the bytes of one message, the caller writes them. Enough of the format for a flight log that PX4's
tools read: the header and flag bits, info and parameter messages, topic formats and subscriptions, data,
logged strings, parameter changes and sync markers. Little-endian throughout; no padding inside a topic (the
format string says what is where, so readers need none)."""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

MAGIC = b"ULog\x01\x12\x35"
FILE_VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
MAX_MESSAGE_BYTES = 0xFFFF  # msg_size is a uint16

# the field types of the format and their struct codes
TYPE_CODES = {
    "int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i", "uint32_t": "I",
    "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d", "bool": "?", "char": "c",
}
NUMPY_TYPES = {
    "int8_t": "i1", "uint8_t": "u1", "int16_t": "<i2", "uint16_t": "<u2", "int32_t": "<i4", "uint32_t": "<u4",
    "int64_t": "<i8", "uint64_t": "<u8", "float": "<f4", "double": "<f8", "bool": "?", "char": "S1",
}
# MAVLink severities (0 emergency .. 7 debug) are the levels of a logged string, written as ASCII digits
LOG_LEVEL_ASCII_BASE = ord("0")


class ULogError(ValueError):
    """A topic or message the format cannot carry."""


@dataclass(frozen=True)
class Topic:
    """A logged topic: its name and fields as (type, name), `uint64_t timestamp` first (in microseconds).
    An array field is written `float[4]`; its value is a sequence of that length."""

    name: str
    fields: tuple[tuple[str, str], ...]
    _struct: struct.Struct = field(init=False, repr=False, compare=False)
    _arrays: tuple[int, ...] = field(init=False, repr=False, compare=False)  # length of each field, 0: scalar

    def __post_init__(self) -> None:
        if not self.fields or self.fields[0] != ("uint64_t", "timestamp"):
            raise ULogError(f"topic {self.name}: its first field must be uint64_t timestamp")
        codes, arrays = ["<"], []
        for ftype, fname in self.fields:
            base, _, rest = ftype.partition("[")
            if base not in TYPE_CODES or not fname.isidentifier():
                raise ULogError(f"topic {self.name}: field {ftype} {fname} is not one ULog carries")
            n = int(rest.rstrip("]")) if rest else 0
            codes.append(f"{n}{TYPE_CODES[base]}" if n else TYPE_CODES[base])
            arrays.append(n)
        object.__setattr__(self, "_struct", struct.Struct("".join(codes)))
        object.__setattr__(self, "_arrays", tuple(arrays))

    @property
    def format(self) -> str:
        """The format message's text: `name:type field;type field;...`."""
        return f"{self.name}:" + "".join(f"{t} {n};" for t, n in self.fields)

    @property
    def size(self) -> int:
        return self._struct.size

    def message_dtype(self) -> np.dtype:
        """A whole data message of this topic (its header, msg_id, then the fields, packed) as a numpy record."""
        fields: list[tuple] = [("_msg_size", "<u2"), ("_msg_type", "u1"), ("_msg_id", "<u2")]
        for (ftype, fname), n in zip(self.fields, self._arrays):
            base = NUMPY_TYPES[ftype.partition("[")[0]]
            fields.append((fname, base, (n,)) if n else (fname, base))
        return np.dtype(fields)

    def pack(self, values: tuple) -> bytes:
        """One sample, its values in field order (an array field: a sequence of its length)."""
        if not any(self._arrays):
            return self._struct.pack(*values)
        flat: list = []
        for n, value in zip(self._arrays, values):
            if n:
                flat.extend(value)
            else:
                flat.append(value)
        return self._struct.pack(*flat)

    def data_header(self, msg_id: int) -> bytes:
        """The first bytes of every data message of this topic under `msg_id` (its size is fixed)."""
        return struct.pack("<HBH", 2 + self.size, ord("D"), msg_id)


def _message(msg_type: str, payload: bytes) -> bytes:
    if len(payload) > MAX_MESSAGE_BYTES:
        raise ULogError(f"a ULog '{msg_type}' message of {len(payload)} bytes is longer than {MAX_MESSAGE_BYTES}")
    return struct.pack("<HB", len(payload), ord(msg_type)) + payload


def header(start_us: int) -> bytes:
    """The file header and the flag bits message that must follow it (no flags set, nothing appended)."""
    return MAGIC + struct.pack("<BQ", FILE_VERSION, start_us) + _message("B", bytes(16) + struct.pack("<3Q", 0, 0, 0))


def _key_value(type_name: str, key: str, value: bytes) -> bytes:
    k = f"{type_name} {key}".encode()
    if len(k) > 255:
        raise ULogError(f"the key {key!r} is too long")
    return struct.pack("<B", len(k)) + k + value


def info(key: str, value: str | int, int_type: str = "int32_t") -> bytes:
    """An information message: a string (`char[n] key`) or an integer of `int_type` (`uint32_t ver_sw_release`)."""
    if isinstance(value, str):
        raw = value.encode()
        return _message("I", _key_value(f"char[{len(raw)}]", key, raw))
    return _message("I", _key_value(int_type, key, struct.pack("<" + TYPE_CODES[int_type], value)))


def parameter(name: str, value: float, is_integer: bool) -> bytes:
    """A parameter (in the definitions: its value at start; in the data section: a change)."""
    if is_integer:
        return _message("P", _key_value("int32_t", name, struct.pack("<i", int(value))))
    return _message("P", _key_value("float", name, struct.pack("<f", float(value))))


def format_message(topic: Topic) -> bytes:
    return _message("F", topic.format.encode())


def subscription(topic: Topic, msg_id: int, multi_id: int = 0) -> bytes:
    """`A`: from here on, data messages of `msg_id` are samples of `topic` (instance `multi_id`)."""
    return _message("A", struct.pack("<BH", multi_id, msg_id) + topic.name.encode())


def data(msg_id: int, topic: Topic, values: tuple) -> bytes:
    return _message("D", struct.pack("<H", msg_id) + topic.pack(values))


def data_rows(msg_id: int, topic: Topic, columns: dict[str, np.ndarray], n: int) -> np.ndarray:
    """`n` data messages of `topic` at once, as a structured array whose bytes are the messages (`.tobytes()`: the
    same bytes as `n` calls of `data`), their fields from `columns` (name -> (n,) or (n, k) array; a field left out
    is zero), each in its logged type (what a reader of the file gets back)."""
    rows = np.zeros(n, dtype=topic.message_dtype())
    rows["_msg_size"], rows["_msg_type"], rows["_msg_id"] = 2 + topic.size, ord("D"), msg_id
    for name, values in columns.items():
        rows[name] = values
    return rows


def logged_string(level: int, t_us: int, text: str) -> bytes:
    """`L`: a logged string (PX4 logs its console messages and every STATUSTEXT this way)."""
    return _message("L", struct.pack("<BQ", LOG_LEVEL_ASCII_BASE + min(max(level, 0), 7), t_us) + text.encode())


def sync() -> bytes:
    """`S`: a sync marker, from which a reader of a damaged file finds the next message."""
    return _message("S", SYNC_MAGIC)

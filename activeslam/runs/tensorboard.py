"""A dependency-free TensorBoard scalar writer (TFRecord files of ``Event`` protos).

TensorBoard reads ``events.out.tfevents.*`` files: TFRecords (length, masked CRC-32C of the
length, payload, masked CRC-32C of the payload) whose payloads are ``tensorflow.Event``
protobufs. Scalars need three messages, encoded here by hand:
``Event{wall_time=1: double, step=2: int64, file_version=3: string, summary=5: Summary,
session_log=6: SessionLog}``, ``Summary{value=1: repeated Value}``,
``Value{tag=1: string, simple_value=2: float}``. A resumed run writes a
``SessionLog(START)`` at its resume step, which tells TensorBoard to drop the killed run's
later points.

Example::

    with EventWriter("runs/x") as tb:
        tb.scalar("train/return", 352.1, step=10)
"""

from __future__ import annotations

import os
import socket
import struct
import time

_POLY = 0x82F63B78  # CRC-32C (Castagnoli), reflected
_TABLE = []
for _i in range(256):
    _c = _i
    for _ in range(8):
        _c = (_c >> 1) ^ _POLY if _c & 1 else _c >> 1
    _TABLE.append(_c)


def crc32c(data: bytes) -> int:
    """CRC-32C of ``data`` (``crc32c(b"123456789") == 0xE3069283``)."""
    crc = 0xFFFFFFFF
    for b in data:
        crc = _TABLE[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def masked_crc32c(data: bytes) -> int:
    crc = crc32c(data)
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def _varint(n: int) -> bytes:
    n &= (1 << 64) - 1  # int64 two's complement
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _field(number: int, wire: int, payload: bytes) -> bytes:
    key = _varint((number << 3) | wire)
    if wire == 2:
        return key + _varint(len(payload)) + payload
    return key + payload


def encode_event(wall_time: float, step: int, *, scalars: dict | None = None, file_version: str | None = None,
                 session_start: bool = False) -> bytes:
    """Serialise one ``Event`` proto."""
    msg = _field(1, 1, struct.pack("<d", wall_time)) + _field(2, 0, _varint(step))
    if file_version is not None:
        msg += _field(3, 2, file_version.encode())
    if scalars:
        values = b"".join(
            _field(1, 2, _field(1, 2, tag.encode()) + _field(2, 5, struct.pack("<f", float(v)))) for tag, v in scalars.items()
        )
        msg += _field(5, 2, values)
    if session_start:
        msg += _field(6, 2, _field(1, 0, _varint(1)))
    return msg


def tfrecord(payload: bytes) -> bytes:
    header = struct.pack("<Q", len(payload))
    return header + struct.pack("<I", masked_crc32c(header)) + payload + struct.pack("<I", masked_crc32c(payload))


class EventWriter:
    """Appends scalar events to a new ``events.out.tfevents.*`` file in ``logdir``."""

    def __init__(self, logdir: str, resume_step: int | None = None):
        os.makedirs(logdir, exist_ok=True)
        name = f"events.out.tfevents.{int(time.time())}.{socket.gethostname()}.{os.getpid()}"
        self.path = os.path.join(logdir, name)
        self._file = open(self.path, "ab")
        self._write(encode_event(time.time(), 0, file_version="brain.Event:2"))
        if resume_step is not None:
            self._write(encode_event(time.time(), resume_step, session_start=True))

    def _write(self, payload: bytes):
        self._file.write(tfrecord(payload))

    def scalars(self, values: dict, step: int):
        """Write several scalars at one ``step``."""
        self._write(encode_event(time.time(), int(step), scalars=values))

    def scalar(self, tag: str, value: float, step: int):
        self.scalars({tag: value}, step)

    def flush(self):
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self):
        if not self._file.closed:
            self.flush()
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_events(path: str) -> list[dict]:
    """Decode a file written by :class:`EventWriter` (for tests and quick looks): a list of
    ``{"step", "wall_time", "scalars": {tag: value}, "file_version", "session_start"}``;
    raises ValueError on a bad CRC."""
    events = []
    with open(path, "rb") as f:
        data = f.read()
    pos = 0
    while pos < len(data):
        header = data[pos : pos + 8]
        (length,) = struct.unpack("<Q", header)
        if struct.unpack("<I", data[pos + 8 : pos + 12])[0] != masked_crc32c(header):
            raise ValueError(f"{path}: bad length CRC at byte {pos}")
        payload = data[pos + 12 : pos + 12 + length]
        if struct.unpack("<I", data[pos + 12 + length : pos + 16 + length])[0] != masked_crc32c(payload):
            raise ValueError(f"{path}: bad payload CRC at byte {pos}")
        events.append(_decode_event(payload))
        pos += 16 + length
    return events


def _read_varint(buf: bytes, pos: int) -> tuple[int, int]:
    shift = n = 0
    while True:
        b = buf[pos]
        pos += 1
        n |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return n, pos


def _fields(buf: bytes):
    pos = 0
    while pos < len(buf):
        key, pos = _read_varint(buf, pos)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _read_varint(buf, pos)
        elif wire == 1:
            value, pos = buf[pos : pos + 8], pos + 8
        elif wire == 5:
            value, pos = buf[pos : pos + 4], pos + 4
        elif wire == 2:
            n, pos = _read_varint(buf, pos)
            value, pos = buf[pos : pos + n], pos + n
        else:
            raise ValueError(f"unsupported wire type {wire}")
        yield number, value


def _decode_event(buf: bytes) -> dict:
    event = {"step": 0, "wall_time": 0.0, "scalars": {}, "file_version": None, "session_start": False}
    for number, value in _fields(buf):
        if number == 1:
            event["wall_time"] = struct.unpack("<d", value)[0]
        elif number == 2:
            event["step"] = value
        elif number == 3:
            event["file_version"] = value.decode()
        elif number == 5:
            for _, v in _fields(value):
                tag, simple = None, None
                for n2, x in _fields(v):
                    if n2 == 1:
                        tag = x.decode()
                    elif n2 == 2:
                        simple = struct.unpack("<f", x)[0]
                event["scalars"][tag] = simple
        elif number == 6:
            event["session_start"] = any(n2 == 1 and x == 1 for n2, x in _fields(value))
    return event

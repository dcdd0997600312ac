"""The framing of samples on a remote edge (docs/distributed.md, "Data samples").

Little-endian fixed headers::

    data:   "C3DT" u8 version=2  u8 kind=1  u64 index  u64 seq  payload (core3d codec bytes)
    end:    "C3DT" u8 version=2  u8 kind=2  u64 count  u64 0
    credit: "C3DT" u8 version=2  u8 kind=3  u64 consumed  u64 window

The window is the receiver's: it announces it in every credit and the sender obeys it.
"""

import struct
from dataclasses import dataclass
from typing import Union

MAGIC = b"C3DT"
VERSION = 2
KIND_DATA, KIND_END, KIND_CREDIT = 1, 2, 3
_HEADER = struct.Struct("<4sBBQQ")
_CREDIT = struct.Struct("<4sBBQQ")
DATA_HEADER_LEN = _HEADER.size


class WireError(ValueError):
    """A sample that is not a valid core3d transport sample."""


@dataclass(frozen=True)
class Data:
    index: int
    seq: int
    payload: memoryview


@dataclass(frozen=True)
class End:
    count: int


def encode_data(index: int, seq: int, payload: bytes) -> bytes:
    return _HEADER.pack(MAGIC, VERSION, KIND_DATA, index, seq) + payload


def encode_end(count: int) -> bytes:
    return _HEADER.pack(MAGIC, VERSION, KIND_END, count, 0)


@dataclass(frozen=True)
class Credit:
    consumed: int
    window: int


def encode_credit(consumed: int, window: int) -> bytes:
    return _CREDIT.pack(MAGIC, VERSION, KIND_CREDIT, consumed, window)


def _check(data: bytes, min_len: int) -> int:
    if len(data) < min_len:
        raise WireError(f"{len(data)} bytes is too short for a core3d transport header")
    if bytes(data[:4]) != MAGIC:
        raise WireError("not a core3d transport sample (bad magic)")
    if data[4] != VERSION:
        raise WireError(
            f"transport version {data[4]} is not supported (this package speaks version {VERSION})"
        )
    return data[5]


def decode_frame(data: bytes) -> Union[Data, End]:
    kind = _check(data, DATA_HEADER_LEN)
    _, _, _, first, second = _HEADER.unpack_from(data)
    if kind == KIND_DATA:
        return Data(first, second, memoryview(data)[DATA_HEADER_LEN:])
    if kind == KIND_END:
        if len(data) != DATA_HEADER_LEN:
            raise WireError(f"an end-of-stream sample carries {len(data) - DATA_HEADER_LEN} trailing bytes")
        return End(first)
    raise WireError(f"unknown sample kind {kind}")


def decode_credit(data: bytes) -> Credit:
    kind = _check(data, _CREDIT.size)
    if kind != KIND_CREDIT:
        raise WireError(f"unknown sample kind {kind}")
    if len(data) != _CREDIT.size:
        raise WireError(f"a credit sample carries {len(data) - _CREDIT.size} trailing bytes")
    _, _, _, consumed, window = _CREDIT.unpack_from(data)
    if window == 0:
        raise WireError("a credit sample announces a window of 0 (it must be at least 1)")
    return Credit(consumed, window)

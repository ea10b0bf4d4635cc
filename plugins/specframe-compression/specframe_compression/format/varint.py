"""Varints (LEB128) and zigzag mapping, and the bounds-checked payload reader of the codecs.

uvarint = LEB128: 7 bits per byte, low first, the high bit set on every byte but the last.
zigzag maps int64 to uint64 as ``0, -1, 1, -2, ... -> 0, 1, 2, 3, ...``.
"""

from __future__ import annotations

import numpy as np

from specframe.errors import CodecError

#: The largest uint64.
U64 = (1 << 64) - 1


def zigzag(v: np.ndarray) -> np.ndarray:
    """int64 → uint64: 0, -1, 1, -2, ... → 0, 1, 2, 3, ..."""
    v = v.astype(np.int64, copy=False)
    return ((v << np.int64(1)) ^ (v >> np.int64(63))).view(np.uint64)


def unzigzag(u: np.ndarray) -> np.ndarray:
    u = u.astype(np.uint64, copy=False)
    return ((u >> np.uint64(1)) ^ (np.uint64(0) - (u & np.uint64(1)))).view(np.int64)


_VARINT_LIMITS = np.array([1 << (7 * k) for k in range(1, 10)], dtype=np.uint64)


def varints(u: np.ndarray) -> bytes:
    """LEB128 serialization of a uint64 array (vectorized)."""
    if u.size == 0:
        return b""
    nb = 1 + (u[:, None] >= _VARINT_LIMITS[None, :]).sum(axis=1)
    total = int(nb.sum())
    owner = np.repeat(np.arange(u.size), nb)
    starts = np.cumsum(nb) - nb
    k = np.arange(total) - np.repeat(starts, nb)
    byte = (u[owner] >> (np.uint64(7) * k.astype(np.uint64))) & np.uint64(0x7F)
    more = k < (nb[owner] - 1)
    return (byte.astype(np.uint8) | (more.astype(np.uint8) << np.uint8(7))).tobytes()


def unvarints(data: bytes, n: int, where: str) -> np.ndarray:
    """Inverse of :func:`varints`: exactly ``n`` values filling ``data`` exactly."""
    b = np.frombuffer(data, dtype=np.uint8)
    if n == 0:
        if b.size:
            raise CodecError(f"{where}: {b.size} bytes of varints for 0 values")
        return np.zeros(0, dtype=np.uint64)
    ends = np.flatnonzero(b < 0x80)
    if ends.size != n or ends[-1] != b.size - 1:
        raise CodecError(f"{where}: the varints hold {ends.size} values (and {b.size - 1 - (ends[-1] if ends.size else -1)} "
                         f"dangling bytes), {n} expected")
    starts = np.empty(n, dtype=np.int64)
    starts[0] = 0
    starts[1:] = ends[:-1] + 1
    lens = ends - starts + 1
    if lens.max() > 10 or np.any((lens == 10) & (b[ends] > 1)):
        raise CodecError(f"{where}: a varint exceeds 64 bits")
    k = (np.arange(b.size) - np.repeat(starts, lens)).astype(np.uint64)
    part = (b & np.uint8(0x7F)).astype(np.uint64) << (np.uint64(7) * k)
    return np.add.reduceat(part, starts)


def put_uvarint(out: bytearray, v: int) -> None:
    v = int(v)
    while v >= 0x80:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)


class ByteReader:
    """A bounds-checked reader of a codec payload (offsets in messages are payload offsets)."""

    def __init__(self, data: bytes, where: str):
        self.data, self.where, self.pos = data, where, 0

    @classmethod
    def of(cls, data, where: str) -> "ByteReader":
        """A reader of ``data`` (bytes, bytearray or memoryview; anything else is a :class:`CodecError`)."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise CodecError(f"{where}: expected bytes, got {type(data).__name__}")
        return cls(bytes(data), where)

    def u8(self, what: str) -> int:
        if self.pos >= len(self.data):
            raise CodecError(f"{self.where}: truncated at byte {self.pos} (reading {what})")
        self.pos += 1
        return self.data[self.pos - 1]

    def uvarint(self, what: str, limit: int = U64) -> int:
        v = shift = 0
        start = self.pos
        while True:
            if self.pos >= len(self.data):
                raise CodecError(f"{self.where}: truncated at byte {self.pos} (reading {what})")
            byte = self.data[self.pos]
            self.pos += 1
            v |= (byte & 0x7F) << shift
            if byte < 0x80:
                break
            shift += 7
            if shift > 63:
                raise CodecError(f"{self.where}: the varint at byte {start} ({what}) exceeds 64 bits")
        if v > limit:
            raise CodecError(f"{self.where}: {what} at byte {start} is {v}, at most {limit} is possible here")
        return v

    def take(self, n: int, what: str) -> bytes:
        if n > len(self.data) - self.pos:
            raise CodecError(f"{self.where}: truncated at byte {len(self.data)} ({what} needs {n} bytes, "
                             f"{len(self.data) - self.pos} remain)")
        self.pos += n
        return self.data[self.pos - n:self.pos]

    def rest(self) -> bytes:
        out = self.data[self.pos:]
        self.pos = len(self.data)
        return out



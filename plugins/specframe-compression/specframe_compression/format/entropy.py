"""Entropy coding of integer arrays (:func:`encode_ints`, :func:`decode_ints`): a static-model rANS
coder over zigzag symbols with escape classes for large values, raced against ``lzma`` and ``zlib``
on a varint serialization, the smallest stored. Decoding corrupt data raises
:class:`~specframe.errors.CodecError`, in time and memory bounded by the payload.

Integer-array coding (:func:`encode_ints`)
------------------------------------------
``u8 method | uvarint count | method payload``; uvarint = LEB128 (7 bits per byte, low first).
Values are zigzag mapped first (``0, -1, 1, -2, ... -> 0, 1, 2, 3, ...``). Methods:

* ``0`` raw: ``count`` uvarints;
* ``1`` rANS: ``uvarint S | uvarint A | u8 scale | A uvarint frequencies (sum 2**scale) |
  uvarint raw-bit length | raw bits | u32 final state | u16 words``. Symbols ``0..S-1`` are the
  zigzag values themselves; a value ``u >= S`` is the escape symbol ``S + k`` with
  ``k = floor(log2(u - S + 1))`` followed by the ``k`` low bits of ``u - S + 1`` in the raw-bit
  stream (MSB first, packed big-endian into bytes). 32-bit state, 16-bit renormalization
  (``L = 2**16``), the words in decoding order;
* ``2`` zlib (level 9; level 1 above 64 KiB of varints, where lzma wins anyway) of the raw uvarints;  ``3`` ``u8 log2(dictionary size)`` and lzma (raw
  LZMA2, preset ``9 | EXTREME``, the dictionary no larger than the input needs) of the raw uvarints.

The encoder picks ``S`` and ``scale`` (12–16 bits) by an estimate of the coded size, then keeps
whichever method gives the fewest bytes, so the result is never larger than the lzma of the
varints. A count is only accepted if the payload could hold it: ≤ 1 value per byte for raw varints,
2048 (+ 65536) for rANS (its tables keep every frequency ≤ ``2**scale · 255/256``, so a symbol costs
≥ 0.0056 bits), 1100 for zlib and 8192 for lzma (their maximal ratios on runs of zeros are 1032:1
and ~7000:1). This bounds the memory and time a corrupt count can make the decoder spend.
"""

from __future__ import annotations

import lzma
import math
import operator
import struct
import zlib

import numpy as np

from specframe.errors import CodecError
from specframe_compression.format.errors import CodecParameterError
from specframe_compression.format.varint import U64, ByteReader, put_uvarint, unvarints, unzigzag, varints, zigzag

_M_RAW, _M_RANS, _M_ZLIB, _M_LZMA = 0, 1, 2, 3
_METHOD_NAMES = {_M_RAW: "raw", _M_RANS: "rANS", _M_ZLIB: "zlib", _M_LZMA: "lzma"}
_LZMA_PRESET = 9 | lzma.PRESET_EXTREME
_LZMA_DICT_BITS = (12, 26)  # preset 9 uses a 64 MiB dictionary; a smaller one is as good for a small input


def _lzma_filters(dict_bits: int) -> list:
    return [{"id": lzma.FILTER_LZMA2, "preset": _LZMA_PRESET, "dict_size": 1 << dict_bits}]


_RANS_L = 1 << 16
_MAX_DIRECT = 4096          # largest direct alphabet S
_RESERVE_SHIFT = 8          # every frequency ≤ M - M/256: each symbol costs ≥ 0.00565 bits
# how many values a payload byte can hold at most, per method (LZMA2 tops out near 7000:1 and
# deflate at 1032:1 on runs of zeros; rANS at 1416:1, see _RESERVE_SHIFT); the decoder refuses larger
# counts before allocating anything
_MAX_PER_BYTE = {0: 1, 1: 2048, 2: 1100, 3: 8192}
_COUNT_SLACK = {0: 0, 1: 65536, 2: 65536, 3: 65536}
_S_CANDIDATES = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024,
                 1536, 2048, 3072, 4096)


def _as_int_vector(values, what: str = "values") -> np.ndarray:
    a = np.asarray(values)
    if a.ndim != 1:
        raise CodecParameterError(f"{what} must be a 1-D array, got shape {a.shape}: flatten it with .ravel()")
    if a.size == 0:
        return np.zeros(0, dtype=np.int64)
    if a.dtype.kind == "b":
        return a.astype(np.int64)
    if a.dtype.kind == "u":
        if a.dtype.itemsize >= 8 and a.max() > np.iinfo(np.int64).max:
            raise CodecParameterError(f"{what} has values ≥ 2**63, which int64 cannot hold")
        return a.astype(np.int64)
    if a.dtype.kind == "i":
        return a.astype(np.int64, copy=False)
    if a.dtype.kind == "O":
        try:
            return np.array([operator.index(x) for x in a], dtype=np.int64)
        except (TypeError, OverflowError):
            pass
    raise CodecParameterError(f"{what} must be integers (int64), got dtype {a.dtype}: quantize floats first")


def _floor_log2(w: np.ndarray) -> np.ndarray:
    """floor(log2(w)) of a uint64 array of values ≥ 1 (exact, integer-only)."""
    k = np.zeros(w.shape, dtype=np.uint64)
    for sh in (32, 16, 8, 4, 2, 1):
        t = (w >> (k + np.uint64(sh))) != 0
        k += t.astype(np.uint64) * np.uint64(sh)
    return k


def _symbolize(uniq: np.ndarray, S: int) -> tuple[np.ndarray, np.ndarray]:
    """(symbol, raw-bit count) of each zigzag value in ``uniq`` for the direct alphabet size S."""
    sym = uniq.astype(np.int64, copy=True)
    nbits = np.zeros(uniq.shape, dtype=np.int64)
    big = uniq >= np.uint64(S)
    if big.any():
        k = _floor_log2(uniq[big] - np.uint64(S - 1)).astype(np.int64)
        sym[big] = S + k
        nbits[big] = k
    return sym, nbits


def _varint_len(x: np.ndarray) -> np.ndarray:
    return 1 + (x >= 128).astype(np.int64) + (x >= 16384).astype(np.int64)


def _choose_model(uniq: np.ndarray, counts: np.ndarray, n: int) -> tuple[float, int, int]:
    """(estimated bits, S, scale) of the cheapest rANS model for the zigzag histogram."""
    scale = int(min(16, max(12, n.bit_length() + 1)))
    M = 1 << scale
    top = int(uniq[-1]) if uniq.size else 0
    best = None
    for S in _S_CANDIDATES:
        sym, nbits = _symbolize(uniq, S)
        A = int(sym.max()) + 1
        hist = np.bincount(sym, weights=counts, minlength=A)
        present = hist > 0
        p = hist[present] / n
        bits = float(-(hist[present] * np.log2(p)).sum()) + float((nbits * counts).sum())
        f = np.maximum(np.round(hist * (M / n)), present)
        table = float(_varint_len(f).sum()) + 6
        bits += 8 * table + 48
        if best is None or bits < best[0]:
            best = (bits, S, scale)
        if S > top:
            break
    return best


def _quantize_freqs(hist: np.ndarray, scale: int) -> np.ndarray:
    """Integer frequencies ≥ 1 for each present symbol, summing to M = 2**scale, each ≤ M - M/256."""
    M = 1 << scale
    reserve = M >> _RESERVE_SHIFT
    hist = hist.astype(np.float64)
    present = np.flatnonzero(hist > 0)
    if present.size == 1:  # a constant array: keep a dummy symbol so no frequency reaches M
        hist = np.append(hist, 0.0) if present[0] == hist.size - 1 else hist
        dummy = present[0] + 1
        f = np.zeros(hist.size, dtype=np.int64)
        f[present[0]] = M - reserve
        f[dummy] = reserve
        return f
    total = hist.sum()
    exact = hist * (M / total)
    f = np.floor(exact).astype(np.int64)
    f[present] = np.maximum(f[present], 1)
    diff = M - int(f.sum())
    if diff > 0:  # hand out the rest by largest remainder
        rem = np.where(hist > 0, exact - f, -1.0)
        order = np.argsort(-rem, kind="stable")
        for idx in order[:diff]:
            f[idx] += 1
        diff = M - int(f.sum())
        if diff:
            f[int(np.argmax(f))] += diff
    while diff < 0:  # take from the symbols that lose least per unit (largest f)
        order = np.argsort(-f, kind="stable")
        for idx in order:
            if diff == 0 or f[idx] <= 1:
                break
            f[idx] -= 1
            diff += 1
    cap = M - reserve
    if f.max() > cap:
        big = int(np.argmax(f))
        excess = int(f[big]) - cap
        f[big] = cap
        others = present[present != big]
        f[others[0]] += excess
    return f


def _rans_payload(u: np.ndarray, uniq: np.ndarray, inverse: np.ndarray, counts: np.ndarray,
                  S: int, scale: int) -> bytes:
    sym_u, nbits_u = _symbolize(uniq, S)
    A = int(sym_u.max()) + 1
    freq = _quantize_freqs(np.bincount(sym_u, weights=counts, minlength=A), scale)
    A = freq.size
    out = bytearray()
    put_uvarint(out, S)
    put_uvarint(out, A)
    out.append(scale)
    for f in freq.tolist():
        put_uvarint(out, f)
    # raw bits of the escapes, MSB first
    sym = sym_u[inverse]
    nb = nbits_u[inverse]
    esc = nb > 0
    if esc.any():
        k = nb[esc]
        w = u[esc] - np.uint64(S - 1)
        T = int(k.sum())
        owner = np.repeat(np.arange(k.size), k)
        pos = np.arange(T) - np.repeat(np.cumsum(k) - k, k)
        shift = (k[owner] - 1 - pos).astype(np.uint64)
        bits = ((w[owner] >> shift) & np.uint64(1)).astype(np.uint8)
        raw = np.packbits(bits).tobytes()
    else:
        raw = b""
    put_uvarint(out, len(raw))
    out += raw
    # rANS, symbols encoded in reverse so that they decode forward
    start = (np.cumsum(freq) - freq).tolist()
    xmax_unit = (_RANS_L >> scale) << 16
    table = [(xmax_unit * f, f, st) for f, st in zip(freq.tolist(), start)]
    words = []
    push = words.append
    x = _RANS_L
    for xm, f, st in map(table.__getitem__, sym[::-1].tolist()):
        if x >= xm:
            push(x & 0xFFFF)
            x >>= 16
        x = ((x // f) << scale) + x % f + st
    words.reverse()
    out += struct.pack("<I", x)
    out += np.asarray(words, dtype="<u2").tobytes()
    return bytes(out)


def encode_ints(values) -> bytes:
    """Losslessly encode a 1-D int64 array; self-describing (the count is included).

    Tuned for quantized transform coefficients (roughly Laplacian around 0, rare large values) and
    indices: rANS over zigzag symbols with escape classes for large values, compared with ``zlib``
    and ``lzma`` of the varints; the smallest is stored (1-byte method id). Empty arrays take 2
    bytes. Raises :class:`CodecParameterError` (a ParameterError) unless ``values`` is 1-D integer.
    """
    v = _as_int_vector(values)
    n = v.size
    head = bytearray([_M_RAW])
    put_uvarint(head, n)
    if n == 0:
        return bytes(head)
    u = zigzag(v)
    var = varints(u)
    candidates = {_M_RAW: var}
    uniq, inverse, counts = np.unique(u, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    _, S, scale = _choose_model(uniq, counts.astype(np.float64), n)
    candidates[_M_RANS] = _rans_payload(u, uniq, inverse, counts.astype(np.float64), S, scale)
    # zlib only beats lzma on small inputs: full effort there, a quick pass on large ones
    candidates[_M_ZLIB] = zlib.compress(var, 9 if len(var) <= 1 << 16 else 1)
    dict_bits = min(max(_LZMA_DICT_BITS[0], (len(var) - 1).bit_length()), _LZMA_DICT_BITS[1])
    candidates[_M_LZMA] = bytes([dict_bits]) + lzma.compress(var, format=lzma.FORMAT_RAW,
                                                            filters=_lzma_filters(dict_bits))
    best = None
    for method, payload in candidates.items():
        if n > _MAX_PER_BYTE[method] * len(payload) + _COUNT_SLACK[method]:  # the decoder would refuse it
            continue
        if best is None or len(payload) < len(candidates[best]):
            best = method
    head[0] = best
    return bytes(head) + candidates[best]


def ints_method(data: bytes) -> str:
    """Name of the method an :func:`encode_ints` payload uses (for reports and tests)."""
    if not data:
        raise CodecError("<ints>: empty payload")
    return _METHOD_NAMES.get(data[0], f"unknown ({data[0]})")


def _ints_head(data: bytes, where: str) -> tuple[ByteReader, int, int]:
    """The reader after the method id and the count of an :func:`encode_ints` payload, the method and
    the count, which is refused if the payload could not hold it."""
    rd = ByteReader.of(data, where)
    method = rd.u8("the method id")
    if method not in _METHOD_NAMES:
        raise CodecError(f"{where}: unknown integer coding method {method} (this specframe knows 0-3): the "
                         f"data is corrupt or from a newer specframe")
    n = rd.uvarint("the value count")
    room = len(rd.data) - rd.pos
    if n > _MAX_PER_BYTE[method] * room + _COUNT_SLACK[method]:
        raise CodecError(f"{where}: the count {n} cannot fit in {room} bytes of payload: the data is corrupt")
    return rd, method, n


def ints_count(data: bytes, *, where: str = "<ints>") -> int:
    """The number of values an :func:`encode_ints` payload says it holds, read without decoding it.

    The count is checked against what the payload can hold (as :func:`decode_ints` does), so a
    caller can compare it with its own expectations before it decodes or allocates anything.
    """
    return _ints_head(data, where)[2]


def decode_ints(data: bytes, *, where: str = "<ints>") -> np.ndarray:
    """Inverse of :func:`encode_ints`: the int64 array. Corrupt data raises CodecError.

    Work and memory are bounded by the payload size: a count larger than the payload could hold is
    refused before anything is allocated, and every table, length and state is checked.
    """
    rd, method, n = _ints_head(data, where)
    if method == _M_RAW:
        u = unvarints(rd.rest(), n, where)
    elif method in (_M_ZLIB, _M_LZMA):
        u = unvarints(_inflate(rd.rest(), method, 10 * n, where), n, where)
    else:
        u = _rans_decode(rd, n, where)
    return unzigzag(u)


def _inflate(payload: bytes, method: int, max_len: int, where: str) -> bytes:
    try:
        if method == _M_ZLIB:
            d = zlib.decompressobj()
            out = d.decompress(payload, max_len + 1)
            complete = d.eof and not d.unused_data and not d.unconsumed_tail
        else:
            if not payload or not _LZMA_DICT_BITS[0] <= payload[0] <= _LZMA_DICT_BITS[1]:
                raise CodecError(f"{where}: the lzma dictionary size is corrupt")
            d = lzma.LZMADecompressor(format=lzma.FORMAT_RAW, filters=_lzma_filters(payload[0]))
            out = d.decompress(payload[1:], max_len + 1)
            complete = d.eof and not d.unused_data
    except (zlib.error, lzma.LZMAError, ValueError, MemoryError) as e:
        raise CodecError(f"{where}: the {_METHOD_NAMES[method]} stream is corrupt ({e})") from None
    if not complete or len(out) > max_len:
        raise CodecError(f"{where}: the {_METHOD_NAMES[method]} stream is corrupt or truncated")
    return out


def _rans_decode(rd: ByteReader, n: int, where: str) -> np.ndarray:
    S = rd.uvarint("the direct alphabet size", _MAX_DIRECT)
    if S < 1:
        raise CodecError(f"{where}: the direct alphabet size is 0")
    A = rd.uvarint("the alphabet size", S + 65)
    if A < 2:
        raise CodecError(f"{where}: the rANS alphabet has {A} symbols, at least 2 expected")
    scale = rd.u8("the frequency precision")
    if not 12 <= scale <= 16:
        raise CodecError(f"{where}: the frequency precision is {scale} bits, 12-16 expected")
    M = 1 << scale
    freq = [rd.uvarint("a frequency", M - (M >> _RESERVE_SHIFT)) for _ in range(A)]
    if sum(freq) != M:
        raise CodecError(f"{where}: the frequencies sum to {sum(freq)}, not {M}: the table is corrupt")
    rawlen = rd.uvarint("the raw-bit length", len(rd.data))
    raw = rd.take(rawlen, "the raw bits")
    (x,) = struct.unpack("<I", rd.take(4, "the rANS state"))
    body = rd.rest()
    if len(body) % 2:
        raise CodecError(f"{where}: the rANS stream has an odd number of bytes")
    if x < _RANS_L:
        raise CodecError(f"{where}: the rANS state {x} is out of range")
    # each value costs at least log2(M / max frequency) bits of the 16-bit words and the 32-bit
    # state (half of that, to be safe from rounding): a larger count is corrupt
    bits_min = 0.5 * math.log2(M / max(freq))
    if n > (8 * len(body) + 32) / bits_min + 64:
        raise CodecError(f"{where}: the count {n} cannot fit in {len(body)} bytes of rANS stream with this "
                         f"table: the data is corrupt")
    words = np.frombuffer(body, dtype="<u2").tolist()
    f_arr = np.asarray(freq, dtype=np.int64)
    slot_sym = np.repeat(np.arange(A), f_arr)
    start = np.cumsum(f_arr) - f_arr
    table = list(zip(slot_sym.tolist(), f_arr[slot_sym].tolist(), (np.arange(M) - start[slot_sym]).tolist()))
    mask = M - 1
    out = [0] * n
    pos, nw = 0, len(words)
    L = _RANS_L
    i = 0
    try:
        for i in range(n):
            s, f, bias = table[x & mask]
            out[i] = s
            x = f * (x >> scale) + bias
            if x < L:
                x = (x << 16) | words[pos]
                pos += 1
    except IndexError:
        raise CodecError(f"{where}: the rANS stream ends after {nw} words, before value {i + 1} of {n}: "
                         f"the data is truncated or corrupt") from None
    if x != L or pos != nw:
        raise CodecError(f"{where}: the rANS stream does not end where it should (state {x}, {nw - pos} words "
                         f"left): the data is corrupt")
    sym = np.asarray(out, dtype=np.int64)
    u = sym.astype(np.uint64)
    esc = sym >= S
    if esc.any():
        k = (sym[esc] - S)
        if k.max() > 63:
            raise CodecError(f"{where}: an escape class exceeds 64 bits: the data is corrupt")
        T = int(k.sum())
        if T > 8 * len(raw) or T + 8 <= 8 * len(raw):
            raise CodecError(f"{where}: the escapes need {T} raw bits, {8 * len(raw)} are stored: the data is corrupt")
        bits = np.unpackbits(np.frombuffer(raw, dtype=np.uint8))[:T].astype(np.uint64)
        low = np.zeros(k.size, dtype=np.uint64)
        has = k > 0
        if has.any():
            kk = k[has]
            pos_in = np.arange(T) - np.repeat(np.cumsum(kk) - kk, kk)
            shift = (np.repeat(kk, kk) - 1 - pos_in).astype(np.uint64)
            low[has] = np.add.reduceat(bits << shift, np.cumsum(kk) - kk)
        w = (np.uint64(1) << k.astype(np.uint64)) | low
        if np.any(w > np.uint64(U64 - (S - 1))):
            raise CodecError(f"{where}: an escaped value exceeds 64 bits: the data is corrupt")
        u[esc] = w + np.uint64(S - 1)
    elif raw:
        raise CodecError(f"{where}: {len(raw)} raw bytes but no escapes: the data is corrupt")
    return u


def ints_entropy_bits(values) -> float:
    """Zero-order empirical entropy, in bits (total, not per value), of the zigzag symbols.

    ``n * H`` with ``H = -sum p log2 p`` over the distinct values: what an ideal static coder
    with a free table would need; :func:`encode_ints` reports how close it gets.
    """
    v = _as_int_vector(values)
    if v.size == 0:
        return 0.0
    _, counts = np.unique(v, return_counts=True)
    c = counts.astype(np.float64)
    return float(-(c * np.log2(c / v.size)).sum())


def estimate_bits(values: list) -> float:
    """Estimated size in bits of encode_ints(values) (the rANS model estimate)."""
    if not values:
        return 16.0
    u = zigzag(np.asarray(values, dtype=np.int64))
    uniq, counts = np.unique(u, return_counts=True)
    return _choose_model(uniq, counts.astype(np.float64), u.size)[0]

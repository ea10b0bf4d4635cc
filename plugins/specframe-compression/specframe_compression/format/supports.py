"""The supports of the atom patches (section SUPP of the ``.sfc`` file), coded by context.

A patch of ``n_p`` vertices with a dictionary of ``m`` atoms splits its atom indices into
**contexts** of ``n_p`` consecutive atoms: context ``c = ⌊a / n_p⌋`` (capped at
:data:`MAX_CONTEXTS` − 1). For the spectral dictionaries these are exactly the atom families: the
scaling functions, each wavelet scale (one atom per centre vertex), then the Laplacian eigenvectors
(``mhb``, in frequency order). Within a context the ascending indices are coded as sorted gaps (the
first index minus the context's start, then differences − 1), so a Karni–Gotsman prefix costs
almost nothing and the entropy of each scale's gaps is coded with its own model.

Payload: ``u8 C`` (contexts), then ``C + 1`` length-prefixed (uvarint)
:func:`~specframe_compression.format.entropy.encode_ints` streams: the per-patch, per-context atom
counts (``C`` per atom patch, patch-major), then the gaps of context 0, 1, …, C − 1 (patch order).
"""

from __future__ import annotations

import numpy as np

from specframe.errors import CodecError
from specframe_compression.format.entropy import decode_ints, encode_ints, ints_count
from specframe_compression.format.varint import ByteReader, put_uvarint

#: The most contexts (atom families) a file may declare.
MAX_CONTEXTS = 40


def support_contexts(support: np.ndarray, n: int, m: int) -> np.ndarray:
    """The context of every atom index: ``min(a // n, C − 1)`` with ``C = n_contexts(n, m)``."""
    return np.minimum(np.asarray(support, dtype=np.int64) // max(int(n), 1), n_contexts(n, m) - 1)


def n_contexts(n: int, m: int) -> int:
    """Contexts of a patch of ``n`` vertices with ``m`` atoms: ``ceil(m / n)``, 1..MAX_CONTEXTS."""
    return int(min(MAX_CONTEXTS, max(1, -(-int(m) // max(int(n), 1)))))


def encode_supports(supports: list[np.ndarray], sizes: list[int], ms: list[int]) -> bytes:
    """The SUPP payload of the atom patches' ascending ``supports`` (``sizes`` their ``n_p``, ``ms``
    their dictionary sizes)."""
    C = max([n_contexts(n, m) for n, m in zip(sizes, ms)], default=1)
    counts = []
    gaps: list[list[np.ndarray]] = [[] for _ in range(C)]
    for s, n, m in zip(supports, sizes, ms):
        s = np.asarray(s, dtype=np.int64)
        ctx = support_contexts(s, n, m)
        for c in range(C):
            sc = s[ctx == c]
            counts.append(sc.size)
            if sc.size:
                gaps[c].append(np.concatenate([sc[:1] - c * n, np.diff(sc) - 1]))
    out = bytearray([C])
    streams = [np.asarray(counts, dtype=np.int64)] + [np.concatenate(g) if g else np.zeros(0, np.int64)
                                                       for g in gaps]
    for stream in streams:
        blob = encode_ints(stream)
        put_uvarint(out, len(blob))
        out += blob
    return bytes(out)


def _streams(data: bytes, where: str) -> list[bytes]:
    if not data:
        raise CodecError(f"{where}: the support section is empty")
    C = data[0]
    if not 1 <= C <= MAX_CONTEXTS:
        raise CodecError(f"{where}: {C} support contexts, expected 1..{MAX_CONTEXTS}: the file is corrupt")
    rd = ByteReader(data, where)
    rd.pos = 1
    out = []
    for _ in range(C + 1):
        length = rd.uvarint("a support stream length")
        out.append(rd.take(length, "a support stream"))
    if rd.pos != len(data):
        raise CodecError(f"{where}: {len(data) - rd.pos} trailing bytes in the support section: the file is corrupt")
    return out


def supports_count(data: bytes, *, where: str = "<supports>") -> int:
    """How many atom indices the payload holds (its gaps), read without decoding them."""
    return sum(ints_count(s, where=where) for s in _streams(data, where)[1:])


def decode_supports(data: bytes, sizes: list[int], ms: list[int], totals: list[int], *,
                    where: str = "<supports>") -> list[np.ndarray]:
    """The ascending supports of the atom patches (``totals`` their atom counts from MODE); every
    count and index is checked (a CodecError otherwise)."""
    streams = _streams(data, where)
    C = len(streams) - 1
    if ints_count(streams[0], where=where) != C * len(sizes):
        raise CodecError(f"{where}: the support counts do not match {len(sizes)} atom patches")
    counts = decode_ints(streams[0], where=where).reshape(len(sizes), C)
    if np.any(counts < 0) or not np.array_equal(counts.sum(axis=1), np.asarray(totals, dtype=np.int64)):
        raise CodecError(f"{where}: the support counts do not add up to the patches' atom counts")
    need = counts.sum(axis=0)
    gaps = []
    for c in range(C):
        if ints_count(streams[c + 1], where=where) != int(need[c]):
            raise CodecError(f"{where}: support context {c} holds the wrong number of indices")
        g = decode_ints(streams[c + 1], where=where)
        if np.any(g < 0) or np.any(g >= 1 << 40):
            raise CodecError(f"{where}: support context {c} has impossible gaps: the file is corrupt")
        gaps.append(g)
    pos = np.zeros(C, dtype=np.int64)
    out = []
    for p, (n, m) in enumerate(zip(sizes, ms)):
        parts = []
        for c in range(C):
            k = int(counts[p, c])
            if not k:
                continue
            if c >= n_contexts(n, m):
                raise CodecError(f"{where}: atom patch {p} uses support context {c} beyond its dictionary")
            idx = c * n + np.cumsum(gaps[c][pos[c]:pos[c] + k] + 1) - 1
            pos[c] += k
            hi = m if c == n_contexts(n, m) - 1 else (c + 1) * n
            if int(idx[-1]) >= hi:
                raise CodecError(f"{where}: atom patch {p}: atom index {int(idx[-1])} is outside its context "
                                 f"{c} (atoms {c * n}..{hi - 1} of {m})")
            parts.append(idx)
        out.append(np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64))
    return out

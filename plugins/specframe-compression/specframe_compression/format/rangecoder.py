"""A range coder with adaptive frequency tables (:class:`RangeEncoder`, :class:`RangeDecoder`,
:class:`AdaptiveModel`), for small alphabets whose statistics depend on a context.

The coder is the carry-propagating range coder of LZMA (Pavlov), used with frequencies instead of
binary probabilities: 32-bit ``range``, a 33-bit ``low`` whose carry goes into the cached byte,
renormalization by bytes below ``2**24``; the first byte (always 0) and the 3 final zero bytes of
the flush are not stored (the decoder reads zeros past the end). A symbol ``s`` with
cumulative frequency ``start``, frequency ``size`` and total ``total ≤ 2**13`` narrows the range to
``r = range // total``: ``low += r · start``, ``range = r · size``.

The model (one per context) starts every symbol at frequency :data:`INIT` and adds :data:`STEP`
to the coded one; when the total passes ``2**13`` all frequencies are halved (rounding up), so
old statistics fade. Until the first halving this is the Dirichlet estimator with parameter
``INIT / STEP = 1/4`` (Krichevsky–Trofimov's is 1/2; the CLERS statistics are skewed enough that
1/4 codes them in slightly fewer bits).
"""

from __future__ import annotations

from specframe.errors import CodecError

TOP = 1 << 24
MASK32 = 0xFFFFFFFF
INIT = 1
STEP = 4
MAX_TOTAL = 1 << 13
#: a symbol costs at least -log2(1 - 4 / MAX_TOTAL) bits (every frequency stays ≥ 1): the most
#: symbols of a 5-letter alphabet one byte can hold
MAX_PER_BYTE = 1500


class AdaptiveModel:
    """Adaptive frequencies of one context over ``n`` symbols (see the module docstring)."""

    __slots__ = ("freq", "total")

    def __init__(self, n: int):
        self.freq = [INIT] * n
        self.total = INIT * n

    def update(self, s: int) -> None:
        f = self.freq
        f[s] += STEP
        self.total += STEP
        if self.total > MAX_TOTAL:
            for i in range(len(f)):
                f[i] = (f[i] + 1) >> 1
            self.total = sum(f)


class RangeEncoder:
    """Encode symbols with :meth:`encode` (model, symbol); :meth:`finish` returns the bytes."""

    def __init__(self):
        self.low = 0
        self.range = MASK32
        self.cache = 0
        self.cache_size = 1
        self.out = bytearray()

    def _shift_low(self) -> None:
        low = self.low
        if low < 0xFF000000 or low > MASK32:
            carry = low >> 32
            temp = self.cache
            while True:
                self.out.append((temp + carry) & 0xFF)
                temp = 0xFF
                self.cache_size -= 1
                if not self.cache_size:
                    break
            self.cache = (low >> 24) & 0xFF
        self.cache_size += 1
        self.low = (low << 8) & MASK32

    def encode(self, model: AdaptiveModel, s: int) -> None:
        f = model.freq
        start = 0
        for i in range(s):
            start += f[i]
        r = self.range // model.total
        self.low += r * start
        self.range = r * f[s]
        while self.range < TOP:
            self.range <<= 8
            self._shift_low()
        model.update(s)

    def finish(self) -> bytes:
        """The bytes: any value in ``[low, low + range)`` ends the stream, so the one with the low
        24 bits clear is written and its 3 zero bytes are dropped (the decoder reads zeros past the
        end), and so is the first byte, always 0."""
        self.low = (self.low + TOP - 1) & ~(TOP - 1)  # < low + range, as range >= TOP
        for _ in range(5):
            self._shift_low()
        out = self.out
        assert out[0] == 0 and not any(out[-3:]), "the range coder's first and last 3 bytes are 0"
        return bytes(out[1:-3])


class RangeDecoder:
    """Decode what :class:`RangeEncoder` wrote; corrupt or truncated data raises CodecError."""

    def __init__(self, data: bytes, where: str):
        self.data = data
        self.pos = 4
        self.code = int.from_bytes(data[:4].ljust(4, b"\0"), "big")
        self.range = MASK32
        self.where = where

    def decode(self, model: AdaptiveModel) -> int:
        r = self.range // model.total
        v = self.code // r
        if v >= model.total:
            raise CodecError(f"{self.where}: the range-coded stream is corrupt (value out of range at byte {self.pos})")
        f = model.freq
        s = 0
        start = 0
        while start + f[s] <= v:
            start += f[s]
            s += 1
        self.code -= r * start
        self.range = r * f[s]
        while self.range < TOP:
            self.range <<= 8
            pos = self.pos
            self.code = ((self.code << 8) | (self.data[pos] if pos < len(self.data) else 0)) & MASK32
            self.pos = pos + 1
        model.update(s)
        return s

    def check_end(self) -> None:
        """Refuse a stream that does not end where the last symbol leaves the decoder: the encoder
        stores exactly the bytes read but the final 3 zeros, so a truncated or extended stream is
        refused (unless its symbols happen to need exactly that many bytes)."""
        if self.pos != len(self.data) + 3:
            raise CodecError(f"{self.where}: the range-coded stream has {len(self.data)} bytes, its symbols need "
                             f"{self.pos - 3}: the data is truncated or corrupt")

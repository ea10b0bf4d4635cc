"""The container of the ``.sfc`` file: a versioned binary file of checksummed, tagged sections
plus a JSON header (:func:`write_container`, :func:`container_bytes`, :func:`read_container`).

No pickle, no eval: everything read is parsed by hand and bounds-checked. Reading anything
(corrupt, truncated, hostile) raises :class:`~specframe.errors.CodecError` and nothing else, in
time and memory bounded by the size of the input.

Container layout
----------------
All integers little-endian, unsigned. CRC32 is :func:`zlib.crc32` (the one of zip, PNG, gzip).

=======================  ==========  =========================================================
field                    size        content
=======================  ==========  =========================================================
magic                    8           :data:`MAGIC` ``89 'S' 'F' 'C' 0D 0A 1A 0A`` (PNG-style: a
                                     file mangled by a text-mode transfer no longer matches)
major version            u16         :data:`FORMAT_VERSION` [0]
minor version            u16         :data:`FORMAT_VERSION` [1]
header length *h*        u32         bytes of the header
header                   *h*         raw DEFLATE (``wbits=-15``, level 9, preset dictionary
                                     :data:`HEADER_ZDICT`) of the UTF-8 JSON object, ``json.dumps(sort_keys=True,
                                     separators=(",", ":"))``, no NaN/inf; at most
                                     :data:`MAX_HEADER_JSON` bytes once inflated
header CRC32             u32         of the *h* header bytes
section count *n*        u32
*n* times:
  tag                    4           ASCII ``[A-Z0-9_]{4}``, unique in the file
  payload length *p*     u64
  payload CRC32          u32         of the *p* payload bytes
  payload                *p*
end marker               8           :data:`END_MARKER` ``b"SFC-END\\0"``; nothing may follow
=======================  ==========  =========================================================

Versioning policy: the major version changes when a reader of the previous major could not read
the file correctly (layout change, changed meaning of a section); the minor version changes when
sections or header keys are only *added*. A reader reads every file of its major, whatever the
minor (sections it does not know are kept in :attr:`Container.sections` for the caller to ignore),
and refuses other majors with a message saying which specframe to use. The checksums cover the
header and the payloads; a damaged length or count shows up as a truncation, a bad tag, a CRC
mismatch or a missing end marker. Versions: 1.0, the first; 1.1 adds the compressed-mesh section
``RCHK`` (the encoder's fingerprint of its reconstruction, :mod:`specframe_compression.format.fingerprint`);
2.0 deflates the header (a plain JSON header of about 800 bytes was 2 bits per vertex of a
3 000-vertex mesh) and changes the compressed-mesh sections (traversal order, rate–distortion
modes, :mod:`specframe_compression.format.codec`). Files of 1.x are refused with a message naming
their version.

Reading a path goes through :mod:`specframe._util.files`: a directory, a device (``/dev/zero``), a FIFO,
a socket, a symlink loop or a file larger than ``SPECFRAME_MAX_INPUT_BYTES`` (default 2 GiB) is
refused before anything is read, and a file whose first 8 bytes are not the signature before the
rest is read.
"""

from __future__ import annotations

import json
import math
import os
import struct
import zlib
from dataclasses import dataclass

from specframe.errors import CodecError, SpecframeError
from specframe_compression.format.errors import CodecFileNotFoundError, CodecParameterError

#: The first 8 bytes of every ``.sfc`` file (PNG-style: high bit, CR LF, Ctrl-Z, LF).
MAGIC = b"\x89SFC\r\n\x1a\n"
#: ``(major, minor)`` written by this version; files of the same major are read.
FORMAT_VERSION = (2, 0)
#: The largest header JSON a reader inflates (bytes).
MAX_HEADER_JSON = 1 << 20
#: The preset DEFLATE dictionary of the header (format 2.0; changing it changes the format): the
#: strings a compressed-mesh header repeats, so that a header of ~750 characters takes ~200 bytes.
HEADER_ZDICT = (
    b'"dictionary:mhb":"specframe-spectral 0.1.0","dictionary:sgw":"specframe-spectral 0.1.0",'
    b'"solver:smp":"specframe-pursuit 0.1.0","solver:somp":"specframe-pursuit 0.1.0","solver:truncation":'
    b'"specframe-pursuit 0.1.0","dictionary":"mhb","dictionary":"sgw","solver":"somp","solver":"smp",'
    b'"solver":"truncation","target":"bpv=","target":"max_error=","vertex_order":"input","connectivity":"in-order",'
    b'{"bits":12,"canonical_rtol":1e-06,"connectivity":"edgebreaker","format":"specframe.compressed-mesh",'
    b'"frame":{"centroid":[0.0,0.0,0.0],"scale":0.0},"n_faces":0,"n_patches":0,"n_vertices":0,"patch_size":1000,'
    b'"pipeline":{"dictionary":"sgw_mhb","dictionary_params":{"fraction":1.0,"lower":1.0,"n_scales":6},'
    b'"solver":"sormp","solver_params":{"correlation_dtype":"float32"}},"prefix_support":false,"ratio":0.2,'
    b'"residual_step":0.000,"smoothing":0.0,"step":0.000,"target":"ratio=0.2","versions":{"dictionary:sgw_mhb":'
    b'"specframe-spectral 0.1.0","solver:sormp":"specframe-pursuit 0.1.0","specframe":"0.1.0"},'
    b'"vertex_order":"traversal"}'
)
#: The last 8 bytes of every ``.sfc`` file.
END_MARKER = b"SFC-END\0"

_BYTES = "<bytes>"
_FIX = "decompress files written by `specframe compress`"
_CUT = "the file was cut short — copy it again"
_TAG_CHARS = frozenset(b"ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_")


@dataclass(frozen=True)
class Container:
    """A parsed ``.sfc`` container.

    ``version`` is the file's ``(major, minor)``; ``header`` its JSON object; ``sections`` maps each
    4-character tag to its payload, in file order (sections unknown to the caller are kept);
    ``size`` is the total size of the file in bytes.
    """

    version: tuple[int, int]
    header: dict
    sections: dict[str, bytes]
    size: int

    def section_sizes(self) -> dict[str, int]:
        """Payload size in bytes of each section, in file order."""
        return {tag: len(payload) for tag, payload in self.sections.items()}


def _check_json(value, where: str) -> None:
    """Raise unless ``value`` is made of JSON types only (exact round trip through json)."""
    if value is None or isinstance(value, (bool, str)):
        return
    if isinstance(value, int):
        if type(value) is not int:
            raise CodecParameterError(f"header{where} is a {type(value).__name__}: convert it with int()")
        return
    if isinstance(value, float):
        if type(value) is not float:
            raise CodecParameterError(f"header{where} is a {type(value).__name__}: convert it with float()")
        if not math.isfinite(value):
            raise CodecParameterError(f"header{where} is {value}: JSON has no NaN/infinity; store it as a string or drop it")
        return
    if type(value) is list:
        for i, item in enumerate(value):
            _check_json(item, f"{where}[{i}]")
        return
    if type(value) is dict:
        for key, item in value.items():
            if not isinstance(key, str):
                raise CodecParameterError(f"header{where} has the key {key!r}: JSON object keys must be str")
            _check_json(item, f"{where}[{key!r}]")
        return
    raise CodecParameterError(
        f"header{where} is a {type(value).__name__}, not a JSON type (dict, list, str, int, float, bool, None)"
        + ("; use a list" if isinstance(value, tuple) else "")
        + ("; convert numpy values with .tolist() or .item()" if type(value).__module__ == "numpy" else ""))


def container_bytes(header: dict, sections: dict[str, bytes]) -> bytes:
    """The bytes of a container (see the module docstring for the layout).

    ``header``: a dict of JSON types only (no NaN, no tuples, no numpy scalars); ``sections``: tag →
    bytes-like payload, tags exactly 4 characters of ``A-Z 0-9 _``, written in dict order.
    Raises :class:`CodecParameterError` (a CodecError and a ParameterError) for invalid input.
    """
    if type(header) is not dict:
        raise CodecParameterError(f"the header must be a dict (a JSON object), not {type(header).__name__}")
    _check_json(header, "")
    try:
        text = json.dumps(header, sort_keys=True, allow_nan=False, ensure_ascii=False, separators=(",", ":"))
        head = _deflate(text.encode("utf-8"))
    except (TypeError, ValueError, RecursionError) as e:  # pragma: no cover - _check_json catches these
        raise CodecParameterError(f"the header cannot be written as JSON: {e}") from None
    if len(head) > 0xFFFFFFFF:
        raise CodecParameterError(f"the header is {len(head)} bytes of JSON; at most 4 GiB fit")
    if not isinstance(sections, dict):
        raise CodecParameterError(f"sections must be a dict tag -> bytes, not {type(sections).__name__}")
    parts = [MAGIC, struct.pack("<HHI", FORMAT_VERSION[0], FORMAT_VERSION[1], len(head)), head,
             struct.pack("<II", zlib.crc32(head), len(sections))]
    for tag, payload in sections.items():
        if not (isinstance(tag, str) and len(tag) == 4 and tag.isascii() and set(tag.encode()) <= _TAG_CHARS):
            raise CodecParameterError(
                f"section tag {tag!r} is invalid: tags are exactly 4 characters of A-Z, 0-9 and _ (e.g. 'COEF')")
        if isinstance(payload, str) or not isinstance(payload, (bytes, bytearray, memoryview)):
            raise CodecParameterError(f"section {tag!r} is a {type(payload).__name__}; payloads must be bytes")
        payload = bytes(payload)
        parts.append(tag.encode("ascii") + struct.pack("<QI", len(payload), zlib.crc32(payload)))
        parts.append(payload)
    parts.append(END_MARKER)
    return b"".join(parts)


def write_container(path, header: dict, sections: dict[str, bytes]) -> int:
    """Write a container to ``path`` atomically; return the number of bytes written.

    The bytes (:func:`container_bytes`) go to a temporary file in the same directory, which is
    flushed, synced and renamed over ``path`` (:func:`os.replace`): readers see the old file or
    the complete new one, never a partial one. The temporary file is removed on failure.
    """
    from specframe._util.atomic import write_bytes

    return write_bytes(path, container_bytes(header, sections), error=CodecError, what="compressed file")


class _Cursor:
    """Bounds-checked reading of a container's bytes; every failure is a CodecError."""

    def __init__(self, data: bytes, name: str):
        self.data, self.name, self.pos, self.size = data, name, 0, len(data)

    def take(self, n: int, what: str) -> bytes:
        remain = self.size - self.pos
        if n > remain:
            raise CodecError(f"{self.name}: truncated at byte {self.size} of {self.pos + n} "
                             f"({what} needs {n} bytes, {remain} remain): {_CUT}")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def unpack(self, fmt: str, what: str) -> tuple:
        return struct.unpack(fmt, self.take(struct.calcsize(fmt), what))


def _check_signature(first: bytes, name: str) -> None:
    """Refuse, from its first bytes alone, what is not a ``.sfc`` file (before reading the rest)."""
    if not first:
        raise CodecError(f"{name}: the file is empty (0 bytes), not a specframe compressed mesh: it was cut "
                         f"short or never written — copy it again or compress the mesh again")
    if len(first) < len(MAGIC) or first[:len(MAGIC)] != MAGIC:
        if len(first) < len(MAGIC) and MAGIC.startswith(first):
            raise CodecError(f"{name}: truncated at byte {len(first)} of at least {len(MAGIC) + 24} (the "
                             f"signature needs {len(MAGIC)} bytes, {len(first)} remain): {_CUT}")
        raise _bad_magic(name, first[:len(MAGIC)])


def _source_bytes(source) -> tuple[bytes, str]:
    """The bytes of a container and its name for messages.

    A path goes through :mod:`specframe._util.files`: a missing file, a symlink loop, a directory, a
    device, FIFO or socket, and a file above ``SPECFRAME_MAX_INPUT_BYTES`` are refused before any
    read; then the first 8 bytes must be the signature before the rest is read (at most the limit).
    """
    if isinstance(source, (bytes, bytearray, memoryview)):
        return bytes(source), _BYTES
    from specframe._util.files import checked_input, max_input_bytes, read_input_bytes

    try:
        name = os.fspath(source)
    except TypeError:
        raise CodecError(f"cannot read a container from a {type(source).__name__}: give a path or bytes") from None
    if isinstance(name, bytes):
        name = os.fsdecode(name)
    try:
        limit = max_input_bytes()
    except SpecframeError as exc:
        raise CodecError(str(exc)) from None
    opts = dict(what="compressed mesh", error=CodecError, not_found=CodecFileNotFoundError, max_bytes=limit)
    path = checked_input(name, **opts)
    try:
        with open(path, "rb") as fh:
            first = fh.read(len(MAGIC))
    except OSError as e:
        raise CodecError(f"{name}: cannot read ({e.strerror or e}): check the permissions") from None
    _check_signature(first, name)
    try:
        size = os.stat(path).st_size
    except OSError as e:
        raise CodecError(f"{name}: cannot read ({e.strerror or e}): check the permissions") from None
    # read no more than the file holds (plus room for a little growth, which is refused): a read
    # buffer of the whole limit (2 GiB) would be reserved up front, even for a small file
    opts["max_bytes"] = min(limit, size + (1 << 20))
    try:
        return read_input_bytes(path, **opts), name
    except MemoryError:
        raise CodecError(f"{name}: too large to read into memory") from None


def _bad_magic(name: str, first: bytes) -> CodecError:
    hint = ""
    if first.startswith(b"\x89SFC"):
        hint = (" — it starts like one, so its line-end bytes were probably changed by a text-mode "
                "transfer (FTP ASCII mode, git autocrlf): transfer it again in binary mode")
    return CodecError(f"{name}: not a specframe compressed mesh (the first 8 bytes are {first!r}, expected "
                      f"the .sfc signature {MAGIC!r}){hint}; {_FIX}")


def read_container(source) -> Container:
    """Parse a container from a path or from bytes; every problem raises a CodecError.

    The message names the file (``"<bytes>"`` for bytes), the byte offset, what is wrong and how
    to fix it. A missing file raises :class:`CodecFileNotFoundError` (also a FileNotFoundError); a
    path that is not a regular file (a directory, a device such as ``/dev/zero``, a FIFO, a socket,
    a symlink loop) or is larger than ``SPECFRAME_MAX_INPUT_BYTES`` is refused before it is read
    (:mod:`specframe._util.files`), and a file whose first 8 bytes are not :data:`MAGIC` before the rest
    is read. Files of the same major version and any minor are read; other majors are refused.
    """
    data, name = _source_bytes(source)
    cur = _Cursor(data, name)
    _check_signature(data[:len(MAGIC)], name)
    cur.pos = len(MAGIC)
    major, minor = cur.unpack("<HH", "the version")
    if major > FORMAT_VERSION[0]:
        raise CodecError(f"{name}: written by a newer specframe (format {major}.{minor}; this version reads "
                         f"{FORMAT_VERSION[0]}.x): upgrade specframe")
    if major < FORMAT_VERSION[0]:
        raise CodecError(f"{name}: written in the old format {major}.{minor}, which this version (format "
                         f"{FORMAT_VERSION[0]}.x) no longer reads: decompress it with the specframe that "
                         f"wrote it and compress it again")
    (hlen,) = cur.unpack("<I", "the header length")
    at = cur.pos
    head = cur.take(hlen, "the header")
    (hcrc,) = cur.unpack("<I", "the header checksum")
    if zlib.crc32(head) != hcrc:
        raise CodecError(f"{name}: the header is corrupt (CRC32 mismatch over bytes {at}..{at + hlen}): the "
                         f"file was damaged — copy it again from the original")
    try:
        header = json.loads(_inflate(head, name, at).decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise CodecError(f"{name}: the header at byte {at} is not valid JSON ({type(e).__name__}: "
                         f"{str(e)[:200]}): the file was not written by specframe; {_FIX}") from None
    if type(header) is not dict:
        raise CodecError(f"{name}: the header at byte {at} is a JSON {type(header).__name__}, not an object: "
                         f"the file was not written by specframe; {_FIX}")
    (count,) = cur.unpack("<I", "the section count")  # each section takes ≥ 16 bytes: the loop is bounded
    sections: dict[str, bytes] = {}
    for i in range(count):
        at = cur.pos
        if cur.size - at < 16 + len(END_MARKER):
            raise CodecError(f"{name}: truncated at byte {cur.size} of at least {at + 16 + len(END_MARKER)} "
                             f"(section {i + 1} of {count} needs at least 16 bytes and the end marker 8 more, "
                             f"{cur.size - at} remain): {_CUT}")
        raw = cur.take(4, f"the tag of section {i + 1} of {count}")
        if not set(raw) <= _TAG_CHARS:
            raise CodecError(f"{name}: section {i + 1} of {count} at byte {at} has the bad tag {raw!r} (tags are 4 "
                             f"characters of A-Z 0-9 _): the file is corrupt — copy it again")
        tag = raw.decode("ascii")
        if tag in sections:
            raise CodecError(f"{name}: section {tag!r} at byte {at} appears twice: the file is corrupt or was "
                             f"not written by specframe; {_FIX}")
        length, crc = cur.unpack("<QI", f"the length and checksum of section {tag!r}")
        payload = cur.take(length, f"section {tag!r}")
        if zlib.crc32(payload) != crc:
            raise CodecError(f"{name}: section {tag!r} is corrupt (CRC32 mismatch over bytes {at + 16}.."
                             f"{at + 16 + length}): the file was damaged — copy it again from the original")
        sections[tag] = payload
    at = cur.pos
    end = cur.take(len(END_MARKER), "the end marker")
    if end != END_MARKER:
        raise CodecError(f"{name}: missing end marker at byte {at} (found {end!r}, expected {END_MARKER!r}): "
                         f"the file is corrupt — copy it again")
    if cur.pos != cur.size:
        raise CodecError(f"{name}: {cur.size - cur.pos} trailing bytes after the end marker at byte {at}: "
                         f"something was appended to the file — copy it again")
    return Container(version=(major, minor), header=header, sections=sections, size=cur.size)


def _deflate(data: bytes) -> bytes:
    c = zlib.compressobj(9, zlib.DEFLATED, -15, 9, zlib.Z_DEFAULT_STRATEGY, HEADER_ZDICT)
    return c.compress(data) + c.flush()


def _inflate(data: bytes, name: str, at: int) -> bytes:
    d = zlib.decompressobj(-15, HEADER_ZDICT)
    try:
        out = d.decompress(data, MAX_HEADER_JSON + 1)
    except zlib.error as e:
        raise CodecError(f"{name}: the header at byte {at} does not inflate ({e}): the file was not written by "
                         f"specframe; {_FIX}") from None
    if len(out) > MAX_HEADER_JSON or d.unconsumed_tail or not d.eof or d.unused_data:
        raise CodecError(f"{name}: the header at byte {at} is not one DEFLATE stream of at most {MAX_HEADER_JSON} "
                         f"bytes of JSON: the file was not written by specframe; {_FIX}")
    return out


def _reject_constant(token: str):
    raise ValueError(f"{token} is not valid JSON")



"""The mark vsmpc puts into the figures and animations it writes, and how it is recognised.

A PNG gets a ``tEXt`` chunk ``Software`` = ``vsmpc <version>`` right after its header (in place of
matplotlib's), a GIF a comment extension starting with ``vsmpc`` before its first image (after the
loop extension), an MP4 a top-level ``free`` box ``written by vsmpc`` at its end. The marks change
no pixel. A scenario file vsmpc writes (:meth:`vsmpc.scenario.Scenario.save`) starts with the comment
line ``# written by vsmpc <version>`` (:func:`toml_mark`). :mod:`vsmpc.outputs` reads the marks to tell
a file vsmpc wrote from a user's.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from pathlib import Path

SOFTWARE = "vsmpc"
"""The mark's text: what a PNG's ``Software`` chunk and a GIF's comment start with."""
_MP4_MARK = b"written by vsmpc"
_TOML_MARK = b"# written by vsmpc"


def _png_chunks(data: bytes) -> Iterator[tuple[bytes, bytes, int, int]]:
    """(type, payload, start, end) of each chunk of a PNG's bytes, up to and with the first IDAT."""
    pos = 8
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        yield kind, data[pos + 8 : min(pos + 8 + length, len(data))], pos, end
        if kind in (b"IDAT", b"IEND") or end > len(data):
            return
        pos = end


def _png_chunk(kind: bytes, payload: bytes) -> bytes:
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload))


def _software() -> bytes:
    from vsmpc._version import __version__

    return f"{SOFTWARE} {__version__}".encode("latin-1")


def _mark_png(data: bytes) -> bytes:
    out, rest = [data[:8]], []
    ihdr_end = None
    for kind, payload, start, end in _png_chunks(data):
        if kind == b"IHDR":
            ihdr_end = end
            continue
        if kind == b"tEXt" and payload.split(b"\0", 1)[0] == b"Software":
            rest.append((start, end, True))
        if kind == b"IDAT":
            break
    if ihdr_end is None:
        return data
    out.append(data[8:ihdr_end])
    out.append(_png_chunk(b"tEXt", b"Software\0" + _software()))
    pos = ihdr_end
    for start, end, _ in rest:  # drop the other Software chunks (matplotlib's)
        out.append(data[pos:start])
        pos = end
    out.append(data[pos:])
    return b"".join(out)


def png_is_marked(head: bytes) -> bool:
    for kind, payload, _, _ in _png_chunks(head):
        if kind == b"tEXt":
            key, _, text = payload.partition(b"\0")
            if key == b"Software" and text.startswith(SOFTWARE.encode()):
                return True
    return False


def _gif_blocks_start(data: bytes) -> int:
    packed = data[10]
    return 13 + (3 * 2 ** ((packed & 7) + 1) if packed & 0x80 else 0)


def _gif_sub_blocks(data: bytes, pos: int) -> tuple[bytes, int]:
    """The first sub-block's data and the position after the block's terminator."""
    first = b""
    while pos < len(data) and data[pos] != 0:
        n = data[pos]
        if not first:
            first = data[pos + 1 : pos + 1 + n]
        pos += n + 1
    return first, pos + 1


def _mark_gif(data: bytes) -> bytes:
    pos = _gif_blocks_start(data)
    if data[pos : pos + 2] == b"\x21\xff":  # the loop extension stays first
        _, pos = _gif_sub_blocks(data, pos + 2)
    text = _software()
    comment = b"\x21\xfe" + bytes([len(text)]) + text + b"\x00"
    return data[:pos] + comment + data[pos:]


def gif_is_marked(head: bytes) -> bool:
    if len(head) < 13:
        return False
    pos = _gif_blocks_start(head)
    while pos + 1 < len(head) and head[pos] == 0x21:
        label = head[pos + 1]
        first, pos = _gif_sub_blocks(head, pos + 2)
        if label == 0xFE and first.startswith(SOFTWARE.encode()):
            return True
    return False


def mp4_box() -> bytes:
    return struct.pack(">I", 8 + len(_MP4_MARK)) + b"free" + _MP4_MARK


def toml_mark() -> str:
    """The first line of a TOML file vsmpc writes: ``# written by vsmpc <version>`` (no newline)."""
    return "# written by " + _software().decode("latin-1")


def toml_is_marked(head: bytes) -> bool:
    """Whether the first line of a TOML file's bytes is the mark :func:`toml_mark` (of any version)."""
    first = head.split(b"\n", 1)[0].rstrip(b"\r")
    return first == _TOML_MARK or first.startswith(_TOML_MARK + b" ")


def mark(path: str | Path) -> None:
    """Put the mark of vsmpc into the PNG, GIF or MP4 file ``path`` (by its content; other files unchanged)."""
    p = Path(path)
    with open(p, "rb") as f:
        head = f.read(16)
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        data = p.read_bytes()
        if not png_is_marked(data[:65536]):
            p.write_bytes(_mark_png(data))
    elif head[:6] in (b"GIF87a", b"GIF89a") and len(head) >= 13:
        data = p.read_bytes()
        if not gif_is_marked(data[:65536]):
            p.write_bytes(_mark_gif(data))
    elif head[4:8] == b"ftyp":
        with open(p, "ab") as f:
            f.write(mp4_box())

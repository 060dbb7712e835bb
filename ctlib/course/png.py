# ctlib/course/png.py - the PNG frames a live canvas sends, encoded for speed
"""PNG frames for the live canvases, written in a few milliseconds.

ipympl's page shows a frame by loading it as an image, and a frame that arrives while the
one before is still loading replaces it.  A lost frame does no harm only if every frame is
the whole picture, so the live canvases send whole pictures (``image mode "full"``), never
differences from the frame before.  zlib takes 2.5-7 ms to compress one of ours;
:func:`frame_png` writes the compressed stream itself instead, in one pass compiled with
numba:

* each row is filtered with PNG's *Up* filter (bytes minus the bytes of the row above), so a
  row like the one above it (a plain background, a vertical line) becomes zeros;
* the stream is one deflate block with the fixed Huffman code (RFC 1951, section 3.2.6) in a
  zlib stream (RFC 1950): a run of zero bytes is one literal 0 and matches of distance 1, a
  run of equal pixels is matches of distance 4, every other byte a literal;
* the Adler-32 check of the zlib stream is kept as it goes, a run of zeros in one step.

:func:`png_bytes` (zlib) writes the smaller files for pictures that are kept (an
embedded figure).  Every frame is checked in ``tests/test_png.py`` by decoding it with zlib
and Pillow.
"""
from __future__ import annotations

import struct
import sys
import warnings
import zlib
from pathlib import Path

import numpy as np
from numba import njit

from ..codegen import CacheWarning

__all__ = ["png_bytes", "frame_png", "prepare"]


def _chunk(tag, body):
    return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body))


def _png(width, height, zdata):
    """A PNG file of an 8-bit RGBA image whose zlib-compressed scanlines are ``zdata``."""
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0))
            + _chunk(b"IDAT", zdata) + _chunk(b"IEND", b""))


def _rgba(rgba):
    rgba = np.ascontiguousarray(rgba)
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] != 4 or 0 in rgba.shape:
        raise ValueError(f"rgba must be a non-empty (height, width, 4) uint8 array, got "
                         f"{rgba.dtype} of shape {rgba.shape}")
    return rgba


def png_bytes(rgba, level=1):
    """PNG bytes of an RGBA image (an ``(h, w, 4)`` uint8 array) by zlib, for a picture that is kept.

    No row filter and run-length zlib at ``level``: 2.5-7 ms for a dashboard's figure (7 ms
    for 800 x 630 pixels), where PIL's adaptive filters at level 6 take several times longer.
    """
    rgba = _rgba(rgba)
    h, w, _ = rgba.shape
    rows = np.empty((h, 1 + 4 * w), np.uint8)          # each row: filter byte 0, then pixels
    rows[:, 0] = 0
    rows[:, 1:] = rgba.reshape(h, 4 * w)
    packer = zlib.compressobj(level, zlib.DEFLATED, 15, 8, zlib.Z_RLE)
    return _png(w, h, packer.compress(rows) + packer.flush())


def _reversed(code, bits):
    """``code`` with its ``bits`` low bits in reverse order (deflate sends Huffman codes MSB first)."""
    out = 0
    for _ in range(bits):
        out = (out << 1) | (code & 1)
        code >>= 1
    return out


def _tables():
    """Fixed-Huffman codes (bits to write, how many) of literals 0-255 and of lengths 3-258 with their extra bits."""
    lit_code = np.zeros(256, np.int64)
    lit_bits = np.zeros(256, np.int64)
    for b in range(256):
        code, n = (0x30 + b, 8) if b < 144 else (0x190 + b - 144, 9)
        lit_code[b], lit_bits[b] = _reversed(code, n), n
    starts = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59,
              67, 83, 99, 115, 131, 163, 195, 227, 258]            # lengths of symbols 257-285
    extra = [0] * 8 + [1] * 4 + [2] * 4 + [3] * 4 + [4] * 4 + [5] * 4 + [0]
    len_code = np.zeros(259, np.int64)
    len_bits = np.zeros(259, np.int64)
    for length in range(3, 259):
        k = max(i for i, s in enumerate(starts) if s <= length)
        sym = 257 + k
        code, n = (sym - 256, 7) if sym < 280 else (0xC0 + sym - 280, 8)
        len_code[length] = _reversed(code, n) | ((length - starts[k]) << n)
        len_bits[length] = n + extra[k]
    return lit_code, lit_bits, len_code, len_bits


_LIT_CODE, _LIT_BITS, _LEN_CODE, _LEN_BITS = _tables()
_DIST1 = _reversed(0, 5)         # distance code 0: distance 1, no extra bits
_DIST4 = _reversed(3, 5)         # distance code 3: distance 4, no extra bits
_UP = 2                          # PNG's filter type "Up"


def _put(out, pos, acc, nacc, code, bits):
    """Append ``bits`` bits of ``code`` to the bit stream; whole bytes go to ``out``."""
    acc |= code << nacc
    nacc += bits
    while nacc >= 8:
        out[pos] = acc & 255
        pos += 1
        acc >>= 8
        nacc -= 8
    return pos, acc, nacc


def _copies(out, pos, acc, nacc, left, dist, len_code, len_bits):
    """``left`` (>= 3) bytes as matches of distance code ``dist``, none shorter than 3."""
    while left > 0:
        m = min(258, left)
        if 0 < left - m < 3:
            m = left - 3
        pos, acc, nacc = _put(out, pos, acc, nacc, len_code[m] | (dist << len_bits[m]), len_bits[m] + 5)
        left -= m
    return pos, acc, nacc


def _repeats(out, pos, acc, nacc, a, b, prev, reps, len_code, len_bits):
    """``reps`` more copies of the filtered pixel ``prev``: matches of distance 4, and their Adler-32 steps."""
    p0, p1, p2, p3 = prev & 255, (prev >> 8) & 255, (prev >> 16) & 255, prev >> 24
    for _ in range(reps):
        b = (b + 4 * a + 4 * p0 + 3 * p1 + 2 * p2 + p3) % 65521     # four bytes' Adler-32 steps
        a = (a + p0 + p1 + p2 + p3) % 65521
    pos, acc, nacc = _copies(out, pos, acc, nacc, 4 * reps, _DIST4, len_code, len_bits)
    return pos, acc, nacc, a, b


def _zeros(out, pos, acc, nacc, a, b, n, lit_code, lit_bits, len_code, len_bits):
    """``n`` zero bytes (whole pixels: 4 or more): a literal 0, then copies of the byte before."""
    b = (b + n * a) % 65521                                         # zeros leave a as it is
    pos, acc, nacc = _put(out, pos, acc, nacc, lit_code[0], lit_bits[0])
    pos, acc, nacc = _copies(out, pos, acc, nacc, n - 1, _DIST1, len_code, len_bits)
    return pos, acc, nacc, a, b


def _encode(pixels, lit_code, lit_bits, len_code, len_bits):
    """The zlib stream of the Up-filtered scanlines of ``pixels`` ((h, w) uint32 RGBA words)."""
    h, w = pixels.shape
    out = np.empty(64 + (h * (1 + 4 * w) * 9) // 8, np.uint8)
    out[0], out[1] = 0x78, 0x01        # zlib header: deflate, 32 KiB window, no dictionary
    pos, acc, nacc = 2, 3, 3           # block header: final block (1), fixed Huffman (01)
    a, b = 1, 0                        # Adler-32 of the bytes so far
    zeros = 0                          # zero bytes not yet written
    reps = 0                           # copies of the pixel ``prev`` not yet written
    prev = -1                          # the filtered pixel written last (-1: not just before)
    high, low = 0x80808080, 0x7F7F7F7F
    for y in range(h + 1):
        if reps > 0:                   # the row before ended in a run: write it
            pos, acc, nacc, a, b = _repeats(out, pos, acc, nacc, a, b, prev, reps, len_code, len_bits)
            reps = 0
        if zeros > 0:
            pos, acc, nacc, a, b = _zeros(out, pos, acc, nacc, a, b, zeros, lit_code, lit_bits, len_code, len_bits)
            zeros = 0
        if y == h:
            break
        pos, acc, nacc = _put(out, pos, acc, nacc, lit_code[_UP], lit_bits[_UP])   # the row's filter byte
        a = (a + _UP) % 65521
        b = (b + a) % 65521
        prev = -1
        for x in range(w):
            p = np.int64(pixels[y, x])
            q = np.int64(pixels[y - 1, x]) if y > 0 else np.int64(0)
            v = (((p | high) - (q & low)) ^ ((p ^ q ^ 0xFFFFFFFF) & high)) & 0xFFFFFFFF   # bytewise p - q
            if v == 0:
                if reps > 0:
                    pos, acc, nacc, a, b = _repeats(out, pos, acc, nacc, a, b, prev, reps, len_code, len_bits)
                    reps = 0
                zeros += 4
                prev = -1
                continue
            if v == prev:
                reps += 1
                continue
            if reps > 0:
                pos, acc, nacc, a, b = _repeats(out, pos, acc, nacc, a, b, prev, reps, len_code, len_bits)
                reps = 0
            if zeros > 0:
                pos, acc, nacc, a, b = _zeros(out, pos, acc, nacc, a, b, zeros, lit_code, lit_bits, len_code, len_bits)
                zeros = 0
            b0, b1, b2, b3 = v & 255, (v >> 8) & 255, (v >> 16) & 255, v >> 24
            b = (b + 4 * a + 4 * b0 + 3 * b1 + 2 * b2 + b3) % 65521      # the four bytes' Adler-32 steps
            a = (a + b0 + b1 + b2 + b3) % 65521
            pos, acc, nacc = _put(out, pos, acc, nacc, lit_code[b0] | (lit_code[b1] << lit_bits[b0]),
                                  lit_bits[b0] + lit_bits[b1])
            pos, acc, nacc = _put(out, pos, acc, nacc, lit_code[b2] | (lit_code[b3] << lit_bits[b2]),
                                  lit_bits[b2] + lit_bits[b3])
            prev = v
    pos, acc, nacc = _put(out, pos, acc, nacc, 0, 7)     # end of block: code 256, seven 0 bits
    if nacc > 0:
        pos, acc, nacc = _put(out, pos, acc, nacc, 0, 8 - nacc)    # pad the last byte
    check = (b << 16) | a
    for k in range(4):                 # Adler-32, most significant byte first
        out[pos] = (check >> (8 * (3 - k))) & 255
        pos += 1
    return out[:pos]


def _compiled(func):
    """``func`` compiled by numba, cached on disk where numba finds a folder it may write in."""
    try:
        return njit(cache=True)(func), True
    except RuntimeError:               # "no locator available": a read-only install and home
        return njit(func), False


(_put, _CACHED), (_copies, _), (_repeats, _), (_zeros, _), (_encode, _) = map(
    _compiled, (_put, _copies, _repeats, _zeros, _encode))
_KERNELS = (_put, _copies, _repeats, _zeros, _encode)          # the compiled functions, for their cache


def frame_png(rgba):
    """PNG bytes of a whole RGBA picture (an ``(h, w, 4)`` uint8 array), written for speed.

    About 1-2 ms for a dashboard's figure (zlib: 2.5-7 ms), in files 0.8-1.2 times the size of
    zlib's.  See the module's description for how.
    """
    rgba = _rgba(rgba)
    if sys.byteorder != "little":      # the encoder reads a pixel's bytes from a little-endian word
        return png_bytes(rgba)
    if not _READY:
        prepare()
    h, w, _ = rgba.shape
    words = rgba.view(np.uint32).reshape(h, w)
    return _png(w, h, _encode(words, _LIT_CODE, _LIT_BITS, _LEN_CODE, _LEN_BITS).tobytes())


_READY = False


def _cache_files():
    """numba's cache files of this module's compiled functions (none known: an empty list)."""
    found = []
    for func in _KERNELS:
        folder = getattr(getattr(func, "_cache", None), "_cache_path", None)
        if folder:
            found += Path(folder).glob(f"png.{func.__name__}-*.nb[ic]")
    return found


def prepare(verbose=True):
    """Compile the frame encoder, or load it from numba's cache: once per kernel, before a first frame.

    The first time on a machine it compiles (a few seconds) and says so in one line.  A
    damaged cache file (numba raises reading it) is deleted and the encoder compiled again,
    with one :class:`ctlib.codegen.CacheWarning`, as for a damaged generated module.
    """
    global _READY
    if _READY:
        return
    if verbose and not _cache_files():
        once = "once per machine" if _CACHED else "once per kernel: no folder numba may cache it in"
        print(f"ctlib: compiling the live figures' frame encoder ({once}; about 3 s) ...", flush=True)
    probe = np.full((2, 3), 0xFF000000, np.uint32)
    try:
        _encode(probe, _LIT_CODE, _LIT_BITS, _LEN_CODE, _LEN_BITS)
    except Exception as exc:           # noqa: BLE001 - numba raises what its unpickler raised
        for f in _cache_files():
            f.unlink(missing_ok=True)
        warnings.warn(f"ctlib cache: the frame encoder's numba cache was damaged ({type(exc).__name__}); "
                      "deleted and compiled again", CacheWarning, stacklevel=2)
        _encode(probe, _LIT_CODE, _LIT_BITS, _LEN_CODE, _LEN_BITS)
    _READY = True

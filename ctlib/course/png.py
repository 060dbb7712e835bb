# ctlib/course/png.py - the PNG frames a live canvas sends, encoded for speed
"""PNG frames for the live canvases: whole pictures, and the changes a blit made.

ipympl's page keeps the picture it shows and draws every frame it receives over it, at the
top left corner.  After a full drawing the frame is the whole picture (:func:`png_bytes`).
After a blit it is a *difference*: the pixels that changed, transparent (zero) everywhere
else (:func:`diff_png`).  Such a frame is mostly zeros, and zlib spends about a millisecond
on every megabyte even when it is all zeros, 2-9 ms a frame of ours.  :func:`diff_png`
writes the compressed stream itself instead, in one pass compiled with numba, so that its
time grows with the pixels that changed rather than with the picture:

* the frame stops at the last row and column that changed (the page draws a smaller image
  over the top left part only);
* it is one deflate block with the fixed Huffman code (RFC 1951, section 3.2.6) in a zlib
  stream (RFC 1950): a run of zero bytes is one literal 0 and matches of distance 1, a run of
  equal pixels is matches of distance 4, every other byte a literal;
* the Adler-32 check of the zlib stream is kept as it goes, a run of zeros in one step.

Every frame is checked in ``tests/test_png.py`` by decoding it with zlib and Pillow.
"""
from __future__ import annotations

import struct
import sys
import warnings
import zlib
from pathlib import Path

import numpy as np
from numba import njit

__all__ = ["png_bytes", "diff_png", "prepare"]


def _chunk(tag, body):
    return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body))


def _png(width, height, zdata):
    """A PNG file of an 8-bit RGBA image whose zlib-compressed scanlines are ``zdata``."""
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0))
            + _chunk(b"IDAT", zdata) + _chunk(b"IEND", b""))


def png_bytes(rgba, level=1):
    """PNG bytes of an RGBA image (an ``(h, w, 4)`` uint8 array), written for speed.

    No row filter and run-length zlib at ``level``: about 5 ms for a whole 820 x 950 picture,
    where PIL's adaptive filters at level 6 take about 40.
    """
    rgba = np.asarray(rgba, dtype=np.uint8)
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
    """Fixed-Huffman codes, as (bits to write, how many): literals 0-255 and lengths 3-258 with their extra bits."""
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
_DIST4 = _reversed(3, 5)         # distance code 3: distance 4
_MOD = 65521                     # Adler-32's modulus


def _bounds(now, last):
    """(rows, cols, opaque): the frame's size to the last changed row and column; False if a changed pixel is not opaque."""
    h, w = now.shape
    rows = cols = 0
    opaque = True
    for y in range(h):
        for x in range(w):
            v = now[y, x]
            if v != last[y, x]:
                rows = y + 1
                if x + 1 > cols:
                    cols = x + 1
                if (v >> 24) != 255:           # alpha: the fourth byte of a little-endian RGBA word
                    opaque = False
    return rows, cols, opaque


def _encode(now, last, rows, cols, lit_code, lit_bits, len_code, len_bits):
    """The zlib stream of the frame's scanlines (rows x cols); copies each changed pixel into ``last``."""
    out = np.empty(16 + (rows * (1 + 4 * cols) * 9) // 8, np.uint8)
    out[0], out[1] = 0x78, 0x01        # zlib header: deflate, 32 KiB window, no dictionary
    pos = 2
    acc = 3                            # block header: final block (1), fixed Huffman (01)
    nacc = 3
    a, b = 1, 0                        # Adler-32 of the bytes so far
    zeros = 0                          # zero bytes not yet written
    reps = 0                           # pixels equal to the one before them, not yet written
    prev = -1                          # the last pixel written (-1: none just before)
    for y in range(rows):
        for x in range(-1, cols):
            if x < 0:
                v = 0                  # the row's filter byte (0: none)
                n = 1
            else:
                v = now[y, x]
                n = 4
                if v == last[y, x]:
                    v = 0              # unchanged: transparent
                else:
                    last[y, x] = v
            if v != 0 and v == prev and zeros == 0:
                reps += 1
                continue
            if reps > 0:               # a run of equal pixels: matches of distance 4
                left = 4 * reps
                p0, p1, p2, p3 = prev & 255, (prev >> 8) & 255, (prev >> 16) & 255, prev >> 24
                for _ in range(reps):
                    b = (b + 4 * a + 4 * p0 + 3 * p1 + 2 * p2 + p3) % 65521
                    a = (a + p0 + p1 + p2 + p3) % 65521
                while left > 0:
                    m = min(258, left)
                    if 0 < left - m < 3:
                        m = left - 3
                    acc |= (len_code[m] | (_DIST4 << len_bits[m])) << nacc
                    nacc += len_bits[m] + 5
                    left -= m
                    while nacc >= 8:
                        out[pos] = acc & 255
                        pos += 1
                        acc >>= 8
                        nacc -= 8
                reps = 0
            if v == 0:
                zeros += n
                prev = -1
                continue
            if zeros > 0:              # a run of zeros: a literal 0, then matches of distance 1
                b = (b + zeros * a) % 65521
                acc |= lit_code[0] << nacc
                nacc += lit_bits[0]
                left = zeros - 1
                while left > 0:
                    if left < 3:
                        acc |= lit_code[0] << nacc
                        nacc += lit_bits[0]
                        left -= 1
                    else:
                        m = min(258, left)
                        if 0 < left - m < 3:
                            m = left - 3
                        acc |= (len_code[m] | (_DIST1 << len_bits[m])) << nacc
                        nacc += len_bits[m] + 5
                        left -= m
                    while nacc >= 8:
                        out[pos] = acc & 255
                        pos += 1
                        acc >>= 8
                        nacc -= 8
                zeros = 0
            b0, b1, b2, b3 = v & 255, (v >> 8) & 255, (v >> 16) & 255, v >> 24
            b = (b + 4 * a + 4 * b0 + 3 * b1 + 2 * b2 + b3) % 65521    # the four bytes' Adler-32 steps
            a = (a + b0 + b1 + b2 + b3) % 65521
            acc |= lit_code[b0] << nacc          # a changed pixel: its four bytes as literals
            nacc += lit_bits[b0]
            acc |= lit_code[b1] << nacc
            nacc += lit_bits[b1]
            acc |= lit_code[b2] << nacc
            nacc += lit_bits[b2]
            acc |= lit_code[b3] << nacc
            nacc += lit_bits[b3]
            while nacc >= 8:
                out[pos] = acc & 255
                pos += 1
                acc >>= 8
                nacc -= 8
            prev = v
    # what is left: equal pixels or zeros at the end, then the end-of-block code (256: seven 0 bits)
    if reps > 0:
        left = 4 * reps
        p0, p1, p2, p3 = prev & 255, (prev >> 8) & 255, (prev >> 16) & 255, prev >> 24
        for _ in range(reps):
            b = (b + 4 * a + 4 * p0 + 3 * p1 + 2 * p2 + p3) % 65521
            a = (a + p0 + p1 + p2 + p3) % 65521
        while left > 0:
            m = min(258, left)
            if 0 < left - m < 3:
                m = left - 3
            acc |= (len_code[m] | (_DIST4 << len_bits[m])) << nacc
            nacc += len_bits[m] + 5
            left -= m
            while nacc >= 8:
                out[pos] = acc & 255
                pos += 1
                acc >>= 8
                nacc -= 8
    if zeros > 0:
        b = (b + zeros * a) % 65521
        acc |= lit_code[0] << nacc
        nacc += lit_bits[0]
        left = zeros - 1
        while left > 0:
            if left < 3:
                acc |= lit_code[0] << nacc
                nacc += lit_bits[0]
                left -= 1
            else:
                m = min(258, left)
                if 0 < left - m < 3:
                    m = left - 3
                acc |= (len_code[m] | (_DIST1 << len_bits[m])) << nacc
                nacc += len_bits[m] + 5
                left -= m
            while nacc >= 8:
                out[pos] = acc & 255
                pos += 1
                acc >>= 8
                nacc -= 8
    nacc += 7
    while nacc > 0:                    # flush, padding the last byte with zero bits
        out[pos] = acc & 255
        pos += 1
        acc >>= 8
        nacc -= 8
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


(_bounds, _CACHED), (_encode, _) = _compiled(_bounds), _compiled(_encode)


def diff_png(now, last):
    """The PNG frame of what changed from ``last`` to ``now``, or None when it cannot be one.

    ``now`` and ``last`` are ``(h, w)`` uint32 views of RGBA pictures (the canvas's buffer and
    the picture the page shows).  The frame holds the changed pixels of ``now`` and zero
    elsewhere, up to the last changed row and column (one transparent pixel if nothing
    changed).  Each changed pixel is copied into ``last``, which then equals ``now``.  None
    (and ``last`` untouched) when a changed pixel is not opaque: drawn over the old one it
    would blend, so the page needs the whole picture.
    """
    if sys.byteorder != "little":      # the alpha test below reads the fourth byte of a word
        return None
    if not _READY:
        prepare()
    rows, cols, opaque = _bounds(now, last)
    if not opaque:
        return None
    if rows == 0:
        rows = cols = 1                # nothing changed: one transparent pixel
    zdata = _encode(now, last, rows, cols, _LIT_CODE, _LIT_BITS, _LEN_CODE, _LEN_BITS)
    return _png(cols, rows, zdata.tobytes())


_READY = False


def _cache_files():
    """numba's cache files of this module's compiled functions (none known: an empty list)."""
    found = []
    for func in (_bounds, _encode):
        folder = getattr(getattr(func, "_cache", None), "_cache_path", None)
        if folder:
            found += Path(folder).glob(f"png.{func.__name__}-*.nb[ic]")
    return found


def prepare(verbose=True):
    """Compile the frame encoder, or load it from numba's cache: once per kernel, before a first frame.

    The first time on a machine it compiles (about 2 s) and says so in one line.  A damaged
    cache file (numba raises reading it) is deleted and the encoder compiled again.
    """
    global _READY
    if _READY:
        return
    if verbose and not _cache_files():
        once = "once per machine" if _CACHED else "once per kernel: no folder numba may cache it in"
        print(f"ctlib: compiling the live figures' frame encoder ({once}; about 2 s) ...", flush=True)
    old = np.full((2, 3), 0xFF000000, np.uint32)
    new = old.copy()
    new[1, 1] = 0xFF0000FF
    try:
        _encode(new, old.copy(), *_bounds(new, old)[:2], _LIT_CODE, _LIT_BITS, _LEN_CODE, _LEN_BITS)
    except Exception as exc:           # noqa: BLE001 - numba raises what its unpickler raised
        for f in _cache_files():
            f.unlink(missing_ok=True)
        warnings.warn(f"ctlib: the frame encoder's numba cache was damaged ({type(exc).__name__}); "
                      "compiled again", RuntimeWarning, stacklevel=2)
        _encode(new, old.copy(), *_bounds(new, old)[:2], _LIT_CODE, _LIT_BITS, _LEN_CODE, _LEN_BITS)
    _READY = True

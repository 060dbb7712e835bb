"""The PNG frames a live canvas sends (ctlib/course/png.py), decoded by Pillow and zlib."""
import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from ctlib.course.png import diff_png, png_bytes

OPAQUE = np.uint32(0xFF000000)


def decoded(frame):
    """The frame as Pillow reads it, after zlib has checked its stream (Adler-32 included)."""
    assert frame[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", frame[16:24])
    n = struct.unpack(">I", frame[33:37])[0]
    assert frame[37:41] == b"IDAT"
    raw = zlib.decompress(frame[41:41 + n])            # raises on a bad stream or check
    assert len(raw) == height * (1 + 4 * width)
    return np.asarray(Image.open(io.BytesIO(frame)).convert("RGBA"))


def as_drawn(frame, shape):
    """What the page draws: the frame over a transparent picture of ``shape``, at the top left."""
    img = decoded(frame)
    page = np.zeros((*shape, 4), np.uint8)
    page[:img.shape[0], :img.shape[1]] = img
    return page.view(np.uint32).squeeze(2)


def pictures(seed, h=60, w=90):
    """A picture and a changed copy: scattered pixels, runs of one colour, black, lines."""
    rng = np.random.default_rng(seed)
    old = (rng.integers(0, 1 << 24, size=(h, w), dtype=np.uint32) | OPAQUE)
    new = old.copy()
    for _ in range(rng.integers(1, 40)):
        y, x = rng.integers(0, h), rng.integers(0, w)
        n = rng.integers(1, 3 * w)                     # a run, maybe over the end of the row
        colour = rng.choice([OPAQUE, np.uint32(0xFF0000FF), rng.integers(0, 1 << 24) | OPAQUE])
        flat = new.reshape(-1)
        flat[y * w + x: y * w + x + n] = colour        # equal pixels (black has zero bytes)
    mask = rng.random((h, w)) < rng.choice([0.001, 0.05, 0.5])
    new[mask] = rng.integers(0, 1 << 24, size=mask.sum(), dtype=np.uint32) | OPAQUE
    return old, new


@pytest.mark.parametrize("seed", range(40))
def test_a_diff_frame_draws_the_new_picture_over_the_old(seed):
    old, new = pictures(seed)
    last = old.copy()
    frame = diff_png(new, last)
    changed = new != old
    drawn = as_drawn(frame, new.shape)
    assert np.array_equal(drawn[changed], new[changed]) and not drawn[~changed].any()
    assert np.array_equal(last, new)                   # ``last`` now holds what the page shows


def test_a_diff_frame_stops_at_the_last_changed_row_and_column():
    old = np.full((50, 70), OPAQUE | 0x123456, np.uint32)
    new = old.copy()
    new[10, 3] = new[31, 44] = OPAQUE
    img = decoded(diff_png(new, old.copy()))
    assert img.shape == (32, 45, 4)


@pytest.mark.parametrize("n", [1, 2, 3, 64, 65, 66, 129, 130, 1000])
def test_long_runs_of_equal_pixels_and_of_zeros(n):
    # runs of 4n bytes around the 258-byte limit of a deflate match, and zero runs of any length
    old = np.full((3, 1200), OPAQUE, np.uint32)
    new = old.copy()
    new[1, 5:5 + n] = 0xFF204080
    new[2, 1199] = 0xFF010203
    last = old.copy()
    drawn = as_drawn(diff_png(new, last), new.shape)
    changed = new != old
    assert np.array_equal(drawn[changed], new[changed]) and not drawn[~changed].any()


def test_nothing_changed_is_one_transparent_pixel():
    old = np.full((20, 30), OPAQUE, np.uint32)
    img = decoded(diff_png(old.copy(), old.copy()))
    assert img.shape == (1, 1, 4) and not img.any()


def test_a_changed_pixel_that_is_not_opaque_needs_the_whole_picture():
    old = np.full((20, 30), OPAQUE, np.uint32)
    new = old.copy()
    new[4, 4] = 0x80FFFFFF                             # half transparent: it would blend on the page
    last = old.copy()
    assert diff_png(new, last) is None and np.array_equal(last, old)
    new[4, 4] = OPAQUE | 7
    old[0, 0] = 0x00000000                             # an unchanged transparent pixel is no matter
    assert diff_png(new, old) is not None


def test_png_bytes_is_the_image():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    img[5:20] = 0
    assert np.array_equal(decoded(png_bytes(img)), img)


def test_a_damaged_cache_of_the_encoder_is_compiled_again():
    import subprocess
    import sys
    import warnings
    from ctlib.course import png
    with warnings.catch_warnings():              # (an earlier run may have left them damaged)
        warnings.simplefilter("ignore")
        png.prepare()
    files = [f for f in png._cache_files() if f.suffix == ".nbi"]
    if not files:
        pytest.skip("numba keeps no cache files here")
    for f in files:
        f.write_bytes(b"\xce not a pickle")
    code = ("import numpy as np; from ctlib.course.png import diff_png\n"
            "a = np.full((4, 4), 0xFF000000, np.uint32); b = a.copy(); b[1, 2] = 0xFF0000FF\n"
            "assert diff_png(b, a)[:4] == b'\\x89PNG'")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "cache was damaged" in run.stderr and "compiled again" in run.stderr


def test_without_a_folder_to_cache_in_the_encoder_is_compiled_in_the_kernel(monkeypatch):
    from ctlib.course import png

    def njit(func=None, **options):            # numba's answer on a read-only install and home
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'png.py'")
        return func

    monkeypatch.setattr(png, "njit", njit)
    compiled, cached = png._compiled(png.diff_png)
    assert compiled is png.diff_png and cached is False

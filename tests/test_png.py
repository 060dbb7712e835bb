"""The PNG frames a live canvas sends (ctlib/course/png.py), decoded by zlib and Pillow."""
import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from ctlib.course.png import frame_png, png_bytes


def decoded(png):
    """The image as Pillow reads it, after zlib has checked the stream (its Adler-32 included)."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[12:16] == b"IHDR"
    width, height = struct.unpack(">II", png[16:24])
    n = struct.unpack(">I", png[33:37])[0]
    assert png[37:41] == b"IDAT"
    raw = zlib.decompress(png[41:41 + n])              # raises on a bad stream or check
    assert len(raw) == height * (1 + 4 * width)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"))


def picture(seed, h=60, w=90):
    """A plot-like picture: a background, rows alike, runs of one colour, black, scattered pixels."""
    rng = np.random.default_rng(seed)
    img = np.empty((h, w, 4), np.uint8)
    img[:] = rng.choice([255, 250, 0, 7], size=4).astype(np.uint8)       # any background, maybe transparent
    flat = img.reshape(-1, 4)
    for _ in range(rng.integers(0, 40)):
        start, n = rng.integers(0, h * w), rng.integers(1, 3 * w)         # a run, maybe over a row's end
        flat[start:start + n] = rng.choice([(0, 0, 0, 255), (255, 0, 0, 255),
                                            tuple(rng.integers(0, 256, 4))])
    for _ in range(rng.integers(0, 5)):
        x = rng.integers(0, w)
        img[:, x] = rng.integers(0, 256, 4)                              # a vertical line
    mask = rng.random((h, w)) < rng.choice([0.0, 0.01, 0.2, 1.0])
    img[mask] = rng.integers(0, 256, size=(mask.sum(), 4))
    return img


@pytest.mark.parametrize("seed", range(60))
def test_a_frame_is_the_picture(seed):
    img = picture(seed)
    assert np.array_equal(decoded(frame_png(img)), img)


@pytest.mark.parametrize("shape", [(1, 1), (1, 700), (700, 1), (3, 2), (2, 3)])
def test_a_frame_of_any_size(shape):
    img = picture(7, *shape)
    assert np.array_equal(decoded(frame_png(img)), img)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 64, 65, 66, 129, 130, 1000])
def test_runs_around_the_longest_match(n):
    # runs of 4n bytes around the 258-byte limit of a deflate match, zero runs of any length
    img = np.zeros((3, 1200, 4), np.uint8)
    img[1, 5:5 + n] = (128, 64, 32, 255)
    img[2, 1199] = (1, 2, 3, 4)
    img[2, :n] = (9, 9, 9, 9)
    assert np.array_equal(decoded(frame_png(img)), img)


def test_a_frame_of_a_real_figure_is_smaller_than_the_raw_pixels():
    import matplotlib
    matplotlib.use("agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4))
    t = np.linspace(0, 10, 2000)
    ax.plot(t, np.sin(t), t, np.cos(3 * t))
    ax.set_xlabel("time t (s)")
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())
    plt.close(fig)
    png = frame_png(img)
    assert np.array_equal(decoded(png), img) and len(png) < img.nbytes / 8


@pytest.mark.parametrize("bad", [np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4, 4)), np.zeros((0, 4, 4), np.uint8)])
def test_a_wrong_array_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="rgba must be a non-empty"):
        frame_png(bad)


def test_png_bytes_is_the_image():
    img = picture(3)
    assert np.array_equal(decoded(png_bytes(img)), img)


def test_a_damaged_cache_of_the_encoder_is_compiled_again():
    import subprocess
    import sys
    import warnings
    from ctlib.course import png
    with warnings.catch_warnings():              # (an earlier run may have left it damaged)
        warnings.simplefilter("ignore")
        png.prepare()
    files = [f for f in png._cache_files() if f.suffix == ".nbi"]
    if not files:
        pytest.skip("numba keeps no cache files here")
    for f in files:
        f.write_bytes(b"\xce not a pickle")
    code = ("import numpy as np; from ctlib.course.png import frame_png\n"
            "assert frame_png(np.zeros((4, 4, 4), np.uint8))[:4] == b'\\x89PNG'")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "CacheWarning: ctlib cache: the frame encoder's numba cache was damaged" in run.stderr
    assert "deleted and compiled again" in run.stderr


def test_without_a_folder_to_cache_in_the_encoder_is_compiled_in_the_kernel(monkeypatch):
    from ctlib.course import png

    def njit(func=None, **options):            # numba's answer on a read-only install and home
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'png.py'")
        return func

    monkeypatch.setattr(png, "njit", njit)
    compiled, cached = png._compiled(png.frame_png)
    assert compiled is png.frame_png and cached is False

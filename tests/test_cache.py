"""The cache of generated code (ctlib.codegen): keys, damaged files, unusable folders, modes."""
import hashlib
import json
import math
import os
import pickle
import stat
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import pytest
import sympy as sp

from ctlib import codegen, symbolic
from ctlib.codegen import CacheWarning

ROOT = Path(__file__).resolve().parents[1]
#: What the patched generator writes: a module as small as possible, no numba.
FAKE_SOURCE = "PARAMS = ['m1', 'a1', 'g']\nN_JOINTS = 1\n"


def pendulum(name="cache test pendulum"):
    m, a = sp.symbols("m1 a1", positive=True)
    return symbolic.planar_chain([a], [m], name=name, values={"m1": 2.0, "a1": 0.5, "g": 9.8})


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache folder; generate_source patched to FAKE_SOURCE; no module imported yet."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("CTLIB_CACHE_DIR", str(folder))
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    monkeypatch.setattr(codegen, "generate_source", lambda dyn: FAKE_SOURCE)
    chain = pendulum()
    key = codegen._key(chain)
    monkeypatch.delitem(sys.modules, f"ctlib_generated_arm_{key}", raising=False)
    return folder, chain, folder / f"arm_{key}.py"


def load(chain):
    return codegen.load_module(chain, derive=lambda c: None)


# ------------------------------------------------------------------------ 1. key
def test_key_changes_with_every_source_that_shapes_the_code(monkeypatch):
    assert set(codegen._KEY_SOURCES) >= {"codegen.py", "symbolic.py", "simloop.py"}
    for name in codegen._KEY_SOURCES:
        assert (ROOT / "ctlib" / name).is_file()
    chain = pendulum()
    base = codegen._key(chain)
    real = codegen._source_bytes
    for name in codegen._KEY_SOURCES:
        monkeypatch.setattr(codegen, "_source_bytes",
                            lambda n, edited=name: real(n) + (b"\n# edit\n" if n == edited else b""))
        assert codegen._key(chain) != base, f"an edit of {name} keeps the old cache key"
    monkeypatch.setattr(codegen, "_source_bytes", real)
    assert codegen._key(chain) == base


# ------------------------------------------------------------- 2. damaged module
def test_a_fresh_module_is_sealed_and_loads_silently(cache):
    folder, chain, path = cache
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        module = load(chain)
    assert module.PARAMS == ["m1", "a1", "g"]
    body, seal, digest = path.read_text().rpartition(codegen._SEAL)
    assert body == FAKE_SOURCE and digest == hashlib.sha256(body.encode()).hexdigest() + "\n"


@pytest.mark.parametrize("damage,reason", [
    (b"", "checksum"),
    (FAKE_SOURCE.encode()[:9], "checksum"),                        # truncated
    (b"\x00\xffgarbage\x9c" * 50, "checksum"),
    (("x = 2\n" + codegen._sealed(FAKE_SOURCE)).encode(), "checksum"),    # edited by hand
    (codegen._sealed("N_JOINTS = 1\n").encode(), "no PARAMS"),
    (codegen._sealed("def broken(:\n").encode(), "SyntaxError"),
])
def test_a_damaged_module_is_deleted_and_generated_again(cache, damage, reason):
    folder, chain, path = cache
    folder.mkdir(parents=True)
    path.write_bytes(damage)
    stale = folder / "__pycache__" / f"{path.stem}.mass_matrix-12.py311.nbi"
    stale.parent.mkdir()
    stale.write_bytes(pickle.dumps(1) + pickle.dumps(2))        # well-formed, but compiled from the damage
    with pytest.warns(CacheWarning) as record:
        module = load(chain)
    assert len(record) == 1
    message = str(record[0].message)
    assert str(path) in message and reason in message and "generated again" in message
    assert "\n" not in message
    assert module.PARAMS == ["m1", "a1", "g"]
    assert path.read_text().startswith(FAKE_SOURCE) and not stale.exists()


def test_a_module_that_stays_broken_raises(cache, monkeypatch):
    folder, chain, path = cache
    monkeypatch.setattr(codegen, "generate_source", lambda dyn: "def broken(:\n")
    with pytest.warns(CacheWarning, match="SyntaxError"):
        with pytest.raises(RuntimeError, match=f"just generated at {path}.*does not load"):
            load(chain)
    assert f"ctlib_generated_arm_{codegen._key(chain)}" not in sys.modules


NUMBA_SCRIPT = """
import json, sys, warnings
sys.path.insert(0, sys.argv[1])
import sympy as sp
from ctlib import arms, symbolic
m, a = sp.symbols("m1 a1", positive=True)
chain = symbolic.planar_chain([a], [m], name="cache test pendulum",
                              values={"m1": 2.0, "a1": 0.5, "g": 9.8})
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    arm = arms.Arm(chain)
    out = [arm.M([0.3])[0, 0], arm.G([0.3])[0], arm.N([0.3], [1.0])[0], *arm.fk([0.3])]
print(json.dumps({"out": out, "warnings": [f"{w.category.__name__}: {w.message}" for w in caught]}))
"""


def run_pendulum(folder):
    env = dict(os.environ, CTLIB_CACHE_DIR=str(folder))
    done = subprocess.run([sys.executable, "-c", NUMBA_SCRIPT, str(ROOT)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    g = 2.0 * 9.8 * 0.5 * math.cos(0.3)        # m g a cos(q); M = m a^2; N = G (one link)
    assert result["out"] == pytest.approx([0.5, g, g, 0.5 * math.cos(0.3), 0.5 * math.sin(0.3)])
    return result["warnings"]


def test_damaged_numba_cache_files_are_deleted_and_compiled_again(tmp_path):
    # Without the check, numba raises at the first call: EOFError for an empty file,
    # UnpicklingError ("pickle data was truncated", "invalid load key") otherwise.
    assert run_pendulum(tmp_path) == []
    pycache = tmp_path / "__pycache__"
    files = {f.name.split(".")[1].split("-")[0] + f.suffix: f for f in pycache.iterdir()}
    assert {"mass_matrix.nbi", "gravity.nbc", "bias.nbi", "fk.nbc"} <= set(files)
    files["mass_matrix.nbi"].write_bytes(b"")
    files["gravity.nbc"].write_bytes(files["gravity.nbc"].read_bytes()[:100])
    files["bias.nbi"].write_bytes(b"<html>not a pickle</html>")
    files["fk.nbc"].write_bytes(b"\x00" * 64)
    damaged = [files[k].name for k in ("mass_matrix.nbi", "gravity.nbc", "bias.nbi", "fk.nbc")]
    caught = run_pendulum(tmp_path)
    assert len(caught) == 1 and caught[0].startswith("CacheWarning: ")
    assert all(name in caught[0] for name in damaged) and "compiled again" in caught[0]
    assert run_pendulum(tmp_path) == []                          # repaired for good


# ------------------------------------------------------- 3. unusable cache folder
def fallback_of(tmp_path):
    return tmp_path / "tmp" / f"ctlib-{os.getuid()}"


def test_cache_folder_under_a_file_falls_back_to_temp(cache, tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("CTLIB_CACHE_DIR", str(blocker / "ctlib"))
    with pytest.warns(CacheWarning, match=f"{blocker / 'ctlib'} cannot be created.*using "
                                          f"{fallback_of(tmp_path)} instead") as record:
        module = load(cache[1])
    assert len(record) == 1 and "\n" not in str(record[0].message)
    assert Path(module.__file__).parent == fallback_of(tmp_path)
    assert stat.S_IMODE(fallback_of(tmp_path).stat().st_mode) == 0o700     # private in /tmp


def test_cache_folder_that_is_a_file_falls_back(cache, tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("CTLIB_CACHE_DIR", str(blocker))
    with pytest.warns(CacheWarning, match="is a file, not a folder"):
        assert codegen.cache_dir() == fallback_of(tmp_path)


def test_read_only_cache_folder_falls_back(cache, tmp_path, monkeypatch):
    folder = cache[0]
    folder.mkdir()
    real = os.access
    monkeypatch.setattr(codegen.os, "access", lambda p, mode: Path(p) != folder and real(p, mode))
    with pytest.warns(CacheWarning, match=f"{folder} is not writable; using"):
        assert codegen.cache_dir() == fallback_of(tmp_path)


def test_no_usable_folder_at_all_says_so(cache, tmp_path, monkeypatch):
    monkeypatch.setattr(codegen.os, "access", lambda p, mode: False)
    with pytest.raises(OSError, match="no usable ctlib cache folder.*CTLIB_CACHE_DIR"):
        codegen.cache_dir()


def test_fallback_owned_by_someone_else_is_refused(cache, tmp_path, monkeypatch):
    monkeypatch.setattr(codegen.os, "access", lambda p, mode: Path(p) != cache[0])
    other = os.getuid() + 4242
    monkeypatch.setattr(codegen.os, "getuid", lambda: other)
    with pytest.raises(OSError, match="belongs to another user"):
        codegen.cache_dir()


# -------------------------------------------------------------------- 4. modes
def test_generated_files_are_readable_by_all(cache):
    folder, chain, path = cache
    load(chain)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert stat.S_IMODE(folder.stat().st_mode) == 0o755
    assert [p.name for p in folder.iterdir()] == [path.name]              # no temporary left

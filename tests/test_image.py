"""A shipped, read-only cache (a class image's, $CTLIB_SYSTEM_CACHE) is used without compiling.

The first part drives ctlib.codegen with a fake generator (no numba, fast): what is linked,
what is generated into the user's cache instead, and what is reported.  The slow part is the
image simulated as benchmarks/image.py does it: warm a folder, make it read-only, and run a
student (another user when this runs as root) with an empty HOME; numba's own counters and
the files the student wrote say whether anything compiled.
"""
import hashlib
import json
import os
import pickle
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest

from benchmarks import image
from ctlib import codegen
from ctlib.codegen import CacheWarning
from test_cache import FAKE_SOURCE, cache  # noqa: F401 (cache: the fixture layers builds on)

SHIPPED_SOURCE = FAKE_SOURCE + "SHIPPED = True\n"


@pytest.fixture
def layers(cache, tmp_path, monkeypatch):
    """(user cache, shipped cache, chain, module file name); no module imported yet.

    The user's cache is test_cache's ``cache`` fixture (a fresh folder, the fake generator).
    """
    user, chain, module = cache
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    monkeypatch.setenv("CTLIB_SYSTEM_CACHE", str(shipped))
    yield user, shipped, chain, module.name
    image.thaw_and_remove(shipped)


def ship(shipped, name, text, numba=("mass_matrix-12",)):
    """Put a module and numba files (well-formed pickles) into the shipped cache; read-only."""
    (shipped / name).write_text(text)
    (shipped / "__pycache__").mkdir(exist_ok=True)
    stem = name[:-3]
    for fn in numba:
        (shipped / "__pycache__" / f"{stem}.{fn}.py311.nbi").write_bytes(pickle.dumps(1) + pickle.dumps(2))
        (shipped / "__pycache__" / f"{stem}.{fn}.py311.1.nbc").write_bytes(pickle.dumps(3))
    image.freeze(shipped)


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def never(chain):
    raise AssertionError("derived although the shipped cache has the module")


def test_a_shipped_module_is_linked_with_its_machine_code_not_derived(layers):
    user, shipped, chain, name = layers
    ship(shipped, name, codegen._sealed(SHIPPED_SOURCE))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        module = codegen.load_module(chain, derive=never)
    assert module.SHIPPED
    assert (user / name).is_symlink() and (user / name).resolve() == (shipped / name).resolve()
    numba_files = sorted((user / "__pycache__").glob("arm_*.nb[ic]"))
    assert [f.name for f in numba_files] == sorted(f.name for f in (shipped / "__pycache__").iterdir())
    assert all(f.is_symlink() for f in numba_files)
    assert codegen.is_compiled(user / name, "mass_matrix")


def test_a_generated_law_is_taken_from_the_shipped_cache_too(layers):
    user, shipped, chain, name = layers
    source = "PARAMS = []\nSHIPPED = 1\n"
    shipped_path = codegen.generated_path("law", source, shipped)
    ship(shipped, shipped_path.name, codegen._sealed(source), numba=("loop_law-9",))
    assert codegen.is_compiled(codegen.generated_path("law", source), "loop_law")   # the message
    module = codegen.load_generated("law", source)
    assert Path(module.__file__) == user / shipped_path.name and (user / shipped_path.name).is_symlink()


def test_without_a_shipped_cache_nothing_changes(layers, monkeypatch):
    user, shipped, chain, name = layers
    monkeypatch.delenv("CTLIB_SYSTEM_CACHE")
    assert codegen.system_cache_dir() is None
    module = codegen.load_module(chain, derive=lambda c: None)
    assert not hasattr(module, "SHIPPED") and not (user / name).is_symlink()


def test_a_damaged_shipped_module_is_generated_into_the_user_cache(layers):
    user, shipped, chain, name = layers
    ship(shipped, name, codegen._sealed(SHIPPED_SOURCE)[:-10])              # truncated seal
    before = snapshot(shipped)
    with pytest.warns(CacheWarning) as record:
        module = codegen.load_module(chain, derive=lambda c: None)
    assert len(record) == 1
    message = str(record[0].message)
    assert f"shipped {shipped / name} is damaged" in message and f"generated again into {user}" in message
    assert not hasattr(module, "SHIPPED") and not (user / name).is_symlink()
    assert snapshot(shipped) == before


def test_a_damaged_shipped_numba_file_is_unlinked_and_left_alone(layers):
    user, shipped, chain, name = layers
    ship(shipped, name, codegen._sealed(SHIPPED_SOURCE))
    nbi = shipped / "__pycache__" / f"{name[:-3]}.mass_matrix-12.py311.nbi"
    nbi.chmod(0o644)
    nbi.write_bytes(b"<html>not a pickle</html>")
    image.freeze(shipped)
    before = snapshot(shipped)
    with pytest.warns(CacheWarning, match=f"{nbi.name} \\(a link to the shipped cache\\)"):
        codegen.load_module(chain, derive=never)
    assert not (user / "__pycache__" / nbi.name).exists()       # numba compiles it into the user cache
    assert snapshot(shipped) == before


def test_a_link_left_by_an_older_image_is_replaced(layers):
    user, shipped, chain, name = layers
    user.mkdir()
    (user / name).symlink_to(shipped / "gone" / name)              # dangling
    ship(shipped, name, codegen._sealed(SHIPPED_SOURCE))
    assert codegen.load_module(chain, derive=never).SHIPPED


def test_replaced_links_are_reported_as_recompiled(tmp_path):
    target = tmp_path / "shipped.nbi"
    target.write_bytes(b"x")
    link = tmp_path / "arm_x.run-1.py311.nbi"
    link.symlink_to(target)
    links = [link]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        codegen._warn_recompiled(links)                           # still links: silent
    link.unlink()
    link.write_bytes(b"compiled here")                            # what numba's save does
    with pytest.warns(CacheWarning, match=f"{link.name} does not fit this machine.*NUMBA_CPU_NAME=generic"):
        codegen._warn_recompiled(links)


# -------------------------------------------------------------- the image, simulated
#: Built at "image build time": a loop, a built-in law, and a student's law from the course.
BUILD = """
import ctlib
arm = ctlib.arms.two_link_planar()
ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, 1.5707963267948966])
ctlib.simulate(arm, ctlib.controllers.computed_torque(arm, 100.0, 20.0), ref, 0.1)
print("built")
"""

#: A student's first cell in the image: the same run, then a law of their own.
STUDENT = """
import json, warnings
warnings.simplefilter("error")
import numpy as np
import ctlib
arm = ctlib.arms.two_link_planar()
ref = ctlib.paths.sinusoid([0.1, 0.1], 2.0, [0.0, 1.5707963267948966])
res = ctlib.simulate(arm, ctlib.controllers.computed_torque(arm, 100.0, 20.0), ref, 1.0)
loop = arm.structure._compiled_run
stats = {"loop_hits": sum(loop.stats.cache_hits.values()),
         "loop_misses": sum(loop.stats.cache_misses.values()), "e": float(abs(res.e).max())}
if OWN_LAW:
    def my_pd(t, q, qd, q_d, qd_d, qdd_d, p):
        return 100.0 * (q_d - q) + 20.0 * (qd_d - qd)
    mine = ctlib.simulate(arm, my_pd, ref, 0.1)
    stats["own_law_compiled"] = mine.compiled
pycache = ctlib.codegen.cache_dir() / "__pycache__"
stats["written"] = sorted(p.name for p in pycache.glob("*.nb[ic]") if not p.is_symlink())
print(json.dumps(stats))
"""


@pytest.fixture(scope="module")
def shipped_image():
    """A shipped cache warmed with the host CPU's code, read-only; its folder's parent."""
    try:
        prefix = image.as_student()
    except RuntimeError as exc:
        pytest.skip(str(exc))
    probe = subprocess.run([*prefix, sys.executable, "-c", "import numpy, ctlib"], capture_output=True,
                           text=True, cwd="/", timeout=120)
    if probe.returncode != 0:                  # e.g. the checkout lies in a folder only its owner may enter
        pytest.skip(f"the student (another user) cannot use this Python environment ({sys.prefix}): "
                    f"{probe.stderr.strip().splitlines()[-1] if probe.stderr.strip() else probe.returncode}")
    base = image.open_folder()
    shipped = base / "shipped"
    env = dict(os.environ, CTLIB_CACHE_DIR=str(shipped))
    for name in ("CTLIB_SYSTEM_CACHE", "NUMBA_CPU_NAME"):
        env.pop(name, None)
    built = subprocess.run([sys.executable, "-c", BUILD], env=env, capture_output=True, text=True,
                           timeout=600, cwd=image.ROOT)
    assert built.returncode == 0 and "compiling the simulation loop" in built.stdout, built.stderr[-3000:]
    image.freeze(shipped)
    yield base, shipped
    image.thaw_and_remove(base)


def student(base, shipped, own_law=False, cpu=None, name="student"):
    folder = base / name
    folder.mkdir()
    folder.chmod(0o755)
    before = snapshot(shipped)
    done = image.run_student(STUDENT.replace("OWN_LAW", str(own_law)), shipped, image.make_home(folder), cpu)
    assert snapshot(shipped) == before, "the student's kernel changed the shipped cache"
    return done


@pytest.mark.slow
def test_a_read_only_shipped_cache_is_used_without_compiling(shipped_image):
    base, shipped = shipped_image
    done = student(base, shipped, own_law=True)
    assert done.returncode == 0, done.stderr[-3000:]          # warnings are errors in STUDENT
    assert "compiling the simulation loop" not in done.stdout
    stats = json.loads(done.stdout.strip().splitlines()[-1])
    assert stats["loop_hits"] == 1 and stats["loop_misses"] == 0
    assert stats["e"] < 0.2
    # The student's own law is new: compiled, and written into their own cache, not the shipped one.
    assert stats["own_law_compiled"]
    assert stats["written"] and all(n.startswith("userlaw_") for n in stats["written"]), stats["written"]


@pytest.mark.slow
def test_shipped_code_for_another_cpu_is_compiled_again_with_a_warning(shipped_image):
    base, shipped = shipped_image
    code = STUDENT.replace('warnings.simplefilter("error")', 'warnings.simplefilter("always")')
    folder = base / "other-cpu"
    folder.mkdir()
    folder.chmod(0o755)
    before = snapshot(shipped)
    done = image.run_student(code.replace("OWN_LAW", "False"), shipped, image.make_home(folder),
                             cpu="generic")                  # warmed for the host CPU, run as generic
    assert snapshot(shipped) == before
    assert done.returncode == 0, done.stderr[-3000:]
    assert "CacheWarning" in done.stderr and "does not fit this machine" in done.stderr, done.stderr[-3000:]
    stats = json.loads(done.stdout.strip().splitlines()[-1])
    assert stats["loop_misses"] == 1 and stats["e"] < 0.2
    assert any(".run-" in n for n in stats["written"])        # compiled into the student's cache


# -------------------------------------------------------------------- binder/
def test_binder_environment_is_the_course_environment_without_the_local_install():
    """binder/environment.yml: the top one's packages, without `pip: -e .` (see its header).

    micromamba and conda run an environment file's pip entries from the file's own folder, so
    in binder/ the `-e .` of the top file would name binder/ and the image's build would fail.
    """
    import yaml
    top = yaml.safe_load((image.ROOT / "environment.yml").read_text(encoding="utf-8"))
    binder = yaml.safe_load((image.ROOT / "binder" / "environment.yml").read_text(encoding="utf-8"))
    local = [d for d in top["dependencies"] if isinstance(d, dict)]
    assert local == [{"pip": ["-e ."]}], local
    assert binder["channels"] == top["channels"] and binder["name"] == top["name"]
    assert binder["dependencies"] == [d for d in top["dependencies"] if not isinstance(d, dict)]
    assert "pip" in binder["dependencies"]                  # binder/postBuild runs pip
    assert "pip install --no-deps --no-cache-dir ." in (image.ROOT / "binder" / "postBuild").read_text()


def test_binder_start_points_ctlib_at_the_cache_post_build_fills(tmp_path):
    binder = image.ROOT / "binder"
    assert not (binder / "environment.yml").is_symlink()
    post_build = (binder / "postBuild").read_text()
    steps = ["export NUMBA_CPU_NAME=generic", 'CTLIB_CACHE_DIR="$shipped" python -m ctlib.course.warm',
             'CTLIB_CACHE_DIR="$shipped" CTLIB_TEST=1 jupyter nbconvert --to notebook --execute',
             'chmod -R a-w "$shipped"']                     # in this order, as benchmarks/image.py
    lines = [ln.strip() for ln in post_build.splitlines()]
    where = [next((k for k, ln in enumerate(lines) if ln.startswith(step)), -1) for step in steps]
    assert -1 not in where and where == sorted(where), dict(zip(steps, where))
    assert os.access(binder / "postBuild", os.X_OK) and os.access(binder / "start", os.X_OK)
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    line = next(ln for ln in post_build.splitlines() if ln.startswith("shipped="))
    shipped = subprocess.run(["bash", "-c", f'{line}; echo "$shipped"'], env={"PATH": path},
                             capture_output=True, text=True, check=True).stdout.strip()
    env = subprocess.run([str(binder / "start"), "env"], env={"PATH": path}, capture_output=True,
                         text=True, check=True).stdout
    assert f"CTLIB_SYSTEM_CACHE={shipped}\n" in env and "NUMBA_CPU_NAME=generic\n" in env
    assert shipped == f"{sys.prefix}/share/ctlib/cache"

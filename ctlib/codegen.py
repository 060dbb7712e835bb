# ctlib/codegen.py - sympy dynamics -> compiled numeric functions, cached on disk
"""Turn a :class:`ctlib.symbolic.Dynamics` into fast numeric functions.

For every chain we write one Python module (plain text, readable) holding

* ``mass_matrix(q, p, out)``, ``coriolis_matrix(q, qd, p, out)``,
  ``gravity(q, p, out)``, ``friction(qd, p, out)``, ``bias(q, qd, p, out)``
  (N = C qd + G + F, eq. 4.4.2; for a spatial arm C qd + G by the Newton-Euler
  program of :func:`ctlib.symbolic.newton_euler_bias`, the way Section 4.4
  recommends computing the law), ``fk(q, p, out)``, ``jacobian(q, p, out)``
  and ``jdot_qdot(q, qd, p, out)``: straight-line code, one line per
  intermediate quantity of the derivation (common subexpressions computed
  once);
* the simulation loop of :mod:`ctlib.simloop`, appended as source so that it
  calls this arm's functions directly.

Everything is compiled with numba (``cache=True``), so a function costs tens
of nanoseconds for the two-link arm and the compiled machine code is kept on
disk: a restarted kernel loads it instead of compiling again.  ``p`` is the
vector of the chain's parameters (masses, lengths, g, friction) in the order
of ``PARAMS``; numerical values are passed at run time, so a payload change
or a model mismatch needs no new code.

The module lives in a cache folder (:func:`cache_dir`: ``$CTLIB_CACHE_DIR``,
default ``~/.cache/ctlib``) under a name made from a hash of the chain
description and of the ctlib files that write the code, so the derivation
itself is also done only once per arm and an edit of ctlib regenerates it.
A damaged cached file is deleted and generated again (:func:`load_module`).

A shipped cache (a class image): ``$CTLIB_SYSTEM_CACHE`` names a folder
filled ahead of time (``CTLIB_CACHE_DIR=<folder> python -m
ctlib.course.warm``) that may be read-only.  numba would not read it: it
keeps machine code in ``__pycache__`` beside the module only where it can
write, and otherwise compiles again into its own per-user cache.  So a
module found in the shipped cache but not in the user's :func:`cache_dir`
appears there as a symbolic link, and so does each of its numba files
(``__pycache__/<module>.<function>-<line>.py311.nbi`` / ``.nbc``).  numba
then reads the shipped machine code through the links and writes what is
new (a student's law, a function compiled for another CPU) as real files
beside them, replacing a link and never touching the shipped file.  A
damaged shipped module is not linked; a shipped numba file that does not fit
(another numba version or CPU) is compiled again into the user cache.  Each
says so with a :class:`CacheWarning`.  Machine code fits another machine's
CPU only if both set ``NUMBA_CPU_NAME=generic``.
"""
from __future__ import annotations

import hashlib
import importlib.util
import io
import os
import pickletools
import sys
import tempfile
import warnings
from pathlib import Path

__all__ = ["cache_dir", "system_cache_dir", "load_module", "generate_source", "write_generated",
           "CacheWarning", "CODEGEN_VERSION", "load_jit_module", "load_generated", "generated_path",
           "is_compiled", "compiled_loop",
           "law_signature", "LAW_SIGNATURE_TEXT"]

#: Bump when the generated code changes shape (invalidates the cache).
CODEGEN_VERSION = "3"

#: The files of ctlib whose text shapes the generated code; all are hashed into
#: the cache key, so editing any of them regenerates every arm's module.
_KEY_SOURCES = ("codegen.py", "symbolic.py", "simloop.py")

#: Last line of every generated module: the SHA-256 of the text above it.
_SEAL = "# ctlib-sha256: "


class CacheWarning(UserWarning):
    """The cache of generated code was repaired or moved; the message says how."""


def cache_dir() -> Path:
    """Folder for generated modules, created if needed.

    ``$CTLIB_CACHE_DIR``, else ``$XDG_CACHE_HOME/ctlib`` or ``~/.cache/ctlib``.
    When that folder cannot be created or written to (a read-only file
    system, or a file in the way), a private per-user folder in the
    temporary directory, ``ctlib-<uid>``, is used instead and a
    :class:`CacheWarning` says so.

    Raises
    ------
    OSError
        When neither folder can be used.
    """
    env = os.environ.get("CTLIB_CACHE_DIR")
    if env:
        wanted = Path(env)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        wanted = Path(base) / "ctlib"
    problem = _unusable(wanted, 0o755)
    if problem is None:
        return wanted
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    fallback = Path(tempfile.gettempdir()) / f"ctlib-{user}"
    fallback_problem = _unusable(fallback, 0o700)
    if fallback_problem is None and hasattr(os, "getuid") and fallback.stat().st_uid != os.getuid():
        fallback_problem = "belongs to another user"        # never import code others can plant
    if fallback_problem is not None:
        raise OSError(f"no usable ctlib cache folder: {wanted} {problem}, and {fallback} "
                      f"{fallback_problem}; set CTLIB_CACHE_DIR to a writable folder")
    warnings.warn(f"ctlib cache folder {wanted} {problem}; using {fallback} instead "
                  "(set CTLIB_CACHE_DIR to choose another)", CacheWarning, stacklevel=2)
    return fallback


def system_cache_dir():
    """The shipped, possibly read-only cache ``$CTLIB_SYSTEM_CACHE``, or None when unset.

    See the module's docstring: its modules and their machine code are used
    through links from the user's :func:`cache_dir`.
    """
    env = os.environ.get("CTLIB_SYSTEM_CACHE")
    return Path(env) if env else None


def _link_shipped(path):
    """Link the shipped copy of the module ``path`` and its numba files beside ``path``.

    Returns True when ``path`` now leads to the shipped module; False when
    there is none (or it is damaged: then with a :class:`CacheWarning`), and
    the caller generates the module itself.
    """
    shipped = system_cache_dir()
    if shipped is None or path.parent.resolve() == shipped.resolve():
        return False
    source = shipped / path.name
    try:
        text = source.read_text(encoding="utf-8", errors="replace")
    except OSError:                               # not shipped (or unreadable): nothing to use
        return False
    problem = _seal_problem(text)
    if problem:
        warnings.warn(f"ctlib cache: the shipped {source} is damaged ({problem}); "
                      f"generated again into {path.parent}", CacheWarning, stacklevel=3)
        return False
    pycache = path.parent / "__pycache__"
    pycache.mkdir(exist_ok=True)
    for f in _numba_files(source):
        if os.access(f, os.R_OK):                 # numba would raise on an unreadable one
            _symlink(pycache / f.name, f)
    if path.is_symlink():                         # left by an older image: its target is gone
        path.unlink()
    _symlink(path, source)                        # last: the module never comes without its code
    return True


def _symlink(link, target):
    """``link`` -> ``target``, unless ``link`` exists already (another kernel made it)."""
    try:
        link.symlink_to(target)
    except FileExistsError:
        pass


def _unusable(folder, mode):
    """None if ``folder`` is (or could be made) a writable folder, else what is wrong with it."""
    if folder.exists() and not folder.is_dir():
        return "is a file, not a folder"
    if not folder.exists():
        try:
            folder.mkdir(parents=True, exist_ok=True)
            folder.chmod(mode)
        except OSError as exc:
            return f"cannot be created ({exc.strerror or exc})"
    if not os.access(folder, os.W_OK | os.X_OK):
        return "is not writable"
    return None


def write_generated(path, text):
    """Write ``text`` to ``path`` atomically, readable by all users (mode 0644).

    The text goes to a temporary file in the same folder first and then
    replaces ``path`` in one step, so two kernels writing the same module
    never leave a half-written file.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)              # mkstemp makes 0600: other users could not read it
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _printer():
    """A sympy code printer: Python with ``math`` functions and plain float literals.

    sympy is imported here and in :func:`generate_source`, when an arm's code is
    written, and not on import: a kernel that loads cached arms never needs it.
    """
    from sympy.printing.pycode import PythonCodePrinter

    class Printer(PythonCodePrinter):
        def _print_Rational(self, expr):
            return repr(float(expr))

        def _print_Half(self, expr):
            return "0.5"

        def _print_sign(self, expr):
            x = self._print(expr.args[0])
            return f"(0.0 if {x} == 0.0 else math.copysign(1.0, {x}))"

    return Printer({"fully_qualified_modules": True, "standard": "python3"})


def _function(name, args, prog, outputs, shape, printer, inline=False):
    """Source of one numba function writing ``outputs`` into ``out``."""
    import sympy as sp

    options = "cache=True, error_model='numpy'" + (", inline='always'" if inline else "")
    lines = [f"@njit({options})",
             f"def {name}({', '.join(args)}, out):"]
    needed = prog.needed(outputs)
    if not needed:                       # closed forms: share common subexpressions
        needed, outputs = sp.cse(outputs, symbols=sp.numbered_symbols("x"))
    body = [f"    {s.name} = {printer.doprint(e)}" for s, e in needed]
    rows, cols = shape
    for k, e in enumerate(outputs):
        index = f"{k}" if cols == 1 else f"{k // cols}, {k % cols}"
        body.append(f"    out[{index}] = {printer.doprint(e)}")
    if name == "mass_bias":                       # M into out (n x n), N into out2
        n = int(round((-1 + (1 + 4 * rows) ** 0.5) / 2))
        for k in range(rows):
            target = f"out[{k // n}, {k % n}]" if k < n * n else f"out2[{k - n * n}]"
            body[len(body) - rows + k] = body[len(body) - rows + k].replace(f"out[{k}]", target, 1)
    return lines + (body or ["    pass"])


def generate_source(dyn) -> str:
    """Python/numba source for the arm described by ``dyn`` (see module doc)."""
    import sympy as sp

    n = len(dyn.q)
    printer = _printer()
    unpack_q = [f"    {s.name} = q[{i}]" for i, s in enumerate(dyn.q)]
    unpack_qd = [f"    {s.name} = qd[{i}]" for i, s in enumerate(dyn.qd)]
    unpack_p = [f"    {s.name} = p[{i}]" for i, s in enumerate(dyn.params)]

    def fn(name, uses_q, uses_qd, outputs, shape):
        args = (["q"] if uses_q else []) + (["qd"] if uses_qd else []) + ["p"]
        src = _function(name, args, dyn.program, outputs, shape, printer, inline=small)
        used = {s.name for e in outputs for s in sp.sympify(e).free_symbols}
        used |= {s.name for _, e in dyn.program.needed(outputs) for s in e.free_symbols}
        used |= {s.name for _, e in sp.cse(outputs)[0] for s in e.free_symbols}
        unpack = [u for u in (unpack_q if uses_q else []) + (unpack_qd if uses_qd else [])
                  + unpack_p if u.split("=")[0].strip() in used]
        return "\n".join(src[:2] + unpack + src[2:]) + "\n"

    M = [dyn.M[r, c] for r in range(n) for c in range(n)]
    C = [dyn.C[r, c] for r in range(n) for c in range(n)]
    # N = C qd + G + F: C qd + G by Newton-Euler where the derivation gives it (spatial arms;
    # the PUMA 560's: about 520 operations against 3,200 from C's Christoffel terms), else from C, G
    N = [(dyn.N[r] if dyn.N is not None else sum(dyn.C[r, c] * dyn.qd[c] for c in range(n)) + dyn.G[r])
         + dyn.F[r] for r in range(n)]
    size = sum(sp.count_ops(e) for _, e in dyn.program.needed(C)) + sum(map(sp.count_ops, C))
    small = size <= INLINE_LIMIT
    # N and tau = M(q) qdd + N as straight-line functions of their own, sharing the
    # trigonometry and products of M and N (not calls of coriolis_matrix and gravity)
    bias = fn("bias", True, True, N, (n, 1))
    qdd = sp.symbols(f"ctlib_qdd0:{n}", real=True)
    tau = [sum(dyn.M[r, c] * qdd[c] for c in range(n)) + N[r] for r in range(n)]
    inverse = fn("inverse_dynamics_into", True, True, tau, (n, 1)).replace(
        "def inverse_dynamics_into(q, qd, p, out):",
        "def inverse_dynamics_into(q, qd, qdd, p, out):\n"
        + "\n".join(f"    {s.name} = qdd[{i}]" for i, s in enumerate(qdd)))
    fk_shape = dyn.fk.shape
    parts = [
        f"# Generated by ctlib.codegen (version {CODEGEN_VERSION}) for: {dyn.chain.name}",
        "# Do not edit: delete this file to have it generated again.",
        "import math",
        "import numpy as np",
        "from numba import njit",
        "",
        f"N_JOINTS = {n}",
        f"ARM_NAME = {dyn.chain.name!r}",
        f"PARAMS = {[s.name for s in dyn.params]!r}",
        f"FK_SHAPE = {tuple(fk_shape)!r}",
        f"FK_OUT = {(fk_shape[0],) if fk_shape[1] == 1 else tuple(fk_shape)!r}",
        f"TASK_DIM = {dyn.J.rows}",
        "",
        fn("mass_matrix", True, False, M, (n, n)),
        fn("coriolis_matrix", True, True, C, (n, n)),
        fn("gravity", True, False, list(dyn.G), (n, 1)),
        fn("friction", False, True, list(dyn.F), (n, 1)),
        bias,
        fn("mass_bias", True, True, M + N, (n * n + n, 1)).replace(
            "def mass_bias(q, qd, p, out):", "def mass_bias(q, qd, p, out, out2):"),
        inverse,
        fn("potential_energy", True, False, list(dyn.P), (1, 1)),
        fn("fk", True, False, list(dyn.fk), fk_shape),
        _task_output(dyn),
        fn("jacobian", True, False, list(dyn.J), dyn.J.shape),
        fn("jdot_qdot", True, True, list(dyn.Jdot_qd), (dyn.J.rows, 1)),
    ]
    loop = Path(__file__).with_name("simloop.py").read_text()
    start = loop.index("# --- template starts here ---")
    parts.append(loop[start:])
    return "\n".join(parts)


#: Above this many operations in C(q, qd) no function is inlined into the
#: simulation loop: numba's compile time grows faster than the code size.
INLINE_LIMIT = 800


def _task_output(dyn):
    """y = h(q) as a vector for Cartesian control: fk itself, or a stub for 4x4 poses."""
    if dyn.fk.shape[1] == 1:
        return "task_output = fk\n"
    return """@njit(cache=True)
def task_output(q, p, out):
    out[:] = np.nan          # a pose is not a vector: Cartesian CT needs task 'xy' or 'xyphi'
"""


def _source_bytes(name):
    """The text of ctlib's file ``name`` (read for the cache key)."""
    return Path(__file__).with_name(name).read_bytes()


def _key(chain) -> str:
    """Cache key: the chain, the Python version and every file in ``_KEY_SOURCES``."""
    h = hashlib.sha256(f"{CODEGEN_VERSION}|{sys.version_info[:2]}|{chain.key()}".encode())
    for name in _KEY_SOURCES:
        h.update(f"|{name}|".encode() + hashlib.sha256(_source_bytes(name)).digest())
    return h.hexdigest()[:20]


def load_module(chain, derive):
    """Import the generated module of ``chain``; derive and write it if needed.

    A cached module that is damaged (truncated, emptied, edited: its last
    line, a SHA-256 of the text, does not match) or does not import is
    deleted and generated again; so is a damaged numba cache file of it
    (``__pycache__/arm_<key>.*.nbi`` / ``.nbc``, which numba would fail to
    unpickle at the first call).  Each repair is reported by one
    :class:`CacheWarning` naming the file.

    Parameters
    ----------
    chain : ctlib.symbolic.Chain
    derive : callable
        ``derive(chain) -> Dynamics``; called only when the module is not
        cached yet (or was damaged).
    """
    key = _key(chain)
    name = f"ctlib_generated_arm_{key}"
    if name in sys.modules:
        return sys.modules[name]
    path = cache_dir() / f"arm_{key}.py"
    if not path.exists() and not _link_shipped(path):
        write_generated(path, _sealed(generate_source(derive(chain))))
    try:
        return _import(name, path)
    except _Damaged as exc:
        for f in _numba_files(path):     # compiled from the damaged text: stale
            f.unlink(missing_ok=True)
        path.unlink(missing_ok=True)
        warnings.warn(f"ctlib cache: {path} was damaged ({exc}); deleted and generated again",
                      CacheWarning, stacklevel=2)
    write_generated(path, _sealed(generate_source(derive(chain))))
    try:
        return _import(name, path)
    except _Damaged as exc:
        raise RuntimeError(f"the module just generated at {path} does not load ({exc})") from None


class _Damaged(Exception):
    """A cached generated module that must be regenerated."""


def _sealed(source):
    """``source`` with a last line holding the SHA-256 of everything before it."""
    source = source if source.endswith("\n") else source + "\n"
    return f"{source}{_SEAL}{hashlib.sha256(source.encode()).hexdigest()}\n"


def _import(name, path):
    """Import the generated module at ``path`` after checking it and its numba cache."""
    problem = _seal_problem(path.read_text(encoding="utf-8", errors="replace"))
    if problem:
        raise _Damaged(problem)
    _drop_damaged_numba_files(path)
    links = _shipped_links(path)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
        if not hasattr(module, "PARAMS"):
            raise _Damaged("it defines no PARAMS")
        _warn_recompiled(links)          # functions with a signature compile on import
    except SyntaxError as exc:
        del sys.modules[name]
        raise _Damaged(f"SyntaxError: {exc.msg}, line {exc.lineno}") from None
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _seal_problem(text):
    """"" if the last line of ``text`` is the SHA-256 of the rest, else what is wrong."""
    body, seal, digest = text.rpartition(_SEAL)
    if not seal or digest != hashlib.sha256(body.encode()).hexdigest() + "\n":
        return "its checksum line is missing or does not match"
    return ""


def _shipped_links(path):
    """The numba files of ``path`` that are still links to the shipped cache."""
    return [f for f in _numba_files(path) if f.is_symlink()]


def _warn_recompiled(links):
    """Warn if numba replaced any of ``links`` (shipped machine code that did not fit)."""
    redone = [f.name for f in links if not f.is_symlink()]
    if redone:
        warnings.warn(f"ctlib cache: the shipped machine code {', '.join(redone)} does not fit "
                      "this machine (another numba version or CPU); compiled again into "
                      f"{links[0].parent} (warm and run with NUMBA_CPU_NAME=generic to share it)",
                      CacheWarning, stacklevel=4)


def _numba_files(path):
    """numba's cache files of the module at ``path`` (its default place, ``__pycache__``)."""
    return sorted((path.parent / "__pycache__").glob(f"{path.stem}.*.nb[ic]"))


def _drop_damaged_numba_files(path):
    """Delete numba cache files of ``path`` that are not complete pickles, with a warning.

    numba's index (``.nbi``) is two pickles in a row, a data file (``.nbc``)
    one; a truncated, emptied or overwritten file makes numba raise
    ``UnpicklingError``/``EOFError`` at the first call of the function.  The
    check reads the pickle opcodes without executing them.  Once the file
    is deleted, numba compiles that function again and saves it.
    """
    damaged = []
    for f in _numba_files(path):
        try:
            data = f.read_bytes()
        except OSError:
            continue                    # unreadable: numba uses its own per-user cache then
        stream = io.BytesIO(data)
        try:
            for _ in range(2 if f.suffix == ".nbi" else 1):
                for _op in pickletools.genops(stream):
                    pass
            complete = stream.tell() == len(data)
        except Exception:                  # unknown opcode, truncated stream, ...
            complete = False
        if not complete:
            damaged.append(f.name + (" (a link to the shipped cache)" if f.is_symlink() else ""))
            f.unlink(missing_ok=True)
    if damaged:
        warnings.warn(f"ctlib cache: damaged numba cache file(s) {', '.join(damaged)} in "
                      f"{path.parent / '__pycache__'} deleted; compiled again on first use",
                      CacheWarning, stacklevel=4)


# --------------------------------------------------------------------------
# arm.jit: the dynamics with an arm's parameter values, for compiled laws
# --------------------------------------------------------------------------
#: name in arm.jit -> (function of the generated module, its arguments before p)
JIT_FUNCTIONS = {"M": ("jit_M", "q"), "C": ("jit_C", "q, qd"), "G": ("jit_G", "q"),
                 "F": ("jit_F", "qd"), "N": ("jit_N", "q, qd"), "fk": ("jit_fk", "q"),
                 "J": ("jit_J", "q"), "Jdot_qd": ("jit_Jdot_qd", "q, qd"),
                 "inverse_dynamics": ("jit_inverse_dynamics", "q, qd, qdd")}


def jit_source(module, p):
    """Source of the module behind ``arm.jit``: each function with p defaulting to the arm's values."""
    lines = [f"# Generated by ctlib.codegen (version {CODEGEN_VERSION}): arm.jit for {module.__name__}",
             "# Do not edit: delete this file to have it generated again.",
             "import numpy as np",
             "from numba import njit",
             f"from {module.__name__} import ({', '.join(f for f, _ in JIT_FUNCTIONS.values())})",
             "",
             f"PARAMS = {list(module.PARAMS)!r}",
             f"P = np.array({[float(x) for x in p]!r})",
             ""]
    for name, (target, args) in JIT_FUNCTIONS.items():
        lines += ["", "@njit(cache=True)",
                  f"def {name}({args}, p=None):",
                  "    if p is None:",
                  f"        return {target}({args}, P)",
                  f"    return {target}({args}, p)", ""]
    return "\n".join(lines)


def load_jit_module(module, p):
    """The ``arm.jit`` namespace of an arm: generated ``module`` with parameter values ``p``.

    Its functions ``M(q)``, ``C(q, qd)``, ``G(q)``, ``F(qd)``, ``N(q, qd)``,
    ``fk(q)``, ``J(q)``, ``Jdot_qd(q, qd)`` and ``inverse_dynamics(q, qd, qdd)``
    return new arrays and can be called from compiled laws; each takes an
    optional last argument ``p`` (another parameter vector) as well.
    """
    return load_generated("jit", jit_source(module, p), Path(module.__file__).parent)


def generated_path(prefix, source, folder=None):
    """Where :func:`load_generated` keeps ``source``: a name made from a hash of its text."""
    key = hashlib.sha256(_sealed(source).encode()).hexdigest()[:20]
    return Path(folder or cache_dir()) / f"{prefix}_{key}.py"


def is_compiled(path, function="*"):
    """True when numba has machine code of ``function`` of the generated module ``path`` on disk
    (beside it, or in the shipped cache, :func:`system_cache_dir`)."""
    folders = [path.parent, system_cache_dir()]
    return any(any((f / "__pycache__").glob(f"{path.stem}.{function}-*.nbi"))
               for f in folders if f is not None)


def load_generated(prefix, source, folder=None):
    """Import generated ``source`` from ``<folder>/<prefix>_<hash>.py``, writing it if needed.

    The file is named by a hash of its text, so a changed text is a new
    file.  A damaged file (checksum line wrong, does not import) is deleted
    with its numba cache files and written again, with one :class:`CacheWarning`.
    ``source`` must define ``PARAMS``.
    """
    path = generated_path(prefix, source, folder)
    source = _sealed(source)
    name = f"ctlib_generated_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    if not path.exists() and not _link_shipped(path):
        write_generated(path, source)
    try:
        return _import(name, path)
    except _Damaged as exc:
        for f in _numba_files(path):
            f.unlink(missing_ok=True)
        warnings.warn(f"ctlib cache: {path} was damaged ({exc}); deleted and generated again",
                      CacheWarning, stacklevel=2)
    write_generated(path, source)
    return _import(name, path)


#: The signature of a law as the loop calls it, in numba's notation.
LAW_SIGNATURE_TEXT = ("float64[::1](float64, float64[::1], float64[::1], float64[::1], "
                      "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])")


def law_signature():
    """numba signature of a compiled law ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz)``."""
    from numba import types

    vec = types.float64[::1]
    return vec(types.float64, vec, vec, vec, vec, vec, vec, vec, vec)


def compiled_loop(module):
    """``module.run`` compiled once for any law (a function-typed argument), cached on disk.

    Says so in one line when it has to compile (seconds, once per machine and arm).
    """
    loop = module.__dict__.get("_compiled_run")
    if loop is None:
        from numba import njit, types

        if not is_compiled(Path(module.__file__), "run"):
            print(f"ctlib: compiling the simulation loop for the {module.ARM_NAME} (once per "
                  "machine and arm; about 5-10 s) ...", flush=True)
        links = _shipped_links(Path(module.__file__))
        vec, mat = types.float64[::1], types.float64[:, ::1]
        sig = types.UniTuple(types.int64, 2)(
            types.FunctionType(law_signature()), vec, vec, types.int64, types.float64,
            types.int64, types.float64[:, :, ::1], types.boolean, mat, mat, types.int64[::1],
            vec, vec, types.boolean, vec, mat, mat, mat, vec)
        loop = njit(sig, cache=True, nogil=True)(module.run)
        _warn_recompiled(links)
        module._compiled_run = loop
    return loop


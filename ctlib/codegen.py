# ctlib/codegen.py - sympy dynamics -> compiled numeric functions, cached on disk
"""Turn a :class:`ctlib.symbolic.Dynamics` into fast numeric functions.

For every chain we write one Python module (plain text, readable) holding

* ``mass_matrix(q, p, out)``, ``coriolis_matrix(q, qd, p, out)``,
  ``gravity(q, p, out)``, ``friction(qd, p, out)``, ``bias(q, qd, p, out)``
  (N = C qd + G + F, eq. 4.4.2), ``fk(q, p, out)``, ``jacobian(q, p, out)``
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

The module lives in a cache folder (``$CTLIB_CACHE_DIR``, default
``~/.cache/ctlib``) under a name made from a hash of the chain description,
so the derivation itself is also done only once per arm.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

__all__ = ["cache_dir", "load_module", "generate_source", "CODEGEN_VERSION", "load_jit_module",
           "compiled_loop", "LAW_SIGNATURE"]

#: Bump when the generated code changes shape (invalidates the cache).
CODEGEN_VERSION = "3"


def cache_dir() -> Path:
    """Folder for generated modules: ``$CTLIB_CACHE_DIR`` or ``~/.cache/ctlib``."""
    env = os.environ.get("CTLIB_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ctlib"


class _Printer(PythonCodePrinter):
    """Python code with ``math`` functions and plain float literals."""

    def _print_Rational(self, expr):
        return repr(float(expr))

    def _print_Half(self, expr):
        return "0.5"

    def _print_sign(self, expr):
        x = self._print(expr.args[0])
        return f"(0.0 if {x} == 0.0 else math.copysign(1.0, {x}))"


def _function(name, args, prog, outputs, shape, printer, inline=False):
    """Source of one numba function writing ``outputs`` into ``out``."""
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
    n = len(dyn.q)
    printer = _Printer({"fully_qualified_modules": True, "standard": "python3"})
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
    N = [sum(dyn.C[r, c] * dyn.qd[c] for c in range(n)) + dyn.G[r] + dyn.F[r] for r in range(n)]
    size = sum(sp.count_ops(e) for _, e in dyn.program.needed(C)) + sum(map(sp.count_ops, C))
    small = size <= INLINE_LIMIT
    bias = fn("bias", True, True, N, (n, 1)) if small else _composed_bias(n)
    fk_shape = dyn.fk.shape
    parts = [
        f"# Generated by ctlib.codegen (version {CODEGEN_VERSION}) for: {dyn.chain.name}",
        "# Do not edit: delete this file to have it generated again.",
        "import math",
        "import numpy as np",
        "from numba import njit",
        "",
        f"N_JOINTS = {n}",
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
            "def mass_bias(q, qd, p, out):", "def mass_bias(q, qd, p, out, out2):") if small
        else _composed_mass_bias(),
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


#: Above this many operations in C(q, qd), ``bias`` calls ``coriolis_matrix``
#: instead of repeating its code, and no function is inlined into the
#: simulation loop: numba's compile time grows faster than the code size.
INLINE_LIMIT = 800


def _composed_bias(n):
    return f"""@njit(cache=True)
def bias(q, qd, p, out):
    C = np.empty(({n}, {n}))
    coriolis_matrix(q, qd, p, C)
    gravity(q, p, out)
    f = np.empty({n})
    friction(qd, p, f)
    for k in range({n}):
        acc = 0.0
        for j in range({n}):
            acc += C[k, j] * qd[j]
        out[k] += acc + f[k]
"""


def _task_output(dyn):
    """y = h(q) as a vector for Cartesian control: fk itself, or a stub for 4x4 poses."""
    if dyn.fk.shape[1] == 1:
        return "task_output = fk\n"
    return """@njit(cache=True)
def task_output(q, p, out):
    out[:] = np.nan          # a pose is not a vector: Cartesian CT needs task 'xy' or 'xyphi'
"""


def _composed_mass_bias():
    return """@njit(cache=True)
def mass_bias(q, qd, p, out, out2):
    mass_matrix(q, p, out)
    bias(q, qd, p, out2)
"""


def _key(chain) -> str:
    text = f"{CODEGEN_VERSION}|{sys.version_info[:2]}|{chain.key()}"
    text += "|" + hashlib.sha256(Path(__file__).with_name("simloop.py").read_bytes()).hexdigest()
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def load_module(chain, derive):
    """Import the generated module of ``chain``; derive and write it if needed.

    Parameters
    ----------
    chain : ctlib.symbolic.Chain
    derive : callable
        ``derive(chain) -> Dynamics``; called only when the module is not
        cached yet.
    """
    key = _key(chain)
    folder = cache_dir()
    path = folder / f"arm_{key}.py"
    if not path.exists():
        source = generate_source(derive(chain))
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, path)           # atomic: two kernels may race
    name = f"ctlib_generated_arm_{key}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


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
             f"P = np.array({[float(x) for x in p]!r})",
             ""]
    for name, (target, args) in JIT_FUNCTIONS.items():
        lines += ["", "@njit(cache=True)",
                  f"def {name}({args}, p=None):",
                  "    if p is None:",
                  f"        return {target}({args}, P)",
                  f"    return {target}({args}, p)", ""]
    return "\n".join(lines)


def _write(path, source):
    """Write ``source`` to ``path`` atomically (two kernels may race), readable by all."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(source)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def _import(name, path):
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def load_jit_module(module, p):
    """The ``arm.jit`` namespace of an arm: generated ``module`` with parameter values ``p``.

    Its functions ``M(q)``, ``C(q, qd)``, ``G(q)``, ``F(qd)``, ``N(q, qd)``,
    ``fk(q)``, ``J(q)``, ``Jdot_qd(q, qd)`` and ``inverse_dynamics(q, qd, qdd)``
    return new arrays and can be called from compiled laws; each takes an
    optional last argument ``p`` (another parameter vector) as well.
    """
    source = jit_source(module, p)
    key = hashlib.sha256(source.encode()).hexdigest()[:20]
    path = Path(module.__file__).with_name(f"jit_{key}.py")
    if not path.exists():
        _write(path, source)
    return _import(f"ctlib_generated_jit_{key}", path)


def law_signature():
    """numba signature of a compiled law ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz)``."""
    from numba import types

    vec = types.float64[::1]
    return vec(types.float64, vec, vec, vec, vec, vec, vec, vec, vec)


def compiled_loop(module):
    """``module.run`` compiled once for any law (a function-typed argument), cached on disk."""
    loop = module.__dict__.get("_compiled_run")
    if loop is None:
        from numba import njit, types

        vec, mat = types.float64[::1], types.float64[:, ::1]
        sig = types.UniTuple(types.int64, 2)(
            types.FunctionType(law_signature()), vec, vec, types.int64, types.float64,
            types.int64, types.float64[:, :, ::1], types.boolean, mat, mat, types.int64[::1],
            vec, vec, types.boolean, vec, mat, mat, mat, vec)
        loop = njit(sig, cache=True, nogil=True)(module.run)
        module._compiled_run = loop
    return loop


LAW_SIGNATURE = "tau = law(t, q, qd, q_d, qd_d, qdd_d, p[, z, dz])"

# ctlib/jit.py - compiling a control law written in plain Python
"""Turn a control law written as a plain Python function into machine code.

A law is a function of the measured state and the reference,

* ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p)``, or, with a state ``z`` it
  declares (see :class:`ctlib.controllers.Controller`),
* ``tau = law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz)``,

where ``p`` is the float vector of its parameters (gains), passed at run
time.  :func:`prepare` compiles it with numba (``numba.njit``) the first time
:func:`ctlib.simulate` meets it and keeps the result while the kernel lives,
so moving a gain slider never compiles anything.  The arm's dynamics are
available inside a law as ``arm.jit.M(q)``, ``arm.jit.N(q, qd)`` and so on.

numba freezes the values of the global variables a law reads when it
compiles the law.  :func:`prepare` remembers those values and compiles the
law again when one of them has changed, so a changed global is never
silently ignored.

A law numba cannot compile runs as plain Python instead (the same
simulation loop, interpreted; about a hundred times slower), after one
:class:`LawCompileWarning` that names what numba refused and the line.
"""
from __future__ import annotations

import ast
import functools
import inspect
import re
import textwrap
import types as pytypes
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["LawError", "LawCompileWarning", "CompiledLaw", "prepare", "library_law", "law_name",
           "arity", "as_torque", "register_as_torque"]


class LawError(ValueError):
    """A control law returned something unusable, or raised, during a simulation."""


class LawCompileWarning(UserWarning):
    """numba could not compile a law; it runs as plain Python (slowly)."""


def law_name(func):
    """The name a message uses for ``func``."""
    return getattr(func, "__name__", None) or type(func).__name__


def arity(func):
    """Number of positional parameters of a law: 7 or 9 (4 for the old form f(t, q, qd, ref))."""
    try:
        params = inspect.signature(func).parameters.values()
    except (TypeError, ValueError):
        return None
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(1 for prm in params if prm.kind in kinds and prm.default is prm.empty)


@dataclass
class CompiledLaw:
    """A law ready for the simulation loop.

    Attributes
    ----------
    func : callable
        The law as written.
    compiled : numba function or None
        The law with the loop's 9-argument signature, or None when it runs
        as Python.
    python : callable
        The law with the 9-argument signature, as plain Python.
    reason : str
        Why it is not compiled ("" when it is).
    """

    func: object
    compiled: object
    python: object
    reason: str = ""


# ----------------------------------------------------------------- globals
def _names(code):
    names = set(code.co_names)
    for const in code.co_consts:
        if inspect.iscode(const):
            names |= _names(const)
    return names


def _snapshot(func):
    """The values numba will freeze: globals the law names and its closure cells."""
    code = getattr(func, "__code__", None)
    if code is None:
        return ()
    glb = getattr(func, "__globals__", {})
    items = [(k, glb[k]) for k in sorted(_names(code)) if k in glb]
    for k, cell in zip(code.co_freevars, func.__closure__ or ()):
        try:
            items.append((k, cell.cell_contents))
        except ValueError:                    # an empty cell
            pass
    return tuple((k, np.array(v, copy=True) if isinstance(v, np.ndarray) else v) for k, v in items)


def _same(a, b):
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and a.shape == b.shape and np.array_equal(a, b, equal_nan=True))
    if isinstance(a, (int, float, complex, bool, str, bytes, type(None))):
        return type(a) is type(b) and (a == b or (a != a and b != b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return False


def _unchanged(old, new):
    return len(old) == len(new) and all(k1 == k2 and _same(v1, v2)
                                        for (k1, v1), (k2, v2) in zip(old, new))


# ---------------------------------------------------------------- messages
def _numba_reason(exc, func=None):
    """One line from a numba typing error: what it refused, the line, and a hint."""
    import linecache

    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc))
    what = ""
    for line in text.splitlines():
        line = line.strip()
        if (not line or line.startswith(("Failed in", "During:", "- Resolution", "File", "^", ">",
                                          "<source"))
                or "This error may have been caused" in line):
            continue
        what = line
        break
    where = ""
    code = getattr(func, "__code__", None)
    found = [(f, int(n)) for f, n in re.findall(r'File "([^"]+)", line (\d+)', text)]
    mine = [n for f, n in found if code is not None and f.endswith(Path(code.co_filename).name)]
    if mine:
        source = linecache.getline(code.co_filename, mine[-1]).strip()
        where = f" at line {mine[-1]}" + (f" `{source}`" if source else "")
    elif found:
        where = f" at line {found[-1][1]}"
    hint = ""
    if "Untyped global name" in what:
        hint = (" -- a law can use numbers, arrays and compiled functions from outside it; "
                "bind what it needs before the def, e.g. M = arm.jit.M")
    return (what[:200] or type(exc).__name__) + where + hint


def _return_problem(name, rtype):
    """A message for a return type the loop cannot use, or "" if it can be converted."""
    from numba import types

    if isinstance(rtype, types.NoneType):
        return _none_message(name)
    if isinstance(rtype, types.Array):
        if rtype.ndim != 1:
            return (f"the law {name!r} returns a {rtype.ndim}-D array (at t = 0 s); it must "
                    "return a vector of joint torques, shape (n,) -- e.g. use tau.ravel() or "
                    "a 1-D expression")
        return ""
    if isinstance(rtype, (types.Number, types.Boolean)):
        return ""
    if isinstance(rtype, types.UniTuple) and isinstance(rtype.dtype, types.Number):
        return ""
    return (f"the law {name!r} returns {rtype} (at t = 0 s); it must return a numpy vector of "
            "joint torques, shape (n,)")


# ------------------------------------------------------------------ adapters
def as_torque(r):
    """The torque a law returned, as a float64 vector (numba: see the overload below)."""
    r = np.asarray(r, dtype=float)
    return r.reshape(1) if r.ndim == 0 else r


_OVERLOADED = []


def register_as_torque():
    """Teach numba ``as_torque`` for the return types a law may have (once)."""
    if _OVERLOADED:
        return
    from numba import types
    from numba.extending import overload

    @overload(as_torque)
    def as_torque_numba(r):
        if isinstance(r, types.Array) and r.ndim == 1:
            if r.dtype == types.float64 and r.layout == "C":
                return lambda r: r

            def copy(r):
                out = np.empty(r.shape[0])
                for i in range(r.shape[0]):
                    out[i] = r[i]
                return out
            return copy
        if isinstance(r, (types.Number, types.Boolean)):
            def one(r):
                out = np.empty(1)
                out[0] = r
                return out
            return one
        if isinstance(r, types.UniTuple) and isinstance(r.dtype, types.Number):
            def from_tuple(r):
                out = np.empty(len(r))
                for i in range(len(r)):
                    out[i] = r[i]
                return out
            return from_tuple
        return None                      # anything else: a typing error, diagnosed below
    _OVERLOADED.append(as_torque_numba)


def _adapter(func, n_args):
    """``func`` called from a function with the loop's signature returning a float64 vector.

    For a law whose text cannot go to disk (no source, e.g. made by ``exec``; see
    :func:`_from_disk`, which compiles the text itself in the loop's form).  One
    compilation: the law is inlined (numba IR), so it is typed once, inside the
    adapter.  That costs speed where the law computes with arrays -- inlined, its
    array expressions are no longer fused (see :func:`_in_loop_form`) -- but not
    inlining made the first result 0.3 s later (1.3 s instead of 1.0 s).
    """
    from numba import njit

    from .codegen import law_signature

    register_as_torque()
    law = njit(inline="always")(func)
    if n_args == 9:
        def adapter(t, q, qd, q_d, qd_d, qdd_d, p, z, dz):
            return as_torque(law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz))
    else:
        def adapter(t, q, qd, q_d, qd_d, qdd_d, p, z, dz):
            return as_torque(law(t, q, qd, q_d, qd_d, qdd_d, p))
    return njit(law_signature())(adapter)


def _python(func, n_args):
    """The law with the loop's signature, as plain Python returning a float vector."""
    name = law_name(func)

    def as_torque(r):
        if r is None:
            raise LawError(_none_message(name))
        r = np.asarray(r, dtype=float)
        if r.ndim == 0:
            r = r.reshape(1)
        if r.ndim != 1:
            raise LawError(f"the law {name!r} returned an array of shape {r.shape}; it must "
                           "return a vector of joint torques, shape (n,)")
        return r

    if n_args == 9:
        return lambda t, q, qd, a, b, c, p, z, dz: as_torque(func(t, q, qd, a, b, c, p, z, dz))
    if n_args == 7:
        return lambda t, q, qd, a, b, c, p, z, dz: as_torque(func(t, q, qd, a, b, c, p))
    from .simulate import Reference

    return lambda t, q, qd, a, b, c, p, z, dz: as_torque(func(t, q, qd, Reference(a, b, c)))


def _none_message(name):
    return (f"the law {name!r} returns None: it has no `return` statement, or one without a "
            "value; it must return the torque vector tau")


# ------------------------------------------------------------------ prepare
_CACHE = {}        # id(func) -> (func, snapshot, CompiledLaw)


def prepare(func, n_joints, n_ref, n_params, n_state, jit=True):
    """Compile ``func`` for the simulation loop, or explain why it runs as Python.

    Parameters
    ----------
    func : callable
        ``law(t, q, qd, q_d, qd_d, qdd_d, p)`` or ``law(..., p, z, dz)``;
        the old form ``f(t, q, qd, ref)`` runs as Python.
    n_joints, n_ref, n_params, n_state : int
        Sizes of q, of the reference vectors, of p and of z (for messages).
    jit : bool
        False: do not compile (run as Python, e.g. to debug with print).

    Returns
    -------
    CompiledLaw
    """
    name = law_name(func)
    k = arity(func)
    if k not in (4, 7, 9):
        raise TypeError(f"the law {name!r} takes {k} positional arguments; a law is "
                        "law(t, q, qd, q_d, qd_d, qdd_d, p) or, with a state, "
                        "law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz)")
    if k == 9 and n_state == 0:
        raise TypeError(f"the law {name!r} takes a state (z, dz) but none was declared: use "
                        "ctlib.controllers.Controller(law, params, state=...)")
    if k == 7 and n_state:
        raise TypeError(f"a state of size {n_state} was declared, but the law {name!r} takes "
                        "no state arguments (z, dz)")
    if not jit or k == 4:
        return CompiledLaw(func, None, _python(func, k), "compiling was switched off" if not jit
                           else "the form f(t, q, qd, ref) runs as Python")
    snap = _snapshot(func)
    hit = _CACHE.get(id(func))
    if hit is not None and hit[0] is func and _unchanged(hit[1], snap):
        return hit[2]
    law = _compile(func, k, _python(func, k))
    _CACHE[id(func)] = (func, snap, law)
    if len(_CACHE) > 256:                     # forget the oldest
        del _CACHE[next(iter(_CACHE))]
    return law


def _compile(func, k, python):
    from numba import njit, types
    from numba.core import errors

    name = law_name(func)
    if isinstance(func, type(njit(lambda: 0))):     # already a numba dispatcher
        func = func.py_func
        python = _python(func, k)
    cached = _from_disk(func, k, python)
    if cached is not None:
        return cached
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.NumbaWarning)
        try:
            return CompiledLaw(func, _adapter(func, k), python)
        except errors.NumbaError:
            pass
        # Diagnose: is the law itself not compilable, or what it returns unusable?
        vec = types.float64[::1]
        argtypes = (types.float64,) + (vec,) * (k - 1)
        disp = njit(func)
        try:
            disp.compile(argtypes)
        except errors.NumbaError as exc:
            reason = _numba_reason(exc, func)
            warnings.warn(LawCompileWarning(
                f"numba cannot compile the law {name!r}: {reason}; it runs as plain Python "
                "instead (about 100 times slower)"), stacklevel=4)
            return CompiledLaw(func, None, python, reason)
    rtype = disp.overloads[argtypes].signature.return_type
    raise LawError(_return_problem(name, rtype) or
                   f"the law {name!r} returns {rtype}, which ctlib cannot use as a torque")


# ------------------------------------------------------ a student's law on disk
def _binding(name, value):
    """A line of Python that gives ``name`` the value ``value`` in a generated module, or None."""
    import math
    import sys

    from numba.core.registry import CPUDispatcher

    if isinstance(value, pytypes.ModuleType):
        return f"import {value.__name__} as {name}"
    if isinstance(value, CPUDispatcher):
        fn = value.py_func
        mod = sys.modules.get(fn.__module__)
        if fn.__module__.startswith("ctlib") and getattr(mod, fn.__name__, None) is value:
            return f"from {fn.__module__} import {fn.__name__} as {name}"
        return None
    for mod in (np, math):
        if getattr(mod, getattr(value, "__name__", ""), None) is value:
            return f"from {mod.__name__} import {value.__name__} as {name}"
    if isinstance(value, (bool, int, float, np.floating, np.integer)) and not isinstance(value, complex):
        return f"{name} = {type(value).__name__ if isinstance(value, (bool, int)) else 'float'}({str(value)!r})"
    if isinstance(value, np.ndarray) and value.size <= 10_000 and value.dtype.kind in "biuf":
        return f"{name} = np.array({value.tolist()!r}, dtype=np.{value.dtype})"
    return None


def _in_loop_form(source, k):
    """The text of a law, changed only as the loop needs: ``source`` with the loop's
    signature, or None when it is not a plain ``def`` these edits can be made in.

    Two mechanical edits, made in place so the rest of the text stays as written:
    a law without a state gets the loop's last two arguments (``_ctlib_z, _ctlib_dz``,
    unused), and the value of each of its ``return`` statements is passed through
    ``_ctlib_as_torque((...))`` (the torque as a float64 vector; the inner brackets keep
    ``return tau1, tau2`` one tuple).  numba then compiles the
    law itself with the loop's signature: one function, in which array expressions
    such as ``kv * (qd_d - qd) + kp * (q_d - q)`` are fused into one loop.  (A law
    called from an adapter and inlined into it at numba's IR level lost that fusion --
    each operation allocated an array, 3.3 of the 6.6 ms of a 10 s run of a PD law
    written with arrays; called without inlining it compiled 0.2-0.3 s slower.)
    """
    try:
        fn = ast.parse(source).body[0]
    except SyntaxError:
        return None
    if not isinstance(fn, ast.FunctionDef) or fn.args.vararg or fn.args.kwonlyargs or fn.args.kwarg:
        return None
    if "\r" in source.replace("\r\n", ""):
        return None                             # lines as Python counts them: "\n", "\r\n" (or a lone "\r")
    lines = source.split("\n")                 # not splitlines(), which also breaks at "\x0c", "\u2028", ...
    edits = []                                  # (line, byte column, text): AST columns count UTF-8 bytes

    def returns(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Return) and child.value is not None:
                yield child
            if not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
                yield from returns(child)       # not the returns of a function defined inside the law

    for ret in returns(fn):
        v = ret.value
        edits += [(v.lineno, v.col_offset, "_ctlib_as_torque(("),          # (( )): `return a, b` too
                  (v.end_lineno, v.end_col_offset, "))")]
    if k == 7:
        last = (fn.args.posonlyargs + fn.args.args)[-1]
        edits.append((last.end_lineno, last.end_col_offset, ", _ctlib_z, _ctlib_dz"))
    for row, col, text in sorted(edits, reverse=True):
        raw = lines[row - 1].encode()
        lines[row - 1] = (raw[:col] + text.encode() + raw[col:]).decode()
    return "\n".join(lines)


def _disk_source(func, k):
    """The text of a module that compiles ``func`` with ``cache=True``, or None if it cannot.

    Every global and closure value the law reads is written into the text
    (numbers and small arrays as literals, compiled ctlib functions and
    modules as imports), so the file's name -- a hash of its text -- changes
    whenever one of them does: a stale law is never loaded.  The law itself
    is its text in the loop's form (:func:`_in_loop_form`).
    """
    try:
        source = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return None
    if (not source.startswith("def ") or func.__defaults__ or func.__kwdefaults__
            or not source.startswith(f"def {func.__name__}(")):
        return None
    source = _in_loop_form(source, k)
    if source is None:
        return None
    lines = []
    for name, value in _snapshot(func):
        line = _binding(name, value)
        if line is None:
            return None
        lines.append(line)
    from .codegen import LAW_SIGNATURE_TEXT

    return "\n".join([
        f"# Generated by ctlib.jit: the law {func.__name__} as written, in the loop's form",
        "# (see ctlib.jit._in_loop_form), compiled and cached.",
        "# Do not edit: delete this file to have it compiled again.",
        "import numpy as np",
        "from numba import njit as _ctlib_njit",
        "from ctlib.jit import as_torque as _ctlib_as_torque, register_as_torque",
        "register_as_torque()",
        "PARAMS = []", *lines, "", "",
        f"@_ctlib_njit({LAW_SIGNATURE_TEXT!r}, cache=True)", source, "",
        f"_ctlib_loop_law = {func.__name__}", ""])


def _from_disk(func, k, python):
    """``func`` compiled through a generated module kept on disk (None: compile in memory)."""
    from numba.core import errors

    from . import codegen

    source = _disk_source(func, k)
    if source is None:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", errors.NumbaWarning)
            module = codegen.load_generated("userlaw", source)
    except Exception:                 # not compilable: the in-memory path says why
        codegen.generated_path("userlaw", source).unlink(missing_ok=True)
        return None
    return CompiledLaw(func, module._ctlib_loop_law, python)


# ------------------------------------------------------------ ctlib's own laws
#: names a law of ctlib.laws may use -> the arm structure's compiled functions
PRIMITIVES = {"M": "jit_M", "C": "jit_C", "G": "jit_G", "F": "jit_F", "N": "jit_N",
              "fk": "jit_fk", "J": "jit_J", "Jdot_qd": "jit_Jdot_qd",
              "inverse_dynamics": "jit_inverse_dynamics"}


@functools.lru_cache(maxsize=None)
def library_law(template, structure=None):
    """A law of :mod:`ctlib.laws` compiled for one arm structure, machine code kept on disk.

    The law's own text (and that of the helpers of :mod:`ctlib.laws` it
    calls) is written into a generated module where ``M``, ``N``,
    ``inverse_dynamics``, ... are the structure's compiled dynamics; numba
    compiles it there with ``cache=True``, so a restarted kernel loads it
    instead of compiling it again.

    Returns
    -------
    CompiledLaw
        ``compiled`` has the loop's signature; ``python`` is the same
        function run as plain Python (for ``simulate(..., jit=False)``).
    """
    from . import codegen, laws

    k = arity(template)
    name = template.__name__
    helpers = [h for h in sorted(_names(template.__code__))
               if h != name and isinstance(getattr(laws, h, None), pytypes.FunctionType)]
    lines = [f"# Generated by ctlib.jit: the law {name} of ctlib/laws.py, compiled for "
             f"{getattr(structure, '__name__', 'any arm')}",
             "# Do not edit: delete this file to have it generated again.",
             "import math", "import numpy as np", "from numba import njit", ""]
    if structure is not None:
        lines.append(f"from {structure.__name__} import (" + ", ".join(
            f"{target} as {alias}" for alias, target in PRIMITIVES.items()) + ")")
    lines += ["", "PARAMS = []", ""]
    for h in helpers + [name]:
        lines += ["", "@njit(cache=True)", textwrap.dedent(inspect.getsource(getattr(laws, h)))]
    call = "t, q, qd, q_d, qd_d, qdd_d, p" + (", z, dz" if k == 9 else "")
    lines += ["", f"@njit({codegen.LAW_SIGNATURE_TEXT!r}, cache=True)",
              "def loop_law(t, q, qd, q_d, qd_d, qdd_d, p, z, dz):",
              f"    return {name}({call})", ""]
    source = "\n".join(lines)
    path = codegen.generated_path("law", source)
    if not codegen.is_compiled(path):
        arm = f" for {structure.ARM_NAME}" if hasattr(structure, "ARM_NAME") else ""
        print(f"ctlib: compiling the law {name}{arm} (once per machine; about a second) ...",
              flush=True)
    module = codegen.load_generated("law", source)
    return CompiledLaw(template, module.loop_law, _python(getattr(module, name).py_func, k))

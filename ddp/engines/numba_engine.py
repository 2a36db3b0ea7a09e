"""Fused, parallel numba kernels: no (states x inputs) array is ever built.

They compute exactly what :mod:`ddp.engines.numpy_engine` computes, in the same floating-point
order, but skip every (state, input) pair whose result cannot matter, by exact lower bounds (the
kernels' docstrings in :mod:`ddp.engines.numba_kernels`). The loops are interchanged against the
thesis's layout: for each outer node (in parallel) and each input, passes over runs of the inner
mesh update a running-minimum row; the outer part of the transition is constant along a pass.

A kernel is compiled once per inner transition function. Numba cannot cache a kernel that takes
its inner function as an argument or closes over it, so each kernel is written into a small
generated module that imports the inner function by name, and compiled there with
``cache=True``: the second process that solves the same kind of problem loads the machine code
from disk (:func:`kernel_dir`). An inner function that cannot be imported by name (a closure) is
compiled in memory instead, without the disk cache.

When a disk-cached kernel has no machine code on disk for its argument types yet, a child
process compiles it and saves it there, and the calling process loads it (:func:`_call`): the
compiler's memory, about 180 MB for the level-set kernel, then leaves with the child instead of
staying in a long-lived solving process.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import pickle
import subprocess
import sys
import tempfile
from functools import cache
from pathlib import Path

import numpy as np

from .. import interp
from . import numba_helpers, numba_kernels

#: bump when the generated modules change shape (their file names carry it)
GENERATOR_VERSION = 1


def kernel_dir() -> Path:
    """Where generated kernel modules and numba's cache of them live: ``$DDP_KERNEL_DIR``, else
    ``$XDG_CACHE_HOME/ddp/kernels`` (``~/.cache/ddp/kernels``). If that cannot be written (a
    read-only or missing HOME), a fixed folder of this user in the temporary directory,
    ``ddp_kernels_<uid>``, reused by every later process (one note on stderr says where)."""
    env = os.environ.get("DDP_KERNEL_DIR")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "ddp" / "kernels"
    if _writable(base):
        return base
    fallback = Path(tempfile.gettempdir()) / f"ddp_kernels_{os.getuid()}"
    if _writable(fallback, private=True):
        _note(f"note: {base} cannot be written; numba kernels are cached in {fallback} instead")
        return fallback
    return Path(tempfile.mkdtemp(prefix="ddp_kernels_"))     # compiled again by every process


def _writable(d: Path, private: bool = False) -> bool:
    """Can ``d`` (created if needed) be written? ``private``: and is it this user's alone (a
    shared temporary directory: another user's folder of that name is not used)."""
    try:
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
        if private:
            st = d.stat()
            if st.st_uid != os.getuid() or st.st_mode & 0o022:
                return False
        probe = d / f".probe_{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return True
    except OSError:
        return False


@cache
def _note(msg: str) -> None:
    print(msg, file=sys.stderr)        # once per process and message


def _importable(fn) -> tuple[str, str] | None:
    """``(module, name)`` if ``fn`` is a module-level object that importing the module gives back."""
    mod, name = getattr(fn, "__module__", None), getattr(fn, "__qualname__", getattr(fn, "__name__", ""))
    py = getattr(fn, "py_func", None)
    if py is not None:
        mod, name = py.__module__, py.__qualname__
    if not mod or "<" in name or "." in name:
        return None
    m = sys.modules.get(mod)
    return (mod, name) if m is not None and getattr(m, name, None) is fn else None


def _source(template) -> str:
    return inspect.getsource(template)


def _dependency_sources(fn, seen=None) -> list[str]:
    """The source of ``fn`` and of every numba function it calls, recursively: numba's disk cache
    checks only the kernel's own file, so the generated module's name carries these instead."""
    seen = set() if seen is None else seen
    py = getattr(fn, "py_func", fn)
    if id(py) in seen or not inspect.isfunction(py):
        return []
    seen.add(id(py))
    try:
        out = [inspect.getsource(py)]
    except (OSError, TypeError):
        out = [repr(py.__code__.co_code)]
    for name in py.__code__.co_names:
        dep = py.__globals__.get(name)
        if hasattr(dep, "py_func"):
            out += _dependency_sources(dep, seen)
    return out


def _inlined(fn) -> bool:
    """A kernel part's ``forceinline`` option, always given (numba would otherwise take it from the
    first caller compiled): those in ``numba_kernels.INLINE_PARTS`` are inlined by LLVM into their
    callers."""
    return fn.__name__ in numba_kernels.INLINE_PARTS


@cache
def _compile(template_name: str, inner, inner_global: str):
    """The kernel ``template_name`` of :mod:`numba_kernels` with ``inner`` bound to ``inner_global``."""
    import numba
    # the kernel's plain parts first (compiled by numba's plain pipeline: a smaller parallel loop
    # body compiles several times faster), then the kernel itself
    parts = [getattr(numba_kernels, n) for n in numba_kernels.PARTS.get(template_name, ())]
    where = _importable(inner)
    if where is None:                      # not importable by name: compile in memory, no disk cache
        ns = dict(vars(numba_kernels))
        ns[inner_global] = inner
        for fn in parts + [getattr(numba_kernels, template_name)]:
            exec(compile(_source(fn), f"<ddp kernel {template_name}>", "exec"), ns)
            ns[fn.__name__] = (numba.njit(error_model="numpy", forceinline=_inlined(fn))
                               if fn in parts else
                               numba.njit(parallel=True, error_model="numpy"))(ns[fn.__name__])
        return ns[template_name]
    body = "\n\n".join([f"@numba.njit(error_model=\"numpy\", cache=True, forceinline={_inlined(fn)})\n{_source(fn)}"
                         for fn in parts] +
                        [f"@numba.njit(parallel=True, error_model=\"numpy\", cache=True)\n"
                         f"{_source(getattr(numba_kernels, template_name))}"])
    helpers = ", ".join(n for n in numba_kernels.__all__ if not n.endswith("_kernel") and n not in
                        [fn.__name__ for fn in parts])
    mod, name = where
    text = (f"# Generated by ddp.engines.numba_engine: the kernel {template_name} over {mod}.{name}.\n"
            "# Rewritten when its source changes; safe to delete.\n"
            f"from ddp.engines.numba_kernels import {helpers}  # noqa: F401\n"
            f"from {mod} import {name} as {inner_global}  # noqa: F401\n\n\n{body}")
    # the helpers too: numba's cache of the generated module would not see a change to them
    # (and ddp.interp, whose interpolation and snapping tolerance the helpers inline)
    deps = "\n".join(_dependency_sources(inner) + [inspect.getsource(m) for m in (numba_kernels, numba_helpers, interp)])
    tag = hashlib.sha256(f"{GENERATOR_VERSION}\n{text}\n{deps}".encode()).hexdigest()[:16]
    path = kernel_dir() / f"ddp_{template_name}_{tag}.py"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")   # written whole, then renamed
        tmp.write_text(text)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(f"_ddp_kernel_{template_name}_{tag}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module            # numba's disk cache finds the module by this name
    spec.loader.exec_module(module)
    return getattr(module, template_name)


#: run by the child process of :func:`_compile_in_child`; its job arrives pickled on stdin
_CHILD = """
import importlib.util, pickle, sys
job = pickle.load(sys.stdin.buffer)
sys.path[:] = job["sys_path"]
spec = importlib.util.spec_from_file_location(job["module"], job["file"])
module = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = module
spec.loader.exec_module(module)
getattr(module, job["name"]).compile(job["sig"])
"""


def _compile_in_child(kernel, sig) -> bool:
    """Compile the disk-cached ``kernel`` for the argument types ``sig`` in a child process, which
    saves the machine code in numba's disk cache; True if it did. On failure a note names the
    kernel and the child's last line of error, and the caller compiles here instead."""
    py = kernel.py_func
    job = dict(sys_path=list(sys.path), module=py.__module__, file=py.__code__.co_filename, name=py.__name__, sig=sig)
    try:
        r = subprocess.run([sys.executable, "-c", _CHILD], input=pickle.dumps(job), capture_output=True, timeout=1800)
    except (OSError, subprocess.SubprocessError) as e:
        _note(f"note: the kernel {py.__name__} could not be compiled in a child process ({e}); compiling it here")
        return False
    if r.returncode != 0:
        last = (r.stderr.decode(errors="replace").strip().splitlines() or [f"exit status {r.returncode}"])[-1]
        _note(f"note: compiling the kernel {py.__name__} in a child process failed ({last}); compiling it here")
        return False
    return True


def _call(kernel, args) -> None:
    """``kernel(*args)``. At a disk-cached kernel's first call in this process whose machine code
    is not on disk yet, it is compiled in a child process first (see the module's docstring)."""
    if not kernel.overloads and os.path.isfile(kernel.py_func.__code__.co_filename):
        import numba
        sig = tuple(numba.typeof(a) for a in args)
        try:
            on_disk = kernel._cache.load_overload(sig, kernel.targetctx) is not None
        except Exception:     # numba's cache internals are not the ones this was written for: compile here
            on_disk = True
        if not on_disk:
            _compile_in_child(kernel, sig)
    kernel(*args)


def make_kernel(inner_row):
    """The nearest-node step kernel for one inner transition (:func:`numba_kernels.nearest_kernel`)."""
    return _compile("nearest_kernel", inner_row, "inner_row")


def make_level_kernel(inner_level):
    """The level-set step kernel for one inner transition (:func:`numba_kernels.level_kernel`)."""
    return _compile("level_kernel", inner_level, "inner_level")


def _threads() -> int:
    import numba
    return numba.get_num_threads()


def step_numba(stage, inner_grid, inner_row, tab, c2g_next, penalty, out_c2g, out_pol) -> int:
    """One backward step over all states: write their cost-to-go and arg-min; return how many
    (state, input) pairs were evaluated (the rest were pruned)."""
    kernel = make_kernel(inner_row)
    evals = np.zeros(stage.cost.shape[0], np.int64)
    _call(kernel, (stage.cost, stage.feasible, stage.valid, stage.next1.astype(np.int64), stage.aux,
                   inner_grid.values, np.ascontiguousarray(tab.T), c2g_next, float(penalty), inner_grid.uniform,
                   inner_grid.x0, inner_grid.dx if inner_grid.dx else 1.0, _threads(), out_c2g, out_pol, evals))
    return int(evals.sum())


def step_numba_level(stage, inner_grid, inner_level, tab, J_next, L_next, out_J, out_L, out_pol,
                     floor2=None, low2=None, seed=None) -> int:
    """One level-set backward step over all states: write ``J``, ``L`` and the arg-min; return
    how many (state, input) pairs were evaluated. ``seed`` (optional, of ``out_pol``'s dtype): a
    guess of each state's input, evaluated first (the result does not depend on it)."""
    kernel = make_level_kernel(inner_level)
    evals = np.zeros(stage.cost.shape[0], np.int64)
    w1 = stage.next1_w if stage.next1_w is not None else np.zeros(stage.cost.shape)
    g1 = stage.level1 if stage.level1 is not None else np.full(stage.cost.shape, -np.inf)
    # the local cost bound needs the stage's rise bound and positions by arithmetic (uniform mesh)
    local = stage.rise2 is not None and bool(inner_grid.uniform)
    n2 = len(inner_grid)
    if local:
        # one band of all inner nodes, or the stage's bands of rise2_band nodes
        rise = np.ascontiguousarray(stage.rise2, dtype=np.float64)
        rise, rband = (np.ascontiguousarray(rise[:, :, None]), n2) if rise.ndim == 2 else (rise, int(stage.rise2_band))
    else:
        rise, rband = np.zeros((1, 1, 1)), n2
    floor2 = np.full(len(inner_grid), -np.inf) if floor2 is None else floor2
    low2 = -np.inf if low2 is None else float(low2)
    _call(kernel, (stage.cost, stage.feasible, stage.valid, stage.next1.astype(np.int64), w1, g1, stage.aux, rise, rband,
                   local, floor2, low2, inner_grid.values, np.ascontiguousarray(tab.T), J_next, L_next, inner_grid.uniform,
                   inner_grid.x0, inner_grid.dx if inner_grid.dx else 1.0, _threads(),
                   out_pol if seed is None else seed, seed is not None, out_J, out_L, out_pol, evals))
    return int(evals.sum())

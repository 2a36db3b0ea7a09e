"""Keep pythonfmu's C++ layer from corrupting its host's heap as the host process exits.

pythonfmu 0.7's binary keeps its Python state in a namespace-scope ``shared_ptr`` and resets it
once more in a library destructor (``finalizePythonInterpreter``, run by the dynamic loader at
exit). By then the C++ static destructors have destroyed that ``shared_ptr`` and freed its
block, so the reset decrements a reference count in freed memory: a use-after-free (valgrind
shows the read) that corrupts the heap, and glibc aborts the host in a later ``free`` ("corrupted
double-linked list", in libgfortran's ``close_units``), after all its work is done, in some runs
only. Resetting the state earlier, while the interpreter is still running, leaves nothing for the
late reset to touch: :func:`release_pythonfmu_state` does that for every FMU library of this
layout that the process has loaded, and :func:`install` makes it run at the interpreter's exit
(before the C++ static destructors). Both FMUs' slaves install it when instantiated, so any
Python host is covered; :class:`~phev_cosim.fmu.run.FmuRunner` does too.
"""
from __future__ import annotations

import atexit
import ctypes
import os
import sys

#: the symbol pythonfmu's binary exports for the reset
SYMBOL = "finalizePythonInterpreter"


def loaded_fmu_libraries() -> list[str]:
    """Paths of the FMU binaries (``.../binaries/<platform>/<name>.so``) this process has mapped,
    also those whose extracted file is already deleted (Linux; empty elsewhere)."""
    try:
        with open("/proc/self/maps") as f:
            lines = f.read().splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        parts = line.split(None, 5)
        if len(parts) < 6:
            continue
        path = parts[5].removesuffix(" (deleted)")
        if path.endswith(".so") and f"{os.sep}binaries{os.sep}" in path and path not in out:
            out.append(path)
    return out


def release_pythonfmu_state() -> int:
    """Reset pythonfmu's Python state in every loaded FMU binary that exports it (already loaded
    ones only: ``RTLD_NOLOAD``); returns how many. Harmless to call again, or with instances
    alive (each keeps its own share of the state)."""
    if not sys.platform.startswith("linux"):
        return 0
    n = 0
    for path in loaded_fmu_libraries():
        try:
            lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
            reset = getattr(lib, SYMBOL)
        except (OSError, AttributeError):
            continue
        reset.restype = None
        reset()
        n += 1
    return n


def install() -> None:
    """Run :func:`release_pythonfmu_state` when the interpreter exits (registered once)."""
    atexit.unregister(release_pythonfmu_state)
    atexit.register(release_pythonfmu_state)

"""Memory that a problem's stage chunks reuse from one chunk to the next (formulation §7,
"Storage").

A chunk's tables and fields are tens of MB, made every 64 steps. Allocated anew each time, much
of that memory came fresh from the operating system, and a solve spent a share of its stage time
in page faults (docs/benchmarks.md, speed round 30). :class:`ChunkBuffers` hands out the same
flat arrays again instead, as contiguous views of the size asked for.

A buffer is handed out again only while nothing else holds a view of it (CPython's reference
count: a view keeps its base array alive), so a stage that a caller keeps from an earlier chunk is
never overwritten; a new buffer is made instead, and the kept one stays the caller's.
"""
from __future__ import annotations

import sys
from math import prod

import numpy as np


def _refcount(bufs: dict[str, np.ndarray], name: str) -> int:
    """``sys.getrefcount`` of ``bufs[name]`` as :meth:`ChunkBuffers.take` sees it. How many of
    those references are the lookup's own (the dictionary's entry, the local name, the call's
    argument) depends on the CPython version, so the pool measures that once with this same
    function on an array nothing else holds, rather than assuming a number."""
    b = bufs[name]
    return sys.getrefcount(b)


def _free_refcount() -> int:
    """:func:`_refcount` of an array held by nothing but its dictionary."""
    return _refcount({"probe": np.empty(0)}, "probe")


class ChunkBuffers:
    """Named flat arrays, each handed out as a C-contiguous view of the shape asked for.

    Parameters
    ----------
    steps : the most time steps a chunk holds: a buffer is made large enough for that many
        along the axis ``take`` names, so that a chunk with more distinct steps than the one
        before does not need a new one
    """

    def __init__(self, steps: int) -> None:
        self.steps = int(steps)
        self._bufs: dict[str, np.ndarray] = {}
        self._free = _free_refcount()

    def take(self, name: str, shape: tuple[int, ...], dtype, steps_axis: int = 0) -> np.ndarray:
        """An uninitialised C-contiguous array of ``shape`` and ``dtype`` (``shape[steps_axis]``
        time steps): a view of buffer ``name``, or of a new one where that is too small, of
        another dtype or still in use."""
        dtype = np.dtype(dtype)
        n = prod(shape)
        # counted before this function holds the buffer itself, as _free was
        free = name in self._bufs and _refcount(self._bufs, name) <= self._free
        b = self._bufs[name] if free else None
        if b is None or b.dtype != dtype or b.size < n:
            cap = n if shape[steps_axis] == 0 else n // shape[steps_axis] * max(self.steps, shape[steps_axis])
            b = np.empty(cap, dtype)
            self._bufs[name] = b
        return b[:n].reshape(shape)

    def clear(self) -> None:
        """Let every buffer go (one still viewed stays alive with its views)."""
        self._bufs.clear()


def chunk_array(buffers: ChunkBuffers | None, name: str, shape: tuple[int, ...], dtype,
                steps_axis: int = 0) -> np.ndarray:
    """:meth:`ChunkBuffers.take` of ``buffers``, or a new array where there are none."""
    return np.empty(shape, dtype) if buffers is None else buffers.take(name, shape, dtype, steps_axis)

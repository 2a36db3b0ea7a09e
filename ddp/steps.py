"""Per-step values of a solve (the cost-to-go, the level), stored compactly.

A forward pass or a replay of an interpolating DDP reads ``J`` and ``L`` of every step, so a
solve keeps them: ``(n_steps + 1) x n_states`` values each, 444 MB per array in float32 at 1621
SOC points on UDDS. :class:`StepStore` holds them in one of two codings:

- ``"f32"``: float32 (the cost-to-go: 16-bit codes of it were tried and changed the closed-loop
  replay at 221 SOC points by 0.9 percentage points of fuel, where decisions are knife-edge);
- ``"level16"``: 16-bit codes per (step, outer row) that keep the sign exactly: values ``<= 0``
  map onto ``[min, 0]`` with 0 itself a code, values ``> 0`` onto ``(0, max]``, ``inf`` apart. A
  feasible level (``<= 0``) therefore decodes feasible, an infeasible one infeasible; the replays
  it gives equal the float32 ones (measured on UDDS at 221-621 points).

``store[k]`` decodes a whole step; ``store.step(k)`` is a view that decodes only the entries it is
indexed with (what a one-step look-ahead needs).

For long drives the rows need not be held in memory: a :class:`RowFile` keeps them in an ``.npy``
file and maps one window of rows at a time (a solve writes backwards, a replay reads forwards,
each one window after the other), so a process holds at most one window per file.
"""
from __future__ import annotations

import mmap
import os
from pathlib import Path

import numpy as np

#: bytes of one file's rows mapped at once (a window): what a streamed array holds in memory
WINDOW_BYTES = 8 * 2**20


class RowFile:
    """``shape = (n_rows, width)`` values of one dtype in an ``.npy`` file, memory-mapped one
    window of whole rows at a time.

    A map of the whole file would keep resident every page it ever touched (and count it in the
    process's RSS) until unmapped; a window is unmapped when the next one is mapped. Reading
    (``f[k]``, ``f[k, idx]``) returns copies; writing is ``f[k] = values``, and :meth:`row` is a
    writable view of one row for a kernel that fills it in place. Create with ``shape`` and
    ``dtype`` (the file is made at its full size, sparse), open an existing one without.
    """

    def __init__(self, path: str | Path, shape: tuple[int, int] | None = None, dtype=None,
                 window_bytes: int | None = None):
        self.path = Path(path)
        if shape is not None:
            np.lib.format.open_memmap(self.path, mode="w+", dtype=np.dtype(dtype), shape=tuple(shape))
            self.writable = True
        else:
            self.writable = False
        with open(self.path, "rb") as f:
            major, _ = np.lib.format.read_magic(f)
            read = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
            shp, fortran, dt = read(f)
            self.offset = f.tell()
        if len(shp) != 2 or fortran:
            raise ValueError(f"{self.path}: expected a C-ordered 2-D array, got shape {shp}")
        self.shape, self.dtype = (int(shp[0]), int(shp[1])), np.dtype(dt)
        self.row_bytes = self.shape[1] * self.dtype.itemsize
        need = self.offset + self.shape[0] * self.row_bytes
        if os.path.getsize(self.path) < need:
            raise ValueError(f"{self.path}: truncated ({os.path.getsize(self.path)} of {need} bytes)")
        self.rows_per_window = max(1, int(WINDOW_BYTES if window_bytes is None else window_bytes)
                                   // max(self.row_bytes, 1))
        self._win, self._lo = None, 0

    def __len__(self) -> int:
        return self.shape[0]

    @property
    def nbytes(self) -> int:
        """Bytes held in memory: at most one window."""
        return 0 if self._win is None else self._win.nbytes

    @property
    def file_bytes(self) -> int:
        return self.offset + self.shape[0] * self.row_bytes

    def _window(self, k: int) -> np.ndarray:
        if not 0 <= k < self.shape[0]:
            raise IndexError(f"{self.path.name}: row {k} outside 0..{self.shape[0] - 1}")
        if self._win is None or not self._lo <= k < self._lo + len(self._win):
            self.release()
            lo = (k // self.rows_per_window) * self.rows_per_window
            hi = min(self.shape[0], lo + self.rows_per_window)
            self._win = np.memmap(self.path, self.dtype, "r+" if self.writable else "r",
                                  offset=self.offset + lo * self.row_bytes, shape=(hi - lo, self.shape[1]))
            self._lo = lo
        return self._win

    def release(self) -> None:
        """Unmap the current window (the next access maps another). What was written stays in
        the shared mapping's page cache and reaches the disk with :meth:`finish` (one fsync),
        not with a synchronous write-back per window."""
        self._win = None

    def finish(self) -> None:
        """Done writing: flush to disk; from now on the file is read only."""
        self.release()
        if self.writable:
            with open(self.path, "rb+") as f:
                os.fsync(f.fileno())
        self.writable = False

    def row(self, k: int) -> np.ndarray:
        """Row ``k`` as a view into the mapped window (valid until another window is mapped)."""
        return np.asarray(self._window(k)[k - self._lo])

    def __getitem__(self, key):
        k, idx = (key if isinstance(key, tuple) else (key, None))
        k = int(k)
        r = self._window(k)[k - self._lo]
        return np.array(r) if idx is None else np.array(np.asarray(r)[idx])

    def __setitem__(self, k, values) -> None:
        if not self.writable:
            raise ValueError(f"{self.path.name}: opened read only")
        k = int(k)
        self._window(k)[k - self._lo] = values

    def __array__(self, dtype=None, copy=None):
        a = np.stack([self[k] for k in range(self.shape[0])]) if self.shape[0] else np.empty(self.shape, self.dtype)
        return a if dtype is None else a.astype(dtype)

    def __getstate__(self):
        if self.writable:
            raise TypeError(f"{self.path.name}: a RowFile being written cannot be sent to another process")
        return {"path": str(self.path), "window_bytes": self.rows_per_window * self.row_bytes}

    def __setstate__(self, st):
        self.__init__(st["path"], window_bytes=st["window_bytes"])


def _row_of(a, k: int) -> np.ndarray:
    """Row ``k`` of an array or a :class:`RowFile`, writable in place."""
    return a.row(k) if isinstance(a, RowFile) else a[k]

KINDS = ("f32", "level16")
_ONES = np.ones(1)
#: level16: the code of exactly 0, and the code of ``inf``
LEVEL16_ZERO, LEVEL16_INF = 32767, 65535


def _encode_row_py(v, n2, r, out, sn, sp):
    """The level16 coding of outer row ``r`` of one step (see the module docstring): branch-free
    selects over unsigned indices (no negative-index test), compiled with the rows on numba's
    threads: 0.27 s against 0.90 s for 1801 steps of 81,050 values (docs/benchmarks.md, speed
    round 12; how much each of the three gave was not measured)."""
    lo, hi = 0.0, 0.0
    i0 = np.uint64(r * n2)
    i1 = i0 + np.uint64(n2)
    for i in range(i0, i1):
        x = v[i]
        lo = x if x < lo else lo                       # NaN is not stored; -inf counts
        hi = x if (x > hi) & (x < np.inf) else hi
    a = -lo / LEVEL16_ZERO if lo < 0 else 1.0
    b = hi / (65534 - LEVEL16_ZERO) if hi > 0 else 1.0
    sn[r], sp[r] = a, b
    ia, ib = 1.0 / a, 1.0 / b
    for i in range(i0, i1):
        x = v[i]
        qn = np.rint(-x * ia)
        qp = np.rint(x * ib)
        cn = LEVEL16_ZERO - (qn if qn < LEVEL16_ZERO else LEVEL16_ZERO)
        cp = LEVEL16_ZERO + (1.0 if qp < 1 else (65534.0 - LEVEL16_ZERO if qp > 65534 - LEVEL16_ZERO else qp))
        out[i] = LEVEL16_INF if x == np.inf else (cn if x <= 0 else cp)


def _encode_level16_py(v, n1, n2, out, sn, sp):
    """The level16 coding of one step, one outer row at a time (plain Python; the compiled coder
    takes the rows on numba's threads)."""
    for r in range(n1):
        _encode_row_py(v, n2, r, out, sn, sp)


_ENCODER = []


def _encode_level16():
    """The numba-compiled coder (compiled on first use, cached on disk), the rows in parallel."""
    if not _ENCODER:
        import numba
        from numba.extending import register_jitable

        # the row coder is reached as a module global, not a closure cell: numba's cache key
        # holds the pickled closure, and a dispatcher pickles with a fresh id in every process
        # (a closed-over one missed the cache, was compiled again and added an entry each time)
        register_jitable(inline="always")(_encode_row_py)

        def encode(v, n1, n2, out, sn, sp):
            for r in numba.prange(n1):
                _encode_row_py(v, n2, r, out, sn, sp)
        _ENCODER.append(numba.njit(cache=True, parallel=True)(encode))
    return _ENCODER[0]


#: arrays from this size on have their pages written once on numba's threads when allocated
TOUCH_BYTES = 4 * 2**20
_TOUCH = []


def _touch_pages():
    """The compiled first-touch loop (compiled on first use, cached on disk): bytes ``0, page,
    2 page, ...`` of ``b`` and its last byte set to 0 (less than a page apart from one to the
    next, so one in every page ``b`` spans, wherever it starts), split among numba's threads."""
    if not _TOUCH:
        import numba

        def touch(b, page):
            n = b.shape[0]
            if n == 0:
                return
            for p in numba.prange(n // page + 1):
                b[min(p * page, n - 1)] = 0
            b[n - 1] = 0
        _TOUCH.append(numba.njit(cache=True, parallel=True)(touch))
    return _TOUCH[0]


def fresh_array(shape: tuple[int, ...], dtype) -> np.ndarray:
    """``np.empty(shape, dtype)`` whose memory is first written on numba's threads, in one go,
    and, from ``TOUCH_BYTES`` on, held in small pages (4 KB here) of a private anonymous mapping.

    A solve fills its per-step storage row by row from one thread. On the virtual machines this
    project is measured on, memory a process touches for the first time costs far more than
    writing it again: 2.2-2.6 s per GB in numpy's 2 MB pages from one thread, 1.3-1.4 s from two
    threads (docs/benchmarks.md, speed round 19), and 0.2-0.5 s per GB in 4 KB pages (speed round
    21). numpy asks the operating system for 2 MB pages for every array from 4 MB on; this
    mapping asks for the small ones instead. Elsewhere a first touch is cheap and this costs little.
    The contents stay undefined, as with ``np.empty`` (a new mapping is in fact zeros)."""
    dt = np.dtype(dtype)
    nbytes = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
    if nbytes < TOUCH_BYTES:
        return np.empty(shape, dt)
    if dt.hasobject or not hasattr(mmap, "MAP_PRIVATE"):      # references, or not POSIX
        a = np.empty(shape, dt)
    else:
        buf = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
        try:
            buf.madvise(mmap.MADV_NOHUGEPAGE)    # also where huge pages are on for every mapping
        except (AttributeError, OSError):       # no such advice here, or no huge pages at all
            pass
        a = np.ndarray(shape, dt, buffer=buf)    # the array keeps the mapping alive
    _touch_pages()(a.reshape(-1).view(np.uint8), mmap.PAGESIZE)
    return a


class StepStore:
    """Values of ``n_rows`` steps over ``n_states = n1 * n2`` states, coded by ``kind``; with
    ``path`` the codes are streamed to that ``.npy`` file (a :class:`RowFile`) instead of held
    in memory (the per-row scales of ``level16``, 16 bytes per outer row, stay in memory)."""

    def __init__(self, n_rows: int, n1: int, n2: int, kind: str = "f32", path: str | Path | None = None):
        if kind not in KINDS:
            raise ValueError(f"StepStore kind: expected one of {KINDS}, got {kind!r}")
        self.kind, self.n1, self.n2 = kind, n1, n2
        dtype = np.float32 if kind == "f32" else np.uint16
        self.codes = fresh_array((n_rows, n1 * n2), dtype) if path is None else \
            RowFile(path, (n_rows, n1 * n2), dtype)
        if kind == "f32":
            self.scale = self.scale2 = None
        else:
            self.scale = np.ones((n_rows, n1))
            self.scale2 = np.ones((n_rows, n1))

    # -- writing ---------------------------------------------------------------------------
    def put(self, k: int, values: np.ndarray) -> None:
        """Store step ``k`` (float64 values, NaN not allowed)."""
        if self.kind == "f32":
            self.codes[k] = values
            return
        _encode_level16()(np.ascontiguousarray(values, dtype=np.float64), self.n1, self.n2,
                          _row_of(self.codes, k), self.scale[k], self.scale2[k])

    # -- reading ---------------------------------------------------------------------------
    def decode(self, k: int, idx=None) -> np.ndarray:
        """Step ``k`` as float64 values, all of them or at flat state indices ``idx``."""
        c = self.codes[k] if idx is None else self.codes[k, idx]
        if self.kind == "f32":
            return c.astype(np.float64)
        row = (np.arange(self.n1 * self.n2) if idx is None else np.asarray(idx)) // self.n2
        c = c.astype(np.float64)
        out = np.where(c <= LEVEL16_ZERO, (c - LEVEL16_ZERO) * self.scale[k][row], (c - LEVEL16_ZERO) * self.scale2[k][row])
        return np.where(c == LEVEL16_INF, np.inf, out)

    def coded(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """Step ``k`` as stored, for a compiled reader that decodes what it reads: the codes (a
        view), the two per-row scales (ones for float32) and whether the codes are 16-bit."""
        codes = _row_of(self.codes, k)
        if self.kind == "f32":
            return codes, _ONES, _ONES, False
        return codes, self.scale[k], self.scale2[k], True

    def __getitem__(self, k: int) -> np.ndarray:
        return self.decode(k)

    def step(self, k: int) -> StepView:
        return StepView(self, k)

    def __len__(self) -> int:
        return self.codes.shape[0]

    def __array__(self, dtype=None, copy=None):
        a = np.stack([self.decode(k) for k in range(len(self))])
        return a if dtype is None else a.astype(dtype)

    @property
    def nbytes(self) -> int:
        """Bytes held in memory (of streamed codes: one window)."""
        return sum(a.nbytes for a in (self.codes, self.scale, self.scale2) if a is not None)

    @property
    def streamed(self) -> bool:
        return isinstance(self.codes, RowFile)

    # -- files -----------------------------------------------------------------------------
    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        out = {f"{prefix}": self.codes, f"{prefix}_kind": np.array(self.kind)}
        for name in ("scale", "scale2"):
            a = getattr(self, name)
            if a is not None:
                out[f"{prefix}_{name}"] = a
        return out

    @classmethod
    def from_arrays(cls, z, prefix: str, n1: int, n2: int) -> StepStore:
        kind = str(z[f"{prefix}_kind"]) if f"{prefix}_kind" in z else "f32"
        s = cls.__new__(cls)
        s.kind, s.n1, s.n2 = kind, n1, n2
        s.codes = z[prefix]
        for name in ("scale", "scale2"):
            setattr(s, name, z[f"{prefix}_{name}"] if f"{prefix}_{name}" in z else None)
        if s.codes.shape[1] != n1 * n2 or kind not in KINDS:
            raise ValueError(f"{prefix}: expected {n1 * n2} states per step of kind in {KINDS}")
        return s


class StepView:
    """One step of a :class:`StepStore`, decoded only where indexed (``view[idx]``)."""

    def __init__(self, store: StepStore, k: int):
        self.store, self.k = store, k
        self.size = store.n1 * store.n2

    def __getitem__(self, idx) -> np.ndarray:
        return self.store.decode(self.k, idx)

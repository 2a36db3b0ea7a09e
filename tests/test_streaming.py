"""Streaming a solve's per-step storage to disk (long drives): the same numbers as in memory,
bit for bit; the folder format saved, loaded and refused when damaged; today's ``.npz`` as
before; and a streamed solve's peak RSS that does not grow with the drive."""
import gc
import json
import mmap
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ddp.steps
from ddp import RowFile, Solution, SolutionMismatch, solve, storage_bytes
from phev_cosim.dp.forward import forward_pass
from phev_cosim.dp.policy import forward_interpolated
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.variants import VARIANTS


@pytest.fixture(scope="module")
def problems(params, udds):
    cyc = udds.window(0, 160)
    return {v: VARIANTS[v].problem(params, cyc, MeshSpec(n_s=61)) for v in ("thesis", "recommended")}


@pytest.mark.parametrize("variant", ["thesis", "recommended"])
def test_streamed_solve_is_bit_identical(problems, tmp_path, monkeypatch, variant):
    """A window of UDDS: policy, J, L, feasibility and the forward pass equal in-memory storage
    bit for bit, with windows of a few rows so that many windows are mapped and dropped."""
    prob = problems[variant]
    lvl = prob.level_set
    kw = {"store_feasible": not lvl, "store_all_c2g": True}
    mem = solve(prob, **kw)
    monkeypatch.setattr(ddp.steps, "WINDOW_BYTES", 7 * 50 * 61 * 4)      # 7 rows of J, fewer of others
    st = solve(prob, **kw, stream_to=tmp_path / "s.tmp")
    assert st.streamed and not mem.streamed and st.policy.rows_per_window < prob.n_steps // 4
    held = mem.policy.nbytes + mem.c2g.codes.nbytes + (mem.level.codes.nbytes if lvl else mem.feasible.nbytes)
    assert storage_bytes(prob, **kw) == held          # what streaming keeps out of memory
    assert np.array_equal(np.asarray(st.policy), mem.policy)
    assert np.array_equal(st.c2g0, mem.c2g0)
    assert np.array_equal(np.asarray(st.c2g), np.asarray(mem.c2g))
    if lvl:
        assert np.array_equal(np.asarray(st.level), np.asarray(mem.level))
        assert np.array_equal(st.level.scale, mem.level.scale)
    else:
        assert np.array_equal(np.asarray(st.feasible), mem.feasible)
    path = st.save(tmp_path / "sol.ddp")
    assert not (tmp_path / "s.tmp").exists()                  # the stream folder became the solution
    back = Solution.load(path, expect=prob.metadata())
    fwd = forward_interpolated if lvl else forward_pass
    a, b = fwd(prob, mem, 0.8), fwd(prob, back, 0.8)
    assert a[0].equals(b[0]) and a[1] == b[1]
    # the streamed solution also writes today's .npz, which loads as it always did
    z = Solution.load(back.save(tmp_path / "sol.npz"))
    assert not z.streamed and np.array_equal(z.policy, mem.policy)


def test_npz_loads_as_before_and_folder_round_trip(problems, tmp_path):
    prob = problems["thesis"]
    mem = solve(prob, store_feasible=True)
    z = Solution.load(mem.save(tmp_path / "a.npz"), expect=prob.metadata())
    assert isinstance(z.policy, np.ndarray) and np.array_equal(z.policy, mem.policy)
    f = Solution.load(mem.save(tmp_path / "a.ddp"), expect=prob.metadata())      # in memory -> folder
    assert f.streamed and np.array_equal(np.asarray(f.policy), mem.policy)
    assert np.array_equal(f.feasible_at(5), mem.feasible_at(5))


def test_npz_members_are_standard_deflate_written_by_isal(problems, tmp_path):
    """The ``.npz`` of a level-set solve: every member deflated, and read back by the standard
    library's zlib (through ``np.load``) equal to the arrays written; written by ISA-L's deflater
    (installed with the package), whose streams differ from zlib's for the same bytes."""
    import zipfile
    import zlib

    import ddp.solution
    prob = problems["recommended"]
    mem = solve(prob, store_all_c2g=True)
    path = mem.save(tmp_path / "r.npz")
    assert ddp.solution._isal_zlib is not None, "isal, a dependency of the package, is not importable"
    with zipfile.ZipFile(path) as zf, np.load(path, allow_pickle=False) as z:
        for info in zf.infolist():
            assert info.compress_type == zipfile.ZIP_DEFLATED, info.filename
        raw = zf.read("c2g.npy")
        c = zlib.compressobj(1, zlib.DEFLATED, -15)
        assert zf.getinfo("c2g.npy").compress_size != len(c.compress(raw) + c.flush())
        for name in ("policy", "c2g", "level"):
            assert np.array_equal(z[name], mem._arrays()[name]), name
    back = Solution.load(path, expect=prob.metadata())
    assert np.array_equal(back.policy, mem.policy)
    assert np.array_equal(back.c2g[3], mem.c2g[3]) and np.array_equal(back.level[3], mem.level[3])


def _refused(path) -> str:
    with pytest.raises(SolutionMismatch) as e:
        Solution.load(path)
    msg = str(e.value)
    assert str(path) in msg and "\n" not in msg
    return msg


def test_damaged_folder_refused_in_one_line(problems, tmp_path):
    prob = problems["thesis"]
    mem = solve(prob, store_feasible=True)
    d = mem.save(tmp_path / "b.ddp")
    pol = d / "policy.npy"
    data = pol.read_bytes()
    pol.write_bytes(data[: len(data) // 2])
    assert "truncated" in _refused(d)
    pol.write_bytes(data)
    idx = json.loads((d / "solution.json").read_text())
    (d / "solution.json").write_text(json.dumps({**idx, "format": "ddp-solution-folder-99"}))
    assert "folder format" in _refused(d)
    (d / "solution.json").unlink()
    assert "solution.json" in _refused(d)


def test_row_file_windows(tmp_path):
    f = RowFile(tmp_path / "r.npy", (10, 3), np.int32, window_bytes=24)     # two rows a window
    for k in range(9, -1, -1):
        f[k] = [k, 2 * k, 3 * k]
    f.finish()
    g = RowFile(tmp_path / "r.npy", window_bytes=24)
    assert np.array_equal(np.asarray(g), np.arange(10)[:, None] * [1, 2, 3])
    assert np.array_equal(np.load(tmp_path / "r.npy"), np.asarray(g))        # a plain .npy file
    assert g[7, [0, 2]].tolist() == [7, 21] and g.nbytes <= 24
    with pytest.raises(ValueError, match="read only"):
        g[0] = [1, 2, 3]


_MEASURE = textwrap.dedent("""
    import json, resource, sys
    import numpy as np
    from ddp import solve, storage_bytes
    from phev_cosim import load_cycle, load_params
    from phev_cosim.dp.problem import MeshSpec
    from phev_cosim.dp.variants import VARIANTS
    from phev_cosim.model.cycles import DriveCycle
    reps, folder = int(sys.argv[1]), sys.argv[2]
    u = load_cycle("udds")
    day = DriveCycle("day", np.tile(u.speed[:-1], reps), 1.0, "synthetic")
    p = load_params()
    # a short solve first, so that compiling the kernels (when numba's cache cannot serve them)
    # is not part of the peak; then the peak is reset (Linux: clear_refs 5) where allowed
    solve(VARIANTS["thesis"].problem(p, u.window(0, 30), MeshSpec(n_s=421)), store_feasible=True,
          store_all_c2g=True, stream_to=folder + ".warm")
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        reset = True
    except OSError:
        reset = False
    prob = VARIANTS["thesis"].problem(p, day, MeshSpec(n_s=421))
    solve(prob, store_feasible=True, store_all_c2g=True, stream_to=folder)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    if reset:
        with open("/proc/self/status") as f:
            peak = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmHWM:"))
    print(json.dumps({"peak": peak, "storage": storage_bytes(prob, store_all_c2g=True, store_feasible=True)}))
""")


def test_streamed_peak_rss_does_not_grow_with_the_drive(tmp_path):
    """A synthetic drive of UDDS laps, solved streamed in a fresh process (peak RSS is the
    process's own, from after a warm-up solve), once and three times as long: the storage triples (to 280 MB at 421 SOC
    points with J of every step kept), the peak RSS grows by less than a tenth of that growth."""
    runs = []
    for reps in (1, 3):
        out = subprocess.run([sys.executable, "-c", _MEASURE, str(reps), str(tmp_path / f"s{reps}")],
                             capture_output=True, text=True, check=True, env={"NUMBA_NUM_THREADS": "1",
                                                                               **_env()})
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    grow_storage = runs[1]["storage"] - runs[0]["storage"]
    assert grow_storage > 150e6
    assert runs[1]["peak"] - runs[0]["peak"] < 0.1 * grow_storage
    assert runs[1]["peak"] < runs[1]["storage"]          # in memory the storage alone would exceed it


def _env():
    import os
    return {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}


def test_cache_streams_a_long_drive_and_sets_a_damaged_folder_aside(problems, tmp_path, monkeypatch):
    """validate's cache: a problem above the streaming threshold is solved into a folder, found
    again the next time, and a damaged folder is set aside with a one-line warning and rebuilt."""
    import phev_cosim.validation.validate as V
    prob = problems["recommended"]
    monkeypatch.setattr(V, "STREAM_ABOVE_BYTES", 0)           # stream whatever the size
    cache = tmp_path / "cache"
    sol, cached = V.solve_cached(prob, cache)
    path = V.solution_path(prob, cache)
    assert not cached and sol.streamed and path.suffix == ".ddp" and path.is_dir()
    assert not [p for p in cache.iterdir() if p.name.endswith(".tmp")]
    again, cached = V.solve_cached(prob, cache)
    assert cached and np.array_equal(np.asarray(again.policy), np.asarray(sol.policy))
    data = (path / "level.npy").read_bytes()
    (path / "level.npy").write_bytes(data[: len(data) // 2])
    warnings = []
    third, cached = V.solve_cached(prob, cache, log=warnings.append)
    assert not cached and len(warnings) == 1 and "set aside" in warnings[0] and "truncated" in warnings[0]
    assert np.array_equal(np.asarray(third.level), np.asarray(sol.level))


def test_solve_cli_streams(tmp_path, capsys):
    from phev_cosim.cli import main
    out = tmp_path / "sol.ddp"
    assert main(["solve", "--variant", "thesis", "--soc-points", "41", "--stream", "--out", str(out),
                 "--no-progress"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["solution_file"] == str(out) and Solution.load(out).streamed
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_level16_codes_keep_the_sign_and_the_value_to_half_a_step():
    """The level coding against its definition, for the compiled coder (rows in parallel) and
    the plain-Python one alike: infinity stays infinite, 0 and every value <= 0 decode <= 0,
    every value > 0 decodes > 0, and each value within half a code step of its row's scale (a
    positive one below a step: one step);
    rows all positive, all negative, all zero, with inf."""
    from ddp.steps import LEVEL16_ZERO, StepStore, _encode_level16_py
    rng = np.random.default_rng(5)
    n1, n2 = 7, 333
    v = rng.normal(0.0, 1.0, (n1, n2)) * rng.choice([1e-6, 1.0, 1e3], (n1, 1))
    v[rng.random(v.shape) < 0.05] = np.inf
    v[1], v[2], v[3] = np.abs(v[1]), np.where(np.isinf(v[2]), np.inf, -np.abs(v[2])), 0.0   # a level is never -inf
    v[4, ::9] = 0.0
    store = StepStore(2, n1, n2, "level16")
    store.put(0, v.ravel())
    codes, sn, sp = np.empty(n1 * n2, np.uint16), np.ones(n1), np.ones(n1)
    _encode_level16_py(v.ravel(), n1, n2, codes, sn, sp)
    assert np.array_equal(codes, store.codes[0]) and np.array_equal(sn, store.scale[0]) and np.array_equal(sp, store.scale2[0])
    back = store.decode(0).reshape(n1, n2)
    fin = np.isfinite(v)
    assert np.array_equal(np.isinf(back), np.isinf(v))
    assert np.all((back[fin] <= 0) == (v[fin] <= 0)) and np.all(back[v == 0.0] == 0.0)
    neg_step = np.where(v <= 0, -np.minimum(v, 0).min(axis=1, keepdims=True) / LEVEL16_ZERO, 0.0)
    pos_step = np.where(v > 0, np.where(fin, v, 0).max(axis=1, keepdims=True) / (65534 - LEVEL16_ZERO), 0.0)
    err = np.abs(np.where(fin, back - v, 0.0))
    # a value > 0 below one step is coded as one step, to keep its sign
    assert np.all(err <= (0.5 * neg_step + np.where(v < pos_step, 1.0, 0.5) * pos_step) * (1 + 1e-12))


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * mmap.PAGESIZE


def test_fresh_array_is_resident_before_it_is_written():
    """A store-sized array from ``fresh_array`` is resident (every page touched) as it is
    returned, where ``np.empty``'s is not; small arrays are left to ``np.empty``; the shape and
    dtype are the ones asked for."""
    n = 64 * 2**20
    control = _rss_bytes()
    plain = np.empty(n // 4, np.float32)
    grew_plain = _rss_bytes() - control
    before = _rss_bytes()
    a = ddp.steps.fresh_array((n // 4 // 1000, 1000), np.float32)
    grew = _rss_bytes() - before
    assert a.shape == (n // 4 // 1000, 1000) and a.dtype == np.float32 and a.flags.c_contiguous
    assert grew >= 0.95 * a.nbytes, f"{grew} of {a.nbytes} bytes resident"
    assert grew_plain < 0.05 * plain.nbytes
    odd = ddp.steps.fresh_array((ddp.steps.TOUCH_BYTES + 4097,), np.uint8)     # not a whole number of pages
    assert odd.shape == (ddp.steps.TOUCH_BYTES + 4097,)
    small = ddp.steps.fresh_array((3, 5), np.uint16)
    assert small.shape == (3, 5) and small.dtype == np.uint16


def _mappings_over(lo: int, hi: int) -> list[dict[str, str]]:
    """The ``/proc/self/smaps`` entries of the mappings that overlap the bytes ``lo..hi-1``: each
    its range line under ``"range"`` and its ``Key: value`` lines (a mapping that is advised in
    parts is split in several)."""
    out = []
    with open("/proc/self/smaps") as f:
        for line in f:
            head = line.split()[0]
            if "-" in head and ":" not in head:
                a, b = (int(x, 16) for x in head.split("-"))
                entry = {"range": line.strip()}
                if a < hi and lo < b:
                    out.append(entry)
            elif ":" in head:
                key, _, val = line.partition(":")
                entry[key] = val.strip()
    return out


def test_fresh_array_is_private_writable_memory_in_small_pages():
    """A store-sized array lives in private anonymous memory (not a shared mapping, which is
    slower to fault in, and not a file), resident, with no 2 MB pages in it, and it is an
    ordinary writable array that outlives the names of its buffer."""
    n = 32 * 2**20
    a = ddp.steps.fresh_array((n // 8,), np.float64)
    a[:] = np.arange(a.size)                        # writable, and kept alive by the array alone
    maps = _mappings_over(a.ctypes.data, a.ctypes.data + a.nbytes)
    assert maps, "no mapping holds the array"
    for m in maps:
        perms, inode = m["range"].split()[1], m["range"].split()[4]
        assert perms.startswith("rw") and perms[3] == "p", m["range"]
        assert inode == "0", m["range"]              # anonymous: no file behind it
        assert m.get("AnonHugePages", "0 kB") == "0 kB", m
        assert "nh" in m.get("VmFlags", "").split(), m   # advised against huge pages, whatever the system's default
    assert sum(int(m["Rss"].split()[0]) for m in maps) * 1024 >= a.nbytes
    b = ddp.steps.fresh_array((n // 8,), np.float64)
    b[:] = -1.0
    gc.collect()
    assert a[-1] == a.size - 1 and not np.shares_memory(a, b)


def test_first_touch_writes_a_byte_in_every_page_wherever_the_array_starts():
    """Brute force over sizes and start offsets within a page: each page a byte view spans gets
    a zero from the touch loop, and no byte outside the view is written."""
    touch, page = ddp.steps._touch_pages(), 4096
    for n in (0, 1, page - 1, page, page + 1, 3 * page + 5):
        for off in (0, 1, page - 1):
            buf = np.ones(n + 3 * page, np.uint8)
            b = buf[off:off + n]
            touch(b, page)
            addr = b.ctypes.data
            spanned = {(addr + i) // page for i in range(n)}
            assert spanned == {(addr + i) // page for i in range(n) if b[i] == 0}, (n, off)
            assert buf[:off].all() and buf[off + n:].all(), (n, off)


@pytest.mark.parametrize("variant, switches", [("recommended", {}), ("interp", {"interpolation": "soc+omega"})])
def test_a_stage_chunk_is_let_go_before_the_next_is_made(params, udds, monkeypatch, variant, switches):
    """A level-set DDP's stage tables are made a chunk of steps at a time (tens of MB at the
    default mesh). When the next chunk's tables are made, no array of the chunk before may be
    alive, so that a solve holds one chunk, not two; the SOC-free tables' arrays a chunk's fields
    come from are gone before its rise bounds are made and once the chunk is made (a view of one
    of their fields would keep their memory). Every chunk is written into the same memory as the
    first, and after the solve the tables' memory is given back. Both interpolations of the
    level-set DDP."""
    import weakref

    from phev_cosim.dp import chunk_buffers
    from phev_cosim.dp import problem as P

    def refs_of(x):
        """Weak references to every array in ``x`` (nested dicts and tuples), not their bases."""
        if isinstance(x, dict):
            x = tuple(x.values())
        if isinstance(x, tuple):
            for a in x:
                yield from refs_of(a)
        elif isinstance(x, np.ndarray):
            yield weakref.ref(x)

    def n_alive(refs):
        return sum(r() is not None for r in refs)

    unique, fields, rise, stage = (P.PHEVProblem._mechanical_unique, P.PHEVProblem._stage_fields,
                                   P.PHEVProblem._rise_max, P.PHEVProblem.stage)
    take = chunk_buffers.ChunkBuffers.take
    prob = VARIANTS[variant].with_switches(**switches).problem(params, udds.window(0, 2 * P.STAGE_CHUNK + 10),
                                                               MeshSpec(n_s=31))
    chunk_refs, table_refs, alive, at_rise, tables_alive, memory, bases = [], [], [], [], [], [], {}
    table_bases = []

    def unique_watched(self, ks, buffers=None):
        alive.append(n_alive(chunk_refs))
        memory.append({})
        out = unique(self, ks, buffers)
        table_refs[:] = refs_of(out[0])
        table_bases.extend(weakref.ref(a.base) for a in out[0].values() if a.base is not None)
        chunk_refs.extend(table_refs)
        return out

    def fields_watched(self, m, case, valid, buffers=None):
        out = fields(self, m, case, valid, buffers)
        chunk_refs.extend(refs_of(out))
        return out

    def rise_watched(self, aux, buffers=None):
        at_rise.append(n_alive(table_refs))
        return rise(self, aux, buffers)

    def stage_watched(self, k):
        made = len(alive)
        out = stage(self, k)
        if len(alive) > made:
            tables_alive.append(n_alive(table_refs))
        return out

    def take_watched(self, name, shape, dtype, steps_axis=0):
        out = take(self, name, shape, dtype, steps_axis)
        memory[-1][name] = out.base.ctypes.data
        bases[name] = weakref.ref(out.base)
        return out

    monkeypatch.setattr(P.PHEVProblem, "_mechanical_unique", unique_watched)
    monkeypatch.setattr(P.PHEVProblem, "_stage_fields", fields_watched)
    monkeypatch.setattr(P.PHEVProblem, "_rise_max", rise_watched)
    monkeypatch.setattr(P.PHEVProblem, "stage", stage_watched)
    monkeypatch.setattr(chunk_buffers.ChunkBuffers, "take", take_watched)
    solve(prob, store_all_c2g=True)
    # the watch saw a chunk's tables (five fields and three flags)
    assert len(table_refs) >= 8 and at_rise
    assert alive == [0, 0, 0] and tables_alive == [0, 0, 0]
    assert at_rise == [0] * len(at_rise)
    # three chunks (the last one first, shorter): the second in the first one's memory, the
    # third (step 0's, a backward solve's last) in memory of its own size
    assert len(memory) == 3 and {"tables_f", "tables_b"} <= set(memory[0])
    assert memory[1] == memory[0] and memory[2] == {}
    # after the solve the reused memory is gone, and so are the tables of the last chunk (its
    # fields stay with the problem, and none of them may be a view of its tables)
    assert bases and all(b() is None for b in bases.values())
    assert len(table_bases) >= 3 * 8 and all(b() is None for b in table_bases)

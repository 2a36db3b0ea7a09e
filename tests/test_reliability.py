"""Faults injected on purpose: a writer killed mid-write, damaged and foreign cache files, two
writers at once, a full file system, the parent of worker processes killed. After each, the next
run must succeed with the clean run's numbers (docs/reliability.md)."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ddp import Solution
from phev_cosim import MeshSpec, PHEVProblem, load_cycle, load_params
from phev_cosim.dp.variants import RECOMMENDED
from phev_cosim.validation.cache import MARKER, STALE_TMP_S, cached_fmu, fmu_problem, mark_cache, open_cache, prune
from phev_cosim.validation.validate import solution_path, solve_cached

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A small level-set problem and its clean solution (the reference every fault is held to)."""
    p = load_params()
    prob = PHEVProblem(p, load_cycle("udds").window(0, 200), MeshSpec(n_s=61, n_T=10), RECOMMENDED)
    sol, _ = solve_cached(prob, tmp_path_factory.mktemp("clean"), log=lambda m: None)
    return p, prob, sol


def _same(a: Solution, b: Solution) -> bool:
    return (np.array_equal(a.policy, b.policy) and np.array_equal(a.c2g0, b.c2g0)
            and np.array_equal(np.asarray(a.level), np.asarray(b.level)))


@pytest.mark.parametrize("damage", ["truncate", "zero", "random", "flip", "other_problem"])
def test_damaged_solution_is_set_aside_and_rebuilt(small, tmp_path, damage):
    p, prob, clean = small
    path = solution_path(prob, tmp_path)
    clean.save(path)
    if damage == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif damage == "zero":
        path.write_bytes(b"")
    elif damage == "random":
        path.write_bytes(os.urandom(5000))
    elif damage == "flip":                       # one bit inside the policy's compressed data: the CRC says so
        with zipfile.ZipFile(path) as z:
            info = z.getinfo("policy.npy")
        data = bytearray(path.read_bytes())
        name_len, extra_len = (int.from_bytes(data[info.header_offset + k: info.header_offset + k + 2], "little")
                               for k in (26, 28))
        data[info.header_offset + 30 + name_len + extra_len + info.compress_size // 2] ^= 0x10
        path.write_bytes(bytes(data))
    else:
        other = PHEVProblem(p, load_cycle("udds").window(0, 200), MeshSpec(n_s=41, n_T=10))
        sol, _ = solve_cached(other, tmp_path / "o", log=lambda m: None)
        path.write_bytes(solution_path(other, tmp_path / "o").read_bytes())
    warnings = []
    sol, cached = solve_cached(prob, tmp_path, log=warnings.append)
    assert not cached and _same(sol, clean)
    assert len(warnings) == 1 and str(path) in warnings[0] and "set aside" in warnings[0]
    assert list(tmp_path.glob(path.name + ".bad-*"))                 # kept for inspection, not deleted
    again, cached = solve_cached(prob, tmp_path, log=warnings.append)
    assert cached and _same(again, clean) and len(warnings) == 1


KILLED_WRITER = textwrap.dedent('''
    import sys, numpy as np
    from ddp import Solution
    n = 4000
    sol = Solution(np.zeros((1500, n * 50), np.uint8), np.zeros(n * 50), 50, n, {"problem": {}})
    print("writing", flush=True)
    sol.save(sys.argv[1])
''')


def test_writer_killed_mid_write_leaves_no_file_under_the_name(tmp_path):
    script = tmp_path / "w.py"
    script.write_text(KILLED_WRITER)
    target = tmp_path / "cache" / "ddp_0a1b.npz"
    proc = subprocess.Popen([sys.executable, str(script), str(target)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    deadline = time.time() + 60
    while not list(target.parent.glob(".ddp_0a1b.npz.*.tmp")) and time.time() < deadline:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert list(target.parent.glob(".ddp_0a1b.npz.*.tmp")), "the writer was not caught writing"
    assert not target.exists()                                       # never a partial file under the name
    # the leftover is removed by the cache's prune once stale
    for f in target.parent.glob("*.tmp"):
        os.utime(f, (time.time() - 7200, time.time() - 7200))
    mark_cache(target.parent)
    res = prune(target.parent, log=lambda m: None)
    assert res["removed"] == 1 and not list(target.parent.glob("*.tmp"))


def test_full_file_system_leaves_no_partial_file(tmp_path):
    """A 1 MB tmpfs (root can mount one) and a 4 MB solution of random (incompressible) inputs:
    the save fails with ENOSPC, leaves nothing under the name, and where there is room the same
    save succeeds and loads back."""
    rng = np.random.default_rng(0)
    clean = Solution(rng.integers(0, 51, (200, 20000), dtype=np.uint8), rng.random(20000), 50, 400,
                     {"problem": {"cycle": "test"}})
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True, text=True)
    assert r.returncode == 0, f"cannot mount a small file system for this test: {r.stderr}"
    try:
        path = mnt / "ddp_full.npz"
        with pytest.raises(OSError) as e:
            clean.save(path)
        assert e.value.errno == 28                                    # ENOSPC
        assert not path.exists() and not list(mnt.iterdir())           # no partial file, no leftover
    finally:
        subprocess.run(["umount", str(mnt)], check=True)
    clean.save(tmp_path / "ddp_full.npz")
    back = Solution.load(tmp_path / "ddp_full.npz")
    assert np.array_equal(back.policy, clean.policy) and np.array_equal(back.c2g0, clean.c2g0)


TWO_SOLVERS = textwrap.dedent('''
    import sys
    from phev_cosim import MeshSpec, PHEVProblem, load_cycle, load_params
    from phev_cosim.dp.variants import RECOMMENDED
    from phev_cosim.validation.validate import fmu_for, solve_cached
    p = load_params()
    prob = PHEVProblem(p, load_cycle("udds").window(0, 200), MeshSpec(n_s=61, n_T=10), RECOMMENDED)
    sol, cached = solve_cached(prob, sys.argv[1], log=lambda m: print("warning", m))
    fmu = fmu_for(p, sys.argv[1], log=lambda m: print("warning", m))
    print("done", float(sol.c2g0.sum()), fmu.name)
''')


def test_two_writers_on_one_empty_cache(small, tmp_path):
    p, prob, clean = small
    script = tmp_path / "two.py"
    script.write_text(TWO_SOLVERS)
    cache = tmp_path / "cache"
    procs = [subprocess.Popen([sys.executable, str(script), str(cache)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [pr.communicate(timeout=600) for pr in procs]
    for pr, (out, err) in zip(procs, outs):
        assert pr.returncode == 0, err
        assert "done" in out and "warning" not in out, out
    assert len({o.split()[-1] for o, _ in outs}) == 1                  # one FMU for both
    assert not list(cache.glob("*.tmp")) and not list(cache.glob("*.bad-*"))
    sol = Solution.load(solution_path(prob, cache), expect=prob.metadata())
    assert _same(sol, clean)
    fmu = next(cache.glob("*.fmu"))
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmu)) == [] and fmu_problem(fmu, p, _bundle_tag(p)) is None
    with zipfile.ZipFile(fmu) as z:
        assert z.read("modelDescription.xml").count(b"<UnitDefinitions>") == 1


def test_foreign_or_damaged_fmu_is_set_aside_and_rebuilt(tmp_path):
    import json
    p = load_params()
    cache = tmp_path / "cache"
    good = cached_fmu(p, cache, log=lambda m: None)
    clean_bytes = good.read_bytes()
    # another vehicle's FMU under this vehicle's name
    d = json.loads(json.dumps(p.raw))
    d["vehicle"]["m"]["value"] = 2200.0
    heavy_file = tmp_path / "heavy.json"
    heavy_file.write_text(json.dumps(d))
    heavy = cached_fmu(load_params(heavy_file), tmp_path / "other", log=lambda m: None)
    good.write_bytes(heavy.read_bytes())
    warnings = []
    again = cached_fmu(p, cache, log=warnings.append)
    assert again == good and len(warnings) == 1 and "another vehicle" in warnings[0] and str(good) in warnings[0]
    assert fmu_problem(again, p, _bundle_tag(p)) is None
    # a truncated one
    good.write_bytes(clean_bytes[:1000])
    warnings.clear()
    cached_fmu(p, cache, log=warnings.append)
    assert len(warnings) == 1 and "unreadable" in warnings[0]
    assert fmu_problem(good, p, _bundle_tag(p)) is None


def _bundle_tag(p):
    from phev_cosim.fmu.build import bundle_tag, vehicle_text
    return bundle_tag(vehicle_text(p))


def test_workers_die_with_their_parent(tmp_path):
    """kill -9 of the parent: the kernel stops its worker processes (PR_SET_PDEATHSIG)."""
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent('''
        import os, sys, time
        from phev_cosim.validation.executors import run_tasks
        def work(i):
            time.sleep(120)
            return i
        if __name__ == "__main__":
            for _ in run_tasks(work, [1, 2], "local", 2):
                pass
    '''))
    parent = subprocess.Popen([sys.executable, str(script)], cwd=tmp_path)
    deadline = time.time() + 60
    kids = []
    while time.time() < deadline and len(kids) < 2:
        time.sleep(0.2)
        kids = [int(x) for x in subprocess.run(["pgrep", "-P", str(parent.pid)], capture_output=True,
                                               text=True).stdout.split()]
    assert kids, "the parent started no workers"
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 20
    alive = kids
    while alive and time.time() < deadline:
        time.sleep(0.2)
        alive = [k for k in kids if Path(f"/proc/{k}").exists() and "Z" not in _state(k)]
    assert not alive, f"workers {alive} outlived their parent"


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return "Z"


def test_prune_size_policy(small, tmp_path):
    p, prob, clean = small
    cache = mark_cache(tmp_path / "c")
    for i in range(4):
        clean.save(cache / f"ddp_{i}.npz")
        os.utime(cache / f"ddp_{i}.npz", (time.time() - 1000 * (4 - i), time.time() - 1000 * (4 - i)))
    (cache / "ddp_9.npz.bad-20260101").write_bytes(b"x")
    (cache / "PhevPowertrain_abc_0000000000.fmu").write_bytes(b"old code")
    size = (cache / "ddp_0.npz").stat().st_size
    res = prune(cache, max_bytes=2 * size + 10, log=lambda m: None)
    left = sorted(f.name for f in cache.iterdir() if f.name != MARKER)
    assert left == ["ddp_2.npz", "ddp_3.npz"], left                # least recently used went first
    assert res["removed"] == 4


@pytest.fixture(scope="module")
def short_cycle(tmp_path_factory):
    d = tmp_path_factory.mktemp("cyc")
    cyc = d / "short.csv"
    rows = ["time_s,speed_mps"] + [f"{t},{min(t, 40) * 0.3 if t < 80 else max(0.0, 12 - (t - 80) * 0.3)}"
                                   for t in range(121)]
    cyc.write_text("\n".join(rows) + "\n")
    return cyc


def _tiny_validation(cycle, cache):
    from phev_cosim.dp.variants import THESIS
    from phev_cosim.validation.validate import ValidationConfig
    return ValidationConfig(cycle=str(cycle), soc_points=(41,), soc0s=(0.8,), variants=(THESIS,), h_check="none",
                            n_T=10, workers=1, cache_dir=str(cache))


@pytest.mark.parametrize("damage", ["digit", "empty_object", "not_json"])
def test_edited_or_damaged_replay_summary_is_set_aside_and_recomputed(short_cycle, tmp_path, damage):
    """A replay summary with one digit changed (as a 0.4048 that became 0.4748), an empty object or
    no JSON at all fails its checksum: named, set aside, replayed again with the clean numbers."""
    from phev_cosim.validation.validate import run_validation
    cfg = _tiny_validation(short_cycle, tmp_path / "cache")
    first, _, _ = run_validation(cfg, progress=False, log=lambda m: None)
    (path,) = (tmp_path / "cache" / "replays").glob("*.json")
    text = path.read_text()
    dep = json.loads(text)["summary"]["fmu_soc_depletion"]
    if damage == "digit":
        s = repr(dep)
        changed = s[:4] + str((int(s[4]) + 7) % 10) + s[5:]
        assert changed != s and text.count(s) >= 1
        path.write_text(text.replace(s, changed, 1))
    else:
        path.write_text("{}" if damage == "empty_object" else "\x00\x01 not json")
    warnings = []
    again, _, _ = run_validation(cfg, progress=False, log=warnings.append)
    assert len(warnings) == 1 and str(path) in warnings[0] and "set aside" in warnings[0], warnings
    assert not again["replay_cached"].any()                          # replayed again, not reused
    assert again["fmu_soc_depletion"].tolist() == first["fmu_soc_depletion"].tolist() == [dep]
    assert list(path.parent.glob(path.name + ".bad-*"))


def _old(f: Path) -> Path:
    os.utime(f, (time.time() - 7200, time.time() - 7200))
    return f


def test_cache_command_touches_only_the_files_it_made(tmp_path, capsys):
    """A folder that is not a cache is refused untouched (exit 2), even with --max-size 1KB over a
    report and files named like cache files; in a marked cache only this tool's files go, and the
    paths printed are the removed files' real paths."""
    from phev_cosim.cli import main
    d = tmp_path / "build"
    user = [d / "validation" / "report.md", d / "validation" / "results.json", d / "mine.bad-keep",
            d / "old" / "PhevPowertrain_abc_0000000000.fmu", d / "notes.txt", d / "scratch.tmp",
            d / "replays" / "notes.json.bad-20260101T000000-1"]
    for f in user:
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(b"user data " * 200)
        _old(f)
    assert main(["cache", "--cache-dir", str(d), "--max-size", "1KB"]) == 2
    assert "not a phev-cosim cache" in capsys.readouterr().err
    assert all(f.exists() for f in user)
    open_cache(d)                                   # what validate does on first use
    ours = [d / "ddp_0123abcd.npz", d / "replays" / "0123abcd.json", d / "ddp_0123abcd.npz.bad-20260101T000000-7",
            d / "PhevPowertrain_0123456789ab_00000000.fmu", d / ".ddp_99.npz.123.a.tmp",
            d / "replays" / ".0a.json.123.b.tmp"]
    for f in ours:
        f.parent.mkdir(parents=True, exist_ok=True)
        if not f.exists():
            f.write_bytes(b"cache data " * 200)
        _old(f)
    assert main(["cache", "--cache-dir", str(d), "--max-size", "1KB"]) == 0
    out = capsys.readouterr().out
    assert all(f.exists() for f in user), [f for f in user if not f.exists()]
    assert not any(f.exists() for f in ours), [f for f in ours if f.exists()]
    assert sorted(line.removeprefix("removed ") for line in out.splitlines() if line.startswith("removed ")) \
        == sorted(str(f) for f in ours)


def _old_file(f: Path) -> Path:
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_bytes(b"user temporary")
    return f


def test_only_this_tools_temporaries_are_cleaned(tmp_path):
    """Opening a cache removes stale temporaries of its own entries only: a user's old ``*.tmp``
    beside them or below them stays."""
    d = tmp_path / "cache"
    (d / "sub").mkdir(parents=True)
    own = [_old(_old_file(d / ".ddp_ab.npz.12.3.tmp")), _old(_old_file(d / "replays" / ".ab.json.12.4.tmp"))]
    theirs = [_old(_old_file(d / "notes.tmp")), _old(_old_file(d / ".draft.txt.12.3.tmp")),
              _old(_old_file(d / "sub" / ".ddp_ab.npz.12.3.tmp")), _old(_old_file(d / "sub" / "x.tmp"))]
    fresh = _old_file(d / ".ddp_cd.npz.12.5.tmp")                    # a writer may still be at work
    open_cache(d)
    assert not any(f.exists() for f in own) and all(f.exists() for f in theirs) and fresh.exists()


HOLDER = textwrap.dedent('''
    import sys
    from phev_cosim.validation.cache import cache_lock
    with cache_lock(sys.argv[1]):        # what a running validate or sweep holds
        print("holding", flush=True)
        sys.stdin.read()
''')


def test_pruning_waits_for_a_running_validate(tmp_path):
    """While a process holds the cache's shared lock (as validate and sweep do for their whole
    run), ``cache`` says it waits and removes nothing; once the lock is released it prunes."""
    d = open_cache(tmp_path / "cache")
    entry = d / "ddp_0abc.npz"
    entry.write_bytes(b"x" * 5000)
    script = tmp_path / "hold.py"
    script.write_text(HOLDER)
    holder = subprocess.Popen([sys.executable, str(script), str(d)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    assert holder.stdout.readline().strip() == "holding"
    pruner = subprocess.Popen([sys.executable, "-m", "phev_cosim", "cache", "--cache-dir", str(d), "--max-size", "1KB"],
                              stdout=subprocess.PIPE, text=True, cwd=ROOT)
    first = pruner.stdout.readline()
    assert "in use by a running validate or sweep; waiting" in first, first
    assert entry.exists()                                            # nothing removed while held
    holder.stdin.close()
    holder.wait(timeout=60)
    rest = pruner.communicate(timeout=120)[0]
    assert pruner.returncode == 0 and f"removed {entry}" in rest and not entry.exists()


CHILD_COMPILE = textwrap.dedent('''
    import sys
    import numpy as np
    from ddp import solve
    from ddp.engines import numba_engine
    from phev_cosim import MeshSpec, PHEVProblem, load_cycle, load_params
    if sys.argv[1] == "broken":
        numba_engine._CHILD = "raise SystemExit('the child was told to fail')"
    prob = PHEVProblem(load_params(), load_cycle("udds").window(0, 30), MeshSpec(n_s=31, n_T=10))
    fast, ref = solve(prob, engine="numba"), solve(prob, engine="numpy")
    kernel = numba_engine.make_kernel(prob.inner_numba)
    print(sum(kernel.stats.cache_hits.values()), sum(kernel.stats.cache_misses.values()),
          np.array_equal(fast.policy, ref.policy) and np.array_equal(fast.c2g0, ref.c2g0))
''')


def test_read_only_home_caches_kernels_in_one_reused_folder(tmp_path):
    """HOME on a read-only file system (and no XDG_CACHE_HOME or DDP_KERNEL_DIR): the kernels go
    to ``<tmp>/ddp_kernels_<uid>``, a one-line note says so, and a second process adds no file
    there (it loads the compiled kernels) and leaves no other kernel folder behind. The first
    process is also the case of a kernel not on disk yet: a child process compiles and saves it,
    and the solving process loads it (a cache hit, no compile of its own), as the second does."""
    home = tmp_path / "home"
    home.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m,ro", "tmpfs", str(home)], capture_output=True, text=True)
    assert r.returncode == 0, f"cannot mount a file system for this test: {r.stderr}"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    script = tmp_path / "s.py"
    script.write_text(CHILD_COMPILE)
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_CACHE_HOME", "DDP_KERNEL_DIR")}
    env.update(HOME=str(home), TMPDIR=str(tmp), NUMBA_NUM_THREADS="1")
    folder = tmp / f"ddp_kernels_{os.getuid()}"
    try:
        outs, listings = [], []
        for _ in range(2):
            p = subprocess.run([sys.executable, str(script), "works"], capture_output=True, text=True, env=env,
                               timeout=600)
            assert p.returncode == 0, p.stderr
            outs.append(p)
            listings.append(sorted(str(f.relative_to(folder)) for f in folder.rglob("*")))
    finally:
        subprocess.run(["umount", str(home)], check=True)
    for p in outs:
        notes = [ln for ln in p.stderr.splitlines() if ln.startswith("note:")]
        assert notes == [f"note: {home / '.cache' / 'ddp' / 'kernels'} cannot be written; numba kernels are cached "
                         f"in {folder} instead"], p.stderr
    assert [p.stdout.split() for p in outs] == [["1", "0", "True"]] * 2     # hits, misses, equal to NumPy
    assert any(n.endswith(".nbi") for n in listings[0])               # numba's cache index is there
    assert listings[0] == listings[1]                                 # reused, nothing compiled again
    assert sorted(f.name for f in tmp.iterdir()) == [folder.name]     # no per-process folder left


def test_a_kernel_whose_child_compile_fails_is_compiled_here(tmp_path):
    """If the child process that compiles a kernel not on disk yet fails, a note names the kernel
    and the child's error, and the process compiles it itself (a cache miss), saves it, and
    solves as the NumPy engine does. (The child that works: the read-only home's test above.)"""
    script = tmp_path / "s.py"
    script.write_text(CHILD_COMPILE)
    env = dict(os.environ, DDP_KERNEL_DIR=str(tmp_path / "kernels"), NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, str(script), "broken"], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    notes = [ln for ln in p.stderr.splitlines() if ln.startswith("note:")]
    assert p.stdout.split() == ["0", "1", "True"], p.stderr
    assert notes == ["note: compiling the kernel nearest_kernel in a child process failed (the child was told "
                     "to fail); compiling it here"], p.stderr
    assert any(f.suffix == ".nbi" for f in (tmp_path / "kernels").rglob("*"))     # on disk for the next process


def test_solution_without_the_feasibility_mask_is_set_aside(small, tmp_path):
    """A nearest-node solution saved without its per-step feasibility mask (which the replay
    needs): named, set aside, solved again; not a traceback on every later run."""
    p, _, _ = small
    prob = PHEVProblem(p, load_cycle("udds").window(0, 200), MeshSpec(n_s=41, n_T=10))
    clean, _ = solve_cached(prob, tmp_path / "clean", log=lambda m: None)
    assert clean.feasible is not None
    path = solution_path(prob, tmp_path)
    Solution(clean.policy, clean.c2g0, clean.n1, clean.n2, clean.meta).save(path)
    warnings = []
    sol, cached = solve_cached(prob, tmp_path, log=warnings.append)
    assert not cached and np.array_equal(sol.feasible, clean.feasible) and np.array_equal(sol.policy, clean.policy)
    assert len(warnings) == 1 and str(path) in warnings[0] and "feasibility mask" in warnings[0], warnings
    assert list(tmp_path.glob(path.name + ".bad-*"))


def _corrupt_first_compressed_member(path: Path) -> str:
    """Set the first byte of the first deflated member's data to 0xFF (BTYPE = 11, a reserved
    block type): its CRC check then raises zlib.error, as 39 of 600 single-bit flips did."""
    with zipfile.ZipFile(path) as z:
        info = next(i for i in z.infolist() if i.compress_type == zipfile.ZIP_DEFLATED and i.compress_size > 100)
    data = bytearray(path.read_bytes())
    name_len, extra_len = (int.from_bytes(data[info.header_offset + k: info.header_offset + k + 2], "little")
                           for k in (26, 28))
    data[info.header_offset + 30 + name_len + extra_len] = 0xFF
    path.write_bytes(bytes(data))
    return info.filename


def test_fmu_with_a_damaged_compressed_member_is_set_aside(tmp_path):
    import zlib
    p = load_params()
    good = cached_fmu(p, tmp_path, log=lambda m: None)
    member = _corrupt_first_compressed_member(good)
    with zipfile.ZipFile(good) as z, pytest.raises(zlib.error):
        z.testzip()                                                   # what escaped before
    warnings = []
    again = cached_fmu(p, tmp_path, log=warnings.append)
    assert again == good and fmu_problem(good, p, _bundle_tag(p)) is None
    assert len(warnings) == 1 and str(good) in warnings[0] and "set aside" in warnings[0], (member, warnings)


ORPHAN = textwrap.dedent('''
    import sys, time
    from phev_cosim.io import temp_folder
    print(temp_folder(sys.argv[1]), flush=True)
    time.sleep(600)
''')


def test_temp_folders_of_killed_builds_and_replays_are_removed(tmp_path, monkeypatch):
    """An FMU build's ``phev_fmu_<pid>_*`` or an FMPy extraction's ``phev_fmpy_<pid>_*`` folder
    left by a process killed with -9 is removed by the next run; a running process's is kept,
    and so is any other folder in the temporary directory."""
    import tempfile

    from phev_cosim.io import remove_orphaned_temp_folders
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    script = tmp_path / "o.py"
    script.write_text(ORPHAN)
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, str(script), kind], stdout=subprocess.PIPE, text=True, env=env)
             for kind in ("fmu", "fmpy", "fmu")]
    folders = [Path(pr.stdout.readline().strip()) for pr in procs]
    other = tmp_path / "tmpabc123"
    other.mkdir()
    try:
        for pr in procs[:2]:
            pr.kill()
            pr.wait()
        assert all(f.is_dir() for f in folders)
        assert remove_orphaned_temp_folders() == 2
        assert not folders[0].exists() and not folders[1].exists()
        assert folders[2].is_dir() and other.is_dir()                 # alive, or not ours
    finally:
        procs[2].kill()
        procs[2].wait()


def _report(folder: Path, run: str, big: int = 0) -> None:
    (folder / "results.json").write_text(json.dumps({"run": run}))
    if big:
        (folder / "fig.png").write_bytes(os.urandom(big))
    (folder / "report.md").write_text(f"# run {run}\n")


def _runs_in(folder: Path) -> set[str]:
    return {json.loads((folder / "results.json").read_text())["run"], (folder / "report.md").read_text().split()[-1]}


@pytest.mark.parametrize("fault", ["interrupt", "full_disk"])
def test_output_folder_is_replaced_whole_or_not_at_all(tmp_path, fault):
    """A report interrupted after results.json (Ctrl-C) or stopped by a full disk leaves the
    previous folder exactly as it was: never the new results.json beside the old report.md; no
    staging folder is left behind. A complete one replaces it whole."""
    from phev_cosim.io import OUTPUT_MARKER, atomic_folder
    root = tmp_path
    if fault == "full_disk":
        root = tmp_path / "tiny"
        root.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(root)], capture_output=True, text=True)
        assert r.returncode == 0, f"cannot mount a small file system for this test: {r.stderr}"
    out = root / "validation"
    try:
        with atomic_folder(out) as stage:
            _report(stage, "old")
        assert _runs_in(out) == {"old"} and (out / OUTPUT_MARKER).exists()
        with pytest.raises(KeyboardInterrupt if fault == "interrupt" else OSError) as e:
            with atomic_folder(out) as stage:
                (stage / "results.json").write_text(json.dumps({"run": "new"}))
                if fault == "interrupt":
                    raise KeyboardInterrupt
                _report(stage, "new", big=1 << 20)                   # 1 MiB on a 256 KiB disk
        if fault == "full_disk":
            assert e.value.errno == 28
        assert _runs_in(out) == {"old"}                               # untouched, not mixed
        assert sorted(f.name for f in root.iterdir()) == ["validation"]
        with atomic_folder(out) as stage:
            _report(stage, "new")
        assert _runs_in(out) == {"new"} and sorted(f.name for f in root.iterdir()) == ["validation"]
    finally:
        if fault == "full_disk":
            subprocess.run(["umount", str(root)], check=True)


def test_output_folder_of_someone_else_is_refused(tmp_path):
    """validate replaces its --out whole, so a folder holding other files is refused before any
    work; its own earlier report folder (or an empty one) is accepted."""
    from phev_cosim.errors import InputError
    from phev_cosim.io import check_output_folder
    mine = tmp_path / "photos"
    mine.mkdir()
    (mine / "holiday.jpg").write_bytes(b"jpg")
    with pytest.raises(InputError, match="photos: holds files this tool did not write"):
        check_output_folder(mine)
    old = tmp_path / "validation"
    old.mkdir()
    _report(old, "old")                                             # an earlier version's report
    assert check_output_folder(old) == old and check_output_folder(tmp_path / "new") == tmp_path / "new"


def test_prune_counts_and_removes_streamed_solution_folders(tmp_path):
    """A streamed solve's solution is a folder (``ddp_<key>.ddp``): the size policy counts the
    bytes of its files and removes it whole when it is the least recently used; a set-aside
    folder and the temporary folder of a writer that is gone are removed; anything else is not."""
    from phev_cosim.validation.cache import cache_size
    cache = mark_cache(tmp_path / "c")
    old = time.time() - 10 * STALE_TMP_S
    for i, n in enumerate((3000, 5000)):
        d = cache / f"ddp_{i}.ddp"
        d.mkdir()
        (d / "policy.npy").write_bytes(b"p" * n)
        (d / "meta.json").write_bytes(b"m" * 100)
        for f in (d / "policy.npy", d / "meta.json", d):
            os.utime(f, (old + 1000 * i, old + 1000 * i))      # ddp_0 read least recently
    assert cache_size(cache) == 3000 + 100 + 5000 + 100       # counted by hand: the files' bytes
    aside = cache / "ddp_7.ddp.bad-20260101T000000-1"
    aside.mkdir()
    (aside / "policy.npy").write_bytes(b"x")
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()           # a pid that no longer runs
    tmp = cache / f".ddp_8.ddp.{dead}.tmp"
    tmp.mkdir()
    (tmp / "policy.npy").write_bytes(b"y" * 10)
    for f in (tmp / "policy.npy", tmp):
        os.utime(f, (old, old))
    live_tmp = cache / f".ddp_9.ddp.{os.getpid()}.tmp"        # a writer that runs: kept by open_cache
    live_tmp.mkdir()
    (live_tmp / "policy.npy").write_bytes(b"z")
    for f in (live_tmp / "policy.npy", live_tmp):
        os.utime(f, (old, old))
    (cache / "notes").mkdir()                                   # not this tool's: never touched
    open_cache(cache)
    assert not tmp.exists() and live_tmp.exists() and aside.exists()
    res = prune(cache, max_bytes=6000, log=lambda m: None)
    left = sorted(f.name for f in cache.iterdir() if f.name != MARKER)
    assert left == ["ddp_1.ddp", "notes"], left
    assert res["size_bytes"] == 5100 and res["removed"] == 3

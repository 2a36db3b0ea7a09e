"""Faults injected on purpose: a writer killed mid-write, damaged and foreign cache files, two
writers at once, a full file system, the parent of worker processes killed. After each, the next
run must succeed with the clean run's numbers (docs/reliability.md)."""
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
from phev_cosim.validation.cache import cached_fmu, fmu_problem, prune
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


@pytest.mark.parametrize("damage", ["truncate", "zero", "random", "other_problem"])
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
    target = tmp_path / "cache" / "ddp_x.npz"
    proc = subprocess.Popen([sys.executable, str(script), str(target)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    deadline = time.time() + 60
    while not list(target.parent.glob(".ddp_x.npz.*.tmp")) and time.time() < deadline:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert list(target.parent.glob(".ddp_x.npz.*.tmp")), "the writer was not caught writing"
    assert not target.exists()                                       # never a partial file under the name
    # the leftover is removed by the cache's prune once stale
    for f in target.parent.glob("*.tmp"):
        os.utime(f, (time.time() - 7200, time.time() - 7200))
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
    cache = tmp_path / "c"
    for i in range(4):
        clean.save(cache / f"ddp_{i}.npz")
        os.utime(cache / f"ddp_{i}.npz", (time.time() - 1000 * (4 - i), time.time() - 1000 * (4 - i)))
    (cache / "ddp_9.npz.bad-20260101").write_bytes(b"x")
    (cache / "PhevPowertrain_abc_0000000000.fmu").write_bytes(b"old code")
    size = (cache / "ddp_0.npz").stat().st_size
    res = prune(cache, max_bytes=2 * size + 10, log=lambda m: None)
    left = sorted(f.name for f in cache.iterdir())
    assert left == ["ddp_2.npz", "ddp_3.npz"], left                # least recently used went first
    assert res["removed"] == 4

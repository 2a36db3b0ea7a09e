"""The layers: imports run one way and every module docs/architecture.md names exists, the
library never chooses a matplotlib backend, and a user's own Dask cluster is used, not set up."""
import ast
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "phev_cosim"
#: what each subpackage may import from the package (docs/architecture.md, "Rules")
ALLOWED = {
    "model": set(),
    "dp": {"model"},
    "fmu": {"model"},
    "control": {"model", "dp", "fmu"},
    "validation": {"model", "dp", "fmu", "control"},
    "reports": {"model", "dp", "fmu", "control", "validation"},
    "cli": {"model", "dp", "fmu", "control", "validation", "reports"},
}
#: modules of the package's top level that every layer may use (they import nothing of it)
BOTTOM = {"errors", "io", "sources"}


def _imported_layers(rel: tuple[str, ...], text: str) -> set[str]:
    """The subpackages of phev_cosim that module ``rel`` (path parts inside the package) with
    source ``text`` imports, by relative or absolute imports."""
    out = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = list(rel[:-1])[: len(rel) - node.level] + (node.module.split(".") if node.module else [])
            elif node.module and node.module.startswith("phev_cosim"):
                parts = node.module.split(".")[1:]
            else:
                continue
            out |= set(parts[:1]) if parts else {a.name for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name.split(".")[1] for a in node.names if a.name.startswith("phev_cosim.")}
    return out - BOTTOM


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_imports_run_one_way(layer):
    for f in sorted((PKG / layer).rglob("*.py")):
        bad = _imported_layers(f.relative_to(PKG).parts, f.read_text()) - ALLOWED[layer] - {layer}
        assert not bad, f"{f.relative_to(ROOT)} imports {sorted(bad)}"


def test_the_layer_check_sees_a_wrong_import():
    """What the cross-check export did while it lived in fmu/: import validation."""
    text = "from ..validation.replay import input_command\nfrom .run import FmuRunner\nimport numpy\n"
    assert _imported_layers(("fmu", "crosscheck.py"), text) == {"validation", "fmu"}
    assert _imported_layers(("dp", "x.py"), "import phev_cosim.reports.report\n") == {"reports"}
    assert _imported_layers(("dp", "x.py"), "from phev_cosim import sources\nfrom .. import errors\n") == set()


def test_plotting_leaves_the_backend_alone(tmp_path):
    """A notebook's backend stays what it was after the library draws a figure."""
    script = textwrap.dedent(f'''
        import matplotlib
        matplotlib.use("pdf")
        import pandas as pd
        from phev_cosim.reports.compare import compare_plot
        df = pd.DataFrame({{"cycle": ["udds"] * 2, "variant": ["thesis"] * 2, "soc_points": [41, 81],
                           "depletion_gap_pct": [3.0, 1.0], "cc_fuel_gap_pct": [-2.0, -1.0]}})
        compare_plot(df, {str(tmp_path / "gaps.png")!r})
        print(matplotlib.get_backend())
    ''')
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "pdf" and (tmp_path / "gaps.png").stat().st_size > 1000
    lib = [f for f in PKG.rglob("*.py") if "cli" not in f.parts]
    assert not [f for f in lib if "matplotlib.use(" in f.read_text()]


def _square(x):
    return x * x


def test_a_users_dask_cluster_is_not_set_up(monkeypatch, tmp_path):
    """The set-up of our own workers, replaced by one that leaves a mark (a file: what a worker
    runs is a serialised copy), must not run on a cluster the user started."""
    from distributed import Client, LocalCluster

    from phev_cosim.validation import executors
    mark = tmp_path / "set_up"
    monkeypatch.setattr(executors, "_worker_init", lambda threads: mark.write_text(str(threads)))
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None) as cluster:
        with Client(cluster.scheduler_address) as client:    # the mark works on this cluster
            client.run(executors._worker_init, 7)
        assert mark.read_text() == "7"
        mark.unlink()
        res = sorted(r for _, r, e in executors.run_tasks(_square, [2, 3], "dask", scheduler=cluster.scheduler_address))
    assert res == [4, 9] and not mark.exists()


def test_grouped_tasks_start_on_different_groups_then_help_the_busiest():
    """The order worked out by hand: the first task of each group first, then each worker stays
    with its group, and a worker whose group is done takes the smallest task of the group with
    the most left, and then works in that group."""
    from phev_cosim.validation.executors import _GroupFeed
    tasks = [("a", 9), ("a", 7), ("a", 5), ("a", 3), ("a", 1), ("b", 8), ("b", 6)]
    feed = _GroupFeed(tasks, lambda t: t[0])
    assert feed.first(2) == [("a", 9), ("b", 8)]
    assert feed.after(("b", 8)) == ("b", 6)
    assert feed.after(("b", 6)) == ("a", 1)         # b is done: a's smallest
    assert feed.after(("a", 9)) == ("a", 7)
    assert feed.after(("a", 1)) == ("a", 5)         # the helper now works in a, largest first
    assert feed.after(("a", 7)) == ("a", 3)
    assert feed.after(("a", 5)) is None


def test_grouped_local_run_runs_every_task_once():
    from phev_cosim.validation.executors import run_tasks
    tasks = [1, 2, 3, 4, 5, 6, 7]
    out = [(t, r, e) for t, r, e in run_tasks(_square, tasks, "local", 2, group=lambda t: t % 2)]
    assert sorted(t for t, _, _ in out) == tasks
    assert all(e is None and r == t * t for t, r, e in out)


def _square_or_die(x):
    if x == 3:
        os._exit(7)          # a worker killed under its task (as by the OOM killer)
    time.sleep(0.2)
    return x * x


def test_grouped_local_run_reports_every_task_when_a_worker_dies():
    """A dead worker breaks the pool: every task is still reported once, the ones that could
    not run with an error, none with a wrong result."""
    from phev_cosim.validation.executors import run_tasks
    tasks = [1, 2, 3, 4, 5, 6, 7, 8]
    out = list(run_tasks(_square_or_die, tasks, "local", 2, group=lambda t: t % 2))
    assert sorted(t for t, _, _ in out) == tasks
    assert any(t == 3 and e is not None for t, _, e in out)
    assert all((e is None and r == t * t) or (e is not None and r is None) for t, r, e in out)


def _sleep_for(x):
    time.sleep(x)
    return x


def test_an_interrupted_local_run_leaves_no_pool_thread_running():
    """A Ctrl-C (here the generator closed, the same path) ends the pool's manager thread
    before the run re-raises: Python 3.11's exit hook wakes a live one through a pipe it may be
    closing, which printed "Exception ignored ... Bad file descriptor" after the interrupt's one
    line. The code before left it running in about half of the tries."""
    import threading
    from concurrent.futures.process import _ExecutorManagerThread

    from phev_cosim.validation.executors import run_tasks
    for _ in range(4):
        run = run_tasks(_sleep_for, [0, 60, 60], "local", 2)
        assert next(run)[1] == 0
        run.close()
        left = [t for t in threading.enumerate() if isinstance(t, _ExecutorManagerThread) and t.is_alive()]
        for t in left:
            t.join(10)
        assert left == []


def _tree_modules(doc: str) -> list[Path]:
    """The files of the layout block of docs/architecture.md, each with the folder it is listed
    under (the name column: what comes before the description, folders end in ``/``)."""
    block = doc[doc.index("```\nphev_cosim/") + 4:]
    block = block[:block.index("```")]
    stack: list[tuple[int, Path]] = []
    out = []
    for line in block.splitlines():
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        names = re.split(r"\s{2,}", line.strip())[0]
        while stack and stack[-1][0] >= indent:
            stack.pop()
        parent = stack[-1][1] if stack else ROOT
        first = names.split()[0]
        if first.endswith("/"):
            stack.append((indent, parent / first.rstrip("/")))
            continue
        out += [parent / n for n in re.findall(r"[\w]+\.py\b", names)]
    return out


def test_every_module_the_architecture_page_names_exists():
    doc = (ROOT / "docs" / "architecture.md").read_text()
    listed = _tree_modules(doc)
    assert len(listed) > 30
    missing = [str(p.relative_to(ROOT)) for p in listed if not p.is_file()]
    assert not missing, f"docs/architecture.md lists modules that do not exist: {missing}"
    # and every module named anywhere on the page (the diagram too) exists somewhere
    have = {p.name for d in ("phev_cosim", "ddp", "fmu_src", "tests") for p in (ROOT / d).rglob("*.py")}
    assert not sorted(set(re.findall(r"\b\w+\.py\b", doc)) - have)


def test_the_page_check_sees_a_deleted_module():
    doc = "```\nphev_cosim/\n  reports/\n    report.py, bench_variants.py\n```\n"
    assert [p.relative_to(ROOT).as_posix() for p in _tree_modules(doc)] == [
        "phev_cosim/reports/report.py", "phev_cosim/reports/bench_variants.py"]

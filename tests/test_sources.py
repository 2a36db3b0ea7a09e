"""Cache identity by content: an edit to a report keeps every cache key, an edit to the code a
result depends on changes it. Edits are made on a copy of the source tree, never on the real one."""
import shutil
from pathlib import Path

import pytest

from phev_cosim import MeshSpec, load_cycle, load_params, sources
from phev_cosim.dp.variants import RECOMMENDED, THESIS
from phev_cosim.validation import validate
from phev_cosim.validation.validate import ValidationConfig, cache_key, replay_key

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """A copy of the parts of the checkout that the hashes read."""
    dst = tmp_path_factory.mktemp("src")
    for d in ("phev_cosim", "ddp", "fmu_src"):
        shutil.copytree(ROOT / d, dst / d, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return dst


def _edited(tree: Path, tmp_path: Path, rel: str) -> Path:
    """A fresh copy of ``tree`` with one line appended to the file ``rel``."""
    dst = tmp_path / "edited"
    shutil.copytree(tree, dst)
    f = dst / rel
    f.write_text(f.read_text() + "\n# an edit\n")
    return dst


def _hashes(root: Path) -> tuple[str, str]:
    return sources.solution_source_hash(root), sources.replay_source_hash(root)


def test_a_copy_hashes_as_the_original(tree):
    assert _hashes(tree) == _hashes(ROOT) == (sources.solution_source_hash(), sources.replay_source_hash())
    names = {f.relative_to(tree).as_posix() for f in sources.source_files(sources.SOLUTION_SOURCES, tree)}
    assert {"phev_cosim/model/powertrain.py", "phev_cosim/dp/problem.py", "ddp/solver.py"} <= names
    assert not any(n.startswith(("phev_cosim/reports", "phev_cosim/cli", "phev_cosim/validation")) for n in names)


@pytest.mark.parametrize("rel, solution_changes, replay_changes", [
    ("phev_cosim/reports/report.py", False, False),
    ("phev_cosim/cli/commands.py", False, False),
    ("phev_cosim/validation/sweep.py", False, False),
    ("phev_cosim/model/powertrain.py", True, True),
    ("phev_cosim/model/data/thesis_prius_phev.json", True, True),
    ("ddp/solver.py", True, False),
    ("phev_cosim/dp/problem.py", True, False),
    ("phev_cosim/validation/replay.py", False, True),
    ("phev_cosim/fmu/simulator.py", False, True),
    ("fmu_src/phev_powertrain.py", False, True),
])
def test_which_edits_change_which_hash(tree, tmp_path, rel, solution_changes, replay_changes):
    sol0, rep0 = _hashes(tree)
    sol1, rep1 = _hashes(_edited(tree, tmp_path, rel))
    assert (sol1 != sol0, rep1 != rep0) == (solution_changes, replay_changes)


def test_the_cache_keys_follow_the_hashes(tree, tmp_path, monkeypatch):
    """The solution's and the replay's keys: the same after a report edit, new after a model edit."""
    p = load_params()
    prob = RECOMMENDED.problem(p, load_cycle("udds").window(0, 20), MeshSpec(n_s=41, n_T=3))
    cfg = ValidationConfig(variants=(THESIS,))
    keys0 = cache_key(prob), replay_key(cfg, Path("ddp_x.npz"), p.sha256, 0.8, 0.1)
    for rel, same in (("phev_cosim/reports/compare.py", True), ("phev_cosim/model/battery.py", False)):
        root = _edited(tree, tmp_path / rel.replace("/", "_"), rel)
        monkeypatch.setattr("phev_cosim.dp.problem.solution_source_hash", lambda r=root: sources.solution_source_hash(r))
        monkeypatch.setattr(validate, "replay_source_hash", lambda r=root: sources.replay_source_hash(r))
        keys = cache_key(prob), replay_key(cfg, Path("ddp_x.npz"), p.sha256, 0.8, 0.1)
        assert (keys == keys0) is same
        assert (keys[0] == keys0[0]) is same and (keys[1] == keys0[1]) is same

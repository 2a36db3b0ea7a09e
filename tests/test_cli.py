"""The command line refuses bad input before any work: exit 2, one line naming the option, file
or key, the value and what is allowed; no traceback; nothing written. Help texts cite no working
papers, and the README's command list matches --help."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from phev_cosim.cli import main
from phev_cosim.cli.commands import build_parser

ROOT = Path(__file__).resolve().parents[1]


def run(args, tmp_path):
    """The CLI in a subprocess: exit code, stdout, stderr."""
    p = subprocess.run([sys.executable, "-m", "phev_cosim", *args], capture_output=True, text=True, cwd=tmp_path,
                       timeout=300)
    return p.returncode, p.stdout, p.stderr


def refused(args, tmp_path, *words):
    code, out, err = run(args, tmp_path)
    assert code == 2, (args, code, err)
    assert "Traceback" not in err and "Traceback" not in out, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    msg = lines[-1]
    for w in words:
        assert w in msg, (w, msg)
    assert not (tmp_path / "out").exists(), "a refused command wrote its output"
    return msg


@pytest.fixture()
def csvs(tmp_path):
    kmh = tmp_path / "kmh.csv"
    kmh.write_text("time_s,speed_kmh\n0,0\n1,3.6\n2,7.2\n3,7.2\n")
    bare = tmp_path / "bare.csv"
    bare.write_text("0,0\n1,1\n2,2\n3,2\n")
    return kmh, bare


@pytest.mark.parametrize("args, words", [
    (["validate", "--soc-points", "0"], ["--soc-points", "'0'", "at least 22"]),
    (["validate", "--soc-points", "621:200:221"], ["--soc-points", "not empty"]),
    (["validate", "--soc-points", "221:0:621"], ["--soc-points", "positive step"]),
    (["solve", "--soc-points", "10"], ["--soc-points", "at least 22"]),
    (["validate", "--h", "0"], ["--h", "[1e-06, 10] s"]),
    (["validate", "--h", "1e-9"], ["--h", "'1e-9'", "[1e-06, 10] s"]),        # the FMU's own range
    (["fmu-convergence", "--h", "20"], ["--h", "[1e-06, 10] s"]),
    (["validate", "--h", "nan"], ["--h"]),
    (["validate", "--tolerance", "-1"], ["--tolerance", ">= 0"]),
    (["validate", "--workers", "0"], ["--workers", "at least 1"]),
    (["validate", "--omega-points", "5"], ["--omega-points", "at least 9"]),
    (["validate", "--variant", "best"], ["--variant", "thesis", "recommended"]),
    (["solve", "--memory-budget", "lots"], ["--memory-budget", "16MB"]),
    (["bench", "--reps", "0"], ["--reps", "at least 1"]),
])
def test_option_values_are_checked_at_parse_time(tmp_path, args, words):
    refused(args + ["--out", str(tmp_path / "out")], tmp_path, *words)


@pytest.mark.parametrize("cmd", [["validate", "--cache-dir"], ["solve", "--trajectory"], ["export-crosscheck", "--cache-dir"]])
def test_soc0_is_checked_against_the_vehicle(tmp_path, cmd):
    msg = refused(cmd + [str(tmp_path / "out"), "--soc0", "1.5", "--out", str(tmp_path / "out")],
                  tmp_path, "--soc0 1.5", "SOC limits", "[0.3, 0.8]")
    assert "status 4" not in msg and "BrokenProcessPool" not in msg


def test_cycle_unit_only_where_the_file_does_not_say(tmp_path, csvs):
    kmh, bare = csvs
    refused(["cycles", "--cycle", "udds", "--cycle-unit", "kmh"], tmp_path, "udds", "--cycle-unit")
    refused(["cycles", "--cycle", str(kmh), "--cycle-unit", "mph"], tmp_path, "kmh.csv", "line 1", "kmh", "mph")
    refused(["cycles", "--cycle", str(bare)], tmp_path, "bare.csv", "line 1", "--cycle-unit")
    code, out, _ = run(["cycles", "--cycle", str(bare), "--cycle-unit", "mps"], tmp_path)
    assert code == 0 and "4 samples" in out
    code, out, _ = run(["cycles", "--cycle", str(kmh)], tmp_path)      # the header's unit
    assert code == 0 and "0.005 km" in out


def test_sweep_checks_cycles_and_overrides_before_starting(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[sweep]\ncycles = ["nowhere"]\nsoc_points = [41]\n')
    refused(["sweep", str(f), "--out", str(tmp_path / "out"), "--cache-dir", str(tmp_path / "out")], tmp_path,
            "s.toml", "sweep.cycles", "nowhere")
    f.write_text('[sweep]\ncycles = ["udds"]\nsoc_points = [41]\n[[overrides]]\nname = "x"\n"vehicle.mass" = 2000.0\n')
    refused(["sweep", str(f), "--out", str(tmp_path / "out"), "--cache-dir", str(tmp_path / "out")], tmp_path,
            "s.toml", "overrides[0]", "vehicle.mass")


def test_infeasible_solve_says_no_feasible_path_and_why(tmp_path):
    """A launch at 9 m/s^2 is beyond M/G2 (torque and power): no input is feasible at that step;
    the output must say so instead of printing the 1e6 penalty as fuel."""
    cyc = tmp_path / "hard.csv"
    cyc.write_text("time_s,speed_mps\n" + "\n".join(f"{t},{v}" for t, v in
                                                    enumerate([0, 0, 9, 12, 12, 10, 5, 0, 0])) + "\n")
    code, out, err = run(["solve", "--cycle", str(cyc), "--soc-points", "41", "--variant", "thesis",
                          "--out", str(tmp_path / "sol.npz"), "--no-progress"], tmp_path)
    assert code == 0, err
    info = json.loads(out)
    for p in info["predictions"]:
        assert p["feasible"] is False and p["fuel_gal"] is None and p["mpg"] is None
        assert any(r.startswith("mg2_torque: at t = 1") for r in p["no_feasible_path"]), p["no_feasible_path"]
    assert "1000000" not in out


def test_a_bug_is_not_a_usage_error(monkeypatch, tmp_path):
    """Only the project's own input errors map to exit 2; anything else keeps its traceback."""
    import phev_cosim.cli.commands as m

    def broken(a):
        raise ValueError("an internal bug")
    monkeypatch.setattr(m, "cmd_cycles", broken)
    with pytest.raises(ValueError, match="internal bug"):
        main(["cycles"])


def _rmtree_stopped_by_ctrl_c(tree: Path) -> None:
    """``shutil.rmtree(tree)`` with a Ctrl-C (a ``KeyboardInterrupt``) delivered where Python
    3.11's rmtree has closed a sub-folder but not yet noted it closed: its ``finally`` then
    closes the folder again, and ``OSError: [Errno 9]`` replaces the interrupt. Where the
    running Python's rmtree has no such line, the same clean-up fault is made by hand."""
    import inspect
    import os
    import shutil
    src, first = inspect.getsourcelines(shutil._rmtree_safe_fd)
    at = [first + i for i, ln in enumerate(src) if ln.strip() == "dirfd_closed = True" and "os.close" in src[i - 1]]
    if not at:
        fd = os.open(tree, os.O_RDONLY)
        try:
            os.close(fd)
            raise KeyboardInterrupt
        finally:
            os.close(fd)                                   # closed twice: EBADF
    fired = []

    def trace(frame, event, arg):
        if frame.f_code is shutil._rmtree_safe_fd.__code__:
            if event == "line" and frame.f_lineno in at and not fired:
                fired.append(1)
                raise KeyboardInterrupt
            return trace
        return None
    sys.settrace(trace)
    try:
        shutil.rmtree(tree)
    finally:
        sys.settrace(None)


def test_ctrl_c_inside_a_clean_up_exits_130_with_one_line(monkeypatch, tmp_path, capsys):
    """A Ctrl-C that stops clean-up code (a temporary folder's rmtree) in a way that makes the
    clean-up fail: still exit 130 and the one line, not the clean-up's traceback."""
    import errno

    import phev_cosim.cli.commands as m
    (tmp_path / "t" / "sub").mkdir(parents=True)
    (tmp_path / "t" / "sub" / "f").write_text("x")
    with pytest.raises(OSError) as e:                    # the fault as it reaches the command line
        _rmtree_stopped_by_ctrl_c(tmp_path / "t")
    assert e.value.errno == errno.EBADF and isinstance(e.value.__context__, KeyboardInterrupt)
    (tmp_path / "u" / "sub").mkdir(parents=True)
    monkeypatch.setattr(m, "cmd_cycles", lambda a: _rmtree_stopped_by_ctrl_c(tmp_path / "u"))
    capsys.readouterr()
    assert main(["cycles"]) == 130
    assert capsys.readouterr().err.splitlines() == [
        "interrupted: nothing was left half-written under a final name (a new run resumes from the cache)"]

    def bad_fd(a):                                       # the same error with no Ctrl-C is a bug
        raise OSError(errno.EBADF, "Bad file descriptor")
    monkeypatch.setattr(m, "cmd_cycles", bad_fd)
    with pytest.raises(OSError):
        main(["cycles"])


def _subcommands():
    ap = build_parser()
    sub = next(a for a in ap._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices


def test_help_cites_no_working_papers():
    for name, p in _subcommands().items():
        text = p.format_help()
        assert not re.search(r"SPEC|[Ii]ssue \d|shared/", text), name


def test_readme_commands_match_help():
    """Every command line in the README's code blocks names a real command and real options."""
    readme = (ROOT / "README.md").read_text()
    cmds = _subcommands()
    seen = set()
    inside, lines = False, []
    for line in readme.splitlines():
        if line.startswith("```"):
            inside = not inside
        elif inside:
            lines.append(line)
    for line in lines:
        m = re.search(r"python -m phev_cosim (\S+)(.*)", line)
        if not m:
            continue
        name, rest = m.group(1), m.group(2)
        assert name in cmds, f"README uses an unknown command: {line}"
        seen.add(name)
        known = {o for a in cmds[name]._actions for o in a.option_strings}
        for o in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", rest.split("#")[0]):
            assert o in known, f"README uses {o}, which `{name} --help` does not list: {line}"
    assert {"validate", "solve", "cycles", "bench", "build-fmu"} <= seen


@pytest.fixture()
def short_csv(tmp_path):
    cyc = tmp_path / "short.csv"
    rows = ["time_s,speed_mps"] + [f"{t},{min(t, 40) * 0.3 if t < 80 else max(0.0, 12 - (t - 80) * 0.3)}"
                                   for t in range(121)]
    cyc.write_text("\n".join(rows) + "\n")
    return cyc


@pytest.mark.parametrize("args, words", [
    (["--h", "2e-6"], ["h = 2e-06 s", "200,000", "expected h >= 5e-06 s"]),     # the FMU's work bound
    (["--h", "6"], ["h = 12 s (twice --h, for --h-check)", "[1e-06, 10] s"]),
])
def test_h_the_fmu_would_refuse_is_refused_before_any_work(tmp_path, short_csv, args, words):
    cache = tmp_path / "cache"
    refused(["validate", "--cycle", str(short_csv), "--soc-points", "41", "--cache-dir", str(cache),
             "--out", str(tmp_path / "out"), *args], tmp_path, *words)
    assert not cache.exists()                                          # nothing built, nothing solved


def test_binary_params_file_is_refused_in_one_line(tmp_path):
    f = tmp_path / "car.json"
    f.write_bytes(bytes(range(256)) * 4)
    refused(["validate", "--params", str(f), "--out", str(tmp_path / "out")], tmp_path, "car.json",
            "not a text file", "JSON")


@pytest.fixture()
def mount(tmp_path):
    """A tmpfs of the given options at a fresh folder (root can mount one); unmounted after."""
    mounted = []

    def make(name, opts):
        d = tmp_path / name
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(d)], capture_output=True, text=True)
        assert r.returncode == 0, f"cannot mount a file system for this test: {r.stderr}"
        mounted.append(d)
        return d
    yield make
    for d in mounted:
        subprocess.run(["umount", str(d)], check=True)


@pytest.mark.parametrize("which", ["--out", "--cache-dir"])
def test_read_only_out_or_cache_is_refused_before_any_work(tmp_path, short_csv, mount, which):
    ro = mount("ro", "size=1m,ro")
    places = {"--out": str(tmp_path / "out"), "--cache-dir": str(tmp_path / "cache"), which: str(ro / "x")}
    code, out, err = run(["validate", "--cycle", str(short_csv), "--soc-points", "41", "--no-progress",
                          *[w for k, v in places.items() for w in (k, v)]], tmp_path)
    assert code == 2 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith(f"error: {which} {ro / 'x'}: cannot write there"), err
    assert "Read-only file system" in err
    assert not list(tmp_path.rglob("*.fmu")) and not list(tmp_path.rglob("*.npz"))   # no work was done


def test_full_disk_names_the_file_in_one_line(tmp_path, short_csv, mount):
    full = mount("full", "size=8k")
    code, out, err = run(["solve", "--cycle", str(short_csv), "--soc-points", "221", "--variant", "thesis",
                          "--no-progress", "--out", str(full / "sol.npz")], tmp_path)
    assert code == 2 and "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert lines[-1] == f"error: cannot write {full / 'sol.npz'}: No space left on device; nothing was left " \
                        f"half-written under a final name", lines
    assert not list(full.iterdir())                                    # no partial file, no temporary


@pytest.mark.parametrize("delay", [0.0, 0.08, 0.15, 0.25])
def test_ctrl_c_exits_130_with_one_line(tmp_path, delay):
    """SIGINT to the command's process group (what a terminal's Ctrl-C does) as its two workers
    start or solve: exit 130, one line on stderr, no traceback or fatal error from the parent or
    the workers (a worker interrupted while its interpreter started printed both, 6 of 24 tries
    at delays of 0-0.7 s after the FMU was built)."""
    import os
    import signal
    import time
    cache = tmp_path / "cache"
    p = subprocess.Popen([sys.executable, "-m", "phev_cosim", "validate", "--cycle", "udds", "--soc-points", "221,241",
                          "--variant", "thesis", "--no-progress", "--cache-dir", str(cache), "--out",
                          str(tmp_path / "out")], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True,
                         # a terminal's default: a shell that runs its background jobs without job
                         # control starts them with SIGINT ignored, which a child inherits
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    while p.poll() is None and not list(cache.glob("PhevPowertrain_*.fmu")):   # the FMU first, then the solves
        time.sleep(0.01)
    time.sleep(delay)
    os.killpg(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, (p.returncode, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "Fatal" not in err, err
    assert [ln for ln in err.splitlines() if ln.strip()] == [
        "interrupted: nothing was left half-written under a final name (a new run resumes from the cache)"], err
    assert not (tmp_path / "out").exists()

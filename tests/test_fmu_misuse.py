"""The FMU under FMI calls that FMI 2.0 forbids: each in a child process driven by FMPy's low-level
API, so that a crash of the host fails the test, not the suite. The FMU must refuse (doStep:
discard) or ignore (a value access pythonfmu's C layer cannot fail without crashing later), log
an error naming what was wrong, and keep the host alive and the FMU usable.

A saved state it cannot restore (random bytes, a truncated serialization, a state without the
simulator as from an older build, a value of the wrong type) is refused a dozen times in a row:
pythonfmu's C layer releases its references to the slave on every Python exception, so it was
the third or fourth such call that segfaulted. After a refused state, doStep is refused until a
valid state is set (what fmi2Error means in FMI 2.0)."""
import subprocess
import sys
import textwrap

import pytest

PROBE = textwrap.dedent('''
    import sys
    from fmpy import read_model_description, extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    path, what = sys.argv[1], sys.argv[2]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="probe")
    f.instantiate(loggingOn=True)

    def status(fn):
        try:
            fn()
            return "ok"
        except FMICallException as e:
            return f"status {e.status}"

    then_t, then_step = 0.0, 1.0

    def init():
        f.setupExperiment(startTime=0)
        f.enterInitializationMode()
        f.exitInitializationMode()
    if what == "bad_vr":
        init()
        for _ in range(10):          # pythonfmu's own layer crashed the host on about the 5th
            values = f.getReal([99999])
            f.setReal([99999], [1.0])
            f.getInteger([vr["soc"]])  # a Real asked for as an Integer
        print("values", values)
    elif what == "step_before_init":
        print(status(lambda: f.doStep(0.0, 1.0)))
    elif what == "fixed_after_init":
        init()
        f.setReal([vr["soc0"]], [0.5])
        print("soc0", f.getReal([vr["soc0"]])[0], "soc", f.getReal([vr["soc"]])[0])
    elif what == "wrong_time":
        init()
        print(status(lambda: f.doStep(5.0, 1.0)))
    elif what == "huge_step":
        init()
        print(status(lambda: f.doStep(0.0, 1e6)))
    elif what == "after_terminate":
        init()
        f.terminate()
        print(status(lambda: f.doStep(0.0, 1.0)))
    elif what == "nan_time":
        init()
        print(status(lambda: f.doStep(float("nan"), 1.0)))
    elif what == "long_work":           # 3600 s at h = 1e-6 s: 3.6e9 internal steps, days of work
        f.setupExperiment(startTime=0)
        f.enterInitializationMode()
        f.setReal([vr["h"]], [1e-6])
        f.exitInitializationMode()
        print(status(lambda: f.doStep(0.0, 3600.0)))
        then_step = 0.01                 # 1e4 internal steps: accepted
    elif what == "reinit":              # a second initialization while stepping
        init()
        f.setReal([vr["v"]], [5.0])
        assert status(lambda: f.doStep(0.0, 1.0)) == "ok"
        d1 = f.getReal([vr["distance"]])[0]
        f.setupExperiment(startTime=7.0)
        f.enterInitializationMode()
        f.setReal([vr["soc0"]], [0.3])
        f.exitInitializationMode()
        print("kept", d1 == f.getReal([vr["distance"]])[0] == 5.0, f.getReal([vr["soc0"]])[0])
        then_t = 1.0                     # the FMU's own time goes on
    elif what in ("garbage_state", "truncated_state", "state_without_simulator", "foreign_state"):
        import json
        init()
        f.setReal([vr["v"]], [5.0])
        f.doStep(0.0, 1.0)
        good = f.getFMUstate()
        blob = bytes(f.serializeFMUstate(good))
        d = json.loads(blob)
        sim = d["_simulator"]
        bad = {"garbage_state": bytes(range(256)) * 3, "truncated_state": blob[: len(blob) // 2],
               "state_without_simulator": json.dumps({k: v for k, v in d.items() if k != "_simulator"}).encode(),
               "foreign_state": json.dumps({**d, "_simulator": {**sim, "state": {**sim["state"], "soc": "high"}}}).encode(),
               }[what]
        for _ in range(12):                # pythonfmu's own layer crashed the host on the 3rd or 4th
            st = f.deSerializeFMUstate(bad)
            f.setFMUstate(st)
            f.freeFMUstate(st)
        print("after", status(lambda: f.doStep(1.0, 1.0)))   # refused: the FMU is not where asked
        f.setFMUstate(good)                # a valid state clears it
        f.freeFMUstate(good)
        then_t = 1.0
    if what != "step_before_init":
        f.setReal([vr["v"]], [5.0])
        print("then", status(lambda: f.doStep(then_t, then_step)) if what not in ("after_terminate",) else "terminated")
    print("alive")
''')


@pytest.mark.parametrize("what, expect, log", [
    ("bad_vr", "values [nan]", "value reference 99999 is not a Real variable"),
    ("step_before_init", "status 2", "called before initialization"),
    ("fixed_after_init", "soc0 0.8 soc 0.8", "soc0 is a fixed parameter"),
    ("wrong_time", "status 2", "currentCommunicationPoint 5.0 s is not the FMU's time 0.0 s"),
    ("huge_step", "status 2", "step size 1000000.0 s exceeds the maximum 3600 s"),
    ("after_terminate", "status 2", "called after terminate"),
    ("nan_time", "status 2", "currentCommunicationPoint nan s is not the FMU's time 0.0 s"),
    ("long_work", "status 2", "more than the 200,000 allowed per communication step"),
    ("reinit", "kept True 0.8", "enterInitializationMode refused: called while stepping"),
    ("garbage_state", "after status 2", "setFMUstate refused: the serialized state could not be read"),
    ("truncated_state", "after status 2", "setFMUstate refused: the serialized state could not be read"),
    ("state_without_simulator", "after status 2", "not a state of this build of the FMU (no _simulator)"),
    ("foreign_state", "after status 2", "setFMUstate refused: soc = 'high': expected a number"),
])
def test_misuse_is_refused_and_the_host_survives(fmu_path, tmp_path, what, expect, log):
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    p = subprocess.run([sys.executable, str(probe), str(fmu_path), what], capture_output=True, text=True,
                       timeout=120)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out                  # no crash, no abort
    assert "alive" in out and expect in out, out
    assert log in out, out                         # the FMU's logged reason reaches the host
    if what not in ("step_before_init", "after_terminate"):
        assert "then ok" in out, out               # and the FMU goes on working


RUNNERS = textwrap.dedent('''
    import gc, sys
    from phev_cosim.fmu.run import FmuRunner
    a = FmuRunner(sys.argv[1], {"soc0": 0.6})
    b = FmuRunner(sys.argv[1], {"soc0": 0.6})
    b.close()
    del b
    gc.collect()
    ok = a.step(1.0, 10.0, 0.0, False, 0.0, grade=2.0)   # refused: the FMU logs why
    print("refused" if not ok else "stepped", [m for _, _, m in a.messages if "road grade 2 rad" in m])
    a.close()
''')


def test_a_runners_messages_outlive_another_runner(fmu_path, tmp_path):
    """Two runners in one host, the second closed first: the first one's messages still reach
    its own list, and the host survives. (Through FMPy's process-wide logger proxy the message
    went to the freed logger of the closed runner: a segmentation fault.)"""
    probe = tmp_path / "runners.py"
    probe.write_text(RUNNERS)
    p = subprocess.run([sys.executable, str(probe), str(fmu_path)], capture_output=True, text=True, timeout=120)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    assert "refused" in out and "road grade 2 rad at t = 0 s" in out, out


EXIT = textwrap.dedent('''
    import atexit, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path = sys.argv[1]
    md = read_model_description(path)
    before = atexit._ncallbacks()
    for k in range(3):                 # three instances, each from its own copy of the binary
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"i{k}")
        f.instantiate()
        f.setupExperiment(startTime=0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.doStep(0.0, 1.0)
        f.terminate()
        f.freeInstance()
    from phev_cosim.fmu.exit_guard import loaded_fmu_libraries, release_pythonfmu_state
    n = len(loaded_fmu_libraries())
    print("registered", atexit._ncallbacks() > before, "mapped", n >= 1, "released all", release_pythonfmu_state() == n)
''')


def test_the_fmu_guards_its_hosts_exit(fmu_path, tmp_path):
    """pythonfmu's C layer resets its Python state once more at exit, in freed memory (a heap
    corruption that aborted a host after its work in 2 of 3 runs of tests/test_grade.py): the
    slave itself registers, in a host that knows nothing of this package, the early reset at
    interpreter exit, and the reset reaches every copy of the binary the host still has mapped."""
    probe = tmp_path / "exit.py"
    probe.write_text(EXIT)
    p = subprocess.run([sys.executable, str(probe), str(fmu_path)], capture_output=True, text=True, timeout=120)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    assert "registered True mapped True released all True" in out, out

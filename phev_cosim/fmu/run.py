"""Drive the FMU with FMPy as the master (FMU2Slave, a step loop): the replay's tool.

:class:`FmuRunner` instantiates the FMU once and can be reset; :func:`run_schedule` applies a
given input sequence (open loop) and returns every output per communication step.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError

INPUTS = ("v", "a", "engine_on", "T_e_cmd")


class FmuError(InputError):
    """The FMU refused what it was given; the message is the FMU's own."""


@dataclass
class FmuRunner:
    """One FMU instance driven step by step (FMPy ``FMU2Slave``).

    Parameters
    ----------
    path : the .fmu file
    start_values : parameters such as ``soc0``, ``h``, ``engine_on0``, ``omega_ce0``
    logging : route the FMU's log messages to :attr:`messages`
    """

    path: str | Path
    start_values: dict = field(default_factory=dict)
    logging: bool = True
    messages: list = field(default_factory=list)

    def __post_init__(self) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        from ..io import temp_folder
        from .exit_guard import install as install_exit_guard

        self.md = read_model_description(str(self.path))
        # into a folder named after this process, removed on close or, after a kill, by the next run
        self._unzip = extract(str(self.path), unzipdir=temp_folder("fmpy"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self._out_real = [self.vr[n] for n in self.outputs if self.types[n] == "Real"]
        self._out_real_names = [n for n in self.outputs if self.types[n] == "Real"]

        def _log(env, instance, status, category, message):
            self.messages.append((int(status), (category or b"").decode(), (message or b"").decode()))

        # our own logger keeps the FMU's messages for the caller instead of printing them. It is
        # registered directly, not through FMPy's logger proxy: that proxy keeps one logger for
        # the whole process, the last one registered, so after another runner was closed and its
        # logger freed, a message of this FMU called freed memory and crashed the host (pythonfmu
        # passes each message whole, so there is nothing for the proxy to format)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzip,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="phev")
        self.fmu.instantiate(loggingOn=self.logging, callbacks=cb)
        install_exit_guard()           # the FMU's slave does too; this host also runs other FMUs' binaries
        self.t = 0.0
        self._init()

    def _set(self, name: str, value) -> None:
        vr, ty = [self.vr[name]], self.types[name]
        if ty == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif ty == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        elif ty == "Integer":
            self.fmu.setInteger(vr, [int(value)])
        elif ty == "String":
            self.fmu.setString(vr, [str(value)])
        else:
            raise ValueError(f"FMU variable {name}: unsupported type {ty}")

    def _init(self, start_time: float = 0.0) -> None:
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        for k, v in self.start_values.items():
            if k not in self.vr:
                raise FmuError(f"FMU {self.md.modelName} has no variable {k!r}")
            self._set(k, v)
        seen = len(self.messages)
        self.fmu.exitInitializationMode()
        refused = [m for s, _, m in self.messages[seen:] if s >= 3]
        if refused:
            raise FmuError(f"the FMU refused its start values: {'; '.join(refused)}")
        self.t = start_time

    def reset(self, start_values: dict | None = None) -> None:
        if start_values is not None:
            self.start_values = dict(start_values)
        self.fmu.reset()
        self._init()

    def step(self, dt: float, v: float, a: float, engine_on: bool, T_e_cmd: float,
             omega_ce_cmd: float | None = None, grade: float | None = None) -> bool:
        """One communication step; returns False when the FMU refused it (discard or error).
        ``omega_ce_cmd`` is set only when given (an FMU run with ``speed_control = command``),
        ``grade`` (the road's angle, rad) likewise (a drive with a road grade)."""
        for name, val in zip(INPUTS, (v, a, engine_on, T_e_cmd)):
            self._set(name, val)
        if omega_ce_cmd is not None:
            self._set("omega_ce_cmd", omega_ce_cmd)
        if grade is not None:
            if "grade" not in self.vr:
                raise FmuError(f"FMU {self.md.modelName} has no input 'grade' (built before road grades); "
                               f"rebuild it with build-fmu")
            self._set("grade", grade)
        from fmpy.fmi1 import FMICallException
        try:
            self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=dt)
        except FMICallException:
            return False
        self.t += dt
        return True

    def get(self) -> dict:
        vals = dict(zip(self._out_real_names, self.fmu.getReal(self._out_real)))
        vals["engine_state"] = self.fmu.getInteger([self.vr["engine_state"]])[0]
        vals["feasible"] = bool(self.fmu.getBoolean([self.vr["feasible"]])[0])
        return vals

    def get_state(self):
        """Save the FMU's whole state (FMI ``getFMUstate``) with the master's time."""
        return self.t, self.fmu.getFMUstate()

    def set_state(self, saved) -> None:
        self.t, state = saved
        self.fmu.setFMUstate(state)

    def serialize_state(self) -> bytes:
        """The FMU's state as bytes (FMI ``serializeFMUstate``), to restore in another instance."""
        st = self.fmu.getFMUstate()
        try:
            return bytes(self.fmu.serializeFMUstate(st))
        finally:
            self.fmu.freeFMUstate(st)

    def restore_serialized(self, data: bytes, t: float) -> None:
        st = self.fmu.deSerializeFMUstate(data)
        self.fmu.setFMUstate(st)
        self.fmu.freeFMUstate(st)
        self.t = t

    def close(self) -> None:
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self) -> FmuRunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_schedule(runner: FmuRunner, speed: np.ndarray, accel: np.ndarray, engine_on: np.ndarray,
                 torque: np.ndarray, dt: float = 1.0, omega_cmd: np.ndarray | None = None,
                 grade: np.ndarray | None = None) -> pd.DataFrame:
    """Open loop: apply input ``k`` over ``[k dt, (k+1) dt]``; row 0 is the initial state.
    ``omega_cmd``: the engine-speed commands of an FMU run with ``speed_control = command``;
    ``grade``: the road's angle per step (rad), for a drive with a grade."""
    rows = [{"t_s": runner.t, **runner.get()}]
    for k in range(len(engine_on)):
        if not runner.step(dt, speed[k], accel[k], engine_on[k], torque[k],
                           None if omega_cmd is None else omega_cmd[k], None if grade is None else float(grade[k])):
            msgs = "; ".join(m for _, _, m in runner.messages[-3:])
            raise RuntimeError(f"the FMU refused the step at t = {runner.t:g} s: {msgs}")
        rows.append({"t_s": runner.t, **runner.get()})
    return pd.DataFrame(rows)

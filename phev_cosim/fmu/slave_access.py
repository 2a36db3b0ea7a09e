"""Variable access for the pythonfmu slaves that never raises into pythonfmu's C layer.

An exception there drops references the C layer keeps using (docs/fmu.md, "What pythonfmu's C
layer does"), so a host's wrong value reference, a write to an output or to a fixed parameter
after initialization is refused with a logged error and a neutral value, never raised. The plant
slave and the policy slave both inherit it: ``class Slave(GuardedAccess, Fmi2Slave)``. A slave
provides ``_refuse(text)``, ``_fixed`` (value references of fixed parameters) and ``_phase``, and
may override :meth:`GuardedAccess._after_set`.
"""
from __future__ import annotations

from pythonfmu import Boolean, Fmi2Causality, Integer, Real, String

#: what a refused read returns, by variable kind
NEUTRAL = {Real: float("nan"), Integer: 0, Boolean: False, String: ""}


def kind_cast(kind, value):
    """``value`` as the Python type of FMI variable kind ``kind``."""
    if kind is Real:
        return float(value)
    if kind is Integer:
        return int(value)
    if kind is Boolean:
        return bool(value)
    return str(value)


#: why a doStep is refused in each phase but "stepping"
_NOT_STEPPING = {"instantiated": "before initialization", "initialization": "before exitInitializationMode",
                 "terminated": "after terminate",
                 "failed": "after a failed initialization or step (see the error logged then)"}


class GuardedAccess:
    """get/set of every FMI variable kind, each refusal logged through ``self._refuse``; and the
    refusal of a doStep outside the stepping phase."""

    def _refused_step(self, current_time) -> bool:
        """True, with the refusal logged, when doStep is called outside the stepping phase."""
        if self._phase == "stepping":
            return False
        why = _NOT_STEPPING.get(self._phase, self._phase)
        self._refuse(f"doStep at t = {current_time:g} s refused: called {why}")
        return True

    def _after_set(self, vr: int) -> None:
        """Called after an accepted write to value reference ``vr`` (nothing by default)."""

    def _get(self, kind, vrs):
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._refuse(f"get{kind.__name__}: value reference {vr} is not a {kind.__name__} variable "
                             f"of this FMU; returned {NEUTRAL[kind]!r}")
                out.append(NEUTRAL[kind])
                continue
            try:
                out.append(kind_cast(kind, var.getter()))
            except Exception as e:  # noqa: BLE001 - reported to the host, never raised into the C layer
                self._refuse(f"get{kind.__name__}: {var.name} could not be computed ({type(e).__name__}: {e}); "
                             f"returned {NEUTRAL[kind]!r}")
                out.append(NEUTRAL[kind])
        return out

    def _set(self, kind, vrs, values):
        for vr, value in zip(vrs, values):
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._refuse(f"set{kind.__name__}: value reference {vr} is not a {kind.__name__} variable of this FMU; "
                             f"ignored")
            elif var.setter is None or var.causality == Fmi2Causality.output:
                self._refuse(f"set{kind.__name__}: {var.name} is an output and cannot be set; ignored")
            elif vr in self._fixed and self._phase not in ("instantiated", "initialization"):
                self._refuse(f"set{kind.__name__}: {var.name} is a fixed parameter and cannot change after "
                             f"initialization; ignored (value {value!r})")
            else:
                var.setter(value)
                self._after_set(vr)

    def get_real(self, vrs):
        return self._get(Real, vrs)

    def get_integer(self, vrs):
        return self._get(Integer, vrs)

    def get_boolean(self, vrs):
        return self._get(Boolean, vrs)

    def get_string(self, vrs):
        return self._get(String, vrs)

    def set_real(self, vrs, values):
        self._set(Real, vrs, values)

    def set_integer(self, vrs, values):
        self._set(Integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._set(Boolean, vrs, values)

    def set_string(self, vrs, values):
        self._set(String, vrs, values)

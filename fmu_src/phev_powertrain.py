"""FMI 2.0 co-simulation slave: a thin shell over ``phev_cosim.fmu.simulator`` (formulation §9).

Built by ``python -m phev_cosim build-fmu``, which bundles the ``phev_cosim`` package and the
vehicle file into the FMU's resources; the importing machine needs Python with numpy only.

Misuse is refused, never passed to pythonfmu's C layer as an exception: that layer turns any
Python exception into fmi2Fatal and then drops the slave object, so that later calls crash the
host. So an unknown value reference or a wrong type is answered with a logged error (category
logStatusError) and neutral values (NaN, 0, False, ""), a fixed parameter set after
initialization is ignored with a logged error, and a doStep that FMI 2.0 forbids (before
initialization, after terminate, at a communication point that is not the current time, longer
than ``MAX_STEP`` or than the simulator's work bound, at a NaN time) returns discard with a logged
error. A saved state that cannot be restored (damaged bytes, another build's state) is refused
with a logged error and leaves the FMU as after fmi2Error: unchanged, refusing doStep until a
valid state is set or it is reset; the C layer offers no fmi2Error to Python code without
fmi2Fatal. Re-initialization while stepping is ignored with a logged error. docs/fmu.md says
what the C layer still does that the slave cannot change (a second fmi2FreeInstance).
"""
import json
import math
import os

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from phev_cosim.fmu.exit_guard import install as install_exit_guard
from phev_cosim.fmu.identity import vehicle_id
from phev_cosim.fmu.simulator import DEFAULT_H, DEFAULT_INTEGRATOR, PowertrainSimulator, StateError, StepError
from phev_cosim.fmu.slave_access import GuardedAccess
from phev_cosim.model.params import load_params
from phev_cosim.model.powertrain import CONSTRAINTS

#: the longest communication step accepted (s): a longer one is refused, not run for minutes
MAX_STEP = 3600.0
#: the key a state that could not be read carries instead of the FMU's variables
_UNREADABLE = "_unreadable_state"
_PHASES = ("instantiated", "initialization", "stepping", "terminated", "failed")


class PhevPowertrain(GuardedAccess, Fmi2Slave):
    author = "phev-cosim"
    description = "Power-split PHEV powertrain (Prius-like), thesis equations in continuous time"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1369.0, step_size=1.0)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        install_exit_guard()         # pythonfmu's C layer would corrupt the host's heap at its exit
        vehicle = os.path.join(self.resources, "vehicle.json") if self.resources else None
        self._params = load_params(vehicle if vehicle and os.path.exists(vehicle) else None)
        # inputs
        self.v = 0.0
        self.a = 0.0
        self.engine_on = False
        self.T_e_cmd = 0.0
        self.omega_ce_cmd = 0.0
        self.grade = 0.0
        # parameters
        self.soc0 = 0.8
        self.engine_on0 = False
        self.omega_ce0 = 0.0
        self.h = DEFAULT_H
        self.integrator = DEFAULT_INTEGRATOR
        self.start_duration = 1.0
        self.stop_duration = 1.0
        self.speed_control = "drift"
        self.trace_miss = False
        # a plant built for a system (export-policy) carries that system's start values as defaults
        defaults = os.path.join(self.resources, "start_values.json") if self.resources else None
        if defaults and os.path.exists(defaults):
            with open(defaults) as f:
                for name, value in json.load(f).items():
                    setattr(self, name, value)
        self._t0 = 0.0
        self._phase = "instantiated"        # -> "initialization" -> "stepping" -> "terminated"
        self._state_refused = ""            # why the last setFMUstate was refused ("" if it was not)
        self._fixed: set[int] = set()
        self._sim = PowertrainSimulator(self._params, log=self._log_violation)
        self._sim.reset(self.soc0)
        R, C, P, O = Real, Fmi2Causality.input, Fmi2Causality.parameter, Fmi2Causality.output
        fix = Fmi2Variability.fixed
        self.register_variable(R("v", causality=C, description="vehicle speed [m/s]"))
        self.register_variable(R("a", causality=C, description="vehicle acceleration over the step [m/s2]"))
        self.register_variable(Boolean("engine_on", causality=C, variability=Fmi2Variability.discrete, description="engine on/off command"))
        self.register_variable(R("T_e_cmd", causality=C, description="engine torque command [N.m]"))
        for name, desc in (("soc0", "initial state of charge [1]"),
                           ("omega_ce0", "initial engine speed if engine_on0 [rad/s]"),
                           ("h", "internal integration step, at most [s]"),
                           ("start_duration", "how long an engine start takes [s]"),
                           ("stop_duration", "how long an engine stop takes [s]")):
            self.register_variable(R(name, causality=P, variability=fix, description=desc))
        self.register_variable(String("integrator", causality=P, variability=fix,
                                      description="internal integrator: heun (second order, default) or euler"))
        self.register_variable(Boolean("engine_on0", causality=P, variability=fix,
                                       description="engine running at the start"))
        out = {
            "omega_mg1": ("omega_s1", "M/G1 (sun) speed [rad/s]"),
            "omega_mg2": ("omega_r2", "M/G2 (ring) speed [rad/s]"),
            "T_mg1": ("T_mg1", "M/G1 torque [N.m]"),
            "T_mg2": ("T_mg2", "M/G2 torque after saturation [N.m]"),
            "T_fb": ("T_fb", "friction-brake torque at the wheels [N.m]"),
            "T_e": ("T_e", "engine torque applied [N.m]"),
            "P_e": ("P_e", "engine power [W]"),
            "P_batt": ("P_batt_delivered", "battery terminal power, > 0 discharging [W]"),
            "I_batt": ("current", "battery current, > 0 discharging [A]"),
            "fuel_rate": ("fuel_rate", "fuel mass rate [g/s]"),
        }
        for fmi_name, (key, desc) in out.items():
            self.register_variable(R(fmi_name, causality=O, initial=Fmi2Initial.exact, description=desc,
                                     getter=(lambda k=key: float(self._sim.outputs.get(k, 0.0)))))
        st = lambda: self._sim.state  # noqa: E731
        for fmi_name, getter, desc in (
            ("soc", lambda: st().soc, "state of charge [1]"),
            ("omega_ce", lambda: st().omega_ce, "engine (carrier) speed [rad/s]"),
            ("fuel_mass", lambda: st().fuel_g, "fuel burnt so far [g]"),
            ("fuel_volume", lambda: st().fuel_g / 1000.0 / self._params.rho_fuel * 1000.0, "fuel burnt so far [L]"),
            ("distance", lambda: st().distance_m, "distance driven so far [m]"),
            ("E_batt", lambda: st().e_batt_J, "battery terminal energy delivered so far [J]"),
            ("E_chem", lambda: st().e_chem_J, "chemical energy drawn from the pack so far, sum V_oc I dt [J]"),
            ("E_ohmic", lambda: st().e_ohmic_J, "ohmic loss in the pack so far [J]"),
        ):
            self.register_variable(R(fmi_name, causality=O, initial=Fmi2Initial.exact, description=desc, getter=getter))
        self.register_variable(Integer("engine_state", causality=O, variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact,
                                       description="engine mode: 0 off, 1 starting, 2 on, 3 stopping",
                                       getter=lambda: int(st().mode)))
        self.register_variable(Boolean("feasible", causality=O, variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact,
                                       description="no constraint violated during the last step",
                                       getter=lambda: bool(st().feasible)))
        for c in CONSTRAINTS:
            self.register_variable(R(f"viol_time_{c}", causality=O, initial=Fmi2Initial.exact,
                                     description=f"time with constraint '{c}' violated [s]",
                                     getter=(lambda c=c: float(st().violation_time[c]))))
        # added after the first release's variables, so that their value references stay
        self.register_variable(R("omega_ce_cmd", causality=C,
                                 description="engine speed to reach at the end of the step, used when "
                                             "speed_control = command [rad/s]"))
        self.register_variable(String("speed_control", causality=P, variability=fix,
                                      description="running engine's speed: drift (from the power balance, the "
                                                  "default) or command (M/G1 follows omega_ce_cmd)"))
        self.register_variable(Boolean("trace_miss", causality=P, variability=fix,
                                       description="M/G2 saturates at its drive limits and the shortfall is a "
                                                   "trace miss (default false: counted as a violation)"))
        self.register_variable(R("trace_miss_time", causality=O, initial=Fmi2Initial.exact,
                                 description="time with a wheel-torque shortfall so far [s]",
                                 getter=lambda: float(st().trace_miss_s)))
        self.register_variable(R("trace_miss_energy", causality=O, initial=Fmi2Initial.exact,
                                 description="wheel energy not delivered so far [J]",
                                 getter=lambda: float(st().trace_miss_J)))
        vid = vehicle_id(self._params)
        self.register_variable(Integer("vehicle_id", causality=O, variability=Fmi2Variability.constant, initial=Fmi2Initial.exact,
                                       description="identity of the vehicle file (a policy FMU checks it)",
                                       getter=lambda: vid))
        self.register_variable(R("grade", causality=C,
                                 description="road angle over the step, > 0 uphill (default 0: flat) [rad]"))
        self._fixed = {vr for vr, v in self.vars.items() if v.variability == Fmi2Variability.fixed}

    # -- saved states: checked in full before anything changes --------------------------------
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_t0"] = self._t0
        state["_phase"] = self._phase
        state["_simulator"] = self._sim.to_dict()
        return state

    def _set_fmu_state(self, state):
        try:
            values, t0, phase, sim = self._checked_state(state)
        except Exception as e:              # anything: an exception here would be fmi2Fatal (module docstring)
            self._state_refused = str(e)
            self._refuse(f"setFMUstate refused: {e}; the FMU is unchanged and refuses doStep until a valid "
                         f"state is set or it is reset")
            return
        for var, value in values:
            var.setter(value)
        self._t0, self._phase, self._sim, self._state_refused = t0, phase, sim, ""

    def _checked_state(self, state):
        """The variables, start time, phase and simulator of ``state``, or StateError saying why not."""
        if not isinstance(state, dict):
            raise StateError(f"not a state of this FMU (a {type(state).__name__})")
        if _UNREADABLE in state:
            raise StateError(f"the serialized state could not be read ({state[_UNREADABLE]})")
        missing = [k for k in ("_t0", "_phase", "_simulator") if k not in state]
        if missing:
            raise StateError(f"not a state of this build of the FMU (no {', '.join(missing)})")
        by_name = {v.name: v for v in self.vars.values()}
        values = []
        for name, value in state.items():
            if name in ("_t0", "_phase", "_simulator"):
                continue
            var = by_name.get(name)
            if var is None:
                raise StateError(f"not a state of this build of the FMU (unknown variable {name!r})")
            if var.setter is None:
                continue                          # outputs follow from the simulator's state
            want = {Real: (int, float), Integer: (int,), Boolean: (bool,), String: (str,)}[type(var)]
            if not isinstance(value, want) or (isinstance(value, bool) and type(var) in (Real, Integer)):
                raise StateError(f"variable {name} = {value!r}: expected a {type(var).__name__}")
            values.append((var, value))
        t0, phase = state["_t0"], state["_phase"]
        if isinstance(t0, bool) or not isinstance(t0, (int, float)) or not math.isfinite(t0) or phase not in _PHASES:
            raise StateError(f"start time {t0!r} or phase {phase!r} unusable")
        sim = PowertrainSimulator(self._params, log=self._log_violation)
        sim.load_dict(state["_simulator"])
        return values, float(t0), phase, sim

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        # never raises: an exception here is fmi2Fatal and drops the C layer's references
        try:
            out = json.loads(bytes(state).decode("utf-8"))
        except Exception as e:
            return {_UNREADABLE: f"{type(e).__name__}: {str(e)[:120]}"}
        return out if isinstance(out, dict) else {_UNREADABLE: f"a JSON {type(out).__name__}, not an object"}

    def _log_violation(self, msg: str) -> None:
        self.log(msg, Fmi2Status.warning, "logStatusWarning")

    def _init_sim(self) -> None:
        self._sim = PowertrainSimulator(self._params, h=self.h, start_duration=self.start_duration,
                                        stop_duration=self.stop_duration, log=self._log_violation,
                                        integrator=str(self.integrator), speed_control=str(self.speed_control),
                                        trace_miss=bool(self.trace_miss))
        self._sim.reset(self.soc0, bool(self.engine_on0), self.omega_ce0, self._t0)

    def _refuse(self, what: str) -> None:
        self.log(what, Fmi2Status.error, "logStatusError")

    # -- the FMI phases ---------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if self._phase != "instantiated":
            self._refuse(f"setupExperiment refused: called while {self._phase} (only after instantiation or "
                         f"reset); ignored")
            return
        t0 = float(start_time or 0.0)
        if not math.isfinite(t0):
            self._refuse(f"setupExperiment: start time {t0!r} is not finite; 0 s used")
            t0 = 0.0
        self._t0 = t0

    def enter_initialization_mode(self):
        if self._phase != "instantiated":
            self._refuse(f"enterInitializationMode refused: called while {self._phase} (only after "
                         f"instantiation or reset); ignored")
            return
        self._phase = "initialization"

    def exit_initialization_mode(self):
        if self._phase != "initialization":
            self._refuse(f"exitInitializationMode refused: called while {self._phase}, not in initialization "
                         f"mode; ignored")
            return
        try:
            self._init_sim()
        except StepError as e:
            self._refuse(str(e))
            self._phase = "failed"
            return
        self._phase = "stepping"

    def terminate(self):
        self._phase = "terminated"

    def do_step(self, current_time, step_size):
        if self._refused_step(current_time):
            return False
        if self._state_refused:
            self._refuse(f"doStep at t = {current_time:g} s refused: the last setFMUstate was refused "
                         f"({self._state_refused}); set a valid state or reset")
            return False
        now = self._sim.state.t
        if not math.isfinite(float(current_time)) or abs(float(current_time) - now) > 1e-9 * max(1.0, abs(now)):
            self._refuse(f"doStep refused: currentCommunicationPoint {current_time!r} s is not the FMU's time "
                         f"{now!r} s (FMI 2.0 requires them to be equal)")
            return False
        if float(step_size) > MAX_STEP:            # a negative one: the simulator says why
            self._refuse(f"doStep at t = {current_time:g} s refused: step size {step_size!r} s exceeds the "
                         f"maximum {MAX_STEP:g} s (split a longer step into several)")
            return False
        try:
            self._sim.do_step(float(step_size), float(self.v), float(self.a), bool(self.engine_on), float(self.T_e_cmd),
                              float(self.omega_ce_cmd), float(self.grade))
        except StepError as e:
            self._refuse(f"doStep at t = {current_time:g} s refused: {e}")
            return False
        except Exception as e:          # a bug: never raise into the C layer (module docstring)
            self._phase = "failed"      # the state may be half-updated: no further steps
            self._refuse(f"doStep at t = {current_time:g} s failed: {type(e).__name__}: {e}; the FMU stops")
            return False
        return True

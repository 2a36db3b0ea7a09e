"""FMI 2.0 co-simulation slave: a thin shell over ``phev_cosim.fmu.simulator`` (formulation §9).

Built by ``python -m phev_cosim build-fmu``, which bundles the ``phev_cosim`` package and the
vehicle file into the FMU's resources; the importing machine needs Python with numpy only.

Misuse is refused, never passed to pythonfmu's C layer as an exception: that layer turns any
Python exception into fmi2Fatal and then drops the slave object, so that later calls crash the
host. So an unknown value reference or a wrong type is answered with a logged error (category
logStatusError) and neutral values (NaN, 0, False, ""), a fixed parameter set after
initialization is ignored with a logged error, and a doStep that FMI 2.0 forbids (before
initialization, after terminate, at a communication point that is not the current time, longer
than ``max_step``) returns discard with a logged error. docs/fmu.md says what the C layer still
does that the slave cannot change (a second fmi2FreeInstance).
"""
import json
import os

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from phev_cosim.fmu.identity import vehicle_id
from phev_cosim.fmu.simulator import DEFAULT_H, DEFAULT_INTEGRATOR, PowertrainSimulator, StepError
from phev_cosim.model.params import load_params
from phev_cosim.model.powertrain import CONSTRAINTS

_NEUTRAL = {Real: float("nan"), Integer: 0, Boolean: False, String: ""}
#: the longest communication step accepted (s): a longer one is refused, not run for minutes
MAX_STEP = 3600.0


class PhevPowertrain(Fmi2Slave):
    author = "phev-cosim"
    description = "Power-split PHEV powertrain (Prius-like), thesis equations in continuous time"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1369.0, step_size=1.0)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        vehicle = os.path.join(self.resources, "vehicle.json") if self.resources else None
        self._params = load_params(vehicle if vehicle and os.path.exists(vehicle) else None)
        # inputs
        self.v = 0.0
        self.a = 0.0
        self.engine_on = False
        self.T_e_cmd = 0.0
        self.omega_ce_cmd = 0.0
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
        self._fixed = {vr for vr, v in self.vars.items() if v.variability == Fmi2Variability.fixed}

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_t0"] = self._t0
        state["_phase"] = self._phase
        state["_simulator"] = self._sim.to_dict()
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        sim = state.pop("_simulator")
        super()._set_fmu_state(state)
        self._sim.load_dict(sim)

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

    # -- value access: never raise into the C layer --------------------------------------------
    def _get(self, kind, vrs):
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._refuse(f"get{kind.__name__}: value reference {vr} is not a {kind.__name__} variable "
                             f"of this FMU; returned {_NEUTRAL[kind]!r}")
                out.append(_NEUTRAL[kind])
            else:
                out.append(kind_cast(kind, var.getter()))
        return out

    def _set(self, kind, vrs, values):
        for vr, value in zip(vrs, values):
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._refuse(f"set{kind.__name__}: value reference {vr} is not a {kind.__name__} variable of this FMU; "
                             f"ignored")
            elif var.setter is None:
                self._refuse(f"set{kind.__name__}: {var.name} is an output and cannot be set; ignored")
            elif vr in self._fixed and self._phase not in ("instantiated", "initialization"):
                self._refuse(f"set{kind.__name__}: {var.name} is a fixed parameter and cannot change after "
                             f"initialization; ignored (value {value!r})")
            else:
                var.setter(value)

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

    # -- the FMI phases ---------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = float(start_time or 0.0)

    def enter_initialization_mode(self):
        self._phase = "initialization"

    def exit_initialization_mode(self):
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
        if self._phase != "stepping":
            why = {"instantiated": "before initialization", "initialization": "before exitInitializationMode",
                   "terminated": "after terminate",
                   "failed": "after a failed initialization (see the error logged then)"}.get(self._phase, self._phase)
            self._refuse(f"doStep at t = {current_time:g} s refused: called {why}")
            return False
        now = self._sim.state.t
        if abs(float(current_time) - now) > 1e-9 * max(1.0, abs(now)):
            self._refuse(f"doStep refused: currentCommunicationPoint {current_time!r} s is not the FMU's time "
                         f"{now!r} s (FMI 2.0 requires them to be equal)")
            return False
        if float(step_size) > MAX_STEP:            # a negative one: the simulator says why
            self._refuse(f"doStep at t = {current_time:g} s refused: step size {step_size!r} s exceeds the "
                         f"maximum {MAX_STEP:g} s (split a longer step into several)")
            return False
        try:
            self._sim.do_step(float(step_size), float(self.v), float(self.a), bool(self.engine_on), float(self.T_e_cmd),
                              float(self.omega_ce_cmd))
        except StepError as e:
            self._refuse(f"doStep at t = {current_time:g} s refused: {e}")
            return False
        return True


def kind_cast(kind, value):
    if kind is Real:
        return float(value)
    if kind is Integer:
        return int(value)
    if kind is Boolean:
        return bool(value)
    return str(value)

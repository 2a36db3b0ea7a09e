"""FMI 2.0 co-simulation slave: the DDP's policy as a controller, a thin shell over ``phev_cosim.control.supervisor``.

Built by ``python -m phev_cosim export-policy``, which bundles the ``phev_cosim`` and ``ddp``
packages, the vehicle file and the solved policy (``policy.zip``) into the FMU's resources; the
importing machine needs Python with numpy only. docs/fmu.md describes the variables, the order
of the data exchange a master may use, and what is refused.

As in the plant's slave, misuse never reaches pythonfmu's C layer as an exception (which would
turn into fmi2Fatal and drop the slave): an unknown value reference or a wrong type gets a logged
error and a neutral value, a fixed parameter set after initialization is ignored with a logged
error, and a ``doStep`` the policy cannot serve returns discard with a logged error
(category logStatusError) saying why.
"""
import os

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from phev_cosim.control.policy_data import read_policy_data
from phev_cosim.control.supervisor import PlantState, Refused, Supervisor
from phev_cosim.dp.controller import Command, Controller
from phev_cosim.fmu.exit_guard import install as install_exit_guard
from phev_cosim.fmu.identity import vehicle_id
from phev_cosim.fmu.simulator import StepError
from phev_cosim.fmu.slave_access import GuardedAccess
from phev_cosim.model.params import load_params

_NO_COMMAND = Command(u=0, node=0, engine_on=False, T_e=float("nan"), omega_cmd=float("nan"), fallback="refused")
#: the inputs that carry the plant's state (setting one marks the inputs as delivered)
_STATE_INPUTS = ("soc", "omega_ce", "engine_state", "distance", "plant_vehicle_id")


class PhevPolicy(GuardedAccess, Fmi2Slave):
    author = "phev-cosim"
    description = "The DDP's optimal supervisor of the power-split PHEV: engine commands and drive cycle for PhevPowertrain"
    # the stop time is the cycle's duration, written in by the build
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1369.0, step_size=1.0)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        install_exit_guard()         # pythonfmu's C layer would corrupt the host's heap at its exit
        res = self.resources or ""
        params = load_params(os.path.join(res, "vehicle.json"))
        problem, sol, _, info = read_policy_data(os.path.join(res, "policy.zip"), params)
        self._sup = Supervisor(Controller(problem, sol), vehicle_id(params), info["switches"])
        start = info["start"]
        # inputs: the plant's outputs
        self.soc = float(start["soc0"])
        self.omega_ce = float(start["omega_ce0"])
        self.engine_state = 2 if start["engine_on0"] else 0
        self.distance = 0.0
        self.plant_vehicle_id = 0
        # parameters: the plant's start values and internal step (the same values as the plant's)
        self.soc0 = float(start["soc0"])
        self.engine_on0 = bool(start["engine_on0"])
        self.omega_ce0 = float(start["omega_ce0"])
        self.h = float(start["h"])
        self.integrator = str(start["integrator"])
        self._fresh = False
        self._t0 = 0.0
        self._phase = "instantiated"        # -> "initialization" -> "stepping" -> "terminated" (or "failed")
        self._sup.reset(0.0, self.soc0, self.engine_on0, self.omega_ce0, self.h, self.integrator)
        R, C, P, O = Real, Fmi2Causality.input, Fmi2Causality.parameter, Fmi2Causality.output
        fix, disc = Fmi2Variability.fixed, Fmi2Variability.discrete
        calc = Fmi2Initial.calculated
        for name, desc in (("soc", "plant's state of charge [1]"), ("omega_ce", "plant's engine speed [rad/s]"),
                           ("distance", "plant's distance driven so far [m]")):
            self.register_variable(R(name, causality=C, description=desc))
        self.register_variable(Integer("engine_state", causality=C, variability=disc,
                                       description="plant's engine mode: 0 off, 1 starting, 2 on, 3 stopping"))
        self.register_variable(Integer("plant_vehicle_id", causality=C, variability=disc,
                                       description="the plant's vehicle_id output (checked against the policy's vehicle)"))
        cmd = self._command
        self.register_variable(Boolean("engine_on", causality=O, variability=disc, initial=calc,
                                       description="engine on/off command for the plant",
                                       getter=lambda: bool(cmd().engine_on)))
        self.register_variable(R("T_e_cmd", causality=O, initial=calc, description="engine torque command [N.m]",
                                 getter=lambda: float(cmd().T_e)))
        self.register_variable(R("omega_ce_cmd", causality=O, initial=calc,
                                 description="engine-speed command at the end of the step, 0 unless the DDP steers "
                                             "the engine speed [rad/s]",
                                 getter=lambda: float(self._sup.omega_cmd_out(cmd()))))
        self.register_variable(R("v", causality=O, initial=calc, description="drive cycle's speed over the step [m/s]",
                                 getter=lambda: self._sup.cycle_now()[0]))
        self.register_variable(R("a", causality=O, initial=calc,
                                 description="drive cycle's acceleration over the step [m/s2]",
                                 getter=lambda: self._sup.cycle_now()[1]))
        self.register_variable(Integer("input_index", causality=O, variability=disc, initial=calc,
                                       description="the DDP's input chosen (0 = engine off)", getter=lambda: int(cmd().u)))
        self.register_variable(Boolean("fallback", causality=O, variability=disc, initial=calc,
                                       description="the choice fell back to the nearest state with a feasible input",
                                       getter=lambda: bool(cmd().fallback)))
        for name, desc in (("soc0", "plant's initial state of charge [1]"),
                           ("omega_ce0", "plant's initial engine speed if engine_on0 [rad/s]"),
                           ("h", "plant's internal integration step [s]")):
            self.register_variable(R(name, causality=P, variability=fix, description=desc))
        self.register_variable(Boolean("engine_on0", causality=P, variability=fix,
                                       description="plant's engine running at the start"))
        self.register_variable(String("integrator", causality=P, variability=fix,
                                      description="plant's internal integrator (heun or euler)"))
        self._fixed = {vr for vr, v in self.vars.items() if v.variability == Fmi2Variability.fixed}
        self._state_vrs = {vr for vr, v in self.vars.items() if v.name in _STATE_INPUTS}

    # -- the decision -----------------------------------------------------------------------
    def _plant(self) -> PlantState:
        return PlantState(float(self.soc), float(self.omega_ce), int(self.engine_state), float(self.distance))

    def _command(self):
        pid = int(self.plant_vehicle_id)
        if self._fresh and pid not in (0, self._sup.vehicle_id):
            # a plant of another vehicle: no command for it (a NaN torque, which the plant refuses)
            self._refuse(f"plant_vehicle_id is {pid}, but this policy was solved for the vehicle "
                         f"{self._sup.vehicle_id}: no command served (T_e_cmd and omega_ce_cmd are NaN)")
            return _NO_COMMAND
        delivered = self._fresh and pid == self._sup.vehicle_id
        return self._sup.command(self._plant() if delivered else None)

    def _refuse(self, what: str) -> None:
        self.log(what, Fmi2Status.error, "logStatusError")

    # -- value access (GuardedAccess): a new plant state marks the inputs fresh -----------------
    def _after_set(self, vr: int) -> None:
        if vr in self._state_vrs:
            self._fresh = True

    # -- the FMI phases ---------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = float(start_time or 0.0)

    def enter_initialization_mode(self):
        self._phase = "initialization"
        self._fresh = False          # inputs of an earlier run (before a reset) are not the plant's now

    def exit_initialization_mode(self):
        try:
            self._sup.reset(self._t0, float(self.soc0), bool(self.engine_on0), float(self.omega_ce0), float(self.h),
                            str(self.integrator))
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
        now = self._sup.time
        if abs(float(current_time) - now) > 1e-9 * max(1.0, abs(now)):
            self._refuse(f"doStep refused: currentCommunicationPoint {current_time!r} s is not the FMU's time "
                         f"{now!r} s (FMI 2.0 requires them to be equal)")
            return False
        try:
            self._sup.step(float(current_time), float(step_size), self._plant(), int(self.plant_vehicle_id))
        except (Refused, StepError) as e:
            self._refuse(str(e))
            return False
        self._fresh = False
        return True

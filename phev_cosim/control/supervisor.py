"""The policy FMU's logic without FMI: the DDP's decision at the plant's state, for any master.

The policy FMU (``fmu_src/phev_policy.py``) only maps FMI variables onto :class:`Supervisor`.
At communication point ``t_k = t_0 + k dt`` it serves the plant's commands for step ``k``
(engine on/off, torque, engine-speed command) and the drive cycle's speed and acceleration,
decided by :meth:`phev_cosim.dp.controller.Controller.decide`, the replay's own function:

- from the plant's state in its inputs, when the master has set them since the last step
  (a Gauss-Seidel master, or one that honours the declared direct feedthrough);
- otherwise from its **copy of the plant**: the same simulator (:mod:`phev_cosim.fmu.simulator`)
  with the plant's start values and parameters, stepped with the same commands and cycle, so
  that it holds the state the plant will report (a Jacobi master reads the outputs before it
  sets the inputs; it would otherwise apply every decision one step late).

At every ``doStep`` the plant's reported state (SOC, engine speed, engine state, distance) is
compared with the copy's, and the command served is compared with the decision at the plant's
own state; a difference is refused (:class:`Refused`), never acted on: it means another plant,
cycle, start value or FMU parameter than the system was exported with. So are a plant of another
vehicle (``plant_vehicle_id``), a communication step other than the cycle's step, and a step
past the cycle's end.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..dp.controller import Command, Controller
from ..fmu.simulator import MODE_NAMES, PowertrainSimulator

#: how far the plant's reported state may be from the copy's before a step is refused; the
#: same code on the same inputs agrees to the bit, so these only absorb another machine's rounding
SOC_TOL = 1e-9
OMEGA_TOL = 1e-6        # rad/s
DISTANCE_TOL = 1e-6     # m


_OFF = Command(u=0, node=0, engine_on=False, T_e=0.0, omega_cmd=0.0)


class Refused(ValueError):
    """A step the policy cannot serve; the message says why."""


@dataclass(frozen=True)
class PlantState:
    """What the policy reads of the plant at a communication point."""

    soc: float
    omega_ce: float
    engine_state: int
    distance: float


class Supervisor:
    """The closed-loop decision served step by step (module docstring).

    Parameters
    ----------
    controller : the decision of a solved DDP on its cycle
    vehicle_id : the identity the plant must report (:func:`phev_cosim.fmu.identity.vehicle_id`)
    switches : plant parameters that follow from the DDP's formulation (``speed_control``, ``trace_miss``)
    """

    def __init__(self, controller: Controller, vehicle_id: int, switches: dict):
        self.controller = controller
        self.problem = controller.problem
        self.vehicle_id = int(vehicle_id)
        self.switches = dict(switches)
        self.steer = bool(self.problem.speed_steps)
        self.k = 0
        self.t0 = 0.0
        self._sim: PowertrainSimulator | None = None
        self._served: Command | None = None      # the command read at this point, if any
        self._last = _OFF                         # the command of the last step taken
        self._cache: dict = {}

    # -- setting up -----------------------------------------------------------------------
    def reset(self, t0: float, soc0: float, engine_on0: bool, omega_ce0: float, h: float, integrator: str) -> None:
        """Start at ``t0`` with the plant's start values and internal step (raises
        :class:`~phev_cosim.fmu.simulator.StepError` for values the plant would refuse)."""
        sim = PowertrainSimulator(self.problem.params, h=h, integrator=integrator,
                                  speed_control=self.switches.get("speed_control", "drift"),
                                  trace_miss=bool(self.switches.get("trace_miss", False)))
        sim.reset(soc0, engine_on0, omega_ce0, t0)
        self._sim, self.t0, self.k, self._served, self._last, self._cache = sim, float(t0), 0, None, _OFF, {}

    @property
    def n_steps(self) -> int:
        return self.controller.n_steps

    @property
    def dt(self) -> float:
        return self.problem.dt

    @property
    def time(self) -> float:
        return self.t0 + self.k * self.dt

    def copy_state(self) -> PlantState:
        """The state the plant reports now, by the policy's copy of it."""
        s = self._sim.state
        return PlantState(s.soc, s.omega_ce, int(s.mode), s.distance_m)

    # -- outputs --------------------------------------------------------------------------
    def cycle_now(self) -> tuple[float, float]:
        """Speed and acceleration held over step ``k`` (the last step's at the cycle's end)."""
        c = self.problem.cycle
        i = min(self.k, self.n_steps)
        return float(c.speed[i]), float(c.accel[i])

    def _decide(self, state: PlantState) -> Command:
        key = (self.k, state.soc, state.omega_ce, state.engine_state)
        if key not in self._cache:
            self._cache = {key: self.controller.decide(self.k, state.omega_ce, state.soc, state.engine_state != 0)}
        return self._cache[key]

    def command(self, plant: PlantState | None) -> Command:
        """The command of step ``k``: decided at ``plant`` (inputs set since the last step) or
        at the copy's state (None). At the cycle's end, the last step's command is held."""
        if self.k >= self.n_steps:
            return self._last
        c = self._decide(plant if plant is not None else self.copy_state())
        self._served = c
        return c

    def omega_cmd_out(self, c: Command) -> float:
        """The engine-speed command as the plant receives it (0 unless the DDP steers)."""
        return c.omega_cmd if self.steer else 0.0

    # -- a communication step -------------------------------------------------------------
    def step(self, t: float, dt: float, plant: PlantState, plant_id: int) -> Command:
        """Advance from ``t`` by ``dt`` with the plant's state ``plant`` and identity ``plant_id``
        as the inputs hold them now; returns the command the plant got. Raises :class:`Refused`."""
        if self.k >= self.n_steps:
            raise Refused(f"doStep at t = {t:g} s refused: past the end of the policy's cycle "
                          f"{self.problem.cycle.name} at t = {self.t0 + self.n_steps * self.dt:g} s")
        if not (math.isfinite(dt) and abs(dt - self.dt) <= 1e-9 * self.dt):
            raise Refused(f"doStep at t = {t:g} s refused: communication step {dt!r} s; the policy decides once per "
                          f"cycle step and serves a communication step of {self.dt:g} s only")
        delivered = plant_id == self.vehicle_id
        if not delivered and not (plant_id == 0 and self.k == 0):
            why = ("is 0: connect the plant's output vehicle_id to it" if plant_id == 0 else
                   f"is {plant_id}, but this policy was solved for the vehicle {self.vehicle_id}: the plant FMU is of "
                   f"another vehicle")
            raise Refused(f"doStep at t = {t:g} s refused: input plant_vehicle_id {why}")
        copy = self.copy_state()
        if delivered:
            self._check_state(t, plant, copy)
            c = self._decide(plant)
            if self._served is not None and self._served != c:
                raise Refused(f"doStep at t = {t:g} s refused: the command served at this point ({self._served}) is not "
                              f"the decision at the plant's own state ({c})")
        else:
            # a master that delivers the plant's outputs only after the first step (FMPy's SSP
            # simulation): the plant's start values are the policy's own parameters
            c = self._served or self._decide(copy)
        v, a = self.cycle_now()
        self._sim.do_step(self.dt, v, a, c.engine_on, c.T_e, self.omega_cmd_out(c))
        self.k += 1
        self._served, self._last = None, c
        return c

    def _check_state(self, t: float, plant: PlantState, copy: PlantState) -> None:
        bad = []
        if plant.engine_state != copy.engine_state:
            names = dict(enumerate(MODE_NAMES))
            bad.append(f"engine_state {plant.engine_state} ({names.get(plant.engine_state, '?')}) where the policy's "
                       f"copy has {copy.engine_state} ({names[copy.engine_state]})")
        for name, p, q, tol in (("soc", plant.soc, copy.soc, SOC_TOL), ("omega_ce", plant.omega_ce, copy.omega_ce, OMEGA_TOL),
                                ("distance", plant.distance, copy.distance, DISTANCE_TOL * max(1.0, abs(copy.distance)))):
            if not abs(p - q) <= tol:
                bad.append(f"{name} {p!r} where the policy's copy has {q!r}")
        if bad:
            raise Refused(f"doStep at t = {t:g} s refused: the plant reports " + "; ".join(bad) + ". The plant is not "
                          "the one this policy was exported with, or not driven by this policy's cycle, or its start "
                          "values or parameters (soc0, engine_on0, omega_ce0, h, integrator) differ from the policy's")

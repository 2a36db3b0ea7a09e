"""The powertrain in continuous time, as the FMU runs it (formulation §9).

A thin integrator over :func:`phev_cosim.model.powertrain.evaluate` (through its float-only
twin :func:`phev_cosim.model.instant.instant` for the FMU's linear look-ups): Heun's method (explicit
trapezoid, second order) or explicit Euler at a fixed internal step ``h`` (``docs/fmu.md`` shows
the convergence of both), the engine's four modes, violation timers (each constraint is checked
at the start of every internal step). Inside a communication step the speed is
``v(t) = v + a (t - t_c)``. The FMU slave in ``fmu_src/`` only maps FMI variables onto this class.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..model.instant import instant, instant_model
from ..model.params import Params
from ..model.powertrain import CONSTRAINTS, OFF2OFF, OFF2ON, ON2OFF, ON2ON, VIOLATION_KEYS, ModelOptions, evaluate

MODE_OFF, MODE_STARTING, MODE_ON, MODE_STOPPING = 0, 1, 2, 3
MODE_NAMES = ("off", "starting", "on", "stopping")
_CASE_OF_MODE = (OFF2OFF, OFF2ON, ON2ON, ON2OFF)
_EPS = 1e-12


@dataclass
class SimState:
    """The whole internal state (what an FMU state save must hold)."""

    t: float = 0.0
    soc: float = 0.8
    omega_ce: float = 0.0
    mode: int = MODE_OFF
    mode_timer: float = 0.0          # s spent in the current start/stop
    omega_stop0: float = 0.0         # engine speed when the stop began
    fuel_g: float = 0.0
    distance_m: float = 0.0
    e_batt_J: float = 0.0            # integral of P_batt (terminal)
    e_chem_J: float = 0.0            # integral of V_oc * I (chemical energy drawn)
    e_ohmic_J: float = 0.0           # integral of R * I^2
    trace_miss_s: float = 0.0        # time with a wheel-torque shortfall (trace miss)
    trace_miss_J: float = 0.0        # wheel energy not delivered
    violation_time: dict = field(default_factory=lambda: {c: 0.0 for c in CONSTRAINTS})
    violated_now: dict = field(default_factory=lambda: {c: False for c in CONSTRAINTS})
    feasible: bool = True            # no violation during the last communication step


def _rates_of(r: dict) -> tuple[float, ...]:
    """The integrated rates of one evaluation: SOC, engine speed, fuel, chemical, ohmic and
    terminal pack power, and the wheel power not delivered."""
    cur = r["current"]
    return (r["soc_dot"], r["omega_ce_dot"], r["fuel_rate"], r["voc"] * cur, r["r_batt"] * cur ** 2,
            r["P_batt_delivered"], r["P_miss"])


INTEGRATORS = ("heun", "euler")
#: the FMU's defaults: Heun at 0.1 s is 50x more accurate in SOC than Euler at 0.01 s (docs/fmu.md)
DEFAULT_INTEGRATOR = "heun"
DEFAULT_H = 0.1
#: the internal steps accepted (s), the one range the simulator, the FMU and the CLI check
H_RANGE = (1e-6, 10.0)
#: the most internal steps one communication step may take (step / h, rounded up): a longer
#: one is refused rather than run for hours (3600 s at the default h is 36,000)
MAX_INTERNAL_STEPS = 200_000
#: how a running engine's speed is set: by the power balance (the thesis's ON2ON, the default) or
#: by a command that M/G1 follows (formulation §4, "Steered engine speed")
SPEED_CONTROLS = ("drift", "command")


def h_problem(h: float, step: float | None = None) -> str | None:
    """Why ``h`` cannot be the internal step (for communication steps of ``step`` s), or None:
    the one check the simulator, the FMU and the command line share."""
    lo, hi = H_RANGE
    if not (isinstance(h, (int, float)) and math.isfinite(h) and lo <= h <= hi):
        return f"expected an internal step in [{lo:g}, {hi:g}] s"
    if step is not None and step / h > MAX_INTERNAL_STEPS:
        return (f"with {step:g}-s communication steps that is {step / h:.3g} internal steps per step, more than "
                f"the {MAX_INTERNAL_STEPS:,} the FMU takes; expected h >= {step / MAX_INTERNAL_STEPS:g} s")
    return None
def fmu_options(speed_control: str = "drift", trace_miss: bool = False) -> ModelOptions:
    """The model switches of the FMU from its two formulation parameters: the FMU's model
    (:meth:`ModelOptions.fmu`) with a commanded engine speed (``speed_control = "command"``) and
    M/G2 saturation with trace miss (``trace_miss``). The one map from those parameters."""
    return ModelOptions.fmu(steer=speed_control == "command", trace_miss=bool(trace_miss))


class StepError(ValueError):
    """A communication step cannot be taken (bad input); the message says why."""


class StateError(ValueError):
    """A saved state cannot be restored (damaged, or of another build); the message says why."""


def _number(v, name) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise StateError(f"{name} = {v!r}: expected a number")
    return float(v) if isinstance(v, float) else v


class PowertrainSimulator:
    """Integrates the formulation §4-§5 equations with the FMU's switches (formulation §9).

    Parameters
    ----------
    params : the vehicle
    h : internal step (s), at most this long (segments end at communication points and at the
        end of an engine start or stop)
    start_duration, stop_duration : how long an engine start and a stop take (s)
    options : model switches (default: :func:`fmu_options` of ``speed_control`` and
        ``trace_miss``); given, they are the whole formulation and ``speed_control`` and
        ``trace_miss`` follow from them (``steer``, ``trace_miss``)
    log : called with (message) for every new violation
    integrator : ``"heun"`` (explicit trapezoid, second order; the default) or ``"euler"``
        (first order; the FMU's integrator before, kept for comparison): docs/fmu.md tabulates
        both against ``h``
    speed_control : ``"drift"`` (the default: a running engine's speed follows from the power
        balance) or ``"command"`` (M/G1 takes the torque that brings the engine to the commanded
        speed at the end of the communication step, at a constant rate)
    trace_miss : False (the default): a wheel-torque demand above M/G2's drive limits is applied
        and counted as a violation; True: M/G2 saturates at its limits and the shortfall is
        counted as trace-miss time and energy
    """

    def __init__(self, params: Params, h: float = DEFAULT_H, start_duration: float = 1.0, stop_duration: float = 1.0,
                 options: ModelOptions | None = None, log: Callable[[str], None] | None = None,
                 integrator: str = DEFAULT_INTEGRATOR, speed_control: str | None = None,
                 trace_miss: bool | None = None):
        self.h, self.t_start, self.t_stop = h, start_duration, stop_duration
        self.integrator = integrator
        if options is None:
            speed_control = "drift" if speed_control is None else speed_control
            options = fmu_options(speed_control, bool(trace_miss))
        else:
            implied = "command" if options.steer else "drift"
            if speed_control not in (None, implied) or trace_miss not in (None, options.trace_miss):
                raise ValueError(f"PowertrainSimulator: speed_control={speed_control!r}, trace_miss={trace_miss!r} "
                                 f"contradict options (steer={options.steer}, trace_miss={options.trace_miss}); "
                                 f"give one of the two")
            speed_control = implied
        self.speed_control = speed_control
        self._set_model(params, options)
        self._wdot_cmd = 0.0
        self._grade = 0.0                # the road's angle over the current communication step (rad)
        self.log = log or (lambda msg: None)
        self.state = SimState()
        self.outputs: dict[str, float] = {}

    @property
    def params(self) -> Params:
        """The vehicle."""
        return self._params

    @params.setter
    def params(self, params: Params) -> None:
        self._set_model(params, self._options)

    @property
    def options(self) -> ModelOptions:
        """The model switches (the formulation the FMU integrates)."""
        return self._options

    @options.setter
    def options(self, options: ModelOptions) -> None:
        self._set_model(self._params, options)

    def _set_model(self, params: Params, options: ModelOptions) -> None:
        self._params, self._options = params, options
        # the float-only twin of the model, for the FMU's linear look-ups, is built from both;
        # other rules (studies of the DDP's look-ups in continuous time) run through the array model
        self._instant = instant_model(params, options) if options.lookup == "linear" else None

    @property
    def trace_miss(self) -> bool:
        """M/G2 saturates at its drive limits and the shortfall is a trace miss (the options')."""
        return self.options.trace_miss

    def reset(self, soc0: float = 0.8, engine_on: bool = False, omega0: float = 0.0, t0: float = 0.0) -> None:
        for name, val, lo, hi in (("h", self.h, *H_RANGE), ("start_duration", self.t_start, 1e-3, 100.0),
                                  ("stop_duration", self.t_stop, 1e-3, 100.0), ("soc0", soc0, 0.0, 1.0)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and lo <= val <= hi):
                raise StepError(f"parameter {name} = {val!r}: expected a number in [{lo:g}, {hi:g}]")
        if self.integrator not in INTEGRATORS:
            raise StepError(f"parameter integrator = {self.integrator!r}: expected one of {', '.join(INTEGRATORS)}")
        if self.speed_control not in SPEED_CONTROLS:
            raise StepError(f"parameter speed_control = {self.speed_control!r}: expected one of "
                            f"{', '.join(SPEED_CONTROLS)}")
        if engine_on and not (math.isfinite(omega0) and omega0 > 0):
            raise StepError(f"parameter omega_ce0 = {omega0!r}: an engine that starts on needs a positive speed")
        self.state = SimState(t=t0, soc=float(soc0), omega_ce=float(omega0) if engine_on else 0.0,
                              mode=MODE_ON if engine_on else MODE_OFF)
        self._grade = 0.0
        self.outputs = self._signals(0.0, 0.0, 0.0)

    # -- saving and restoring (FMI getFMUstate / serializeFMUstate) --------------------------
    def to_dict(self) -> dict:
        """Everything needed to continue exactly from here, as JSON-able values.

        The integrator carries nothing across communication points (each one ends on a full
        or a shortened internal step), so the state below is complete.
        """
        def plain(v):
            return bool(v) if isinstance(v, (bool, np.bool_)) else float(v)
        return {"h": self.h, "start_duration": self.t_start, "stop_duration": self.t_stop,
                "integrator": self.integrator, "speed_control": self.speed_control,
                "trace_miss": self.trace_miss, "state": asdict(self.state),
                "outputs": {k: plain(v) for k, v in self.outputs.items()}}

    def load_dict(self, d: dict) -> None:
        """Restore what :meth:`to_dict` wrote; all or nothing.

        Raises :class:`StateError` naming what is missing or of the wrong type (a state of another
        build or a damaged one); the simulator is then unchanged.
        """
        try:
            h, t_start, t_stop = (_number(d[k], k) for k in ("h", "start_duration", "stop_duration"))
            integrator, control = d["integrator"], d.get("speed_control", "drift")
            if integrator not in INTEGRATORS or control not in SPEED_CONTROLS:
                raise StateError(f"integrator {integrator!r} or speed_control {control!r} unknown")
            if not (H_RANGE[0] <= h <= H_RANGE[1] and t_start > 0 and t_stop > 0):
                raise StateError(f"h = {h!r} s outside [{H_RANGE[0]:g}, {H_RANGE[1]:g}] or a duration <= 0")
            st = dict(d["state"])
            names = {f.name for f in fields(SimState)}
            if set(st) != names:
                raise StateError(f"simulator state keys {sorted(set(st) ^ names)} missing or unknown")
            flags = {c: st["violated_now"][c] for c in CONSTRAINTS}
            times = {c: _number(st["violation_time"][c], c) for c in CONSTRAINTS}
            plain = {k: float(_number(v, k)) for k, v in st.items() if k not in ("violation_time", "violated_now", "feasible")}
            if plain["mode"] not in (MODE_OFF, MODE_STARTING, MODE_ON, MODE_STOPPING):
                raise StateError(f"engine mode {plain['mode']!r} unknown")
            outputs = {str(k): v if isinstance(v, bool) else _number(v, k) for k, v in dict(d["outputs"]).items()}
            state = SimState(**{**plain, "mode": int(plain["mode"]), "violation_time": times,
                                "violated_now": {c: bool(v) for c, v in flags.items()},
                                "feasible": bool(st["feasible"])})
        except StateError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise StateError(f"not a simulator state ({type(e).__name__}: {e})") from None
        self.h, self.t_start, self.t_stop, self.integrator = h, t_start, t_stop, integrator
        miss = bool(d.get("trace_miss", False))
        if (control, miss) != (self.speed_control, self.trace_miss):    # a state saved by another set-up
            self.options = fmu_options(control, miss)
        self.speed_control = control
        self.state, self.outputs = state, outputs

    # -- one instant -----------------------------------------------------------------------
    def _rates(self, v: float, a: float, T_cmd: float) -> dict:
        s, e = self.state, self.params.engine
        case = _CASE_OF_MODE[s.mode]
        wdot, scale = 0.0, 1.0
        if s.mode == MODE_STARTING:
            wdot, scale = e.omega_rev / self.t_start, 1.0 / self.t_start
        elif s.mode == MODE_STOPPING:
            wdot, scale = -s.omega_stop0 / self.t_stop, 1.0 / self.t_stop
        elif s.mode == MODE_ON and self.options.steer:
            wdot = self._wdot_cmd
        if self._instant is not None:
            # every argument is a Python float: do_step, reset and load_dict make them so
            return instant(self._instant, case, s.omega_ce, T_cmd if case == ON2ON else 0.0, v, a, s.soc,
                           wdot, scale, self._grade)
        return evaluate(self.params, case, s.omega_ce, T_cmd if case == ON2ON else 0.0, v, a, s.soc,
                        self.options, wdot, scale, grade=self._grade)

    def _signals(self, v: float, a: float, T_cmd: float) -> dict:
        r = self._rates(v, a, T_cmd)
        if r["viol_pack_power"]:
            # the pack delivers its maximum V_oc^2/(4R) at I = V_oc/(2R); counted, not hidden
            r["current"] = r["voc"] / (2 * r["r_batt"])
            r["soc_dot"] = -r["current"] / self.params.battery.Q_pack
        r["P_batt_delivered"] = r["voc"] * r["current"] - r["r_batt"] * r["current"] ** 2
        return r

    # -- a communication step --------------------------------------------------------------
    def do_step(self, dt: float, v: float, a: float, engine_cmd: bool, T_cmd: float, omega_cmd: float = 0.0,
                grade: float = 0.0) -> bool:
        """Advance by ``dt`` with speed ``v + a (t - t_c)``; returns the ``feasible`` flag.

        ``grade`` is the road's angle over the step (rad, > 0 uphill; formulation §3), held
        constant over it like the acceleration.

        ``omega_cmd`` is the engine speed to reach at the end of the step (``speed_control =
        "command"`` only): a running engine goes there at a constant rate, from the point where
        it is running (after a start that ends inside the step).

        Raises :class:`StepError` for unusable inputs (NaN, infinite, negative speed or step) and
        when the state stops being finite (the engine ran away on the fold).
        """
        for name, val in (("step size", dt), ("vehicle speed", v), ("acceleration", a), ("engine torque", T_cmd),
                          ("engine speed command", omega_cmd), ("road grade", grade)):
            if not isinstance(val, (int, float)) or not math.isfinite(val):
                raise StepError(f"{name} = {val!r} at t = {self.state.t:g} s: expected a finite number")
        if dt < 0:
            raise StepError(f"step size {dt:g} s at t = {self.state.t:g} s: expected >= 0")
        if dt / self.h > MAX_INTERNAL_STEPS:
            raise StepError(f"step size {dt:g} s at t = {self.state.t:g} s is {dt / self.h:.3g} internal steps "
                            f"of h = {self.h:g} s, more than the {MAX_INTERNAL_STEPS:,} allowed per communication "
                            f"step (split it into several, or use a larger h)")
        if not abs(grade) < 0.5 * math.pi:
            raise StepError(f"road grade {grade:g} rad at t = {self.state.t:g} s: expected an angle within "
                            f"(-pi/2, pi/2)")
        if v < 0 or v + a * dt < -1e-9:
            raise StepError(f"vehicle speed {v:g} m/s (end of step {v + a * dt:g} m/s) at t = {self.state.t:g} s: "
                            f"expected >= 0")
        # floats from here on (an int would pass through the float-only model as an int)
        dt, v, a, T_cmd, omega_cmd = float(dt), float(v), float(a), float(T_cmd), float(omega_cmd)
        self._grade = float(grade)
        s = self.state
        t_c = s.t
        feasible, steered = True, False
        done = 0.0
        while dt - done > _EPS * max(1.0, dt):
            self._switch_mode(engine_cmd)
            seg = min(self.h, dt - done)
            left = self._mode_time_left()
            if left is not None and left < seg:
                seg = max(left, 0.0)
            vt = v + a * done
            steered = s.mode == MODE_ON and self.options.steer
            if steered:
                # constant rate to the command over what is left of the step; held for the
                # whole segment (Heun's second evaluation too): the speed path is a straight line
                self._wdot_cmd = (omega_cmd - s.omega_ce) / (dt - done)
            r = self._signals(vt, a, T_cmd)
            if r["T_miss"] > 0:
                s.trace_miss_s += seg
            feasible &= self._count(r, seg, t_c + done)
            if seg > 0:
                rates = _rates_of(r)
                if self.integrator == "heun":
                    # Heun (explicit trapezoid): the rates again at the Euler end of the segment,
                    # then the mean of both; second order where the rates are smooth
                    soc0, w0, timer0 = s.soc, s.omega_ce, s.mode_timer
                    s.soc += rates[0] * seg
                    s.omega_ce += rates[1] * seg
                    if s.mode in (MODE_STARTING, MODE_STOPPING):
                        s.mode_timer += seg
                    end = _rates_of(self._signals(vt + a * seg, a, T_cmd))
                    s.soc, s.omega_ce, s.mode_timer = soc0, w0, timer0
                    rates = tuple(0.5 * (x + y) for x, y in zip(rates, end))
                s.soc += rates[0] * seg
                s.omega_ce += rates[1] * seg
                s.fuel_g += rates[2] * seg
                s.distance_m += vt * seg + 0.5 * a * seg * seg
                s.e_chem_J += rates[3] * seg
                s.e_ohmic_J += rates[4] * seg
                s.e_batt_J += rates[5] * seg
                s.trace_miss_J += rates[6] * seg
                if s.mode in (MODE_STARTING, MODE_STOPPING):
                    s.mode_timer += seg
            done += seg
            self._finish_transition()
            if not (math.isfinite(s.soc) and math.isfinite(s.omega_ce)):
                raise StepError(f"state not finite at t = {t_c + done:g} s (engine speed {s.omega_ce!r}): "
                                f"the ON2ON equations ran away (fold)")
        if steered:
            s.omega_ce = float(omega_cmd)    # the command is reached (no rounding drift across steps)
        s.t = t_c + dt
        s.feasible = feasible
        self._switch_mode(engine_cmd)
        self.outputs = self._signals(v + a * dt, a, T_cmd)
        return feasible

    def _switch_mode(self, engine_cmd: bool) -> None:
        """off -> starting on command; on -> stopping on command off; a transition runs to its end."""
        s = self.state
        if s.mode == MODE_OFF and engine_cmd:
            s.mode, s.mode_timer, s.omega_ce = MODE_STARTING, 0.0, 0.0
        elif s.mode == MODE_ON and not engine_cmd:
            s.mode, s.mode_timer, s.omega_stop0 = MODE_STOPPING, 0.0, s.omega_ce

    def _mode_time_left(self) -> float | None:
        s = self.state
        if s.mode == MODE_STARTING:
            return self.t_start - s.mode_timer
        if s.mode == MODE_STOPPING:
            return self.t_stop - s.mode_timer
        return None

    def _finish_transition(self) -> None:
        s = self.state
        if s.mode == MODE_STARTING and s.mode_timer >= self.t_start - 1e-12:
            s.mode, s.mode_timer, s.omega_ce = MODE_ON, 0.0, self.params.engine.omega_rev
        elif s.mode == MODE_STOPPING and s.mode_timer >= self.t_stop - 1e-12:
            s.mode, s.mode_timer, s.omega_ce = MODE_OFF, 0.0, 0.0

    def _count(self, r: dict, seg: float, t: float) -> bool:
        s = self.state
        ok = True
        for c, key in VIOLATION_KEYS.items():
            bad = bool(r[key])
            if c == "engine_speed" and s.mode == MODE_STOPPING and s.mode_timer > 0:
                bad = False   # a stop is checked at its start (A.7); the spin-down passes 1000 rpm
            if bad:
                ok = False
                s.violation_time[c] += seg
                if not s.violated_now[c]:
                    self.log(f"t = {t:.3f} s: constraint '{c}' violated (mode {MODE_NAMES[s.mode]})")
            s.violated_now[c] = bad
        return ok

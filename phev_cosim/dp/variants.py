"""The DDP variants by name: each is one preset of the DDP's switches, defined once here.

A variant fixes the model switches that separate the thesis's one-second discrete model from the
continuous one (map look-ups, the two DDP-only artefacts, the speed a step is evaluated at;
formulation §6 and §9) and how the cost-to-go is read at a next state (nearest node, or the
level-set interpolation of formulation §7). ``validate``, ``bench``, ``solve`` and ``sweep`` take
variants by name; an explicit switch on the command line gives a derived variant
(:meth:`Variant.with_switches`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

from ..errors import InputError
from ..model.maps import LOOKUPS
from ..model.powertrain import ModelOptions

INTERPOLATIONS = ("nearest", "soc", "soc+omega")
#: the :class:`ModelOptions` fields a variant sets by name (a switch added to both is carried over)
_MODEL_FIELDS = frozenset(f.name for f in fields(ModelOptions))


@dataclass(frozen=True)
class Variant:
    """A named set of DDP switches: the formulation. The field defaults are the thesis's DDP.

    A variant is the only input that sets the switches of a DDP problem (:meth:`problem`,
    :meth:`options`) and, through ``validation.replay.fmu_switches``, the FMU's formulation
    parameters; nothing overrides them afterwards.

    Parameters
    ----------
    name : what reports call it
    lookup : efficiency and fuel map rule (``nearest``, ``matlab_star``, ``linear``)
    forced_start_soc_drop, standstill_ke_rule : the two DDP-only artefacts (formulation §6)
    mid_step_speed : evaluate a step at ``v + a dt / 2`` (formulation §9, gap cause 3)
    mid_step_engine_speed : book a start, a stop and a steered step at the mean of its two engine
        speeds, its limits checked at both ends (formulation §7, "Booking a step")
    interpolation : cost-to-go at a next state: ``nearest`` node, or level-set linear in ``soc``
        or in ``soc+omega`` (formulation §7)
    speed_steps : 0 for the thesis's ON2ON (the engine speed drifts with the vehicle); ``D > 0``
        for a steered engine speed, the next engine-speed node ``D`` nodes up or down at most
        (formulation §4 and §7, "Steered engine speed")
    trace_miss : where the powertrain cannot deliver the wheel torque, M/G2 saturates and the
        shortfall is charged and reported instead of the step being infeasible (formulation §6,
        "Trace miss")
    description : one line for ``--help`` and reports
    """

    name: str
    lookup: str = "nearest"
    forced_start_soc_drop: bool = True
    standstill_ke_rule: bool = True
    mid_step_speed: bool = False
    mid_step_engine_speed: bool = False
    interpolation: str = "nearest"
    speed_steps: int = 0
    trace_miss: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        if self.lookup not in LOOKUPS:
            raise ValueError(f"variant {self.name}: lookup expected one of {LOOKUPS}, got {self.lookup!r}")
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"variant {self.name}: interpolation expected one of {INTERPOLATIONS}, "
                             f"got {self.interpolation!r}")

    def options(self) -> ModelOptions:
        """The model switches of this variant: every field the two share, plus ``steer`` (a
        steered engine speed, ``speed_steps > 0``); the rest of :class:`ModelOptions` keeps its
        defaults. The only way a DDP problem gets its model switches."""
        shared = {f.name: getattr(self, f.name) for f in fields(self) if f.name in _MODEL_FIELDS}
        return ModelOptions(**shared, steer=self.speed_steps > 0)

    def problem(self, params, cycle, mesh=None):
        """The :class:`~phev_cosim.dp.problem.PHEVProblem` of this variant on ``cycle``."""
        from .problem import MeshSpec, PHEVProblem
        return PHEVProblem(params, cycle, MeshSpec() if mesh is None else mesh, self)

    def switches(self) -> dict:
        """The switch values, without name and description."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("name", "description")}

    def with_switches(self, **overrides) -> Variant:
        """This variant with some switches changed (``None`` leaves a switch as it is); a variant
        that differs from its preset is named after it, e.g. ``thesis (lookup=linear)``."""
        changed = {k: v for k, v in overrides.items() if v is not None and getattr(self, k) != v}
        if not changed:
            return self
        tag = ", ".join(f"{k}={v}" for k, v in sorted(changed.items()))
        return replace(self, name=f"{self.name} ({tag})", description=f"{self.name} with {tag}", **changed)

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def label(self) -> str:
        """A one-line account of the switches, for report headers."""
        if self.switches() == THESIS.switches():
            return "thesis variant: nearest look-ups, forced SOC drop at a start, standstill rule, start-of-step speeds"
        return (f"look-ups {self.lookup}, forced start drop {'on' if self.forced_start_soc_drop else 'off'}, "
                f"standstill rule {'on' if self.standstill_ke_rule else 'off'}, "
                f"{'mid-step' if self.mid_step_speed else 'start-of-step'} vehicle speed, "
                f"{'mid-step' if self.mid_step_engine_speed else 'start-of-step'} engine speed, cost-to-go "
                + ("nearest node" if self.interpolation == "nearest"
                   else f"level-set interpolated in {self.interpolation}")
                + (f", engine speed steered by up to {self.speed_steps} nodes per step" if self.speed_steps
                   else ", engine speed drifting (thesis ON2ON)")
                + (", trace miss where the powertrain cannot deliver" if self.trace_miss else ""))


THESIS = Variant("thesis", description="the thesis's DDP: nearest look-ups and nodes, both DDP-only artefacts, "
                                       "start-of-step speeds")
ENERGY = Variant("energy", mid_step_speed=True,
                 description="the thesis's DDP with each step evaluated at mid-step speed (energy-consistent)")
INTERP = Variant("interp", lookup="linear", forced_start_soc_drop=False, standstill_ke_rule=False,
                 mid_step_speed=True, mid_step_engine_speed=True, interpolation="soc",
                 description="level-set interpolation in SOC, mid-step vehicle and engine speeds, linear look-ups, "
                             "no DDP-only artefacts")

#: how far a steered engine speed may move per step, in engine-speed nodes (docs/validation.md
#: says how it was chosen)
STEER_SPEED_STEPS = 2
STEER = replace(INTERP, name="steer", speed_steps=STEER_SPEED_STEPS, trace_miss=True,
                description="interp with a steered engine speed (M/G1 holds or moves it, the next engine-speed node "
                            f"within {STEER_SPEED_STEPS} of the present one) and trace miss where the powertrain "
                            "cannot deliver")

#: the variant the documentation recommends for general use (docs/validation.md says why)
RECOMMENDED = replace(STEER, name="recommended",
                      description="the variant recommended for general use: currently steer (" + STEER.description + ")")

VARIANTS: dict[str, Variant] = {v.name: v for v in (THESIS, ENERGY, INTERP, STEER, RECOMMENDED)}


def variant(name: str | Variant) -> Variant:
    """A variant by name (a :class:`Variant` is returned as it is)."""
    if isinstance(name, Variant):
        return name
    if name not in VARIANTS:
        raise InputError(f"variant {name!r}: expected one of {', '.join(VARIANTS)}")
    return VARIANTS[name]

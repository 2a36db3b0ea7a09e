"""The DDP variants ``validate`` and ``bench`` offer, by name (docs/validation.md, issue 8).

Each is a preset of the DDP switches; on the command line an explicit switch adds to it.
"""
from __future__ import annotations

from .powertrain import ModelOptions

#: switch values that differ from the thesis's (the thesis variant changes nothing)
VARIANTS: dict[str, dict] = {
    "thesis": {},
    "energy": {"mid_step_speed": True},
    "interp": {"interpolation": "soc", "mid_step_speed": True, "lookup": "linear",
               "forced_start_soc_drop": False, "standstill_ke_rule": False},
}

THESIS_SWITCHES = {"lookup": "nearest", "forced_start_soc_drop": True, "standstill_ke_rule": True,
                   "mid_step_speed": False, "interpolation": "nearest"}


def switches(variant: str, **overrides) -> dict:
    """The full switch set of ``variant``, then ``overrides`` (those not None) on top."""
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {tuple(VARIANTS)}, got {variant!r}")
    o = {**THESIS_SWITCHES, **VARIANTS[variant]}
    o.update({k: v for k, v in overrides.items() if v is not None})
    return o


def model_options(sw: dict) -> tuple[ModelOptions, str]:
    """``ModelOptions`` and the interpolation mode of a switch set."""
    return (ModelOptions.thesis(lookup=sw["lookup"], forced_start_soc_drop=sw["forced_start_soc_drop"],
                                standstill_ke_rule=sw["standstill_ke_rule"], mid_step_speed=sw["mid_step_speed"]),
            sw["interpolation"])

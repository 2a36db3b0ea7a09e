"""The recommended DDP on the harshest phase of the European type-approval cycle: WLTC class 3b's
extra-high phase (t = 1470-1800 s, up to 131 km/h, then the 13.8 m/s deceleration at which the
thesis's drifting engine speed has no feasible input at all), validated against the FMU."""
import pytest

from phev_cosim import load_cycle
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.validation.validate import ValidationConfig, gaps, run_validation

#: the target, as stated for the recommended variant (docs/validation.md): SOC depletion from 0.8
#: and charge-corrected fuel from 0.3 each within 1% of the FMU, FMU violation time outside trace
#: miss at most 2 s
GAP_PCT = 1.0
VIOLATION_S = 2.0


@pytest.fixture(scope="module")
def extra_high(tmp_path_factory):
    d = tmp_path_factory.mktemp("wltc")
    cyc = load_cycle("wltc_3b").window(1470, 1800)
    f = d / "wltc_3b_extra_high.csv"
    f.write_text("time_s,speed_mps\n" + "".join(f"{i},{float(v)!r}\n" for i, v in enumerate(cyc.speed)))
    cfg = ValidationConfig(cycle=str(f), soc_points=(221,), workers=2, cache_dir=str(d / "cache"),
                           variants=(VARIANTS["recommended"], VARIANTS["interp"]), h_check="all")
    df, _, _ = run_validation(cfg, progress=False, log=lambda m: None)
    return df, gaps(df)


def test_thesis_style_drift_has_no_feasible_path(extra_high):
    """Without a steered engine speed the phase cannot be driven (the reason for the new variant)."""
    df, _ = extra_high
    assert not df[df["variant"] == "interp"]["ddp_feasible"].any()


def test_recommended_is_feasible_and_within_tolerance(extra_high):
    df, g = extra_high
    rec = df[df["variant"] == "recommended"].set_index("soc0")
    for s0 in (0.8, 0.3):
        r = rec.loc[s0]
        assert bool(r["ddp_feasible"]), (s0, r["ddp_no_path"])
        assert r["fmu_violation_total_s"] <= VIOLATION_S, (s0, r["fmu_violation_s"])
        assert bool(r["h_converged"]), s0
    h = g[g["variant"] == "recommended"].iloc[0]
    assert abs(h["depletion_gap_pct"]) <= GAP_PCT, h.to_dict()
    assert abs(h["cc_fuel_gap_pct"]) <= GAP_PCT, h.to_dict()

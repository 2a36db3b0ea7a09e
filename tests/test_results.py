"""A validation run's typed result and what is derived from results once: the h check's
tri-state, gaps (the same in validate's headline and in compare) and fuel economy."""
import json
import math

import numpy as np
import pandas as pd
import pytest

from phev_cosim.model.params import mpg
from phev_cosim.reports.compare import compare
from phev_cosim.validation.results import HCheck, RunResult, all_converged, h_status, h_word
from phev_cosim.validation.validate import gaps


def test_h_status_is_one_tri_state():
    for v, want in ((True, True), (np.bool_(False), False), (None, None), (float("nan"), None),
                    (np.float64("nan"), None), (1.0, True), (0.0, False)):
        assert h_status(v) is want
    assert [h_word(v) for v in (True, False, None)] == ["yes", "no", "not checked"]
    assert all_converged([None, np.nan]) is None
    assert all_converged([True, None]) is True and all_converged([True, False, None]) is False


def test_mpg():
    assert mpg(10.0, 2.0) == 5.0 and mpg(10.0, 0.0) == math.inf


def _summary(dep, cc):
    return {"fmu_soc_depletion": dep, "fmu_cc_fuel_gal": cc}


def test_run_result_row():
    # by hand: 2h changes depletion by 0.001 (< 0.002) and fuel by 2% (> 1%): not converged
    check = HCheck.of(_summary(0.300, 0.100), _summary(0.301, 0.102), 3.0)
    assert check.change_soc == pytest.approx(0.001) and check.change_cc_fuel == pytest.approx(0.02)
    r = RunResult("thesis", 41, 0.01, {"soc0": 0.8, "fmu_soc_depletion": 0.3}, 0.0, False, check, 5.0, True)
    row = r.to_dict()
    assert row["h_converged"] is False and r.h_converged is False
    # a replay that took no measurable time is still not a cached one: the flag is explicit
    assert row["replay_cached"] is False and row["replay_s"] == 0.0
    assert list(row)[:4] == ["variant", "soc_points", "d_soc", "soc0"]
    assert list(row)[-2:] == ["solve_s", "solve_cached"]
    unchecked = RunResult("thesis", 41, 0.01, {"soc0": 0.8}, 1.0, True).to_dict()
    assert unchecked["h_converged"] is None and np.isnan(unchecked["h_change_soc"])
    assert "fmu_soc_depletion_2h" not in unchecked


def _run(variant, n, soc0, ddp_dep, fmu_dep, ddp_cc, fmu_cc, feasible=True):
    return {"variant": variant, "soc_points": n, "soc0": soc0, "ddp_soc_depletion": ddp_dep,
            "fmu_soc_depletion": fmu_dep, "ddp_cc_fuel_gal": ddp_cc, "fmu_cc_fuel_gal": fmu_cc,
            "ddp_mpg": 1.0, "fmu_mpg": 1.0, "ddp_feasible": feasible, "h_converged": None,
            "fmu_violation_total_s": 0.0, "fold_s": 0.0, "ddp_engine_starts": 1, "fmu_engine_starts": 1,
            "fallback_steps": 0, "solve_s": 1.0, "solve_cached": False}


def test_compare_reads_the_gaps_validate_computes(tmp_path):
    runs = [_run("thesis", 41, 0.8, 0.22, 0.20, 0.5, 0.5), _run("thesis", 41, 0.3, 0.01, 0.01, 0.33, 0.30),
            _run("steer", 41, 0.8, 0.20, 0.20, 0.5, 0.5), _run("steer", 41, 0.3, 0.0, 0.0, 9.9, 0.30, feasible=False)]
    (tmp_path / "results.json").write_text(json.dumps({"config": {"cycle": "udds"}, "runs": runs}))
    g = gaps(pd.DataFrame(runs)).set_index("variant")
    c = compare([tmp_path]).set_index("variant")
    # by hand: depletion 0.22 vs 0.20 is +10%, fuel 0.33 vs 0.30 is +10%; no path: no fuel gap
    assert g.loc["thesis", "depletion_gap_pct"] == pytest.approx(10.0)
    assert g.loc["thesis", "cc_fuel_gap_pct"] == pytest.approx(10.0)
    assert np.isnan(g.loc["steer", "cc_fuel_gap_pct"]) and g.loc["steer", "depletion_gap_pct"] == 0.0
    for col in ("depletion_gap_pct", "cc_fuel_gap_pct"):
        assert np.array_equal(c[col].to_numpy(), g[col].to_numpy(), equal_nan=True)

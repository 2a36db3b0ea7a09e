"""A validation run's typed result and what is derived from results once: the h check's
tri-state, gaps (the same in validate's headline and in compare) and fuel economy."""
import json
import math

import numpy as np
import pandas as pd
import pytest

from phev_cosim.errors import InputError
from phev_cosim.model.params import mpg
from phev_cosim.reports.compare import compare, load_report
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
    return {"fmu_soc_depletion": dep, "fmu_cc_fuel_g": cc}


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
            "fmu_soc_depletion": fmu_dep, "ddp_cc_fuel_g": ddp_cc, "fmu_cc_fuel_g": fmu_cc,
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


#: US gallons per gram by hand from formulation §2 (``gal = g / 1000 / rho_fuel * 264.172``)
GAL_PER_G = 264.172 / 1000 / 737.22


def _in_gallons(row):
    """The row as a results file written before fuel was a mass held it: fuel fields in US gal."""
    out = {}
    for k, v in row.items():
        if k.endswith("_fuel_g") or k.endswith("_fuel_g_2h"):
            k, v = k.replace("_fuel_g", "_fuel_gal"), v * GAL_PER_G
        out[k] = v
    return out


def test_compare_reads_a_report_with_fuel_in_gallons(tmp_path):
    """A results.json of the older format (fuel in US gal) is read, its fuel converted to grams
    once on load: the same table as the report in grams, to rounding of the conversion."""
    runs = [_run("thesis", 41, 0.8, 0.22, 0.20, 500.0, 400.0), _run("thesis", 41, 0.3, 0.01, 0.01, 110.0, 100.0)]
    for r in runs:
        r.update({"ddp_fuel_g": r["ddp_cc_fuel_g"] - 7.0, "fmu_fuel_g": r["fmu_cc_fuel_g"] - 5.0,
                  "fmu_cc_fuel_g_2h": r["fmu_cc_fuel_g"] * 1.001})
    new, old = tmp_path / "new", tmp_path / "old"
    for folder, rows in ((new, runs), (old, [_in_gallons(r) for r in runs])):
        folder.mkdir()
        (folder / "results.json").write_text(json.dumps({"config": {"cycle": "udds", "params": None}, "runs": rows}))
    assert "ddp_cc_fuel_gal" in json.loads((old / "results.json").read_text())["runs"][0]
    _, loaded = load_report(old)
    assert not [c for c in loaded.columns if c.endswith("_gal") or c.endswith("_gal_2h")]
    for col, want in (("ddp_fuel_g", [493.0, 103.0]), ("fmu_fuel_g", [395.0, 95.0]), ("ddp_cc_fuel_g", [500.0, 110.0]),
                      ("fmu_cc_fuel_g", [400.0, 100.0]), ("fmu_cc_fuel_g_2h", [400.4, 100.1])):
        assert loaded[col].tolist() == pytest.approx(want, rel=1e-6), col   # 264.172: six digits
    c_new, c_old = compare([new]).iloc[0], compare([old]).iloc[0]
    for c in (c_new, c_old):          # by hand: 110 g vs 100 g, depletion 0.22 vs 0.20
        assert c["cc_fuel_gap_pct"] == pytest.approx(10.0, rel=1e-9)
        assert c["depletion_gap_pct"] == pytest.approx(10.0, rel=1e-9)
        assert (c["ddp_cc_fuel_g"], c["fmu_cc_fuel_g"]) == pytest.approx((110.0, 100.0), rel=1e-6)
    # an old report whose vehicle file is gone cannot be converted: refused in one line naming both
    gone = tmp_path / "gone"
    gone.mkdir()
    (gone / "results.json").write_text(json.dumps({"config": {"cycle": "udds", "params": str(tmp_path / "car.json")},
                                                   "runs": [_in_gallons(r) for r in runs]}))
    with pytest.raises(InputError, match=r"gone/results.json: fuel in gallons.*car.json: cannot read") as e:
        compare([gone])
    assert "\n" not in str(e.value)


def test_compare_two_reports_of_the_same_runs(tmp_path):
    """Two reports of the same cycle, variants and mesh (before and after a change): one row
    each, and each solve-time ratio against the thesis variant of its own report (by hand)."""
    from phev_cosim.reports.compare import compare_markdown
    folders = []
    for name, t_thesis, t_steer in (("before", 2.0, 10.0), ("after", 1.0, 3.0)):
        runs = [_run(v, 41, s, 0.2, 0.2, 0.3, 0.3) for v in ("thesis", "steer") for s in (0.8, 0.3)]
        for r in runs:
            r["solve_s"] = t_thesis if r["variant"] == "thesis" else t_steer
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps({"config": {"cycle": "udds"}, "runs": runs}))
        folders.append(tmp_path / name)
    c = compare(folders)
    steer = c[c["variant"] == "steer"].set_index("report")["solve_ratio"]
    assert len(c) == 4 and steer[str(folders[0])] == pytest.approx(5.0) and steer[str(folders[1])] == pytest.approx(3.0)
    md = compare_markdown(c, "compare before after")
    assert f"| {folders[0]} | udds | steer |" in md and f"| {folders[1]} | udds | steer |" in md

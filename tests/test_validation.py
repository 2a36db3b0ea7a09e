"""The main job end to end: DDP vs FMU on the full UDDS (coarsest and densest mesh) and the CLI.

Tolerances come from the measured run in docs/validation.md plus a stated margin, so a
regression in either the DDP or the FMU fails them.
"""
import json

import pandas as pd
import pytest

from phev_cosim.cli import main
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.validation.validate import ValidationConfig, gaps, run_validation

# Measured (docs/validation.md, 2-core machine, thesis variant, closed loop, h = 0.01 s):
# 1621 points: depletion gap -7.3 %, charge-corrected fuel gap -41.1 %; 221 points: mpg 7.10x FMU.
DENSE_DEPLETION_TOL = 7.3 + 3.0         # percent: measured + 3 points
DENSE_CC_FUEL_TOL = 41.1 + 5.0          # measured + 5 points
COARSE_MPG_FACTOR_MIN = 5.0             # measured 7.10


def _quiet(msg):
    pass


@pytest.fixture(scope="module")
def udds_validation(tmp_path_factory):
    d = tmp_path_factory.mktemp("val")
    cfg = ValidationConfig(soc_points=(221, 1621), variants=(VARIANTS["thesis"],), workers=2,
                           cache_dir=str(d / "cache"), h_check="ends")
    df, _, _ = run_validation(cfg, progress=False, log=_quiet)
    return df, gaps(df)


def test_densest_mesh_within_tolerance(udds_validation):
    df, g = udds_validation
    dense = g[g["soc_points"] == 1621].iloc[0]
    assert abs(dense["depletion_gap_pct"]) <= DENSE_DEPLETION_TOL
    assert abs(dense["cc_fuel_gap_pct"]) <= DENSE_CC_FUEL_TOL


def test_replay_convergence_in_h_is_checked(udds_validation):
    """From 0.8 the densest replay is converged in h (EV driving does not hinge on node
    boundaries). From 0.3 it measured not converged (9.4% change in charge-corrected fuel from 2h
    to h: the closed loop flips decisions where the FMU state crosses a node boundary); that is
    reported, not asserted, here: docs/validation.md."""
    df, _ = udds_validation
    d = df[df["soc_points"] == 1621].set_index("soc0")
    assert bool(d.loc[0.8, "h_converged"]) and d.loc[0.8, "h_change_soc"] < 0.002
    assert d.loc[0.8, "fmu_soc_depletion_2h"] == pytest.approx(d.loc[0.8, "fmu_soc_depletion"], abs=0.002)
    for s0 in (0.8, 0.3):
        r = d.loc[s0]
        assert bool(r["h_converged"]) == (r["h_change_soc"] < 0.002 and r["h_change_cc_fuel"] < 0.01)


def test_coarse_mesh_overpredicts_fuel_economy(udds_validation):
    """The thesis's finding, now confirmed by the FMU: a coarse SOC mesh finds free energy."""
    _, g = udds_validation
    coarse = g[g["soc_points"] == 221].iloc[0]
    assert coarse["ddp_mpg"] / coarse["fmu_mpg"] >= COARSE_MPG_FACTOR_MIN
    assert coarse["ddp_depletion"] < coarse["fmu_depletion"]      # it hides discharge


def test_gap_shrinks_with_the_mesh(udds_validation):
    _, g = udds_validation
    by = g.set_index("soc_points")
    assert abs(by.loc[1621, "depletion_gap_pct"]) < abs(by.loc[221, "depletion_gap_pct"])
    assert abs(by.loc[1621, "cc_fuel_gap_pct"]) < abs(by.loc[221, "cc_fuel_gap_pct"])


def _short_cycle(tmp_path):
    cyc = tmp_path / "short.csv"
    rows = ["time_s,speed_mps"] + [f"{t},{min(t, 40) * 0.3 if t < 80 else max(0.0, 12 - (t - 80) * 0.3)}"
                                   for t in range(121)]
    cyc.write_text("\n".join(rows) + "\n")
    return cyc


def test_cli_report_holds_both_variants_and_exit_codes(tmp_path, capsys):
    cyc = _short_cycle(tmp_path)
    base = ["validate", "--cycle", str(cyc), "--soc-points", "41,81", "--out", str(tmp_path / "rep"),
            "--cache-dir", str(tmp_path / "cache"), "--workers", "2", "--no-progress", "--h", "0.05"]
    assert main(base) == 0
    rep = tmp_path / "rep"
    assert not any(r["replay_cached"] for r in json.loads((rep / "results.json").read_text())["runs"])
    for f in ("report.md", "results.csv", "results.json", "gaps.png", "convergence.png",
              "trajectory_thesis_41_soc80.png", "trajectory_recommended_81_soc30.png"):
        assert (rep / f).exists(), f
    res = json.loads((rep / "results.json").read_text())
    # by default both the thesis's DDP and the recommended one, side by side
    assert {r["variant"] for r in res["runs"]} == {"thesis", "recommended"} and len(res["runs"]) == 8
    head = {(r["variant"], r["soc_points"]) for r in res["headline"]}
    assert head == {(v, n) for v in ("thesis", "recommended") for n in (41, 81)}
    text = (rep / "report.md").read_text()
    assert "| 41 | thesis |" in text and "| 41 | recommended |" in text
    # the trajectory figure drawn while the workers ran is the one the report draws itself
    from phev_cosim.reports.report import trajectory_png
    t = {k: pd.read_csv(rep / f"{k if k == 'ddp' else 'replay'}_thesis_41_soc80.csv") for k in ("fmu", "ddp")}
    cfg = ValidationConfig(cycle=str(cyc))
    assert trajectory_png(cfg, "thesis", 41, 0.8, t) == (rep / "trajectory_thesis_41_soc80.png").read_bytes()
    out = capsys.readouterr().out
    assert "recommended" in out and "%" in out                      # stdout gaps are in percent
    # a second run takes solutions and replays from the cache
    assert main(base + ["--tolerance", "1000"]) == 0
    res = json.loads((rep / "results.json").read_text())
    assert res["timing"]["solves_run"] == 0 and res["timing"]["replays_run"] == 0
    assert all(r["solve_cached"] and r["replay_cached"] for r in res["runs"])
    # the tolerance decides the exit code (one cached mesh and variant suffice to show it)
    one_mesh = [a if a != "41,81" else "41" for a in base]
    assert main(one_mesh + ["--variant", "recommended", "--tolerance", "0"]) == 1


def test_report_says_not_checked_where_no_check_ran(tmp_path):
    cyc = _short_cycle(tmp_path)
    assert main(["validate", "--cycle", str(cyc), "--soc-points", "41", "--variant", "thesis", "--h-check", "none",
                 "--out", str(tmp_path / "rep"), "--cache-dir", str(tmp_path / "cache"), "--workers", "1",
                 "--no-progress", "--h", "0.05"]) == 0
    text = (tmp_path / "rep" / "report.md").read_text()
    table = text[text.index("## Headline gaps"):text.index("## Terms")]
    assert "not checked" in table and "converged" not in table.replace("not checked", "")
    runs = json.loads((tmp_path / "rep" / "results.json").read_text())["runs"]
    assert all(r["h_converged"] is None for r in runs)


def test_energy_consistent_variant_closes_the_soc_gap(tmp_path):
    """The best variant so far (mid-step evaluation, `--variant energy`) at 1621 points: measured
    depletion gap from 0.8 +1.4% (thesis variant -7.3%) and largest SOC gap over time 0.005
    (thesis 0.0195); asserted with 2 points and 0.005 of margin."""
    cfg = ValidationConfig(soc_points=(1621,), soc0s=(0.8,), workers=1, cache_dir=str(tmp_path / "cache"),
                           variants=(VARIANTS["energy"],), h_check="none")
    df, _, _ = run_validation(cfg, progress=False, log=_quiet)
    r = df.iloc[0]
    gap = r["ddp_soc_depletion"] / r["fmu_soc_depletion"] - 1
    assert abs(gap) <= 0.014 + 0.02
    assert r["max_soc_gap"] <= 0.005 + 0.005


@pytest.fixture(scope="module")
def interp_validation(tmp_path_factory):
    d = tmp_path_factory.mktemp("val_interp")
    cfg = ValidationConfig(soc_points=(421, 621), workers=2, cache_dir=str(d / "cache"), h_check="ends",
                           variants=(VARIANTS["interp"],))
    df, _, _ = run_validation(cfg, progress=False, log=_quiet)
    return df, gaps(df)


def test_interp_variant_meets_its_target(interp_validation):
    """The interp variant's target, asserted as stated (not from a measurement): at 621 SOC
    points, the DDP's SOC depletion from 0.8 and its charge-corrected fuel from 0.3 each within
    5% of the FMU's (closed loop, the FMU's default Heun integrator at h = 0.1 s). Measured
    (docs/validation.md): -1.3% and -3.0% at 621 points; at 421 points the fuel gap is -7.0%
    (the closed loop starts the engine 9 times where the DDP planned 5), which the first FMU's
    Euler integrator at 0.01 s, not converged there, had reported as -3.4%."""
    df, g = interp_validation
    r = g[g["soc_points"] == 621].iloc[0]
    assert r["ddp_feasible"]
    assert abs(r["depletion_gap_pct"]) <= 5.0 and abs(r["cc_fuel_gap_pct"]) <= 5.0
    assert g[g["soc_points"] == 421].iloc[0]["ddp_feasible"]
    d = df[df["soc_points"] == 621].set_index("soc0")
    for s0 in (0.8, 0.3):                         # and the replays behind it are converged in h
        assert bool(d.loc[s0, "h_converged"]), s0
    # the replayed engine stays off the fold: the thesis variant's replay from 0.8 spends 77 s
    # on it (docs/validation.md); this one measured under 2 s from 0.8 and none from 0.3
    assert d.loc[0.8, "fold_s"] <= 10.0 and d.loc[0.3, "fold_s"] == 0.0


def test_bench_smoke(tmp_path):
    """The benchmark runs every variant on both engines and writes its table; no timing asserted."""
    import pandas as pd
    assert main(["bench", "--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    df = pd.read_csv(tmp_path / "bench.csv")
    assert set(df["variant"]) == {"thesis", "interp", "interp (interpolation=soc+omega)", "steer"}
    assert set(df["engine"]) == {"numba", "numpy"}
    th = df[(df["variant"] == "thesis") & (df["engine"] == "numba")]
    assert (th["ratio_to_thesis"] == 1.0).all() and (df["solve_s"] > 0).all()
    numba = df[df["engine"] == "numba"]
    assert ((numba["pruned_share"] > 0) & (numba["pruned_share"] < 1)).all()     # the kernels prune
    assert (df[df["engine"] == "numpy"]["pruned_share"] == 0).all()             # the array method does not
    assert (df["floor_ns_per_element"] > 0).all() and (df["peak_rss_MiB"] > 0).all()
    assert "floor micro-kernel" in (tmp_path / "bench.md").read_text().lower()

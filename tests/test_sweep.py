"""Sweeps: the Dask executor (LocalCluster, two worker processes) gives the local executor's
results; a failed run is reported with its parameters while the others finish; resume skips."""
import json

import pandas as pd
import pytest

from phev_cosim.cli import main
from phev_cosim.validation.sweep import SweepError, load_sweep, run_sweep
from phev_cosim.validation.validate import ValidationConfig


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    cyc = d / "short.csv"
    rows = ["time_s,speed_mps"] + [f"{t},{min(t, 40) * 0.3 if t < 80 else max(0.0, 12 - (t - 80) * 0.3)}"
                                   for t in range(121)]
    cyc.write_text("\n".join(rows) + "\n")
    f = d / "sweep.toml"
    f.write_text(f'''
[sweep]
cycles = ["{cyc}"]
soc_points = [41, 81]
soc0 = [0.8, 0.3]
h = 0.05

[[overrides]]
name = "heavy"
"vehicle.m" = 1900.0

[[overrides]]
name = "broken"
"vehicle.m" = -5.0
''')
    return d, f


def _key(df):
    cols = ["run_id", "soc0", "ddp_fuel_g", "fmu_fuel_g", "fmu_soc_final", "ddp_soc_final"]
    return df[cols].sort_values(["run_id", "soc0"]).reset_index(drop=True)


def test_dask_equals_local_and_failures_reported(sweep_file):
    d, f = sweep_file
    base = ValidationConfig(cache_dir=str(d / "cache"))
    runs = load_sweep(f, base)
    assert len(runs) == 6
    local, fail_l, skipped = run_sweep(runs, d / "local", "local", workers=1, progress=False)
    dask, fail_d, _ = run_sweep(runs, d / "dask", "dask", workers=2, progress=False)
    assert skipped == 0
    assert len(local) == 8 and len(dask) == 8                       # 4 good runs x 2 SOC_0
    pd.testing.assert_frame_equal(_key(local), _key(dask), check_exact=True)
    for fails in (fail_l, fail_d):
        assert sorted((x["vehicle"], x["soc_points"]) for x in fails) == [("broken", 41), ("broken", 81)]
        assert all(x["run_id"].startswith(f"short_{x['soc_points']}_broken_recommended_") for x in fails)
        assert all("vehicle.m" in x["error"] and x["overrides"] == {"vehicle.m": -5.0} for x in fails)
    heavy = local[local["vehicle"] == "heavy"]["fmu_fuel_g"].sum()
    light = local[local["vehicle"] == "base"]["fmu_fuel_g"].sum()
    assert heavy != light                                           # the override reached the FMU and the DDP
    # resume: the finished runs are skipped, only the broken ones are tried again
    again, fail_again, skipped2 = run_sweep(runs, d / "local", "local", workers=1, progress=False)
    assert skipped2 == 4 and len(fail_again) == 2
    pd.testing.assert_frame_equal(_key(again), _key(local))


def test_sweep_cli_and_bad_file(sweep_file, tmp_path):
    d, f = sweep_file
    assert main(["sweep", str(f), "--out", str(d / "local"), "--cache-dir", str(d / "cache"),
                 "--workers", "1", "--no-progress"]) == 1            # the broken variant fails
    assert json.loads((d / "local" / "failed.json").read_text())
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\nsoc_points = 'many'\n")
    with pytest.raises(SweepError, match="bad.toml: sweep.soc_points"):
        load_sweep(bad, ValidationConfig())
    assert main(["sweep", str(bad)]) == 2


def test_run_id_covers_what_changes_the_result(sweep_file, tmp_path):
    """Changing SOC_0, h or the replay mode gives other run ids, so a resume never reuses an old
    result for a changed setting; a damaged run file is set aside and the run done again."""
    d, f = sweep_file
    base = ValidationConfig(cache_dir=str(d / "cache"))
    ids = {r.run_id for r in load_sweep(f, base)}
    text = f.read_text()
    for old, new in (("soc0 = [0.8, 0.3]", "soc0 = [0.8, 0.4]"), ("h = 0.05", "h = 0.04")):
        g = tmp_path / "changed.toml"
        g.write_text(text.replace(old, new))
        assert not ids & {r.run_id for r in load_sweep(g, base)}, new
    runs = [r for r in load_sweep(f, base) if r.vehicle == "base"][:1]
    out = tmp_path / "sw"
    first, _, _ = run_sweep(runs, out, "local", workers=1, progress=False, log=lambda m: None)
    (out / "runs" / f"{runs[0].run_id}.json").write_text('{"truncated": ')
    warnings = []
    again, _, skipped = run_sweep(runs, out, "local", workers=1, progress=False, log=warnings.append)
    assert skipped == 0 and any(runs[0].run_id in w and "set aside" in w for w in warnings)
    pd.testing.assert_frame_equal(_key(first), _key(again))
    # one digit changed inside a valid run file: it fails its checksum and is done again
    path = out / "runs" / f"{runs[0].run_id}.json"
    d = json.loads(path.read_text())
    soc = d["rows"][0]["fmu_soc_final"]
    path.write_text(path.read_text().replace(repr(soc), repr(round(soc + 0.07, 6)), 1))
    assert json.loads(path.read_text())["rows"][0]["fmu_soc_final"] != soc      # the edit took
    warnings = []
    third, _, skipped = run_sweep(runs, out, "local", workers=1, progress=False, log=warnings.append)
    assert skipped == 0 and any(str(path) in w and "checksum" in w for w in warnings), warnings
    pd.testing.assert_frame_equal(_key(first), _key(third))


def test_run_id_hashes_the_content_of_input_files(sweep_file, tmp_path):
    """A vehicle JSON or a cycle CSV edited in place (same path) gives other run ids; an
    identical copy under another path gives the same ids."""
    from phev_cosim.model.params import load_params
    d, f = sweep_file
    veh = tmp_path / "car.json"
    raw = load_params().raw
    veh.write_text(json.dumps(raw))
    cyc = tmp_path / "short.csv"
    cyc.write_text((d / "short.csv").read_text())
    g = tmp_path / "s.toml"
    g.write_text(f.read_text().replace(str(d / "short.csv"), str(cyc)))
    base = ValidationConfig(params=str(veh), cache_dir=str(tmp_path / "cache"))
    ids = [r.run_id for r in load_sweep(g, base)]
    copy = tmp_path / "copy.json"
    copy.write_text(veh.read_text())
    assert [r.run_id for r in load_sweep(g, ValidationConfig(params=str(copy)))] == ids
    raw["vehicle"]["m"]["value"] += 400.0                              # edited in place
    veh.write_text(json.dumps(raw))
    heavier = [r.run_id for r in load_sweep(g, base)]
    assert not set(ids) & set(heavier)
    assert "\n10,3.0\n" in cyc.read_text()
    cyc.write_text(cyc.read_text().replace("\n10,3.0\n", "\n10,3.5\n"))    # one speed edited in place
    assert not set(heavier) & {r.run_id for r in load_sweep(g, base)}


def test_resume_reads_a_run_file_with_fuel_in_gallons(sweep_file, tmp_path):
    """A run file written before fuel was a mass (fuel in US gal) still counts as done: it is
    skipped, and its fuel is in grams in the results, converted once on load."""
    from phev_cosim.io import dumps_checked
    d, f = sweep_file
    run = [r for r in load_sweep(f, ValidationConfig(cache_dir=str(d / "cache"))) if r.vehicle == "heavy"][0]
    gal_per_g = 264.172 / 1000 / 737.22                     # formulation §2, by hand
    rows = [{"variant": run.variant.name, "soc_points": run.n_s, "soc0": s0, "ddp_fuel_gal": g * gal_per_g,
             "fmu_fuel_gal": (g + 1.0) * gal_per_g, "ddp_cc_fuel_gal": (g + 2.0) * gal_per_g,
             "fmu_cc_fuel_gal": (g + 3.0) * gal_per_g, "fmu_soc_final": 0.5, "ddp_mpg": 90.0}
            for s0, g in ((0.8, 20.0), (0.3, 40.0))]
    out = tmp_path / "sw"
    (out / "runs").mkdir(parents=True)
    (out / "runs" / f"{run.run_id}.json").write_text(dumps_checked({**run.describe(), "rows": rows, "wall_s": 1.0}))
    df, failures, skipped = run_sweep([run], out, "local", workers=1, progress=False, log=lambda m: None)
    assert skipped == 1 and not failures
    assert not [c for c in df.columns if "_gal" in c]
    assert df["ddp_fuel_g"].tolist() == pytest.approx([20.0, 40.0], rel=1e-6)
    assert df["fmu_cc_fuel_g"].tolist() == pytest.approx([23.0, 43.0], rel=1e-6)
    assert df["ddp_mpg"].tolist() == [90.0, 90.0] and df["fmu_soc_final"].tolist() == [0.5, 0.5]
    assert "ddp_fuel_g" in pd.read_csv(out / "results.csv").columns

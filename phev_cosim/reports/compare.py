"""One table over several validation reports: variant x SOC mesh -> prediction, FMU, gap.

Reads the ``results.json`` that ``validate`` writes into each report folder and, optionally, the
``bench.csv`` of ``python -m phev_cosim bench`` for like-for-like solve times. A report written
before fuel was a mass (its fuel in US gallons) is read too, converted to grams on load.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..validation.results import GALLON_FIELDS, h_word, row_in_grams
from ..validation.validate import ValidationConfig, gaps, load_vehicle


def _label(cfg: dict, variant: str) -> str:
    """A short name for one DDP of a report: its variant, and what differs from the defaults."""
    parts = [variant]
    if cfg.get("n_w", 50) != 50:
        parts.append(f"n_w = {cfg['n_w']}")
    if cfg.get("mode", "closed") != "closed":
        parts.append(f"{cfg['mode']} loop")
    return ", ".join(parts)


def load_report(folder: str | Path) -> tuple[dict, pd.DataFrame]:
    """A report's config and runs, fuel in grams whichever format wrote them
    (:func:`~phev_cosim.validation.results.row_in_grams`)."""
    path = Path(folder) / "results.json"
    try:
        d = json.loads(path.read_text())
        cfg, runs = d["config"], d["runs"]
        old = any(k in r for r in runs for k in GALLON_FIELDS)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise InputError(f"{path}: not a validate report ({type(e).__name__}: {e})") from None
    if old:       # fuel in US gallons: converted with the conversion of the report's own vehicle
        vehicle = ValidationConfig(params=cfg.get("params"),
                                   param_overrides=tuple(tuple(o) for o in cfg.get("param_overrides", ())))
        try:
            g2gal = load_vehicle(vehicle).grams_to_gallons
        except InputError as e:
            raise InputError(f"{path}: fuel in gallons, and its vehicle cannot be loaded to convert it: {e}") from None
        runs = [row_in_grams(r, g2gal) for r in runs]
    return cfg, pd.DataFrame(runs)


def compare(folders: list[str | Path], bench_csv: str | Path | None = None) -> pd.DataFrame:
    """One row per (report, variant, SOC mesh): the two headline gaps (%) and what stands behind them."""
    times = None
    if bench_csv is not None:
        try:
            b = pd.read_csv(bench_csv)
            b = b[b["engine"] == "numba"]
            times = b.groupby(["variant", "soc_points"])[["solve_s", "ratio_to_thesis"]].median()
        except (OSError, ValueError, KeyError) as e:
            raise InputError(f"{bench_csv}: not a bench.csv of `python -m phev_cosim bench` ({e})") from None
    rows = []
    for f in folders:
        cfg, runs = load_report(f)
        headline = gaps(runs).set_index(["variant", "soc_points"])
        for (variant, n), g in runs.groupby(["variant", "soc_points"], sort=False):
            hi, lo = g[g["soc0"] == g["soc0"].max()].iloc[0], g[g["soc0"] == g["soc0"].min()].iloc[0]
            gp = headline.loc[(variant, n)]
            label = _label(cfg, variant)
            r = {"report": str(f), "cycle": cfg["cycle"], "variant": label, "soc_points": int(n),
                 "ddp_depletion": gp["ddp_depletion"], "fmu_depletion": gp["fmu_depletion"],
                 "ddp_cc_fuel_g": gp["ddp_cc_fuel_g"], "fmu_cc_fuel_g": gp["fmu_cc_fuel_g"],
                 "depletion_gap_pct": gp["depletion_gap_pct"], "cc_fuel_gap_pct": gp["cc_fuel_gap_pct"],
                 "h_converged": "/".join(h_word(x) for x in (hi.get("h_converged"), lo.get("h_converged"))),
                 "fmu_violation_s": f"{hi['fmu_violation_total_s']:.0f}/{lo['fmu_violation_total_s']:.0f}",
                 "fold_s": f"{hi['fold_s']:.0f}/{lo['fold_s']:.0f}",
                 "starts_ddp_fmu": f"{int(lo['ddp_engine_starts'])}/{int(lo['fmu_engine_starts'])}",
                 "fallback_steps": f"{int(hi['fallback_steps'])}/{int(lo['fallback_steps'])}",
                 "trace_miss_s": "/".join(f"{x.get('ddp_trace_miss_s', 0.0):.0f}:{x.get('fmu_trace_miss_s', 0.0):.0f}"
                                          for x in (hi, lo))}
            if times is not None and cfg["cycle"] == "udds" and (variant, n) in times.index:
                r["solve_s"], r["solve_ratio"] = times.loc[(variant, n)]
            else:
                # the report's own solve time (measured when the solution was made, in the
                # validation's worker), and its ratio to the thesis variant's in the same report
                r["solve_s"], r["solve_ratio"] = float(g["solve_s"].iloc[0]) if "solve_s" in g else np.nan, np.nan
            rows.append(r)
    df = pd.DataFrame(rows)
    if not df.empty:
        # the thesis variant of the same report (two reports may hold the same cycle and mesh)
        key = ["report", "cycle", "soc_points"]
        base = df[df["variant"] == "thesis"].drop_duplicates(key).set_index(key)["solve_s"]
        for i, r in df.iterrows():
            k = (r["report"], r["cycle"], r["soc_points"])
            if np.isnan(r["solve_ratio"]) and k in base.index:
                df.loc[i, "solve_ratio"] = r["solve_s"] / base.loc[k]
    return df


def compare_markdown(df: pd.DataFrame, command: str) -> str:
    def f(x, fmt, missing="-"):
        return missing if not (isinstance(x, (int, float)) and np.isfinite(x)) else format(x, fmt)
    L = [f"Command: `{command}`", "",
         "Depletion from 0.8, charge-corrected fuel from 0.3 (g; 30% engine-to-pack). 'a/b' columns: "
         "from 0.8 / from 0.3. Solve time: median full-UDDS solve of `bench` (numba), and its "
         "ratio to the thesis variant at the same mesh (without a bench table: the report's own "
         "solve time, and its ratio to the thesis variant's in the same report); '-' where not known. "
         "Trace miss: seconds, prediction:FMU, from 0.8 / from 0.3.", "",
         "| cycle | variant | SOC pts | DDP depl. | FMU depl. | gap | DDP cc fuel | FMU cc fuel | gap | "
         "h conv. | FMU viol. s | fold s | trace miss s | starts DDP/FMU (0.3) | fallbacks | solve s | x thesis |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    several = "report" in df and df["report"].nunique() > 1
    if several:          # reports of the same cycle and meshes: say which row is whose
        L[-2], L[-1] = "| report " + L[-2], "|---" + L[-1]
    for r in df.to_dict("records"):
        nope = "no feasible path"
        lead = f"| {r['report']} " if several else ""
        L.append(lead + f"| {r['cycle']} | {r['variant']} | {r['soc_points']} | {f(r['ddp_depletion'], '.4f', nope)} | "
                 f"{f(r['fmu_depletion'], '.4f')} | {f(r['depletion_gap_pct'], '+.1f')}% | "
                 f"{f(r['ddp_cc_fuel_g'], '.1f', nope)} | "
                 f"{f(r['fmu_cc_fuel_g'], '.1f')} | {f(r['cc_fuel_gap_pct'], '+.1f')}% | {r['h_converged']} | "
                 f"{r['fmu_violation_s']} | {r['fold_s']} | {r['trace_miss_s']} | {r['starts_ddp_fmu']} | "
                 f"{r['fallback_steps']} | "
                 f"{f(r['solve_s'], '.1f')} | {f(r['solve_ratio'], '.2f')} |")
    return "\n".join(L) + "\n"


def compare_plot(df: pd.DataFrame, path: str | Path) -> None:
    """Both headline gaps against the SOC mesh, one line per (cycle, variant); the 5% band."""
    import matplotlib.pyplot as plt

    from ..io import atomic_savefig
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for (cyc, var), g in df.groupby(["cycle", "variant"], sort=False):
        g = g.sort_values("soc_points")
        for a, col in zip(ax, ("depletion_gap_pct", "cc_fuel_gap_pct")):
            a.plot(g["soc_points"], g[col], "-o", label=f"{var}" + ("" if cyc == "udds" else f" ({cyc})"))
    for a, t in zip(ax, ("SOC depletion from 0.8", "charge-corrected fuel from 0.3")):
        a.axhspan(-5, 5, color="g", alpha=0.12, label="within 5%")
        a.axhline(0, color="k", lw=0.8)
        a.set(xlabel="SOC mesh points", ylabel="DDP prediction vs FMU (%)", title=t)
        a.grid(True, alpha=0.3)
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)

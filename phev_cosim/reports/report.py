"""The validation report: Markdown, CSV/JSON results and PNG figures.

Every statement in it comes from a check that ran: a replay not repeated at 2h says "not
checked", never "converged". Fuel is in grams everywhere (mpg beside it), SOC as a fraction,
gaps in percent of the FMU's value, except where that value is near zero (then the absolute
difference is given, with its unit).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..io import atomic_savefig, atomic_write_bytes, atomic_write_text, figure_bytes
from ..validation.replay import ENGINE_TO_PACK_EFFICIENCY
from ..validation.results import h_status
from ..validation.validate import H_CONVERGENCE_FUEL, H_CONVERGENCE_SOC, Timing, ValidationConfig, config_dict, gaps
from .study import THESIS_B2

#: below these FMU values a relative gap means little; the absolute difference is shown instead
NEAR_ZERO_SOC = 0.02
NEAR_ZERO_FUEL_G = 5.0

TERMS = f"""## Terms

- **Prediction**: what the DDP expects from its own forward pass (formulation §7). **FMU**: what
  the FMU computes when it is driven by the DDP's policy (closed loop: at every step the FMU's
  state is read and the policy's input for it applied; formulation §9). The FMU is the judge.
- **Gap**: (prediction - FMU) / FMU in percent; where the FMU's value is near zero (SOC change
  below {NEAR_ZERO_SOC}, fuel below {NEAR_ZERO_FUEL_G:g} g) the absolute difference instead.
- **Depletion**: initial minus final SOC. **Charge-corrected fuel**: fuel plus the net chemical
  energy drawn from the pack, converted at an engine-to-pack efficiency of
  {100 * ENGINE_TO_PACK_EFFICIENCY:.0f}% (LHV 44.4 MJ/kg), so that borrowed charge is not free.
- **No feasible path**: the DDP's plan from that SOC_0 violates a constraint somewhere (its cost
  includes the 1e6 gal infeasibility cost); there is no prediction to compare.
- **Replay in h**: the replay is repeated at twice the FMU's internal step; "converged" means
  depletion changes by less than {H_CONVERGENCE_SOC} and charge-corrected fuel by less than
  {H_CONVERGENCE_FUEL:.0%}; "not checked" means that repeat did not run for this mesh.
- **Fold**: engine speeds where the ON2ON equations' denominator vanishes and the engine speed
  runs away (formulation §4); the FMU counts time there. **Map range**: time the FMU spent
  querying a map outside its axes (clamped). **Violation time**: seconds during which any
  constraint of formulation §6 was violated in the FMU.
- **Free-energy steps**: forward-pass steps whose snapped SOC did not move although the model's
  SOC fell by more than a tenth of a mesh cell (discharge the mesh never charged).
- **Trace miss**: seconds, and wheel energy, that the powertrain could not deliver because the
  cycle asks for more wheel torque than M/G2 and the engine can give at any engine speed
  (formulation §6); the vehicle gets what they can give, and the rest of the cycle is driven
  and optimised normally. Only variants with trace miss allow it (in the FMU: `trace_miss`).
- **Gap budget**: each headline gap (prediction - FMU) split by cause. The one-step model error
  is what the DDP's model books for a step, from the FMU's own state and with the input the replay
  applied, minus what the FMU did over that step; it is summed by step kind (trace miss, the pack
  within one SOC mesh step of a limit, engine start, stop, steered engine-speed change, steady;
  a step counts as the first that applies). **Closed loop** is the rest: the DDP's booking of its
  own plan minus its one-step bookings along the FMU's path (the FMU not being where the plan
  is; for a nearest-node DDP, whose plan moves on the mesh, it also holds what snapping SOC to the
  mesh hid). **Unattributed**: the total minus all parts (the FMU's own integration of the pack's
  energy against the exact one the parts use; near zero).
- **Fallback steps**: replay steps at which the FMU's state had no feasible continuation in the
  DDP, so the input of the nearest node (or engine speed) with one was used (formulation §9).
"""


def _pct(a: float, b: float, near_zero: float, unit: str, fmt: str = ".4f") -> str:
    if not (np.isfinite(a) and np.isfinite(b)):
        return "-"
    if abs(b) < near_zero:
        return f"{a - b:+{fmt}} {unit}".rstrip()
    return f"{100 * (a / b - 1):+.1f}%"


def _h(v, change_soc, change_fuel) -> str:
    if h_status(v) is None:
        return "not checked"
    detail = f"(2h: depletion {change_soc:+.4f}, fuel {100 * change_fuel:.1f}%)"
    return f"converged {detail}" if v else f"**NOT converged** {detail}"


def _h_short(v, change_fuel) -> str:
    if h_status(v) is None:
        return "not checked"
    return "converged" if v else f"NOT converged (fuel {100 * change_fuel:.1f}%)"


def _viol(v) -> str:
    if isinstance(v, str):
        v = json.loads(v.replace("'", '"'))
    if not v:
        return "none"
    return ", ".join(f"{k} {s:.1f} s" for k, s in sorted(v.items(), key=lambda kv: -kv[1]))


def headline(df: pd.DataFrame) -> pd.DataFrame:
    """The headline table as a DataFrame (what stdout prints and the report tabulates)."""
    g = gaps(df)
    rows = []
    for r in g.to_dict("records"):
        sub = df[(df["variant"] == r["variant"]) & (df["soc_points"] == r["soc_points"])]
        hs = [f"from {s0:g}: {_h_short(x, b)}" for s0, x, b in zip(sub["soc0"], sub["h_converged"], sub["h_change_cc_fuel"])]
        rows.append({
            "variant": r["variant"], "soc_points": r["soc_points"],
            "depletion_ddp": r["ddp_depletion"], "depletion_fmu": r["fmu_depletion"],
            "depletion_gap": _pct(r["ddp_depletion"], r["fmu_depletion"], NEAR_ZERO_SOC, "SOC")
            if r["ddp_feasible"] or np.isfinite(r["ddp_depletion"]) else "no feasible path",
            "cc_fuel_ddp_g": r["ddp_cc_fuel_g"], "cc_fuel_fmu_g": r["fmu_cc_fuel_g"],
            "cc_fuel_gap": _pct(r["ddp_cc_fuel_g"], r["fmu_cc_fuel_g"], NEAR_ZERO_FUEL_G, "g", ".1f")
            if np.isfinite(r["ddp_cc_fuel_g"]) else "no feasible path",
            "replay_in_h": "; ".join(hs),
            "solve_s": r["solve_s"], "solve_cached": r["solve_cached"],
        })
    return pd.DataFrame(rows)


def figures(df: pd.DataFrame, trajs: dict, cfg: ValidationConfig, out: Path, rendered: dict | None = None) -> list[str]:
    """Every figure of the report into ``out``; ``rendered``: trajectory figures already drawn
    (file name -> PNG bytes, :func:`trajectory_png`), written as they are."""
    import matplotlib.pyplot as plt
    names = []
    g = gaps(df)
    hi0, lo0 = max(cfg.soc0s), min(cfg.soc0s)
    # both headline gaps against the mesh, one line per variant
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for v, gv in g.groupby("variant", sort=False):
        gv = gv.sort_values("soc_points")
        ax[0].plot(gv["soc_points"], gv["depletion_gap_pct"], "-o", label=v)
        ax[1].plot(gv["soc_points"], gv["cc_fuel_gap_pct"], "-o", label=v)
    for a, t in zip(ax, (f"SOC depletion from {hi0:g}", f"charge-corrected fuel from {lo0:g}")):
        a.axhline(0, color="k", lw=0.8)
        a.set(xlabel="SOC mesh points", ylabel="prediction vs FMU (%)", title=f"Gap in {t}")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(f"{cfg.cycle}: how far each DDP's prediction is from the FMU (missing point: no feasible path)")
    fig.tight_layout()
    atomic_savefig(fig, out / "gaps.png", dpi=110)
    plt.close(fig)
    names.append("gaps.png")
    # the thesis's Figure 4.4: final SOC and mpg against the mesh
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    n = np.array(sorted(set(df["soc_points"])))
    th = np.array([THESIS_B2.get(int(k), (np.nan,) * 3) if cfg.cycle == "udds" else (np.nan,) * 3 for k in n])
    if np.isfinite(th[:, 0]).any():
        ax[0].plot(n, th[:, 0], "k:o", label="thesis B.2")
        ax[1].plot(n, th[:, 1], "k:o", label="thesis B.2")
    for v, dv in df.groupby("variant", sort=False):
        hi = dv[dv["soc0"] == hi0].sort_values("soc_points")
        lo = dv[dv["soc0"] == lo0].sort_values("soc_points")
        p = ax[0].plot(hi["soc_points"], hi["ddp_soc_final"], "-o", label=f"{v}: prediction")
        ax[0].plot(hi["soc_points"], hi["fmu_soc_final"], "--s", color=p[0].get_color(), label=f"{v}: FMU")
        p = ax[1].plot(lo["soc_points"], np.where(lo["ddp_feasible"], lo["ddp_mpg"], np.nan), "-o", label=f"{v}: prediction")
        ax[1].plot(lo["soc_points"], lo["fmu_mpg"], "--s", color=p[0].get_color(), label=f"{v}: FMU")
    ax[0].set(xlabel="SOC mesh points", ylabel="final SOC", title=f"Final SOC from {hi0:g}")
    ax[1].set(xlabel="SOC mesh points", ylabel="mpg", yscale="log", title=f"Fuel economy from {lo0:g}")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, out / "convergence.png", dpi=110)
    plt.close(fig)
    names.append("convergence.png")
    for (variant, mesh), by_soc0 in sorted(trajs.items()):
        for soc0, t in by_soc0.items():
            name = trajectory_name(variant, mesh, soc0)
            png = (rendered or {}).get(name)
            atomic_write_bytes(out / name, png if png is not None else trajectory_png(cfg, variant, mesh, soc0, t))
            names.append(name)
    return names


def _tag(variant: str, mesh: int, soc0: float) -> str:
    """One kept replay's part of its files' names."""
    return f"{variant}_{mesh}_soc{int(round(soc0 * 100)):02d}"


def trajectory_name(variant: str, mesh: int, soc0: float) -> str:
    """The file name of one kept replay's trajectory figure."""
    return f"trajectory_{_tag(variant, mesh, soc0)}.png"


def trajectory_png(cfg: ValidationConfig, variant: str, mesh: int, soc0: float, t: dict) -> bytes:
    """One kept replay's figure (PNG bytes): speed and engine state, SOC, fuel and battery power,
    the prediction against the FMU (``t``: its ``fmu`` and ``ddp`` trajectories)."""
    import matplotlib.pyplot as plt
    f, d = t["fmu"], t["ddp"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    ax[0].plot(f["t_s"], f["v_mps"], "k", lw=0.8, label="vehicle speed")
    ax[0].set_ylabel("speed (m/s)")
    a2 = ax[0].twinx()
    a2.fill_between(f["t_s"], 0, (f["engine_state"] != 0).astype(float), step="post", color="r", alpha=0.2,
                    label="FMU engine on")
    a2.set_ylim(0, 4)
    a2.set_yticks([])
    ax[1].plot(np.append(d["t_s"], d["t_s"].iloc[-1] + 1), np.append(d["soc"], d["soc_next"].iloc[-1]),
               "b", label="prediction")
    ax[1].plot(f["t_s"], f["soc"], "r--", label="FMU")
    ax[1].set_ylabel("SOC")
    ax[2].plot(np.append(d["t_s"], d["t_s"].iloc[-1] + 1), np.append(0, np.cumsum(d["fuel_g"])), "b",
               label="prediction")
    ax[2].plot(f["t_s"], f["fuel_g"], "r--", label="FMU")
    ax[2].set_ylabel("fuel (g)")
    ax[3].plot(d["t_s"], d["P_batt"] / 1e3, "b", lw=0.7, label="prediction")
    ax[3].plot(f["t_s"], f["P_batt"] / 1e3, "r", lw=0.7, alpha=0.7, label="FMU (at step ends)")
    ax[3].set(ylabel="battery power (kW)", xlabel="time (s)")
    for a, where in zip(ax, ("upper right", "lower right", "lower right", "lower left")):
        a.grid(True, alpha=0.3)
        a.legend(loc=where, fontsize=7, framealpha=0.6)
    a2.legend(loc="upper left", fontsize=7, framealpha=0.6)
    ax[0].set_title(f"{cfg.cycle}, {variant} DDP at {mesh} SOC points from SOC {soc0:g}: "
                    "its prediction against the FMU driven by its policy")
    fig.tight_layout()
    png = figure_bytes(fig, dpi=100)
    plt.close(fig)
    return png


def _budget(r) -> dict:
    b = r.get("gap_budget") if isinstance(r, dict) else r["gap_budget"]
    if isinstance(b, str):
        b = json.loads(b.replace("'", '"')) if b else {}
    return b or {}


def _budget_lines(df: pd.DataFrame, hi0: float, lo0: float) -> list[str]:
    """The gap budget table: each headline gap of each (variant, mesh) split by cause."""
    from ..validation.diagnostics import STEP_KINDS
    if "gap_budget" not in df:
        return []
    parts = ("closed_loop",) + STEP_KINDS + ("unattributed",)
    L = ["", "## Gap budget", "",
         f"Each headline gap split by cause (terms below): charge-corrected fuel from SOC_0 = {lo0:g} in g, "
         f"depletion from SOC_0 = {hi0:g} in SOC. Steps of each kind in brackets.", "",
         "| variant | SOC pts | gap | total | closed loop | " + " | ".join(STEP_KINDS) + " | unattributed |",
         "|---|---|---|" + "---|" * (len(parts) + 1)]
    for r in df.to_dict("records"):
        for s0, key, fmt in ((lo0, "cc_fuel_g", "+.2f"), (hi0, "depletion", "+.5f")):
            if r["soc0"] != s0:
                continue
            b = _budget(r)
            if not b or not r["ddp_feasible"]:
                continue
            g, n = b[key], b.get("steps", {})
            cells = [f"{g['closed_loop']:{fmt}}"] + [f"{g[k]:{fmt}} ({n.get(k, 0)})" for k in STEP_KINDS] + \
                    [f"{g['unattributed']:{fmt}}"]
            label = "charge-corr. fuel (g)" if key == "cc_fuel_g" else "depletion"
            L.append(f"| {r['variant']} | {r['soc_points']} | {label} from {s0:g} | {g['total']:{fmt}} | "
                     + " | ".join(cells) + " |")
    return L


def _miss(r: dict) -> str:
    """Trace miss of one run: seconds and wheel energy, the prediction's and the FMU's."""
    ds, fs = r.get("ddp_trace_miss_s", 0.0), r.get("fmu_trace_miss_s", 0.0)
    if not (ds or fs):
        return "none"
    return (f"{ds:.0f} s, {r.get('ddp_trace_miss_kJ', 0.0):.0f} kJ / "
            f"{fs:.1f} s, {r.get('fmu_trace_miss_kJ', 0.0):.0f} kJ")


def write_report(df: pd.DataFrame, trajs: dict, cfg: ValidationConfig, out: str | Path, command: str,
                 machine: str, wall_s: float, timing: Timing, rendered: dict | None = None) -> Path:
    """Write report.md, results.csv/.json, figures and the kept trajectories into ``out``
    (``rendered``: trajectory figures already drawn, :func:`figures`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "results.csv", df.to_csv(index=False))
    head = headline(df)
    atomic_write_text(out / "results.json", json.dumps({
        "config": config_dict(cfg), "command": command, "machine": machine, "wall_s": wall_s,
        "timing": timing.to_dict(), "runs": json.loads(df.to_json(orient="records")),
        "headline": json.loads(head.to_json(orient="records")),
        "gaps": json.loads(gaps(df).to_json(orient="records")),
    }, indent=1))
    figs = figures(df, trajs, cfg, out, rendered)
    for (variant, mesh), by_soc0 in trajs.items():   # every step of the kept replays, fallbacks with reasons
        for soc0, t in by_soc0.items():
            tag = _tag(variant, mesh, soc0)
            atomic_write_text(out / f"replay_{tag}.csv", t["fmu"].to_csv(index=False))
            atomic_write_text(out / f"ddp_{tag}.csv", t["ddp"].to_csv(index=False))
    hi0, lo0 = max(cfg.soc0s), min(cfg.soc0s)
    L = [f"# DDP prediction vs FMU: {cfg.cycle}, {cfg.mode}-loop replay, h = {cfg.h:g} s", "",
         f"Command: `{command}`  ", f"Machine: {machine}  ",
         f"Wall time: {wall_s:.0f} s to solve and replay on {cfg.workers} workers (solving {timing.solves_s:.0f} s: "
         f"{timing.solves_run} run, {timing.solves_cached} from the cache; replaying {timing.replays_s:.0f} s: "
         f"{timing.replays_run} run, {timing.replays_cached} from the cache; summed over workers), then this report", "",
         f"Variants (n_w = {cfg.n_w}, n_T = {cfg.n_T}):", ""]
    L += [f"- **{v.name}**: {v.label}" for v in cfg.variants]
    L += ["", "## Headline gaps", "",
          f"Depletion from SOC_0 = {hi0:g}, charge-corrected fuel (g) from SOC_0 = {lo0:g}.", "",
          "| SOC points | variant | depletion: prediction | FMU | gap | charge-corr. fuel: prediction (g) | FMU (g) | gap "
          "| replay in h | solve (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in head.sort_values(["soc_points"], kind="stable").to_dict("records"):
        dd = f"{r['depletion_ddp']:.4f}" if np.isfinite(r["depletion_ddp"]) else "no feasible path"
        cd = f"{r['cc_fuel_ddp_g']:.1f}" if np.isfinite(r["cc_fuel_ddp_g"]) else "no feasible path"
        L.append(f"| {r['soc_points']} | {r['variant']} | {dd} | {r['depletion_fmu']:.4f} | {r['depletion_gap']} | "
                 f"{cd} | {r['cc_fuel_fmu_g']:.1f} | {r['cc_fuel_gap']} | {r['replay_in_h']} | "
                 f"{r['solve_s']:.1f}{' (cached)' if r['solve_cached'] else ''} |")
    L += _budget_lines(df, hi0, lo0)
    nopath = [r for r in df.to_dict("records") if not r["ddp_feasible"]]
    if nopath:
        L += ["", "No feasible path, and why (the constraints the DDP's plan violates, with the cycle times):", ""]
        for r in nopath:
            why = r.get("ddp_no_path") or ()
            if isinstance(why, str):
                why = json.loads(why.replace("'", '"')) if why.startswith("[") else [why]
            L.append(f"- {r['variant']}, {r['soc_points']} SOC points, from SOC {r['soc0']:g}: " + "; ".join(why))
    if cfg.cycle == "udds":
        L += ["", "Thesis B.2 beside the thesis variant's prediction (final SOC from 0.8, mpg from 0.3):", "",
              "| SOC points | final SOC: thesis | prediction | FMU | mpg: thesis | prediction | FMU |", "|---|---|---|---|---|---|---|"]
        th = df[df["variant"] == "thesis"]
        for n in sorted(set(th["soc_points"])):
            if n not in THESIS_B2:
                continue
            hi = th[(th["soc_points"] == n) & (th["soc0"] == 0.8)]
            lo = th[(th["soc_points"] == n) & (th["soc0"] == 0.3)]
            if hi.empty or lo.empty:
                continue
            hi, lo = hi.iloc[0], lo.iloc[0]
            L.append(f"| {n} | {THESIS_B2[n][0]:.4f} | {hi['ddp_soc_final']:.4f} | {hi['fmu_soc_final']:.4f} | "
                     f"{THESIS_B2[n][1]:.1f} | {lo['ddp_mpg']:.1f} | {lo['fmu_mpg']:.1f} |")
    L += ["", TERMS, "## Every run", "",
          "| variant | SOC pts | SOC_0 | final SOC: prediction / FMU | largest SOC gap | fuel (g): prediction / FMU "
          "| gap | engine starts: prediction / FMU | free-energy steps | fallback steps | FMU violation | fold (s) "
          "| trace miss: prediction / FMU | replay in h | replay (s) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in df.to_dict("records"):
        pf = f"{r['ddp_soc_final']:.4f}" if r["ddp_feasible"] else "no feasible path"
        fd, ff = r["ddp_fuel_g"], r["fmu_fuel_g"]
        L.append(f"| {r['variant']} | {r['soc_points']} | {r['soc0']:g} | {pf} / {r['fmu_soc_final']:.4f} | "
                 f"{r['max_soc_gap']:.4f} | {fd:.1f} / {ff:.1f} | "
                 f"{_pct(fd, ff, NEAR_ZERO_FUEL_G, 'g', '.1f') if r['ddp_feasible'] else '-'} | "
                 f"{r['ddp_engine_starts']} / {r['fmu_engine_starts']} | {r['ddp_free_steps']} | {r['fallback_steps']} | "
                 f"{_viol(r['fmu_violation_s'])} | {r['fold_s']:.1f} | {_miss(r)} | "
                 f"{_h(r['h_converged'], r['h_change_soc'], r['h_change_cc_fuel'])} | "
                 f"{r['replay_s']:.1f}{' (cached)' if r.get('replay_cached') else ''} |")
    L += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs] + [""]
    atomic_write_text(out / "report.md", "\n".join(L))
    return out / "report.md"


def render_trajectories(cfg: ValidationConfig, variant: str, mesh: int, by_soc0: dict) -> dict[str, bytes]:
    """The trajectory figures of one (variant, mesh)'s kept replays (``by_soc0``: SOC_0 -> its
    trajectories), by file name: drawn by ``validate`` while its workers still run, so that the
    report after them has less to draw."""
    return {trajectory_name(variant, mesh, soc0): trajectory_png(cfg, variant, mesh, soc0, t) for soc0, t in by_soc0.items()}

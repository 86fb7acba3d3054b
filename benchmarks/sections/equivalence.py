"""Fast against published: C6 (at full scale) filled with both presets over three seeds, compared as beds."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..fills import Context, analyse, case_data, geometric_entry, global_entry, load_case, overlap_entry, radial_entry, stop_label
from ..report import fmt, reduced, table, verdict
from ..settings import FAST, REFERENCE, Scale

NAME = "equivalence"

#: Two-sided 97.5 % quantiles of Student's t (no scipy needed), by degrees of freedom.
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
        12: 2.179, 14: 2.145, 16: 2.120, 18: 2.101, 20: 2.086, 30: 2.042}


def t975(dof: int) -> float:
    keys = sorted(T975)
    return T975[max(k for k in keys if k <= dof)] if dof >= 1 else float("inf")


def profile_agreement(a: list[dict], b: list[dict]) -> dict[str, Any]:
    """Do two sets of radial profiles (one per seed) agree within their error bars?

    The error bar of each ring is the standard error of the mean over seeds (it holds the
    bed-to-bed scatter and the Monte Carlo noise). A ring agrees when the two means differ by
    less than the 95 % t-interval of the difference, with the variances pooled over both sets.
    """
    pa = np.array([r["porosity"] for r in a], dtype=float)
    pb = np.array([r["porosity"] for r in b], dtype=float)
    n_a, n_b = len(pa), len(pb)
    dof = n_a + n_b - 2
    pooled = ((n_a - 1) * pa.var(axis=0, ddof=1) + (n_b - 1) * pb.var(axis=0, ddof=1)) / dof
    # a ring that is void in every bed has no scatter; the Monte Carlo error floors the bar
    mc = np.array([r["stderr"] for r in a + b], dtype=float)
    floor = (mc**2).mean(axis=0)
    sigma = np.sqrt(np.maximum(pooled, floor) * (1.0 / n_a + 1.0 / n_b))
    diff = pa.mean(axis=0) - pb.mean(axis=0)
    bound = t975(dof) * sigma
    inside = np.abs(diff) <= bound
    return {
        "xi": a[0]["xi"], "mean_a": pa.mean(axis=0).tolist(), "mean_b": pb.mean(axis=0).tolist(),
        "se_a": (pa.std(axis=0, ddof=1) / math.sqrt(n_a)).tolist(), "se_b": (pb.std(axis=0, ddof=1) / math.sqrt(n_b)).tolist(),
        "diff": diff.tolist(), "bound": bound.tolist(), "rings": int(len(diff)),
        "rings_inside": int(inside.sum()), "share_inside": float(inside.mean()),
        "max_abs_diff": float(np.abs(diff).max()), "dof": dof,
    }


def measure(ctx: Context) -> dict[str, Any]:
    s = ctx.scale
    base_seed = int(load_case(s.equivalence_case)["seed"])
    seeds = [base_seed + k for k in range(s.seeds)]
    per: dict[str, list[dict]] = {}
    for preset in (FAST, REFERENCE):
        if ctx.unavailable.get(preset):
            return {"skipped": ctx.unavailable[preset]}
        per[preset] = []
        for seed in seeds:
            data = case_data(s.equivalence_case, preset, fill_height=s.equivalence_fill,
                             max_elements=s.equivalence_elements, seed=seed)
            fill = ctx.filler.fill(data)
            results, seconds = analyse(ctx.filler, fill, [geometric_entry(s.equivalence_elements, s), radial_entry(s),
                                                          overlap_entry(s), global_entry(s)])
            per[preset].append({
                "seed": seed, **fill.summary(), "porosity": results["geometric"]["porosity"],
                "h": results["geometric"]["h"], "mc_porosity": results["montecarlo"]["porosity"],
                "mc_stderr": results["montecarlo"]["stderr"], "mc_window": s.global_window,
                "overlap_mean": results["overlap"]["mean"],
                "overlap_max": results["overlap"]["max"], "radial": results["radial"],
            })
            ctx.log(f"  {preset} seed {seed}: eps {results['geometric']['porosity']:.4f}, "
                    f"MC eps {results['montecarlo']['porosity']:.4f}, "
                    f"overlap mean {results['overlap']['mean']:.5f}")
    fast, ref = per[FAST], per[REFERENCE]
    eps_f = np.array([r["porosity"] for r in fast])
    eps_r = np.array([r["porosity"] for r in ref])
    mc_f = np.array([r["mc_porosity"] for r in fast])
    mc_r = np.array([r["mc_porosity"] for r in ref])
    ov_f = np.array([r["overlap_mean"] for r in fast])
    ov_r = np.array([r["overlap_mean"] for r in ref])
    radial_ok = all(r["radial"].get("porosity") is not None for r in fast + ref)
    profile = profile_agreement([r["radial"] for r in fast], [r["radial"] for r in ref]) if radial_ok else None
    speed = np.median([r["per_element"] for r in ref]) / np.median([r["per_element"] for r in fast])
    return {
        "case": s.equivalence_case, "stop": stop_label(s.equivalence_fill, s.equivalence_elements), "seeds": seeds,
        "runs": {k: [{x: y for x, y in r.items() if x != "radial"} for r in v] for k, v in per.items()},
        "porosity": {"fast": eps_f.mean(), "published": eps_r.mean(), "diff": float(abs(eps_f.mean() - eps_r.mean())),
                     "sd_fast": float(eps_f.std(ddof=1)), "sd_published": float(eps_r.std(ddof=1))},
        "global": {"fast": mc_f.mean(), "published": mc_r.mean(), "diff": float(abs(mc_f.mean() - mc_r.mean())),
                   "sd_fast": float(mc_f.std(ddof=1)), "sd_published": float(mc_r.std(ddof=1)),
                   "window": list(s.global_window)},
        "overlap": {"fast": ov_f.mean(), "published": ov_r.mean(),
                    "relative_diff": float(abs(ov_f.mean() - ov_r.mean()) / ov_r.mean()) if ov_r.mean() > 0 else None},
        "profile": profile, "speedup": float(speed),
    }


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    e = res[NAME]
    if "skipped" in e:
        return []
    scaled = reduced(scale)
    label = f"{e['case'].upper()}, {e['stop']}, seeds {', '.join(map(str, e['seeds']))}"
    gl, ge = e["global"], e["porosity"]
    rows = [(f"fast = published beds: global porosity within 0.005 ({label})",
             f"Monte Carlo (SPEC §5: full cross-section, z {gl['window'][0]:g}–{gl['window'][1]:g} Dp): "
             f"∣Δε∣ = {fmt(gl['diff'])} (ε {fmt(gl['fast'], 4)} vs {fmt(gl['published'], 4)}; seed sd "
             f"{fmt(gl['sd_fast'], 2)} / {fmt(gl['sd_published'], 2)}). Geometric ε at {e['runs'][FAST][0]['h']:g} Dp, "
             f"the rough top included: ∣Δε∣ = {fmt(ge['diff'])} ({fmt(ge['fast'], 4)} vs "
             f"{fmt(ge['published'], 4)}; seed sd {fmt(ge['sd_fast'], 2)} / {fmt(ge['sd_published'], 2)})",
             *[verdict(gl["diff"] <= 0.005, scaled)] * 2)]
    rel = e["overlap"]["relative_diff"]
    rows.append(("fast = published beds: mean overlap within 10 %",
                 f"{fmt(100 * rel if rel is not None else None)} % apart ({fmt(100 * e['overlap']['fast'])} vs "
                 f"{fmt(100 * e['overlap']['published'])} % Dp)", *[verdict(rel is not None and rel <= 0.10, scaled)] * 2))
    p = e["profile"]
    rows.append(("fast = published beds: radial profile within its error bars",
                 f"{p['rings_inside']}/{p['rings']} rings inside the 95 % bars (needed ≥ 90 %), "
                 f"max ∣Δε∣ {fmt(p['max_abs_diff'])}" if p else "no radial profile",
                 *[verdict(p is not None and p["share_inside"] >= 0.90, scaled)] * 2))
    return rows


def page(res: dict[str, Any], scale: Scale) -> str | None:
    e = res[NAME]
    if "skipped" in e:
        return None
    head = ["preset", "seed", "elements", "ms/el", "CPU ms/el", "ε geom.", "ε MC", "± MC", "mean overlap % Dp",
            "max overlap % Dp", "steps/el", "capped"]
    rows = [[k, r["seed"], r["elements"], 1e3 * r["per_element"], 1e3 * r["cpu_per_element"], r["porosity"],
             r["mc_porosity"], r["mc_stderr"], 100 * r["overlap_mean"], 100 * r["overlap_max"],
             r["steps_per_element"], r["step_capped"]] for k, v in e["runs"].items() for r in v]
    text = (f"## Fast against published: the same beds?\n\n{e['case'].upper()} filled to {e['stop']} "
            f"with seeds {', '.join(map(str, e['seeds']))}, both presets. The published preset is "
            f"{e['speedup']:.1f}× slower per element here. ε geom.: the geometric analyser at h = "
            f"{e['runs'][FAST][0]['h']:g} Dp. ε MC: the global value of SPEC section 5, Monte Carlo over the full "
            f"cross-section for z {e['global']['window'][0]:g}–{e['global']['window'][1]:g} Dp, with its standard "
            "error; it leaves out the base layer and the rough top, which make ε at the fill height swing from "
            "seed to seed (the first centre to reach the fill height ends the run).\n\n" + table(head, rows))
    p = e["profile"]
    if p:
        text += (f"\n\nRadial profile: {p['rings_inside']} of {p['rings']} rings agree within the 95 % interval of "
                 f"the difference (t with {p['dof']} degrees of freedom on the pooled seed-to-seed variance); "
                 f"largest ∣Δε∣ {p['max_abs_diff']:.4f}.")
    return text


def figures(res: dict[str, Any], directory) -> None:
    """No figure: the page's table and profile verdict say it all."""

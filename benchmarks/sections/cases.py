"""C1–C6: each case file filled with the fast and the published preset, and where the time goes."""

from __future__ import annotations

from typing import Any

from ..fills import Context, analyse, case_analysers, case_data
from ..report import fmt, table
from ..settings import CASES, FAST, REFERENCE, Scale

NAME = "cases"


def measure(ctx: Context) -> dict[str, Any]:
    s, rows = ctx.scale, []
    for case in CASES:
        for preset in (FAST, REFERENCE):
            if ctx.unavailable.get(preset):
                continue
            if preset == REFERENCE and s.case_reference_elements is not None:
                data = case_data(case, preset, max_elements=s.case_reference_elements)
            else:
                data = case_data(case, preset, fill_height=s.case_fill)
            fill = ctx.filler.fill(data)
            results, seconds = analyse(ctx.filler, fill, case_analysers(data, s))
            row = fill.summary()
            stages = [stage.get("name", "?") for stage in data.get("stages", [])]
            row.update(case=case, preset=preset, diameter=float(data["column"]["diameter"]), stages=len(stages),
                       analysis=float(sum(seconds.values())), analysis_split=seconds,
                       porosity=results.get("geometric", {}).get("porosity"),
                       stop=data["stop"], seed=data["seed"])
            rows.append(row)
            ctx.log(f"  {case} {preset}: {row['elements']} el, {1e3 * row['per_element']:.2f} ms/el, "
                    f"{row['steps_per_element']:.0f} steps/el")
    return {"rows": rows}


def targets(res: dict[str, Any], scale: Scale) -> list[tuple[str, str, str, str]]:
    c = res[NAME]
    ref = [r for r in c["rows"] if r["preset"] == REFERENCE and r["case"] == "c6"]
    fast = [r for r in c["rows"] if r["preset"] == FAST and r["case"] == "c6"]
    if not (ref and fast):
        return []
    part = f"first {ref[0]['elements']} elements" if scale.case_reference_elements else f"{ref[0]['elements']:,} elements"
    return [("published fixed-step preset available, its speed reported",
             f"C6 published {fmt(1e3 * ref[0]['per_element'])} ms/element ({part}), fast "
             f"{fmt(1e3 * fast[0]['per_element'])} ms/element", "met", "met")]


def _settle_seconds(row: dict[str, Any]) -> float:
    """Settle time of a row; runs before the engine settled in one call per stage timed the free fall apart."""
    return row["settle"] if "settle" in row else row["free_fall"] + row["contact"]


def page(res: dict[str, Any], scale: Scale) -> str:
    c = res[NAME]
    head = ["case", "Dc", "preset", "elements", "wall s", "ms/el", "CPU ms/el", "spawn", "settle", "freeze",
            "analysis", "steps/el", "jumped/el", "capped", "ε geom."]
    rows = [[r["case"].upper(), r["diameter"], r["preset"], r["elements"], r["wall"], 1e3 * r["per_element"],
             1e3 * r["cpu_per_element"], r["spawn"], _settle_seconds(r), r["freeze"], r["analysis"],
             r["steps_per_element"], r["jumped_per_element"], r["step_capped"], r["porosity"]] for r in c["rows"]]
    stop = (f"fast preset filled to {scale.case_fill:g} Dp" if scale.case_fill else "filled to the case files' 20 Dp")
    ref = (f"; published preset stopped after {scale.case_reference_elements} elements (its first elements, on the base)"
           if scale.case_reference_elements else "")
    return (f"## C1–C6: where the time goes\n\nCase files `configs/paper/c1..c6.yaml`, {stop}{ref}. "
            "Split columns are seconds (spawn, settle: free fall and contact stepping, freeze; analysis: the case "
            "file's analysers with the reduced overlap grid). steps/el: stepped steps per element over all "
            "stages; jumped/el: free-fall steps replaced by one jump.\n\n" + table(head, rows))


def figures(res: dict[str, Any], directory) -> None:
    """No figure of its own: the growth section plots these rows against column diameter."""

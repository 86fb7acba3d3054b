"""docs/sensitivity.md from a finished sensitivity sweep: knobs ranked by effect, the tornado plot, every group's means.

    packbed sweep configs/sweeps/sensitivity.yaml --out runs/sensitivity
    python scripts/sensitivity_page.py runs/sensitivity [--out docs/sensitivity.md]

The tornado plot is written beside the page (``<page stem>_tornado.png``). The sweep must be one knob
at a time (a baseline group per base pipeline, every other group changing one key:
packbed/sweep/sensitivity.py); the figures are the members' report.json values, nothing is rerun.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from packbed.sweep import pages

ROOT = Path(__file__).resolve().parents[1]
#: Where the finished members' reports are kept in the repository (scripts/sweep_results.py), so that the
#: page can be remade, and the sweep resumed, on a machine that never ran them.
KEPT = ROOT / "docs" / "sensitivity_runs"

cell = pages.cell


def shown_path(path: str | Path) -> str:
    return pages.shown_path(path, (ROOT,))


def page(sweep_dir: Path, out: Path) -> str:
    from packbed.sweep import sensitivity
    from packbed.sweep.ensemble import aggregate

    description, groups = aggregate(sweep_dir)
    found = sensitivity.effects(groups)
    if not found:
        raise SystemExit(f"{sweep_dir}: not a one-knob-at-a-time sweep with finished members (a baseline group per "
                         "base pipeline, every other group changing one key)")
    picture = out.with_name(f"{out.stem}_tornado.png")
    sensitivity.tornado(found, picture, groups)
    finished = sum(len(g.reports) for g in groups)
    total = finished + sum(len(g.missing) for g in groups)
    seeds = sorted({s for g in groups for s in g.seeds})
    sweep_file = shown_path(description["file"])
    lines = [
        "# Sensitivity: which knobs of the method move the result",
        "",
        "Made from one sweep, one knob at a time away from the case files as shipped (the published settings):",
        "",
        f"    packbed sweep {sweep_file} --out {shown_path(sweep_dir)}",
        f"    python scripts/sensitivity_page.py {shown_path(sweep_dir)} --out {shown_path(out)}",
        "",
        *([f"The finished members' reports are kept in `{shown_path(KEPT)}/` "
           f"(`python scripts/sweep_results.py keep {shown_path(sweep_dir)} {shown_path(KEPT)}`); "
           f"`python scripts/sweep_results.py restore {shown_path(KEPT)} {shown_path(sweep_dir)}` puts them back, "
           "so that this page can be remade, and the sweep resumed (it then runs only the members missing), "
           "on a machine that did not run them.", ""] if KEPT.is_dir() else []),
        f"{len(groups)} groups, {finished} of {total} members finished, seeds {', '.join(map(str, seeds))}. "
        "Each value is the mean over the seeds ± the 95 % half-width of the mean (Student t). A knob's effect is "
        "its groups' differences from the baseline; it is *beyond the seed scatter* when a difference exceeds the "
        "combined half-widths of the two means. Interior porosity: the `montecarlo` analyser's value over its "
        "interior window; first minimum: the lowest ring of the `radial` profile within 1 Dp of the wall; overlap: "
        "the `overlap` analyser's mean.",
        "",
        "Members by the packbed revision that ran them (report.json `packbed_source`; 'not recorded': runs "
        f"before it was): {pages.revisions([r for g in groups for r in g.reports])}.",
        "",
        *([f"**The sweep is not finished:** {total - finished} members are missing, and "
           f"{sum(1 for g in groups if not g.reports)} of the {len(groups)} groups have none yet (their rows say –). "
           "Rerunning the sweep command resumes it where it stopped; the page is then made again. Until then the "
           "ranking covers only the knobs with finished members.", ""] if finished < total else []),
        f"![tornado plot]({picture.name})",
        "",
    ]
    design = sensitivity.design(groups)
    declared = sensitivity.quantities(groups)  # what the analysers declare for the ranking
    labels = {q[0]: q for q in declared}
    for base, (baseline, changed) in design.items():
        lines += [f"## {base}", "", "Knobs ranked by their largest effect on each quantity:", ""]
        lines += ["| quantity | knobs, largest effect first (difference at the farthest value; * beyond the seed scatter) |",
                  "| --- | --- |"]
        for key, label, factor, unit in declared:
            ranked = [e for e in found if e.base == base and e.quantity == key]
            text = "; ".join(
                f"{sensitivity.knob_label(e.knob)} {factor * max(e.points, key=lambda p: abs(p[2]))[2]:+.3g}"
                f"{' ' + unit if unit else ''}{' *' if e.beyond_scatter else ''}" for e in ranked) or "–"
            lines.append(f"| {label} | {text} |")
        lines += ["", "| group | seeds | " + " | ".join(labels[k][1] + (f" / {labels[k][3]}" if labels[k][3] else "")
                                                     for k in labels) + " | fill / s |",
                  "| --- | --- | " + " | ".join("---" for _ in labels) + " | --- |"]
        for name, g in [("baseline", baseline)] + [(f"{sensitivity.knob_label(k)} = {g.values[k]}", g) for k, g in changed]:
            row = [cell(g.scalars[k], labels[k][2]) for k in labels]
            fill = g.scalars["fill_seconds"]["mean"]
            # three figures, but never in e-notation: C4's dearest groups fill for over 1,000 s
            fill_text = "–" if not math.isfinite(fill) else f"{fill:.0f}" if fill >= 100 else f"{fill:.3g}"
            lines.append(f"| {name} | {len(g.reports)} | " + " | ".join(row) + f" | {fill_text} |")
        lines.append("")
    missing = [m for g in groups for m in g.missing]
    if missing:
        lines += [f"Unfinished members (left out of the means): {', '.join(missing)}.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    return pages.main(argv, description=__doc__.split("\n\n")[0], default_out=ROOT / "docs" / "sensitivity.md",
                      write_page=page, wrote=lambda out: f"wrote {out} and {out.with_name(out.stem + '_tornado.png').name}")


if __name__ == "__main__":
    sys.exit(main())

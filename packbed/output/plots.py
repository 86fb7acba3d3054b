"""PNG plots and CSV tables of finished runs, one pair of files per quantity.

Each quantity reads one analyser's result from ``report.json``: the global
porosity curve eps(h) (``geometric``), the radial profile (``radial``), the
top view and radial distribution of centres (``centres``), the overlap
histogram (``overlap``), the axial profile (``axial``) and, from
``contacts``, the coordination number (its table: the contact list), the
orientation and their radial profiles. Several runs go
into one plot per quantity, one series each, labelled by pipeline name and
seed. A quantity whose analyser did not run is left out.

Figures are drawn on :class:`matplotlib.figure.Figure` with the Agg canvas,
so nothing here touches pyplot's global state or needs a display.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from packbed.solids.bed import atomic_write_bytes
from packbed.output.tables import write_table

DPI = 150


@dataclass
class Series:
    """One analyser result of one run, as a plot draws it."""

    label: str
    result: dict[str, Any]
    report: dict[str, Any]

    def param(self, name: str, default: Any = None) -> Any:
        return self.result.get("params", {}).get(name, default)


@dataclass
class Quantity:
    stem: str  # file name of the plot and the table, without suffix
    analyser: str
    columns: tuple[str, ...]
    rows: Callable[[dict[str, Any]], Iterable[Sequence[Any]]]
    draw: Callable[[Any, list[Series]], None]
    usable: Callable[[dict[str, Any]], bool]
    size: tuple[float, float] = (7.0, 4.8)


def run_labels(reports: Sequence[dict[str, Any]], dirs: Sequence[Path]) -> list[str]:
    """``<pipeline name> seed <seed>``; the run directory's name is added where two runs would read alike."""
    labels = [f"{r.get('pipeline', {}).get('name', '?')} seed {r.get('seed')}" for r in reports]
    return [f"{label} ({Path(d).name})" if labels.count(label) > 1 else label for label, d in zip(labels, dirs)]


def collect(runs: Sequence[tuple[str, dict[str, Any]]], quantity: Quantity) -> list[Series]:
    out = []
    for label, report in runs:
        for key, result in report.get("analysers", {}).items():
            if result.get("analyser", key) == quantity.analyser and quantity.usable(result):
                out.append(Series(label if key == quantity.analyser else f"{label} [{key}]", result, report))
    return out


def _joined(values: Iterable[Any], fmt: str = "{:g}") -> str:
    unique = sorted({v for v in values if v is not None})
    return " / ".join(fmt.format(v) for v in unique)


def _title(ax, title: str, subtitle: str = "") -> None:
    ax.set_title(title + (f"\n{subtitle}" if subtitle else ""), fontsize=11)


def _legend(ax, series: list[Series], **kwargs) -> None:
    if series:
        ax.legend(fontsize=8, framealpha=0.9, **kwargs)


def _mark_axis(ax, series: list[Series]) -> None:
    """A dotted line where ξ reaches the column axis (ξ = Rc), so the right end of the plot reads."""
    for rc in sorted({s.result["column_radius"] for s in series if "column_radius" in s.result}):
        ax.axvline(rc, color="0.4", ls=":", lw=1)
        ax.annotate("column axis", (rc, 1.0), xycoords=("data", "axes fraction"), xytext=(-3, -3),
                    textcoords="offset points", ha="right", va="top", fontsize=8, color="0.3")


# ---- the quantities --------------------------------------------------------


def draw_height(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    for s in series:
        ax.plot(s.result["curve"]["h"], s.result["curve"]["porosity"], lw=1.5,
                label=f"{s.label}: ε = {s.result['porosity']:.4f} at h = {s.result['h']:.3g} Dp")
    ax.set_xlabel("height of the plane h / Dp")
    ax.set_ylabel("porosity ε(h) below the plane")
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    _title(ax, "Global porosity below height h, from element centres",
           "ε(h) = 1 − N(h)·Vp / (π·Rc²·h), N(h) = elements with their centre below h")
    _legend(ax, series)


def draw_radial(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    for s in series:
        r = s.result
        ax.errorbar(r["xi"], r["porosity"], yerr=r["stderr"], fmt="-o", ms=2.5, lw=1.2, elinewidth=0.8, capsize=1.5,
                    label=f"{s.label}: z = {r['z_min']:.3g}–{r['z_max']:.3g} Dp, ring mean ε = {r['mean']:.4f}")
    ax.set_xlabel("distance from the wall ξ = (Rc − r) / Dp")
    ax.set_ylabel("porosity ε of the ring")
    ax.set_xlim(left=0)
    ax.set_ylim(0, 1.05)
    ax.axhline(1.0, color="0.6", lw=0.8, ls=":")
    _mark_axis(ax, series)
    ax.grid(alpha=0.3)
    widths = _joined(s.param("width") for s in series)
    _title(ax, "Radial porosity profile (ξ = 0 at the wall)",
           f"coaxial rings {widths} Dp wide; error bars ±1 Monte Carlo standard error")
    _legend(ax, series, loc="lower right")


def draw_centres_top(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    from matplotlib.patches import Circle

    single = len(series) == 1
    for s in series:
        r = s.result
        label = f"{s.label}: {r['elements']} centres with z = {r['z_min']:.3g}–{r['z_max']:.3g} Dp"
        if single:  # one bed: colour tells the height; several: colour tells the bed
            dots = ax.scatter(r["x"], r["y"], c=r["z"], s=10, cmap="viridis", edgecolors="none", alpha=0.85,
                              label=label)
            fig.colorbar(dots, ax=ax, label="centre height z / Dp", shrink=0.85)
        else:
            ax.scatter(r["x"], r["y"], s=8, edgecolors="none", alpha=0.6, label=label)
    for rc in sorted({s.result["column_radius"] for s in series}):
        ax.add_patch(Circle((0.0, 0.0), rc, fill=False, color="black", lw=1.5))
    rc_max = max(s.result["column_radius"] for s in series)
    ax.plot([], [], color="black", lw=1.5, label="column wall")  # a legend entry for the circle(s)
    ax.set_xlim(-1.05 * rc_max, 1.05 * rc_max)
    ax.set_ylim(-1.05 * rc_max, 1.05 * rc_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x / Dp")
    ax.set_ylabel("y / Dp")
    _title(ax, "Element centres seen from above (top view of the column)")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, frameon=False)


def draw_centres_radial(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    for s in series:
        h = s.result["radial"]
        edges = np.append(h["xi_lo"], h["xi_hi"][-1])
        density = np.array([np.nan if d is None else d for d in h["density"]], dtype=float)
        ax.stairs(density, edges, lw=1.5, label=f"{s.label}: {s.result['elements']} centres")
    ax.set_xlabel("distance of the centre from the wall ξ = (Rc − r) / Dp")
    ax.set_ylabel("centres per unit volume / Dp⁻³")
    ax.set_xlim(left=0)
    _mark_axis(ax, series)
    ax.grid(alpha=0.3)
    bins = _joined(s.param("bin_width") for s in series)
    _title(ax, "Radial distribution of element centres", f"number density in coaxial rings {bins} Dp wide")
    _legend(ax, series)


def draw_overlap(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    top = max(max(s.result["max_overlap"], default=0.0) for s in series) or 1e-3
    bins = max(int(s.param("bins", 20)) for s in series)
    edges = np.linspace(0.0, top, bins + 1)
    for s in series:
        r = s.result
        counts, _ = np.histogram(r["max_overlap"], bins=edges)
        step = ax.stairs(counts, edges, lw=1.5,
                         label=f"{s.label}: mean {r['mean']:.3g}, max {r['max']:.3g} ({len(r['elements'])} el.)")
        ax.axvline(r["mean"], color=step.get_edgecolor(), ls="--", lw=1)
    ax.set_xlabel("largest overlap of an element with its neighbours δmax / Dp")
    ax.set_ylabel("elements")
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    points = _joined((s.result["points_per_element"] for s in series), "{:,}")
    _title(ax, "Overlap of frozen elements (dashed: mean)",
           f"deepest of {points} surface points per element inside any other element")
    _legend(ax, series)


def draw_axial(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    for s in series:
        r = s.result
        p, err, z = np.asarray(r["porosity"]), np.asarray(r["stderr"]), np.asarray(r["z"])
        (line,) = ax.plot(p, z, lw=1.2, label=s.label)
        ax.fill_betweenx(z, p - err, p + err, color=line.get_color(), alpha=0.25, lw=0)
        if "bed_height" in s.report:
            ax.axhline(s.report["bed_height"], color=line.get_color(), ls=":", lw=1)
    ax.set_xlabel("porosity ε of the slice")
    ax.set_ylabel("height z / Dp")
    ax.set_xlim(0, 1.05)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    thickness = _joined(s.param("thickness") for s in series)
    _title(ax, "Axial porosity profile",
           f"horizontal slices {thickness} Dp thick\nband: ±1 standard error; dotted: highest centre")
    _legend(ax, series, loc="lower left")


def draw_coordination(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    for index, s in enumerate(series):
        c = s.result["coordination"]
        line = None
        for zone, style in (("interior", "-"), ("wall_zone", "--")):
            counts = np.asarray(c["distribution"][zone], dtype=float)
            if not counts.sum():
                continue
            edges = np.arange(len(counts) + 1) - 0.5
            label = None
            if line is None:
                fmt = lambda v: "–" if v is None else f"{v:.2f}"  # noqa: E731
                label = f"{s.label}: mean {fmt(c['mean'])} (interior {fmt(c['interior'])}, wall zone {fmt(c['wall_zone'])})"
            line = ax.stairs(counts / counts.sum(), edges, lw=1.5, ls=style, label=label, color=f"C{index}")
    ax.set_xlabel("coordination number (element–element contacts of an element)")
    ax.set_ylabel("share of elements")
    ax.set_xlim(left=-0.5)
    ax.grid(alpha=0.3)
    tolerance = _joined(s.param("tolerance") for s in series)
    zone = _joined(s.param("wall_zone") for s in series)
    _title(ax, "Coordination number (solid: interior, dashed: wall zone)",
           f"contact: gap below {tolerance} Dp; wall zone: centre within {zone} Dp of the wall")
    _legend(ax, series)


def draw_orientation(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    for s in series:
        o = s.result["orientation"]
        edges = np.asarray(o["histogram"]["edges"])
        counts = np.asarray(o["histogram"]["counts"], dtype=float)
        if counts.sum():
            ax.stairs(counts / counts.sum(), edges, lw=1.5, label=f"{s.label}: S = {o['order_parameter']:.3f}")
    edges = np.radians(np.linspace(0.0, 90.0, 19))
    ax.stairs(np.cos(edges[:-1]) - np.cos(edges[1:]), np.degrees(edges), color="0.4", ls="--", lw=1,
              label="isotropic (S = 0)")
    ax.set_xlabel("angle θ of the element axis to the column axis / degrees")
    ax.set_ylabel("share of elements")
    ax.set_xlim(0, 90)
    ax.grid(alpha=0.3)
    _title(ax, "Orientation of the elements", "nematic order parameter S = <(3 cos²θ − 1)/2>")
    _legend(ax, series)


def draw_contacts_radial(fig, series: list[Series]) -> None:
    ax = fig.add_subplot()
    order = ax.twinx()
    for s in series:
        r = s.result["radial"]
        xi = 0.5 * (np.asarray(r["xi_lo"]) + np.asarray(r["xi_hi"]))
        as_float = lambda key: np.array([np.nan if v is None else v for v in r[key]], dtype=float)  # noqa: E731
        (line,) = ax.plot(xi, as_float("coordination"), "-o", ms=2.5, lw=1.2,
                          label=f"{s.label}: mean {s.result['coordination']['mean'] or float('nan'):.2f}, "
                                f"S = {s.result['orientation']['order_parameter'] or float('nan'):.3f}")
        order.plot(xi, as_float("order_parameter"), "--s", ms=2.5, lw=1.0, color=line.get_color())
    ax.set_ylabel("mean coordination number (solid)")
    order.set_ylabel("order parameter S (dashed)")
    order.axhline(0.0, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("distance of the centre from the wall ξ = (Rc − r) / Dp")
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    _mark_axis(ax, series)
    widths = _joined(s.param("bin_width") for s in series)
    _title(ax, "Coordination number and orientation against the distance from the wall",
           f"rings {widths} Dp wide by the centre's distance from the wall")
    _legend(ax, series)


def _contact_rows(result: dict[str, Any]) -> Iterable[Sequence[Any]]:
    c = result["contacts"]
    kinds = {-1: "wall", -2: "base"}
    return zip(c["element"], (kinds.get(o, o) for o in c["other"]), c["gap"], c["x"], c["y"], c["z"],
               c["nx"], c["ny"], c["nz"])


def _contacts_profile_rows(result: dict[str, Any]) -> Iterable[Sequence[Any]]:
    r = result["radial"]
    return zip(r["xi_lo"], r["xi_hi"], r["elements"], r["coordination"], r["order_parameter"], r["wall_contacts"])


def _orientation_rows(result: dict[str, Any]) -> Iterable[Sequence[Any]]:
    theta = result["orientation"]["theta"]
    return zip(range(len(theta)), theta, result["coordination"]["per_element"])


def _has(key: str) -> Callable[[dict[str, Any]], bool]:
    return lambda result: result.get(key) is not None


QUANTITIES: tuple[Quantity, ...] = (
    Quantity("porosity_height", "geometric", ("run", "h", "porosity"),
             lambda r: zip(r["curve"]["h"], r["curve"]["porosity"]), draw_height, _has("curve")),
    Quantity("radial_porosity", "radial", ("run", "xi", "r_inner", "r_outer", "porosity", "stderr", "points"),
             lambda r: zip(r["xi"], r["r_inner"], r["r_outer"], r["porosity"], r["stderr"], r["points"]),
             draw_radial, _has("porosity")),
    Quantity("centres_top", "centres", ("run", "x", "y", "z", "kind"),
             lambda r: zip(r["x"], r["y"], r["z"], r["kind"]), draw_centres_top, _has("x"), size=(7.0, 6.0)),
    Quantity("centres_radial", "centres", ("run", "xi_lo", "xi_hi", "count", "density"),
             lambda r: zip(r["radial"]["xi_lo"], r["radial"]["xi_hi"], r["radial"]["counts"], r["radial"]["density"]),
             draw_centres_radial, _has("radial")),
    Quantity("overlap", "overlap", ("run", "element", "max_overlap"),
             lambda r: zip(r["elements"], r["max_overlap"]), draw_overlap, _has("mean")),
    Quantity("axial_porosity", "axial", ("run", "z_lo", "z_hi", "porosity", "stderr", "points"),
             lambda r: zip(r["z_lo"], r["z_hi"], r["porosity"], r["stderr"], r["points"]),
             draw_axial, _has("porosity"), size=(6.0, 7.0)),
    # the contact list is the table of the coordination plot
    Quantity("contacts", "contacts", ("run", "element", "other", "gap", "x", "y", "z", "nx", "ny", "nz"),
             _contact_rows, draw_coordination, _has("contacts")),
    Quantity("orientation", "contacts", ("run", "element", "theta_deg", "coordination"),
             _orientation_rows, draw_orientation, _has("orientation")),
    Quantity("contacts_radial", "contacts",
             ("run", "xi_lo", "xi_hi", "elements", "coordination", "order_parameter", "wall_contacts"),
             _contacts_profile_rows, draw_contacts_radial, _has("radial")),
)


def save_figure(fig, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def write_outputs(runs: Sequence[tuple[str, dict[str, Any]]], out_dir: Path) -> list[Path]:
    """Plot and tabulate every quantity the runs have; returns the files written (PNG, CSV pairs)."""
    from matplotlib.figure import Figure

    out_dir = Path(out_dir)
    written: list[Path] = []
    for quantity in QUANTITIES:
        series = collect(runs, quantity)
        if not series:
            continue
        fig = Figure(figsize=quantity.size, layout="constrained")
        quantity.draw(fig, series)
        written.append(save_figure(fig, out_dir / f"{quantity.stem}.png"))
        rows = ((s.label, *row) for s in series for row in quantity.rows(s.result))
        written.append(write_table(out_dir / f"{quantity.stem}.csv", quantity.columns, rows))
    return written

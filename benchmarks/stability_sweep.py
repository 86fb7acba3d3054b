"""Numerical stability at the extremes (issue 5): each parameter to both ends, every bed audited.

    python benchmarks/stability_sweep.py --write    # the tables of docs/stability.md

Each point is the published pipeline (SPEC section 3: k = 100, dt = 1e-3,
eps_s = eps_phi = 1e-5, C_F = C_M = 1, 750 markers, fixed step, equilateral
cylinders) in a small column (Dc = 4) with one parameter moved. The point
either is refused when the pipeline is built (the one-line message is
recorded) or is filled with ``--seeds`` seeds of ``--elements`` elements and
audited by :func:`audit`:

* no NaN or inf in any centre or quaternion;
* no element lost: the bed holds every element asked for;
* every element inside the column and above the base to within the overlap
  bound (:func:`packbed.config.limits.overlap_bound`), on a dense surface cloud;
* no element frozen while still moving: each element the engine marked at
  rest is re-tested with the NumPy twin of the force assembly
  (``tests/naive.py``, no code shared with the kernel) against the elements
  frozen before it: ``C_F dt |F| < eps_s``, ``C_M dt |M| < eps_phi``, at
  least one contact, and a net force of at most a tenth of the weight (else
  it was still sliding or falling at more than a tenth of its free-fall
  speed); every other element is step-capped, flagged in ``bed.status`` and
  counted in ``Run.counts()``;
* overlap: the deepest point of each element's dense surface cloud inside
  another element, against the bound;
* walls through walls: pairs of points facing each other across the
  thinnest section of a ring or cylinder that both lie inside one other
  element (:func:`crossings_of`).

Two more tables run with the limits of :mod:`packbed.config.limits` switched off:
points on both sides of each limit, and marker count against stiffness for
the two terms of the overlap bound. ``--write`` replaces the part of
docs/stability.md between the ``<!-- sweep:begin -->`` and
``<!-- sweep:end -->`` lines; the raw figures go to
benchmarks/.cache/stability.json (``--from-cache`` renders them again).
``--only k,dt`` runs some parameters.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests"))  # the NumPy twins of the kernels

import naive  # noqa: E402

from packbed.engine import Run  # noqa: E402
from packbed.errors import PackbedError  # noqa: E402
from packbed.kernels import settle as K  # noqa: E402
from packbed.kernels.points import depths  # noqa: E402
from packbed.kernels.rotation import matrices  # noqa: E402
from packbed.config.limits import REST_BAND_FRACTION, SINK_POWER, marker_spacing, overlap_bound  # noqa: E402
from packbed.plugin.manager import load_plugins  # noqa: E402
from packbed.pipeline import build_pipeline  # noqa: E402

DOC = ROOT / "docs" / "stability.md"
BEGIN, END = "<!-- sweep:begin -->", "<!-- sweep:end -->"
COMMAND = "python benchmarks/stability_sweep.py --write"

#: The published pipeline in a small column; every point changes one thing.
BASE: dict[str, Any] = {
    "name": "sweep",
    "seed": 1,
    "column": {"diameter": 4.0},
    "particles": [{"shape": "cylinder", "diameter": 1.0, "height": 1.0, "markers": 750}],
    "stages": [{"name": "gravity", "forces": ["gravity"]}],
    "settle": {"preset": "published"},
    "stop": {"fill_height": None, "max_elements": 12},
    "analysers": [],
}

DENSE_STAGES = [
    {"name": "gravity", "forces": ["gravity"]},
    {"name": "press", "forces": ["gravity", {"force": "centrifugal", "magnitude": 1.0}]},
    {"name": "gravity-final", "forces": ["gravity"]},
]

#: Dense surface points per element for the overlap and container audits.
DENSE_POINTS = 5000


def pipeline_data(settle: dict | None = None, particle: dict | None = None, column: float | None = None,
                  f_cf: float | None = None, elements: int | None = None, seed: int = 1) -> dict[str, Any]:
    """:data:`BASE` with one thing changed: settle keys, particle keys, the column, a dense press of ``f_cf``."""
    data = copy.deepcopy(BASE)
    data["seed"] = seed
    data["settle"].update(settle or {})
    data["particles"][0].update(particle or {})
    if column is not None:
        data["column"]["diameter"] = column
    if f_cf is not None:
        data["stages"] = copy.deepcopy(DENSE_STAGES)
        data["stages"][1]["forces"][1]["magnitude"] = f_cf
    if elements is not None:
        data["stop"]["max_elements"] = elements
    return data


# --------------------------------------------------------------------------------------------
# the audit
# --------------------------------------------------------------------------------------------


def through_pairs(shape: Any, n_around: int = 360, n_along: int = 41) -> tuple[np.ndarray, np.ndarray] | None:
    """Pairs of surface points facing each other across the thinnest section of a cylinder or ring (local frame).

    Ring: the outer and inner wall, at the same angle and height. Flat
    cylinder (H <= D): the two caps, at the same radius and angle. Long
    cylinder: opposite lines of the side wall. Rows closer than that
    thickness to an edge are left out: an element resting on an edge sinks a
    little into both faces there. ``None`` for other shapes.
    """
    radius, height = getattr(shape, "radius", None), getattr(shape, "height", None)
    if radius is None or height is None:
        return None
    half, inner = 0.5 * height, float(getattr(shape, "inner_radius", 0.0))
    theta = np.linspace(0.0, 2.0 * math.pi, n_around, endpoint=False)
    if inner > 0.0 or height > 2.0 * radius:
        thickness = radius - inner if inner > 0.0 else 2.0 * radius
        if not half > thickness:
            return None
        a, z = np.meshgrid(theta, np.linspace(thickness - half, half - thickness, n_along))
        a, z = a.ravel(), z.ravel()
        far = inner if inner > 0.0 else -radius  # a negative radius: the opposite line
        return (np.column_stack([radius * np.cos(a), radius * np.sin(a), z]),
                np.column_stack([far * np.cos(a), far * np.sin(a), z]))
    if not radius > height:
        return None
    a, r = np.meshgrid(theta, np.sqrt(np.linspace(0.0, (radius - height) ** 2, n_along)))
    a, r = a.ravel(), r.ravel()
    return (np.column_stack([r * np.cos(a), r * np.sin(a), np.full(a.size, half)]),
            np.column_stack([r * np.cos(a), r * np.sin(a), np.full(a.size, -half)]))


def crossings_of(run: Run, index: int, rotation: np.ndarray, centre: np.ndarray) -> int:
    """Points where another element passes right through element ``index`` (see :func:`through_pairs`).

    Two surface points facing each other across the thinnest section that
    both lie inside one other element mean that element spans the whole
    section: a wall through a wall. The overlap depth cannot show this, as no
    point lies deeper than half the section inside it.
    """
    g = run.geometry
    pairs = through_pairs(run.shapes[g.kinds[index]])
    if pairs is None:
        return 0
    near, far = (p @ rotation.T + centre for p in pairs)
    through = np.zeros(len(near), dtype=bool)
    for j in range(g.n):
        if j == index or np.linalg.norm(g.centres[j] - centre) >= g.brad[j] + g.brad[index]:
            continue
        solid = naive.solid_of(run.shapes[g.kinds[j]].describe())
        element = naive.Element(solid, g.centres[j], g.quats[j])
        through |= solid.inside(element.to_local(near)) & solid.inside(element.to_local(far))
    return int(through.sum())


def audit(run: Run, bed: Any, dense: int = DENSE_POINTS) -> dict[str, Any]:
    """Every check of the issue on a filled bed; ``problems`` lists what failed, in words."""
    pipeline = run.pipeline
    s = pipeline.settle
    g = run.geometry
    n = len(bed.centres)
    problems: list[str] = []
    wanted = pipeline.stop.max_elements
    if n != wanted:
        problems.append(f"{n} elements in the bed, {wanted} asked for")
    finite = bool(np.isfinite(bed.centres).all() and np.isfinite(bed.quats).all())
    if not finite:
        problems.append("non-finite centre or quaternion")
    status = np.array([r["status"] for r in run.state.records])
    capped = int((status == K.STATUS_CAPPED).sum())
    if not np.array_equal(bed.status, status) or run.counts()["step_capped"] != capped:
        problems.append("step-capped elements not reported consistently (bed.status, records, counts)")
    bounds = [overlap_bound(pipeline, kind) for kind in range(len(pipeline.particles))]

    last = run.stages[-1]
    rest_band_f = s.eps_translation / (s.mobility_translation * s.time_step)
    rest_band_m = s.eps_rotation / (s.mobility_rotation * s.time_step)
    rotations = matrices(bed.quats) if n else np.empty((0, 3, 3))
    solids = [naive.solid_of(shape.describe()) for shape in run.shapes]
    clouds = [np.ascontiguousarray(shape.markers(dense)) for shape in run.shapes]
    worst_overlap = worst_container = worst_force = worst_residual = 0.0
    crossings = moving = sliding = unsupported = over_bound = outside = 0
    weight = float(np.linalg.norm(last.uniform))
    climbs = bool(pipeline.contact and type(pipeline.contact).contact_function is not None)
    for i in range(n):
        kind = int(bed.kinds[i])
        bound = bounds[kind]
        points = clouds[kind] @ rotations[i].T + bed.centres[i]
        depth = float(depths(g, points, exclude=i).max()) if n > 1 else 0.0
        protrusion = max(float((np.hypot(points[:, 0], points[:, 1]) - pipeline.column_radius).max()),
                         float((-points[:, 2]).max()), 0.0)
        worst_overlap, worst_container = max(worst_overlap, depth), max(worst_container, protrusion)
        over_bound += depth > bound
        outside += protrusion > bound
        crossings += crossings_of(run, i, rotations[i], bed.centres[i]) > 0
        if status[i] != K.STATUS_REST:
            continue
        if last.n_fields:  # the twin has no field forces; the sweep's last stages never have one
            continue
        if climbs:
            # the twin has the markers only, not the points the exact model found and kept as markers:
            # hold the element to the kernel's own final forces instead
            final = run.state.records[i]["stages"][-1]
            worst_force = max(worst_force, final["force"] / rest_band_f)
            worst_residual = max(worst_residual, final["force"] / weight) if weight > 0.0 else worst_residual
            sliding += weight > 0.0 and final["force"] > REST_BAND_FRACTION * weight
            moving += final["force"] > rest_band_f or final["moment"] > rest_band_m
            unsupported += final["contacts"] + final["exact_contacts"] == 0
            continue
        before = [naive.Element(solids[int(bed.kinds[j])], bed.centres[j], bed.quats[j])
                  for j in range(i) if np.linalg.norm(bed.centres[j] - bed.centres[i]) < g.brad[j] + g.brad[i]]
        twin = naive.marker_forces(bed.centres[i], bed.quats[i], run.markers[kind], last.uniform,
                                   s.stiffness, pipeline.column_radius, before)
        force, moment = float(np.linalg.norm(twin["force"])), float(np.linalg.norm(twin["moment"]))
        worst_force = max(worst_force, force / rest_band_f)
        worst_residual = max(worst_residual, force / weight) if weight > 0.0 else worst_residual
        sliding += weight > 0.0 and force > REST_BAND_FRACTION * weight
        # the twin sums in another order: allow for rounding of forces of size k * depth
        slack = 1e-9 * (1.0 + s.stiffness * twin["max_depth"] * twin["contacts"])
        moving += force > rest_band_f + slack or moment > rest_band_m + slack
        unsupported += twin["contacts"] == 0
    if over_bound:
        problems.append(f"{over_bound} element(s) overlap another deeper than the bound {max(bounds):.3g}")
    if outside:
        problems.append(f"{outside} element(s) outside the column or below the base by more than {max(bounds):.3g}")
    if moving:
        problems.append(f"{moving} element(s) frozen as at rest with |F| or |M| above the rest band")
    if sliding:
        problems.append(f"{sliding} element(s) frozen with |F| above {REST_BAND_FRACTION:g} of the weight (still moving)")
    if unsupported:
        problems.append(f"{unsupported} element(s) frozen with no contact")
    if crossings:
        problems.append(f"{crossings} element(s) with another one through a wall")
    steps = [sum(stage["steps"] for stage in r["stages"]) for r in run.state.records]
    sink = max((stage["max_depth"] for r in run.state.records for stage in r["stages"]), default=0.0)
    return {
        "elements": n,
        "finite": finite,
        "step_capped": capped,
        "travel_capped_steps": run.counts()["travel_capped_steps"],
        "bound": max(bounds) if bounds else 0.0,
        "overlap": worst_overlap,
        "container": worst_container,
        "rest_force_over_band": worst_force,
        "rest_force_over_weight": worst_residual,
        "unsupported": unsupported,
        "crossings": crossings,
        "rest_depth": sink,
        "mean_steps": float(np.mean(steps)) if steps else 0.0,
        "problems": problems,
    }


@contextlib.contextmanager
def unchecked():
    """Build pipelines without :func:`packbed.config.limits.check_limits`: to measure what a refusal prevents."""
    import packbed.pipeline as module

    saved = module.check_limits
    module.check_limits = lambda *args, **kwargs: None
    try:
        yield
    finally:
        module.check_limits = saved


def run_point(data: dict[str, Any], plugins: Any, checked: bool = True) -> dict[str, Any]:
    """Build and fill one pipeline: ``{"refused": message}`` or the audit, with the fill's wall and CPU time."""
    try:
        with contextlib.nullcontext() if checked else unchecked():
            pipeline = build_pipeline(copy.deepcopy(data), "sweep.yaml", lambda key: None, plugins)
    except PackbedError as exc:
        return {"refused": str(exc)}
    run = Run(pipeline, plugins)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        bed = run.fill()
    except PackbedError as exc:  # a non-finite state stops a run with a one-line error
        return {"failed": str(exc)}
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    result = audit(run, bed)
    particle = pipeline.particles[0]
    result.update(seconds=wall, cpu_seconds=cpu, spacing=marker_spacing(particle.shape, particle.markers))
    return result


# --------------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------------

RING = {"shape": "raschig_ring", "diameter": 1.0, "height": 1.0}


def ring_markers(inner: float, spacing: float) -> int:
    """Markers that put those of a D = H = 1 ring with this bore ``spacing`` apart (as the limits count)."""
    from packbed_shapes.raschig_ring import RaschigRing

    from packbed.config.limits import markers_for_spacing

    return markers_for_spacing(RaschigRing(inner_diameter=inner), spacing)


def main_points() -> list[tuple[str, str, dict[str, Any]]]:
    """(parameter, value as shown, pipeline_data keywords): the issue's ranges, published value included."""
    out: list[tuple[str, str, dict[str, Any]]] = []
    for k in (1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6):
        out.append(("k", f"{k:g}", {"settle": {"stiffness": k}}))
    for k in (1e4, 1e5, 1e6):  # the adaptive step of settle.preset fast, for comparison
        out.append(("k (fast preset)", f"{k:g}", {"settle": {"stiffness": k, "preset": "fast"}}))
    for dt in (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1):
        # a smaller dt means proportionally more steps: fewer elements keep the point short
        out.append(("dt", f"{dt:g}", {"settle": {"time_step": dt}, "elements": 6 if dt < 1e-3 else None}))
    for m in (20, 100, 750, 3000, 20000):
        out.append(("markers", f"{m}", {"particle": {"markers": m}, "elements": 5 if m > 3000 else None}))
    for height in (0.1, 0.3, 1.0, 3.0, 10.0):
        out.append(("H/D", f"{height:g} (D = 1)", {"particle": {"height": height}}))
    out.append(("H/D", "10 (D = 0.1, H = 1)", {"particle": {"diameter": 0.1, "height": 1.0}}))
    # 2,600 and 17,400 markers: just above what the refusals of 750 ask for
    for inner, markers in ((0.5, 750), (0.8, 750), (0.9, 750), (0.9, 2600), (0.96, 750), (0.96, 15800), (0.96, 17400)):
        out.append(("ring wall", f"{0.5 * (1.0 - inner):.0%} ({markers} markers)",
                    {"particle": {**RING, "inner_diameter": inner, "markers": markers},
                     "elements": 5 if markers > 3000 else None}))
    for dc in (1.1, 1.5, 2.0, 4.0, 10.0, 50.0):
        out.append(("Dc/Dp", f"{dc:g}", {"column": dc}))
    for f in (0.0, 1.0, 10.0, 100.0):
        out.append(("F_CF", f"{f:g}", {"f_cf": f}))
    for eps in (1e-9, 1e-7, 1e-5, 1e-4, 1e-3, 1e-2):
        out.append(("eps_s", f"{eps:g}", {"settle": {"eps_translation": eps}}))
    # the exact contact model (settle.contact: exact) at the ends of the ranges it changes most
    exact = {"contact": "exact"}
    for k in (1.0, 100.0, 1e3, 1e6):
        out.append(("k (exact contact)", f"{k:g}", {"settle": {**exact, "stiffness": k}}))
    for dt in (1e-4, 1e-1):
        out.append(("dt (exact contact)", f"{dt:g}", {"settle": {**exact, "time_step": dt}, "elements": 6 if dt < 1e-3 else None}))
    for m in (20, 750):
        out.append(("markers (exact contact)", f"{m}", {"settle": dict(exact), "particle": {"markers": m}}))
    out.append(("ring wall (exact contact)", "10% (750 markers)",
                {"settle": dict(exact), "particle": {**RING, "inner_diameter": 0.8, "markers": 750}}))
    out.append(("F_CF (exact contact)", "100", {"settle": dict(exact), "f_cf": 100.0}))
    return out


def boundary_points() -> list[tuple[str, str, dict[str, Any]]]:
    """Points on both sides of each limit, all run with the limits switched off."""
    out: list[tuple[str, str, dict[str, Any]]] = []
    for eps in (1e-4, 2e-4, 5e-4, 1e-3):
        out.append(("rest band", f"eps_s = {eps:g} (band {eps / 1e-3:g} W)", {"settle": {"eps_translation": eps}}))
    for inner in (0.9, 0.8):
        wall = 0.5 * (1.0 - inner)
        for ratio in (0.8, 1.0, 1.2, 1.4):
            markers = ring_markers(inner, ratio * wall)
            out.append(("spacing / wall", f"ring wall {wall:g}, s = {ratio:g} x wall ({markers} markers)",
                        {"particle": {**RING, "inner_diameter": inner, "markers": markers}}))
    ring10 = {**RING, "inner_diameter": 0.8}
    for label, keywords in (("k = 30", {"settle": {"stiffness": 30.0}}), ("k = 50", {"settle": {"stiffness": 50.0}}),
                            ("k = 100", {}), ("F_CF = 1", {"f_cf": 1.0}), ("F_CF = 2", {"f_cf": 2.0}),
                            ("F_CF = 4", {"f_cf": 4.0}), ("F_CF = 10", {"f_cf": 10.0})):
        out.append(("sink / wall", f"ring wall 0.1, 750 markers, {label}", {"particle": ring10, **keywords}))
    for label, keywords in (("k = 1", {"settle": {"stiffness": 1.0}}), ("k = 10", {"settle": {"stiffness": 10.0}}),
                            ("k = 30", {"settle": {"stiffness": 30.0}}), ("k = 100", {}),
                            ("F_CF = 10", {"f_cf": 10.0}), ("F_CF = 100", {"f_cf": 100.0})):
        out.append(("sink / wall", f"disc H = 0.1, 750 markers, {label}", {"particle": {"height": 0.1}, **keywords}))
    return out


def bound_points() -> list[tuple[str, str, dict[str, Any]]]:
    """Marker count and stiffness crossed: the two terms of :func:`packbed.config.limits.overlap_bound`."""
    out = []
    for markers in (20, 100, 750, 5000):
        ks = (1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6) if markers == 750 else (1.0, 100.0, 1e4)
        for k in ks:
            out.append(("bound", f"{markers} markers, k = {k:g}",
                        {"particle": {"markers": markers}, "settle": {"stiffness": k},
                         "elements": 6 if markers > 3000 else None}))
    return out


def _fill(parameter, shown, keywords, plugins, seeds, elements, checked):
    keywords = dict(keywords)
    n = keywords.pop("elements", None) or elements
    results = [run_point(pipeline_data(**keywords, elements=n, seed=seed), plugins, checked) for seed in range(1, seeds + 1)]
    return {"parameter": parameter, "value": shown, "elements": n, "seeds": seeds, "results": results}


def sweep(only: set[str] | None, seeds: int, elements: int, boundary: bool = True) -> dict[str, list[dict[str, Any]]]:
    plugins = load_plugins()
    run_point(pipeline_data(elements=2), plugins)  # compile the kernels before any clock starts
    rows, limits = [], []
    for parameter, shown, keywords in main_points():
        if only and parameter not in only:
            continue
        row = _fill(parameter, shown, keywords, plugins, seeds, elements, checked=True)
        if any("refused" in r for r in row["results"]):  # what the refusal prevents
            row["without_check"] = _fill(parameter, shown, keywords, plugins, seeds, elements, checked=False)
        rows.append(row)
        print(_line(row), flush=True)
    if boundary:
        for parameter, shown, keywords in boundary_points():
            if only and parameter not in only:
                continue
            row = _fill(parameter, shown, keywords, plugins, seeds, elements, checked=False)
            try:
                build_pipeline(pipeline_data(**{k: v for k, v in keywords.items() if k != "elements"}), "sweep.yaml",
                               lambda key: None, plugins)
                row["limits"] = ""
            except PackbedError as exc:
                row["limits"] = str(exc)
            limits.append(row)
            print(("refused | " if row["limits"] else "allowed | ") + _line(row), flush=True)
    terms = []
    if boundary:
        for parameter, shown, keywords in bound_points():
            if only and parameter not in only:
                continue
            row = _fill(parameter, shown, keywords, plugins, seeds, elements, checked=False)
            try:  # the limits stay off to measure both terms everywhere; say where they would refuse
                build_pipeline(pipeline_data(**{k: v for k, v in keywords.items() if k != "elements"}), "sweep.yaml",
                               lambda key: None, plugins)
                row["limits"] = ""
            except PackbedError as exc:
                row["limits"] = str(exc)
            terms.append(row)
            print(_line(terms[-1]), flush=True)
    return {"main": rows, "boundary": limits, "bound": terms}


def _summary(row: dict[str, Any]) -> dict[str, Any]:
    results = row["results"]
    refused = [r["refused"] for r in results if "refused" in r]
    failed = [r["failed"] for r in results if "failed" in r]
    ran = [r for r in results if "refused" not in r and "failed" not in r]
    out: dict[str, Any] = {"refused": refused[0] if refused else "", "failed": failed[0] if failed else ""}
    if ran:
        n = sum(r["elements"] for r in ran)
        out.update(
            bound=max(r["bound"] for r in ran),
            overlap=max(r["overlap"] for r in ran),
            container=max(r["container"] for r in ran),
            capped=sum(r["step_capped"] for r in ran),
            travel=sum(r["travel_capped_steps"] for r in ran),
            crossings=sum(r["crossings"] for r in ran),
            unsupported=sum(r["unsupported"] for r in ran),
            residual=max(r["rest_force_over_weight"] for r in ran),
            elements=n,
            ms=1000.0 * sum(r["seconds"] for r in ran) / n,
            cpu_ms=1000.0 * sum(r["cpu_seconds"] for r in ran) / n,
            steps=sum(r["mean_steps"] * r["elements"] for r in ran) / n,
            rest=max(r["rest_force_over_band"] for r in ran),
            problems=_merged([p for r in ran for p in r["problems"]]),
        )
    return out


def _merged(problems: list[str]) -> list[str]:
    """``"2 element(s) X"`` and ``"3 element(s) X"`` from several seeds as ``"5 element(s) X"``."""
    counts: dict[str, int] = {}
    for problem in problems:
        number, _, rest = problem.partition(" ")
        if number.isdigit():
            counts[rest] = counts.get(rest, 0) + int(number)
        else:
            counts[problem] = counts.get(problem, 0)
    return [f"{n} {rest}" if n else rest for rest, n in counts.items()]


def _line(row: dict[str, Any]) -> str:
    s = _summary(row)
    if s["refused"]:
        return f"{row['parameter']:>9} {row['value']:>22}: refused: {s['refused']}"
    if s["failed"]:
        return f"{row['parameter']:>9} {row['value']:>22}: FAILED: {s['failed']}"
    return (f"{row['parameter']:>9} {row['value']:>22}: overlap {s['overlap']:.4f} (bound {s['bound']:.4f}) "
            f"container {s['container']:.4f} capped {s['capped']}/{s['elements']} travel-capped steps {s['travel']} "
            f"crossings {s['crossings']} {s['ms']:.0f} ms/element {'; '.join(s['problems']) or 'clean'}")


def _message(text: str) -> str:
    """A refusal without its ``file:line:`` prefix, for a table cell."""
    return text.split(": ", 1)[1] if text.startswith("sweep.yaml") and ": " in text else text


def _outcome(s: dict[str, Any]) -> str:
    if s["failed"]:
        return f"**failed**: `{s['failed']}`"
    # a bare | would end the table cell
    return "runs cleanly" if not s["problems"] else "**" + "; ".join(s["problems"]).replace("|", "\\|") + "**"


def table(rows: list[dict[str, Any]]) -> str:
    head = ("| parameter | value | outcome | overlap bound | worst overlap | worst below base / past wall | "
            "step-capped | travel-capped steps | max \\|F\\|/band at rest | steps per element | ms per element |")
    lines = [head, "|" + " --- |" * 11]
    for row in rows:
        s = _summary(row)
        if s["refused"]:
            cell = f"refused: `{_message(s['refused'])}`"
            if "without_check" in row:
                w = _summary(row["without_check"])
                cell += f"<br>without the check: {_outcome(w)}"
                if not w["failed"]:
                    cell += f" (worst overlap {w['overlap']:.4f}, {w['steps']:.0f} steps per element)"
            lines.append(f"| {row['parameter']} | {row['value']} | {cell} |" + " |" * 8)
            continue
        if s["failed"]:
            lines.append(f"| {row['parameter']} | {row['value']} | {_outcome(s)} |" + " |" * 8)
            continue
        lines.append(
            f"| {row['parameter']} | {row['value']} | {_outcome(s)} | {s['bound']:.4f} | {s['overlap']:.4f} | "
            f"{s['container']:.4f} | {s['capped']} of {s['elements']} | {s['travel']} | {s['rest']:.3f} | "
            f"{s['steps']:.0f} | {s['ms']:.0f} |"
        )
    return "\n".join(lines)


def boundary_table(rows: list[dict[str, Any]]) -> str:
    head = ("| limit | point | the limits say | elements with a wall through them | frozen with no contact | "
            "largest \\|F\\| at rest / weight | worst overlap | steps per element |")
    lines = [head, "|" + " --- |" * 8]
    for row in rows:
        s = _summary(row)
        verdict = "refused" if row["limits"] else "allowed"
        if s["failed"]:
            lines.append(f"| {row['parameter']} | {row['value']} | {verdict} | {_outcome(s)} |" + " |" * 4)
            continue
        lines.append(f"| {row['parameter']} | {row['value']} | {verdict} | {s['crossings']} of {s['elements']} | "
                     f"{s['unsupported']} | {s['residual']:.3f} | {s['overlap']:.4f} | {s['steps']:.0f} |")
    return "\n".join(lines)


def bound_table(rows: list[dict[str, Any]]) -> str:
    head = ("| point | spacing s | worst overlap | overlap / s | deepest marker at rest | "
            "that / (W s^2 / k)^0.4 | bound B | worst overlap / B |")
    lines = [head, "|" + " --- |" * 8]
    for row in rows:
        s = _summary(row)
        ran = [r for r in row["results"] if "spacing" in r]
        spacing = ran[0]["spacing"]
        sink = max(r["rest_depth"] for r in ran)
        k = float(row["value"].split("k = ")[1])
        scale = (spacing * spacing / k) ** SINK_POWER  # W = 1: gravity only
        point = row["value"] + (" (refused: sink)" if row.get("limits") else "")
        lines.append(f"| {point} | {spacing:.4f} | {s['overlap']:.4f} | {s['overlap'] / spacing:.2f} | "
                     f"{sink:.3g} | {sink / scale:.2f} | {s['bound']:.4f} | {s['overlap'] / s['bound']:.2f} |")
    return "\n".join(lines)


def header(args: argparse.Namespace, seconds: float) -> str:
    return (f"Measured with `{COMMAND}` ({args.seeds} seeds x {args.elements} elements per point unless the value "
            f"says fewer, fixed step; {seconds / 60:.1f} min on {os.cpu_count()} shared cores, "
            f"{platform.processor() or platform.machine()}, Python {platform.python_version()}; "
            f"ms per element is wall time of the fill alone, kernels compiled).")


def write_doc(block: str) -> None:
    text = DOC.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{DOC} has no {BEGIN} ... {END} block to replace")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    DOC.write_text(f"{head}{BEGIN}\n{block}\n{END}{tail}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--elements", type=int, default=12)
    parser.add_argument("--only", default="", help="comma-separated parameters or limits: k, dt, markers, H/D, "
                                                   "ring wall, Dc/Dp, F_CF, eps_s, rest band, spacing / wall, sink / wall, bound")
    parser.add_argument("--write", action="store_true", help="put the tables into docs/stability.md")
    parser.add_argument("--from-cache", action="store_true", help="render the last run's figures (benchmarks/.cache) again")
    args = parser.parse_args(argv)
    only = {p.strip() for p in args.only.split(",") if p.strip()} or None
    if args.write and only and not args.from_cache:
        raise SystemExit("--write needs the whole sweep (no --only)")
    cache = HERE / ".cache" / "stability.json"
    if args.from_cache:  # tables again from the last run's figures, nothing re-run
        saved = json.loads(cache.read_text())
        rows, seconds = saved["rows"], saved["seconds"]
        args.seeds, args.elements = saved["seeds"], saved["elements"]
    else:
        t0 = time.perf_counter()
        rows = sweep(only, args.seeds, args.elements)
        seconds = time.perf_counter() - t0
        cache.parent.mkdir(exist_ok=True)
        cache.write_text(json.dumps({"rows": rows, "seconds": seconds, "seeds": args.seeds, "elements": args.elements,
                                     "only": sorted(only or [])}, indent=1, default=float))
    block = (header(args, seconds) + "\n\n#### Each parameter to both ends\n\n" + table(rows["main"])
             + "\n\n#### Both sides of each limit (limits switched off)\n\n" + boundary_table(rows["boundary"])
             + "\n\n#### The two terms of the overlap bound\n\n" + bound_table(rows["bound"]))
    print(block)
    if args.write:
        write_doc(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Mixed beds: kinds drawn by number fraction, each element's shape and parameters stored, ring bores void;
and the example pipelines run quickly."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import SMALL, merged
from packbed.solids.bed import Bed
from packbed.engine import Run
from packbed.solids.geometry import BedGeometry
from packbed.kernels.points import depths
from packbed.pipeline import build_pipeline, load_pipeline
from packbed.runs.runner import execute
from packbed.solids.sampling import cylinder_sampler, void_fraction

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "configs" / "examples").glob("*.yaml"))
FRACTIONS = (0.5, 0.3, 0.2)
PARTICLES = [
    {"shape": "cylinder", "diameter": 1.0, "height": 1.0, "fraction": FRACTIONS[0]},
    {"shape": "raschig_ring", "diameter": 1.0, "height": 1.0, "inner_diameter": 0.5, "fraction": FRACTIONS[1]},
    {"shape": "sphere", "diameter": 1.0, "fraction": FRACTIONS[2]},
]


def mixed_pipeline(plugins, n=60, seed=9):
    data = merged(SMALL, name="mixed-test", seed=seed, column={"diameter": 5.0}, particles=PARTICLES,
                  stop={"max_elements": n, "fill_height": None},
                  analysers=["geometric", {"analyser": "montecarlo", "points": 20000, "z_min": 0.5}])
    return build_pipeline(data, "mixed-test.yaml", lambda key: None, plugins)


@pytest.fixture(scope="module")
def mixed_run(plugins, tmp_path_factory):
    out = tmp_path_factory.mktemp("mixed") / "run"
    pipeline = mixed_pipeline(plugins)
    report = execute(pipeline, plugins, out)
    return out, pipeline, report


def within_binomial(counts, n, fractions, sigmas=4.0):
    """Each count within ``sigmas`` binomial standard deviations of n * p."""
    for count, p in zip(counts, fractions):
        sd = math.sqrt(n * p * (1.0 - p))
        assert abs(count - n * p) <= sigmas * sd, f"{count} of {n} drawn with p = {p}"


def test_bed_holds_each_kind_in_its_number_fraction(mixed_run):
    out, _, report = mixed_run
    bed = Bed.load(out / "bed.npz")
    assert len(bed) == 60 and report["counts"]["step_capped"] == 0
    counts = np.bincount(bed.kinds, minlength=3)
    assert np.all(counts > 0)
    within_binomial(counts, len(bed), FRACTIONS)


def test_kind_draws_follow_the_fractions_over_many_spawns(plugins):
    run = Run(mixed_pipeline(plugins), plugins)
    kinds = np.array([run.spawn()[0] for _ in range(3000)])
    within_binomial(np.bincount(kinds, minlength=3), len(kinds), FRACTIONS)


def test_bed_npz_keeps_every_shape_and_its_parameters(mixed_run, plugins):
    out, pipeline, _ = mixed_run
    bed = Bed.load(out / "bed.npz")
    assert bed.kind_table == [p.shape.describe() for p in pipeline.particles]
    assert [entry["shape"] for entry in bed.kind_table] == ["cylinder", "raschig_ring", "sphere"]
    assert bed.kind_table[1]["inner_diameter"] == 0.5
    shapes = bed.shapes(plugins)
    assert [type(s).__name__ for s in shapes] == ["Cylinder", "RaschigRing", "Sphere"]
    # the bed rebuilt from the file is the bed that was filled, kinds included
    geometry = BedGeometry.from_bed(bed, shapes)
    assert np.allclose(geometry.volumes, [shapes[k].volume() for k in bed.kinds])


def test_bed_csv_has_a_column_per_parameter_blank_where_it_does_not_apply(mixed_run):
    out, _, _ = mixed_run
    bed = Bed.load(out / "bed.npz")
    with open(out / "bed.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(bed)
    params = {key for entry in bed.kind_table for key in entry if key != "shape"}
    assert {"diameter", "height", "inner_diameter"} <= params <= set(rows[0])
    for i, row in enumerate(rows):
        entry = bed.kind_table[int(bed.kinds[i])]
        assert int(row["id"]) == i and row["shape"] == entry["shape"]
        assert [float(row[a]) for a in "xyz"] == bed.centres[i].tolist()  # exact: repr round trip
        assert [float(row[q]) for q in ("qw", "qx", "qy", "qz")] == bed.quats[i].tolist()
        for key in params:
            if key in entry:
                assert row[key] != "" and float(row[key]) == float(entry[key]), (i, key)
            else:
                assert row[key] == "", (i, key, row[key])
    shapes_seen = {row["shape"] for row in rows}
    assert shapes_seen == {"cylinder", "raschig_ring", "sphere"}
    sphere_row = next(row for row in rows if row["shape"] == "sphere")
    assert sphere_row["height"] == "" and sphere_row["inner_diameter"] == ""


def test_monte_carlo_counts_each_kind_by_its_own_volume(mixed_run, plugins):
    """Sampled over a box holding the whole bed, the solid share is the sum of the elements' own volumes
    (rings without their bores) over the box volume, up to the small overlaps of touching elements."""
    out, pipeline, _ = mixed_run
    bed = Bed.load(out / "bed.npz")
    shapes = bed.shapes(plugins)
    geometry = BedGeometry.from_bed(bed, shapes)
    margin = 0.05  # elements press a little into the base and the wall
    radius = pipeline.column_radius + margin
    top = max(c[2] + shapes[k].bounding_radius() for c, k in zip(bed.centres, bed.kinds))
    void, stderr, _ = void_fraction(geometry, cylinder_sampler(radius, -margin, top), 200000, np.random.default_rng(6))
    solid = sum(shapes[k].volume() for k in bed.kinds) / (math.pi * radius**2 * (top + margin))
    assert abs((1.0 - void) - solid) < 4 * stderr + 0.005
    # the same bed with every ring filled in would hold visibly more solid
    bores = sum(math.pi * shapes[k].inner_radius ** 2 * shapes[k].height for k in bed.kinds if k == 1)
    assert bores / (math.pi * radius**2 * (top + margin)) > 8 * stderr + 0.01


# ---- the ring's bore is void ---------------------------------------------------


@pytest.fixture(scope="module")
def one_ring(plugins):
    ring = plugins.shapes.get("raschig_ring")(diameter=1.0, height=1.0, inner_diameter=0.5)
    geometry = BedGeometry([ring], column_radius=2.0, height_hint=2.0)
    geometry.add(0, np.array([0.0, 0.0, 0.5]), np.array([1.0, 0.0, 0.0, 0.0]))  # upright on the base
    return ring, geometry


def test_points_in_a_ring_bore_have_depth_zero(one_ring):
    ring, geometry = one_ring
    rng = np.random.default_rng(4)
    n = 20000
    r = ring.inner_radius * np.sqrt(rng.random(n)) * 0.999
    theta = 2 * math.pi * rng.random(n)
    z = 0.5 + (rng.random(n) - 0.5) * 0.999
    bore = np.column_stack([r * np.cos(theta), r * np.sin(theta), z])
    assert np.all(depths(geometry, bore) == 0.0)
    wall = bore.copy()
    wall[:, :2] *= (0.5 * (ring.inner_radius + ring.radius) / np.maximum(r, 1e-12))[:, None]  # mid-wall radius
    assert np.all(depths(geometry, wall) > 0.0)


def test_monte_carlo_sees_the_bore_as_void(one_ring):
    ring, geometry = one_ring
    rng = np.random.default_rng(5)
    in_bore, _, _ = void_fraction(geometry, cylinder_sampler(ring.inner_radius * 0.999, 0.0, 1.0), 20000, rng)
    assert in_bore == 1.0
    # over the ring's envelope the void is the bore's share of the volume, (Di/D)^2 = 0.25
    envelope, stderr, _ = void_fraction(geometry, cylinder_sampler(ring.radius, 0.0, 1.0), 200000, rng)
    assert abs(envelope - 0.25) < 4 * stderr


# ---- example pipelines ----------------------------------------------------------


def test_there_are_ring_sphere_and_mixed_examples():
    assert {p.stem for p in EXAMPLES} >= {"raschig_rings", "spheres", "mixed"}


#: The work an example may take, in marker-steps (settle steps of an element times its markers, summed):
#: the largest example takes about 6e7, under a second of one core; a wall-clock limit would fail on a
#: loaded machine and pass a slow example on a fast one, this count is the same everywhere.
MAX_MARKER_STEPS = 1.2e8


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs_quickly(path, plugins, tmp_path):
    pipeline = load_pipeline(path, plugins)
    assert pipeline.settle.step == "adaptive"
    report = execute(pipeline, plugins, tmp_path / "run")
    assert report["complete"] and report["counts"]["step_capped"] == 0
    steps = sum(stage["mean_steps"] for stage in report["steps"].values()) * report["counts"]["elements"]
    work = steps * max(particle.markers for particle in pipeline.particles)
    assert work < MAX_MARKER_STEPS, f"{path.name} took {work:.3g} marker-steps; examples must stay small"
    assert all(result.get("error") is None for result in report["analysers"].values())
    bed = Bed.load(tmp_path / "run" / "bed.npz")
    assert bed.centres[:, 2].max() >= pipeline.stop.fill_height

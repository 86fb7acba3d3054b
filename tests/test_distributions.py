"""Shape parameters drawn per element: the laws, their checks before a run, and every consumer of a drawn bed."""

from __future__ import annotations

import csv
import math
import signal

import numpy as np
import pytest

from conftest import SMALL, cli_here, merged, write_yaml
from packbed.config import distributions as dist
from packbed.solids.bed import Bed
from packbed.errors import PipelineError
from packbed.config.schema import Param

LOGNORMAL = {"distribution": "lognormal", "median": 1.0, "sigma": 0.4, "min": 0.5, "max": 1.8}
DRAWN = {"particles": [{"shape": "cylinder", "diameter": 1.0, "height": LOGNORMAL, "markers": 400}],
         "stop": {"max_elements": 14, "fill_height": None}}


def law(spec, param=Param(float, 1.0, gt=0)):
    def fail(key, message):
        return PipelineError(message, key=key)

    return dist.parse(spec, param, "h", fail)


def phi(x):
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


# ---- the laws ---------------------------------------------------------------

def test_truncated_lognormal_keeps_its_bounds_and_median():
    d = law(LOGNORMAL)
    rng = np.random.default_rng(1)
    x = np.array([d.draw(rng) for _ in range(20000)])
    assert x.min() >= 0.5 and x.max() <= 1.8
    # the truncated law's median: Phi(z) halfway between Phi at the two bounds
    a, b = phi(math.log(0.5) / 0.4), phi(math.log(1.8) / 0.4)
    lo, hi = -5.0, 5.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if phi(mid) < 0.5 * (a + b) else (lo, mid)
    want = math.exp(0.4 * lo)
    assert abs(np.median(x) - want) < 0.01
    # and the spread of the truncated normal in log space (standardised bounds al, be)
    al, be = math.log(0.5) / 0.4, math.log(1.8) / 0.4
    pdf = lambda t: math.exp(-0.5 * t * t) / math.sqrt(2 * math.pi)  # noqa: E731
    z = phi(be) - phi(al)
    var = 1 + (al * pdf(al) - be * pdf(be)) / z - ((pdf(al) - pdf(be)) / z) ** 2
    assert abs(np.std(np.log(x)) - 0.4 * math.sqrt(var)) < 0.005


def test_normal_uniform_and_histograms_draw_what_they_say():
    rng = np.random.default_rng(2)
    normal = law({"distribution": "normal", "mean": 1.0, "sd": 0.1, "min": 0.9, "max": 1.3})
    x = np.array([normal.draw(rng) for _ in range(5000)])
    assert x.min() >= 0.9 and x.max() <= 1.3 and abs(np.median(x) - 1.0198) < 0.005  # cut at -1 sd: Phi(z) = (Phi(-1) + Phi(3)) / 2
    uniform = law({"distribution": "uniform", "min": 0.5, "max": 1.5})
    u = np.array([uniform.draw(rng) for _ in range(5000)])
    assert u.min() >= 0.5 and u.max() <= 1.5 and abs(u.mean() - 1.0) < 0.02
    table = law({"distribution": "histogram", "values": [0.5, 1.0, 2.0], "weights": [1, 2, 0]})
    t = np.array([table.draw(rng) for _ in range(6000)])
    assert set(np.unique(t)) == {0.5, 1.0}  # a value of weight 0 is never drawn, nor is it a bound
    assert (table.lo, table.hi) == (0.5, 1.0)
    assert abs(np.mean(t == 1.0) - 2 / 3) < 0.03
    bins = law({"distribution": "histogram", "bins": [0.5, 1.0, 2.0], "weights": [3, 1]})
    b = np.array([bins.draw(rng) for _ in range(8000)])
    assert b.min() >= 0.5 and b.max() <= 2.0 and abs(np.mean(b < 1.0) - 0.75) < 0.02
    assert law({"distribution": "fixed", "value": 1.25}) == 1.25
    integer = law({"distribution": "uniform", "min": 2, "max": 4}, Param(int, 3, ge=1))
    assert set(integer.draw(rng) for _ in range(200)) == {2, 3, 4}


@pytest.mark.parametrize("spec, key, fragment", [
    ({"distribution": "gamma"}, "h.distribution", "one of fixed, uniform, normal, lognormal, histogram"),
    ({"distribution": "lognormal", "median": 1.0, "sigma": 0.3, "min": 0.5}, "h", "needs 'max'"),
    ({"distribution": "lognormal", "median": 1.0, "sigma": 0.3, "min": 0.5, "max": 2, "mean": 1}, "h.mean", "allowed:"),
    ({"distribution": "lognormal", "median": 1.0, "sigma": -0.3, "min": 0.5, "max": 2}, "h.sigma", "> 0"),
    ({"distribution": "normal", "mean": 1.0, "sd": 0.01, "min": 2.0, "max": 3.0}, "h", "keep"),
    ({"distribution": "uniform", "min": 1.0, "max": 1.0}, "h.max", "must be > min"),
    ({"distribution": "uniform", "min": -1.0, "max": 1.0}, "h.min", "> 0"),
    ({"distribution": "histogram", "values": [1.0, 2.0], "weights": [1.0]}, "h.weights", "2 weights"),
    ({"distribution": "histogram", "values": [1.0, "a"]}, "h.values[1]", "finite number"),
    ({"distribution": "histogram", "bins": [2.0, 1.0]}, "h.bins", "increase"),
    ({"distribution": "histogram", "values": [1.0], "bins": [1.0, 2.0]}, "h", "either"),
    ({"distribution": "histogram", "values": [1.0, 2.0], "weights": [0, 0]}, "h.weights", "above 0"),
])
def test_bad_distributions_name_the_key(spec, key, fragment):
    with pytest.raises(PipelineError) as caught:
        law(spec)
    assert caught.value.key == key and fragment in caught.value.reason


def test_only_numeric_parameters_are_drawn():
    with pytest.raises(PipelineError, match="only a numeric parameter"):
        law({"distribution": "uniform", "min": 1, "max": 2}, Param(str, "a"))
    with pytest.raises(PipelineError, match="integer parameter"):
        law({"distribution": "normal", "mean": 1, "sd": 1, "min": 1, "max": 2}, Param(int, 1))


# ---- checks before the run ------------------------------------------------

def test_every_corner_of_the_drawn_box_is_a_checked_shape(build):
    ring = {"shape": "raschig_ring", "diameter": {"distribution": "uniform", "min": 0.8, "max": 1.2},
            "inner_diameter": {"distribution": "uniform", "min": 0.3, "max": 0.85}, "markers": 2000}
    with pytest.raises(PipelineError) as caught:
        build(merged(SMALL, particles=[ring]))
    # the widest hole in the narrowest ring is no ring: named at the bound that reaches it
    assert caught.value.key == "particles[0].inner_diameter.max"
    assert "diameter = 0.8" in caught.value.reason
    pipeline = build(merged(SMALL, particles=[{**ring, "inner_diameter": {"distribution": "uniform", "min": 0.3, "max": 0.6}}]))
    assert len(pipeline.particles[0].corner_shapes) == 4
    # a thin drawn disc needs more markers than the nominal one: the stability limits see the corner
    thin = {"shape": "cylinder", "height": {"distribution": "uniform", "min": 0.03, "max": 1.0}, "markers": 750}
    with pytest.raises(PipelineError) as caught:
        build(merged(SMALL, particles=[thin]))
    assert caught.value.key == "particles[0].markers" and "height = 0.03" in caught.value.reason
    # too long to fit the column when lying flat is fine; too wide to fit at all is not
    wide = {"shape": "cylinder", "diameter": {"distribution": "uniform", "min": 1.0, "max": 4.5}}
    with pytest.raises(PipelineError) as caught:
        build(merged(SMALL, particles=[wide]))
    assert caught.value.key == "column.diameter" and "diameter = 4.5" in caught.value.reason


def test_cli_refuses_a_bad_distribution_in_one_line(tmp_path):
    bad = merged(SMALL, particles=[{"shape": "cylinder", "height": {**LOGNORMAL, "sigma": "wide"}}])
    result = cli_here("run", str(write_yaml(tmp_path / "bad.yaml", bad)), "--out", str(tmp_path / "r"), "--quiet")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "particles[0].height.sigma" in lines[0] and "bad.yaml" in lines[0], result.stderr
    assert not (tmp_path / "r" / "bed.npz").exists()


def test_report_describes_the_distribution(build):
    pipeline = build(merged(SMALL, **DRAWN))
    described = pipeline.describe()["particles"][0]
    assert described["height"] == LOGNORMAL
    assert pipeline.particles[0].shape.values["height"] == 1.0  # the nominal shape: the median


# ---- a drawn bed --------------------------------------------------------------

@pytest.fixture(scope="module")
def drawn_run(plugins):
    from packbed.engine import Run
    from packbed.pipeline import build_pipeline

    pipeline = build_pipeline(merged(SMALL, **DRAWN), "drawn.yaml", lambda key: None, plugins)
    run = Run(pipeline, plugins)
    return run, run.fill()


def test_each_element_has_its_own_drawn_shape(drawn_run, plugins):
    run, bed = drawn_run
    heights = bed.drawn[:, bed.drawn_names.index("height")]
    assert bed.drawn_names == ["height"] and len(np.unique(heights)) == len(bed)
    assert heights.min() >= 0.5 and heights.max() <= 1.8
    g = run.geometry
    for j in range(len(bed)):
        shape = g.shape_of(j)
        assert shape.values["height"] == heights[j]
        assert g.brad[j] == shape.bounding_radius() and g.volumes[j] == shape.volume()
        assert np.array_equal(g.params_of(j), shape.kernel_params())
    assert np.all(bed.status == 0)
    # the elements rest on what they are: no element's lowest marker is far below its own bottom
    for j in range(len(bed)):
        element = run.element_shape(0, bed.element_values(j))
        from packbed.kernels.rotation import matrices

        lowest = (bed.centres[j] + element.markers @ matrices(bed.quats[j][None])[0].T)[:, 2].min()
        assert lowest > -0.05


def test_drawn_bed_files_round_trip(drawn_run, tmp_path, plugins):
    from packbed.solids.geometry import BedGeometry

    run, bed = drawn_run
    bed.save(tmp_path / "bed.npz")
    back = Bed.load(tmp_path / "bed.npz")
    assert back.drawn_names == bed.drawn_names and np.array_equal(back.drawn, bed.drawn)
    assert back.meta["distributions"] == [{"height": LOGNORMAL}]
    rebuilt = BedGeometry.from_bed(back, back.shapes(plugins))
    g = run.geometry
    for name in ("brad", "volume", "centres"):
        assert np.array_equal(getattr(rebuilt, name)[: g.n], getattr(g, name)[: g.n]), name
    for j in range(g.n):
        assert np.array_equal(rebuilt.params_of(j), g.params_of(j)), j
    bed.write_csv(tmp_path / "bed.csv")
    rows = list(csv.DictReader((tmp_path / "bed.csv").open()))
    assert [float(row["height"]) for row in rows] == bed.drawn[:, 0].tolist()
    assert {row["diameter"] for row in rows} == {"1.0"}


def test_undrawn_beds_are_written_as_before(small_run, tmp_path):
    bed = small_run(stop={"max_elements": 3, "fill_height": None}).fill()
    bed.save(tmp_path / "bed.npz")
    with np.load(tmp_path / "bed.npz") as data:
        assert sorted(data.files) == ["centres", "header", "kinds", "quats", "status"]
    assert Bed.load(tmp_path / "bed.npz").drawn_names == []


def test_a_fixed_distribution_is_the_plain_value(small_run):
    plain = small_run(stop={"max_elements": 8, "fill_height": None}).fill()
    fixed = small_run(particles=[{"shape": "cylinder", "height": {"distribution": "fixed", "value": 1.0}, "markers": 750}],
                      stop={"max_elements": 8, "fill_height": None}).fill()
    assert np.array_equal(plain.centres, fixed.centres) and np.array_equal(plain.quats, fixed.quats)


def test_draws_leave_the_spawn_generator_alone(small_run):
    """The kind sequence of a mix comes from the spawn generator only: drawing one kind's height leaves it."""
    mix = [{"shape": "sphere", "diameter": 0.6, "markers": 300}, {"shape": "cylinder", "diameter": 0.6, "height": 0.6, "markers": 300}]
    drawn = [mix[0], {**mix[1], "height": {"distribution": "uniform", "min": 0.4, "max": 0.8}}]
    stop = {"max_elements": 12, "fill_height": None}
    a = small_run(particles=mix, stop=stop, column={"diameter": 6.0}).fill()
    b = small_run(particles=drawn, stop=stop, column={"diameter": 6.0}).fill()
    assert np.array_equal(a.kinds, b.kinds) and len(set(a.kinds.tolist())) == 2
    assert np.array_equal(np.isnan(b.drawn[:, 0]), b.kinds == 0)  # spheres keep their kind's shape


def test_same_seed_same_drawn_bed(small_run):
    first = small_run(**DRAWN).fill()
    second = small_run(**DRAWN).fill()
    assert np.array_equal(first.centres, second.centres) and np.array_equal(first.drawn, second.drawn)
    other = small_run(seed=8, **DRAWN).fill()
    assert not np.array_equal(first.drawn, other.drawn)


def test_interrupted_and_resumed_drawn_run_is_the_uninterrupted_one(tmp_path, plugins):
    from packbed.runs import runner
    from packbed.pipeline import load_pipeline

    data = merged(SMALL, **DRAWN, run={"checkpoint_every": 3, "checkpoint_seconds": 600.0}, analysers=["geometric"])
    file = write_yaml(tmp_path / "drawn.yaml", data)
    runner.execute(load_pipeline(file, plugins), plugins, tmp_path / "whole")

    def stop_after_seven(run):
        if run.geometry.n == 7:  # element 7 is frozen but not yet noted: the checkpoint keeps 6, drawn 7th and all
            raise runner._Signal(signal.SIGINT)  # what the SIGINT handler raises

    with pytest.raises(runner.Interrupted) as caught:
        runner.execute(load_pipeline(file, plugins), plugins, tmp_path / "cut", progress=stop_after_seven)
    assert caught.value.elements == 6
    report, restored = runner.resume(tmp_path / "cut", plugins)
    assert restored == 6 and report["counts"]["elements"] == 14
    whole, cut = Bed.load(tmp_path / "whole" / "bed.npz"), Bed.load(tmp_path / "cut" / "bed.npz")
    for name in ("kinds", "centres", "quats", "status", "drawn"):
        assert np.array_equal(getattr(whole, name), getattr(cut, name)), name
    assert (tmp_path / "whole" / "bed.csv").read_bytes() == (tmp_path / "cut" / "bed.csv").read_bytes()


# ---- analysers and export on drawn shapes ----------------------------------------

def sphere_bed(diameters, centres, column=4.0):
    """Spheres of kind diameter 1.0, each with its own drawn diameter."""
    n = len(diameters)
    return Bed(column_diameter=column, kind_table=[{"shape": "sphere", "diameter": 1.0}],
               kinds=np.zeros(n, np.int64), centres=np.asarray(centres, float),
               quats=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), status=np.zeros(n, np.int8),
               drawn_names=["diameter"], drawn=np.asarray(diameters, float).reshape(n, 1))


def context(plugins, bed, seed=3):
    from packbed.plugin.analyser import AnalysisContext
    from packbed.solids.geometry import BedGeometry

    return AnalysisContext(bed, BedGeometry.from_bed(bed, bed.shapes(plugins)), 0.0, seed)


def test_monte_carlo_and_geometric_porosity_use_each_elements_own_volume(plugins):
    from packbed_plugins.geometric import Geometric
    from packbed_plugins.montecarlo import MonteCarlo

    diameters = [0.5, 1.9, 1.2]  # one larger than its kind: the point grid must still find all of it
    bed = sphere_bed(diameters, [[-1.0, 0.0, 3.0], [0.6, 0.0, 4.0], [0.0, 0.0, 6.0]])
    ctx = context(plugins, bed)
    solid = sum(math.pi / 6 * d**3 for d in diameters)
    result = MonteCarlo(points=400_000, z_min=2.0, z_max=7.0).analyse(ctx)
    want = 1.0 - solid / (math.pi * 2.0**2 * 5.0)
    assert abs(result["porosity"] - want) < 4 * result["stderr"]
    geometric = Geometric(h_report=7.0).analyse(ctx)
    assert geometric["porosity"] == pytest.approx(1.0 - solid / (math.pi * 4.0 * 7.0), rel=1e-12)


def test_overlap_uses_each_elements_own_surface(plugins):
    from packbed_plugins.overlap import Overlap

    # radii 0.3 and 0.8 with centres 1.0 apart: each surface reaches 0.1 into the other
    bed = sphere_bed([0.6, 1.6], [[0.0, 0.0, 2.0], [1.0, 0.0, 2.0]])
    result = Overlap(points=20_000).analyse(context(plugins, bed))
    assert result["max_overlap"] == pytest.approx([0.1, 0.1], abs=2e-3)
    assert len(result["grid_spacing_drawn"]) == 2


def test_export_meshes_each_element_as_drawn(plugins, tmp_path):
    import trimesh

    from packbed.output.export import bed_mesh, element_fields

    bed = sphere_bed([0.6, 1.6, 1.0], [[0.0, 0.0, 1.0], [1.0, 1.0, 3.0], [-1.0, 0.0, 5.0]])
    bed.drawn[2, 0] = np.nan  # the third keeps its kind's diameter
    mesh = bed_mesh(bed, bed.shapes(plugins))
    for i, d in enumerate([0.6, 1.6, 1.0]):
        faces = mesh.faces[mesh.face_offsets[i]: mesh.face_offsets[i + 1]]
        body = trimesh.Trimesh(mesh.vertices, faces, process=True)
        assert body.is_watertight
        assert body.volume == pytest.approx(math.pi / 6 * d**3, rel=0.02)
        assert np.allclose(body.bounds.mean(axis=0), bed.centres[i], atol=1e-6)
    fields = element_fields(bed)
    assert np.array_equal(fields["shape_diameter"], bed.drawn[:, 0], equal_nan=True)


@pytest.mark.parametrize("preset", ["accurate", "exact"])
def test_edge_check_and_exact_model_see_each_drawn_elements_own_edges(small_run, preset):
    """Frozen elements' edge markers are their own shape's, not their kind's."""
    run = small_run(settle={"preset": preset}, particles=[{"shape": "cylinder", "markers": 600,
                    "height": {"distribution": "uniform", "min": 0.5, "max": 1.5}}],
                    stop={"max_elements": 8, "fill_height": None})
    bed = run.fill()
    assert np.all(bed.status == 0)
    g = run.geometry
    particle = run.pipeline.particles[0]
    for j in range(len(bed)):
        edges = g.edge_store[g.edge_start[j]: g.edge_start[j] + g.edge_len[j]]
        own = g.shape_of(j).edge_markers(particle.markers, particle.rim_density)
        assert np.array_equal(edges, own)
        assert np.abs(edges[:, 2]).max() == pytest.approx(0.5 * bed.element_values(j)["height"])

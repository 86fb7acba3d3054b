"""Mesh export: watertight element bodies in the right place, every format read back, the column cup, CLI errors."""

from __future__ import annotations

import json
import math
import re
import os

import meshio
import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from conftest import SMALL, merged
from packbed.solids.bed import Bed
from packbed.cli import main
from packbed.errors import PackbedError, PluginError
from packbed.output.export import WALL_THICKNESS, atomic_path, column_mesh, local_meshes
from packbed.kernels.rotation import matrices
from packbed.plugin.manager import get_plugins
from packbed.pipeline import build_pipeline
from packbed.runs.runner import execute

PLUGINS = get_plugins()  # the session's one plugin manager (conftest's ``plugins``)
SHAPES = [("cylinder", {}), ("raschig_ring", {}), ("raschig_ring", {"inner_diameter": 0.8, "height": 0.6}),
          ("sphere", {}), ("cylinder", {"diameter": 0.6, "height": 1.4})]


def bodies(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Connected pieces of ``mesh`` (faces linked through shared vertices), without scipy or networkx."""
    faces = np.asarray(mesh.faces)
    labels = np.arange(len(mesh.vertices))
    while True:
        new = labels.copy()
        np.minimum.at(new, faces.ravel(), np.repeat(labels[faces].min(axis=1), 3))
        new = new[new]
        if np.array_equal(new, labels):
            break
        labels = new
    face_label = labels[faces[:, 0]]
    groups = [np.flatnonzero(face_label == value) for value in np.unique(face_label)]
    return mesh.submesh(groups, append=False, only_watertight=False)


def make_run(tmp_dir, particles, n, seed=5, diameter=4.0):
    data = merged(SMALL, name="export-test", seed=seed, column={"diameter": diameter}, particles=particles,
                  stop={"max_elements": n, "fill_height": None})
    pipeline = build_pipeline(data, "export-test.yaml", lambda key: None, PLUGINS)
    execute(pipeline, PLUGINS, tmp_dir)
    return Bed.load(tmp_dir / "bed.npz")


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run") / "mixed"
    particles = [{"shape": "cylinder", "fraction": 0.4}, {"shape": "raschig_ring", "fraction": 0.3},
                 {"shape": "sphere", "fraction": 0.3}]
    bed = make_run(run_dir, particles, 18)
    assert len(set(bed.kinds.tolist())) == 3, "the test bed should hold every kind"
    return run_dir, bed, bed.shapes(PLUGINS)


def export(run_dir, *args):
    result = CliRunner().invoke(main, ["export", str(run_dir), *args])
    assert result.exit_code == 0, result.output
    return result


def check_bodies(pieces, bed, shapes):
    """One watertight body per element, each where the element is and turned the way it is; volumes add up."""
    assert len(pieces) == len(bed)
    assert all(piece.is_watertight for piece in pieces)
    volumes = np.array([shape.volume() for shape in shapes])[bed.kinds]
    total = sum(piece.volume for piece in pieces)
    assert abs(total / volumes.sum() - 1.0) < 0.005
    # the volume centroid of a body is its element's centre (rings: the hole is centred too)
    centroids = np.array([piece.center_mass for piece in pieces])
    match = np.argmin(np.linalg.norm(centroids[:, None, :] - bed.centres[None, :, :], axis=2), axis=1)
    assert sorted(match.tolist()) == list(range(len(bed)))
    assert np.allclose(centroids, bed.centres[match], atol=1e-3)
    rots = matrices(bed.quats)
    for piece, i in zip(pieces, match):
        assert abs(piece.volume / volumes[i] - 1.0) < 0.005
        local = (np.asarray(piece.vertices) - bed.centres[i]) @ rots[i]  # R^T (v - c), row-wise
        mesh = shapes[bed.kinds[i]].mesh()
        # back in the shape's frame the body fills the shape's own box: a wrong rotation would not
        assert np.allclose(local.min(axis=0), mesh.bounds[0], atol=1e-4)
        assert np.allclose(local.max(axis=0), mesh.bounds[1], atol=1e-4)


# ---- the shapes' meshes ---------------------------------------------------


@pytest.mark.parametrize("name, values", SHAPES)
def test_shape_mesh_is_a_watertight_solid_of_the_right_volume(name, values):
    shape = PLUGINS.shapes.get(name)(**values)
    mesh = shape.mesh()
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert abs(mesh.volume / shape.volume() - 1.0) < 0.005
    assert np.allclose(mesh.center_mass, 0.0, atol=1e-9)


@pytest.mark.parametrize("name", ["cylinder", "raschig_ring"])
def test_cylinder_like_meshes_have_128_sections(name):
    mesh = PLUGINS.shapes.get(name)().mesh()
    v = np.asarray(mesh.vertices)
    rim = v[np.isclose(np.hypot(v[:, 0], v[:, 1]), 0.5) & np.isclose(v[:, 2], 0.5)]
    assert len(np.unique(np.round(np.arctan2(rim[:, 1], rim[:, 0]), 9))) == 128


def test_sphere_icosphere_volume_error_below_half_a_percent():
    shape = PLUGINS.shapes.get("sphere")(diameter=1.0)
    error = abs(shape.mesh().volume / shape.volume() - 1.0)
    assert error < 0.005, f"icosphere volume error {error:.4%}; raise the subdivisions in sphere.mesh()"


def test_a_shape_with_an_open_mesh_is_refused():
    class Open:
        name = "open_box"

        def mesh(self):
            box = trimesh.creation.box()
            return trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)

    with pytest.raises(PluginError, match="open_box.*not watertight"):
        local_meshes([Open()])


# ---- registration -------------------------------------------------------


def test_exporters_come_from_the_register_hook():
    for name, suffix in (("stl", ".stl"), ("obj", ".obj"), ("ply", ".ply"), ("vtu", ".vtu")):
        exporter = PLUGINS.exporters.get(name)
        assert exporter.suffix == suffix and callable(exporter)
        assert PLUGINS.exporters.source(name) == "packbed_plugins.exporters"


# ---- formats, read back -----------------------------------------------------


@pytest.mark.parametrize("fmt", ["stl", "obj", "ply"])
def test_surface_formats_round_trip(mixed_run, tmp_path, fmt):
    run_dir, bed, shapes = mixed_run
    out = tmp_path / f"bed.{fmt}"
    export(run_dir, "--format", fmt, "--out", str(out))
    mesh = trimesh.load(out, file_type=fmt, force="mesh")
    check_bodies(bodies(mesh), bed, shapes)


def test_ply_faces_carry_element_ids(mixed_run, tmp_path):
    run_dir, bed, shapes = mixed_run
    out = tmp_path / "bed.ply"
    export(run_dir, "--format", "ply", "--out", str(out))
    face_data = trimesh.load(out, process=False).metadata["_ply_raw"]["face"]["data"]
    per_kind = np.array([len(s.mesh().faces) for s in shapes])
    assert np.array_equal(np.bincount(face_data["element_id"], minlength=len(bed)), per_kind[bed.kinds])
    assert np.array_equal(face_data["kind"], bed.kinds[face_data["element_id"]])


def vtu_elements(grid):
    """Per element id: a Trimesh of its cells."""
    (cells,) = [block.data for block in grid.cells if block.type == "triangle"]
    ids = grid.cell_data["element_id"][0]
    out = {}
    for element in np.unique(ids):
        piece = trimesh.Trimesh(grid.points, cells[ids == element], process=False)
        piece.remove_unreferenced_vertices()
        out[int(element)] = piece
    return out, ids


def test_vtu_cell_data_per_element(mixed_run, tmp_path):
    run_dir, bed, shapes = mixed_run
    out = tmp_path / "bed.vtu"
    result = export(run_dir, "--format", "vtu", "--out", str(out))
    assert "overlap" not in result.output  # this run has no overlap analyser
    grid = meshio.read(out)
    assert set(grid.cell_data) == {"element_id", "kind", "height", "status"}
    pieces, ids = vtu_elements(grid)
    assert sorted(pieces) == list(range(len(bed)))
    per_kind = np.array([len(s.mesh().faces) for s in shapes])
    assert np.array_equal(np.bincount(ids), per_kind[bed.kinds])
    check_bodies([pieces[i] for i in range(len(bed))], bed, shapes)
    for name, expected in (("kind", bed.kinds), ("height", bed.centres[:, 2]), ("status", bed.status)):
        assert np.array_equal(grid.cell_data[name][0], expected[ids]), name


def test_vtu_takes_per_element_overlap_from_the_report(mixed_run, tmp_path):
    run_dir, bed, _ = mixed_run
    copy = tmp_path / "run"
    copy.mkdir()
    (copy / "bed.npz").write_bytes((run_dir / "bed.npz").read_bytes())
    report = json.loads((run_dir / "report.json").read_text())
    # the overlap analyser may analyse a subset: the others have no value
    subset = np.arange(0, len(bed), 2)
    values = np.random.default_rng(0).random(len(subset)) * 0.01
    report["analysers"]["overlap"] = {"analyser": "overlap", "params": {}, "elements": subset.tolist(),
                                      "max_overlap": values.tolist()}
    (copy / "report.json").write_text(json.dumps(report))
    result = export(copy, "--format", "vtu")
    assert "overlap" in result.output
    grid = meshio.read(copy / "bed.vtu")
    ids = grid.cell_data["element_id"][0]
    expected = np.full(len(bed), np.nan)
    expected[subset] = values
    assert np.array_equal(grid.cell_data["overlap"][0], expected[ids], equal_nan=True)


def test_vtu_overlap_from_a_real_overlap_analyser(tmp_path):
    if "overlap" not in PLUGINS.analysers:
        pytest.fail("the overlap analyser is not registered")
    run_dir = tmp_path / "run"
    data = {"seed": 2, "column": {"diameter": 3.0}, "particles": [{"shape": "cylinder"}],
            "settle": {"step": "adaptive"}, "stop": {"max_elements": 8, "fill_height": None},
            "analysers": [{"analyser": "overlap", "points": 3000}]}
    execute(build_pipeline(data, "t.yaml", lambda key: None, PLUGINS), PLUGINS, run_dir)
    result = json.loads((run_dir / "report.json").read_text())["analysers"]["overlap"]
    export(run_dir, "--format", "vtu")
    grid = meshio.read(run_dir / "bed.vtu")
    ids = grid.cell_data["element_id"][0]
    expected = np.full(8, np.nan)
    expected[result["elements"]] = result["max_overlap"]
    assert not np.isnan(expected).any()
    assert np.array_equal(grid.cell_data["overlap"][0], expected[ids])
    assert np.any(expected > 0)  # a settled bed overlaps a little (markers leave gaps): the field is not all zero


def test_format_follows_the_out_suffix(mixed_run, tmp_path):
    run_dir, bed, shapes = mixed_run
    out = tmp_path / "bed.obj"
    export(run_dir, "--out", str(out))
    assert out.read_bytes().lstrip().startswith(b"#") or b"\nv " in out.read_bytes()[:2000]
    assert len(bodies(trimesh.load(out, force="mesh"))) == len(bed)


# ---- the column -----------------------------------------------------------


def test_column_cup_is_a_closed_open_topped_solid():
    diameter, height = 4.0, 3.0
    cup = column_mesh(diameter, height)
    assert cup.is_watertight and cup.volume > 0
    rc, t = 0.5 * diameter, WALL_THICKNESS
    exact = math.pi * ((rc + t) ** 2 - rc**2) * height + math.pi * (rc + t) ** 2 * t
    assert abs(cup.volume / exact - 1.0) < 1e-3
    v = np.asarray(cup.vertices)
    r = np.hypot(v[:, 0], v[:, 1])
    inner = r < rc + 0.5 * t
    assert np.allclose(r[inner & (v[:, 2] > 1e-9)], rc)  # the wall's inner face is the scene's wall
    assert np.isclose(v[:, 2].min(), -t) and np.isclose(v[:, 2].max(), height)
    assert np.any(np.all(np.isclose(v, 0.0), axis=1))  # the base's inner face passes through the axis at z = 0
    # open top: every face above the base lies on the wall (r >= Rc), none spans the opening
    centroids = np.asarray(cup.triangles_center)
    above = centroids[:, 2] > 1e-9
    assert np.all(np.hypot(centroids[above, 0], centroids[above, 1]) > rc * math.cos(math.pi / 256) - 1e-9)


def test_stl_with_column(mixed_run, tmp_path):
    run_dir, bed, shapes = mixed_run
    out = tmp_path / "with_column.stl"
    result = export(run_dir, "--format", "stl", "--out", str(out), "--with-column")
    assert "+ column" in result.output
    pieces = bodies(trimesh.load(out))
    assert len(pieces) == len(bed) + 1
    rc = 0.5 * bed.column_diameter
    cup = max(pieces, key=lambda p: p.extents[0])
    assert cup.is_watertight
    assert np.isclose(cup.bounds[0, 2], -WALL_THICKNESS, atol=1e-6)
    top = max(p.bounds[1, 2] for p in pieces if p is not cup)
    assert np.isclose(cup.bounds[1, 2], math.ceil(top), atol=1e-5)
    assert np.isclose(cup.extents[0], 2 * (rc + WALL_THICKNESS), atol=1e-5)
    check_bodies([p for p in pieces if p is not cup], bed, shapes)


# ---- atomic writes and errors ------------------------------------------------


def test_a_failed_write_leaves_the_old_file_and_no_debris(tmp_path, monkeypatch):
    target = tmp_path / "bed.vtu"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half a fi")
            raise RuntimeError("disk full")
    assert target.read_bytes() == b"old"
    assert sorted(os.listdir(tmp_path)) == ["bed.vtu"]


def test_a_failing_exporter_leaves_no_file(mixed_run, tmp_path, monkeypatch):
    run_dir, _, _ = mixed_run

    def broken(path, mesh, file_format=None, **kwargs):
        open(path, "wb").write(b"<VTKFile")
        raise OSError("disk full")

    monkeypatch.setattr(meshio, "write", broken)
    out = tmp_path / "bed.vtu"
    result = CliRunner().invoke(main, ["export", str(run_dir), "--format", "vtu", "--out", str(out)])
    assert result.exit_code != 0
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["{missing}", "--format", "stl"], "no such run directory"),
        # a plugin format installed beside (examples/packbed-xyz) is listed after these
        (["{run}", "--format", "stp"], ["--format: unknown export format 'stp'; known: obj, openfoam, ply, stl, vtu",
                                        "(did you mean 'stl'?)"]),
        (["{run}", "--out", "bed.xyzzy"], "--out: no export format writes '.xyzzy' files"),
        (["{run}"], "--format: give a format"),
        (["{empty}", "--format", "stl"], "no bed file here"),
        (["{file}", "--format", "stl"], "not a directory"),
        (["{no_elements}", "--format", "vtu"], "the bed has no elements; nothing to export"),
    ],
)
def test_export_errors_are_one_line_with_exit_code_2(mixed_run, tmp_path, args, message):
    run_dir, _, _ = mixed_run
    (tmp_path / "empty").mkdir()
    (tmp_path / "a_file").write_text("")
    Bed(column_diameter=4.0, kind_table=[{"shape": "sphere", "diameter": 1.0}]).save(tmp_path / "none" / "bed.npz")
    paths = {"missing": tmp_path / "nowhere", "run": run_dir, "empty": tmp_path / "empty", "file": tmp_path / "a_file",
             "no_elements": tmp_path / "none"}
    args = [a.format(**paths) if a.startswith("{") else a for a in args]
    result = CliRunner().invoke(main, ["export", *args])
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("packbed: error: ")
    for part in message if isinstance(message, list) else [message]:
        assert part in result.stderr
    assert "Traceback" not in result.output


def test_unknown_exporter_option_is_refused(mixed_run, tmp_path):
    _, bed, shapes = mixed_run
    with pytest.raises(PackbedError, match="unknown option.*colour"):
        PLUGINS.exporters.get("stl")(bed, shapes, tmp_path / "x.stl", colour="red")
    assert not (tmp_path / "x.stl").exists()


# ---- options from the command line ---------------------------------------------


def test_exporter_options_reach_the_exporter_from_the_command_line(mixed_run, tmp_path):
    """--option sets what had no flag (column_height, wall_thickness), typed as YAML, beside the flags."""
    run_dir, bed, _ = mixed_run
    out = tmp_path / "tall.stl"
    result = export(run_dir, "--format", "stl", "--out", str(out), "--with-column",
                    "--option", "column_height=7", "--option", "wall_thickness=0.25")
    assert "+ column" in result.output
    pieces = bodies(trimesh.load(out))
    cup = max(pieces, key=lambda p: p.extents[0])
    assert np.isclose(cup.bounds[0, 2], -0.25, atol=1e-6) and np.isclose(cup.bounds[1, 2], 7.0, atol=1e-6)
    assert np.isclose(cup.extents[0], bed.column_diameter + 2 * 0.25, atol=1e-5)
    # the flag's own option may come as --option too
    out2 = tmp_path / "flagless.stl"
    export(run_dir, "--format", "stl", "--out", str(out2), "--option", "with_column=true")
    assert len(bodies(trimesh.load(out2))) == len(bed) + 1


@pytest.mark.parametrize("args, words", [
    (["--format", "stl", "--option", "wall_thickness=-1"],
     ["export stl: option 'wall_thickness'", "must be a finite number > 0, got -1"]),
    (["--format", "stl", "--option", "refinement=2"],
     ["export stl: option 'refinement': unknown; allowed: with_column, column_height, wall_thickness"]),
    (["--format", "openfoam", "--option", "refinement=two"], ["export openfoam: option 'refinement'", "an integer"]),
    (["--format", "stl", "--option", "column_height"], ["--option 'column_height': write KEY=VALUE"]),
    (["--format", "stl", "--option", "wall_thickness=[1"], ["--option wall_thickness", "not a YAML value"]),
    (["--format", "stl", "--with-column", "--option", "with_column=true"], ["--option with_column: given twice"]),
])
def test_a_bad_exporter_option_is_one_line_with_exit_code_2(mixed_run, tmp_path, args, words):
    run_dir, _, _ = mixed_run
    result = CliRunner().invoke(main, ["export", str(run_dir), "--out", str(tmp_path / "x"), *args])
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("packbed: error: "), result.stderr
    for word in words:
        assert word in result.stderr, (word, result.stderr)
    assert not (tmp_path / "x").exists()


def test_openfoam_takes_refinement_and_iterations_from_the_command_line(mixed_run, tmp_path):
    """Two settings the case writer always had, unreachable before --option."""
    run_dir, _, _ = mixed_run
    out = tmp_path / "case"
    export(run_dir, "--format", "openfoam", "--out", str(out), "--treat", "shrink:0.98", "--cells-per-dp", "3",
           "--option", "refinement=2", "--option", "iterations=77", "--option", "layers=2")
    assert re.search(r"endTime\s+77;", (out / "system" / "controlDict").read_text())
    assert "particles { level (2 2);" in (out / "system" / "snappyHexMeshDict").read_text()
    assert "nSurfaceLayers 2;" in (out / "system" / "snappyHexMeshDict").read_text()
    assert json.loads((out / "packbed.json").read_text())["layers"] == 2

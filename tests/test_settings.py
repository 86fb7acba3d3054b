"""Settings declared once (issue 27): the schema, the kernel record and the copy come from one table, the checked
pipeline is frozen, every stage reads a record of its own, and the pipeline loader does not import the engine."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import SMALL, merged
from packbed.config import settings as S
from packbed.engine import Run
from packbed.kernels.layout import SETTINGS
from packbed.pipeline import SETTLE, build_pipeline


#: The kernel record as it was before the table (the compiled kernels and their cache depend on it): its
#: fields, in order, with their types. A change here is a change of every kernel's argument type.
RECORD = [
    ("stiffness", "f8"), ("dt", "f8"), ("eps_s", "f8"), ("eps_phi", "f8"), ("cf", "f8"), ("cm", "f8"),
    ("max_steps", "i8"), ("adaptive", "?"), ("max_disp", "f8"), ("column_radius", "f8"), ("skin", "f8"),
    ("freefall", "?"), ("max_step_factor", "f8"), ("bounding_radius", "f8"), ("field_scale", "f8"),
    ("n_fields", "i8"), ("lookahead", "f8"), ("edge_check", "?"), ("max_travel", "f8"), ("load_travel", "f8"),
    ("contact_function", "?"), ("track_seeds", "?"), ("seed_band", "f8"), ("contact_memory", "i8"),
    ("explicit", "?"), ("solved_sizing", "?"),
]


def test_the_kernel_record_keeps_its_fields_order_and_types():
    assert SETTINGS is S.SETTINGS  # built once, in packbed/config/settings.py
    assert SETTINGS == np.dtype([(name, np.dtype(kind)) for name, kind in RECORD], align=True)
    assert SETTINGS.names == tuple(name for name, _ in RECORD)


def test_every_setting_is_a_schema_key_and_a_settle_attribute():
    keys = [f.name for f in dataclasses.fields(S.Settle) if f.name != "contact"]
    assert sorted(S.SCHEMA) == sorted(keys)
    assert list(SETTLE) == [key for key in S.SCHEMA if key != "preset"]  # what a preset gives defaults for
    for field in dataclasses.fields(S.Settle):
        if field.name in S.SCHEMA:
            param = S.SCHEMA[field.name]
            assert param.type is field.type and param.default == field.default and param.help, field.name
    # every record field comes from exactly one setting or one derived declaration
    assert sorted([f.name for f in S.RECORD_FIELDS.values()] + list(S.DERIVED)) == sorted(SETTINGS.names)


def test_the_copy_converts_each_setting_into_its_field():
    settle = S.Settle(step="adaptive", scheme="explicit", step_sizing="solved", free_fall=False, edge_check=True,
                      stiffness=250.0, time_step=2e-3, max_steps=77)
    v = S.new_record(settle, bounding_radius=0.7, n_fields=2)[0]
    assert v["adaptive"] and v["explicit"] and v["solved_sizing"] and not v["freefall"] and v["edge_check"]
    assert (v["stiffness"], v["dt"], v["max_steps"], v["bounding_radius"], v["n_fields"]) == (250.0, 2e-3, 77, 0.7, 2)
    published = S.new_record(S.Settle())[0]
    assert not published["adaptive"] and not published["explicit"] and not published["solved_sizing"]
    assert published["freefall"] and published["max_disp"] == 0.01 and published["column_radius"] == 0.0
    with pytest.raises(KeyError, match="no derived settings field"):
        S.new_record(settle, stiffnes=1.0)


def test_the_checked_pipeline_is_frozen(plugins):
    pipeline = build_pipeline(SMALL, "small.yaml", lambda key: None, plugins)
    assert isinstance(pipeline.settle, S.Settle) and pipeline.settle.step == "adaptive"
    assert pipeline.stop == S.Stop(fill_height=None, max_elements=20)
    for obj, name in ((pipeline, "seed"), (pipeline.settle, "stiffness"), (pipeline.stop, "max_elements"),
                      (pipeline.run, "checkpoint_every"), (pipeline.column, "diameter"),
                      (pipeline.particles[0], "markers"), (pipeline.stages[0], "name")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, name, 1)
    described = pipeline.describe()
    assert described["settle"]["step"] == "adaptive" and described["settle"]["contact"] == {"model": "markers"}
    assert described["stop"] == {"fill_height": None, "max_elements": 20}
    assert described["run"] == {"checkpoint_every": 100, "checkpoint_seconds": 60.0}


def test_each_stage_reads_a_record_of_its_own_that_no_settle_writes(plugins):
    data = merged(SMALL, stages=[{"name": "gravity", "forces": ["gravity"]},
                                 {"name": "press", "forces": ["gravity", {"force": "centrifugal", "magnitude": 2.0}]}],
                  stop={"max_elements": 4, "fill_height": None})
    run = Run(build_pipeline(data, "stages.yaml", lambda key: None, plugins), plugins)
    element = run.kind_elements[0]
    first, second = element.stage_settings
    assert first is not second and first[0]["n_fields"] == 0 and second[0]["n_fields"] == 1
    assert second[0]["load_travel"] > first[0]["load_travel"] > 0.0  # the press adds to the stage's load
    assert element.settings[0]["n_fields"] == 0  # the kind's own record carries no stage's values
    before = [record.tobytes() for record in (element.settings, *element.stage_settings)]
    run.fill()
    assert [record.tobytes() for record in (element.settings, *element.stage_settings)] == before

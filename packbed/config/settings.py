"""Every settle setting declared once: its YAML key, type and bounds, default, help, and its kernel record field.

:class:`Settle` *is* the table: each of its fields is one ``settle:`` key of a
pipeline, declared with :func:`setting` (the key is the attribute's name, the
type its annotation). From it come

* the pipeline schema (:data:`SCHEMA`, the ``Param`` of every key; the loader
  checks ``settle:`` against it),
* the kernel's settings record dtype (:data:`SETTINGS`): the record fields of the
  settings plus the :data:`DERIVED` fields the engine computes (bounding radius,
  travel cap...), in the order :data:`RECORD_ORDER` gives, and
* the copy of a checked :class:`Settle` into a record (:func:`new_record`).

A new setting that the kernel reads is one :func:`setting` line here with a
``field=``, its name in :data:`RECORD_ORDER`, and the kernel's read of it.
The ``stop:`` and ``run:`` sections are declared the same way (:class:`Stop`,
:class:`RunOptions`, whose fields give :data:`STOP` and :data:`RUN`).

This module is a leaf (numpy, packbed.config.schema, packbed.config.presets): the pipeline
loader, the engine and the kernels' layout all import it, and it imports none
of them. It deliberately has no ``from __future__ import annotations``: the
annotations of :class:`Settle` are the settings' runtime types.
"""

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Optional

import numpy as np

from packbed.config.presets import PRESETS
from packbed.config.schema import Param

#: Random orientations the spawn tries for a new element before it gives up (the pipeline loader refuses a
#: column too narrow for them beforehand, the engine's spawn draws them).
MAX_SPAWN_TRIES = 100_000


@dataclass(frozen=True)
class Field:
    """A kernel record field: its name, numpy type, and how a setting's checked value becomes the record's."""

    name: str
    dtype: Any
    convert: Callable[[Any], Any] = lambda value: value
    doc: str = ""


def _equals(choice: str) -> Callable[[Any], bool]:
    return lambda value: value == choice


def setting(default: Any, *, help: str, field: Optional[Field] = None, **bounds: Any) -> Any:
    """One settle key: a dataclass field of :class:`Settle` whose metadata holds its bounds, help and record field."""
    return dataclasses.field(default=default, metadata={"bounds": bounds, "help": help, "record": field})


@dataclass(frozen=True)
class Settle:
    """The checked ``settle:`` section of a pipeline (frozen: what runs is what was checked).

    ``preset`` names the preset whose defaults it was checked against; ``contact`` is the contact
    model's own description (``{"model": ..., its parameters}``), its object being ``Pipeline.contact``.
    """

    stiffness: float = setting(100.0, gt=0, help="contact stiffness k", field=Field("stiffness", np.float64))
    time_step: float = setting(1e-3, gt=0, help="nominal time step dt", field=Field("dt", np.float64))
    eps_translation: float = setting(1e-5, gt=0, help="rest when C_F*dt*|F| is below this",
                                     field=Field("eps_s", np.float64))
    eps_rotation: float = setting(1e-5, gt=0, help="rest when C_M*dt*|M| is below this",
                                  field=Field("eps_phi", np.float64))
    mobility_translation: float = setting(1.0, gt=0, help="C_F", field=Field("cf", np.float64))
    mobility_rotation: float = setting(1.0, gt=0, help="C_M", field=Field("cm", np.float64))
    max_steps: int = setting(200_000, ge=1, le=10**12, help="step cap per element and stage",
                             field=Field("max_steps", np.int64))
    step: str = setting("fixed", choices=("fixed", "adaptive"),
                        help="fixed dt, or dt grown until a marker moves max_displacement",
                        field=Field("adaptive", np.bool_, _equals("adaptive"), "adaptive step size (the fast presets)"))
    scheme: str = setting("semi_implicit", choices=("semi_implicit", "explicit"),
                          help="semi-implicit step, or the published explicit one with its step cap h <= 0.5/(C_F k n)",
                          field=Field("explicit", np.bool_, _equals("explicit"),
                                      "the published explicit step (capped by contact count) instead of the semi-implicit one"))
    max_displacement: float = setting(0.01, gt=0, le=0.5, help="adaptive step: largest marker travel per step, in Dp",
                                      field=Field("max_disp", np.float64))
    max_step_factor: float = setting(1000.0, ge=1, help="adaptive step: largest step as a multiple of dt",
                                     field=Field("max_step_factor", np.float64))
    step_sizing: str = setting("explicit", choices=("explicit", "solved"),
                               help="adaptive step: sized by its explicit travel, or lengthened until the solved step "
                                    "travels max_displacement",
                               field=Field("solved_sizing", np.bool_, _equals("solved"),
                                           "adaptive step: lengthened until the solved step travels max_disp "
                                           "(step.stretched_step)"))
    spawn_clearance: float = setting(0.5, ge=0, le=100, help="gap between the bed top and a new element's lowest point")
    skin: float = setting(0.1, gt=0, le=10, help="neighbour-list margin",
                          field=Field("skin", np.float64, doc="Verlet skin of the neighbour list"))
    free_fall: bool = setting(True, help="jump through free fall instead of stepping it",
                              field=Field("freefall", np.bool_, bool, "jump over contact-free stretches of a fall"))
    edge_check: bool = setting(False, help="also test frozen neighbours' edge markers against the moving element",
                               field=Field("edge_check", np.bool_, bool))
    # default 1: sweeps and ensembles already run one member per core, and threads on top of them only contend
    threads: int = setting(1, ge=1, le=256,
                           help="elements settled at once on this many threads; the bed is the same for any number")
    preset: str = setting("published", choices=tuple(PRESETS), help="named defaults for the keys above (packbed.config.presets)")
    #: the contact model's description; not a schema key: ``settle.contact`` is a plugin entry the loader resolves
    contact: Mapping[str, Any] = dataclasses.field(default_factory=lambda: {"model": "markers"},
                                                   metadata={"record": None, "plugin": True})

    def as_dict(self) -> dict[str, Any]:
        """The plain JSON of the section, keys in the order a pipeline file's ``settle:`` is documented in
        (``preset`` first, ``contact`` last), as report.json has always held it."""
        out = {"preset": self.preset}
        out.update((f.name, getattr(self, f.name)) for f in dataclasses.fields(self) if f.name not in ("preset", "contact"))
        out["contact"] = dict(self.contact)
        return out


def _schema(section: type) -> dict[str, Param]:
    """The ``Param`` of every :func:`setting` field of a section's dataclass."""
    return {f.name: Param(_runtime_type(f.type), f.default, help=f.metadata["help"], **f.metadata["bounds"])
            for f in dataclasses.fields(section) if "bounds" in f.metadata}


def _runtime_type(annotation: Any) -> type:
    """``Optional[float]`` -> float: the type a value is checked as (``optional=True`` allows null)."""
    args = [arg for arg in getattr(annotation, "__args__", ()) if arg is not type(None)]
    return args[0] if args else annotation


#: ``settle:`` keys checked against a schema (``contact`` is a plugin entry, checked as a contact model).
SCHEMA: dict[str, Param] = _schema(Settle)
# the loader lists preset first: it decides the defaults of every other key
SCHEMA = {"preset": SCHEMA.pop("preset"), **SCHEMA}

#: Settings fields of the kernel record: setting key -> its Field.
RECORD_FIELDS: dict[str, Field] = {f.name: f.metadata["record"] for f in dataclasses.fields(Settle)
                                   if f.metadata.get("record") is not None}

#: Record fields that are no user setting: the engine computes them per kind, variant or stage.
DERIVED: dict[str, Field] = {field.name: field for field in (
    Field("column_radius", np.float64, doc="the column's radius"),
    Field("bounding_radius", np.float64, doc="of the moving element"),
    Field("field_scale", np.float64, doc="a field force's share per marker (1 / markers)"),
    Field("n_fields", np.int64, doc="field forces of the stage (per stage)"),
    Field("lookahead", np.float64, doc="longest free-fall jump tested at once"),
    Field("max_travel", np.float64, doc="hard cap on a marker's travel in one step (no tunnelling through thin walls)"),
    Field("load_travel", np.float64, doc="stage load / k: the depth at which a new contact carries the whole load "
                                         "(per stage)"),
    Field("contact_function", np.bool_, doc="the contact model has a contact function to call at every step"),
    Field("track_seeds", np.bool_, doc="the contact model wants each pair's deepest marker and edge marker (PairSeeds)"),
    Field("seed_band", np.float64, doc="a seed no further than this outside counts (4 travel caps, about a marker "
                                       "spacing)"),
    Field("contact_memory", np.int64, doc="points per body the contact model may keep in one settle call"),
)}

#: Derived fields that change from stage to stage: every stage has a record of its own.
PER_STAGE = ("n_fields", "load_travel")

#: The record's field order. The compiled kernels and their cache key depend on it: append, never reorder.
RECORD_ORDER = (
    "stiffness", "dt", "eps_s", "eps_phi", "cf", "cm", "max_steps", "adaptive", "max_disp", "column_radius", "skin",
    "freefall", "max_step_factor", "bounding_radius", "field_scale", "n_fields", "lookahead", "edge_check",
    "max_travel", "load_travel", "contact_function", "track_seeds", "seed_band", "contact_memory", "explicit",
    "solved_sizing",
)


def _dtype() -> np.dtype:
    fields = {field.name: field for field in (*RECORD_FIELDS.values(), *DERIVED.values())}
    if sorted(fields) != sorted(RECORD_ORDER) or len(fields) != len(RECORD_FIELDS) + len(DERIVED):
        raise RuntimeError("packbed.config.settings: RECORD_ORDER must name every record field once")  # a developer's slip
    return np.dtype([(name, fields[name].dtype) for name in RECORD_ORDER], align=True)


#: One element's settle settings record, as the settle kernel reads it (``cfg.stiffness``...).
SETTINGS = _dtype()


def new_record(settle: Settle, **derived: Any) -> np.ndarray:
    """A one-element settings record: ``settle``'s values converted into their fields, and the ``derived``
    fields given (by field name); fields not given stay zero."""
    record = np.zeros(1, dtype=SETTINGS)
    values = record[0]
    for key, field in RECORD_FIELDS.items():
        values[field.name] = field.convert(getattr(settle, key))
    for name, value in derived.items():
        if name not in DERIVED:
            raise KeyError(f"{name} is no derived settings field; known: {', '.join(DERIVED)}")
        values[name] = value
    return record


@dataclass(frozen=True)
class Stop:
    """The checked ``stop:`` section: the run stops at whichever rule comes first (None: that rule is off)."""

    fill_height: Optional[float] = setting(20.0, gt=0, optional=True, help="stop once a frozen centre reaches this height")
    max_elements: Optional[int] = setting(None, ge=1, optional=True, help="stop after this many elements")

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class RunOptions:
    """The checked ``run:`` section (checkpoints)."""

    checkpoint_every: int = setting(100, ge=1, help="checkpoint after this many elements")
    checkpoint_seconds: float = setting(60.0, gt=0, help="and at least this often")

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: The ``stop:`` and ``run:`` schemas, from their dataclasses as ``settle:``'s from :class:`Settle`.
STOP: dict[str, Param] = _schema(Stop)
RUN: dict[str, Param] = _schema(RunOptions)

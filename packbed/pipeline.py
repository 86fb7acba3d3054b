"""Pipeline files: YAML in, a fully checked :class:`Pipeline` out, before anything runs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from packbed.errors import PipelineError
from packbed.kernels._jit import MAX_FIELD_FORCES, MAX_SHAPE_KINDS
from packbed.kernels.rotation import matrices, random_quaternion
from packbed.manager import Plugins, get_plugins
from packbed.registry import UnknownName
from packbed.schema import Param, check_params

TOP_LEVEL = ("name", "seed", "column", "particles", "stages", "settle", "stop", "analysers", "run")

COLUMN = {"diameter": Param(float, 10.0, gt=0, help="column diameter Dc in units of Dp")}

PARTICLE_KEYS = {
    "markers": Param(int, 750, ge=8, le=200_000, help="surface markers per element"),
    "fraction": Param(float, 1.0, gt=0, help="number fraction among the particle kinds"),
}

SETTLE = {
    "stiffness": Param(float, 100.0, gt=0, help="contact stiffness k"),
    "time_step": Param(float, 1e-3, gt=0, help="nominal time step dt"),
    "eps_translation": Param(float, 1e-5, gt=0, help="rest when C_F*dt*|F| is below this"),
    "eps_rotation": Param(float, 1e-5, gt=0, help="rest when C_M*dt*|M| is below this"),
    "mobility_translation": Param(float, 1.0, gt=0, help="C_F"),
    "mobility_rotation": Param(float, 1.0, gt=0, help="C_M"),
    "max_steps": Param(int, 200_000, ge=1, help="step cap per element and stage"),
    "step": Param(str, "fixed", choices=("fixed", "adaptive"), help="fixed dt, or dt grown until a marker moves max_displacement"),
    "max_displacement": Param(float, 0.01, gt=0, le=0.5, help="adaptive step: largest marker travel per step, in Dp"),
    "max_step_factor": Param(float, 1000.0, ge=1, help="adaptive step: largest step as a multiple of dt"),
    "spawn_clearance": Param(float, 0.5, ge=0, help="gap between the bed top and a new element's lowest point"),
    "skin": Param(float, 0.1, gt=0, help="neighbour-list margin"),
    "free_fall": Param(bool, True, help="jump through free fall instead of stepping it"),
}

STOP = {
    "fill_height": Param(float, 20.0, gt=0, optional=True, help="stop once a frozen centre reaches this height"),
    "max_elements": Param(int, None, ge=1, optional=True, help="stop after this many elements"),
}

RUN = {
    "checkpoint_every": Param(int, 100, ge=1, help="checkpoint after this many elements"),
    "checkpoint_seconds": Param(float, 60.0, gt=0, help="and at least this often"),
}

DEFAULT_STAGES = [{"forces": ["gravity"]}]
DEFAULT_ANALYSERS = ["geometric", "montecarlo"]


@dataclass
class Particle:
    shape: Any  # a packbed.shape.Shape
    markers: int
    fraction: float


@dataclass
class Stage:
    name: str
    forces: list[Any]  # packbed.force.Force instances


@dataclass
class Pipeline:
    file: str
    name: str
    seed: int
    column_diameter: float
    particles: list[Particle]
    stages: list[Stage]
    settle: dict[str, Any]
    stop: dict[str, Any]
    analysers: list[Any]
    run: dict[str, Any]
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def column_radius(self) -> float:
        return 0.5 * self.column_diameter

    def describe(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "name": self.name,
            "seed": self.seed,
            "column": {"diameter": self.column_diameter},
            "particles": [{**p.shape.describe(), "markers": p.markers, "fraction": p.fraction} for p in self.particles],
            "stages": [{"name": s.name, "forces": [f.describe() for f in s.forces]} for s in self.stages],
            "settle": self.settle,
            "stop": self.stop,
            "analysers": [{"analyser": a.name, **a.values} for a in self.analysers],
            "run": self.run,
        }


def narrowest_width(shape: Any) -> float:
    """Smallest horizontal extent (diameter of the bounding circle about the centre) over orientations."""
    pts = shape.markers(256)
    rng = np.random.default_rng(0)

    quats = [np.array([1.0, 0, 0, 0]), np.array([math.sqrt(0.5), math.sqrt(0.5), 0, 0])]
    quats += [random_quaternion(rng) for _ in range(64)]
    widths = [2.0 * np.hypot(*(pts @ rot.T)[:, :2].T).max() for rot in matrices(np.array(quats))]
    return float(min(widths))


class _Loader:
    def __init__(self, file: str, locate, plugins: Plugins):
        self.file, self.locate, self.plugins = file, locate, plugins

    def error(self, key: str, message: str) -> PipelineError:
        return PipelineError(message, file=self.file, line=self.locate(key), key=key)

    def params(self, schema, given, key, reserved=()):
        return check_params(schema, given, key, file=self.file, locate=self.locate, reserved=reserved)

    def plugin_entry(self, entry: Any, key: str, selector: str, registry) -> tuple[Any, dict]:
        """``name`` or ``{selector: name, param: value, ...}`` → (class, given params)."""
        if isinstance(entry, str):
            name, given = entry, {}
        elif isinstance(entry, dict):
            if selector not in entry:
                raise self.error(key, f"needs a '{selector}' key naming the {registry.kind}")
            name = entry[selector]
            given = {k: v for k, v in entry.items() if k != selector}
        else:
            raise self.error(key, f"must be a {registry.kind} name or a mapping with '{selector}', got {entry!r}")
        try:
            cls = registry.get(name)
        except UnknownName as exc:
            raise self.error(f"{key}.{selector}" if isinstance(entry, dict) else key, str(exc)) from None
        return cls, given

    def instantiate(self, cls, given, key, reserved=()):
        values = self.params(cls.params, given, key, reserved=reserved)
        try:
            return cls(**values)
        except ValueError as exc:
            raise self.error(key, str(exc)) from None
        except Exception as exc:  # a plugin's own fault: name it
            raise self.error(key, f"plugin class {cls.__module__}.{cls.__qualname__} failed: {exc}") from None


def load_pipeline(path: str | Path, plugins: Plugins | None = None, seed: int | None = None) -> Pipeline:
    """Read and check a pipeline file; every fault raises :class:`PipelineError` before a run starts."""
    from packbed.yamlio import load_yaml

    plugins = plugins or get_plugins()
    file = str(path)
    data, locate = load_yaml(path)
    return build_pipeline(data, file, locate, plugins, seed)


def build_pipeline(data: Any, file: str, locate, plugins: Plugins, seed: int | None = None) -> Pipeline:
    load = _Loader(file, locate, plugins)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise PipelineError(f"a pipeline must be a mapping of sections ({', '.join(TOP_LEVEL)})", file=file, line=1)
    for key in data:
        if key not in TOP_LEVEL:
            import difflib

            close = difflib.get_close_matches(str(key), TOP_LEVEL, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise load.error(str(key), f"unknown section; allowed: {', '.join(TOP_LEVEL)}{hint}")

    name = data.get("name", Path(file).stem)
    if not isinstance(name, str):
        raise load.error("name", f"must be a string, got {name!r}")
    seed_value = data.get("seed", 0) if seed is None else seed
    try:
        seed_value = Param(int, ge=0).check(seed_value)
    except ValueError as exc:
        raise load.error("seed", f"{exc} (a non-negative integer)") from None

    column = load.params(COLUMN, data.get("column"), "column")

    particles_raw = data.get("particles", [{"shape": "cylinder"}])
    if not isinstance(particles_raw, list) or not particles_raw:
        raise load.error("particles", "must be a non-empty list of particle kinds")
    if len(particles_raw) > MAX_SHAPE_KINDS:
        raise load.error("particles", f"at most {MAX_SHAPE_KINDS} particle kinds, got {len(particles_raw)}")
    particles = []
    for index, entry in enumerate(particles_raw):
        key = f"particles[{index}]"
        cls, given = load.plugin_entry(entry, key, "shape", plugins.shapes)
        shared = load.params(PARTICLE_KEYS, {k: v for k, v in given.items() if k in PARTICLE_KEYS}, key)
        shape = load.instantiate(cls, {k: v for k, v in given.items() if k not in PARTICLE_KEYS}, key)
        particles.append(Particle(shape, shared["markers"], shared["fraction"]))
        width = narrowest_width(shape)
        if not column["diameter"] > width * 1.0001:
            raise load.error(
                "column.diameter",
                f"must be > {width:.4g}, the narrowest horizontal width of {key} ({shape.name}), got {column['diameter']:g}",
            )

    stages_raw = data.get("stages", DEFAULT_STAGES)
    if not isinstance(stages_raw, list) or not stages_raw:
        raise load.error("stages", "must be a non-empty list of stages, each with a 'forces' list")
    stages = []
    for index, entry in enumerate(stages_raw):
        key = f"stages[{index}]"
        if not isinstance(entry, dict):
            raise load.error(key, f"must be a mapping with 'forces' (and optionally 'name'), got {entry!r}")
        extra = set(entry) - {"name", "forces"}
        if extra:
            raise load.error(f"{key}.{sorted(extra)[0]}", "unknown key; allowed: forces, name")
        forces_raw = entry.get("forces")
        if not isinstance(forces_raw, list) or not forces_raw:
            raise load.error(f"{key}.forces", "must be a non-empty list of forces")
        forces = []
        for f_index, f_entry in enumerate(forces_raw):
            f_key = f"{key}.forces[{f_index}]"
            cls, given = load.plugin_entry(f_entry, f_key, "force", plugins.forces)
            forces.append(load.instantiate(cls, given, f_key))
        if sum(1 for f in forces if not f.uniform) > MAX_FIELD_FORCES:
            raise load.error(f"{key}.forces", f"at most {MAX_FIELD_FORCES} non-uniform forces per stage")
        stage_name = entry.get("name", "+".join(f.name for f in forces))
        if not isinstance(stage_name, str):
            raise load.error(f"{key}.name", f"must be a string, got {stage_name!r}")
        stages.append(Stage(stage_name, forces))

    settle = load.params(SETTLE, data.get("settle"), "settle")
    stop = load.params(STOP, data.get("stop"), "stop")
    if stop["fill_height"] is None and stop["max_elements"] is None:
        raise load.error("stop", "unreachable: give fill_height, max_elements or both")
    run = load.params(RUN, data.get("run"), "run")

    analysers_raw = data.get("analysers", DEFAULT_ANALYSERS)
    if not isinstance(analysers_raw, list):
        raise load.error("analysers", "must be a list of analysers")
    analysers = []
    for index, entry in enumerate(analysers_raw):
        key = f"analysers[{index}]"
        cls, given = load.plugin_entry(entry, key, "analyser", plugins.analysers)
        analysers.append(load.instantiate(cls, given, key))

    return Pipeline(
        file=file,
        name=name,
        seed=seed_value,
        column_diameter=column["diameter"],
        particles=particles,
        stages=stages,
        settle=settle,
        stop=stop,
        analysers=analysers,
        run=run,
        raw=data,
    )

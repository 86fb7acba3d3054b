"""Named settle presets; a module of its own so the CLI can list them without loading numba."""

from __future__ import annotations

from typing import Any

#: Named settle presets: defaults that a pipeline's explicit keys override.
#: ``rim_density`` is the default of every particle kind under the preset.
PRESETS: dict[str, dict[str, Any]] = {
    "published": {"step": "fixed"},  # the published method, step for step
    "fast": {"step": "adaptive"},  # same rest test, far fewer steps (docs/engine.md)
    "accurate": {"step": "adaptive", "edge_check": True, "rim_density": 2.0},  # overlaps below 1 % Dp
    # overlaps near 0.1 % Dp: stiffer contacts, four times the markers, rims four times as dense
    "precise": {"step": "adaptive", "edge_check": True, "rim_density": 4.0, "stiffness": 1000.0, "markers": 3000},
    # accuracy tier 2: the 750 markers keep the contact patch (stable rest on flat faces), the exact
    # model adds each pair's deepest surface points, so no overlap hides between markers; against its stiff
    # contacts a step sized by its explicit travel travels two thirds of it, so the solved step is sized instead
    "exact": {"step": "adaptive", "step_sizing": "solved", "edge_check": True, "contact": "exact", "stiffness": 1000.0},
}
#: The preset keys that are particle keys (every kind's default); the rest are ``settle:`` keys.
PARTICLE_KEYS = ("markers", "rim_density")


def with_preset(data: Any, preset: str) -> Any:
    """Pipeline ``data`` to run with ``preset``: a copy naming it in ``settle.preset``, without the keys of the
    file that the preset sets (under ``settle`` and in each particle kind), so the preset is what runs.

    Data that is no mapping, or whose ``settle`` or particles are malformed, keeps those parts as they are:
    the pipeline checks name the fault.
    """
    import copy

    if not isinstance(data, dict):
        return data
    data = copy.deepcopy(data)
    settle = data.get("settle")
    if settle is None:
        settle = {}
    if isinstance(settle, dict):
        settle = {key: value for key, value in settle.items() if key not in PRESETS[preset] or key in PARTICLE_KEYS}
        data["settle"] = {"preset": preset, **{key: value for key, value in settle.items() if key != "preset"}}
    particles = data.get("particles")
    if isinstance(particles, list):
        for entry in particles:
            if isinstance(entry, dict):
                for key in PRESETS[preset]:
                    if key in PARTICLE_KEYS:  # a shape may have a parameter of a settle key's name
                        entry.pop(key, None)
    return data


def replaced_by(data: Any, preset: str) -> dict[str, Any]:
    """The keys of pipeline ``data`` that :func:`with_preset` replaces with another value: dotted key -> the file's."""
    out: dict[str, Any] = {}
    if not isinstance(data, dict):
        return out
    settle = data.get("settle")
    if isinstance(settle, dict):
        if "preset" in settle and settle["preset"] != preset:
            out["settle.preset"] = settle["preset"]
        out.update((f"settle.{key}", settle[key]) for key, value in PRESETS[preset].items()
                   if key not in PARTICLE_KEYS and key in settle and settle[key] != value)
    particles = data.get("particles")
    if isinstance(particles, list):
        for index, entry in enumerate(particles):
            if isinstance(entry, dict):
                out.update((f"particles[{index}].{key}", entry[key]) for key, value in PRESETS[preset].items()
                           if key in PARTICLE_KEYS and key in entry and entry[key] != value)
    return out

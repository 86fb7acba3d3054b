"""Shape parameters drawn per element: fixed, uniform, normal, lognormal or a histogram table.

A pipeline gives a numeric shape parameter either as a number (every element
the same) or as a mapping with ``distribution:``::

    height: {distribution: lognormal, median: 2.0, sigma: 0.3, min: 1.0, max: 4.0}
    height: {distribution: uniform, min: 0.5, max: 1.5}
    height: {distribution: normal, mean: 1.0, sd: 0.1, min: 0.8, max: 1.2}
    height: {distribution: histogram, values: [1.0, 1.5, 2.0], weights: [1, 2, 1]}
    height: {distribution: histogram, bins: [1.0, 1.5, 2.0], weights: [3, 1]}

Normal and lognormal draws are truncated to ``[min, max]`` (both required):
every value a run can draw then lies in a known box, which the loader checks
against the shape (its own ``validate()``, kernel, markers, the column width
and the stability limits) at the box's corners before the run, and which
bounds the largest element the neighbour grid must hold. A histogram with
``values`` draws one of them; with ``bins`` (edges) a bin, then a value
uniform within it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from packbed.config.schema import Param, shown

#: Least share of a normal or lognormal distribution that its bounds may keep: below it the
#: bounds, not the distribution, decide the draws (and rejection sampling would crawl).
MIN_MASS = 0.01
#: Most distributed parameters per particle kind; the loader checks 2**n corner shapes.
MAX_DISTRIBUTED = 6
#: Seed salt of the generator that draws shape parameters, apart from the spawn generator,
#: so a pipeline without distributions draws exactly what it drew before they existed.
DRAW_SALT = 0x5A17E

KEYS = {
    "fixed": ("value",),
    "uniform": ("min", "max"),
    "normal": ("mean", "sd", "min", "max"),
    "lognormal": ("median", "sigma", "min", "max"),
    "histogram": ("values", "bins", "weights"),
}

Fail = Callable[[str, str], Exception]  # (key path, message) -> the loader's one-line error


def _phi(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


@dataclass(frozen=True)
class Distribution:
    """One parameter's law; ``lo`` and ``hi`` bound every value :meth:`draw` returns."""

    name: str
    lo: float
    hi: float
    spec: Mapping[str, Any]  # the keys as given, checked (for reports)
    integer: bool = False

    def draw(self, rng: np.random.Generator) -> float:
        raise NotImplementedError

    def typical(self) -> float:
        """The value a kind's nominal shape takes (median or mean, inside the bounds)."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        return {"distribution": self.name, **self.spec}

    def corner_values(self) -> tuple[float, ...]:
        return (self.lo,) if self.lo == self.hi else (self.lo, self.hi)


@dataclass(frozen=True)
class Uniform(Distribution):
    def draw(self, rng):
        if self.integer:
            return int(self.lo) + int(rng.integers(0, int(self.hi) - int(self.lo) + 1))
        return self.lo + (self.hi - self.lo) * rng.random()

    def typical(self):
        middle = 0.5 * (self.lo + self.hi)
        return int(round(middle)) if self.integer else middle


@dataclass(frozen=True)
class TruncatedNormal(Distribution):
    """Normal in the value (``log=False``) or in its logarithm (lognormal), rejected outside [lo, hi]."""

    centre: float = 0.0  # mean, or log of the median
    spread: float = 1.0  # sd, or sigma of the log
    log: bool = False

    def draw(self, rng):
        for _ in range(1_000_000):  # the bounds keep at least MIN_MASS: this never runs out
            z = self.centre + self.spread * rng.standard_normal()
            value = math.exp(z) if self.log else z
            if self.lo <= value <= self.hi:
                return value
        raise RuntimeError(f"no {self.name} draw within [{self.lo:g}, {self.hi:g}]")

    def typical(self):
        middle = math.exp(self.centre) if self.log else self.centre
        return min(max(middle, self.lo), self.hi)


@dataclass(frozen=True)
class Histogram(Distribution):
    values: tuple[float, ...] = ()  # the values, or the bin edges
    cumulative: tuple[float, ...] = ()  # normalised cumulative weights
    binned: bool = False

    def draw(self, rng):
        u = rng.random()
        index = min(int(np.searchsorted(self.cumulative, u, side="right")), len(self.cumulative) - 1)
        if not self.binned:
            return self.values[index]
        a, b = self.values[index], self.values[index + 1]
        return a + (b - a) * rng.random()

    def typical(self):
        index = min(int(np.searchsorted(self.cumulative, 0.5, side="left")), len(self.cumulative) - 1)
        if not self.binned:
            return self.values[index]
        return 0.5 * (self.values[index] + self.values[index + 1])


def is_distribution(value: Any) -> bool:
    return isinstance(value, Mapping) and "distribution" in value


def parse(value: Mapping[str, Any], param: Param, key: str, fail: Fail) -> Distribution | float:
    """Check a ``{distribution: ...}`` mapping for the shape parameter ``param`` at ``key``.

    Returns a :class:`Distribution`, or the plain value for ``fixed``. Every
    bound and table value is checked with ``param`` (its type and range).
    """
    kind = value["distribution"]
    if not isinstance(kind, str) or kind not in KEYS:
        raise fail(f"{key}.distribution", f"must be one of {', '.join(KEYS)}, got {shown(kind)}")
    if param.type not in (int, float) or param.choices is not None:
        raise fail(key, f"only a numeric parameter may be drawn from a distribution; this one must be {param.allowed()}")
    allowed = ("distribution", *KEYS[kind])
    for name in value:
        if name not in allowed:
            raise fail(f"{key}.{name}", f"unknown key for a {kind} distribution; allowed: {', '.join(allowed)}")
    integer = param.type is int
    if integer and kind in ("normal", "lognormal"):
        raise fail(f"{key}.distribution", f"an integer parameter may be fixed, uniform or a histogram of values, got {kind}")

    def need(name: str) -> Any:
        if name not in value:
            why = " (draws are bounded, so the shape can be checked before the run)" if name in ("min", "max") else ""
            raise fail(key, f"a {kind} distribution needs '{name}'{why}; keys: {', '.join(KEYS[kind])}")
        return value[name]

    def as_param(name: str, raw: Any, where: str | None = None) -> Any:
        try:
            return param.check(raw)
        except ValueError as exc:
            raise fail(where or f"{key}.{name}", str(exc)) from None

    def positive(name: str) -> float:
        try:
            return Param(float, gt=0).check(need(name))
        except ValueError as exc:
            raise fail(f"{key}.{name}", str(exc)) from None

    def bounds() -> tuple[float, float]:
        lo, hi = as_param("min", need("min")), as_param("max", need("max"))
        if not lo < hi:
            raise fail(f"{key}.max", f"must be > min ({lo:g}), got {hi:g} (a fixed value is written as a number)")
        return lo, hi

    spec = {name: value[name] for name in KEYS[kind] if name in value}
    if kind == "fixed":
        return as_param("value", need("value"))
    if kind == "uniform":
        lo, hi = bounds()
        return Uniform("uniform", lo, hi, spec, integer)
    if kind == "normal":
        try:
            mean = Param(float).check(need("mean"))
        except ValueError as exc:
            raise fail(f"{key}.mean", str(exc)) from None
        sd = positive("sd")
        lo, hi = bounds()
        mass = _phi((hi - mean) / sd) - _phi((lo - mean) / sd)
        if not mass >= MIN_MASS:
            raise fail(key, f"min and max keep {mass:.2g} of this normal distribution; they must keep at least "
                            f"{MIN_MASS:g} (move them towards the mean {mean:g} or widen sd)")
        return TruncatedNormal("normal", lo, hi, spec, centre=mean, spread=sd)
    if kind == "lognormal":
        median = positive("median")
        sigma = positive("sigma")
        lo, hi = bounds()
        log_lo = math.log(lo) if lo > 0 else -math.inf
        mass = _phi((math.log(hi) - math.log(median)) / sigma) - _phi((log_lo - math.log(median)) / sigma) if hi > 0 else 0.0
        if not mass >= MIN_MASS:
            raise fail(key, f"min and max keep {mass:.2g} of this lognormal distribution; they must keep at least "
                            f"{MIN_MASS:g} (move them towards the median {median:g} or widen sigma)")
        return TruncatedNormal("lognormal", lo, hi, spec, centre=math.log(median), spread=sigma, log=True)
    # histogram
    has_values, has_bins = "values" in value, "bins" in value
    if has_values == has_bins:
        raise fail(key, "a histogram needs either 'values' (the values drawn) or 'bins' (bin edges), with 'weights'")
    table_key = "values" if has_values else "bins"
    table = value[table_key]
    if not isinstance(table, list) or len(table) < (1 if has_values else 2):
        raise fail(f"{key}.{table_key}", f"must be a list of {'one or more values' if has_values else 'two or more edges'}, "
                                         f"got {shown(table)}")
    if has_bins and integer:
        raise fail(f"{key}.bins", "an integer parameter takes a histogram of 'values', not bins")
    entries = tuple(as_param(table_key, raw, f"{key}.{table_key}[{i}]") for i, raw in enumerate(table))
    if has_bins and any(not b > a for a, b in zip(entries, entries[1:])):
        raise fail(f"{key}.bins", "bin edges must increase strictly")
    slots = len(entries) if has_values else len(entries) - 1
    weights_raw = value.get("weights", [1.0] * slots)
    if not isinstance(weights_raw, list) or len(weights_raw) != slots:
        raise fail(f"{key}.weights", f"must be a list of {slots} weights (one per {'value' if has_values else 'bin'}), "
                                     f"got {shown(weights_raw)}")
    weights = []
    for i, raw in enumerate(weights_raw):
        try:
            weights.append(Param(float, ge=0).check(raw))
        except ValueError as exc:
            raise fail(f"{key}.weights[{i}]", str(exc)) from None
    try:
        total = math.fsum(weights)
    except OverflowError:  # weights each finite, their sum not (1e308 + 1e308)
        total = math.inf
    if not (math.isfinite(total) and total > 0):
        raise fail(f"{key}.weights", "must add up to a finite number above 0")
    cumulative = tuple(float(c) for c in np.cumsum(np.array(weights) / total))
    # values of zero weight are never drawn, so they bound nothing
    drawn = [v for v, w in zip(entries, weights) if w > 0] if has_values else \
        [e for i, e in enumerate(entries[:-1]) if weights[i] > 0] + [e for i, e in enumerate(entries[1:]) if weights[i] > 0]
    return Histogram("histogram", min(drawn), max(drawn), spec, integer, values=entries, cumulative=cumulative,
                     binned=has_bins)


def corners(distributions: Mapping[str, Distribution]) -> list[dict[str, float]]:
    """Every combination of each parameter's extreme values: the shapes the loader checks before a run."""
    names = list(distributions)
    return [dict(zip(names, combo)) for combo in itertools.product(*(distributions[n].corner_values() for n in names))]


def draw(distributions: Mapping[str, Distribution], rng: np.random.Generator) -> dict[str, float]:
    """One element's drawn values, in the order the distributions are given."""
    return {name: distribution.draw(rng) for name, distribution in distributions.items()}


def variant(shape: Any, values: Mapping[str, Any]) -> Any:
    """The shape of ``shape``'s class with ``values`` replacing its own (the same object when there are none)."""
    if not values:
        return shape
    derive = getattr(shape, "variant", None)  # packbed.plugin.shape.Shape has it; a duck-typed shape may not
    return derive(values) if derive is not None else type(shape)(**{**shape.values, **values})


def corner_text(values: Mapping[str, Any], fixed: Sequence[str] = ()) -> str:
    return ", ".join(f"{name} = {value:g}" for name, value in values.items() if name not in fixed)

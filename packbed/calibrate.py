"""``packbed calibrate``: the strength of a pipeline's densifying stage that gives a target porosity.

Real columns differ in how they were filled, so a user with a measured bulk porosity needs the bed at that
porosity, not only the published method's. This module finds the value of one force parameter (by default
the centrifugal ``magnitude`` of the dense cases C4-C6) that gives a target *interior Monte Carlo porosity*
(the headline rule of packbed.runs.report: a window at least 4 Dp thick) on small pilot beds, and writes the
pipeline with that value.

The search is a bracketing one (false position, Illinois variant) on the mean porosity over a few seeds, the
same seeds at every value, so that the seeds' own scatter does not move the root from one trial to the next.
Porosity is not guaranteed to fall monotonically with the press (a strong press can jam elements at the
wall), so both bracket ends are measured first, a target outside them is refused with the nearest value
they reach, and a trial that falls outside the ends' range is reported as non-monotone.

Everything runs through the public API (:func:`packbed.public.fill`, :func:`packbed.public.analyse`),
in-process and in sequence: a pilot bed is seconds to minutes, and the command must leave CPUs to others.
"""

from __future__ import annotations

import copy
import math
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from packbed.errors import PackbedError, PipelineError

#: The densifying force and parameter of the published dense cases (configs/paper/c4.yaml..c6.yaml).
DEFAULT_FORCE = "centrifugal"
DEFAULT_PARAM = "magnitude"
#: The published dense sequence after the first gravity stage: the press, then gravity alone so that the
#: press does not shape the rest state (configs/paper/c4.yaml). Appended to a pipeline that has no press.
PUBLISHED_DENSE_STAGES = [
    {"name": "gravity+centrifugal", "forces": ["gravity", {"force": DEFAULT_FORCE, DEFAULT_PARAM: 1.0}]},
    {"name": "gravity-final", "forces": ["gravity"]},
]
#: Pilot fill height in Dp: the montecarlo analyser samples from 2 Dp above the base to 2 Dp under the fill
#: height, so 10 Dp leaves a 6 Dp window, above the headline rule's 4 Dp.
PILOT_HEIGHT = 10.0
#: Monte Carlo points per pilot bed: a standard error of about 0.001 on a 6 Dp window, under the seeds' scatter.
PILOT_POINTS = 200_000
#: The largest press tried by default: twice the published F_CF = 1 (SPEC section 3). A larger one is a
#: choice the user makes with --max-value; the pipeline's own stability check may allow less.
MAX_VALUE = 2.0
#: Trials inside the bracket before giving up (each is --seeds pilot beds).
MAX_TRIALS = 8
#: Values are rounded to this many significant digits before a trial, so the value written is the one measured.
DIGITS = 3


class CalibrationError(PackbedError):
    """The target cannot be reached (exit 2, one line with the reachable range and the nearest value)."""

    exit_code = 2


@dataclass(frozen=True)
class Trial:
    """The pilot beds at one value: each seed's interior porosity, their mean and sample standard deviation."""

    value: float
    porosities: tuple[float, ...]

    def _stats(self) -> dict[str, float]:
        from packbed.sweep.ensemble import stats  # the statistics a sweep's ensembles quote

        return stats(self.porosities)

    @property
    def mean(self) -> float:
        return self._stats()["mean"]

    @property
    def sd(self) -> float:
        return self._stats()["sd"]

    def half_width(self) -> float:
        """The 95 % half-width of the mean (Student t), as the ensembles of packbed sweep quote it."""
        summary = self._stats()
        return summary["ci_hi"] - summary["mean"]


@dataclass
class Calibration:
    """What a calibration found: the value, its interval, every trial, and the calibrated pipeline's data."""

    target: float
    tolerance: float
    where: list[str]  # the dotted keys set, e.g. stages[1].forces[1].magnitude
    force: str
    param: str
    trial: Trial  # the trial whose mean is within the tolerance of the target
    low: float  # 95 % interval of the value, from the seeds' spread through the bracket's slope
    high: float
    trials: list[Trial]
    seeds: list[int]
    pilot_height: float
    inserted: bool  # the published dense stages were added to a pipeline without a press
    monotone: bool
    preset: str | None = None  # the pilot beds ran with this settle preset (packbed run --preset)
    notes: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def value(self) -> float:
        return self.trial.value

    def summary(self) -> str:
        return (f"{self.force}.{self.param} = {_fmt(self.value)} (95 % interval {_fmt(self.low)}-{_fmt(self.high)}) "
                f"gives interior Monte Carlo porosity {self.trial.mean:.4f} ± {self.trial.half_width():.4f} "
                f"(target {self.target:g} ± {self.tolerance:g}) on pilot beds filled to {self.pilot_height:g} Dp, "
                f"seeds {', '.join(map(str, self.seeds))}"
                + (f", settle preset {self.preset} (run it with --preset {self.preset})" if self.preset else ""))


def _fmt(value: float) -> str:
    return f"{value:.{DIGITS}g}"


def _rounded(value: float) -> float:
    return float(_fmt(value))


def find_targets(data: dict[str, Any], force: str, param: str) -> list[tuple[int, int]]:
    """(stage, force) indices of the entries of ``force`` in the pipeline's stages, or of the stage named ``force``."""
    stages = data.get("stages")
    if not isinstance(stages, list):
        return []
    found = []
    for s, stage in enumerate(stages):
        forces = stage.get("forces") if isinstance(stage, dict) else None
        for f, entry in enumerate(forces if isinstance(forces, list) else []):
            name = entry if isinstance(entry, str) else entry.get("force") if isinstance(entry, dict) else None
            if name == force:
                found.append((s, f))
    if found:
        return found
    # --stage may also name a stage (its 'name:'): the forces there that take the parameter
    for s, stage in enumerate(stages):
        if isinstance(stage, dict) and stage.get("name") == force:
            found += [(s, f) for f, entry in enumerate(stage.get("forces") or [])
                      if isinstance(entry, dict) and param in entry]
    return found


def with_value(data: dict[str, Any], targets: list[tuple[int, int]], param: str, value: float) -> dict[str, Any]:
    """A copy of the pipeline data with ``param`` set to ``value`` at every target (a bare name becomes a mapping)."""
    out = copy.deepcopy(data)
    for s, f in targets:
        entry = out["stages"][s]["forces"][f]
        if isinstance(entry, str):
            entry = {"force": entry}
        out["stages"][s]["forces"][f] = {**entry, param: value}
    return out


class _Pilots:
    """Fills and measures pilot beds of one pipeline at a given value (the trials are kept)."""

    def __init__(self, data, file, locate, plugins, targets, param, seeds, pilot_height, points, log, preset=None):
        self.preset = preset
        self.data, self.file, self.locate, self.plugins = data, file, locate, plugins
        self.targets, self.param, self.seeds = targets, param, seeds
        self.pilot_height, self.points, self.log = pilot_height, points, log
        self.trials: dict[float, Trial] = {}

    def pipeline(self, value: float, seed: int):
        from packbed.pipeline import build_pipeline

        data = with_value(self.data, self.targets, self.param, value)
        # a pilot bed: the same particles, column, stages and settle, filled to the pilot height only
        data["stop"] = {"fill_height": self.pilot_height}
        data["analysers"] = []
        return build_pipeline(data, self.file, self.locate, self.plugins, seed, files_from=self.file,
                              preset=self.preset)

    def __call__(self, value: float) -> Trial:
        from packbed.public import analyse, fill
        from packbed.runs.report import headline

        value = _rounded(value)
        if value in self.trials:
            return self.trials[value]
        porosities = []
        start = time.perf_counter()
        for seed in self.seeds:
            bed = fill(self.pipeline(value, seed), progress=False, plugins=self.plugins)
            result = analyse(bed, [{"analyser": "montecarlo", "points": self.points}], seed=seed, plugins=self.plugins)
            eps, _, where = headline(result.report, self.plugins)
            if eps is None:
                raise CalibrationError(f"pilot bed (seed {seed}, value {_fmt(value)}): no headline porosity: {where}")
            porosities.append(float(eps))
        trial = Trial(value, tuple(porosities))
        self.trials[value] = trial
        self.log(f"calibrate: {_fmt(value):>6}: interior ε {' '.join(f'{e:.4f}' for e in porosities)} "
                 f"mean {trial.mean:.4f} ± {trial.half_width():.4f} ({len(self.seeds)} pilot beds, "
                 f"{time.perf_counter() - start:.0f} s)")
        return trial


def largest_allowed(pilots: _Pilots, high: float, low: float, log) -> float:
    """``high``, or the largest value under it that the pipeline's checks accept (docs/stability.md: a press
    sinks markers, and thin walls limit it); a refusal at ``low`` is the user's to fix and is raised."""
    def accepted(value: float) -> bool:
        try:
            pilots.pipeline(value, pilots.seeds[0])
        except PipelineError:
            return False
        return True

    if accepted(high):
        return high
    pilots.pipeline(low, pilots.seeds[0])  # raises the pipeline's own one-line error
    ok, bad = low, high
    while bad - ok > 10 ** (math.floor(math.log10(bad)) - DIGITS + 1):
        mid = 0.5 * (ok + bad)
        ok, bad = (mid, bad) if accepted(mid) else (ok, mid)
    ok = float(f"{ok:.{DIGITS}g}")
    while not accepted(ok):  # rounding may have stepped over the edge
        ok = float(f"{ok * (1 - 10 ** -DIGITS):.{DIGITS}g}")
    log(f"calibrate: the pipeline's checks refuse {pilots.param} = {_fmt(high)}; the largest accepted is {_fmt(ok)}")
    return ok


def calibrate(path: str | Path, porosity: float, *, tolerance: float = 0.005, seeds: int = 3,
              force: str | None = None, param: str | None = None, pilot_height: float = PILOT_HEIGHT,
              max_value: float = MAX_VALUE, points: int = PILOT_POINTS, max_trials: int = MAX_TRIALS,
              preset: str | None = None, log: Callable[[str], None] | None = None,
              plugins: Any = None) -> Calibration:
    """Find the value of ``force``'s ``param`` (default: centrifugal magnitude) giving interior porosity ``porosity``.

    Raises :class:`CalibrationError` when the target lies outside what the bracket ends [0, ``max_value``]
    reach (the message gives the reachable range and the nearest reachable porosity), or when no trial
    comes within ``tolerance`` in ``max_trials`` trials. ``preset``: the pilot beds run with this settle
    preset, as ``packbed run --preset`` would run the calibrated pipeline.
    """
    from packbed.config.yamlio import load_yaml
    from packbed.pipeline import load_pipeline
    from packbed.plugin.manager import get_plugins
    from packbed.runs.report import HEADLINE_MIN_WINDOW

    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    plugins = plugins or get_plugins()
    file = str(path)
    if not 0.0 < porosity < 1.0:
        raise CalibrationError(f"--porosity must be between 0 and 1, got {porosity:g}")
    if not tolerance > 0.0:
        raise CalibrationError(f"--tolerance must be > 0, got {tolerance:g}")
    if seeds < 2:
        raise CalibrationError(f"--seeds must be >= 2 (the interval comes from their spread), got {seeds}")
    window = pilot_height - 4.0  # montecarlo's default window: 2 Dp off the base, 2 Dp under the fill height
    if window < HEADLINE_MIN_WINDOW:
        raise CalibrationError(f"--pilot-height must be >= {HEADLINE_MIN_WINDOW + 4:g} Dp (a Monte Carlo window of "
                               f"{HEADLINE_MIN_WINDOW:g} Dp between 2 Dp off the base and 2 Dp under the top), "
                               f"got {pilot_height:g}")
    whole = load_pipeline(path, plugins, preset=preset)  # the input must be a pipeline that runs, before any pilot bed
    data, locate = load_yaml(path)
    force = force or DEFAULT_FORCE
    if param is None:
        if force != DEFAULT_FORCE:
            raise CalibrationError(f"--stage {force}: give --param KEY, the parameter of {force} to calibrate")
        param = DEFAULT_PARAM
    targets = find_targets(data, force, param)
    inserted = False
    notes: list[str] = []
    if not targets:
        if force != DEFAULT_FORCE:
            names = sorted({f.name for s in whole.stages for f in s.forces} | {s.name for s in whole.stages})
            raise CalibrationError(f"{file}: stages: no force or stage named '{force}' to calibrate; "
                                   f"the pipeline has: {', '.join(names)}")
        data = dict(data)
        data["stages"] = list(data.get("stages") or [{"forces": ["gravity"]}]) + copy.deepcopy(PUBLISHED_DENSE_STAGES)
        targets = find_targets(data, force, param)
        inserted = True
        notes.append("the pipeline had no centrifugal stage: the published dense stages (gravity+centrifugal, "
                     "gravity-final, as configs/paper/c4.yaml) were appended to its stages")
        log(f"calibrate: {notes[-1]}")
    where = [f"stages[{s}].forces[{f}].{param}" for s, f in targets]
    seed_list = [whole.seed + i for i in range(seeds)]
    pilots = _Pilots(data, file, locate, plugins, targets, param, seed_list, pilot_height, points, log,
                     preset)
    log(f"calibrate: {', '.join(where)} in [0, {_fmt(max_value)}], target interior ε {porosity:g} ± {tolerance:g}; "
        f"pilot beds filled to {pilot_height:g} Dp, seeds {', '.join(map(str, seed_list))}"
        + (f", settle preset {preset}" if preset else ""))
    high = largest_allowed(pilots, _rounded(max_value), 0.0, log)

    a, b = pilots(0.0), pilots(high)
    monotone = True
    if a.mean < b.mean:
        monotone = False
        notes.append(f"porosity rises with {param}: {a.mean:.4f} at 0, {b.mean:.4f} at {_fmt(high)}")
    found = next((t for t in (a, b) if abs(t.mean - porosity) <= tolerance), None)
    lo_end, hi_end = sorted((a, b), key=lambda t: t.mean)
    if found is None and not lo_end.mean <= porosity <= hi_end.mean:
        # outside the ends: a strong press can loosen the bed again (measured on spheres at Dc/Dp 10), so the
        # middle is measured once before refusing
        mid = pilots(0.5 * high)
        if not lo_end.mean <= mid.mean <= hi_end.mean:
            monotone = False
            notes.append(f"not monotone: {param} {_fmt(mid.value)} gives {mid.mean:.4f}, outside the ends' "
                         f"{lo_end.mean:.4f}-{hi_end.mean:.4f}")
            log(f"calibrate: {notes[-1]}")
        measured = sorted((a, mid, b), key=lambda t: t.value)
        pair = next(((x, y) for x, y in zip(measured, measured[1:])
                     if (x.mean - porosity) * (y.mean - porosity) < 0), None)
        if abs(mid.mean - porosity) <= tolerance:
            found = mid
        elif pair is None:
            lo, hi = min(measured, key=lambda t: t.mean), max(measured, key=lambda t: t.mean)
            nearest = min(measured, key=lambda t: abs(t.mean - porosity))
            raise CalibrationError(
                f"target porosity {porosity:g} is outside what the method reaches: on pilot beds {force}.{param} "
                f"from 0 to {_fmt(high)} reaches interior ε {lo.mean:.4f} ({param} {_fmt(lo.value)}) to "
                f"{hi.mean:.4f} ({param} {_fmt(hi.value)}), measured at {param} "
                f"{', '.join(_fmt(t.value) for t in measured)}; the nearest reachable value is {nearest.mean:.4f} "
                f"({param} {_fmt(nearest.value)})")
        else:
            a, b = pair
        lo_end, hi_end = min(measured, key=lambda t: t.mean), max(measured, key=lambda t: t.mean)
    # false position on F(v) = mean(v) - target, Illinois: an end kept twice has its F halved so the bracket shrinks
    fa, fb = a.mean - porosity, b.mean - porosity
    side = 0
    for _ in range(max_trials if found is None else 0):
        if fb == fa:
            value = 0.5 * (a.value + b.value)
        else:
            value = b.value - fb * (b.value - a.value) / (fb - fa)
        # never at an end: at least 5 % of the bracket inside it
        span = b.value - a.value
        value = min(max(value, a.value + 0.05 * span), b.value - 0.05 * span)
        if _rounded(value) in (a.value, b.value):
            break  # the bracket is as narrow as the written digits
        trial = pilots(value)
        if not lo_end.mean <= trial.mean <= hi_end.mean and monotone:
            monotone = False
            notes.append(f"not monotone: {param} {_fmt(trial.value)} gives {trial.mean:.4f}, outside the ends' "
                         f"{lo_end.mean:.4f}-{hi_end.mean:.4f}")
            log(f"calibrate: {notes[-1]}")
        f = trial.mean - porosity
        if abs(f) <= tolerance:
            found = trial
            break
        if (f > 0) == (fa > 0):
            a, fa = trial, f
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            b, fb = trial, f
            if side == 1:
                fa *= 0.5
            side = 1
    if found is None:
        best = min(pilots.trials.values(), key=lambda t: abs(t.mean - porosity))
        raise CalibrationError(f"no {param} within ±{tolerance:g} of porosity {porosity:g} after {len(pilots.trials)} "
                               f"trials (the seeds' mean jumps between neighbouring values): the closest was "
                               f"{best.mean:.4f} at {param} {_fmt(best.value)}; try more --seeds or a wider --tolerance")
    low, high_ci = interval(found, list(pilots.trials.values()), 0.0, high)
    calibrated = with_value(data, targets, param, found.value)
    if not monotone:
        log("calibrate: porosity is not monotone in the value on these pilot beds; the value found is one that "
            "gives the target, maybe not the only one")
    return Calibration(porosity, tolerance, where, force, param, found, low, high_ci, list(pilots.trials.values()),
                       seed_list, pilot_height, inserted, monotone, preset, notes, calibrated)


def interval(found: Trial, trials: list[Trial], lowest: float, highest: float) -> tuple[float, float]:
    """The 95 % interval of the value: the mean's half-width (Student t over the seeds) divided by the slope
    of the mean porosity against the value, from the nearest trials on either side (or the nearest two).

    The half-width uses the seeds' standard deviation pooled over every trial: three seeds at one value can
    agree by chance (C4 at magnitude 1.29 gave a half-width of 0.0048 beside 0.013 at its neighbours)."""
    others = sorted((t for t in trials if t.value != found.value), key=lambda t: abs(t.value - found.value))
    below = [t for t in others if t.value < found.value]
    above = [t for t in others if t.value > found.value]
    pair = [below[0], above[0]] if below and above else others[:2]
    slope = math.nan
    if len(pair) == 2 and pair[0].value != pair[1].value:
        slope = (pair[1].mean - pair[0].mean) / (pair[1].value - pair[0].value)
    from packbed.sweep.ensemble import t_quantile

    n = len(found.porosities)
    pooled = math.sqrt(float(np.mean([t.sd ** 2 for t in trials]))) if n > 1 else math.nan
    width = t_quantile(n) * pooled / math.sqrt(n) if n > 1 else math.nan
    if not math.isfinite(slope) or slope == 0.0 or not math.isfinite(width):
        return lowest, highest  # no slope to go through: all the bracket is the interval
    delta = width / abs(slope)
    return max(lowest, found.value - delta), min(highest, found.value + delta)


def calibrated_text(path: str | Path, calibration: Calibration) -> str:
    """The input file's text with the value set and a comment line saying what was calibrated.

    Where every target is a ``{force: ..., param: value}`` mapping in the file, only that value is replaced on
    its line (the file's comments and layout stay); otherwise the data is written out as YAML under the
    file's leading comment block.
    """
    import yaml

    from packbed.config.yamlio import load_yaml, read_text

    text = read_text(path)
    data, locate = load_yaml(path)
    value = _fmt(calibration.value)
    comment = f"# packbed calibrate: {calibration.summary()}\n"
    lines = text.splitlines(keepends=True)
    edited = not calibration.inserted
    pattern = re.compile(rf"(\b{re.escape(calibration.param)}\s*:\s*)([^\s,}}#]+)")
    for key in calibration.where if edited else []:
        line = locate(key)
        if line is None or not 1 <= line <= len(lines) or len(pattern.findall(lines[line - 1])) != 1:
            edited = False
            break
        lines[line - 1] = pattern.sub(lambda m: m.group(1) + value, lines[line - 1])
    if edited:
        return comment + "".join(lines)
    header = "".join(line for line in _leading_comments(lines))
    return comment + header + yaml.safe_dump(calibration.data, sort_keys=False, default_flow_style=None)


def _leading_comments(lines: list[str]):
    for line in lines:
        if not line.startswith("#"):
            return
        yield line


def write(path: str | Path, calibration: Calibration, out: str | Path, plugins: Any = None) -> Path:
    """Write the calibrated pipeline to ``out`` and check that it loads with the calibrated value."""
    from packbed.pipeline import load_pipeline

    out = Path(out)
    text = calibrated_text(path, calibration)
    try:
        out.write_text(text)
    except OSError as exc:
        raise PackbedError(f"{out}: cannot write the calibrated pipeline ({exc.strerror or exc})") from None
    load_pipeline(out, plugins, preset=calibration.preset)
    return out

"""A packed bed as data: what was frozen where, and how to store it without loss."""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from packbed.errors import PackbedError

BED_FORMAT = "packbed-bed"
BED_VERSION = 1

STATUS_NAMES = {0: "rest", 1: "step_cap", 2: "non_finite"}
#: How far a stored quaternion's length may be from 1 (the engine keeps it to about 1e-15).
QUAT_TOLERANCE = 1e-6


@dataclass
class Bed:
    """Frozen elements of one run.

    ``kind_table`` holds one shape description per particle kind (``{"shape":
    name, <param>: value}``); element i is of kind ``kinds[i]``, sits at
    ``centres[i]`` and is rotated by the unit quaternion ``quats[i]`` (w, x, y,
    z) that turns the shape's local z axis into its axis. ``status[i]`` is 0
    for an element that came to rest and 1 for one frozen at the step cap.

    Parameters drawn per element (``packbed.config.distributions``) are the columns
    of ``drawn``, named by ``drawn_names``: ``drawn[i, c]`` is element i's own
    value of parameter ``drawn_names[c]``, NaN where it has its kind's value
    (another kind, or a parameter its kind does not draw).
    """

    column_diameter: float
    kind_table: list[dict[str, Any]]
    kinds: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    quats: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    status: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    meta: dict[str, Any] = field(default_factory=dict)
    drawn_names: list[str] = field(default_factory=list)
    drawn: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __len__(self) -> int:
        return len(self.kinds)

    def element_values(self, index: int) -> dict[str, float]:
        """Element ``index``'s own parameter values (those drawn for it); empty if it has its kind's."""
        if not self.drawn_names:
            return {}
        row = self.drawn[index]
        return {name: float(value) for name, value in zip(self.drawn_names, row) if not np.isnan(value)}

    def element_shapes(self, shapes: list[Any]) -> list[Any]:
        """Each element's own Shape: its kind's (``shapes``), or that kind's variant with its drawn values."""
        from packbed.config.distributions import variant

        cache: dict[tuple, Any] = {}
        out = []
        for i in range(len(self)):
            kind = int(self.kinds[i])
            own = self.element_values(i)
            key = (kind, *sorted(own.items()))
            if key not in cache:
                cache[key] = variant(shapes[kind], own)
            out.append(cache[key])
        return out

    def shapes(self, plugins: Any) -> list[Any]:
        """Instantiate the kind table with the shape plugins."""
        out = []
        for entry in self.kind_table:
            values = {k: v for k, v in entry.items() if k != "shape"}
            out.append(plugins.shapes.get(entry["shape"])(**values))
        return out

    # ---- native format: exact round trip -----------------------------------
    def save(self, path: str | Path) -> None:
        """Write atomically: a reader never sees a half-written bed under ``path``."""
        header = {
            "format": BED_FORMAT,
            "version": BED_VERSION,
            "column_diameter": self.column_diameter,
            "kind_table": self.kind_table,
            "meta": self.meta,
        }
        arrays = {}
        if self.drawn_names:  # a bed without drawn parameters is written as before they existed
            header["drawn_names"] = list(self.drawn_names)
            arrays["drawn"] = np.asarray(self.drawn, dtype=np.float64).reshape(len(self), len(self.drawn_names))
        buffer = io.BytesIO()
        np.savez(
            buffer,
            header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
            kinds=self.kinds.astype(np.int64),
            centres=self.centres.astype(np.float64),
            quats=self.quats.astype(np.float64),
            status=self.status.astype(np.int8),
            **arrays,
        )
        atomic_write_bytes(Path(path), buffer.getvalue())

    @classmethod
    def _read(cls, path: str | Path) -> "Bed":
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(bytes(data["header"]).decode())
                if header.get("format") != BED_FORMAT:
                    raise ValueError("not a packbed bed file")
                names = [str(name) for name in header.get("drawn_names", [])]
                drawn = data["drawn"] if names else np.zeros((len(data["kinds"]), 0))
                if drawn.shape != (len(data["kinds"]), len(names)):
                    raise ValueError(f"drawn parameters of shape {drawn.shape} for {len(data['kinds'])} elements "
                                     f"and {len(names)} names")
                return cls(
                    column_diameter=float(header["column_diameter"]),
                    kind_table=header["kind_table"],
                    kinds=data["kinds"],
                    centres=data["centres"],
                    quats=data["quats"],
                    status=data["status"],
                    meta=header.get("meta", {}),
                    drawn_names=names,
                    drawn=drawn,
                )
        except FileNotFoundError:
            raise PackbedError(f"{path}: no bed file here") from None
        except Exception as exc:
            raise PackbedError(f"{path}: not a readable packbed bed file ({exc})") from None

    @classmethod
    def load(cls, path: str | Path) -> "Bed":
        """Read a bed file and check it whole: a damaged bed is refused, never exported or analysed."""
        bed = cls._read(path)
        problem = bed.problem()
        if problem:
            raise PackbedError(f"{path}: not a valid packbed bed ({problem})")
        return bed

    def problem(self) -> str | None:
        """What makes this bed unusable (wrong shapes, non-finite or collapsed values), or None."""
        try:
            diameter = float(self.column_diameter)
        except (TypeError, ValueError):
            return f"column_diameter {self.column_diameter!r} is not a number"
        if not (np.isfinite(diameter) and diameter > 0):
            return f"column_diameter {diameter!r} is not a finite positive number"
        if not isinstance(self.kind_table, list) or not self.kind_table or not all(
                isinstance(entry, dict) and isinstance(entry.get("shape"), str) for entry in self.kind_table):
            return "the kind table must be a non-empty list of {shape: name, ...} entries"
        arrays = {"kinds": (self.kinds, 1), "centres": (self.centres, 2), "quats": (self.quats, 2), "status": (self.status, 1)}
        for name, (array, ndim) in arrays.items():
            if not isinstance(array, np.ndarray) or array.ndim != ndim or array.dtype.kind not in "iuf":
                return f"{name} must be a numeric array of {ndim} dimension(s)"
        n = len(self.kinds)
        shapes = {"kinds": (n,), "centres": (n, 3), "quats": (n, 4), "status": (n,)}
        for name, want in shapes.items():
            if getattr(self, name).shape != want:
                return f"{n} elements, but {name} has shape {getattr(self, name).shape}, not {want}"
        if self.kinds.dtype.kind == "f" and not np.array_equal(self.kinds, np.round(self.kinds)):
            return "kinds must be whole numbers"
        if n and not (0 <= self.kinds.min() and self.kinds.max() < len(self.kind_table)):
            return f"kinds outside 0..{len(self.kind_table) - 1}, the kind table's entries"
        for name in ("centres", "quats"):
            bad = np.flatnonzero(~np.isfinite(getattr(self, name)).all(axis=1))
            if bad.size:
                return f"element {int(bad[0])} has a non-finite {name[:-1]} ({bad.size} element(s) in all)"
        norms = np.linalg.norm(self.quats, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > QUAT_TOLERANCE)
        if bad.size:
            return (f"element {int(bad[0])} has a quaternion of length {norms[bad[0]]:.6g}, not a rotation "
                    f"(a unit quaternion; {bad.size} element(s) in all)")
        if n and not np.isin(self.status, list(STATUS_NAMES)).all():
            return f"status values outside {sorted(STATUS_NAMES)}"
        return None

    # ---- exchange format ---------------------------------------------------
    def write_csv(self, path: str | Path) -> None:
        """``id,shape,x,y,z,qw,qx,qy,qz`` then every shape parameter seen in the kind table, each element's own."""
        param_names: list[str] = []
        for entry in self.kind_table:
            for key in entry:
                if key != "shape" and key not in param_names:
                    param_names.append(key)
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(["id", "shape", "x", "y", "z", "qw", "qx", "qy", "qz", *param_names])
        for i in range(len(self)):
            entry = self.kind_table[int(self.kinds[i])]
            row = [i, entry["shape"], *(repr(float(v)) for v in self.centres[i]), *(repr(float(v)) for v in self.quats[i])]
            own = self.element_values(i)
            row += [csv_cell(own[name]) if name in own else csv_cell(entry[name]) if name in entry else ""
                    for name in param_names]
            writer.writerow(row)
        atomic_write_bytes(Path(path), text.getvalue().encode())


def csv_cell(value: Any) -> str:
    """A shape parameter as a bed.csv cell that :func:`parse_csv_cell` (or any JSON reader) turns back into it.

    A number is its shortest exact decimal (the same bits when read back), a text is written as it
    is, anything else (a composite's parts, a profile's points, a flag) as compact JSON: a Python
    repr of a list of dicts, with its single quotes, is no format another program reads.
    """
    if isinstance(value, (bool, np.bool_)):
        return json.dumps(bool(value))
    if isinstance(value, (int, np.integer)):
        return repr(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, str):
        return value
    return json.dumps(value, separators=(",", ":"), default=_json_default)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"a shape parameter of type {type(value).__name__} has no bed.csv form")


def parse_csv_cell(cell: str) -> Any:
    """A bed.csv parameter cell as the value it was written from (:func:`csv_cell`); "" is None (no such parameter)."""
    if cell == "":
        return None
    if cell[0] in "[{" or cell in ("true", "false", "null"):
        try:
            return json.loads(cell)
        except ValueError:
            return cell
    try:
        return int(cell)
    except ValueError:
        pass
    try:
        return float(cell)
    except ValueError:
        return cell


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """bed.csv's rows: id and shape, the floats x..qz, and each shape parameter parsed back (a parameter an
    element's shape does not have is left out)."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    out = []
    fixed = ("x", "y", "z", "qw", "qx", "qy", "qz")
    for row in rows:
        element: dict[str, Any] = {"id": int(row["id"]), "shape": row["shape"], **{k: float(row[k]) for k in fixed}}
        for name, cell in row.items():
            if name not in ("id", "shape", *fixed) and cell != "":
                element[name] = parse_csv_cell(cell)
        out.append(element)
    return out


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file beside ``path``, fsync, then rename over it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs are for sharing
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())

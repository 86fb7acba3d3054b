"""What the settle kernel reads and writes, by name: settings and statistics records, and the array groups.

Settings and statistics are one-element numpy structured arrays (numba
records): the kernel reads ``cfg.stiffness`` and writes ``out.steps``; the
settings record is built from the settings table (packbed/config/settings.py).
The arrays travel as typed
NamedTuples (:class:`Frozen`, :class:`Mover`, :class:`Stage`), so a kernel
takes three or four named groups instead of two dozen positional arrays.
Both are plain numba types: the compiled kernels cache on them (a new field
is a new type, so a stale cache entry is never picked up).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from packbed.kernels._jit import jit
# One element's settle settings record (SETTINGS): its fields, their order and types are built once, with the
# settings they come from, in packbed/config/settings.py (a leaf module); the kernels read it from here as before.
from packbed.config.settings import SETTINGS  # noqa: F401

#: What one settle call reports.
STATS = np.dtype(
    [
        ("status", np.int64),  # a STATUS_* value
        ("steps", np.int64),  # steps taken
        ("skipped", np.float64),  # nominal steps replaced by free-fall jumps
        ("contacts", np.int64),  # marker contacts in the last step
        ("max_depth", np.float64),  # deepest marker penetration in the last step
        ("rebuilds", np.int64),  # neighbour-list rebuilds
        ("force", np.float64),  # |F| at the end
        ("moment", np.float64),  # |M| at the end
        ("sim_time", np.float64),  # model time elapsed (sum of step sizes)
        ("travel_capped", np.int64),  # steps shortened to the travel cap
        ("exact_contacts", np.int64),  # the contact model's own contacts in the last step
        ("reversals", np.int64),  # steps that came back at least as long as the step before (each halved the step)
        # the box holding every grid query of the call (neighbour-list builds, free-fall look-ahead): a frozen
        # element whose centre's cell lies outside it was never read, so it cannot have changed the call
        ("env_lo_x", np.float64),
        ("env_lo_y", np.float64),
        ("env_lo_z", np.float64),
        ("env_hi_x", np.float64),
        ("env_hi_y", np.float64),
        ("env_hi_z", np.float64),
    ],
    align=True,
)

STATUS_REST = 0
STATUS_CAPPED = 1
STATUS_NONFINITE = 2


def new_settings() -> np.ndarray:
    """A zeroed settings record (a one-element structured array; ``s[0]["stiffness"] = ...``)."""
    return np.zeros(1, dtype=SETTINGS)


def new_stats() -> np.ndarray:
    return np.zeros(1, dtype=STATS)


class Frozen(NamedTuple):
    """The frozen bed as a kernel sees it (packbed.solids.geometry.BedGeometry.frozen() builds it).

    Element j has kind ``kinds[j]``, penetration kernel ``kernels[kinds[j]]``,
    surface kernel ``surfaces[kinds[j]]`` and parameters
    ``param_store[param_start[j]:param_start[j] + param_len[j]]``; its edge
    markers (local frame) are ``edges[edge_start[j]:edge_start[j] + edge_len[j]]``.
    Elements of one kind with the kind's own parameters share one block.
    ``head``/``nxt``/``origin``/``cell`` are the linked-cell grid (kernels/grid.py); ``reach`` bounds
    every element's bounding radius, so a query padded by it misses no element whose centre lies in
    another cell (cells may be smaller than the largest element: kernels/grid.py).
    ``distance[kind]``: the kind's kernel returns minus the distance outside (Shape.distance_outside).
    """

    kernels: tuple
    surfaces: tuple
    kinds: np.ndarray
    param_store: np.ndarray
    param_start: np.ndarray
    param_len: np.ndarray
    centres: np.ndarray
    rots: np.ndarray
    brad: np.ndarray
    head: np.ndarray
    nxt: np.ndarray
    origin: np.ndarray
    cell: float
    reach: float
    edges: np.ndarray
    edge_start: np.ndarray
    edge_len: np.ndarray
    distance: np.ndarray


class Solids(NamedTuple):
    """The frozen elements' placement and parameters alone, for point queries (kernels/points.py).

    The shape kernels travel beside it as a tuple: numba's parallel loops cannot
    take a NamedTuple that holds compiled functions.
    """

    kinds: np.ndarray
    param_store: np.ndarray
    param_start: np.ndarray
    param_len: np.ndarray
    centres: np.ndarray
    rots: np.ndarray
    brad: np.ndarray


class Mover(NamedTuple):
    """The moving element: its markers grouped in patches, its kind and its own kernel parameters.

    ``markers[patch_start[p]:patch_start[p + 1]]`` lie within ``patch_radius[p]``
    of ``patch_centre[p]`` (local frame), so a step tests only the patches that
    reach a neighbour or the container.
    """

    markers: np.ndarray
    patch_start: np.ndarray
    patch_centre: np.ndarray
    patch_radius: np.ndarray
    kind: int
    params: np.ndarray


class PairSeeds(NamedTuple):
    """Per active neighbour m, the step's best seeds for a contact model (depths start at -inf each step).

    ``seed_depth[m]``/``seed_point[m]``: the mover's deepest marker in neighbour m
    (signed depth; the mover's frame); ``edge_depth``/``edge_point``: the
    neighbour's deepest edge marker in the mover (the neighbour's frame).
    Filled by the contact assembly when ``settings.track_seeds`` is set; a
    model may raise them (a point of its own that lies deeper).
    """

    seed_depth: np.ndarray
    seed_point: np.ndarray
    edge_depth: np.ndarray
    edge_point: np.ndarray


class ContactMemory(NamedTuple):
    """A contact model's memory over one settle call (all steps of one element in one stage).

    ``mover[:]``/``frozen[:]``: points kept on the mover (its frame), found in
    neighbour ``mover_owner[x]`` at world position ``mover_anchor[x]``, and on
    neighbour ``owner[x]`` (its frame), ``settings.contact_memory`` rows each;
    ``count``: how many the model has kept of each, and ``count[2]`` how many
    ``pairs`` rows it uses (it may use them as ring buffers); ``pairs``: as many
    rows of 16 floats, a model's own state per neighbour; ``scratch``: 32 floats
    of work space. ``pairs`` and ``scratch`` are zero at the start of the call.
    """

    mover: np.ndarray
    frozen: np.ndarray
    owner: np.ndarray
    count: np.ndarray
    scratch: np.ndarray
    mover_owner: np.ndarray
    mover_anchor: np.ndarray
    pairs: np.ndarray


class ContactSeam(NamedTuple):
    """The scene's contact model as the kernel calls it: ``model[0]`` is its compiled function
    (packbed.plugin.contact_model.CONTACT_FUNCTION_DOC has its signature) and ``params`` its parameters."""

    model: tuple
    params: np.ndarray


class Stage(NamedTuple):
    """A stage's forces: the uniform part (on the centroid), the field forces ``fields[f]``
    with parameters ``field_params[f]`` (the first ``settings.n_fields`` of them are real), and the
    state-aware field forces ``state_fields[f]`` (plugin.STATE_FIELD_FORCE_SIGNATURE) with parameters
    ``state_params[f]``: as many real ones as ``state_params`` has rows (the tuple is padded)."""

    uniform: np.ndarray
    fields: tuple
    field_params: np.ndarray
    state_fields: tuple
    state_params: np.ndarray


@jit(inline=True)
def element_params(bed, j):
    """Frozen element j's kernel parameters (``bed``: a Frozen or Solids): its block of the store, no copy."""
    return bed.param_store[bed.param_start[j]:bed.param_start[j] + bed.param_len[j]]


@jit
def new_pair_seeds(n):
    return PairSeeds(np.empty(n), np.empty((n, 3)), np.empty(n), np.empty((n, 3)))


@jit
def new_memory(n):
    return ContactMemory(np.empty((n, 3)), np.empty((n, 3)), np.empty(n, dtype=np.int64),
                         np.zeros(3, dtype=np.int64), np.zeros(32), np.empty(n, dtype=np.int64),
                         np.empty((n, 3)), np.zeros((n, 16)))

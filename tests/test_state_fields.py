"""Field forces that depend on the element's state (plugin.STATE_FIELD_FORCE_SIGNATURE): time and velocity
reach the kernel, and a position-only field keeps its own signature and code path.

One element of the small pipeline settles in an empty column from a fixed pose, so every figure is
deterministic; the comparisons are against the same element under gravity alone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SMALL, merged

from packbed.engine import Run
from packbed.errors import PluginError
from packbed.plugin.force import Force
from packbed.kernels import settle as K
from packbed.kernels.fields import no_field, no_state_field
from packbed.plugin.manager import load_plugins
from packbed.pipeline import build_pipeline
from packbed.plugin import FIELD_FORCE_SIGNATURE, STATE_FIELD_FORCE_SIGNATURE, hookimpl, kernel
from packbed.config.schema import Param
from packbed_plugins.centrifugal import centrifugal_field

UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])
START = [0.0, 0.0, 3.0]  # on the axis, 2.5 Dp above the base: it falls first


@kernel(STATE_FIELD_FORCE_SIGNATURE)
def kick_field(x, y, z, vx, vy, vz, qw, qx, qy, qz, t, params):
    """A push along +x of ``params[0]`` weights until model time ``params[1]``, then nothing."""
    if t < params[1]:
        return params[0], 0.0, 0.0
    return 0.0, 0.0, 0.0


@kernel(STATE_FIELD_FORCE_SIGNATURE)
def sideslip_field(x, y, z, vx, vy, vz, qw, qx, qy, qz, t, params):
    """A push along +x proportional to the element's sinking speed (zero at rest)."""
    return -params[0] * vz, 0.0, 0.0


@kernel(FIELD_FORCE_SIGNATURE)
def position_only(x, y, z, params):
    return params[0], 0.0, 0.0


class Kick(Force):
    name = "kick"
    params = {"magnitude": Param(float, 0.5, ge=0), "until": Param(float, 1.0, ge=0)}
    uniform = False
    state = True
    field_kernel = kick_field

    def kernel_params(self) -> np.ndarray:
        return np.array([self.values["magnitude"], self.values["until"]])


class Sideslip(Force):
    name = "sideslip"
    params = {"gain": Param(float, 1.0, ge=0)}
    uniform = False
    state = True
    field_kernel = sideslip_field

    def kernel_params(self) -> np.ndarray:
        return np.array([self.values["gain"]])


class Mislabelled(Force):
    """Declares state but hands a position-only kernel: refused when the stage compiles."""

    name = "mislabelled"
    uniform = False
    state = True
    field_kernel = position_only

    def kernel_params(self) -> np.ndarray:
        return np.array([0.1])


class Plugin:
    __name__ = "fixture_state_forces"

    @hookimpl
    def packbed_register_forces(self, registry):
        for force in (Kick, Sideslip, Mislabelled):
            registry.add(force)


@pytest.fixture(scope="module")
def state_plugins():
    return load_plugins(extra=(Plugin(),), entry_points=False)


def one_element(plugins, forces, **settle) -> Run:
    data = merged(SMALL, stages=[{"name": "s", "forces": forces}], stop={"max_elements": 1, "fill_height": None},
                  settle={"step": "adaptive", **settle})
    return Run(build_pipeline(data, "state.yaml", lambda key: None, plugins), plugins)


def settle_from(run: Run, centre=START):
    c, q = np.array(centre, dtype=float), UPRIGHT.copy()
    record = run.settle(0, c, q)
    assert record["status"] == K.STATUS_REST, record
    return c, q, record


def test_a_state_field_goes_in_its_own_tuple_and_a_position_field_keeps_its_own(state_plugins):
    stage = one_element(state_plugins, ["gravity", {"force": "kick"}]).stages[0]
    assert stage.n_fields == 0 and all(f.dispatcher is no_field for f in stage.fields)
    assert stage.forces.state_params.tolist() == [[0.5, 1.0]]  # one row per real state field: its count
    assert stage.forces.state_fields[0].dispatcher is kick_field
    assert all(f.dispatcher is no_state_field for f in stage.forces.state_fields[1:])
    pressed = one_element(state_plugins, ["gravity", {"force": "centrifugal", "magnitude": 1.0}]).stages[0]
    assert pressed.n_fields == 1 and pressed.fields[0].dispatcher is centrifugal_field
    assert pressed.forces.state_params.shape[0] == 0  # the state path is not entered


def test_a_state_field_kernel_of_the_wrong_signature_is_refused(state_plugins):
    with pytest.raises(PluginError, match="mislabelled.*does not compile for"):
        one_element(state_plugins, ["gravity", {"force": "mislabelled"}])


def test_a_field_switched_off_from_the_start_changes_nothing(state_plugins):
    """kick until t = 0 is never on: the element lands bit for bit where gravity alone puts it (a state field
    stops the free-fall jump, so the reference steps its fall too)."""
    c0, q0, r0 = settle_from(one_element(state_plugins, ["gravity"], free_fall=False))
    c1, q1, r1 = settle_from(one_element(state_plugins, ["gravity", {"force": "kick", "until": 0.0}]))
    assert c1.tobytes() == c0.tobytes() and q1.tobytes() == q0.tobytes()
    assert r1["stages"][0]["steps"] == r0["stages"][0]["steps"]


def test_a_field_that_switches_off_at_t0_pushes_only_until_then(state_plugins):
    """Overdamped with C_F = 1, a push of 0.5 weights for one unit of model time moves the element 0.5 Dp
    sideways; pushed for three or for good, it ends against the wall (x = 1.5 in a column of Dc = 4).
    The kernel sees t: the landing points differ only through ``until``."""
    landed = {}
    for until in (0.0, 1.0, 3.0, 1e9):
        c, _, record = settle_from(one_element(state_plugins, ["gravity", {"force": "kick", "until": until}]))
        landed[until] = c
        model_time = record["stages"][0]["model_time"]
        if until == 1.0:
            assert model_time > 1.0  # it was still moving when the push stopped
    x = {until: c[0] for until, c in landed.items()}
    assert x[0.0] == pytest.approx(0.0, abs=1e-6)
    assert x[1.0] == pytest.approx(0.5, abs=0.01)
    assert math.hypot(*landed[3.0][:2]) == pytest.approx(1.5, abs=0.01)  # at the wall
    assert math.hypot(*landed[1e9][:2]) == pytest.approx(1.5, abs=0.01)


def test_a_velocity_field_acts_while_the_element_moves(state_plugins):
    """A push of 0.5 times the sinking speed: the element drifts half as far sideways as it falls (2.5 Dp), so
    the velocity the kernel sees is the step's displacement over its time; at rest no push is left."""
    c0, _, _ = settle_from(one_element(state_plugins, ["gravity"], free_fall=False))
    c1, q1, record = settle_from(one_element(state_plugins, ["gravity", {"force": "sideslip", "gain": 0.5}]))
    assert c1[0] - c0[0] == pytest.approx(0.5 * (START[2] - c0[2]), abs=0.05)
    assert c1[2] == pytest.approx(c0[2], abs=0.05)  # still on the base
    assert record["stages"][0]["force"] < 1e-2  # at rest: no speed, no push left
